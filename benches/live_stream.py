#!/usr/bin/env python3
"""Runs `ggflow run graphs/live.ron -o -` and reads its JSON lines as a client would.

Subcommands:
  long WAV MINUTES         write a WAV of MINUTES minutes: the data's and the fixtures' speech, repeated
  lateness WAV [ARGS...]   paced replay: how late each pose and gesture message arrives against its
                           due time (input time + lookahead), taking the process start as input
                           time 0 (pacing starts later, so the lateness is over-estimated)
  memory WAV T1 T2 ...     unpaced: the process's resident memory when the stream passes T1, T2 s
"""
import json
import os
import subprocess
import sys
import time
import wave
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
GGFLOW = os.environ.get("GGFLOW", str(ROOT / "target" / "release" / "ggflow"))


def speech_clips():
    data = Path(os.environ.get("GGFLOW_DATA", ROOT.parent / "shared" / "data"))
    clips = sorted((data / "speech").rglob("*.wav")) + sorted((data / "paired").rglob("*.wav")) if data.is_dir() else []
    clips += sorted((ROOT / "tests" / "fixtures").glob("*.wav"))
    out = []
    for c in clips:
        try:
            with wave.open(str(c)) as w:
                if w.getnchannels() == 1 and w.getsampwidth() == 2 and w.getframerate() == 16000:
                    out.append(w.readframes(w.getnframes()))
        except wave.Error:
            pass  # float WAVs: the 16-bit clips are enough
    return out


def long_wav(path, minutes):
    clips = speech_clips()
    need = int(minutes * 60 * 16000) * 2
    with wave.open(path, "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(16000)
        written = 0
        while written < need:
            for c in clips:
                part = c[: need - written]
                w.writeframes(part)
                written += len(part)
                if written >= need:
                    break


def rss_kb(pid):
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    return -1


def lateness(wav, extra):
    lookahead = 0.5
    for a in extra:
        if a.startswith("lookahead_ms="):
            lookahead = float(a.split("=", 1)[1]) / 1000
    args = [GGFLOW, "run", "graphs/live.ron", "-i", wav, "--realtime", "-o", "-"]
    for a in extra:
        args += ["--arg", a]
    start = time.monotonic()
    p = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=ROOT)
    late = []
    gestures = 0
    for line in p.stdout:
        now = time.monotonic() - start
        m = json.loads(line)
        if m["type"] == "pose":
            late.append(now - (m["t"] + lookahead))
        elif m["type"] == "gesture":
            gestures += 1
    err = p.stderr.read().decode()
    p.wait()
    if p.returncode != 0:
        sys.exit(err)
    late.sort()
    q = lambda f: late[min(len(late) - 1, int(f * len(late)))]
    print(f"poses {len(late)}, gestures {gestures}; lateness against input time + {lookahead * 1000:.0f} ms "
          f"(from process start): p50 {q(0.5) * 1000:.1f} ms, p99 {q(0.99) * 1000:.1f} ms, max {late[-1] * 1000:.1f} ms "
          f"(one output frame = 33.3 ms)")
    for line in err.splitlines():
        if "end-to-end" in line or "live_sink" in line or "drops" in line or "node " in line:
            print("  " + line.strip())


def memory(wav, marks):
    marks = sorted(float(m) for m in marks)
    p = subprocess.Popen([GGFLOW, "run", "-q", "graphs/live.ron", "-i", wav, "-o", "-"], stdout=subprocess.PIPE, cwd=ROOT)
    seen = {}
    for line in p.stdout:
        if not marks:
            continue
        if b'"pose"' not in line:
            continue
        t = json.loads(line)["t"]
        while marks and t >= marks[0]:
            seen[marks.pop(0)] = rss_kb(p.pid)
    p.wait()
    for t, kb in sorted(seen.items()):
        print(f"RSS at {t / 60:.0f} min of input: {kb / 1024:.1f} MB")
    values = list(seen.values())
    if len(values) >= 2:
        print(f"last / first: {values[-1] / values[0]:.3f}")


if __name__ == "__main__":
    cmd, rest = sys.argv[1], sys.argv[2:]
    if cmd == "long":
        long_wav(rest[0], float(rest[1]))
    elif cmd == "lateness":
        lateness(rest[0], rest[1:])
    elif cmd == "memory":
        memory(rest[0], rest[1:])
    else:
        sys.exit(__doc__)
