"""Nonlinear ball-bearing contact: cage kinematics, ring tilt, defects, Hertz law.

Per ball j at cage angle theta_j (eq. 16) the approach is
``delta_j = dx cos(theta_j) + dy sin(theta_j) - c'_j(theta_j) - drop_j``  (eqs. 17, 39)
with (dx, dy) the journal-minus-housing displacement, c'_j the tilt-modified clearance
(eqs. 8-15) and drop_j the defect drop (``faults.py``); the force on the journal is
``-sum c_b delta_j^n H(delta_j) cos(alpha_j) (cos theta_j, sin theta_j)`` (eq. 18).
Balls that carry no defect see only the smooth ring, so the varying compliance
(f_vc = BPFO) and the load zone emerge from the kinematics.
"""

from __future__ import annotations

import math
import statistics
from dataclasses import dataclass, field, replace

import numpy as np
from numba import njit

from ..rig import BearingGeometry
from .faults import (
    flat_defect_drop,
    profile_at,
    ring_defect_drop,
    roughness_profile,
    wrap_angle,
)
from .jit import INLINE, NO_REFCOUNT
from .kinds import BALL_SPOT, KINDS, RACE_OUTER_EDGE

TILT_TABLE_SIZE = 4096  # samples of c'(theta), cos(alpha(theta)) over one turn


@dataclass(frozen=True)
class RingTilt:
    """Static inner/outer ring tilt about x and y (rad), fixed in space (paper's assumption)."""

    inner_x: float = 0.0
    inner_y: float = 0.0
    outer_x: float = 0.0
    outer_y: float = 0.0

    def __post_init__(self) -> None:
        for name in ("inner_x", "inner_y", "outer_x", "outer_y"):
            if abs(getattr(self, name)) > math.radians(2.0):
                raise ValueError(f"tilt.{name} must be within +-2 deg, got {math.degrees(getattr(self, name)):.3f} deg")

    @property
    def any(self) -> bool:
        return any((self.inner_x, self.inner_y, self.outer_x, self.outer_y))


def tilt_contact_geometry(geom: BearingGeometry, tilt: RingTilt, theta: np.ndarray):
    """Per-ball contact angle alpha (rad) and clearance c' (m) at angles ``theta``.

    Eqs. 8-11 (inner ring) and 12-15 (outer ring); when both rings tilt, the two
    clearance changes and contact angles are superposed (first order). Zero tilt
    gives alpha = 0 and c' = c0 exactly.
    """
    theta = np.asarray(theta, dtype=float)
    c0, a0 = geom.radial_clearance, geom.curvature_centre_offset
    s, c = np.sin(theta), np.cos(theta)
    alpha = np.zeros_like(theta)
    clearance = np.full_like(theta, c0)
    for lever, px, py, sign in (
        (geom.inner_tilt_lever, tilt.inner_x, tilt.inner_y, -1.0),  # eq. 8-11
        (geom.outer_tilt_lever, tilt.outer_x, tilt.outer_y, +1.0),  # eq. 12-15
    ):
        if px == 0.0 and py == 0.0:
            continue
        A = s * math.sin(px) - c * math.sin(py)
        B = np.sqrt(s**2 * (1 - math.cos(px)) ** 2 + c**2 * (1 - math.cos(py)) ** 2)
        base2 = (a0 - c0) ** 2 * c**2 + ((a0 - c0) * s + sign * lever * B) ** 2
        a_j = np.arctan(lever * A / np.sqrt(base2))
        c_j = (a0 - np.sqrt(lever**2 * A**2 + base2)) / np.cos(a_j)
        alpha += a_j
        clearance += c_j - c0
    return alpha, clearance


@dataclass(frozen=True)
class BearingArrays:
    """Flat numeric description of all bearings and defects for the compiled kernel."""

    bearing: np.ndarray  # (nb, B_OFFSETS + 2 max_balls) float, see B_* columns
    tilt_clearance: np.ndarray  # (nb, TILT_TABLE_SIZE) m
    tilt_cos: np.ndarray  # (nb, TILT_TABLE_SIZE)
    defect: np.ndarray  # (nd, N_DEFECT_COLUMNS) float, see D_* columns
    rough: np.ndarray  # concatenated roughness profiles (m)
    max_balls: int
    slip: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))  # (nb, n) cage slip angle (rad)
    race: np.ndarray = field(default_factory=lambda: np.zeros((0, 2, 0)))  # (nb, 2, n) race roughness (m)
    slip_dt: float = 0.0  # s between slip samples


# bearing columns
B_NBALLS, B_CB, B_EXP, B_CAGE, B_C0, B_PHASE, B_TILT, B_RBALL = range(8)
B_OFFSETS = 8  # then cos(2 pi j / n) for j < max_balls, then the sines: ball j's place in the cage
# defect columns
(D_KIND, D_BEARING, D_ANGLE, D_HALF, D_RING, D_EDGE, D_DEPTH, D_RATE, D_BALL,
 D_REQ_OUT, D_REQ_IN, D_RSTART, D_RCOUNT, D_RBALL, D_GSTART, D_GCOUNT, D_GDT) = range(17)
N_DEFECT_COLUMNS = 17
# ``rough`` holds, concatenated, each defect's bottom profile (D_RSTART, D_RCOUNT) and, for a
# ball defect with intermittent contact, its track gate in time (D_GSTART, D_GCOUNT, D_GDT s)


def build_bearing_arrays(geoms, tilts, defects, omega, rng) -> BearingArrays:
    """Pack bearings (geometry, tilt) and defects at shaft speed ``omega`` (rad/s)."""
    nb = len(geoms)
    max_balls = int(max(g.n_balls for g in geoms))
    bearing = np.zeros((nb, B_OFFSETS + 2 * max_balls))
    tc = np.zeros((nb, TILT_TABLE_SIZE))
    tcos = np.ones((nb, TILT_TABLE_SIZE))
    grid = np.arange(TILT_TABLE_SIZE) * (2 * math.pi / TILT_TABLE_SIZE)
    for b, (g, t) in enumerate(zip(geoms, tilts)):
        bearing[b, :B_OFFSETS] = [g.n_balls, g.hertz_constant, g.hertz_exponent, g.cage_ratio(),
                                  g.radial_clearance, 0.0, float(t.any), g.ball_radius]
        place = 2 * math.pi * np.arange(g.n_balls) / g.n_balls
        bearing[b, B_OFFSETS:B_OFFSETS + g.n_balls] = np.cos(place)
        bearing[b, B_OFFSETS + max_balls:B_OFFSETS + max_balls + g.n_balls] = np.sin(place)
        if t.any:
            alpha, clr = tilt_contact_geometry(g, t, grid)
            tc[b], tcos[b] = clr, np.cos(alpha)
        else:  # what the tables hold at zero tilt (alpha = 0, c' = c0 exactly), without the grid's trigonometry
            tc[b] = g.radial_clearance
    rows, rough = [], [np.zeros(0)]
    start = 0
    for d in defects:
        if not 0 <= d.bearing < nb:
            raise ValueError(f"defect on bearing {d.bearing + 1}, but the rig has {nb} bearings")
        g = geoms[d.bearing]
        rb = g.ball_radius
        prof = roughness_profile(d, rng) if d.roughness_rms > 0 else np.zeros(0)
        kind = KINDS[d.kind]
        packed = kind.pack(d, g, omega)  # the kind's own module (physics/kinds)
        req_out = 1.0 / (1.0 / rb - 1.0 / g.outer_raceway_radius)
        req_in = 1.0 / (1.0 / rb + 1.0 / g.inner_raceway_radius)
        rows.append([kind.geometry, d.bearing, d.angle, packed.half, packed.ring_radius, d.edge_radius, d.depth,
                     packed.rate, d.ball_index, req_out, req_in, start, len(prof), rb, 0, 0, 0.0])
        rough.append(prof)
        start += len(prof)
    defect = np.array(rows, dtype=float).reshape(len(rows), N_DEFECT_COLUMNS)
    return BearingArrays(bearing, tc, tcos, defect, np.concatenate(rough), max_balls)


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
            gap[b, j] += ring_defect_drop(psi, defect[k, D_HALF], defect[k, D_RING], defect[k, D_RBALL],
                                          defect[k, D_EDGE], defect[k, D_DEPTH], kind == RACE_OUTER_EDGE, rough, rs, rc)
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


def with_track_gates(arrays: BearingArrays, defects, duration: float, rng: np.random.Generator,
                     dt: float = 2.5e-4) -> BearingArrays:
    """``arrays`` with a track gate for every ball defect whose ``track_fraction`` < 1.

    A real ball's spin axis wanders, so a spot on it enters the contact track only part of
    the time and its strikes come and go (Harsha 2005; why ball faults are the hardest in
    every data set). The gate is 1 in the track and 0 outside: a smoothed threshold of
    Gaussian noise band-limited to a tenth of the ball spin frequency (the axis wanders over
    several spin turns), above its threshold ``track_fraction`` of the time.
    """
    rows = arrays.defect.copy()
    parts = [arrays.rough]
    start = len(arrays.rough)
    n = fast_length(int(np.ceil(duration / dt)) + 2)
    for k, d in enumerate(defects):
        if not KINDS[d.kind].intermittent or d.track_fraction >= 1.0:
            continue
        gate = track_gate(n, dt, d.track_fraction, 0.1 * rows[k, D_RATE] / (2 * math.pi), rng)
        rows[k, D_GSTART], rows[k, D_GCOUNT], rows[k, D_GDT] = start, n, dt
        parts.append(gate)
        start += n
    return replace(arrays, defect=rows, rough=np.concatenate(parts))


def track_gate(n: int, dt: float, fraction: float, bandwidth_hz: float, rng: np.random.Generator,
               softness: float = 0.15) -> np.ndarray:
    """n samples (dt s apart) in [0, 1], near 1 a ``fraction`` of the time, varying below
    ``bandwidth_hz``: a smoothstep of band-limited unit Gaussian noise around its
    (1 - fraction) quantile, ``softness`` wide (no step, so no numerical impact)."""
    xi = band_limited_noise((n,), dt, bandwidth_hz, rng)
    u = np.clip((xi - statistics.NormalDist().inv_cdf(1.0 - fraction)) / softness + 0.5, 0.0, 1.0)
    return u * u * (3.0 - 2.0 * u)


def allocate_ball_states(arrays: BearingArrays):
    """Per-ball work arrays (cos, sin, gap, cos alpha) sized for ``arrays``."""
    nb, nmax = len(arrays.bearing), arrays.max_balls
    return (np.zeros((nb, nmax)), np.zeros((nb, nmax)), np.zeros((nb, nmax)), np.ones((nb, nmax)))


def cage_slip_table(n_bearings: int, duration: float, cage_hz: float, slip_rms: float,
                    bandwidth_hz: float, rng: np.random.Generator, dt: float = 2.5e-4):
    """Random cage slip: angle (rad) by which each cage lags/leads its kinematic position.

    Real rolling elements slip (1-2 % speed fluctuation, Randall & Antoni 2011), which
    jitters impact times and smears the defect harmonics. The cage speed deviation is
    band-limited Gaussian noise (RMS ``slip_rms`` of the cage speed, below
    ``bandwidth_hz``); the slip angle is its integral.
    """
    n = fast_length(int(np.ceil(duration / dt)) + 2)
    eps = slip_rms * band_limited_noise((n_bearings, n), dt, bandwidth_hz, rng)
    return np.cumsum(eps, axis=1) * (2 * np.pi * cage_hz * dt), dt


def fast_length(n: int) -> int:
    """The least length >= ``n`` whose real FFT is fast. A table that covers a run can be longer
    than the run, and a length with a large prime factor costs ten times as much: the cage-slip
    table of a 1.4 s run, 5602 = 2 x 2801 samples, took 5 ms of its 25 ms model build.

    The least 5-smooth number (2^a 3^b 5^c), which is what ``scipy.fft.next_fast_len(n, real=True)``
    returns (a test compares them): computed here, scipy.fft's import (0.2 s) stays out of the plan."""
    if n < 1:
        raise ValueError(f"fast_length needs n >= 1, got {n}")
    best, p5 = 2 * n, 1  # a power of two at or above n is at most 2n - 1
    while p5 < best:
        p35 = p5
        while p35 < best:
            m = p35
            while m < n:
                m *= 2
            best = min(best, m)
            p35 *= 3
        p5 *= 5
    return best


def band_limited_noise(shape, dt: float, bandwidth_hz: float, rng: np.random.Generator) -> np.ndarray:
    """Gaussian noise of ``shape`` (samples dt s apart along the last axis), zero mean, unit
    standard deviation per row, with no content above ``bandwidth_hz``."""
    # drawn as its spectrum: white Gaussian noise's real FFT has independent complex Gaussian bins, so
    # the bins in (0, bandwidth] are drawn alone (a few dozen of thousands) and one inverse FFT
    # makes the rows; the same statistics as filtering a white draw, at a third of its cost
    n = shape[-1]
    kmax = min(int(np.floor(bandwidth_hz * n * dt + 1e-9)), n // 2)  # bins k / (n dt) <= bandwidth
    spec = np.zeros((*shape[:-1], n // 2 + 1), dtype=complex)
    if kmax > 0:
        draw = rng.standard_normal((*shape[:-1], kmax, 2))
        spec[..., 1:kmax + 1] = draw[..., 0] + 1j * draw[..., 1]
    x = np.fft.irfft(spec, n, axis=-1)
    return x / (x.std(axis=-1, keepdims=True) + 1e-300)


def race_roughness_table(geoms, rng: np.random.Generator, n: int = 8192, correlation: float = 0.2e-3):
    """Seeded Gaussian-filtered random profiles of both raceways of each bearing (m).

    The same Gaussian-filter construction as the defect roughness (eqs. 40-43), around
    the whole race: correlation length ``correlation`` (m), RMS ``race_roughness``.
    Healthy bearings are excited by it all the time, through the same structure as faults.
    """
    table = np.zeros((len(geoms), 2, n))
    for b, g in enumerate(geoms):
        for ring, radius in ((0, g.outer_raceway_radius), (1, g.inner_raceway_radius)):
            if g.race_roughness == 0:
                continue
            sigma = max(correlation / (2 * math.pi * radius / n), 0.5)
            spec = np.fft.rfft(rng.standard_normal(n))
            k = np.arange(len(spec))
            spec *= np.exp(-0.5 * (2 * np.pi * k * sigma / n) ** 2)  # periodic Gaussian filter
            spec[0] = 0
            prof = np.fft.irfft(spec, n)
            table[b, ring] = prof * (g.race_roughness / (prof.std() + 1e-300))
    return table
