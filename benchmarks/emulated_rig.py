"""An unseen rig that is not our simulator: the user route scored on recordings of another model family.

Every development rig runs at 1500-1800 rpm, and the issue's unseen rigs failed at 600 rpm. No real
low-speed recording is in ``shared/rigdata``, so this writes a rig's recordings from the standard
phenomenological bearing-signal model of the diagnostics literature (McFadden & Smith 1984; Randall &
Antoni 2011, "Rolling element bearing diagnostics - a tutorial"): impulse trains at the kinematic
fault rates with 0.5-2 % random slip, amplitude-modulated by the Stribeck load zone (inner race by
the shaft, ball by the cage), ringing a transfer path of three structural modes, on a healthy
machine's background (shaft harmonics 1x-10x, 2x misalignment, twice-line electrical lines with
shaft sidebands, a coupling or gear tone, a sound bearing's ball-pass modulation, once-per-revolution
rub on some recordings, impulses at random times, structural and sensor noise). No finite elements,
no Hertz contact, no code of the simulator: what a diagnoser trained on the simulator's corpus gets
here is a test of whether it learned the fault signatures or our simulator.

The rig: a 6205 deep-groove bearing (9 balls of 7.94 mm on a 39.04 mm pitch), 10 s recordings at
51.2 kHz imported at 25.6 kHz (``import-rig --fs 25600``), at 600, 900 and 1200 rpm, two recordings
of each class at each speed (one seed each: its own transfer path, levels and background). Impact
amplitude scales with the shaft speed (an impact's momentum, hence its ringing, goes with the rolling
velocity), the background with its square root, the shaft harmonics with its square. The model's
ranges were fixed before the first score was seen (commit order) and are not tuned to it.

The user route, as a user gets it: ``generate configs/rig_25k6.toml --rig cwru_6205 --rpm 600:1200
--classes normal,inner,outer,ball`` (the config's 10 000 windows), ``train`` (its defaults: the
order-envelope input, the ensemble), ``import-rig`` (speed estimated), ``evaluate``. Prints the
balanced accuracy per window on all recordings and on those whose fault the envelope reading
(``signatures``) sees, per speed and per class, and the share of healthy windows called faulty per
recording; writes ``benchmarks/results/<--results>.md``.

Usage: python benchmarks/emulated_rig.py [--work out/emulated_rig] [--windows 10000] [--keep]
       [--seed 0] [--results emulated_rig]
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import time
from pathlib import Path

import numpy as np
from scipy.signal import lfilter

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
FS_HZ = 51200.0
SECONDS = 10.0
SPEEDS_RPM = (600, 900, 1200)
CLASSES = ("normal", "inner", "outer", "ball")
PER_CELL = 2
# 6205 geometry (SKF catalogue): balls, ball diameter, pitch diameter (m), contact angle 0
BALLS, BALL_D_M, PITCH_D_M = 9, 7.94e-3, 39.04e-3
SPEED_REF_HZ = 20.0  # the shaft rate at which the levels below are given (1200 rpm)
# a fault impact's first peak at SPEED_REF_HZ, over the floor's RMS (log-uniform)
PEAK_RANGE = (8.0, 60.0)
# a sound bearing's ball-pass modulation depth of the floor (uniform)
BALL_PASS_DEPTH = (0.0, 0.05)


def fault_orders() -> dict:
    """Kinematic fault frequencies per shaft revolution (no slip): the textbook formulas."""
    g = BALL_D_M / PITCH_D_M
    return {"ftf": 0.5 * (1 - g), "bpfo": 0.5 * BALLS * (1 - g), "bpfi": 0.5 * BALLS * (1 + g),
            "bsf": 0.5 / g * (1 - g * g)}


def _modes(rng, fs: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """Three structural modes (1.5-11 kHz, damping ratio 0.02-0.08, gains 0.3-1) as impulse-invariant
    two-pole resonators, each scaled to a unit first peak."""
    out = []
    for _ in range(3):
        fn = math.exp(rng.uniform(math.log(1500.0), math.log(11000.0)))
        zeta = rng.uniform(0.02, 0.08)
        wn = 2 * math.pi * fn
        r = math.exp(-zeta * wn / fs)
        th = wn * math.sqrt(1 - zeta * zeta) / fs
        # h[n] = g r^(n-1) sin(n th): its first peak is g (r ~ 1 over a quarter period)
        out.append((rng.uniform(0.3, 1.0) * np.array([0.0, math.sin(th)]),
                    np.array([1.0, -2 * r * math.cos(th), r * r])))
    return out


def _ring(x: np.ndarray, modes) -> np.ndarray:
    """``x`` (forces as impulses or noise) through the transfer path: the sum of the modes' responses."""
    return sum(lfilter(b, a, x) for b, a in modes)


def _train(times: np.ndarray, amps: np.ndarray, n: int, fs: float) -> np.ndarray:
    """Impulses of ``amps`` at ``times`` (s) on an ``n``-sample grid (nearest sample: 20 us at 51.2 kHz)."""
    x = np.zeros(n)
    k = np.rint(times * fs).astype(int)
    ok = (k >= 0) & (k < n)
    np.add.at(x, k[ok], amps[ok])
    return x


def _times(rate_hz: float, slip: float, seconds: float, rng) -> np.ndarray:
    """Impact times at ``rate_hz`` with each interval randomly ``slip`` (RMS fraction) long or short."""
    n = int(rate_hz * seconds) + 2
    return rng.uniform(0, 1 / rate_hz) + np.cumsum(np.r_[0.0, (1 + slip * rng.standard_normal(n - 1)) / rate_hz])


def _load_zone(angle: np.ndarray, eps: float) -> np.ndarray:
    """Stribeck's load distribution q / q_max at ``angle`` from the load line (load factor ``eps``)."""
    return np.clip(1 - (1 - np.cos(angle)) / (2 * eps), 0.0, None) ** 1.5


def recording(label: str, rpm: float, seed: int, fs: float = FS_HZ, seconds: float = SECONDS) -> np.ndarray:
    """One recording (m/s^2) of a 6205 rig running at about ``rpm`` with fault ``label``."""
    rng = np.random.default_rng(seed)
    n = int(fs * seconds)
    t = np.arange(n) / fs
    fr = rpm / 60.0 * (1 + rng.uniform(-0.01, 0.01))  # the nominal within 1 %
    s = fr / SPEED_REF_HZ
    orders = fault_orders()
    modes = _modes(rng, fs)
    sigma_b = math.exp(rng.uniform(math.log(0.05), math.log(0.5))) * math.sqrt(s)
    floor = _ring(rng.standard_normal(n), modes)
    floor *= sigma_b / floor.std()
    # a sound bearing's ball-pass line: the floor modulated at BPFO (varying compliance)
    floor *= 1 + rng.uniform(*BALL_PASS_DEPTH) * np.cos(2 * np.pi * orders["bpfo"] * fr * t + rng.uniform(0, 2 * np.pi))
    x = floor + math.exp(rng.uniform(math.log(0.01), math.log(0.05))) * rng.standard_normal(n)
    a1 = math.exp(rng.uniform(math.log(0.01), math.log(0.2))) * s * s
    for k in range(1, 11):
        ak = a1 if k == 1 else a1 * (rng.uniform(0.2, 1.2) if k == 2 else rng.uniform(0.05, 0.6))
        x += ak * np.cos(2 * np.pi * k * fr * t + rng.uniform(0, 2 * np.pi))
    line = rng.choice([50.0, 60.0])
    el = rng.uniform(0.0, 0.1)
    for f, a in ((2 * line, el), (2 * line - fr, 0.2 * el), (2 * line + fr, 0.2 * el)):
        x += a * np.cos(2 * np.pi * f * t + rng.uniform(0, 2 * np.pi))
    if rng.random() < 0.5:  # a coupling or gear tone with shaft sidebands
        teeth, g = int(rng.integers(15, 41)), rng.uniform(0.0, 0.2)
        for f, a in ((teeth * fr, g), ((teeth - 1) * fr, 0.3 * g), ((teeth + 1) * fr, 0.3 * g)):
            x += a * np.cos(2 * np.pi * f * t + rng.uniform(0, 2 * np.pi))
    rate = rng.uniform(0.0, 3.0)  # impulses at random times (not periodic at any order)
    k = int(rng.poisson(rate * seconds))
    x += _ring(_train(rng.uniform(0, seconds, k), sigma_b * np.exp(rng.uniform(math.log(0.5), math.log(3.0), k)),
                      n, fs), modes)
    if rng.random() < 0.3:  # once-per-revolution rub
        tr = _times(fr, 0.002, seconds, rng)
        x += _ring(_train(tr, sigma_b * rng.uniform(0.2, 1.0) * (1 + 0.2 * rng.standard_normal(tr.size)), n, fs),
                   modes)
    if label != "normal":
        x += _fault(label, fr, s, sigma_b, orders, modes, n, fs, seconds, rng)
    return x.astype(np.float32)


def _fault(label, fr, s, sigma_b, orders, modes, n, fs, seconds, rng) -> np.ndarray:
    """The fault's impacts, ringing the modes: first peak PEAK_RANGE x the floor's RMS at 1200 rpm, x speed."""
    peak = sigma_b / math.sqrt(s) * math.exp(rng.uniform(*np.log(PEAK_RANGE))) * s
    slip = rng.uniform(0.005, 0.02)
    eps = rng.uniform(0.3, 0.6)
    creep = 1 - rng.uniform(0.0, 0.02)  # the cage's mean lag behind kinematics
    if label == "outer":
        tk = _times(orders["bpfo"] * fr * creep, slip, seconds, rng)
        amp = peak * (1 + 0.1 * rng.standard_normal(tk.size))
    elif label == "inner":
        tk = _times(orders["bpfi"] * fr, slip, seconds, rng)
        amp = peak * _load_zone(2 * np.pi * fr * tk + rng.uniform(0, 2 * np.pi), eps) \
            * (1 + 0.1 * rng.standard_normal(tk.size))
    else:  # ball: strikes both races, at twice the spin rate, carried round the load zone by the cage
        tk = _times(2 * orders["bsf"] * fr * creep, slip, seconds, rng)
        race = np.where(np.arange(tk.size) % 2 == 0, 1.0, rng.uniform(0.3, 0.8))
        amp = peak * race * _load_zone(2 * np.pi * orders["ftf"] * creep * fr * tk + rng.uniform(0, 2 * np.pi),
                                       eps) * (1 + 0.3 * rng.standard_normal(tk.size))
    return _ring(_train(tk, amp, n, fs), modes)


def write_rig(folder: Path, seed: int) -> Path:
    """The recordings (``.npy``, m/s^2) and their rig manifest in ``folder``; returns the manifest."""
    folder.mkdir(parents=True, exist_ok=True)
    lines = ["# an emulated 6205 rig (benchmarks/emulated_rig.py): not our simulator's model", "[defaults]",
             'format = "npy"', f"fs_hz = {FS_HZ:g}", 'units = "m/s2"', 'bearing = "cwru_6205"']
    for i, (rpm, label, k) in enumerate((r, c, k) for r in SPEEDS_RPM for c in CLASSES for k in range(PER_CELL)):
        name = f"{label}_{rpm}_{k}"
        np.save(folder / f"{name}.npy", recording(label, rpm, seed=seed * 1000 + i))
        lines += ["", "[[recording]]", f'path = "{name}.npy"', f'label = "{label}"', f"rpm = {rpm}",
                  f'group = "{name}"']
    manifest = folder / "rig.toml"
    manifest.write_text("\n".join(lines) + "\n")
    return manifest


def main(argv=None) -> None:
    import rotorfault as rf
    from rotorfault.generator.storage import manifest_path
    from sim2real import _reading, _seen, _window_tables

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--work", default="out/emulated_rig")
    ap.add_argument("--windows", type=int, default=None, help="corpus windows (default: the config's)")
    ap.add_argument("--seed", type=int, default=0, help="the emulated rig's seed")
    ap.add_argument("--keep", action="store_true", help="reuse the rig, corpus and model already in --work")
    ap.add_argument("--results", default="emulated_rig")
    args = ap.parse_args(argv)
    work = Path(args.work)
    real, corpus, run = work / "real", work / "corpus", work / "run"
    t0 = time.perf_counter()
    if not (args.keep and manifest_path(real).exists()):
        manifest = write_rig(work / "rig", args.seed)
        rf.import_rig(manifest, real, fs=25600.0, overwrite=True)
    reading = _reading(real, "location", work)
    over = {"rig": "cwru_6205", "rpm": f"{min(SPEEDS_RPM)}:{max(SPEEDS_RPM)}", "classes": ",".join(CLASSES)}
    if args.windows is not None:
        over["windows"] = args.windows
    if not (args.keep and manifest_path(corpus).exists()):
        if corpus.exists():
            shutil.rmtree(corpus)
        rf.generate("rig_25k6", corpus, **over)
    gen_s = time.perf_counter() - t0
    if not (args.keep and (run / "config.json").is_file()):
        rf.train(corpus, run, log=None, overwrite=True)
    cfg = json.loads((run / "config.json").read_text())
    report = rf.evaluate(run, real, work / "report.json")
    tables = _window_tables(report, reading, real)
    sees = _seen(reading)
    text = _markdown(report, tables, reading, sees, cfg, gen_s)
    out = HERE / "results"
    out.mkdir(exist_ok=True)
    (out / f"{args.results}.md").write_text(text + "\n")
    print(text)


def _markdown(report, tables, reading, sees, cfg, gen_s) -> str:
    """The scores, per speed and class, the reading and the false alarms, as one Markdown block."""
    votes = report["per_recording"]["votes"]
    head = (f"Emulated 6205 rig (benchmarks/emulated_rig.py), {len(votes)} recordings of {SECONDS:g} s at "
            f"{FS_HZ / 1000:g} kHz imported at 25.6 kHz; user route: rig_25k6 --rig cwru_6205 --rpm "
            f"{min(SPEEDS_RPM)}:{max(SPEEDS_RPM)}, {cfg.get('members', 1)} members, trained in "
            f"{cfg.get('train_s', float('nan')):.0f} s (corpus {gen_s:.0f} s).\n\n"
            f"- balanced accuracy per window: **{report['balanced_accuracy']:.3f}** "
            f"(the envelope reading, per window: {reading['window_balanced_accuracy']:.3f}); on the "
            f"{tables['seen_recordings']} recordings the reading sees: "
            f"**{tables['balanced_accuracy_where_reading_sees']:.3f}**\n"
            f"- per-recording vote accuracy {report['per_recording'].get('accuracy', float('nan')):.3f}\n")
    rows = ["| speed (rpm) | balanced accuracy | on the seen recordings (seen) | "
            + " | ".join(f"{c} recall" for c in CLASSES) + " |", "|---" * (3 + len(CLASSES)) + "|"]
    for rpm in SPEEDS_RPM:
        ps = tables["per_speed"].get(f"{rpm:.0f}", {})
        rec = []
        for c in CLASSES:
            vs = [v for v in votes if v["label"] == c and v["recording"].split("_")[1] == str(rpm)]
            n = sum(sum(v["predicted"].values()) for v in vs)
            rec.append(f"{sum(v['predicted'].get(c, 0) for v in vs) / n:.2f}" if n else "-")
        rows.append(f"| {rpm} | {ps.get('balanced_accuracy', float('nan')):.3f} | "
                    f"{ps.get('balanced_accuracy_where_reading_sees', float('nan')):.3f} "
                    f"({ps.get('seen_recordings', 0)}/{ps.get('recordings', 0)}) | " + " | ".join(rec) + " |")
    recs = ["| recording | reading | windows called |", "|---|---|---|"]
    called = {v["recording"]: v["predicted"] for v in votes}
    for r in reading["per_recording"]:
        calls = ", ".join(f"{k} {n}" for k, n in sorted(called.get(r["recording"], {}).items(), key=lambda kv: -kv[1]))
        recs.append(f"| {r['recording']} | {r['verdict']} | {calls} |")
    fa = [h for h in tables["false_alarms"]]
    alarms = (f"\nHealthy windows called faulty: worst recording {max(h['called_faulty'] for h in fa):.1%}, "
              f"mean {sum(h['called_faulty'] for h in fa) / len(fa):.1%} ({len(fa)} recordings)\n") if fa else ""
    return head + "\n" + "\n".join(rows) + "\n" + alarms + "\n" + "\n".join(recs)


if __name__ == "__main__":
    main()
