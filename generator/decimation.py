"""Decimation of the solver's internal-rate record to the output rate (anti-alias FIR, polyphase).

The filter is ``scipy.signal.resample_poly``'s for ``up = 1, down = m`` (a Kaiser-windowed sinc,
beta 8, 20 m + 1 taps, cutoff at the output Nyquist), centred on every kept sample, so
``decimate(x, m, start, n)`` equals ``resample_poly(x, 1, m, window=("kaiser", 8.0))[start:start + n]``
to rounding. Only the kept samples are computed, straight from the (strided) record column:
resample_poly filtered the whole span and was a third of a run's time outside the kernel.
"""

from __future__ import annotations

import functools

import numpy as np
from numba import njit

WINDOW = ("kaiser", 8.0)  # resample_poly's window for the simulator's records (stop band ~ -80 dB)


@functools.cache
def decimation_filter(m: int) -> np.ndarray:
    """The 20 m + 1 taps (read-only) that resample_poly designs for a decimation by ``m``."""
    if not isinstance(m, int) or m < 2:
        raise ValueError(f"decimation factor must be an integer >= 2, got {m!r}")
    # firwin(20 m + 1, 1 / m, window=WINDOW), written out so that a worker needs no scipy.signal
    # (a second of import): the ideal low-pass sinc at the output Nyquist, Kaiser-windowed, unit DC gain
    n = 20 * m + 1
    h = np.sinc((np.arange(n) - (n - 1) / 2) / m) / m * np.kaiser(n, WINDOW[1])
    h /= h.sum()
    h.flags.writeable = False
    return h


def decimate(x: np.ndarray, m: int, start: int, n: int) -> np.ndarray:
    """Output samples ``start .. start + n - 1`` of ``x`` (1-D, at m times the output rate)
    low-pass filtered and taken every ``m``-th: sample i is sum_k h[k] x[i m + 10 m - k], with
    x = 0 outside the record, as resample_poly pads it."""
    x = np.asarray(x, dtype=np.float64)
    if x.ndim != 1:
        raise ValueError(f"decimate takes one channel (1-D), got shape {x.shape}")
    if start < 0 or n < 0:
        raise ValueError(f"start and n must be >= 0, got {start}, {n}")
    out = np.empty(n)
    # contiguous, and the taps reversed so that both run forwards: the inner loop vectorises
    _fir_down(np.ascontiguousarray(x), decimation_filter(m)[::-1].copy(), m, start, out)
    return out


@njit(cache=True, fastmath={"reassoc", "contract"})
def _fir_down(x, hr, m, start, out):
    """out[j] = sum_k hr[k] x[(start + j) m - half + k] (hr: the taps reversed, 2 half + 1 of
    them), x = 0 outside. One output at a time over a contiguous slice: LLVM vectorises that dot
    product (the sum reassociated), three times faster than four outputs sharing each tap load,
    whose strided accumulators it did not vectorise (1.17 -> 0.39 ms for 32 768 outputs, x6)."""
    nx, nh, n = x.shape[0], hr.shape[0], out.shape[0]
    half = (nh - 1) // 2
    for j in range(n):
        first = (start + j) * m - half  # x index that meets hr[0]
        s = 0.0
        if first >= 0 and first + nh <= nx:
            xs = x[first:first + nh]
            for k in range(nh):
                s += hr[k] * xs[k]
        else:  # at the record's ends
            for k in range(max(0, -first), min(nh, nx - first)):
                s += hr[k] * x[first + k]
        out[j] = s
