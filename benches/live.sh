#!/usr/bin/env bash
# Live executor latency with real-time paced input (10 ms blocks), all computation included:
# the per-node and end-to-end p50/p99 the executor prints at exit, for the small RMS graph and
# the full eGeMAPS graph. Anchor (ANCHORS.md): p99 <= 5 ms per 10 ms hop.
#   bash benches/live.sh [WAV]
set -euo pipefail
cd "$(dirname "$0")/.."
wav="${1:-tests/fixtures/librivox_0870.wav}"
cargo build --release --quiet --bin ggflow
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
for graph in graphs/energy.ron graphs/features.ron; do
    echo "== $graph on $wav, paced to real time"
    ./target/release/ggflow run "$graph" --realtime -i "$wav" -o "$work/out.csv" 2>&1 | grep -E "latency|node|drops|processed"
done
