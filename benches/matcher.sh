#!/usr/bin/env bash
# The rank matcher on a 100,000-stroke database: bounds then exact ranks (and the walk outward
# in pre-sorted columns) against the straightforward sort-per-slot versions, side by side in
# one run (targets: <= 1 ms per slot, >= 10x faster than sorting per slot). Checks that all
# give the same top 10. Runs uniform, correlated and quantized parameters unless one is named.
#   bash benches/matcher.sh [STROKES] [SLOTS] [uniform|correlated|quantized]
set -euo pipefail
cd "$(dirname "$0")/.."
for shape in ${3:-uniform correlated quantized}; do
    cargo run --release --quiet -p ggflow-matching --example bench_matcher -- "${1:-100000}" "${2:-300}" "$shape"
    echo
done
