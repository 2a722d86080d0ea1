#!/usr/bin/env bash
# Two builds of ggflow, byte for byte on every WAV of the data and the arctic fixture: the
# offline graph, the random baseline and the live graph run on the file (BVH and timeline), and
# the feature CSVs of every set.
# For changes that must not move a result (refactors): build the old tree into another target
# directory, e.g.
#   git worktree add /tmp/before REV && (cd /tmp/before && CARGO_TARGET_DIR=/tmp/before-target cargo build --release --bin ggflow)
#   bash benches/same_output.sh /tmp/before-target/release/ggflow target/release/ggflow
set -euo pipefail
cd "$(dirname "$0")/.."
before="$1"; after="$2"
data="${GGFLOW_DATA:-../shared/data}"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
n=0; differ=0
for wav in $(find "$data" -name '*.wav' -not -path '*bad-inputs*' | sort) tests/fixtures/arctic_a0007.wav; do
    s=$(basename "$wav" .wav)
    for g in offline baseline-random live; do
        "$before" run -q "graphs/$g.ron" -i "$wav" -o "$work/b.$s.$g.bvh"
        "$after" run -q "graphs/$g.ron" -i "$wav" -o "$work/a.$s.$g.bvh"
        for ext in bvh timeline.json; do
            n=$((n + 1))
            cmp -s "$work/b.$s.$g.$ext" "$work/a.$s.$g.$ext" || { differ=$((differ + 1)); echo "differs: $wav $g $ext"; }
        done
    done
    for set in egemaps gemaps mfcc mel f0; do
        "$before" features "$wav" --set "$set" -o "$work/b.$s.$set.csv"
        "$after" features "$wav" --set "$set" -o "$work/a.$s.$set.csv"
        n=$((n + 1))
        cmp -s "$work/b.$s.$set.csv" "$work/a.$s.$set.csv" || { differ=$((differ + 1)); echo "differs: $wav $set"; }
    done
done
echo "$n files compared, $differ differ"
[ "$differ" -eq 0 ]
