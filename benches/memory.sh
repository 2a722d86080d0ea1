#!/usr/bin/env bash
# Peak memory (RSS, `/usr/bin/time -f %M`) of the release binary on 1 minute and on 60 minutes
# of speech (the seed WAV repeated, benches/lib.sh's repeat_speech), per graph, and
# whether 60 minutes stay within 1.5x of 1 minute (issue 18, defect 10). About a minute.
#   bash benches/memory.sh
#   GGFLOW_BIN=/tmp/before-target/release/ggflow bash benches/memory.sh   # another build
set -euo pipefail
cd "$(dirname "$0")/.."
source benches/lib.sh
data="${GGFLOW_DATA:-../shared/data}"
bin="${GGFLOW_BIN:-}"
[ -n "$bin" ] || { cargo build --release --quiet --bin ggflow; bin=./target/release/ggflow; }
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
seed="$data/paired/zeggs-067/067_Speech_2_x_1_0.wav"
[ -f "$seed" ] || seed=tests/fixtures/librivox_0870.wav
[ -x /usr/bin/time ] || { echo "needs GNU time (/usr/bin/time)" >&2; exit 1; }

repeat_speech "$seed" "$work/1min.wav" 60
repeat_speech "$seed" "$work/60min.wav" 3600

# rss_mb COMMAND...: the peak RSS of COMMAND in MB (it must succeed).
rss_mb() {
    /usr/bin/time -f %M -o "$work/rss" "$@" >/dev/null 2>"$work/err" || { cat "$work/err" >&2; exit 1; }
    awk '{printf "%.1f", $1 / 1000}' "$work/rss"
}

runs=(
    "offline.ron|run -q graphs/offline.ron -i IN -o $work/o.bvh"
    "f0.ron|run -q graphs/f0.ron -i IN -o $work/o.csv"
    "features.ron|run -q graphs/features.ron -i IN -o $work/o.csv"
    "gemaps.ron|run -q graphs/gemaps.ron -i IN -o $work/o.csv"
    "features --set f0|features IN --set f0 -o $work/o.csv"
    "features --set egemaps|features IN --set egemaps -o $work/o.csv"
)
printf '%-24s %12s %13s %7s %7s  %s\n' graph "RSS 1 min" "RSS 60 min" ratio target met
for r in "${runs[@]}"; do
    name="${r%%|*}"; args="${r#*|}"
    # shellcheck disable=SC2086
    one=$(rss_mb $bin ${args//IN/$work/1min.wav})
    # shellcheck disable=SC2086
    sixty=$(rss_mb $bin ${args//IN/$work/60min.wav})
    ratio=$(awk -v a="$sixty" -v b="$one" 'BEGIN {printf "%.2f", a / b}')
    met=$(awk -v r="$ratio" 'BEGIN {print (r <= 1.5) ? "met" : "not met"}')
    printf '%-24s %9s MB %10s MB %6sx %6sx  %s\n' "$name" "$one" "$sixty" "$ratio" 1.5 "$met"
    record "resident memory, $name, 60 min of speech" "$sixty MB" "the same on 1 min" "$one MB" "$ratio" \
        "60 min / 1 min <= 1.5x" "$(meets "$ratio" "<=" 1.5)"
done
