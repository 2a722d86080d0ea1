#!/usr/bin/env bash
# Live executor latency with real-time paced input (10 ms blocks), all computation included.
#  1. the small RMS graph and the full eGeMAPS graph: per-node and end-to-end p50/p99;
#  2. graphs/live.ron (speech to gesture, 500 ms lookahead): validated latency, processing
#     latency over a paced replay (LIVE_MINUTES, default 10), how late messages arrive against
#     input time + lookahead;
#  3. graphs/live.ron: resident memory after 10 and 60 minutes of input;
#  4. agreement with graphs/offline.ron on every WAV of the data at 250, 500 and 1000 ms.
# Anchor (ANCHORS.md): p99 <= 5 ms per 10 ms hop.
#   bash benches/live.sh [WAV]
#   LIVE_PARTS="latency" LIVE_MINUTES=2 bash benches/live.sh   (only part 2, as benches/anchors.sh)
set -euo pipefail
cd "$(dirname "$0")/.."
source benches/lib.sh
wav="${1:-tests/fixtures/librivox_0870.wav}"
minutes="${LIVE_MINUTES:-10}"
parts=" ${LIVE_PARTS:-nodes latency memory agreement} "
cargo build --release --quiet --bin ggflow
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
if [[ $parts == *" nodes "* ]]; then
    for graph in graphs/energy.ron graphs/features.ron; do
        echo "== $graph on $wav, paced to real time"
        ./target/release/ggflow run "$graph" --realtime -i "$wav" -o "$work/out.csv" 2>&1 | grep -E "latency|node|drops|processed"
    done
fi
if [[ $parts == *" latency "* ]]; then
    echo "== graphs/live.ron"
    ./target/release/ggflow validate graphs/live.ron
    python3 benches/live_stream.py long "$work/replay.wav" "$minutes"
    echo "== graphs/live.ron, $minutes min of speech paced to real time, JSON lines read as they come"
    out=$(python3 benches/live_stream.py lateness "$work/replay.wav")
    echo "$out"
    read -r p50 p99 <<<"$(echo "$out" | sed -nE 's/.*latency end-to-end: p50 ([0-9]+) µs +p99 ([0-9]+) µs.*/\1 \2/p')"
    latest=$(echo "$out" | sed -nE 's/.*, max (-?[0-9.]+) ms.*/\1/p')
    ok=$([ "$(meets "$p50" "<=" 1000)" = yes ] && [ "$(meets "$p99" "<=" 5000)" = yes ] && echo yes || echo no)
    record "live processing latency, graphs/live.ron, $minutes min paced to real time" "p50 $p50 µs, p99 $p99 µs" \
        "the target per 10 ms hop" "p50 1 ms, p99 5 ms" "$(calc "5000 / $p99")" "p50 <= 1 ms, p99 <= 5 ms" "$ok"
    record "latest pose message against input time + 500 ms" "$latest ms" "one output frame" "33.3 ms" \
        "$(calc "$latest / 33.3" 2)" "no message later than one frame" "$(meets "$latest" "<=" 33.3)"
fi
if [[ $parts == *" memory "* ]]; then
    python3 benches/live_stream.py long "$work/hour.wav" 60
    echo "== graphs/live.ron, 60 min of speech unpaced: memory"
    python3 benches/live_stream.py memory "$work/hour.wav" 600 3590
fi
if [[ $parts == *" agreement "* ]]; then
    echo "== agreement with graphs/offline.ron"
    python3 benches/live_agreement.py
fi
