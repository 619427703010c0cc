"""Input transforms: small callables ``(signal[C, L] float32, meta dict) -> array``.

``OrderEnvelope`` makes inputs speed-independent: band-pass, Hilbert envelope,
spectrum, frequency axis divided by the shaft frequency, resampled onto a fixed order
grid, so that BPFO of a 6205 sits at order 3.58 whatever the speed or sampling rate.
"""

from __future__ import annotations

import numpy as np
import scipy.signal


class Compose:
    def __init__(self, *transforms):
        self.transforms = transforms

    def __call__(self, x, meta):
        for t in self.transforms:
            x = t(x, meta)
        return x


class Standardize:
    """Per-window, per-channel zero mean and unit variance."""

    def __call__(self, x, meta):
        x = x - x.mean(axis=-1, keepdims=True)
        return (x / (x.std(axis=-1, keepdims=True) + 1e-12)).astype(np.float32)


class MagnitudeSpectrum:
    """Single-sided magnitude spectrum (Hann window), optionally log-compressed."""

    def __init__(self, log: bool = True):
        self.log = log

    def __call__(self, x, meta):
        w = np.hanning(x.shape[-1]).astype(np.float32)
        a = np.abs(np.fft.rfft((x - x.mean(axis=-1, keepdims=True)) * w, axis=-1))[..., 1:]
        a = np.log1p(a / (a.mean(axis=-1, keepdims=True) + 1e-12)) if self.log else a
        return a.astype(np.float32)


class OrderEnvelope:
    """Envelope spectrum on a fixed order grid (multiples of the shaft frequency).

    Band-pass (``band_hz``, clipped to the Nyquist), Hilbert envelope, magnitude
    spectrum, then linear interpolation at ``orders`` = (1..n_orders) * max_order /
    n_orders. Normalised by the median so that the level is comparable across rigs.
    """

    def __init__(self, max_order: float = 12.0, n_orders: int = 512,
                 band_hz: tuple[float, float] = (500.0, 10000.0)):
        self.orders = np.linspace(max_order / n_orders, max_order, n_orders)
        self.band_hz = band_hz

    def __call__(self, x, meta):
        fs, shaft = float(meta["fs_hz"]), float(meta["shaft_hz"])
        lo, hi = self.band_hz[0], min(self.band_hz[1], 0.45 * fs)
        y = np.asarray(x, dtype=np.float64)
        y = y - y.mean(axis=-1, keepdims=True)
        if lo < hi:
            sos = scipy.signal.butter(4, [lo, hi], btype="bandpass", fs=fs, output="sos")
            y = scipy.signal.sosfiltfilt(sos, y, axis=-1)
        env = np.abs(scipy.signal.hilbert(y, axis=-1))
        env -= env.mean(axis=-1, keepdims=True)
        n = env.shape[-1]
        spec = np.abs(np.fft.rfft(env * np.hanning(n), axis=-1))
        order_axis = np.fft.rfftfreq(n, 1.0 / fs) / shaft
        out = np.stack([np.interp(self.orders, order_axis, s) for s in np.atleast_2d(spec)])
        out /= np.median(out, axis=-1, keepdims=True) + 1e-12
        return np.log1p(out).astype(np.float32)


def make_transform(name: str):
    """The transform for a model input kind: ``time`` or ``order_envelope``."""
    if name == "time":
        return Standardize()
    if name == "order_envelope":
        return OrderEnvelope()
    if name == "spectrum":
        return MagnitudeSpectrum()
    raise ValueError(f"unknown input {name!r} (accepted: time, order_envelope, spectrum)")
