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

Two rigs, as issue 13's unseen ones (``--rig``): ``6205``, a 6205 deep-groove bearing (9 balls of
7.94 mm on a 39.04 mm pitch), 10 s at 51.2 kHz imported at 25.6 kHz, at 600, 900 and 1200 rpm, the
shaft within 1 % of the nominal; ``uer204``, the UER204 insert bearing's ball set (8 balls of 7.92 mm
on 34.55 mm; BPFO 3.08 and BPFI 4.92 within slip of 3x and 5x), 10 s at 20 kHz imported as recorded,
at nominal 800, 1100 and 1400 rpm with the shaft 0.90-1.08 x the nominal. Two recordings of each
class at each speed (one seed each: its own transfer path, levels and background). And ``pronostia``,
issue 13's run-to-failure platform of the FEMTO kind with other bearings and runs than ``shared/``'s:
PRONOSTIA's 13-ball bearing at 1500, 1650 and 1800 rpm, 25.6 kHz, each run's start (a sound bearing)
and end (an inner, outer or ball fault under a floor raised 1-3 x by wear) as 20 snapshots of 0.1 s
every 10 s, stitched as ``recipes.femto`` imports PRONOSTIA; six runs per speed; its user route is the
shipped ``femto_25k6.toml`` as is and ``train --labels binary``. ``6205_low``: the 6205 rig's bearing
and rates at 300, 600 and 900 rpm (the issue's low speeds; 10 s is 50 revolutions at 300 rpm, three
windows of 16). ``6203_fast``: a bearing of no preset (a 6203: 8 balls of 6.747 mm on 28.5 mm), which
the user gives as its geometry (``generate --bearing n_balls=8,...`` on the config's own rig), at
nominal 1800, 2700 and 3600 rpm (induction motors: the shaft 0-4 % slow), recorded, generated and
imported at 12.8 kHz. ``6206_spindle``: a 6206 (no preset: 9 balls of 9.525 mm on 46 mm) at 3000, 4500 and
6000 rpm, the shaft within 1 %, 25.6 kHz recorded and imported. ``6205_drift``: the 6205 rig's recordings with
the shaft's rate ramping by up to +-5 % over each. Impact amplitude
scales with the shaft speed (an impact's momentum, hence its ringing, goes with the rolling
velocity), the background with its square root, the shaft harmonics with its square. The model's
ranges were fixed before the first score was seen (commit order) and are not tuned to it.

The user route, as a user gets it: ``generate configs/rig_25k6.toml --rig <bearing> --rpm <nominal
range> --classes normal,inner,outer,ball`` (the config's 10 000 windows), ``train`` (its defaults: the
order-envelope input, the ensemble), ``import-rig`` (speed estimated), ``evaluate``. Prints the
balanced accuracy per window on all recordings and on those whose fault the envelope reading
(``signatures``) sees, per speed and per class, and the share of healthy windows called faulty per
recording; writes ``benchmarks/results/<--results>.md``.

Usage: python benchmarks/emulated_rig.py [--rig 6205|6205_low|uer204|pronostia|6203_fast|6205_drift|6206_spindle] [--work out/emulated_rig_<rig>]
       [--windows 10000] [--keep] [--seed 0] [--results emulated_rig_<rig>]
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.signal import lfilter

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
SECONDS = 10.0
CLASSES = ("normal", "inner", "outer", "ball")
PER_CELL = 2
SPEED_REF_HZ = 20.0  # the shaft rate at which the levels below are given (1200 rpm)
# a fault impact's first peak at SPEED_REF_HZ, over the floor's RMS (log-uniform)
PEAK_RANGE = (8.0, 60.0)
# a sound bearing's ball-pass modulation depth of the floor (uniform)
BALL_PASS_DEPTH = (0.0, 0.05)


@dataclass(frozen=True)
class EmulatedRig:
    """An emulated rig: its bearing (geometry in m, contact angle 0; ``bearing`` the rig preset a user
    names, or None: a bearing of no preset, which the user gives as its geometry, ``generate
    --bearing``, on the config's own rig), recording rate (Hz) and the rate it is imported at (None:
    as recorded), nominal speeds (rpm) and how far the shaft runs from them (fractions, uniform: a
    motor set-point's slip or a belt ratio)."""

    name: str
    bearing: str | None
    balls: int
    ball_d_m: float
    pitch_d_m: float
    fs_hz: float
    import_fs_hz: float | None
    speeds_rpm: tuple
    shaft_off: tuple
    # a run-to-failure platform: each run's start and end segments as SNAPSHOTS snapshots of this
    # many seconds every INTERVAL_S, stitched (None: continuous recordings of SECONDS)
    snapshot_s: float | None = None
    config: str = "rig_25k6"  # the corpus config a user of this rig takes
    labels: str = "location"  # train's label scheme
    told: bool = True  # the user tells generate the rig's bearing, speed range and classes
    generate_fs_hz: float | None = None  # the rate the user generates at (None: the config's)
    # the shaft's drift over a recording: its rate ramps linearly by this fraction of its mean from
    # start to end (uniform in +-drift, its own draw: a recording's other draws are unchanged), as a
    # motor's speed follows a changing load; 0: constant
    drift: float = 0.0
    recordings_of: str | None = None  # another rig whose recordings these are (the same seeds), drifted

    def bearing_table(self) -> dict:
        """The bearing as a user writes it (``[rig.bearing]`` keys, mm)."""
        return {"n_balls": self.balls, "ball_diameter_mm": round(self.ball_d_m * 1e3, 4),
                "pitch_diameter_mm": round(self.pitch_d_m * 1e3, 4)}

    def told_route(self) -> dict:
        """``generate``'s overrides a user of this rig gives: the bearing (a preset's rig, or the
        geometry on the config's rig), the nominal speed range, the classes, the rate."""
        if not self.told:
            return {}
        over = {"rig": self.bearing} if self.bearing else {"bearing": self.bearing_table()}
        over |= {"rpm": f"{min(self.speeds_rpm)}:{max(self.speeds_rpm)}", "classes": ",".join(CLASSES)}
        return over | ({"fs": self.generate_fs_hz} if self.generate_fs_hz else {})


RIGS = {
    # issue 13's two 6205 rigs: 51.2 kHz resampled to 25.6 kHz, speeds as told (SKF 6205 geometry)
    "6205": EmulatedRig("6205", "cwru_6205", 9, 7.94e-3, 39.04e-3, 51200.0, 25600.0, (600, 900, 1200),
                        (-0.01, 0.01)),
    # issue 13's 20 kHz insert-bearing rig (UER204 ball set), its shaft 0.90-1.08 x the nominal
    "uer204": EmulatedRig("uer204", "xjtu_uer204", 8, 7.92e-3, 34.55e-3, 20000.0, None, (800, 1100, 1400),
                          (-0.10, 0.08)),
    # the low speeds (300-900 rpm): the 6205 rig's bearing and rates, a rig of its own draws
    "6205_low": EmulatedRig("6205_low", "cwru_6205", 9, 7.94e-3, 39.04e-3, 51200.0, 25600.0, (300, 600, 900),
                            (-0.01, 0.01)),
    # issue 13's run-to-failure platform of the FEMTO kind, other bearings and runs than shared/'s:
    # PRONOSTIA's bearing and speeds, the shipped femto_25k6.toml as is, train --labels binary
    "pronostia": EmulatedRig("pronostia", "femto", 13, 3.5e-3, 25.6e-3, 25600.0, None, (1500, 1650, 1800),
                             (-0.01, 0.01), snapshot_s=0.1, config="femto_25k6", labels="binary", told=False),
    # a bearing of no preset at high speed on a cheaper logger: a 6203 (8 balls of 6.747 mm on a
    # 28.5 mm pitch), two- and four-pole induction motors (nominal 1800-3600 rpm, the shaft 0-4 %
    # slow: motor slip), 12.8 kHz recorded, imported and generated at that rate
    "6203_fast": EmulatedRig("6203_fast", None, 8, 6.747e-3, 28.5e-3, 12800.0, None, (1800, 2700, 3600),
                             (-0.04, 0.0), generate_fs_hz=12800.0),
    # a spindle at high speed (round 36, the ranges set before its first score): a 6206, a bearing of no
    # preset (9 balls of 9.525 mm on a 46 mm pitch), at 3000, 4500 and 6000 rpm on a drive that holds its
    # speed within 1 %, recorded and imported at 25.6 kHz: the top of the 300-6000 rpm
    "6206_spindle": EmulatedRig("6206_spindle", None, 9, 9.525e-3, 46.0e-3, 25600.0, None, (3000, 4500, 6000),
                                (-0.01, 0.01)),
    # the 6205 rig's recordings (the same draws) with the shaft drifting: its rate ramping by up to
    # +-5 % of its mean from start to end of each 10 s recording (a motor following its load)
    "6205_drift": EmulatedRig("6205_drift", "cwru_6205", 9, 7.94e-3, 39.04e-3, 51200.0, 25600.0, (600, 900, 1200),
                              (-0.01, 0.01), drift=0.05, recordings_of="6205"),
}
# the run-to-failure rig: per speed RUNS_PER_SPEED runs (each fault kind twice), each with a start
# segment (normal) and an end segment (fault) of SNAPSHOTS snapshots, as recipes.femto imports them
SNAPSHOTS = 20
INTERVAL_S = 10.0
FAULT_KINDS = ("inner", "outer", "ball")
RUNS_PER_SPEED = 6
# an end-of-life bearing's distributed wear: its floor raised by this factor (log-uniform), under the
# localized fault's impacts, which keep their height: the lines stand lower than on a new defect
WEAR_GAIN = (1.0, 3.0)


def fault_orders(rig: EmulatedRig) -> dict:
    """Kinematic fault frequencies per shaft revolution (no slip): the textbook formulas."""
    g = rig.ball_d_m / rig.pitch_d_m
    return {"ftf": 0.5 * (1 - g), "bpfo": 0.5 * rig.balls * (1 - g), "bpfi": 0.5 * rig.balls * (1 + g),
            "bsf": 0.5 / g * (1 - g * g)}


def structural_modes(rng, fs: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """Three structural modes (1.5-11 kHz, below 0.4 x the rate; damping ratio 0.02-0.08, gains 0.3-1)
    as impulse-invariant two-pole resonators, each scaled to a unit first peak."""
    out = []
    for _ in range(3):
        fn = math.exp(rng.uniform(math.log(1500.0), math.log(min(11000.0, 0.4 * fs))))
        zeta = rng.uniform(0.02, 0.08)
        wn = 2 * math.pi * fn
        r = math.exp(-zeta * wn / fs)
        th = wn * math.sqrt(1 - zeta * zeta) / fs
        # h[n] = g r^(n-1) sin(n th): its first peak is g (r ~ 1 over a quarter period)
        out.append((rng.uniform(0.3, 1.0) * np.array([0.0, math.sin(th)]),
                    np.array([1.0, -2 * r * math.cos(th), r * r])))
    return out


def ring(x: np.ndarray, modes) -> np.ndarray:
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


class _Shaft:
    """The shaft's angle over a recording: a constant rate ``fr`` (Hz), or one ramping linearly by the
    fraction ``drift`` of it from start to end (mean ``fr``). Angle-locked parts (shaft harmonics, the
    bearing's impacts, rub, a gear's mesh) follow it; mains lines, noise and random impacts do not."""

    def __init__(self, fr: float, drift: float, t: np.ndarray, seconds: float):
        self.fr, self.drift, self.t = fr, drift, t
        # revolutions turned by t: the integral of fr (1 + drift (t / T - 1/2))
        self.rev = fr * (t + drift * (t * t / (2 * seconds) - t / 2)) if drift else None

    def phase(self, order: float) -> np.ndarray:
        """2 pi x (revolutions x ``order``) at every sample (rad)."""
        return 2 * np.pi * order * self.fr * self.t if self.rev is None else 2 * np.pi * order * self.rev

    def at(self, times: np.ndarray) -> np.ndarray:
        """Event times drawn at the constant rate ``fr`` (s) moved to when the drifting shaft has
        turned as far (their angles, and so their orders, kept)."""
        return times if self.rev is None else np.interp(self.fr * times, self.rev, self.t)


def _load_zone(angle: np.ndarray, eps: float) -> np.ndarray:
    """Stribeck's load distribution q / q_max at ``angle`` from the load line (load factor ``eps``)."""
    return np.clip(1 - (1 - np.cos(angle)) / (2 * eps), 0.0, None) ** 1.5


PARTS = ("ball_pass", "sensor", "shaft", "electrical", "tone", "impulses", "rub")


def recording(rig: EmulatedRig, label: str, rpm: float, seed: int, seconds: float = SECONDS,
              omit: tuple = (), floor_gain: float = 1.0,
              ball_pass_depth: tuple = BALL_PASS_DEPTH) -> tuple[np.ndarray, float]:
    """One recording (m/s^2, at ``rig.fs_hz``) of ``rig`` told to run at ``rpm``, with fault ``label``,
    and the shaft rate it ran at (Hz). ``omit``: background PARTS left out (drawn all the same, so
    that the rest of the recording is unchanged), to find which part a diagnoser answers to.
    ``floor_gain``: the structural floor raised by this factor (wear), the other parts unchanged.
    ``ball_pass_depth``: the range a sound bearing's ball-pass modulation depth is drawn from."""
    bad = set(omit) - set(PARTS)
    if bad:
        raise ValueError(f"unknown parts {sorted(bad)} (known: {', '.join(PARTS)})")

    def on(part: str) -> float:
        return 0.0 if part in omit else 1.0

    rng = np.random.default_rng(seed)
    fs = rig.fs_hz
    n = int(fs * seconds)
    t = np.arange(n) / fs
    fr = rpm / 60.0 * (1 + rng.uniform(*rig.shaft_off))
    shaft = _Shaft(fr, rig.drift * np.random.default_rng([seed, 1]).uniform(-1, 1) if rig.drift else 0.0, t, seconds)
    s = fr / SPEED_REF_HZ
    orders = fault_orders(rig)
    modes = structural_modes(rng, fs)
    sigma_b = math.exp(rng.uniform(math.log(0.05), math.log(0.5))) * math.sqrt(s)
    floor = ring(rng.standard_normal(n), modes)
    floor *= floor_gain * sigma_b / floor.std()
    # a sound bearing's ball-pass line: the floor modulated at BPFO (varying compliance)
    floor *= 1 + on("ball_pass") * rng.uniform(*ball_pass_depth) * np.cos(shaft.phase(orders["bpfo"]) + rng.uniform(0, 2 * np.pi))
    x = floor + on("sensor") * math.exp(rng.uniform(math.log(0.01), math.log(0.05))) * rng.standard_normal(n)
    a1 = math.exp(rng.uniform(math.log(0.01), math.log(0.2))) * s * s
    for k in range(1, 11):
        ak = a1 if k == 1 else a1 * (rng.uniform(0.2, 1.2) if k == 2 else rng.uniform(0.05, 0.6))
        x += on("shaft") * ak * np.cos(shaft.phase(k) + rng.uniform(0, 2 * np.pi))
    line = rng.choice([50.0, 60.0])
    el = rng.uniform(0.0, 0.1)
    for f, k, a in ((2 * line, 0, el), (2 * line - fr, -1, 0.2 * el), (2 * line + fr, 1, 0.2 * el)):
        ph = 2 * np.pi * f * t if shaft.rev is None else 2 * np.pi * 2 * line * t + shaft.phase(k)
        x += on("electrical") * a * np.cos(ph + rng.uniform(0, 2 * np.pi))
    if rng.random() < 0.5:  # a coupling or gear tone with shaft sidebands
        teeth, g = int(rng.integers(15, 41)), rng.uniform(0.0, 0.2)
        for k, a in ((teeth, g), (teeth - 1, 0.3 * g), (teeth + 1, 0.3 * g)):
            ph = 2 * np.pi * (k * fr) * t if shaft.rev is None else shaft.phase(k)
            x += on("tone") * a * np.cos(ph + rng.uniform(0, 2 * np.pi))
    rate = rng.uniform(0.0, 3.0)  # impulses at random times (not periodic at any order)
    k = int(rng.poisson(rate * seconds))
    times = rng.uniform(0, seconds, k)
    peaks = sigma_b * np.exp(rng.uniform(math.log(0.5), math.log(3.0), k))
    x += on("impulses") * ring(_train(times, peaks, n, fs), modes)
    if rng.random() < 0.3:  # once-per-revolution rub
        tr = _times(fr, 0.002, seconds, rng)
        peaks = sigma_b * rng.uniform(0.2, 1.0) * (1 + 0.2 * rng.standard_normal(tr.size))
        x += on("rub") * ring(_train(shaft.at(tr), peaks, n, fs), modes)
    if label != "normal":
        x += _fault(label, fr, s, sigma_b, orders, modes, n, fs, seconds, rng, shaft)
    return x.astype(np.float32), fr


def _fault(label, fr, s, sigma_b, orders, modes, n, fs, seconds, rng, shaft) -> np.ndarray:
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
    return ring(_train(shaft.at(tk), amp, n, fs), modes)


def write_rig(rig: EmulatedRig, folder: Path, seed: int) -> Path:
    """The recordings (``.npy``, m/s^2), their rig manifest and ``shaft_hz.json`` (each recording's true
    shaft rate, which the manifest does not tell) in ``folder``; returns the manifest."""
    folder.mkdir(parents=True, exist_ok=True)
    lines = [f"# an emulated {rig.name} rig (benchmarks/emulated_rig.py): not our simulator's model", "[defaults]",
             'format = "npy"', f"fs_hz = {rig.fs_hz:g}", 'units = "m/s2"',
             f'bearing = "{rig.bearing}"' if rig.bearing else
             "bearing = { " + ", ".join(f"{k} = {v}" for k, v in rig.bearing_table().items()) + " }"]
    base = seed * 1000 + 100 * list(RIGS).index(rig.recordings_of or rig.name)
    if rig.snapshot_s is not None:
        return _write_runs(rig, folder, base, lines)
    cells = ((r, c, k) for r in rig.speeds_rpm for c in CLASSES for k in range(PER_CELL))
    truth = {}
    for i, (rpm, label, k) in enumerate(cells):
        name = f"{label}_{rpm}_{k}"
        x, truth[f"{name}.npy"] = recording(rig, label, rpm, seed=base + i)
        np.save(folder / f"{name}.npy", x)
        lines += ["", "[[recording]]", f'path = "{name}.npy"', f'label = "{label}"', f"rpm = {rpm}",
                  f'group = "{name}"']
    (folder / "shaft_hz.json").write_text(json.dumps(truth, indent=1) + "\n")
    manifest = folder / "rig.toml"
    manifest.write_text("\n".join(lines) + "\n")
    return manifest


def _write_runs(rig: EmulatedRig, folder: Path, base: int, lines: list) -> Path:
    """A run-to-failure rig: per speed RUNS_PER_SPEED runs, each a start segment (``normal``: a sound
    bearing) and an end segment (``fault``: FAULT_KINDS in turn, under WEAR_GAIN's raised floor), each
    SNAPSHOTS snapshots of ``rig.snapshot_s`` taken every INTERVAL_S from one continuous recording and
    stitched by the manifest (groups ``normal_<rpm>_<k>`` and ``fault-<kind>_<rpm>_<k>``)."""
    lines.append("stitch = true")
    seconds = (SNAPSHOTS - 1) * INTERVAL_S + rig.snapshot_s
    take, every = round(rig.snapshot_s * rig.fs_hz), round(INTERVAL_S * rig.fs_hz)
    truth, i = {}, 0
    for rpm in rig.speeds_rpm:
        for k in range(RUNS_PER_SPEED):
            kind = FAULT_KINDS[k % len(FAULT_KINDS)]
            wear = math.exp(np.random.default_rng([base, rpm, k]).uniform(*np.log(WEAR_GAIN)))
            for label, name, gain in (("normal", f"normal_{rpm}_{k}", 1.0), (kind, f"fault-{kind}_{rpm}_{k}", wear)):
                i += 1
                x, truth[name] = recording(rig, label, rpm, seed=base + i, seconds=seconds, floor_gain=gain)
                (folder / name).mkdir(exist_ok=True)
                for j in range(SNAPSHOTS):
                    rel = f"{name}/acc_{j + 1:05d}.npy"
                    np.save(folder / rel, x[j * every:j * every + take])
                    lines += ["", "[[recording]]", f'path = "{rel}"', f'label = "{"normal" if label == "normal" else "fault"}"',
                              f"rpm = {rpm}", f'group = "{name}"']
    (folder / "shaft_hz.json").write_text(json.dumps(truth, indent=1) + "\n")
    manifest = folder / "rig.toml"
    manifest.write_text("\n".join(lines) + "\n")
    return manifest


def main(argv=None) -> None:
    import rotorfault as rf
    from rotorfault.generator.storage import manifest_path
    from sim2real import PHASES, _phase_alarms, _reading, _window_tables

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--rig", choices=sorted(RIGS), default="6205")
    ap.add_argument("--work", default=None, help="work folder (default out/emulated_rig_<rig>)")
    ap.add_argument("--windows", type=int, default=None, help="corpus windows (default: the config's)")
    ap.add_argument("--seed", type=int, default=0, help="the emulated rig's seed")
    ap.add_argument("--keep", action="store_true", help="reuse the rig, corpus and model already in --work")
    ap.add_argument("--config", default=None, help="corpus config (a bundled name or a file; default: the "
                    "rig's, rig_25k6 or for pronostia femto_25k6)")
    ap.add_argument("--results", default=None, help="results name (default emulated_rig_<rig>)")
    args = ap.parse_args(argv)
    rig = RIGS[args.rig]
    work = Path(args.work or f"out/emulated_rig_{rig.name}")
    real, corpus, run = work / "real", work / "corpus", work / "run"
    t0 = time.perf_counter()
    if not (args.keep and manifest_path(real).exists()):
        manifest = write_rig(rig, work / "rig", args.seed)
        rf.import_rig(manifest, real, fs=rig.import_fs_hz, overwrite=True)
    reading = _reading(real, rig.labels, work)
    config = args.config or rig.config
    # what a user gives: the bearing, the nominal speed range, the classes (or a config aimed at the rig)
    over = rig.told_route()
    if args.windows is not None:
        over["windows"] = args.windows
    if not (args.keep and manifest_path(corpus).exists()):
        if corpus.exists():
            shutil.rmtree(corpus)
        rf.generate(config, corpus, **over)
    gen_s = time.perf_counter() - t0
    if not (args.keep and (run / "config.json").is_file()):
        rf.train(corpus, run, labels=rig.labels, log=None, overwrite=True)
    cfg = json.loads((run / "config.json").read_text())
    report = rf.evaluate(run, real, work / "report.json")
    tables = _window_tables(report, reading, real)
    # the healthy recordings cut again from other first samples, each cut called as evaluate calls it
    phases = _phase_alarms(run, real, report)
    text = _markdown(rig, config, report, tables, reading, cfg, gen_s, _speeds(real, work / "rig" / "shaft_hz.json"),
                     phases, PHASES)
    out = HERE / "results"
    out.mkdir(exist_ok=True)
    (out / f"{args.results or 'emulated_rig_' + rig.name}.md").write_text(text + "\n")
    print(text)


def _speeds(real: Path, truth: Path) -> dict:
    """{recording: (nominal rpm, the rpm import-rig used, the true rpm, where import-rig's came from)}."""
    import pandas as pd
    from rotorfault.datasets.corpus import CorpusDataset

    true_hz = json.loads(truth.read_text())
    m = pd.DataFrame(CorpusDataset(real, verify=False).meta)
    mean_rpm = m.groupby("run_id")["rpm"].mean()  # a drifting shaft's windows each carry their own speed
    m = m.drop_duplicates("run_id")
    return {r.run_id: (r.rpm_nominal, mean_rpm[r.run_id], 60 * true_hz[r.run_id], r.speed_source) for r in m.itertuples()}


def _markdown(rig, config, report, tables, reading, cfg, gen_s, speeds, phases=None, offsets=()) -> str:
    """The scores, per speed and class, the reading and the false alarms (at evaluate's cut, and with
    ``phases``, {healthy recording: share called faulty per cut phase of ``offsets``}, at each), as one
    Markdown block."""
    votes = report["per_recording"]["votes"]
    at = f"imported at {rig.import_fs_hz / 1000:g} kHz" if rig.import_fs_hz else "imported as recorded"
    if rig.snapshot_s is None:
        what, kinds = f"recordings of {SECONDS:g} s", CLASSES
    else:  # a run's start and end segments; recall per fault kind (the label says only "fault")
        what = (f"run segments (start: normal, end: fault) of {SNAPSHOTS} snapshots of {rig.snapshot_s:g} s "
                f"every {INTERVAL_S:g} s, stitched,")
        kinds = ("normal", *(f"fault-{k}" for k in FAULT_KINDS))
    told = " as shipped"
    if rig.told:
        told = (f" --rig {rig.bearing}" if rig.bearing else " --bearing " + ",".join(
            f"{k}={v}" for k, v in rig.bearing_table().items())) + f" --rpm {min(rig.speeds_rpm)}:{max(rig.speeds_rpm)}"
        told += f" --fs {rig.generate_fs_hz:g}" if rig.generate_fs_hz else ""
    head = (f"Emulated {rig.name} rig (benchmarks/emulated_rig.py), {len(votes)} {what} at "
            f"{rig.fs_hz / 1000:g} kHz {at}, the shaft at {1 + rig.shaft_off[0]:.2f}-{1 + rig.shaft_off[1]:.2f} x "
            f"the nominal{f', its rate ramping by up to +-{rig.drift:.0%} of it over each recording' if rig.drift else ''}; user route: {Path(config).stem}{told}, train --labels {rig.labels}, "
            f"{cfg.get('members', 1)} members, trained in "
            f"{cfg.get('train_s', float('nan')):.0f} s (corpus {gen_s:.0f} s).\n\n"
            f"- balanced accuracy per window: **{report['balanced_accuracy']:.3f}** "
            f"(the envelope reading, per window: {reading['window_balanced_accuracy']:.3f}); on the "
            f"{tables['seen_recordings']} recordings the reading sees: "
            f"**{tables['balanced_accuracy_where_reading_sees']:.3f}**\n"
            f"- per-recording vote accuracy {report['per_recording'].get('accuracy', float('nan')):.3f}\n")
    rows = ["| speed (rpm) | balanced accuracy | on the seen recordings (seen) | "
            + " | ".join(f"{c} recall" for c in kinds) + " |", "|---" * (3 + len(kinds)) + "|"]
    for rpm in rig.speeds_rpm:
        ps = tables["per_speed"].get(f"{rpm:.0f}", {})
        rec = []
        for c in kinds:
            vs = [v for v in votes if v["recording"].split("_")[:2] == [c, str(rpm)]]
            n = sum(sum(v["predicted"].values()) for v in vs)
            right = sum(v["predicted"].get(v["label"], 0) for v in vs)
            rec.append(f"{right / n:.2f}" if n else "-")
        rows.append(f"| {rpm} | {ps.get('balanced_accuracy', float('nan')):.3f} | "
                    f"{ps.get('balanced_accuracy_where_reading_sees', float('nan')):.3f} "
                    f"({ps.get('seen_recordings', 0)}/{ps.get('recordings', 0)}) | " + " | ".join(rec) + " |")
    recs = ["| recording | reading (line scores) | nominal / used / true rpm | windows called |", "|---|---|---|---|"]
    called = {v["recording"]: v["predicted"] for v in votes}
    for r in reading["per_recording"]:
        calls = ", ".join(f"{k} {n}" for k, n in sorted(called.get(r["recording"], {}).items(), key=lambda kv: -kv[1]))
        lines = " ".join(f"{k[0]} {v:.1f}" for k, v in r["scores"].items())
        nom, used, true, source = speeds[r["recording"]]
        recs.append(f"| {r['recording']} | {r['verdict']} ({lines}) | {nom:.0f} / {used:.0f} ({source}) / {true:.0f} "
                    f"| {calls} |")
    err = [abs(u / t - 1) for _, u, t, _ in speeds.values()]
    head += (f"- speed used against the true shaft: median error {np.median(err):.2%}, worst {max(err):.2%} "
             f"({sum(e > 0.02 for e in err)} of {len(err)} beyond 2 %)\n")
    fa = [h for h in tables["false_alarms"]]
    alarms = (f"\nHealthy windows called faulty: worst recording {max(h['called_faulty'] for h in fa):.1%}, "
              f"mean {sum(h['called_faulty'] for h in fa) / len(fa):.1%} ({len(fa)} recordings)\n") if fa else ""
    if phases:
        shares = [(v, rec, j) for rec, per in phases.items() for j, v in enumerate(per) if not math.isnan(v)]
        worst = max(shares)
        where = f" ({worst[1]} at {offsets[worst[2]]:g})" if worst[0] else ""
        over = sum(any(v > 0.05 for v in per) for per in phases.values())
        alarms += (f"Cut again with the first window moved by {', '.join(f'{o:g}' for o in offsets)} of a window "
                   f"(benchmarks/false_alarm_phases.py, each cut called as evaluate calls it): healthy windows "
                   f"called faulty, mean {np.mean([v for v, _, _ in shares]):.1%} over recordings and phases, "
                   f"worst {worst[0]:.1%}{where}; recordings over 5 % at some phase: {over} of {len(phases)}\n")
    return head + "\n" + "\n".join(rows) + "\n" + alarms + "\n" + "\n".join(recs)


if __name__ == "__main__":
    main()
