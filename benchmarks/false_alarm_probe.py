"""False-alarm probe: a real healthy recording with a sound bearing's ball-pass line added.

Issue 13's unseen rig called a healthy 1200 rpm recording outer race in 8 of 8 windows: it shows
a small ball-pass line (4.8 times its neighbourhood), as sound bearings do (varying compliance).
This takes the healthy recording of a sim2real target, amplitude-modulates its vibration at BPFO
with depth d (the line a sound bearing's passing balls make), and prints for each depth the
envelope reading's BPFO score and the share of windows each trained model calls faulty.

Then the other end: healthy machines with nothing at any order. ``--noise N`` recordings each of
white, pink and structurally coloured noise (three modes, ``emulated_rig.py``'s), at the healthy
recording's rate, rpm, RMS and length, labelled normal: the share of their windows each model
calls faulty. A diagnoser that calls pure noise a fault has learnt that a window without evidence
may be faulty.

Usage: python benchmarks/false_alarm_probe.py [--work out/sim2real] [--target user_cwru12k]
       [--depths 0,0.05,0.1,0.2,0.3] [--noise 4]   (needs benchmarks/sim2real.py's runs of that target)
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
REPO = HERE.parent


def main(argv=None) -> int:
    import rotorfault as rf
    from rotorfault.datasets.importers import read_rig_manifest, read_signal
    from rotorfault.generator.rig import characteristic_columns

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--work", default=str(REPO / "out" / "sim2real"))
    ap.add_argument("--target", default="user_cwru12k")
    ap.add_argument("--depths", default="0,0.05,0.1,0.2,0.3", help="modulation depths at BPFO")
    ap.add_argument("--noise", type=int, default=4,
                    help="featureless healthy machines: this many recordings of each kind of pure noise (0: none)")
    ap.add_argument("--results", default="false_alarm_probe", help="name of the table in benchmarks/results (.md)")
    args = ap.parse_args(argv)
    d = Path(args.work) / args.target
    runs = sorted(d.glob("run_order_envelope*"))
    if not (d / "rig.toml").is_file() or not runs:
        print(f"{d}: no rig.toml or trained runs: run benchmarks/sim2real.py --targets {args.target} first")
        return 1
    recs, _ = read_rig_manifest(d / "rig.toml")
    healthy = [r for r in recs if r.label == "normal" and not r.stitch]
    if not healthy:
        print(f"{args.target}: no single healthy recording to probe")
        return 1
    r = healthy[0]
    x = read_signal(r)
    bpfo = characteristic_columns(r.bearing, r.rpm)["bpfo_hz"]
    t = np.arange(len(x)) / r.fs_hz
    depths = [float(v) for v in args.depths.split(",")]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        lines = ["[defaults]", f'root = "{tmp}"', 'format = "csv"', f"fs_hz = {r.fs_hz}", f'units = "{r.units}"',
                 f"rpm = {r.rpm}", 'label = "normal"', ""]
        for dep in depths:
            y = x * (1 + dep * np.cos(2 * np.pi * bpfo * t + 0.7))  # the phase is immaterial
            np.savetxt(tmp / f"d{dep:g}.csv", y[:, None], fmt="%.7e")
            lines += ["[[recording]]", f'path = "d{dep:g}.csv"', "column = 0", f'group = "d{dep:g}"', ""]
        noise = featureless(len(x), r.fs_hz, float(np.std(x)), args.noise)
        for name, y in noise.items():
            np.savetxt(tmp / f"{name}.csv", y[:, None], fmt="%.7e")
            # pure noise carries no speed to estimate: the manifest's is the shaft's
            lines += ["[[recording]]", f'path = "{name}.csv"', "column = 0", f'group = "{name}"', "speed_exact = true", ""]
        # the bearing, as the target's manifest names it (a preset name or a table)
        text = "\n".join(lines)
        defaults = (d / "rig.toml").read_text().split("[[recording]]")[0]
        bearing_line = next(ln for ln in defaults.splitlines() if ln.startswith("bearing"))
        (tmp / "rig.toml").write_text(text.replace("[defaults]", "[defaults]\n" + bearing_line, 1))
        rf.import_rig(tmp / "rig.toml", tmp / "real", overwrite=True)
        reading = {p["recording"]: p["scores"]["outer"] for p in rf.signatures(tmp / "real")["per_recording"]}
        faulty = {}
        for run in runs:
            rep = rf.evaluate(run, tmp / "real")
            for v in rep["per_recording"]["votes"]:
                n = sum(v["predicted"].values())
                faulty.setdefault(v["recording"], []).append(1 - v["predicted"].get("normal", 0) / n)
        for dep in depths:
            name = f"d{dep:g}.csv"
            rows.append((dep, reading[name], faulty[name]))
        kinds = {}
        for name in noise:
            kinds.setdefault(name.rsplit("_", 1)[0], []).append(faulty[f"{name}.csv"])
    head = (f"# False-alarm probe: {r.rel} ({args.target}, {r.rpm:g} rpm) with a ball-pass line added\n\n"
            "| modulation depth at BPFO | reading's BPFO score | windows called faulty, per model | mean |\n|---|---|---|---|")
    body = [f"| {dep:g} | {score:.1f} | " + ", ".join(f"{v:.0%}" for v in fa) + f" | {np.mean(fa):.0%} |"
            for dep, score, fa in rows]
    text = "\n".join([head, *body]) + "\n"
    if kinds:
        text += (f"\nFeatureless healthy machines: {args.noise} recordings of each kind of pure noise at the "
                 f"recording's rate, rpm, RMS and length, labelled normal (nothing in them at any order)\n\n"
                 "| noise | windows called faulty, per model (as above): mean over its recordings (worst) | mean |"
                 "\n|---|---|---|\n")
        for kind, per_rec in kinds.items():
            per_model = np.array(per_rec).T  # (models, recordings)
            text += (f"| {kind} | " + ", ".join(f"{m.mean():.0%} ({m.max():.0%})" for m in per_model)
                     + f" | {per_model.mean():.0%} |\n")
    print(text)
    (HERE / "results").mkdir(exist_ok=True)
    (HERE / "results" / f"{args.results}.md").write_text(text)
    return 0


def featureless(n: int, fs: float, rms: float, count: int) -> dict:
    """{name: signal} of ``count`` pure-noise recordings of each kind, ``n`` samples at ``rms``: white,
    pink (1/f power, 1 Hz up) and white through three structural modes (``emulated_rig``'s)."""
    from emulated_rig import ring, structural_modes

    out = {}
    for i in range(count):
        rng = np.random.default_rng(7000 + i)
        f = np.fft.rfftfreq(n, 1 / fs)
        pink = np.fft.irfft(np.fft.rfft(rng.standard_normal(n)) / np.sqrt(np.maximum(f, 1.0)), n)
        for kind, y in (("white", rng.standard_normal(n)), ("pink", pink),
                        ("modal", ring(rng.standard_normal(n), structural_modes(rng, fs)))):
            out[f"{kind}_{i}"] = rms * (y - y.mean()) / y.std()
    return out


if __name__ == "__main__":
    raise SystemExit(main())
