#!/usr/bin/env bash
# The rank matcher on a 100,000-stroke database: bounds then exact ranks (and the walk outward
# in pre-sorted columns) against the straightforward sort-per-slot versions, side by side in
# one run (targets: <= 1 ms per slot, >= 10x faster than sorting per slot). Checks that all
# give the same top 10. Runs uniform, correlated and quantized parameters unless one is named.
#   bash benches/matcher.sh [STROKES] [SLOTS] [uniform|correlated|quantized]
set -euo pipefail
cd "$(dirname "$0")/.."
source benches/lib.sh
for shape in ${3:-uniform correlated quantized}; do
    out=$(cargo run --release --quiet -p ggflow-matching --example bench_matcher -- "${1:-100000}" "${2:-300}" "$shape")
    echo "$out"
    echo
    ours=$(echo "$out" | awk '/RankIndex::top_k/ { for (i = 1; i <= NF; i++) if ($i == "ms") print $(i - 1) }')
    sorting=$(echo "$out" | awk '/sort per slot, candidates only/ { for (i = 1; i <= NF; i++) if ($i == "ms") print $(i - 1) }')
    same=$(echo "$out" | awk '/identical top 10/ { print $NF }')
    ratio=$(calc "$sorting / $ours")
    ok=$([ "$(meets "$ours" "<=" 1)" = yes ] && [ "$(meets "$ratio" ">=" 10)" = yes ] && [ "$same" = true ] && echo yes || echo no)
    record "rank matcher, ${1:-100000} strokes ($shape), top 10 identical: $same" "$ours ms per slot" \
        "sorting the candidates per slot" "$sorting ms per slot" "$ratio" "<= 1 ms per slot and >= 10x" "$ok"
done
