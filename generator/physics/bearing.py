"""A bearing's parameters and the arrays the contact kernels read: ring tilt (eqs. 8-15),
bearings and defects packed by named columns, cage slip, race roughness and track gates.

The contact law itself (eqs. 16-18), compiled, is in ``contact.py``; this module is apart from
it so that planning a corpus, which needs only the parameters, does not import numba.
"""

from __future__ import annotations

import math
import statistics
from dataclasses import dataclass, field, replace

import numpy as np

from ..rig import BearingGeometry
from .faults import roughness_profile
from .kinds import KINDS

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
