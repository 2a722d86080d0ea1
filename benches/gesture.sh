#!/usr/bin/env bash
# The whole offline graph (speech → features → slots → parameters → matching → synthesis → BVH)
# against openSMILE's eGeMAPS feature extraction alone, side by side on the same files and
# machine (best of 3 each). ggflow runs as `ggflow run` does (a thread per node) and pinned to
# one core; openSMILE (Python API) is single-threaded. Prints the ratios (target >= 5x).
#   bash benches/gesture.sh            (installs the reference tools on first use)
#   GESTURE_INPUTS=ten bash benches/gesture.sh   (only the ten-minute file, as benches/anchors.sh)
source "$(dirname "$0")/common.sh"
cp "$seed" "$work/take.wav"
# About ten minutes of real speech, by repetition.
repeat_speech "$seed" "$work/ten.wav" 600
export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1
for name in ${GESTURE_INPUTS:-take ten}; do
    wav="$work/$name.wav"
    seconds=$("$venv/bin/python" -c "import wave,sys; w=wave.open(sys.argv[1]); print(w.getnframes()/w.getframerate())" "$wav")
    ours=$(best "$bin" run graphs/offline.ron -q -i "$wav" -o "$work/$name.bvh")
    one=$(best taskset -c 0 "$bin" run graphs/offline.ron -q -i "$wav" -o "$work/$name.1.bvh")
    smile=$("$venv/bin/python" - "$wav" <<'PY'
import sys, time, opensmile
smile = opensmile.Smile(feature_set=opensmile.FeatureSet.eGeMAPSv02, feature_level=opensmile.FeatureLevel.LowLevelDescriptors)
best = 1e9
for _ in range(3):
    t = time.perf_counter(); smile.process_file(sys.argv[1]); best = min(best, time.perf_counter() - t)
print(best)
PY
)
    awk -v n="$seconds" -v o="$ours" -v o1="$one" -v s="$smile" 'BEGIN {
        printf "%.1f s of speech: openSMILE eGeMAPS %.3f s (%.0fx real time)\n", n, s, n/s
        printf "  ggflow offline graph, speech -> BVH:     %.3f s (%.0fx real time)  ratio %.1fx (target >= 5x)\n", o, n/o, s/o
        printf "  the same pinned to one core:             %.3f s (%.0fx real time)  ratio %.1fx\n", o1, n/o1, s/o1
    }'
    record "speech to BVH (graphs/offline.ron), $(calc "$seconds" 0) s of speech" "$(calc "$ours" 3) s" \
        "openSMILE eGeMAPS LLDs alone" "$(calc "$smile" 3) s" "$(calc "$smile / $ours")" "openSMILE / ggflow >= 5x" \
        "$(meets "$(calc "$smile / $ours")" ">=" 5)"
done
