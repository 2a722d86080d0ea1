#!/usr/bin/env bash
# The rank matcher on a 100,000-stroke database: walking outward in pre-sorted columns against
# the straightforward sort-per-slot versions, side by side in one run (targets: <= 1 ms per
# slot, >= 10x faster than sorting per slot). Checks that both give the same top 10.
#   bash benches/matcher.sh [STROKES] [SLOTS]
set -euo pipefail
cd "$(dirname "$0")/.."
cargo run --release --quiet -p ggflow-matching --example bench_matcher -- "${1:-100000}" "${2:-300}"
