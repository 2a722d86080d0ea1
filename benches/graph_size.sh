#!/usr/bin/env bash
# Graph loading scales linearly (issue 18, defect 11): `ggflow validate` on generated graphs with
# 4x more arguments, and 4x more nodes and edges, at each step; prints each time (best of 3) and
# the ratio to the step before (linear: about 4; quadratic: about 16).
#   bash benches/graph_size.sh [BINARY]
set -euo pipefail
cd "$(dirname "$0")/.."
bin="${1:-./target/release/ggflow}"
[ "$#" -ge 1 ] || cargo build --release --quiet --bin ggflow
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
python3 - "$work" <<'PY'
import sys
work = sys.argv[1]
chain = '"wav.audio -> frames.audio", "frames.frames -> rms.frames", "rms.features -> out.features"'
for n in (10_000, 40_000, 160_000, 640_000):
    args = ",\n".join(f'        "a{i}": {i}' for i in range(n))
    open(f"{work}/args{n}.ron", "w").write(f'''Graph(
    args: {{
{args},
        "input": "x.wav", "output": "y.csv",
    }},
    nodes: [
        Node(id: "wav", kind: "wav_source", params: (path: "$input")),
        Node(id: "frames", kind: "framer", params: (window_ms: 25.0, step_ms: 10.0)),
        Node(id: "rms", kind: "rms_energy"),
        Node(id: "out", kind: "csv_sink", params: (path: "$output")),
    ],
    edges: [{chain}],
)''')
for n in (2_000, 8_000, 32_000):
    nodes = ",\n".join(f'        Node(id: "r{i}", kind: "rms_energy")' for i in range(n))
    edges = ",\n".join(f'        "frames.frames -> r{i}.frames"' for i in range(n))
    open(f"{work}/nodes{n}.ron", "w").write(f'''Graph(
    args: {{ "input": "x.wav" }},
    nodes: [
        Node(id: "wav", kind: "wav_source", params: (path: "$input")),
        Node(id: "frames", kind: "framer", params: (window_ms: 25.0, step_ms: 10.0)),
{nodes},
        Node(id: "out", kind: "csv_sink", params: (path: "o.csv")),
    ],
    edges: [
        "wav.audio -> frames.audio",
{edges},
        "r0.features -> out.features",
    ],
)''')
PY
best() {
    local b=1e9
    for _ in 1 2 3; do
        local s e
        s=$(date +%s.%N); "$bin" validate "$1" >/dev/null; e=$(date +%s.%N)
        b=$(awk -v b="$b" -v s="$s" -v e="$e" 'BEGIN { d = e - s; print (d < b) ? d : b }')
    done
    echo "$b"
}
for family in args nodes; do
    previous=""
    for f in $(ls "$work"/$family*.ron | sort -V); do
        t=$(best "$f")
        size=$(stat -c %s "$f")
        name=$(basename "$f" .ron)
        awk -v n="$name" -v t="$t" -v p="$previous" -v s="$size" 'BEGIN {
            printf "%-14s %6.1f MB  validate %.3f s", n, s / 1e6, t
            if (p != "") printf "  (%.1fx the step before, 4x the size)", t / p
            printf "\n" }'
        previous=$t
    done
done
