"""Input transforms: small callables ``(signal[C, L] float32, meta dict) -> array``.

``OrderEnvelope`` makes inputs speed-independent: band-pass, Hilbert envelope,
spectrum, frequency axis divided by the shaft frequency, resampled onto a fixed order
grid, so that BPFO of a 6205 sits at order 3.58 whatever the speed or sampling rate.
"""

from __future__ import annotations

import inspect
import json
import math
from functools import lru_cache

import numpy as np
import scipy.ndimage
import scipy.signal
from rotorfault.generator.limits import is_number, is_whole


def prewhiten(x: np.ndarray, fs: float | None = None, smooth_hz: float = 0.0) -> np.ndarray:
    """Pre-whitening along the last axis: the spectrum divided by its own magnitude.

    ``smooth_hz = 0``: cepstral pre-whitening (Sawalhi & Randall 2011; Borghesani et al.
    2013), phase only. ``smooth_hz > 0``: divide by the magnitude smoothed over that band
    (needs ``fs``), which flattens the rig's transfer path and resonances (broad) but keeps
    the fine line structure of a periodic impact train. Output RMS = input RMS.
    """
    spec = np.fft.rfft(x, axis=-1)
    mag = np.abs(spec)
    if smooth_hz > 0:
        if fs is None:
            raise ValueError("prewhiten: smooth_hz needs the sampling rate fs")
        k = max(1, round(smooth_hz * x.shape[-1] / fs))
        mag = scipy.ndimage.uniform_filter1d(mag, 2 * k + 1, axis=-1, mode="nearest")
    y = np.fft.irfft(spec / (mag + 1e-12 * mag.max(axis=-1, keepdims=True) + 1e-300), x.shape[-1], axis=-1)
    return y * (x.std(axis=-1, keepdims=True) / (y.std(axis=-1, keepdims=True) + 1e-300))


class Compose:
    def __init__(self, *transforms):
        self.transforms = transforms

    def __call__(self, x, meta):
        for t in self.transforms:
            x = t(x, meta)
        return x


def _check_flag(name: str, value) -> None:
    """A transform's on/off parameter must be a bool (``1`` or ``"yes"`` would read as on silently)."""
    if not isinstance(value, bool):
        raise TypeError(f"{name} must be true or false, got {value!r}")


def _check_smooth(smooth_hz) -> None:
    """The pre-whitening's smoothing width (Hz): a number >= 0 (0: the cepstral default)."""
    if not is_number(smooth_hz) or not 0 <= smooth_hz < math.inf:
        raise ValueError(f"smooth_hz must be a number of Hz >= 0, got {smooth_hz!r}")


class Standardize:
    """Per-window, per-channel zero mean and unit variance, optionally pre-whitened
    (``smooth_hz`` as in ``prewhiten``; needs ``fs_hz`` in the metadata when > 0)."""

    def __init__(self, whiten: bool = False, smooth_hz: float = 0.0):
        _check_flag("whiten", whiten)
        _check_smooth(smooth_hz)
        self.whiten = whiten
        self.smooth_hz = smooth_hz

    def __call__(self, x, meta):
        x = x - x.mean(axis=-1, keepdims=True)
        if self.whiten:
            x = prewhiten(np.asarray(x, dtype=np.float64), float(meta["fs_hz"]) if self.smooth_hz else None,
                          self.smooth_hz)
        return (x / (x.std(axis=-1, keepdims=True) + 1e-12)).astype(np.float32)


class MagnitudeSpectrum:
    """Single-sided magnitude spectrum (Hann window), optionally log-compressed."""

    def __init__(self, log: bool = True):
        _check_flag("log", log)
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
    ``tapers`` = 1: one Hann-windowed spectrum; K > 1: the RMS over K sine tapers (Riedel &
    Sidorenko 1995), a multitaper estimate whose main lobe is about as wide as Hann's at K = 3
    but whose bins' power has K times less variance, so that a noise bin seldom rises to a fault line's height.
    ``fast_length``: each window is first cut to ``fast_length_below`` its length (above 500 samples
    at most 2.2 % of its end dropped, its lines as much wider): windows in revolutions have any
    length, and the FFTs of a length with a large prime factor cost 3-4 x a smooth one's. Off by
    default: paired over training seeds it saved 11-57 % of training time at scores no better, and
    worse with nine members pooled (docs/SIM2REAL.md, round 27); models saved with it are fed cut
    windows.
    """

    def __init__(self, max_order: float = 12.0, n_orders: int = 512,
                 band_hz: tuple[float, float] = (500.0, 10000.0), whiten: bool = False,
                 smooth_hz: float = 0.0, tapers: int = 1, fast_length: bool = False):
        if not is_whole(tapers) or not 1 <= tapers <= 8:
            raise ValueError(f"tapers must be a whole number in 1-8, got {tapers!r}")
        _check_flag("fast_length", fast_length)
        if not is_number(max_order) or not 0 < max_order < math.inf:
            raise ValueError(f"max_order must be a number of shaft orders > 0, got {max_order!r}")
        if not is_whole(n_orders) or n_orders < 2:
            raise ValueError(f"n_orders must be a whole number >= 2, got {n_orders!r}")
        if (not isinstance(band_hz, (list, tuple)) or len(band_hz) != 2 or not all(map(is_number, band_hz))
                or not 0 <= band_hz[0] < band_hz[1] < math.inf):
            raise ValueError(f"band_hz must be two frequencies in Hz, 0 <= low < high, got {band_hz!r}")
        _check_flag("whiten", whiten)
        _check_smooth(smooth_hz)
        self.orders = np.linspace(max_order / n_orders, max_order, n_orders)
        self.band_hz = band_hz
        self.whiten = whiten
        self.smooth_hz = smooth_hz
        self.tapers = int(tapers)
        self.fast_length = fast_length

    def __call__(self, x, meta):
        fs, shaft = float(meta["fs_hz"]), float(meta["shaft_hz"])
        lo, hi = self.band_hz[0], min(self.band_hz[1], 0.45 * fs)
        y = np.asarray(x, dtype=np.float64)
        if self.fast_length:
            y = y[..., :fast_length_below(y.shape[-1])]
        y = y - y.mean(axis=-1, keepdims=True)
        if self.whiten:
            y = prewhiten(y, fs, self.smooth_hz)
        if lo < hi:
            y = scipy.signal.sosfiltfilt(_bandpass(lo, hi, fs), y, axis=-1)
        env = np.abs(scipy.signal.hilbert(y, axis=-1))
        env -= env.mean(axis=-1, keepdims=True)
        n = env.shape[-1]
        if self.tapers == 1:
            spec = np.abs(np.fft.rfft(env * np.hanning(n), axis=-1))
        else:  # (..., K, n) tapered copies; the RMS over the tapers of each bin's magnitude
            tapered = env[..., None, :] * sine_tapers(n, self.tapers)
            spec = np.sqrt(np.mean(np.abs(np.fft.rfft(tapered, axis=-1)) ** 2, axis=-2))
        order_axis = np.fft.rfftfreq(n, 1.0 / fs) / shaft
        out = np.stack([np.interp(self.orders, order_axis, s) for s in np.atleast_2d(spec)])
        out /= np.median(out, axis=-1, keepdims=True) + 1e-12
        return np.log1p(out).astype(np.float32)


def fast_length_below(n: int, within: float = 0.03) -> int:
    """The largest 11-smooth length (prime factors 2-11 only: pocketfft's radices, the lengths
    ``scipy.fft.next_fast_len`` calls fast) at or below ``n`` samples, or ``n`` itself where none lies
    within the fraction ``within`` of it. Above 500 samples one always lies within 2.2 %, above
    8000 within 1.5 %; a prime length's FFT costs 3-4 x a smooth one's."""
    if n < 1:
        raise ValueError(f"fast_length_below needs n >= 1, got {n}")
    odd = [1]  # every 3^b 5^c 7^d 11^e <= n
    for p in (3, 5, 7, 11):
        odd = [m * p ** k for m in odd for k in range(64) if m * p ** k <= n]
    best = max(m << ((n // m).bit_length() - 1) for m in odd)  # each times the largest 2^a that fits
    return best if best >= (1.0 - within) * n else n


def _bandpass(lo_hz: float, hi_hz: float, fs_hz: float) -> np.ndarray:
    """The 4th-order Butterworth band-pass (second-order sections) of every window at one rate:
    designed once, not per window (a tenth of a long window's transform); a copy, since
    scipy's filters want a writable array and the cached one must not change."""
    return _bandpass_design(lo_hz, hi_hz, fs_hz).copy()


@lru_cache(maxsize=16)
def _bandpass_design(lo_hz: float, hi_hz: float, fs_hz: float) -> np.ndarray:
    """The band-pass's design, cached per band and rate (Hz)."""
    return scipy.signal.butter(4, [lo_hz, hi_hz], btype="bandpass", fs=fs_hz, output="sos")


def sine_tapers(n: int, k: int) -> np.ndarray:
    """The first ``k`` sine tapers of length ``n`` (Riedel & Sidorenko 1995), shape (k, n), each of
    unit energy and orthogonal to the others: a closed-form multitaper set, close to the Slepian
    tapers in leakage, at no eigen-solve per window length."""
    t = np.arange(1, n + 1)
    return np.sqrt(2.0 / (n + 1)) * np.sin(np.pi * np.arange(1, k + 1)[:, None] * t / (n + 1))


# order-envelope lines are as wide as 1 / window duration: data windows up to this factor shorter
# or longer than a model's training windows read as its own (models.evaluate re-cuts the rest;
# import-rig takes a record down to 1 / WINDOW_RATIO of a window in revolutions as one window)
WINDOW_RATIO = 1.5


# the input transform of each model kind, as saved with a trained model (config.json
# "transform"): a model is always fed exactly what it was trained on
TRANSFORM_DEFAULTS = {
    "time": {"whiten": True},
    "order_envelope": {"whiten": True, "smooth_hz": 500.0, "tapers": 3, "fast_length": False},
    "spectrum": {},
}
_CLASSES = {"time": Standardize, "order_envelope": OrderEnvelope, "spectrum": MagnitudeSpectrum}


def make_transform(name: str, params: dict | None = None):
    """The transform for a model input kind (``time``, ``order_envelope``, ``spectrum``),
    with its current defaults or the ``params`` saved with a trained model."""
    if name not in _CLASSES:
        raise ValueError(f"unknown input {name!r} (accepted: {', '.join(_CLASSES)})")
    return _CLASSES[name](**(TRANSFORM_DEFAULTS[name] if params is None else params))


def transform_params(name: str, options: dict | None = None) -> dict:
    """The parameters a model of input ``name`` is trained with (saved in its config.json): the
    kind's defaults with ``options`` over them, any of its transform's parameters (e.g.
    ``{"fast_length": True}``). A key that is no parameter of it is refused with the accepted ones,
    a bad value with the transform's own message, before anything is read or written."""
    if name not in _CLASSES:
        raise ValueError(f"unknown input {name!r} (accepted: {', '.join(_CLASSES)})")
    params = dict(TRANSFORM_DEFAULTS[name])
    if options:
        if not isinstance(options, dict):
            raise TypeError(f"transform options must be a dict of parameter: value, got {options!r}")
        accepted = list(inspect.signature(_CLASSES[name]).parameters)
        unknown = sorted(set(options) - set(accepted))
        if unknown:
            raise ValueError(f"transform option{'s' if len(unknown) > 1 else ''} {', '.join(map(repr, unknown))} "
                             f"{'are' if len(unknown) > 1 else 'is'} not a parameter of the {name} input "
                             f"(accepted: {', '.join(accepted)})")
        params.update(options)
        try:
            json.dumps(params)
        except TypeError:
            raise ValueError(f"transform options must be numbers, booleans, strings or lists (they are saved "
                             f"with the model), got {options!r}") from None
    try:
        make_transform(name, params)
    except (TypeError, ValueError) as e:
        raise ValueError(f"transform options {options!r} of the {name} input: {e}") from None
    return params


def apply_to_chunk(transform, chunk: list) -> np.ndarray:
    """``transform`` over the ``(signal, meta)`` pairs of ``chunk``, stacked: the unit of work a
    process pool gets (``models.train.transform_windows``)."""
    return np.stack([transform(x, meta) for x, meta in chunk])
