# Sourced by every benchmark. `record` keeps one headline figure, beside its anchor, as a JSON
# line in $GGFLOW_BENCH_JSON when that is set (benches/anchors.sh sets it and builds its report
# from the lines); without it, nothing is written and the benchmark prints only its own output.
#   record FIGURE GGFLOW ANCHOR_NAME ANCHOR RATIO TARGET MET
# GGFLOW and ANCHOR are the two measured values with their units ("1.23 s"), RATIO a number
# (how the two compare, as the target reads it: "12.5" for 12.5x, or a share), TARGET the
# target in words ("ratio >= 20x"), MET yes, no or - (no target).
record() {
    [ -n "${GGFLOW_BENCH_JSON:-}" ] || return 0
    python3 - "$(basename "$0")" "$@" >>"$GGFLOW_BENCH_JSON" <<'PY'
import json, sys
bench, figure, ours, anchor_name, anchor, ratio, target, met = sys.argv[1:9]
try:
    ratio = float(ratio)
except ValueError:
    ratio = None
print(json.dumps({"bench": bench, "figure": figure, "ggflow": ours, "anchor_name": anchor_name, "anchor": anchor,
                  "ratio": ratio, "target": target, "met": {"yes": True, "no": False}.get(met)}, ensure_ascii=False))
PY
}

# meets VALUE OP LIMIT: yes when VALUE OP LIMIT holds (OP one of >= <= > <), else no.
meets() {
    awk -v v="$1" -v l="$3" -v op="$2" 'BEGIN {
        ok = (op == ">=") ? v >= l : (op == "<=") ? v <= l : (op == ">") ? v > l : v < l
        print ok ? "yes" : "no"
    }'
}

# calc EXPR [DECIMALS]: EXPR (awk arithmetic) printed with DECIMALS decimals (default 1).
calc() {
    awk "BEGIN { printf \"%.${2:-1}f\", $1 }"
}

# repeat_speech SRC DST SECONDS: DST is SRC repeated to about SECONDS of audio.
repeat_speech() {
    python3 - "$1" "$2" "$3" <<'PY'
import sys, wave
with wave.open(sys.argv[1]) as w:
    params, frames, seconds = w.getparams(), w.readframes(w.getnframes()), w.getnframes() / w.getframerate()
with wave.open(sys.argv[2], "wb") as o:
    o.setparams(params)
    for _ in range(max(1, round(float(sys.argv[3]) / seconds))):
        o.writeframes(frames)
PY
}
