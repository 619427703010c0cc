"""Spectra used to read and check vibration signals: amplitude, envelope, peak prominence.

Ground floor: used by tests, plots, the data layer and the feature benchmark.
"""

from __future__ import annotations

import numpy as np


def frames(x: np.ndarray, n_windows: int, length: int, hop: int) -> np.ndarray:
    """Windows k = 0..n_windows-1 of ``length`` samples starting at k * hop, (n, length)."""
    idx = np.arange(n_windows)[:, None] * hop + np.arange(length)[None, :]
    return x[idx]


def amplitude_spectrum(x: np.ndarray, fs: float) -> tuple[np.ndarray, np.ndarray]:
    """Single-sided amplitude spectrum (signal units) with a Hann window; (f Hz, A)."""
    x = np.asarray(x, dtype=float) - np.mean(x)
    w = np.hanning(len(x))
    a = 2.0 * np.abs(np.fft.rfft(x * w)) / w.sum()
    return np.fft.rfftfreq(len(x), 1.0 / fs), a


def envelope_spectrum(x: np.ndarray, fs: float, band: tuple[float, float] | None = None):
    """Spectrum of the Hilbert envelope after an optional band-pass ``band`` (Hz)."""
    import scipy.signal  # here, not at the top: corpus workers import this module for frames only

    x = np.asarray(x, dtype=float) - np.mean(x)
    if band is not None:
        lo, hi = band
        hi = min(hi, 0.45 * fs)
        sos = scipy.signal.butter(4, [lo, hi], btype="bandpass", fs=fs, output="sos")
        x = scipy.signal.sosfiltfilt(sos, x)
    env = np.abs(scipy.signal.hilbert(x))
    return amplitude_spectrum(env, fs)


def peak_prominence(f: np.ndarray, a: np.ndarray, f0: float, tol_bins: int = 1,
                    guard_bins: int = 3, span_bins: int = 15) -> tuple[float, float]:
    """Largest line within ``tol_bins`` of ``f0``, over the median of its neighbourhood.

    Returns (frequency of the line in Hz, prominence ratio). The neighbourhood is
    ``span_bins`` either side, excluding ``guard_bins`` around the line.
    """
    df = f[1] - f[0]
    i0 = round(f0 / df)
    lo, hi = max(i0 - tol_bins, 1), min(i0 + tol_bins + 1, len(a))
    i = lo + int(np.argmax(a[lo:hi]))
    idx = np.r_[max(i - span_bins, 1):max(i - guard_bins, 1), i + guard_bins + 1:min(i + span_bins + 1, len(a))]
    return float(f[i]), float(a[i] / np.median(a[idx]))
