#!/usr/bin/env bash
# `ggflow db sync` against a full `db build`, side by side in one run, on a corpus of 112 BVH
# takes: the 4 shared takes, each as recorded and mirrored or not × 7 time warps × 2 spatial
# scales (crates/db-sync/examples/variant_corpus.rs, the augmentation `db build` applies).
# Prints, best of 3 each: the full build; the first sync (no state: every take built); a sync
# with nothing changed; a sync after replacing 1 take with a time-warped copy; a sync after
# removing 1 take; each as a ratio to the full build (target: changing 1 take <= 5 %). Checks
# that the database after each incremental sync is the one a full build of the same directory
# writes (the same takes, strokes and clips: crates/db-sync/examples/same_database.rs; the synced
# file is updated in place, so its layout differs). 2 workers throughout (the default).
#   bash benches/db_sync.sh
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
source benches/lib.sh
data="${GGFLOW_DATA:-../shared/data}"
cargo build --release --quiet --bin ggflow -p ggflow
cargo build --release --quiet -p ggflow-db-sync --example variant_corpus --example same_database
bin=./target/release/ggflow
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
./target/release/examples/variant_corpus "$work/corpus" \
    "$data/paired/zeggs-067/067_Speech_2_x_1_0.bvh" "$data/motion/genea2023/sample1.bvh" \
    "$data/motion/bvhtoolbox/test_mocapbank.bvh" "$data/motion/bvhtoolbox/test_freebvh.bvh"
one="$work/corpus/sample1/sample1_m0_w1_s1.bvh"
cp "$one" "$work/original.bvh"
# the changed take: the same take slowed down (a time-warped copy, as a re-recorded take would differ)
./target/release/examples/variant_corpus "$work/alt" "$work/original.bvh" >/dev/null
cp "$work/alt/original/original_m0_w1.1_s1.bvh" "$work/changed.bvh"
db="$work/db.safetensors"

now() { date +%s.%N; }
# timed COMMAND...: seconds COMMAND took (its output discarded).
timed() { local s; s=$(now); "$@" >/dev/null 2>"$work/last.err" || true; echo "$(now) - $s" | bc -l; }
min() { printf '%s\n' "$@" | sort -g | head -1; }
sync_db() { "$bin" db sync "$work/corpus" -o "$db"; }
same_as_build() {
    "$bin" db build "$work/corpus" -o "$work/check.safetensors" 2>/dev/null
    ./target/release/examples/same_database "$db" "$work/check.safetensors" && echo "the database a build writes" ||
        echo "DIFFERENT from a build"
}

b=(); f=(); u=(); c=(); r=()
for _ in 1 2 3; do b+=("$(timed "$bin" db build "$work/corpus" -o "$work/build.safetensors")"); done
for _ in 1 2 3; do rm -f "$db" "$db.sync.json"; f+=("$(timed sync_db)"); done
for _ in 1 2 3; do u+=("$(timed sync_db)"); done
for _ in 1 2 3; do
    cp "$work/changed.bvh" "$one"; c+=("$(timed sync_db)"); changed_line=$(tail -1 "$work/last.err")
    changed_check=$(same_as_build)
    cp "$work/original.bvh" "$one"; sync_db 2>/dev/null
done
for _ in 1 2 3; do
    mv "$one" "$work/away.bvh"; r+=("$(timed sync_db)"); removed_line=$(tail -1 "$work/last.err")
    removed_check=$(same_as_build)
    mv "$work/away.bvh" "$one"; sync_db 2>/dev/null
done
takes=$(find "$work/corpus" -name '*.bvh' | wc -l)
size=$(stat -c %s "$db")
echo "$takes takes, database $((size / 1024 / 1024)) MiB; $("$bin" db info "$work/build.safetensors" | head -1)"
full=$(min "${b[@]}")
row() { printf '| %-34s | %8.3f s | %7.1f %% |\n' "$1" "$2" "$(echo "100 * $2 / $full" | bc -l)"; }
echo "| step                               |     time | of build |"
echo "|---|---|---|"
row "full db build" "$full"
row "first db sync (no state)" "$(min "${f[@]}")"
row "db sync, nothing changed" "$(min "${u[@]}")"
row "db sync after changing 1 take" "$(min "${c[@]}")"
row "db sync after removing 1 take" "$(min "${r[@]}")"
echo "changing 1 take: $changed_check; sync said: $changed_line"
echo "removing 1 take: $removed_check; sync said: $removed_line"
changed=$(min "${c[@]}")
share=$(calc "100 * $changed / $full")
record "db sync after changing 1 of $takes takes ($changed_check)" "$(calc "$changed" 3) s" "a full db build" "$(calc "$full" 3) s" \
    "$share" "sync / build <= 5 %" "$(meets "$share" "<=" 5)"
