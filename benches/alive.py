#!/usr/bin/env python3
"""Motion that looks alive (docs/gesture.md): the kinematic measures and Beat Consistency of
`ggflow eval --json` for the system and its baselines, without and with the idle layer and the
secondary beats (accents), on the
ZeroEGGS take against the real take (embedded default library, and a database that does not
contain the take: the GENEA 2023 sample), and on the two BEAT takes (absolute figures).

    python3 benches/alive.py               # needs target/release/ggflow and GGFLOW_DATA
    python3 benches/alive.py --variants 16 # the same measures on 16 draws of the library's design
    python3 benches/alive.py --variants 16 --arg accents=0   # ... with a graph argument changed

With `--variants N` it measures the full system and the random baseline (idle layer and accents
on) with variants 0..N-1 of the embedded library (`variant_database`: the same design, other
random strokes; variant 0 is the library itself) and prints, per target of issue 19, the mean,
the range and the share of variants that meet it: how much of a figure is the design and how
much the draw.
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


def variants(n, graph_args):
    """Issue 19's targets over `n` draws of the library's design (see the module docs)."""
    real = None
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for v in range(n):
            db = os.path.join(tmp, f"variant{v}.safetensors")
            made = subprocess.run(["cargo", "run", "-q", "--release", "-p", "ggflow-library", "--example", "variant",
                                   "--", str(v), db], cwd=root, capture_output=True, text=True)
            if made.returncode != 0:
                sys.exit(f"variant {v}: {made.stderr}")
            r = {}
            for graph in ("offline.ron", "baseline-random.ron"):
                out = os.path.join(tmp, f"{v}.{graph}.bvh")
                run("run", "-q", f"graphs/{graph}", "-i", zeggs + ".wav", "-o", out, "--arg", f"db={db}", *graph_args)
                r[graph] = evaluate(out, zeggs + ".wav", zeggs + ".bvh")
            real = r["offline.ron"]
            a = r["offline.ron"]["arms"]
            rows.append({
                "frozen": 100 * a["frozen_share"], "speed": a["mean_speed"], "acc": a["mean_acceleration"],
                "jerk": a["mean_jerk"], "beats": a["beat_rate"], "bcac": a["bc_above_chance"],
                "ba": r["offline.ron"]["beat_alignment"], "ba_random": r["baseline-random.ron"]["beat_alignment"],
                "vel": r["offline.ron"]["velocity_median"],
            })
    ref = real["reference_arms"]
    ref_vel = real["reference_velocity_median"]
    within = lambda x, y: abs(x / y - 1) <= 0.3
    targets = [
        ("frozen share ≤ 3 %", "frozen", 1, lambda r: r["frozen"] <= 3),
        (f"speed within ±30 % of {ref['mean_speed']:.3f} m/s", "speed", 3, lambda r: within(r["speed"], ref["mean_speed"])),
        (f"acceleration within ±30 % of {ref['mean_acceleration']:.2f} m/s²", "acc", 2,
         lambda r: within(r["acc"], ref["mean_acceleration"])),
        (f"jerk within ±30 % of {ref['mean_jerk']:.1f} m/s³", "jerk", 1, lambda r: within(r["jerk"], ref["mean_jerk"])),
        (f"kinematic beats within ±30 % of {ref['beat_rate']:.2f} /joint/s", "beats", 2,
         lambda r: within(r["beats"], ref["beat_rate"])),
        (f"BC above chance ≥ {ref['bc_above_chance']:.3f}", "bcac", 3, lambda r: r["bcac"] >= ref["bc_above_chance"]),
        ("beat alignment above baseline-random's", "ba", 3, lambda r: r["ba"] > r["ba_random"]),
        (f"wrist velocity median within ±30 % of {ref_vel:.3f} m/s", "vel", 3, lambda r: within(r["vel"], ref_vel)),
    ]
    changed = f", graph arguments {' '.join(graph_args[1::2])}" if graph_args else ""
    print(f"\n**{n} draws of the embedded library's design** (variants 0–{n - 1}; variant 0 is the library), "
          f"full system and random baseline with their default arguments{changed}, "
          "on the ZeroEGGS take against the real take\n")
    print("| target | variant 0 | mean | range | variants meeting it |\n|---|---|---|---|---|")
    for name, key, d, ok in targets:
        vals = [r[key] for r in rows]
        met = sum(ok(r) for r in rows)
        print(f"| {name} | {vals[0]:.{d}f} {'✓' if ok(rows[0]) else '✗'} | {sum(vals) / n:.{d}f} "
              f"| {min(vals):.{d}f}–{max(vals):.{d}f} | {met} of {n} |")
    all_met = sum(all(ok(r) for _, _, _, ok in targets) for r in rows)
    print(f"\nVariants meeting every target: {all_met} of {n}.")


if "--variants" in sys.argv:
    i = sys.argv.index("--variants")
    try:
        count = int(sys.argv[i + 1])
    except (IndexError, ValueError):
        sys.exit("--variants needs a count, e.g. --variants 16")
    if count < 1:
        sys.exit("--variants needs a count of at least 1")
    graph_args = []
    for k, a in enumerate(sys.argv):
        if a == "--arg":
            if k + 1 >= len(sys.argv) or "=" not in sys.argv[k + 1]:
                sys.exit("--arg needs NAME=VALUE, e.g. --arg accents=0")
            graph_args += ["--arg", sys.argv[k + 1]]
    variants(count, graph_args)
    sys.exit(0)

with tempfile.TemporaryDirectory() as tmp:
    genea_db = os.path.join(tmp, "genea.safetensors")
    run("db", "build", os.path.join(data, "motion/genea2023"), "-o", genea_db)
    layers = [("0", "0", "neither (before)"), ("1", "0", "idle layer"), ("1", "1", "idle layer and accents")]
    # Each graph's own defaults: the random baseline's accents are off (they are timed to the speech).
    defaults = {"offline.ron": ("1", "1"), "baseline-unmatched.ron": ("1", "1"), "baseline-random.ron": ("1", "0")}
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
                default = " (default)" if defaults[graph] == (idle, accents) else ""
                print(row(f"{name}, {what}{default}", last))
        print(row("the real take", last, ref=True))
    print("\n**The two BEAT takes** (no reference motion: absolute figures, embedded default, each graph with its "
          "default arguments: idle layer on, accents on but for the random baseline's)\n")
    print(header)
    for wav in beat:
        for name, graph in graphs:
            out = os.path.join(tmp, f"beat.{graph}.bvh")
            run("run", "-q", f"graphs/{graph}", "-i", wav, "-o", out)
            print(row(f"{os.path.basename(wav)}: {name}", evaluate(out, wav)))
