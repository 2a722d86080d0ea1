#!/usr/bin/env python3
"""Motion that looks alive (docs/gesture.md): the kinematic measures and Beat Consistency of
`ggflow eval --json` for the system and its baselines, without and with the idle layer and the
secondary beats (accents), on the
ZeroEGGS take against the real take (embedded default library, and a database that does not
contain the take: the GENEA 2023 sample), and on the two BEAT takes (absolute figures).

    python3 benches/alive.py            # needs target/release/ggflow and GGFLOW_DATA
"""
import json
import os
import subprocess
import sys
import tempfile

root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ggflow = os.path.join(root, "target/release/ggflow")
data = os.environ.get("GGFLOW_DATA", os.path.join(root, "../shared/data"))
zeggs = os.path.join(data, "paired/zeggs-067/067_Speech_2_x_1_0")
beat = [os.path.join(data, "speech/beat-scott", n) for n in ("2_scott_0_1_1.wav", "2_scott_0_2_2.wav")]
if not os.path.exists(zeggs + ".wav"):
    sys.exit(f"no ZeroEGGS take under {data} (set GGFLOW_DATA)")


def run(*args):
    out = subprocess.run([ggflow, *args], cwd=root, capture_output=True, text=True)
    if out.returncode != 0:
        sys.exit(f"ggflow {' '.join(args)}: {out.stderr}")
    return out.stdout


def evaluate(bvh, wav, reference=None):
    args = ["eval", bvh, "--audio", wav, "--json"]
    if reference:
        args += ["--reference", reference]
    return json.loads(run(*args))


def row(name, r, group="arms", ref=False):
    g = r["reference_" + group] if ref else r[group]
    vel = r["reference_velocity_median"] if ref else r["velocity_median"]
    ba = r["reference_beat_alignment"] if ref else r["beat_alignment"]
    f = lambda v, d: "-" if v is None else f"{v:.{d}f}"
    return (
        f"| {name} | {f(100 * g['frozen_share'], 1)} % | {f(g['mean_speed'], 3)} | {f(g['mean_acceleration'], 2)} "
        f"| {f(g['mean_jerk'], 1)} | {f(g['beat_rate'], 2)} | {f(g['bc'], 3)} | {f(g['bc_above_chance'], 3)} "
        f"| {f(ba, 3)} | {f(vel, 3)} |"
    )


header = (
    "| motion | arms frozen | arm speed (m/s) | acceleration (m/s²) | jerk (m/s³) | kinematic beats (/joint/s) "
    "| BC | BC above chance | beat alignment | wrist velocity median (m/s) |\n|---|---|---|---|---|---|---|---|---|---|"
)

with tempfile.TemporaryDirectory() as tmp:
    genea_db = os.path.join(tmp, "genea.safetensors")
    run("db", "build", os.path.join(data, "motion/genea2023"), "-o", genea_db)
    layers = [("0", "0", "neither (before)"), ("1", "0", "idle layer"), ("1", "1", "idle layer and accents (default)")]
    graphs = [("full system", "offline.ron"), ("unmatched", "baseline-unmatched.ron"), ("random", "baseline-random.ron")]
    for db_name, db in [("embedded default library", "default"), ("GENEA 2023 sample database (19 strokes, not the take)", genea_db)]:
        print(f"\n**{db_name}**, on the ZeroEGGS take's speech, against the real take\n")
        print(header)
        last = None
        for name, graph in graphs:
            for idle, accents, what in layers:
                out = os.path.join(tmp, f"{graph}.{idle}.{accents}.bvh")
                run("run", "-q", f"graphs/{graph}", "-i", zeggs + ".wav", "-o", out, "--arg", f"db={db}",
                    "--arg", f"idle={idle}", "--arg", f"accents={accents}")
                last = evaluate(out, zeggs + ".wav", zeggs + ".bvh")
                print(row(f"{name}, {what}", last))
        print(row("the real take", last, ref=True))
    print("\n**The two BEAT takes** (no reference motion: absolute figures, embedded default, idle layer and accents on)\n")
    print(header)
    for wav in beat:
        for name, graph in graphs:
            out = os.path.join(tmp, f"beat.{graph}.bvh")
            run("run", "-q", f"graphs/{graph}", "-i", wav, "-o", out)
            print(row(f"{os.path.basename(wav)}: {name}", evaluate(out, wav)))
