"""Tacholess shaft-speed estimation: the speed a recording shows, near the speed a user knows.

Real metadata is a motor set-point, a nameplate or a belt ratio away from the shaft (induction
motors slip 1-5 %, belts more). Every fault order is read relative to the shaft, so a few
per cent of speed error moves BPFO/BPFI lines by whole bins. This finds the shaft frequency
from the vibration itself: the harmonic comb (1x..Kx) that stands out most in the whitened
amplitude and envelope spectra, searched within ``tolerance`` of the nominal speed, refined
to a fraction of a bin through the higher harmonics. A comb that stands out only at every
second or third harmonic (mains lines, a fault's comb) is not taken for the shaft: the estimate
is then unsure and the nominal speed kept. Where the bearing is known, a comb at a cage family of
another comb (2 or 3 cage orders: 0.80 x and 1.20 x a 6205's shaft) is read as the cage's when that
other comb has the stronger 1x line. A shaft that drifts within a recording is tracked as a linear
ramp (``shaft_trend``: the speeds of its thirds and halves), so that each window can be read at its
own speed. No numba: numpy and scipy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.ndimage
import scipy.signal

DEFAULT_TOLERANCE = 0.15  # +-15 % of nominal: motor slip, set-points, belt ratios
HARMONICS = 10  # 1x .. 10x
MAX_SECONDS = 20.0  # of signal used: resolution 0.05 Hz, refined further by the harmonics
LINE_CAP = 1.5  # a harmonic counts up to e^1.5 = 4.5 x its neighbourhood
# the 1x line (unbalance, runout: on a rotating machine the surest line of the shaft's own) counts
# twice in the amplitude spectrum, up to e^3 = 20 x: in line-dense spectra a comb at 6/5 or 4/5 of
# the shaft (multiples of 3 or 2 cage orders, whose third harmonic lands on a 6205's BPFO) saturates
# the capped score as fully as the shaft's comb, and it is the 1x line that tells them apart
# (docs/SIM2REAL.md, round 16: wrong and sure on CWRU and MFPT from 12 to 8 of 704, 82 to 32 on 2 s)
ONE_X_WEIGHT = 2.0
ONE_X_CAP = 3.0
# ... except where the 1x line cannot be told from a mains line (50 or 60 Hz, or twice that: the
# magnetic pull of an induction motor), which a two-pole motor's shaft runs 0.5-1.5 Hz below
MAINS_HZ = (50.0, 60.0, 100.0, 120.0)
MAINS_GUARD_HZ = 0.3
ENVELOPE_WEIGHT = 0.5
MIN_CONFIDENCE = 4.0  # comb score over the spread of the other candidates (robust z)
# the same for the harmonics off each sub-comb (k not a multiple of p, p in SUBLATTICES): combs of
# a shaft's own lines reach 4.7-10 in the tests' synthetic machines, a mains comb at 2 f or a fault
# comb at 3.08 f with no shaft line at most 1.8 (tests/test_speed.py)
OFF_MIN_CONFIDENCE = 2.5
SUBLATTICES = (2, 3)
# a faulty bearing's spectrum carries combs at multiples of its cage frequency (m FTF, and m (1 - FTF),
# the inner ring's rate past the balls): within +-15 % of the shaft lie 2 and 3 FTF (0.80 and 1.20 x
# a 6205's shaft) and 2 (1 - FTF) (1.20 x), which on short records can outscore the shaft's own comb
# (docs/SIM2REAL.md, round 24). Two sure combs in such a ratio (within CAGE_MATCH: cage slip) are read
# as a shaft and its cage family, the shaft being the one whose 1x line stands higher, at least LINE_CAP
CAGE_MULTIPLES = (1, 2, 3, 4, 5, 6)
CAGE_MATCH = 0.01


@dataclass(frozen=True)
class SpeedEstimate:
    """The shaft frequency found (Hz), the nominal one, and how clearly the comb stood out."""

    shaft_hz: float
    nominal_hz: float
    confidence: float  # robust z-score of the best comb among all candidates
    unsure: bool  # True: no comb stood out; ``shaft_hz`` is then the nominal value

    @property
    def error(self) -> float:
        """Nominal relative to the estimate: (nominal - found) / found."""
        return self.nominal_hz / self.shaft_hz - 1.0


def estimate_shaft_hz(x: np.ndarray, fs: float, nominal_hz: float, tolerance: float = DEFAULT_TOLERANCE,
                      harmonics: int = HARMONICS, max_seconds: float = MAX_SECONDS,
                      segment: int | None = None, cage_order: float | None = None,
                      resolve_harmonic: int = 1) -> SpeedEstimate:
    """Shaft frequency (Hz) of the vibration ``x`` sampled at ``fs`` Hz, within ``tolerance``
    (a fraction) of ``nominal_hz``; falls back to the nominal value, flagged unsure, when no
    harmonic comb stands out (``MIN_CONFIDENCE``).

    ``segment``: ``x`` is snapshots of this many samples joined end to end (a run-to-failure
    set's 0.1 s records, stitched): their spectra are averaged instead of read as one record,
    whose joins would smear every line. Each snapshot must resolve the tolerance band by itself at
    harmonic ``resolve_harmonic`` (1: at the 1x line; FEMTO's 0.1 s records do not, 10 Hz cells, so the
    estimate is then unsure). Higher values let the upper harmonics of a long comb place the shaft
    (``benchmarks/snapshot_speed_probe.py``: on FEMTO they read sure and 3-6 % wrong, hence 1).

    ``cage_order``: the bearing's FTF as a multiple of the shaft frequency (``characteristic_orders``),
    where it is known: a best comb that is a cage family of another sure comb with a stronger 1x line
    (``CAGE_MULTIPLES``, ``CAGE_MATCH``) gives way to that comb."""
    if not (nominal_hz > 0 and math.isfinite(nominal_hz)):
        raise ValueError(f"nominal shaft frequency must be a finite number > 0 Hz, got {nominal_hz}")
    if not 0 < tolerance < 0.5:
        raise ValueError(f"speed tolerance must be in (0, 0.5), got {tolerance}")
    if cage_order is not None and not 0 < cage_order < 1:
        raise ValueError(f"cage order (FTF / shaft frequency) must be in (0, 1), got {cage_order}")
    if isinstance(resolve_harmonic, bool) or not (isinstance(resolve_harmonic, (int, np.integer))
                                                   and 1 <= resolve_harmonic <= harmonics):
        raise ValueError(f"resolve_harmonic must be a whole number in 1..harmonics ({harmonics}), got {resolve_harmonic!r}")
    x = np.asarray(x, dtype=np.float64).ravel()
    n = min(len(x), int(max_seconds * fs))
    top = (1 + tolerance) * nominal_hz * harmonics
    if segment is not None and segment < n:
        if segment < 16:
            raise ValueError(f"segment must be >= 16 samples, got {segment}")
        count = len(x) // segment  # every snapshot: averaging is what makes short ones usable
        if fs / segment > 0.5 * tolerance * nominal_hz * resolve_harmonic or count < 2:  # each snapshot must tell candidates apart
            return SpeedEstimate(float(nominal_hz), float(nominal_hz), 0.0, True)
        segs = x[:count * segment].reshape(count, segment)
        segs = segs - segs.mean(axis=1, keepdims=True)
        env = np.stack([_envelope(s_, fs) for s_ in segs])
        spectra = [(1.0, _whitened_spectrum(segs, fs, top)), (ENVELOPE_WEIGHT, _whitened_spectrum(env, fs, top))]
    else:
        if n < 16:
            return SpeedEstimate(nominal_hz, nominal_hz, 0.0, True)
        if fs / n > 0.5 * tolerance * nominal_hz:  # too short to tell candidates apart: 1 / T Hz cells
            return SpeedEstimate(float(nominal_hz), float(nominal_hz), 0.0, True)
        x = x[:n] - x[:n].mean()
        # the amplitude spectrum carries the shaft harmonics; the envelope spectrum helps where they
        # are weak, at half weight, since a fault's comb dominates it
        spectra = [(1.0, _whitened_spectrum(x, fs, top)),
                   (ENVELOPE_WEIGHT, _whitened_spectrum(_envelope(x, fs), fs, top))]
    f = spectra[0][1][0]
    df = f[1] - f[0]
    k = np.arange(1, harmonics + 1)
    lo, hi = (1 - tolerance) * nominal_hz, (1 + tolerance) * nominal_hz
    step = df / (2 * harmonics)
    cand = np.arange(lo, hi + step, step)
    score = np.zeros(len(cand))
    off = [k % p != 0 for p in SUBLATTICES]  # the harmonics off each sub-comb
    off_score = np.zeros((len(SUBLATTICES), len(cand)))
    one_x = np.zeros(len(cand))  # log(1x line / neighbourhood) in the amplitude spectrum, 0 on mains
    for j_spec, (weight, (fw, w)) in enumerate(spectra):
        grid = cand[:, None] * k[None, :]
        valid = grid < fw[-1]
        # saturated: a strong fault comb (BPFO at 3x a wrong candidate) cannot outvote the
        # many moderate shaft harmonics of the right one
        lines = np.interp(grid, fw, w)
        vals = np.where(valid, np.minimum(lines, LINE_CAP), 0.0)
        if j_spec == 0:  # the amplitude spectrum: its 1x line counts more (ONE_X_WEIGHT), off mains
            guard = max(MAINS_GUARD_HZ, 2 * (fw[1] - fw[0]))
            on_mains = np.any(np.abs(cand[:, None] - np.asarray(MAINS_HZ)[None, :]) <= guard, axis=1)
            vals[:, 0] = np.where(on_mains, vals[:, 0], ONE_X_WEIGHT * np.minimum(lines[:, 0], ONE_X_CAP))
            one_x = np.where(on_mains, 0.0, lines[:, 0])
        score += weight * vals.sum(axis=1) / np.maximum(valid.sum(axis=1), 1)
        for j, o in enumerate(off):
            off_score[j] += weight * vals[:, o].sum(axis=1) / np.maximum(valid[:, o].sum(axis=1), 1)
    i = int(np.argmax(score))
    if cage_order is not None:
        i = _shaft_behind_cage_comb(i, cand, score, off_score, one_x, cage_order)
    z = _robust_z(score, i)
    # a comb at p f alone is every p-th harmonic of a candidate at f: mains lines at 50 Hz near a
    # 25 Hz shaft (p = 2), a race fault's comb at 3.08 x with no shaft line (p = 3, its BPFO then
    # read at exactly 3x, where a diagnoser sees a shaft harmonic). The shaft's own comb must also
    # stand out at the harmonics off every such sub-comb, or the candidate is ambiguous
    if not _stands_out(score, off_score, i):
        return SpeedEstimate(float(nominal_hz), float(nominal_hz), z, True)
    best = float(cand[i])
    if segment is not None and segment < n:
        # averaged snapshots saturate many lines at LINE_CAP over their whole (coarse) lobe, so the
        # capped score is flat near the truth: refine within one snapshot cell per harmonic on the
        # uncapped amplitude spectrum, where each line's lobe peaks at its frequency
        fw, w = spectra[0][1]
        near = np.abs(cand - best) <= fs / segment / harmonics
        grid = cand[near, None] * k[None, :]
        best = float(cand[near][np.argmax(np.where(grid < fw[-1], np.interp(grid, fw, w), 0.0).sum(axis=1))])
    return SpeedEstimate(best, float(nominal_hz), z, False)


# a shaft that drifts over a recording (a motor following its load, a belt warming up): every line of
# the shaft and the bearing sweeps with it and smears. Its speed is read on the recording's thirds and
# halves, each a steady estimate of its own: a linear ramp puts the thirds' speeds on a line and the
# halves' ratio at 1 + change / 2. A ramp is taken where the thirds change the speed by MIN_TRACK_CHANGE
# or more start to end, the middle third lies on their line (TRACK_ON_LINE) and the halves agree
# (TRACK_HALVES); a steady machine's parts agree within a few tenths of a per cent, and any part read
# unsure keeps the recording steady. (Tried first: resampling at the angle of trial ramps and taking the
# sharpest comb. The comb's z-score saturates, so it found ramps 0-1.5 % off and 14 of 19 on the emulated
# drifting rig, where the parts find 17 within 0.7 %: docs/SIM2REAL.md, round 32.) Recordings up to
# MAX_SECONDS only (a straight ramp over minutes is no model of a machine's speed).
MIN_TRACK_CHANGE = 0.015  # 1.5 % start to end: less moves a 16-revolution window's lines by < 0.12 of a bin
TRACK_ON_LINE = 0.005  # the middle third's speed within 0.5 % of the outer thirds' mean
TRACK_HALVES = 0.4  # the halves' ramp, 2 (second / first - 1), within 40 % of the thirds'


@dataclass(frozen=True)
class SpeedTrend:
    """A shaft rate ramping linearly over a recording of ``seconds`` s: ``mean_hz`` on average (its
    rate at the middle), changing by the fraction ``change`` of it from start to end."""

    mean_hz: float
    change: float
    seconds: float

    def rate_at(self, t_s) -> np.ndarray:
        """The shaft rate (Hz) at ``t_s`` (s from the recording's start); over a span, the rate at
        its middle is the mean (the ramp is straight)."""
        return self.mean_hz * (1.0 + self.change * (np.asarray(t_s, dtype=np.float64) / self.seconds - 0.5))


def shaft_trend(x: np.ndarray, fs: float, nominal_hz: float, steady: SpeedEstimate,
                tolerance: float = DEFAULT_TOLERANCE, cage_order: float | None = None) -> SpeedTrend | None:
    """The linear drift of the shaft over the recording ``x`` (``fs`` Hz), whose steady estimate
    (``estimate_shaft_hz`` with the same ``nominal_hz``, ``tolerance``, ``cage_order``) is ``steady``:
    from the steady estimates of its thirds and halves; None where the speed is steady, a part is
    read unsure, or the parts do not make one ramp (see above), or the recording is longer than
    MAX_SECONDS."""
    x = np.asarray(x, dtype=np.float64).ravel()
    if steady.unsure or len(x) > MAX_SECONDS * fs or len(x) < 48:
        return None

    def parts(k: int) -> list[SpeedEstimate]:
        n = len(x) // k
        return [estimate_shaft_hz(x[i * n:(i + 1) * n], fs, nominal_hz, tolerance, cage_order=cage_order)
                for i in range(k)]

    halves = parts(2)  # first: halves that agree rule every ramp out, at the cost of one estimate
    if any(e.unsure for e in halves):
        return None
    half_change = 2 * (halves[1].shaft_hz / halves[0].shaft_hz - 1)
    if abs(half_change) < (1 - TRACK_HALVES) * MIN_TRACK_CHANGE:
        return None
    thirds = parts(3)
    if any(e.unsure for e in thirds):
        return None
    f = np.array([e.shaft_hz for e in thirds])
    change = 1.5 * (f[2] - f[0]) / f.mean()  # the thirds' middles lie 2/3 of the recording apart
    if (abs(change) < MIN_TRACK_CHANGE or abs(f[1] - (f[0] + f[2]) / 2) > TRACK_ON_LINE * f.mean()
            or abs(half_change / change - 1) > TRACK_HALVES):
        return None
    return SpeedTrend(float(f.mean()), float(change), len(x) / fs)


def _shaft_behind_cage_comb(i: int, cand: np.ndarray, score: np.ndarray, off_score: np.ndarray,
                            one_x: np.ndarray, cage: float) -> int:
    """The candidate to read for the shaft, given the best one ``i``: another sure comb (a local
    maximum of the score that ``_stands_out``) whose 1x line stands higher than ``i``'s
    and at least LINE_CAP, with ``cand[i]`` at m FTF or m (1 - FTF) of it and it at no such multiple of
    ``cand[i]``; the highest-scoring such comb, else ``i``."""
    ratios = np.array([r for m in CAGE_MULTIPLES for r in (m * cage, m * (1 - cage))])
    ratios = ratios[np.abs(ratios - 1) > 2 * CAGE_MATCH]  # a family at the shaft's own rate is no family

    def family(a: int, b: int) -> bool:  # the comb at cand[b] a cage family of a shaft at cand[a]
        return bool(np.any(np.abs(cand[b] / (ratios * cand[a]) - 1) <= CAGE_MATCH))

    peaks = np.flatnonzero((score[1:-1] >= score[:-2]) & (score[1:-1] >= score[2:])) + 1
    shafts = [j for j in peaks if j != i and one_x[j] >= LINE_CAP and one_x[j] > one_x[i]
              and family(j, i) and not family(i, j) and _stands_out(score, off_score, j)]
    return int(max(shafts, key=lambda j: score[j])) if shafts else i


def _stands_out(score: np.ndarray, off_score: np.ndarray, i: int) -> bool:
    """Candidate i is a sure reading: its comb stands out among all candidates (MIN_CONFIDENCE),
    and also at the harmonics off each sub-comb (OFF_MIN_CONFIDENCE)."""
    return (_robust_z(score, i) >= MIN_CONFIDENCE
            and min(_robust_z(o, i) for o in off_score) >= OFF_MIN_CONFIDENCE)


def _robust_z(score: np.ndarray, i: int) -> float:
    """How far candidate i's score stands above the others (median and MAD, as a z-score)."""
    spread = np.median(np.abs(score - np.median(score))) * 1.4826 + 1e-12
    return float((score[i] - np.median(score)) / spread)


def _whitened_spectrum(x: np.ndarray, fs: float, top_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """log(|X(f)| / local median) up to ``top_hz``, zero-padded and clipped at 0: lines only.
    ``x`` 2-D: separate snapshots, their magnitude spectra averaged (zero-padded x16, since a
    short snapshot's lines are placed by interpolation between its coarse cells)."""
    n = x.shape[-1]
    nfft = 1 << math.ceil(math.log2((4 if x.ndim == 1 else 16) * n))
    a = np.abs(np.fft.rfft(x * np.hanning(n), nfft, axis=-1))
    if a.ndim == 2:
        a = a.mean(axis=0)
    f = np.fft.rfftfreq(nfft, 1 / fs)
    keep = f <= min(top_hz * 1.05, fs / 2)
    f, a = f[:keep.sum()], a[:keep.sum()]
    width_hz = max(2.0, 10.0 * fs / n)  # the neighbourhood: 2 Hz, or 10 resolution cells of a short record
    width = round(width_hz / (f[1] - f[0])) | 1
    med = scipy.ndimage.median_filter(a, size=width, mode="nearest") + 1e-30
    return f, np.clip(np.log(a / med), 0.0, None)


def _envelope(x: np.ndarray, fs: float) -> np.ndarray:
    """Envelope of the band above 1 kHz (or 0.1 fs): shaft modulation of the high-frequency content."""
    lo, hi = min(1000.0, 0.1 * fs), 0.45 * fs
    sos = scipy.signal.butter(4, [lo, hi], btype="bandpass", fs=fs, output="sos")
    env = np.abs(scipy.signal.hilbert(scipy.signal.sosfiltfilt(sos, x)))
    return env - env.mean()


__all__ = ["DEFAULT_TOLERANCE", "SpeedEstimate", "SpeedTrend", "estimate_shaft_hz", "shaft_trend"]
