#!/usr/bin/env bash
# Live executor latency with real-time paced input (10 ms blocks), all computation included.
#  1. the small RMS graph and the full eGeMAPS graph: per-node and end-to-end p50/p99;
#  2. graphs/live.ron (speech to gesture, 500 ms lookahead): validated latency, processing
#     latency over a paced replay (LIVE_MINUTES, default 10), how late messages arrive against
#     input time + lookahead, resident memory after 10 and 60 minutes of input;
#  3. agreement with graphs/offline.ron on every WAV of the data at 250, 500 and 1000 ms.
# Anchor (ANCHORS.md): p99 <= 5 ms per 10 ms hop.
#   bash benches/live.sh [WAV]
set -euo pipefail
cd "$(dirname "$0")/.."
wav="${1:-tests/fixtures/librivox_0870.wav}"
minutes="${LIVE_MINUTES:-10}"
cargo build --release --quiet --bin ggflow
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
for graph in graphs/energy.ron graphs/features.ron; do
    echo "== $graph on $wav, paced to real time"
    ./target/release/ggflow run "$graph" --realtime -i "$wav" -o "$work/out.csv" 2>&1 | grep -E "latency|node|drops|processed"
done
echo "== graphs/live.ron"
./target/release/ggflow validate graphs/live.ron
python3 benches/live_stream.py long "$work/replay.wav" "$minutes"
echo "== graphs/live.ron, $minutes min of speech paced to real time, JSON lines read as they come"
python3 benches/live_stream.py lateness "$work/replay.wav"
python3 benches/live_stream.py long "$work/hour.wav" 60
echo "== graphs/live.ron, 60 min of speech unpaced: memory"
python3 benches/live_stream.py memory "$work/hour.wav" 600 3590
echo "== agreement with graphs/offline.ron"
python3 benches/live_agreement.py
