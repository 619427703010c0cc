"""The measurement chain's two compiled loops: a sum of sines and a biquad filter.

Apart from ``sensors.py``, whose ``Measurement`` every run of a corpus plan holds, so that the
client that plans a corpus does not import numba (0.4 s); the chain imports them where it runs.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def sine_sum(n, w, a, phase):
    """The sines of ``_sines`` (w rad per sample), each phasor turned one sample at a time and
    restarted exactly every 256 samples (round-off below 1e-12 of a): one sine and cosine per
    256 samples instead of per sample, a third of the measurement chain's time. Four lines turn
    side by side (four independent recurrences instead of one waiting on itself), each added to
    ``out[i]`` in the lines' order, so the sums are those of one line after another."""
    out = np.zeros(n)
    nl = len(w)
    for j0 in range(0, nl, 4):
        g = min(4, nl - j0)
        cw, sw, zr, zi, aa = np.zeros(4), np.zeros(4), np.zeros(4), np.zeros(4), np.zeros(4)
        for q in range(g):
            cw[q], sw[q], aa[q] = math.cos(w[j0 + q]), math.sin(w[j0 + q]), a[j0 + q]
        for start in range(0, n, 256):
            for q in range(g):
                zr[q] = math.cos(w[j0 + q] * start + phase[j0 + q])
                zi[q] = math.sin(w[j0 + q] * start + phase[j0 + q])
            stop = min(start + 256, n)
            if g == 4:
                r0, r1, r2, r3 = zr[0], zr[1], zr[2], zr[3]
                i0, i1, i2, i3 = zi[0], zi[1], zi[2], zi[3]
                for i in range(start, stop):
                    out[i] = (((out[i] + aa[0] * i0) + aa[1] * i1) + aa[2] * i2) + aa[3] * i3
                    r0, i0 = r0 * cw[0] - i0 * sw[0], r0 * sw[0] + i0 * cw[0]
                    r1, i1 = r1 * cw[1] - i1 * sw[1], r1 * sw[1] + i1 * cw[1]
                    r2, i2 = r2 * cw[2] - i2 * sw[2], r2 * sw[2] + i2 * cw[2]
                    r3, i3 = r3 * cw[3] - i3 * sw[3], r3 * sw[3] + i3 * cw[3]
            else:
                for q in range(g):
                    r, z = zr[q], zi[q]
                    for i in range(start, stop):
                        out[i] += aa[q] * z
                        r, z = r * cw[q] - z * sw[q], r * sw[q] + z * cw[q]
    return out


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
