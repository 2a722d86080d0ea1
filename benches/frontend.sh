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
# openSMILE's resident memory on the ten-minute file (it grows with the input; an hour takes GBs).
smile_kb=$( { /usr/bin/time -f %M "$venv/bin/python" -c "import sys, opensmile; opensmile.Smile(feature_set=opensmile.FeatureSet.eGeMAPSv02, feature_level=opensmile.FeatureLevel.LowLevelDescriptors).process_file(sys.argv[1])" "$work/ten.wav" >/dev/null; } 2>&1 | tail -1)
awk -v n="$seconds" -v oe="$ours_eg" -v of="$ours_f0" -v s="$smile" -v p="$praat" -v rss="$rss_kb" -v sk="$smile_kb" 'BEGIN {
    printf "input: %.1f s of 16 kHz speech (one thread per tool, best of 3)\n", n
    printf "eGeMAPS LLDs: ggflow %.3f s (%.0fx real time)  openSMILE %.3f s (%.0fx)  ratio %.1fx (target >= 20x)\n", oe, n/oe, s, n/s, s/oe
    printf "F0:           ggflow %.3f s (%.0fx real time)  Praat %.3f s (%.0fx)      ratio %.1fx (target >= 2x)\n", of, n/of, p, n/p, p/of
    printf "memory, one-hour file, eGeMAPS: %.1f MB resident (target < 100 MB); openSMILE on the %.0f s file: %.1f MB\n", rss/1024, n, sk/1024
}'
record "eGeMAPS LLDs, $(calc "$seconds" 0) s of speech" "$(calc "$ours_eg" 3) s" "openSMILE 2.6 eGeMAPSv02 LLDs" "$(calc "$smile" 3) s" \
    "$(calc "$smile / $ours_eg")" "openSMILE / ggflow >= 20x" "$(meets "$(calc "$smile / $ours_eg")" ">=" 20)"
record "F0 (Praat's autocorrelation method), $(calc "$seconds" 0) s" "$(calc "$ours_f0" 3) s" "Praat (parselmouth) To Pitch (ac)" "$(calc "$praat" 3) s" \
    "$(calc "$praat / $ours_f0")" "Praat / ggflow >= 2x" "$(meets "$(calc "$praat / $ours_f0")" ">=" 2)"
record "eGeMAPS resident memory, one-hour file" "$(calc "$rss_kb / 1024") MB" "openSMILE, the $(calc "$seconds" 0) s file" "$(calc "$smile_kb / 1024") MB" \
    "$(calc "$smile_kb / $rss_kb")" "ggflow < 100 MB" "$(meets "$(calc "$rss_kb / 1024")" "<" 100)"
