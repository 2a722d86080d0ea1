#!/usr/bin/env bash
# Speech front end against the reference tools, side by side on the same file and machine, one
# thread each: eGeMAPS LLDs vs openSMILE 2.6, Praat-method F0 vs Praat (parselmouth), and the
# resident memory of a one-hour file. Prints the ratios the speech front-end issue asks for.
#   bash benches/frontend.sh            (installs the reference tools on first use)
source "$(dirname "$0")/common.sh"
# A ~10 minute and a one-hour 16 kHz file made by repeating real speech.
repeat_speech "$seed" "$work/ten.wav" 600
repeat_speech "$seed" "$work/hour.wav" 3600
seconds=$("$venv/bin/python" -c "import wave,sys; w=wave.open(sys.argv[1]); print(w.getnframes()/w.getframerate())" "$work/ten.wav")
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
