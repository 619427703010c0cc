"""Nonlinear ball-bearing contact: cage kinematics, ring tilt, defects, Hertz law.

Per ball j at cage angle theta_j (eq. 16) the approach is
``delta_j = dx cos(theta_j) + dy sin(theta_j) - c'_j(theta_j) - drop_j``  (eqs. 17, 39)
with (dx, dy) the journal-minus-housing displacement, c'_j the tilt-modified clearance
(eqs. 8-15) and drop_j the defect drop (``drops.py``); the force on the journal is
``-sum c_b delta_j^n H(delta_j) cos(alpha_j) (cos theta_j, sin theta_j)`` (eq. 18).
Balls that carry no defect see only the smooth ring, so the varying compliance
(f_vc = BPFO) and the load zone emerge from the kinematics.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .bearing import (
    B_C0,
    B_CAGE,
    B_CB,
    B_EXP,
    B_NBALLS,
    B_OFFSETS,
    B_PHASE,
    B_TILT,
    D_ANGLE,
    D_BALL,
    D_BEARING,
    D_DEPTH,
    D_EDGE,
    D_GCOUNT,
    D_GDT,
    D_GSTART,
    D_HALF,
    D_KIND,
    D_RATE,
    D_RBALL,
    D_RCOUNT,
    D_REQ_IN,
    D_REQ_OUT,
    D_RING,
    D_RSTART,
)
from .drops import flat_defect_drop, profile_at, ring_defect_drop, wrap_angle
from .jit import INLINE, NO_REFCOUNT
from .kinds import BALL_SPOT, RACE_OUTER_EDGE


@njit(cache=True)
def ball_states(t, omega, bearing, tilt_clearance, tilt_cos, defect, rough,
                cos_t, sin_t, gap, cos_a):
    """Fill per-ball direction, gap (clearance + drops, m) and cos(alpha) at time t (s):
    kinematic cage, smooth races (the static equilibrium's state)."""
    ball_states_at(t, omega, bearing, tilt_clearance, tilt_cos, defect, rough, np.zeros((0, 0)), 0.0,
                   np.zeros((0, 2, 0)), cos_t, sin_t, gap, cos_a)


@njit(cache=True)
def ball_states_at(t, omega, bearing, tilt_clearance, tilt_cos, defect, rough, slip, slip_dt, race,
                   cos_t, sin_t, gap, cos_a):
    """``ball_states`` of the whole model at time t (s): cage slip (``slip_angle``, as the
    Newmark kernel interpolates it) and race roughness included. The reference integrator
    uses it, so that it solves the model ``simulate`` runs."""
    nb = bearing.shape[0]
    cage_c = np.empty(nb)
    cage_s = np.empty(nb)
    cage_slip = np.zeros(nb)
    has_slip = slip.shape[0] == nb and slip.shape[1] > 1
    for b in range(nb):
        if has_slip:
            cage_slip[b] = slip_angle(slip, slip_dt, b, t)
        cage = bearing[b, B_CAGE] * omega * t + bearing[b, B_PHASE] + cage_slip[b]
        cage_c[b], cage_s[b] = math.cos(cage), math.sin(cage)
    ball_states_rotated(t, omega, cage_c, cage_s, cage_slip, bearing, tilt_clearance, tilt_cos, defect,
                        rough, cos_t, sin_t, gap, cos_a, race)


@njit(cache=True)
def slip_angle(slip, slip_dt, b, t):
    """Cage slip angle (rad) of bearing ``b`` at t (s): linear between the samples of the
    table ``slip`` (``cage_slip_table``), ``slip_dt`` s apart. The Newmark kernel writes the
    same interpolation inline: called from there, under the kernel's fastmath, the result
    differs in the last bits, so records would no longer be reproducible."""
    x = t / slip_dt
    i0 = min(int(x), slip.shape[1] - 2)
    w = x - i0
    return (1.0 - w) * slip[b, i0] + w * slip[b, i0 + 1]


@njit(cache=True, **INLINE, **NO_REFCOUNT)
def ball_states_rotated(t, omega, cage_c, cage_s, cage_slip, bearing, tilt_clearance, tilt_cos, defect,
                        rough, cos_t, sin_t, gap, cos_a, race):
    """``ball_states`` given cos/sin of each bearing's cage angle at t (the solver
    advances them by an exact rotation per step instead of evaluating trig), and the
    cage's slip angle (rad) behind its kinematic position."""
    nb = bearing.shape[0]
    ntab = tilt_clearance.shape[1]
    two_pi = 2.0 * math.pi
    has_race = race.shape[0] == nb and race.shape[2] > 1
    # branches are per bearing, outside the ball loops: this kernel runs at every step
    nmax = (bearing.shape[1] - B_OFFSETS) // 2
    for b in range(nb):
        n = int(bearing[b, B_NBALLS])
        c, s = cage_c[b], cage_s[b]
        c0 = bearing[b, B_C0]
        for j in range(n):
            # ball j at cage + 2 pi j / n (eq. 16): the cage angle rotated by ball j's place
            cj, sj = bearing[b, B_OFFSETS + j], bearing[b, B_OFFSETS + nmax + j]
            cos_t[b, j] = c * cj - s * sj
            sin_t[b, j] = s * cj + c * sj
            gap[b, j] = c0
            cos_a[b, j] = 1.0
        if bearing[b, B_TILT] == 0.0 and not has_race:
            continue
        cage = bearing[b, B_CAGE] * omega * t + bearing[b, B_PHASE] + cage_slip[b]
        for j in range(n):
            th = _turn_fraction(cage + two_pi * j / n)  # ball angle as a fraction of a turn
            if bearing[b, B_TILT] != 0.0:
                x = th * ntab
                i0 = min(int(x), ntab - 1)
                w = x - i0
                i1 = i0 + 1 if i0 + 1 < ntab else 0
                gap[b, j] = (1 - w) * tilt_clearance[b, i0] + w * tilt_clearance[b, i1]
                cos_a[b, j] = (1 - w) * tilt_cos[b, i0] + w * tilt_cos[b, i1]
            if has_race:
                # distributed roughness: outer race fixed, inner race turning with the shaft
                nr = race.shape[2]
                gap[b, j] += _race_height(race, b, 0, th, nr) + _race_height(
                    race, b, 1, _turn_fraction(two_pi * th - omega * t), nr)
    for k in range(defect.shape[0]):
        b = int(defect[k, D_BEARING])
        n = int(bearing[b, B_NBALLS])
        kind = int(defect[k, D_KIND])
        cage = bearing[b, B_CAGE] * omega * t + bearing[b, B_PHASE] + cage_slip[b]
        rs, rc = int(defect[k, D_RSTART]), int(defect[k, D_RCOUNT])
        if kind == BALL_SPOT:  # ball defect: spot on one ball, spinning at the BSF relative to the cage
            j = int(defect[k, D_BALL])
            spot = defect[k, D_ANGLE] + defect[k, D_RATE] * t
            rball = defect[k, D_RBALL]
            track = 1.0  # how far the spot lies inside the contact track (spin-axis wander)
            gc = int(defect[k, D_GCOUNT])
            if gc > 1:
                track = profile_at(rough, int(defect[k, D_GSTART]), gc, t / defect[k, D_GDT])
            gap[b, j] += track * flat_defect_drop(rball * wrap_angle(spot), defect[k, D_HALF], defect[k, D_REQ_OUT],
                                                  defect[k, D_EDGE], defect[k, D_DEPTH], rough, rs, rc)
            gap[b, j] += track * flat_defect_drop(rball * wrap_angle(spot - math.pi), defect[k, D_HALF],
                                                  defect[k, D_REQ_IN], defect[k, D_EDGE], defect[k, D_DEPTH],
                                                  rough, rs, rc)
            continue
        centre = defect[k, D_ANGLE] + defect[k, D_RATE] * t  # fixed (outer) or rotating (inner, eq. 31)
        psi0 = wrap_angle(cage - centre)
        pitch = two_pi / n
        if defect[k, D_HALF] < 0.5 * pitch:
            # shorter than the ball spacing: only the ball nearest the defect can be in it
            j = int(math.floor(0.5 - psi0 / pitch))  # noqa: RUF046 - an int for numba's typing; in [-n/2, n/2], no modulo
            j = j + n if j < 0 else (j - n if j >= n else j)
            psi = wrap_angle(psi0 + pitch * j)
            if -defect[k, D_HALF] < psi < defect[k, D_HALF]:  # the drop is 0 outside: skip its call
                gap[b, j] += ring_defect_drop(psi, defect[k, D_HALF], defect[k, D_RING], defect[k, D_RBALL],
                                              defect[k, D_EDGE], defect[k, D_DEPTH], kind == RACE_OUTER_EDGE, rough,
                                              rs, rc)
            continue
        for j in range(n):
            psi = psi0 + pitch * j
            if psi >= math.pi:
                psi -= two_pi
            gap[b, j] += ring_defect_drop(psi, defect[k, D_HALF], defect[k, D_RING], defect[k, D_RBALL],
                                          defect[k, D_EDGE], defect[k, D_DEPTH], kind == RACE_OUTER_EDGE, rough, rs, rc)


@njit(cache=True, **INLINE, **NO_REFCOUNT)
def _turn_fraction(angle):
    """angle (rad) as a fraction of a turn in [0, 1) (floor, cheaper than float %)."""
    x = angle * (0.5 / math.pi)
    x -= math.floor(x)
    return x if x < 1.0 else 0.0


@njit(cache=True, **INLINE, **NO_REFCOUNT)
def _race_height(race, b, ring, turn, nr):
    """Roughness height (m) of ``ring`` (0 outer, 1 inner) of bearing b at ``turn``
    (fraction of a turn in [0, 1)); positive heights are valleys (they open the gap)."""
    x = turn * nr
    i0 = min(int(x), nr - 1)
    w = x - i0
    return (1.0 - w) * race[b, ring, i0] + w * race[b, ring, i0 + 1 if i0 + 1 < nr else 0]


@njit(cache=True, **INLINE, **NO_REFCOUNT)
def contact_forces(r, bearing, cos_t, sin_t, gap, cos_a, f, jac, qmax):
    """Contact force on each journal f (N), its exact Jacobian df/dr, and max ball load.

    ``r`` holds (dx, dy) per bearing (m); ``jac`` is block-diagonal 2x2 per bearing.
    """
    nb = bearing.shape[0]
    for b in range(nb):
        n = int(bearing[b, B_NBALLS])
        cb, ex = bearing[b, B_CB], bearing[b, B_EXP]
        dx, dy = r[2 * b], r[2 * b + 1]
        fx = fy = jxx = jxy = jyy = 0.0
        qm = 0.0
        for j in range(n):
            c, s = cos_t[b, j], sin_t[b, j]
            d = dx * c + dy * s - gap[b, j]
            if d > 0.0:
                if ex == 1.5:
                    sq = math.sqrt(d)
                    q = cb * d * sq
                    dq = 1.5 * cb * sq
                else:
                    q = cb * d**ex
                    dq = ex * q / d
                qm = max(qm, q)
                ca = cos_a[b, j]
                fx -= q * ca * c
                fy -= q * ca * s
                jxx -= dq * ca * c * c
                jxy -= dq * ca * c * s
                jyy -= dq * ca * s * s
        f[2 * b], f[2 * b + 1] = fx, fy
        i = 2 * b
        jac[i, i], jac[i, i + 1], jac[i + 1, i], jac[i + 1, i + 1] = jxx, jxy, jxy, jyy
        qmax[b] = qm
