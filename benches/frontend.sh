#!/usr/bin/env bash
# Speech front end against the reference tools, side by side on the same file and machine, one
# thread each: eGeMAPS LLDs vs openSMILE 2.6, Praat-method F0 vs Praat (parselmouth), and the
# resident memory of a one-hour file. Prints the ratios the speech front-end issue asks for.
#   bash benches/frontend.sh            (installs the reference tools on first use)
set -euo pipefail
cd "$(dirname "$0")/.."
data="${GGFLOW_DATA:-../shared/data}"
venv="${REFENV:-/tmp/ggflow-refenv}"
[ -x "$venv/bin/python" ] || bash ../shared/reference/setup.sh "$venv" >/dev/null
cargo build --release --quiet --bin ggflow
bin=./target/release/ggflow
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
seed="$data/paired/zeggs-067/067_Speech_2_x_1_0.wav"
[ -f "$seed" ] || seed=tests/fixtures/librivox_0870.wav
# A ~10 minute and a one-hour 16 kHz file made by repeating real speech.
"$venv/bin/python" - "$seed" "$work" <<'PY'
import sys, wave
seed, work = sys.argv[1], sys.argv[2]
with wave.open(seed) as w:
    params, frames = w.getparams(), w.readframes(w.getnframes())
    seconds = w.getnframes() / w.getframerate()
for name, target in (("ten.wav", 600), ("hour.wav", 3600)):
    with wave.open(f"{work}/{name}", "wb") as o:
        o.setparams(params)
        for _ in range(max(1, round(target / seconds))):
            o.writeframes(frames)
PY
seconds=$("$venv/bin/python" -c "import wave,sys; w=wave.open(sys.argv[1]); print(w.getnframes()/w.getframerate())" "$work/ten.wav")
best() { # best wall time of 3 runs of a command, in seconds
    local b=1e9
    for _ in 1 2 3; do
        local s e
        s=$(date +%s.%N); "$@" >/dev/null 2>&1; e=$(date +%s.%N)
        b=$(echo "$e - $s" | bc -l | awk -v b="$b" '{print ($1 < b) ? $1 : b}')
    done
    echo "$b"
}
export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1
ours_eg=$(best "$bin" features "$work/ten.wav" --set egemaps -o "$work/ours.csv")
ours_f0=$(best "$bin" features "$work/ten.wav" --set f0 -o "$work/ours_f0.csv")
read -r smile praat <<<"$("$venv/bin/python" - "$work/ten.wav" <<'PY'
import sys, time, opensmile, parselmouth
wav = sys.argv[1]
smile = opensmile.Smile(feature_set=opensmile.FeatureSet.eGeMAPSv02, feature_level=opensmile.FeatureLevel.LowLevelDescriptors)
best_s = best_p = 1e9
for _ in range(3):
    t = time.perf_counter(); smile.process_file(wav); best_s = min(best_s, time.perf_counter() - t)
    t = time.perf_counter(); parselmouth.Sound(wav).to_pitch_ac(0.01, 75, 600); best_p = min(best_p, time.perf_counter() - t)
print(best_s, best_p)
PY
)"
rss_kb=$( { /usr/bin/time -f %M "$bin" features "$work/hour.wav" --set egemaps -o "$work/hour.csv" >/dev/null; } 2>&1 | tail -1)
awk -v n="$seconds" -v oe="$ours_eg" -v of="$ours_f0" -v s="$smile" -v p="$praat" -v rss="$rss_kb" 'BEGIN {
    printf "input: %.1f s of 16 kHz speech (one thread per tool, best of 3)\n", n
    printf "eGeMAPS LLDs: ggflow %.3f s (%.0fx real time)  openSMILE %.3f s (%.0fx)  ratio %.1fx (target >= 20x)\n", oe, n/oe, s, n/s, s/oe
    printf "F0:           ggflow %.3f s (%.0fx real time)  Praat %.3f s (%.0fx)      ratio %.1fx (target >= 2x)\n", of, n/of, p, n/p, p/of
    printf "memory, one-hour file, eGeMAPS: %.1f MB resident (target < 100 MB)\n", rss/1024
}'
