#!/usr/bin/env bash
# One benchmark report: every headline benchmark beside its anchor, in one run (about 12 minutes
# on this 2-core machine): eGeMAPS against openSMILE, F0 against Praat, the matcher against
# sorting, speech to BVH against openSMILE, live latency, batch scaling, db build / add / sync,
# and memory over an hour of input. Each benchmark records its headline figures
# (benches/lib.sh); this writes them to target/bench/report.json and target/bench/report.md
# (the Markdown table: ggflow, the anchor, the ratio), and each benchmark's full output to
# target/bench/logs/. With --docs the table also replaces docs/anchors.md (the README links it).
#   bash benches/anchors.sh [--docs]      (installs the reference tools on first use)
set -euo pipefail
cd "$(dirname "$0")/.."
out=target/bench
mkdir -p "$out/logs"
records="$out/records.jsonl"
: >"$records"
export GGFLOW_BENCH_JSON="$PWD/$records"
cargo build --release --quiet --bin ggflow
start=$(date +%s)
failed=()
bench() {
    local name=$1 s
    shift
    s=$(date +%s)
    echo "== $name: $*"
    if env "$@" >"$out/logs/$name.log" 2>&1; then
        echo "   done in $(($(date +%s) - s)) s"
    else
        echo "   FAILED after $(($(date +%s) - s)) s (exit $?); its output: $out/logs/$name.log"
        failed+=("$name")
    fi
}
bench frontend bash benches/frontend.sh
bench gesture GESTURE_INPUTS=ten bash benches/gesture.sh
bench matcher bash benches/matcher.sh 100000 300 uniform
bench live LIVE_PARTS=latency LIVE_MINUTES=2 bash benches/live.sh
bench corpus bash benches/corpus.sh
bench motion bash benches/motion.sh
bench db_sync bash benches/db_sync.sh
bench memory bash benches/memory.sh
python3 - "$records" "$out" "$(($(date +%s) - start))" "${1:-}" "${failed[@]}" <<'PY'
import json, os, platform, subprocess, sys, time
records, out, seconds, docs, failed = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4] == "--docs", sys.argv[5:]
rows = [json.loads(line) for line in open(records) if line.strip()]
git = lambda *a: subprocess.run(["git", *a], capture_output=True, text=True).stdout.strip()
cpu = next((l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo") if l.startswith("model name")), platform.machine())
report = {
    "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
    "commit": git("rev-parse", "--short", "HEAD") + ("-dirty" if git("status", "--porcelain", "--untracked-files=no") else ""),
    "machine": {"cpus": os.cpu_count(), "cpu": cpu, "load_average": os.getloadavg()},
    "seconds": seconds,
    "failed": failed,
    "rows": rows,
}
with open(f"{out}/report.json", "w") as f:
    json.dump(report, f, indent=1, ensure_ascii=False)
met = {True: "yes", False: "**no**", None: "–"}
ratio = lambda r: "–" if r is None else f"{r:g}"
lines = [
    f"Measured {report['date']} at `{report['commit']}` on {os.cpu_count()} cores ({cpu}), load {report['machine']['load_average'][0]:.2f} at the end; "
    f"`bash benches/anchors.sh` took {seconds // 60} min {seconds % 60} s.",
    "",
    "| figure | ggflow | anchor | anchor's figure | ratio | target | met |",
    "|---|---|---|---|---|---|---|",
]
lines += [f"| {r['figure']} | {r['ggflow']} | {r['anchor_name']} | {r['anchor']} | {ratio(r['ratio'])} | {r['target']} | {met[r['met']]} |" for r in rows]
if failed:
    lines += ["", "Benchmarks that failed (their output is in target/bench/logs/): " + ", ".join(failed)]
table = "\n".join(lines) + "\n"
open(f"{out}/report.md", "w").write(table)
print(table)
if docs:
    head = ("# Benchmarks against their anchors\n\n"
            "Every headline benchmark beside its anchor (a reference tool run on the same files in the same run, or the\n"
            "target where no tool exists), from one run of `bash benches/anchors.sh --docs`. Each row's benchmark\n"
            "(`benches/`) and its document give the detail: docs/fidelity.md (front end), docs/gesture.md (speech to\n"
            "BVH, matcher), docs/live.md, docs/corpus.md, docs/motion.md, docs/reliability.md (memory). Ratios are as\n"
            "each target reads them.\n\n")
    open("docs/anchors.md", "w").write(head + table)
PY
[ ${#failed[@]} -eq 0 ]
