"""Calibration to a user's machine from its healthy recordings (``generate --calibrate``).

Users nearly always have recordings of their machine in good health and never labelled
faults. From those (an imported corpus, label ``normal``), this estimates what the simulator
cannot know: the floor's level and spectral shape (the transfer path as broadband forces
excite it), the strongest structural resonances and their widths (where bearing impacts will
ring), the shaft's 1x line and the electrical line. ``overrides`` turns the estimates into
config ranges centred on them, so that simulated faults look as they would on that machine.

Reads real data only; imports nothing of the simulator (the CLI wires the two).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import scipy.ndimage
import scipy.signal
from rotorfault.generator.signal import amplitude_spectrum

from .corpus import CorpusDataset

G0 = 9.80665  # m/s^2 per g
FLOOR_POINTS = 96  # log-spaced points of the floor shape
SMOOTH_HZ = 150.0  # the floor and resonances, smoothed over this band (lines and harmonics removed)
BAND_LOW_HZ = 300.0  # resonances searched above this, up to 0.45 fs
MIN_PROMINENCE = 1.5  # a resonance stands 1.5 x (3.5 dB) above the floor around it
LINES_HZ = (50.0, 60.0)


class CalibrationError(ValueError):
    """The calibration data cannot be used (no healthy windows, mixed rates)."""


@dataclass(frozen=True)
class Calibration:
    """What a machine's healthy recordings show (SI: m/s^2, Hz)."""

    source: str
    recordings: int
    windows: int
    fs_hz: float
    rms_ms2: float  # median window RMS of the healthy signal
    resonances_hz: tuple[float, ...]  # strongest first
    resonance_q: tuple[float, ...]  # f / half-power width, per resonance
    floor_f_hz: tuple[float, ...]
    floor_amplitude: tuple[float, ...]  # amplitude spectral density, m/s^2 / sqrt(Hz)
    shaft_1x_ms2: float  # median amplitude of the 1x line
    line_hz: float | None  # the electrical line that stands out, if one does
    line_ms2: float

    def as_dict(self) -> dict:
        return asdict(self)


def estimate(corpus: str | Path, channel: str | None = None) -> Calibration:
    """Estimate a machine's background from the ``normal`` windows of an imported corpus."""
    probe = CorpusDataset(corpus, verify=False)
    if probe.manifest.get("origin") != "real":  # a generated corpus would calibrate the simulator to itself
        raise CalibrationError(f"{corpus}: a calibration reads the machine's own recordings (a corpus of "
                               f"import-rig, origin = real); this one is {probe.manifest.get('origin')!r}")
    ds = CorpusDataset(corpus, channels=[channel or probe.channels[0]], labels="full")
    healthy = np.flatnonzero(ds.stored_labels == "normal")
    if len(healthy) == 0:
        raise CalibrationError(f"{corpus}: no window is labelled normal; calibration needs healthy recordings")
    ds = ds.subset(healthy)
    rates = set(np.round(ds.meta["fs_hz"][healthy], 6))
    if len(rates) > 1:
        raise CalibrationError(f"{corpus}: healthy recordings at several rates {sorted(rates)}; import them at one "
                               "(--fs)")
    fs = float(rates.pop())
    scale = G0 if ds.manifest.get("units") == "g" else 1.0
    pieces = [(ks, x[0].astype(np.float64) * scale) for ks, x in ds.pieces()]
    rms = float(np.median([np.std(ds.window(k)[0]) * scale for k in healthy]))
    # floor: Welch PSD (about 6 Hz bins), averaged over the pieces, weighted by their length
    nper = int(min(4096, min(len(x) for _, x in pieces)))
    psd, weight = None, 0
    for _, x in pieces:
        f, p = scipy.signal.welch(x, fs, nperseg=nper)
        psd = p * len(x) if psd is None else psd + p * len(x)
        weight += len(x)
    psd /= weight
    df = f[1] - f[0]
    # lines (shaft harmonics, electrical) removed by a median filter, then a smooth floor
    floor = scipy.ndimage.median_filter(psd, size=max(3, round(SMOOTH_HZ / df) | 1), mode="nearest")
    floor = scipy.ndimage.uniform_filter1d(floor, max(1, round(SMOOTH_HZ / df)), mode="nearest")
    res_hz, res_q = _resonances(f, floor, fs)
    pts = np.geomspace(max(f[1], 5.0), 0.5 * fs, FLOOR_POINTS)
    amp = np.sqrt(np.interp(pts, f, floor))
    # line amplitudes from one spectrum per piece (its first 20 s at most)
    spectra = [amplitude_spectrum(x[:int(20 * fs)], fs) for _, x in pieces]
    shaft = [_line(fa, float(ds.meta["shaft_hz"][ks[0]]), 0.02) for (ks, _), fa in zip(pieces, spectra)]
    lines = {hz: float(np.median([_line(fa, hz, 0.005) for fa in spectra])) for hz in LINES_HZ}
    prominent = {hz: v for hz, v in lines.items() if v > 5 * _floor_amplitude(spectra, hz)}
    line_hz = max(prominent, key=prominent.get) if prominent else None
    runs = len(set(ds.meta["run_id"][healthy]))
    return Calibration(str(Path(corpus).resolve()), runs, len(healthy), fs, rms, res_hz, res_q,
                       tuple(float(v) for v in pts), tuple(float(v) for v in amp),
                       float(np.median(shaft)), line_hz, prominent.get(line_hz, 0.0) if line_hz else 0.0)


def overrides(cal: Calibration) -> dict:
    """Config entries (corpus config, user units) centred on the estimates: ranges wide enough
    for the spread a machine shows from day to day, narrow enough to be that machine."""
    meas: dict = {
        "noise_rms_ms2": {"min": 0.6 * cal.rms_ms2, "max": 1.6 * cal.rms_ms2, "log": True},
        "floor_spectrum": {"f_hz": list(cal.floor_f_hz), "amplitude": list(cal.floor_amplitude)},
        "background_resonances": 0,  # the measured floor replaces the random resonances
        "shaft_harmonics_ms2": {"min": 0.5 * max(cal.shaft_1x_ms2, 1e-6), "max": 2.0 * max(cal.shaft_1x_ms2, 1e-6),
                                "log": True},
    }
    if cal.line_hz is not None:
        meas["line_hz"] = cal.line_hz
        meas["line_amplitude_ms2"] = [0.5 * cal.line_ms2, 2.0 * cal.line_ms2]
    else:
        meas["line_amplitude_ms2"] = 0.0
    rnd: dict = {}
    if cal.resonances_hz:  # impacts ring the strongest structural resonance the floor shows
        f1, q1 = cal.resonances_hz[0], cal.resonance_q[0]
        rnd["housing_resonance_hz"] = [0.85 * f1, 1.15 * f1]
        rnd["housing_damping_ratio"] = [max(0.005, 0.5 / (2 * q1)), min(0.3, 2.0 / (2 * q1))]
    # the sensor's own mounted resonance is left as configured: it is the transducer's, above the
    # machine's (a floor peak is structural; read as the sensor's, a low one would low-pass every
    # impact: the first version did so, and CWRU's healthy windows were then called faulty)
    return {"measurement": meas, "randomise": rnd}


def apply(config: dict, cal: Calibration) -> dict:
    """``config`` with the calibration's entries written over it and the estimates recorded
    under ``calibration`` (the manifest keeps both)."""
    import copy

    c = copy.deepcopy(config)
    for section, entries in overrides(cal).items():
        c.setdefault(section, {}).update(entries)
    c["calibration"] = {k: (list(v) if isinstance(v, tuple) else v) for k, v in cal.as_dict().items()
                        if k not in ("floor_f_hz", "floor_amplitude")}
    fs = (c.get("measurement") or {}).get("fs_hz")
    if isinstance(fs, (int, float)) and abs(fs / cal.fs_hz - 1) > 1e-6:
        raise CalibrationError(f"the healthy recordings are at {cal.fs_hz:g} Hz and the corpus at {fs:g} Hz: "
                               f"import them with --fs {fs:g}, or generate at {cal.fs_hz:g} Hz")
    return c


def _resonances(f, floor, fs, count: int = 3):
    """The ``count`` most prominent peaks of the smooth floor above ``BAND_LOW_HZ``: (Hz, Q)."""
    band = (f >= BAND_LOW_HZ) & (f <= 0.45 * fs)
    idx = np.flatnonzero(band)
    if len(idx) < 5:
        return (), ()
    seg = floor[idx]
    peaks, props = scipy.signal.find_peaks(np.log(seg + 1e-300), prominence=math.log(MIN_PROMINENCE))
    if len(peaks) == 0:
        return (), ()
    order = np.argsort(props["prominences"])[::-1][:count]
    widths = scipy.signal.peak_widths(seg, peaks[order], rel_height=0.5)[0] * (f[1] - f[0])
    hz = [float(f[idx[p]]) for p in peaks[order]]
    q = [float(np.clip(h / max(w, f[1] - f[0]), 1.0, 100.0)) for h, w in zip(hz, widths)]
    return tuple(hz), tuple(q)


def _line(spectrum, hz, tol):
    """Amplitude (signal units) of the largest line within ``tol`` (fraction) of ``hz`` in an
    amplitude ``spectrum`` ``(f Hz, a)``."""
    f, a = spectrum
    sel = (f >= hz * (1 - tol) - 0.5 * (f[1] - f[0])) & (f <= hz * (1 + tol) + 0.5 * (f[1] - f[0]))
    return float(a[sel].max()) if sel.any() else 0.0


def _floor_amplitude(spectra, hz):
    """Median amplitude 2-10 Hz either side of ``hz`` in the ``spectra``: what a line must stand above."""
    vals = []
    for f, a in spectra:
        sel = (np.abs(f - hz) >= 2) & (np.abs(f - hz) <= 10)
        if sel.any():
            vals.append(float(np.median(a[sel])))
    return float(np.median(vals)) if vals else 0.0
