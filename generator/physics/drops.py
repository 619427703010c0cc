"""The drop a localized defect makes under a ball (m), compiled for the per-step kernels.

How far the ball centre falls below its healthy path: the ball rides on the defect's two rounded
edges (radius ``edge_radius``, centred beyond its ends) and is capped by the bottom at ``depth``
plus roughness, ``drop = min(entry edge, exit edge, bottom)`` (MODEL_NOTES; eqs. 23-38 of the
paper, with the sign error of the outer-race ``l_phi`` corrected to ``B - A``). The defect's
parameters and its bottom profile are in ``faults.py``; this module is apart from them so that
planning a corpus, which needs only the parameters, does not import numba.
"""

from __future__ import annotations

import math

from numba import njit

from .jit import NO_REFCOUNT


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
