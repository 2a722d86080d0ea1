#!/usr/bin/env bash
# Fuzzes ggflow's readers with libFuzzer (cargo-fuzz) on the stable toolchain.
#
#   bash fuzz/run.sh [TARGET|all] [SECONDS] [LIBFUZZER_ARGS...]
#
# TARGET: wav, bvh, graph, model_file, labels (default all); SECONDS per target (default 600).
# Installs cargo-fuzz when missing, builds the targets, writes the seed corpora
# (fuzz/seeds.py: synthetic inputs and the project's own files; with GGFLOW_DATA, default
# ../shared/data, a few shared files cut short, only into the git-ignored corpus), then runs
# each target in turn, one process on one core. A crash (panic, abort), an input taking over 1 s
# (-timeout=1) and more than 512 MB (-rss_limit_mb=512, and the targets' own allocator for
# single allocations, fuzz/src/lib.rs) are findings: libFuzzer stops and leaves the input in
# fuzz/artifacts/TARGET/. Logs: fuzz/logs/TARGET.log; one summary line per target at the end.
# REPLAY=1 runs every corpus input and every kept finding once instead (after a fix);
# NO_BUILD=1 skips the build.
#
# Built with `-s none` (no sanitizer): cargo-fuzz then passes only `-C` options (`-Cpasses=
# sancov-module`, `-Cllvm-args=-sanitizer-coverage-*`) and `--cfg fuzzing`, which stable rustc
# takes; AddressSanitizer would need `-Zsanitizer` (nightly, or RUSTC_BOOTSTRAP=1). `-a` keeps
# debug assertions and overflow checks on, so an overflow is a panic, hence a finding.
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(dirname "$here")"
targets=(wav bvh graph model_file labels)
which="${1:-all}"
seconds="${2:-600}"
shift $(( $# > 2 ? 2 : $# ))
[[ "$which" == all ]] && run=("${targets[@]}") || run=("$which")
for t in "${run[@]}"; do
    [[ " ${targets[*]} " == *" $t "* ]] || { echo "run.sh: no target $t (targets: ${targets[*]})" >&2; exit 2; }
done

export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$root/target}"
export CARGO_BUILD_JOBS="${CARGO_BUILD_JOBS:-1}"
build=(-s none -O -a --codegen-units 16)

if ! cargo fuzz --version >/dev/null 2>&1; then
    cargo install cargo-fuzz --locked
fi
cd "$here"
# NO_BUILD=1 runs the binaries as last built (e.g. to go on fuzzing the code a finding was in).
[[ -n "${NO_BUILD:-}" ]] || cargo fuzz build "${build[@]}"

ggflow="${GGFLOW:-$CARGO_TARGET_DIR/release/ggflow}"
seed_args=()
[[ -x "$ggflow" ]] && seed_args+=(--ggflow "$ggflow")
shared="${GGFLOW_DATA:-$root/../shared/data}"
[[ -d "$shared" ]] && seed_args+=(--shared "$shared")
python3 "$here/seeds.py" "${seed_args[@]}"

# The binaries are copied before they run, so a rebuild (a fix) during a run changes nothing in it.
bin="$CARGO_TARGET_DIR/x86_64-unknown-linux-gnu/release"
mkdir -p "$here/logs" "$here/bin"
summary=()
status=0
for t in "${run[@]}"; do
    mkdir -p "$here/artifacts/$t"
    log="$here/logs/$t.log"
    start=$(date +%s)
    set +e
    cp "$bin/$t" "$here/bin/$t"
    if [[ -n "${REPLAY:-}" ]]; then
        # REPLAY=1: every corpus input and every kept finding once, no fuzzing (after a fix).
        "$here/bin/$t" -rss_limit_mb=512 -timeout=1 -runs=0 "$here/corpus/$t" >"$log" 2>&1
        rc=$?
        for a in "$here/artifacts/$t"/*; do
            [[ -f "$a" ]] || continue
            "$here/bin/$t" -rss_limit_mb=512 -timeout=1 "$a" >>"$log" 2>&1 || { rc=1; echo "$t: still fails: $a"; }
        done
        set -e
        echo "$t: replayed $(find "$here/corpus/$t" -type f | wc -l) corpus files and the artifacts: rc $rc"
        [[ $rc -eq 0 ]] || status=1
        continue
    fi
    # -fork=1: one child at a time (one core) that the parent restarts after a finding, so a run
    # lasts its time and collects every finding, not only the first.
    "$here/bin/$t" "$here/corpus/$t" -artifact_prefix="$here/artifacts/$t/" -fork=1 -ignore_crashes=1 \
        -rss_limit_mb=512 -timeout=1 -max_total_time="$seconds" "$@" >"$log" 2>&1
    rc=$?
    set -e
    wall=$(( $(date +%s) - start ))
    # The parent's last status line: "#EXECS: cov: .. corp: .. exec/s: RATE oom/timeout/crash: A/B/C ..".
    last=$(grep -E '^#[0-9]+: cov:' "$log" | tail -1 || true)
    execs=$(sed -E 's/^#([0-9]+):.*/\1/' <<<"$last")
    rate=$(grep -oE 'exec/s: [0-9]+' <<<"$last" | grep -oE '[0-9]+' || true)
    kinds=$(grep -oE 'oom/timeout/crash: [0-9/]+' <<<"$last" || true)
    corpus=$(find "$here/corpus/$t" -type f | wc -l)
    found=$(find "$here/artifacts/$t" -type f | wc -l)
    line="$t: rc $rc, ${wall} s wall, ${execs:-?} executions, ${rate:-?} exec/s, corpus $corpus files, ${kinds:-oom/timeout/crash: ?}, artifacts $found"
    echo "$line"
    summary+=("$line")
    [[ $rc -eq 0 ]] || status=1
done
printf '%s\n' "${summary[@]}" >"$here/logs/summary.txt"
exit $status
