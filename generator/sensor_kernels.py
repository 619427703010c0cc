"""The measurement chain's two compiled loops: a sum of sines and a biquad filter.

Apart from ``sensors.py``, whose ``Measurement`` every run of a corpus plan holds, so that the
client that plans a corpus does not import numba (0.4 s); the chain imports them where it runs.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

RESTART = 256  # samples between a recurrence's exact restarts


@njit(cache=True)
def sine_sum(n, w, a, phase):
    """The sines of ``_sines`` (w rad per sample) by the three-term recurrence of a sinusoid,
    s[i + 1] = 2 cos(w) s[i] - s[i - 1] with the amplitude folded into s (one multiply-add a sample
    instead of a complex turn's four multiplies), restarted exactly every RESTART samples: as accurate
    as the turned phasor it replaced (4e-11 of a over 1e5 samples from 0.5 Hz to the Nyquist frequency,
    the arguments' own rounding; ``_two_samples``). Four recurrences run side by side, since each waits on
    itself: four lines at once, and each line left over in four stretches of RESTART samples. Each
    line is added to ``out[i]`` in the lines' order, so the sums are those of one line after another."""
    out = np.zeros(n)
    nl = len(w)
    grouped = nl - nl % 4
    for j0 in range(0, grouped, 4):
        k0, k1, k2, k3 = (2.0 * math.cos(w[j0]), 2.0 * math.cos(w[j0 + 1]), 2.0 * math.cos(w[j0 + 2]),
                          2.0 * math.cos(w[j0 + 3]))
        for start in range(0, n, RESTART):
            p0, s0 = _two_samples(a[j0], w[j0], phase[j0], start)
            p1, s1 = _two_samples(a[j0 + 1], w[j0 + 1], phase[j0 + 1], start)
            p2, s2 = _two_samples(a[j0 + 2], w[j0 + 2], phase[j0 + 2], start)
            p3, s3 = _two_samples(a[j0 + 3], w[j0 + 3], phase[j0 + 3], start)
            for i in range(start, min(start + RESTART, n)):
                out[i] = (((out[i] + s0) + s1) + s2) + s3
                p0, s0 = s0, k0 * s0 - p0
                p1, s1 = s1, k1 * s1 - p1
                p2, s2 = s2, k2 * s2 - p2
                p3, s3 = s3, k3 * s3 - p3
    for j in range(grouped, nl):
        k, aj, wj, pj = 2.0 * math.cos(w[j]), a[j], w[j], phase[j]
        whole = n - n % (4 * RESTART)  # stretches of four restarts, side by side
        for start in range(0, whole, 4 * RESTART):
            p0, s0 = _two_samples(aj, wj, pj, start)
            p1, s1 = _two_samples(aj, wj, pj, start + RESTART)
            p2, s2 = _two_samples(aj, wj, pj, start + 2 * RESTART)
            p3, s3 = _two_samples(aj, wj, pj, start + 3 * RESTART)
            for i in range(start, start + RESTART):
                out[i] += s0
                out[i + RESTART] += s1
                out[i + 2 * RESTART] += s2
                out[i + 3 * RESTART] += s3
                p0, s0 = s0, k * s0 - p0
                p1, s1 = s1, k * s1 - p1
                p2, s2 = s2, k * s2 - p2
                p3, s3 = s3, k * s3 - p3
        for start in range(whole, n, RESTART):
            p0, s0 = _two_samples(aj, wj, pj, start)
            for i in range(start, min(start + RESTART, n)):
                out[i] += s0
                p0, s0 = s0, k * s0 - p0
    return out


@njit(cache=True, inline="always")
def _two_samples(a, w, phase, i):
    """a sin(w (i - 1) + phase) and a sin(w i + phase): a recurrence's exact start at sample i. The
    earlier one is turned back from the later by w exactly (not from its own rounded argument): the
    recurrence amplifies a difference of their phases by 1 / sin(w) (40 x at 0.496 of the rate, where
    w i rounds at 1e-11 rad a few seconds in); a phase error both share it does not."""
    theta = w * i + phase
    s, c = math.sin(theta), math.cos(theta)
    return a * (s * math.cos(w) - c * math.sin(w)), a * s


@njit(cache=True)
def biquad(b, a, x):
    """``scipy.signal.lfilter(b, a, x)`` for 3 taps and a[0] = 1, from rest: the transposed direct
    form II in lfilter's own order of operations, so that a worker needs no scipy.signal."""
    y = np.empty_like(x)
    z0 = z1 = 0.0
    for i in range(x.shape[0]):
        xi = x[i]
        yi = z0 + b[0] * xi
        z0 = z1 + xi * b[1] - yi * a[1]
        z1 = xi * b[2] - yi * a[2]
        y[i] = yi
    return y
