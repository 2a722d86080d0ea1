# Sourced by the benchmarks that run beside the reference tools (frontend.sh, gesture.sh): the
# repository root as working directory, the data, the reference tools' environment (installed
# on first use), the release binary, a scratch directory removed at exit, a seed WAV of real
# speech, and `best` (benches/lib.sh has the helpers every benchmark shares).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
source benches/lib.sh
data="${GGFLOW_DATA:-../shared/data}"
venv="${REFENV:-/tmp/ggflow-refenv}"
[ -x "$venv/bin/python" ] || bash ../shared/reference/setup.sh "$venv" >/dev/null
cargo build --release --quiet --bin ggflow
bin=./target/release/ggflow
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
seed="$data/paired/zeggs-067/067_Speech_2_x_1_0.wav"
[ -f "$seed" ] || seed=tests/fixtures/librivox_0870.wav

# best COMMAND...: the best wall time of 3 runs, in seconds.
best() {
    local b=1e9
    for _ in 1 2 3; do
        local s e
        s=$(date +%s.%N); "$@" >/dev/null 2>&1; e=$(date +%s.%N)
        b=$(echo "$e - $s" | bc -l | awk -v b="$b" '{print ($1 < b) ? $1 : b}')
    done
    echo "$b"
}
