#!/usr/bin/env bash
# A corpus run of graphs/offline.ron over 24 files (every WAV of the data, 16-bit and float, and
# the paired take cut into pieces so that no two files are alike), side by side in one run:
# 1 worker, 2 workers, 2 processes on 127.0.0.1, and openSMILE's eGeMAPS over the same files in
# one process. Prints corpus hours per wall-clock hour, the 2-worker speed-up (target >= 1.8x),
# and checks that 2 processes write the bytes 1 process writes. Best of 3 per setting; each run
# starts from an empty output directory (a rerun into the same one would have nothing to do).
#   bash benches/corpus.sh            (installs the reference tools on first use)
source "$(dirname "$0")/common.sh"
mkdir -p "$work/in"
n=0
for wav in $(find "$data" -name '*.wav' -not -path '*bad-inputs*' | sort); do
    n=$((n + 1)); cp "$wav" "$work/in/$(printf %02d $n)_$(basename "$wav")"
done
# The paired take and a BEAT take, each three times over, cut into 12 s pieces (each its own file,
# no two alike: the pieces fall at other offsets on every pass).
"$venv/bin/python" - "$work/in" "$n" "$seed" "$data/speech/beat-scott/2_scott_0_2_2.wav" <<'PY'
import sys, wave
out, k = sys.argv[1], int(sys.argv[2])
for src in sys.argv[3:]:
    with wave.open(src) as w:
        params, rate = w.getparams(), w.getframerate()
        frames = w.readframes(w.getnframes()) * 3
    width = params.sampwidth * params.nchannels
    piece = 12 * rate * width
    for i in range(0, len(frames) - piece // 2, piece):
        k += 1
        with wave.open(f"{out}/{k:02d}_piece.wav", "wb") as o:
            o.setparams(params)
            o.writeframes(frames[i:i + piece])
PY
files=$(ls "$work/in" | wc -l)
# Seconds of speech, as ggflow's report counts them.
"$bin" run graphs/offline.ron -q -i "$work/in" -o "$work/count" --report "$work/count.json" 2>/dev/null
hours=$("$venv/bin/python" -c "import json,sys; print(sum(f['media_seconds'] for f in json.load(open(sys.argv[1]))['files']) / 3600)" "$work/count.json")
echo "$files files, $(echo "$hours * 3600" | bc -l | xargs printf %.1f) s of speech"

once() { rm -rf "$work/out"; "$bin" run graphs/offline.ron -q -i "$work/in" -o "$work/out" "$@"; }
one=$(best once -w 1)
two=$(best once -w 2)
# Two processes of one worker each, both started here.
p0=$("$venv/bin/python" -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])')
p1=$("$venv/bin/python" -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])')
printf '127.0.0.1:%s\n127.0.0.1:%s\n' "$p0" "$p1" > "$work/hosts"
procs() {
    rm -rf "$work/out2"
    "$bin" run graphs/offline.ron -q -i "$work/in" -o "$work/out2" --processes 2 --process 1 --hostfile "$work/hosts" 2>/dev/null &
    "$bin" run graphs/offline.ron -q -i "$work/in" -o "$work/out2" --processes 2 --process 0 --hostfile "$work/hosts" 2>/dev/null
    wait
}
two_procs=$(best procs)
once -w 1 2>/dev/null
procs
diff -r -q -x '.ggflow-manifest.json' "$work/out" "$work/out2" >/dev/null && same="byte-identical" || same="DIFFERENT"
smile=$("$venv/bin/python" - "$work/in" <<'PY'
import sys, glob, time, opensmile
smile = opensmile.Smile(feature_set=opensmile.FeatureSet.eGeMAPSv02, feature_level=opensmile.FeatureLevel.LowLevelDescriptors)
files = sorted(glob.glob(sys.argv[1] + "/*.wav"))
best = 1e9
for _ in range(3):
    t = time.perf_counter()
    for f in files:
        smile.process_file(f)
    best = min(best, time.perf_counter() - t)
print(best)
PY
)
rate() { echo "$hours / ($1 / 3600)" | bc -l | xargs printf %.0f; }
echo "openSMILE eGeMAPS, 1 process:      $(printf %.2f "$smile") s, $(rate "$smile") corpus hours per hour"
echo "ggflow offline graph, 1 worker:    $(printf %.2f "$one") s, $(rate "$one") corpus hours per hour"
echo "ggflow offline graph, 2 workers:   $(printf %.2f "$two") s, $(rate "$two") corpus hours per hour"
echo "ggflow offline graph, 2 processes: $(printf %.2f "$two_procs") s, $(rate "$two_procs") corpus hours per hour; outputs $same to 1 process"
echo "2 workers / 1 worker: $(echo "$one / $two" | bc -l | xargs printf %.2f)x (target >= 1.8x)"
speedup=$(echo "$one / $two" | bc -l | xargs printf %.2f)
record "corpus run, $files files, 2 workers" "$(printf %.2f "$two") s" "the same, 1 worker" "$(printf %.2f "$one") s" \
    "$speedup" "1 worker / 2 workers >= 1.8x" "$(meets "$speedup" ">=" 1.8)"
record "corpus run, 2 workers: corpus hours per hour" "$(rate "$two") h/h" "openSMILE eGeMAPS, 1 process" "$(rate "$smile") h/h" \
    "$(calc "$smile / $two" 2)" "-" -
record "corpus run, 2 processes on 127.0.0.1" "$(printf %.2f "$two_procs") s, outputs $same" "the same, 1 process" "$(printf %.2f "$one") s" \
    "$(calc "$one / $two_procs" 2)" "outputs byte-identical to 1 process" "$([ "$same" = byte-identical ] && echo yes || echo no)"
