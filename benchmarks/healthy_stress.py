"""Healthy machines louder than the emulated rigs: what a trained diagnoser calls them.

``emulated_rig.py`` draws each healthy recording's background from fixed ranges (a sound bearing's
ball-pass modulation 0-5 % deep; once-per-revolution rub on 30 % of recordings at 0.2-1 x the floor's
RMS). A user's healthy machine may carry more of either. This writes healthy recordings of an emulated
rig (its bearing, rates and speeds; three recordings per speed) with one part pushed past those ranges
and everything else as the rig draws it, imports them, and prints per level what the envelope reading
(``signatures``) and the model of ``--run`` (``evaluate``, its defaults) call them:

- ``--part ball_pass``: the floor modulated at BPFO by ``--levels`` (depths), as a sound bearing's varying
  compliance does: a line at BPFO and few harmonics, no impacts.
- ``--part rub``: impacts once per revolution at ``--levels`` x the recording's RMS, ringing the rig's
  structural modes, the intervals random by ``--jitter`` (RMS fraction of a turn, cumulative as
  ``emulated_rig._times`` draws them; 0: locked to the shaft's angle): a comb at every shaft order, which on
  a bearing whose fault orders lie near whole orders (the UER204's BPFI 4.92) is what a fault's lines look like.

Usage: python benchmarks/healthy_stress.py --rig uer204 --run out/emulated_rig_uer204/run --part rub
       [--levels 0.5,2,5] [--jitter 0.002] [--work out/healthy_stress] [--results healthy_stress_<rig>_<part>]
"""

from __future__ import annotations

import argparse
import shutil
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
PER_SPEED = 3
SEED = 50000  # the recordings' seeds: SEED + i, away from emulated_rig's draws (seed x 1000 + 100 x rig)


def stressed(rig, part: str, level: float, jitter: float, rpm: float, seed: int) -> np.ndarray:
    """One healthy recording of ``rig`` at ``rpm`` with ``part`` pushed to ``level`` (m/s^2 samples)."""
    import emulated_rig as er

    if part == "ball_pass":  # the rest of the draw unchanged
        return er.recording(rig, "normal", rpm, seed, ball_pass_depth=(level, level))[0]
    x, fr = er.recording(rig, "normal", rpm, seed, omit=("rub",))
    rng = np.random.default_rng([seed, 7])
    n = len(x)
    t = np.arange(n) / rig.fs_hz
    times = er._Shaft(fr, 0.0, t, er.SECONDS).at(er._times(fr, jitter, er.SECONDS, rng))
    peaks = level * float(np.std(x)) * (1 + 0.2 * rng.standard_normal(times.size))
    return (x + er.ring(er._train(times, peaks, n, rig.fs_hz), er.structural_modes(rng, rig.fs_hz))).astype(np.float32)


def main(argv=None) -> int:
    import rotorfault as rf
    from emulated_rig import RIGS

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--rig", choices=sorted(r for r, v in RIGS.items() if v.snapshot_s is None), default="uer204")
    ap.add_argument("--run", required=True, help="a trained run (emulated_rig.py's <work>/run)")
    ap.add_argument("--part", choices=("ball_pass", "rub"), default="rub")
    ap.add_argument("--levels", default=None, help="comma-separated (default ball_pass 0.05,0.15,0.3,0.5; rub 0.5,2,5)")
    ap.add_argument("--jitter", type=float, default=0.002, help="rub: RMS fraction of a turn (default 0.002)")
    ap.add_argument("--work", default=str(REPO / "out" / "healthy_stress"))
    ap.add_argument("--results", default=None, help="results name (default healthy_stress_<rig>_<part>)")
    args = ap.parse_args(argv)
    rig = RIGS[args.rig]
    try:
        levels = [float(v) for v in (args.levels or ("0.05,0.15,0.3,0.5" if args.part == "ball_pass" else
                                                     "0.5,2,5")).split(",")]
    except ValueError:
        raise SystemExit(f"--levels must be comma-separated numbers, got {args.levels!r}") from None
    if not all(v >= 0 for v in levels) or not 0 <= args.jitter < 0.5:
        raise SystemExit("--levels must be >= 0 and --jitter in [0, 0.5)")
    if not (Path(args.run) / "config.json").is_file():
        raise SystemExit(f"{args.run}: not a trained run (no config.json)")
    root = Path(args.work) / f"{rig.name}_{args.part}"
    bearing = (f'bearing = "{rig.bearing}"' if rig.bearing else
               "bearing = { " + ", ".join(f"{k} = {v}" for k, v in rig.bearing_table().items()) + " }")
    what = ("ball-pass depth" if args.part == "ball_pass" else
            f"rub peak / recording RMS (jitter {args.jitter:g} of a turn)")
    intro = (f"Run: `{args.run}`. Per level, {PER_SPEED * len(rig.speeds_rpm)} healthy recordings at "
             f"{', '.join(map(str, rig.speeds_rpm))} rpm; per recording the envelope reading's verdict (and its "
             "outer-race line score) and the share of windows the model calls faulty (and the class most called).")
    head = (f"| {what} | reading: recordings called faulty | recordings: reading verdict (outer score): share "
            "called faulty by the model | model: recordings over 5 % |")
    lines = [f"# Healthy {rig.name} recordings, {what} pushed (benchmarks/healthy_stress.py)", "", intro, "",
             head, "|---|---|---|---|"]
    for level in levels:
        f = root / f"level_{level:g}"
        if f.exists():
            shutil.rmtree(f)
        f.mkdir(parents=True)
        manifest = ["[defaults]", 'format = "npy"', f"fs_hz = {rig.fs_hz:g}", 'units = "m/s2"', bearing]
        for i, rpm in enumerate(r for r in rig.speeds_rpm for _ in range(PER_SPEED)):
            np.save(f / f"normal_{rpm}_{i}.npy", stressed(rig, args.part, level, args.jitter, rpm, SEED + i))
            manifest += ["[[recording]]", f'path = "normal_{rpm}_{i}.npy"', 'label = "normal"', f"rpm = {rpm}"]
        (f / "rig.toml").write_text("\n".join(manifest) + "\n")
        rf.import_rig(f / "rig.toml", f / "real", fs=rig.import_fs_hz, overwrite=True)
        reading = rf.signatures(f / "real", labels="location")
        report = rf.evaluate(args.run, f / "real", f / "report.json")
        votes = {v["recording"]: v["predicted"] for v in report["per_recording"]["votes"]}
        cells, over = [], 0
        for r in reading["per_recording"]:
            calls = votes[r["recording"]]
            share = 1 - calls.get("normal", 0) / sum(calls.values())
            top = max((k for k in calls if k != "normal"), key=calls.get, default=None)
            over += share > 0.05
            cells.append(f"{r['verdict']} ({r['scores']['outer']:.1f}): {share:.0%}" + (f" {top}" if share else ""))
        faulty = sum(r["verdict"] != "normal" for r in reading["per_recording"])
        lines.append(f"| {level:g} | {faulty} of {len(cells)} | {'; '.join(cells)} | {over} of {len(cells)} |")
        print(lines[-1], flush=True)
    out = HERE / "results" / f"{args.results or f'healthy_stress_{rig.name}_{args.part}'}.md"
    out.write_text("\n".join(lines) + "\n")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
