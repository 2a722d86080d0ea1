#!/usr/bin/env python3
"""Live against offline on every WAV of the data: graphs/live.ron at several lookaheads (run on
the WAV, unpaced: the output does not depend on pacing) against graphs/offline.ron.

Per lookahead, pooled over the files:
- anchors: share of offline gestures whose slot anchor a live gesture reproduces within ±100 ms
- rate: live gestures per minute / offline gestures per minute
- beat alignment (`ggflow eval --audio`): largest |live − offline| over the files, and the mean
- wrist velocity median (`ggflow eval`): live / offline, the range over the files
- slots matched: the share of live slots that got a stroke (matcher and synthesis), and the
  placed stroke durations (median, 90th percentile) against offline.

With --oracle, a diagnostic: the live graph with `pitch_peaks`' prominence fixed, per file, to the
threshold the offline calibration finds on the whole file (which a live run cannot know; read off
the "offline thr" column of `cargo run --release -p ggflow-timing --example live_peaks`, to 0.1 Hz).
It separates what the running calibration costs from what the bounded decisions cost. Files the
example skips (too few voiced frames) are left out.

Usage: python3 benches/live_agreement.py [--lookaheads 250,500,1000] [--ggflow target/release/ggflow] [--oracle]
"""
import argparse
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def data_wavs():
    data = Path(os.environ.get("GGFLOW_DATA", ROOT.parent / "shared" / "data"))
    if not data.is_dir():
        sys.exit(f"no data at {data} (set GGFLOW_DATA)")
    return sorted(p for p in data.rglob("*.wav") if "bad-inputs" not in p.parts)


def run(cmd):
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit(f"{' '.join(map(str, cmd))} failed:\n{r.stderr}")
    return r


def timeline(bvh):
    t = json.loads(Path(str(bvh)[: -len(".bvh")] + ".timeline.json").read_text())
    return t["gestures"]


def evaluate(ggflow, bvh, wav):
    r = run([ggflow, "eval", bvh, "--audio", wav, "--json"])
    doc = json.loads(r.stdout)
    return doc["beat_alignment"], doc["velocity_median"], doc["speech_beats"]


def percentile(xs, q):
    if not xs:
        return float("nan")
    xs = sorted(xs)
    k = (len(xs) - 1) * q
    f = int(k)
    c = min(f + 1, len(xs) - 1)
    return xs[f] + (xs[c] - xs[f]) * (k - f)


def offline_thresholds():
    """Per WAV stem, the whole-file prominence threshold of the offline calibration (Hz)."""
    r = run(["cargo", "run", "--release", "--quiet", "-p", "ggflow-timing", "--example", "live_peaks"])
    out, table = {}, False
    for line in r.stdout.splitlines():
        if line.startswith("| file | s | offline thr"):
            table = True
        elif table and line.startswith("| ") and not line.startswith("|---"):
            cells = [c.strip() for c in line.strip("|").split("|")]
            out[Path(cells[0]).stem] = float(cells[2])
        elif table and not line.startswith("|"):
            break
    return out


def oracle_graph(work, threshold):
    """graphs/live.ron with pitch_peaks' prominence fixed (0.05 Hz below the printed threshold,
    so that the peak at the threshold is kept, as the calibration keeps it)."""
    src = (ROOT / "graphs" / "live.ron").read_text()
    anchor = 'kind: "pitch_peaks", params: ('
    if anchor not in src:
        sys.exit("graphs/live.ron has no pitch_peaks node to fix")
    g = work / f"oracle-{threshold}.ron"
    g.write_text(src.replace(anchor, f"{anchor}prominence: {threshold - 0.05}, "))
    return g


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--lookaheads", default="250,500,1000")
    ap.add_argument("--ggflow", default=str(ROOT / "target" / "release" / "ggflow"))
    ap.add_argument("--oracle", action="store_true", help="fix the live prominence to the offline whole-file threshold")
    args = ap.parse_args()
    lookaheads = [int(x) for x in args.lookaheads.split(",")]
    wavs = data_wavs()
    work = Path(tempfile.mkdtemp())
    graph = {wav: ROOT / "graphs" / "live.ron" for wav in wavs}
    if args.oracle:
        thresholds = offline_thresholds()
        wavs = [w for w in wavs if w.stem in thresholds]
        graph = {wav: oracle_graph(work, thresholds[wav.stem]) for wav in wavs}
        print("oracle: pitch_peaks' prominence fixed to the offline whole-file threshold of each file\n")
    offline = {}
    for wav in wavs:
        out = work / f"{wav.stem}.offline.bvh"
        run([args.ggflow, "run", "-q", "graphs/offline.ron", "-i", wav, "-o", out])
        g = timeline(out)
        ba, vel, beats = evaluate(args.ggflow, out, wav)
        frames = int(re.search(r"Frames:\s*(\d+)", out.read_text()).group(1))
        offline[wav] = dict(anchors=[e["slot"]["anchor_s"] for e in g], durations=[e["duration_s"] for e in g], ba=ba, vel=vel, beats=beats, seconds=frames / 30.0)
    print(f"{len(wavs)} WAVs, {sum(o['seconds'] for o in offline.values()):.1f} s of speech; offline: "
          f"{sum(len(o['anchors']) for o in offline.values())} gestures\n")
    beats = sum(o["beats"] for o in offline.values())
    pooled_off = sum(o["ba"] * o["beats"] for o in offline.values()) / max(beats, 1)
    print(f"offline beat alignment pooled over the files' speech beats: {pooled_off:.3f}\n")
    print("| lookahead | anchors within ±100 ms | gesture rate live/offline | beat alignment pooled (Δ) | beat alignment per file |Δ| max (mean) | wrist velocity median live/offline (range) | slots matched | stroke duration median / p90 live (offline) |")
    print("|---|---|---|---|---|---|---|---|")
    for la in lookaheads:
        hit = total = 0
        n_live = n_off = 0
        ba_diffs, vel_ratios, durations, slots, placed, pooled = [], [], [], 0, 0, 0.0
        for wav in wavs:
            out = work / f"{wav.stem}.live{la}.bvh"
            r = run([args.ggflow, "run", "-q", graph[wav], "-i", wav, "-o", out, "--arg", f"lookahead_ms={la}"])
            g = timeline(out)
            anchors = [e["slot"]["anchor_s"] for e in g]
            off = offline[wav]
            total += len(off["anchors"])
            hit += sum(1 for a in off["anchors"] if any(abs(a - b) <= 0.1 for b in anchors))
            n_live += len(anchors)
            n_off += len(off["anchors"])
            durations += [e["duration_s"] for e in g]
            ba, vel, _ = evaluate(args.ggflow, out, wav)
            ba_diffs.append(abs(ba - off["ba"]))
            pooled += ba * off["beats"] / max(beats, 1)
            if off["vel"] > 0:
                vel_ratios.append(vel / off["vel"])
            m = re.search(r"rank_matcher: (\d+) of (\d+) slots", r.stderr)
            if m:
                slots += int(m.group(2))
                placed += int(m.group(2)) - int(m.group(1))
            d = re.search(r"transition_synth: (\d+) gestures? did not fit", r.stderr)
            if d:
                placed -= int(d.group(1))
        seen = slots if slots else n_live
        matched = (n_live / seen) if seen else float("nan")
        off_d = [d for o in offline.values() for d in o["durations"]]
        print(f"| {la} ms | {100 * hit / max(total, 1):.1f} % ({hit}/{total}) | {n_live / max(n_off, 1):.3f} ({n_live}/{n_off}) "
              f"| {pooled:.3f} ({pooled - pooled_off:+.3f}) | {max(ba_diffs):.3f} ({statistics.mean(ba_diffs):.3f}) "
              f"| {statistics.median(vel_ratios):.3f} ({min(vel_ratios):.2f}–{max(vel_ratios):.2f}) "
              f"| {100 * matched:.1f} % ({n_live}/{seen}) "
              f"| {percentile(durations, 0.5):.2f} / {percentile(durations, 0.9):.2f} s ({percentile(off_d, 0.5):.2f} / {percentile(off_d, 0.9):.2f} s) |")


if __name__ == "__main__":
    main()
