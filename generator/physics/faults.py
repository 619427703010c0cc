"""Localized raceway and ball defects with rounded edges, and their roughness.

The defect adds a *drop*: how far the ball centre falls (m) below its healthy path,
which the contact law subtracts from the ball's approach. One formula covers both of
the paper's cases (ball reaches / does not reach the defect bottom): the ball rides on
the two rounded edges (radius ``edge_radius``, centred beyond the ends of the defect)
and is capped by the bottom at ``depth`` plus roughness,
``drop = min(entry edge, exit edge, bottom)`` (MODEL_NOTES; eqs. 23-38 of the paper,
with the sign error of the outer-race ``l_phi`` corrected to ``B - A``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from ..limits import check_ranges, within
from .jit import NO_REFCOUNT
from .kinds import KINDS

DEFECT_KINDS = tuple(KINDS)  # the registry's (physics/kinds: one module per kind)


@dataclass(frozen=True)
class LocalDefect:
    """A localized defect (spall, slot, pit) on one bearing (SI units).

    ``angle`` is the defect centre's angular position: fixed in space for the outer
    race, the initial position on the rotating inner ring (eq. 31), the initial spot
    phase on the ball. Roughness (eqs. 40-43) is an RMS height and a correlation
    length of the Gaussian-filtered random bottom. ``track_fraction`` < 1 makes a ball
    defect's strikes intermittent (the ball's spin axis wanders; ``bearing.with_track_gates``).
    """

    kind: str
    bearing: int  # 0-based bearing index
    length: float = field(metadata=within(0.0, None, lo_open=True, unit="m"))  # along the rolling direction
    depth: float = field(metadata=within(0.0, None, lo_open=True, unit="m"))
    edge_radius: float = field(default=0.0, metadata=within(0.0, unit="m"))
    angle: float = -math.pi / 2  # rad; default: bottom of the load zone (outer race)
    roughness_rms: float = field(default=0.0, metadata=within(0.0, unit="m"))
    # m; 0 picks length / 20
    roughness_correlation: float = field(default=0.0, metadata=within(0.0, unit="m"))
    ball_index: int = field(default=0, metadata=within(0))  # which ball carries a ball defect
    # ball defect: share of the time the spot is in the contact track
    track_fraction: float = field(default=1.0, metadata=within(0.0, 1.0, lo_open=True))

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"defect kind must be one of {', '.join(KINDS)}, got {self.kind!r}")
        check_ranges(self, "defect")
        if not KINDS[self.kind].intermittent and self.track_fraction != 1.0:
            raise ValueError(f"track_fraction applies to intermittent kinds only "
                             f"({', '.join(k for k, v in KINDS.items() if v.intermittent)}); "
                             f"{self.kind} defects are always in the track")


def roughness_profile(defect: LocalDefect, rng: np.random.Generator, n_points: int = 256) -> np.ndarray:
    """Bottom-height profile (m) across the defect length, eqs. 40-43.

    A random matrix R is convolved with a Gaussian filter G (sigma = correlation
    length in grid cells), D' = R * G; one slice along the rolling direction is
    scaled to the requested RMS. Positive values raise the bottom (shallower).
    """
    if defect.roughness_rms == 0.0:
        return np.zeros(n_points)
    corr = defect.roughness_correlation or defect.length / 20.0
    cell = defect.length / (n_points - 1)
    sigma = max(corr / cell, 0.5)
    half = math.ceil(3 * sigma)
    grid = np.arange(-half, half + 1)
    g1 = np.exp(-grid**2 / (2 * sigma**2)) / (math.sqrt(2 * math.pi) * sigma)  # eq. 42 = g1(x) g1(y)
    raw = rng.standard_normal((2 * half + 8, n_points + 2 * half))  # eq. 41
    # eq. 43, D' = R * G, for the one slice used (row 4 of the 8 'valid' rows): the Gaussian is
    # separable, so the slice is the rows under the kernel weighted by g1, then convolved with g1
    # along the rolling direction; the whole 2-D convolution gave the same row at 10x the cost
    line = np.convolve(g1 @ raw[4:4 + len(grid)], g1, mode="valid")[:n_points]
    line = line - line.mean()
    return line * (defect.roughness_rms / max(line.std(), 1e-300))


@njit(cache=True)
def wrap_angle(a):
    """Wrap to [-pi, pi) (floor, cheaper than float %; runs per step in the solver)."""
    w = a - 2.0 * math.pi * math.floor((a + math.pi) * (0.5 / math.pi))
    return w if w < math.pi else -math.pi


@njit(cache=True, **NO_REFCOUNT)
def _edge_outer(phi, ro, rb, re):
    """Outer-race edge, ``phi`` rad inside the defect end: triangle O-O'-O_b (eq. 24),
    |OO'| = r_o + r, |O'O_b| = r + r_b, ball centre at l = B - A (the printed A + B is a
    sign error), drop = l - (r_o - r_b)."""
    a = (ro + re) * math.sin(phi)
    s = (re + rb) ** 2 - a * a
    if s < 0.0:
        return math.inf  # the ball cannot reach this edge
    return (ro + re) * math.cos(phi) - math.sqrt(s) - (ro - rb)


@njit(cache=True, **NO_REFCOUNT)
def _edge_inner(phi, ri, rb, re):
    """Inner-race edge: ball centre at l = C + D (eqs. 32-34), drop = (r_i + r_b) - l."""
    a = (ri - re) * math.sin(phi)
    s = (re + rb) ** 2 - a * a
    if s < 0.0:
        return math.inf
    return (ri + rb) - (ri - re) * math.cos(phi) - math.sqrt(s)


@njit(cache=True, **NO_REFCOUNT)
def _edge_flat(d, r_eq, re):
    """Drop of a sphere of radius r_eq, d m past a rounded edge of a pit in a plane."""
    rr = r_eq + re
    if d >= rr:
        return math.inf
    return rr - math.sqrt(rr * rr - d * d)


@njit(cache=True, **NO_REFCOUNT)
def _bottom(u, depth, rough, start, count):
    """Depth (m) of the bottom at normalised position u in [0, 1], roughness included."""
    if count == 0:
        return depth
    return max(depth - profile_at(rough, start, count, u * (count - 1)), 0.0)


@njit(cache=True, **NO_REFCOUNT)
def profile_at(values, start, count, x):
    """Linear interpolation of ``values[start:start + count]`` at fractional index x >= 0
    (held linear past the last sample); profiles and gates packed in one array use it."""
    i = min(int(x), count - 2)
    w = x - i
    return (1.0 - w) * values[start + i] + w * values[start + i + 1]


@njit(cache=True, **NO_REFCOUNT)
def ring_defect_drop(psi, half_angle, ring_radius, ball_radius, edge_radius, depth,
                     is_outer, rough, start, count):
    """Drop (m) of a ball at angle ``psi`` (rad) from a raceway defect's centre."""
    if psi <= -half_angle or psi >= half_angle:
        return 0.0
    phi1 = psi + half_angle
    phi2 = half_angle - psi
    if is_outer:
        e = min(_edge_outer(phi1, ring_radius, ball_radius, edge_radius),
                _edge_outer(phi2, ring_radius, ball_radius, edge_radius))
    else:
        e = min(_edge_inner(phi1, ring_radius, ball_radius, edge_radius),
                _edge_inner(phi2, ring_radius, ball_radius, edge_radius))
    bottom = _bottom(phi1 / (2.0 * half_angle), depth, rough, start, count)
    return max(0.0, min(e, bottom))


@njit(cache=True, **NO_REFCOUNT)
def flat_defect_drop(x, half_length, r_eq, edge_radius, depth, rough, start, count):
    """Drop (m) at arc position ``x`` (m) from the centre of a pit, flat-equivalent contact.

    Used for a ball defect meeting a race: to second order the gap between two curved
    bodies depends only on their relative curvature 1/r_eq = 1/r_ball +- 1/r_race.
    """
    if x <= -half_length or x >= half_length:
        return 0.0
    d1 = x + half_length
    d2 = half_length - x
    e = min(_edge_flat(d1, r_eq, edge_radius), _edge_flat(d2, r_eq, edge_radius))
    bottom = _bottom(d1 / (2.0 * half_length), depth, rough, start, count)
    return max(0.0, min(e, bottom))
