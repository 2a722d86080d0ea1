#!/usr/bin/env bash
# Gesture database benchmarks (motion issue), each printing its ratio:
#  1. `ggflow db build` over the shared mocap: × real time (target ≥ 100×).
#  2. `Database::add` of one take to a 20,000-stroke database vs rebuilding it (target < 5 %).
#   bash benches/motion.sh
set -euo pipefail
cd "$(dirname "$0")/.."
data="${GGFLOW_DATA:-../shared/data}"
cargo build --release --quiet --bin ggflow
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
if [ -d "$data/motion" ]; then
    echo "== db build over $data (motion/ and paired/), 1 worker"
    ./target/release/ggflow db build "$data/motion" "$data/paired" -o "$work/db.safetensors" --workers 1 2>&1 | tail -1
else
    echo "skipped db build: no shared data at $data"
fi
echo "== incremental add at 20,000 strokes"
cargo run --release --quiet -p ggflow-motion --example incremental_add
