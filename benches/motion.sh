#!/usr/bin/env bash
# Gesture database benchmarks (motion issue), each printing its ratio:
#  1. `ggflow db build` over the shared mocap: × real time (target ≥ 100×).
#  2. `Database::add` of one take to a 20,000-stroke database vs rebuilding it (target < 5 %).
#   bash benches/motion.sh
set -euo pipefail
cd "$(dirname "$0")/.."
source benches/lib.sh
data="${GGFLOW_DATA:-../shared/data}"
cargo build --release --quiet --bin ggflow
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
if [ -d "$data/motion" ]; then
    echo "== db build over $data (motion/ and paired/), 1 worker"
    line=$(./target/release/ggflow db build "$data/motion" "$data/paired" -o "$work/db.safetensors" --workers 1 2>&1 | tail -1)
    echo "$line"
    # "... 62 strokes from 1.9 min of motion in 0.24 s (468× real time) ..."
    read -r minutes seconds times <<<"$(echo "$line" | sed -E 's/.* from ([0-9.]+) min of motion in ([0-9.]+) s \(([0-9.]+)× real time\).*/\1 \2 \3/')"
    record "db build, all shared mocap, 1 worker" "$seconds s" "the motion's duration (real time)" "$minutes min" \
        "$times" ">= 100x real time" "$(meets "$times" ">=" 100)"
else
    echo "skipped db build: no shared data at $data"
fi
echo "== incremental add at 20,000 strokes"
out=$(cargo run --release --quiet -p ggflow-motion --example incremental_add)
echo "$out"
add=$(echo "$out" | sed -nE 's/^add one take .*: ([0-9.]+) ms.*/\1/p')
rebuild=$(echo "$out" | sed -nE 's/^rebuild indexes.*: ([0-9.]+) ms.*/\1/p')
share=$(calc "100 * $add / $rebuild" 3)
record "db add of one take to a 20,000-stroke database" "$add ms" "rebuilding its indexes, ranges and statistics" "$rebuild ms" \
    "$share" "add / rebuild < 5 %" "$(meets "$share" "<" 5)"
