"""Bearing geometry, Hertz contact and ring tilt against independent results."""

import itertools
import math

import numpy as np
import pytest
from rotorfault.generator.physics.bearing import (
    RingTilt,
    allocate_ball_states,
    build_bearing_arrays,
    tilt_contact_geometry,
)
from rotorfault.generator.physics.contact import ball_states, contact_forces
from rotorfault.generator.rig import BearingGeometry

PAPER = BearingGeometry.from_raceway_radii(8, 14.55e-3, 19.98e-3, 2e-6)
CWRU = BearingGeometry(9, 7.94e-3, 39.04e-3)


def test_paper_bearing_reading_of_model_notes():
    # MODEL_NOTES: d_b = 5.428 mm, c_b ~ 7.2e9 N/m^1.5, at 1500 rpm cage 10.534 Hz,
    # f_vc = BPFO = 84.275 Hz, BPFI = 115.725 Hz (eq. 16 with raceway radii).
    assert PAPER.ball_diameter == pytest.approx(5.428e-3, rel=1e-9)
    assert PAPER.hertz_constant == pytest.approx(7.2e9, rel=0.02)
    f = PAPER.characteristic_frequencies(25.0)
    assert f["ftf"] == pytest.approx(10.534, rel=2e-4)
    assert f["bpfo"] == pytest.approx(84.275, rel=2e-4)
    assert f["bpfi"] == pytest.approx(115.725, rel=2e-4)


def test_cwru_6205_published_defect_frequencies():
    # CWRU's published multiples of running speed for the drive-end 6205
    o = CWRU.characteristic_orders()
    assert o["bpfo"] == pytest.approx(3.5848, abs=1e-4)
    assert o["bpfi"] == pytest.approx(5.4152, abs=1e-4)
    assert 2 * o["bsf"] == pytest.approx(4.7135, abs=1e-3)
    assert o["ftf"] == pytest.approx(0.39828, abs=1e-4)


def test_zero_tilt_gives_zero_contact_angle_and_nominal_clearance():
    theta = np.linspace(0, 2 * np.pi, 97)
    alpha, c = tilt_contact_geometry(PAPER, RingTilt(), theta)
    assert np.all(alpha == 0.0)
    assert np.all(c == PAPER.radial_clearance)
    # an explicit zero through the formulas (not the shortcut) must agree to rounding
    alpha, c = tilt_contact_geometry(PAPER, RingTilt(inner_x=1e-300), theta)
    np.testing.assert_allclose(c, PAPER.radial_clearance, atol=1e-18)


def test_stribeck_load_distribution_at_zero_clearance():
    geom = BearingGeometry(9, 7.94e-3, 39.04e-3, radial_clearance=0.0)
    # put a ball at the bottom of the load zone
    fr = 2000.0
    arrays = build_bearing_arrays([geom], [RingTilt()], [], 1.0, np.random.default_rng(0))
    arrays.bearing[0, 5] = -math.pi / 2
    q, _, states = _static_ball_loads_arrays(arrays, geom, fr)
    sin_t = states[1][0, :9]
    # equilibrium: vertical components of the ball loads sum to the load
    assert np.sum(q * -sin_t[: len(q)]) == pytest.approx(fr, rel=1e-6)
    assert q.max() == pytest.approx(4.37 * fr / 9, rel=0.05)


def _static_ball_loads_arrays(arrays, geom, radial_load):
    states = allocate_ball_states(arrays)
    ball_states(0.0, 1.0, arrays.bearing, arrays.tilt_clearance, arrays.tilt_cos, arrays.defect,
                arrays.rough, *states)
    r = np.array([0.0, -1e-6])
    f, jac, qmax = np.zeros(2), np.zeros((2, 2)), np.zeros(1)
    for _ in range(200):
        contact_forces(r, arrays.bearing, *states, f, jac, qmax)
        g = f - np.array([0.0, radial_load])
        if np.abs(g).max() < 1e-9 * radial_load:
            break
        r = r + np.clip(np.linalg.solve(jac - 1e3 * np.eye(2), -g), -1e-6, 1e-6)
    n = geom.n_balls
    cos_t, sin_t, gap = states[0][0, :n], states[1][0, :n], states[2][0, :n]
    delta = r[0] * cos_t + r[1] * sin_t - gap
    return geom.hertz_constant * np.clip(delta, 0, None) ** 1.5, f, states


def test_contact_jacobian_matches_finite_differences():
    arrays = build_bearing_arrays([PAPER], [RingTilt(outer_x=math.radians(0.1))], [], 1.0,
                                  np.random.default_rng(0))
    states = allocate_ball_states(arrays)
    ball_states(0.013, 157.0, arrays.bearing, arrays.tilt_clearance, arrays.tilt_cos, arrays.defect,
                arrays.rough, *states)
    r = np.array([3e-6, -8e-6])
    f, jac, qm = np.zeros(2), np.zeros((2, 2)), np.zeros(1)
    contact_forces(r, arrays.bearing, *states, f, jac, qm)
    num = np.zeros((2, 2))
    for k in range(2):
        h = np.zeros(2)
        h[k] = 1e-11
        fp, fm = np.zeros(2), np.zeros(2)
        contact_forces(r + h, arrays.bearing, *states, fp, np.zeros((2, 2)), qm)
        contact_forces(r - h, arrays.bearing, *states, fm, np.zeros((2, 2)), qm)
        num[:, k] = (fp - fm) / 2e-11
    np.testing.assert_allclose(jac, num, rtol=1e-5)


def test_max_ball_load_rises_steeply_with_inner_ring_tilt():
    # MODEL_NOTES: 4.8 N at no tilt -> ~984 N at 0.4 deg (f = 0.52/0.53). The paper's
    # own 3.745 N -> 473.9 N is reported beside ours in docs/MODEL.md.
    loads = []
    for deg in (0.0, 0.1, 0.2, 0.3, 0.4):
        tilt = RingTilt(inner_x=math.radians(deg))
        alpha, c = tilt_contact_geometry(PAPER, tilt, np.linspace(0, 2 * np.pi, 721))
        interference = np.clip(-c, 0, None)
        loads.append(PAPER.hertz_constant * interference.max() ** 1.5)
    assert loads[0] == 0.0  # positive clearance, no load: no contact without tilt
    assert all(b > a for a, b in itertools.pairwise(loads[1:]))
    assert loads[-1] > 300.0  # hundreds of newtons at 0.4 deg
    assert loads[-1] / loads[2] > 2.5  # steep, nonlinear growth
    alpha, _ = tilt_contact_geometry(PAPER, RingTilt(outer_x=math.radians(0.2)), np.linspace(0, 2 * np.pi, 721))
    assert math.degrees(np.abs(alpha).max()) == pytest.approx(10.0, abs=3.0)  # "about +-10 deg"


def test_balls_that_would_overlap_on_the_pitch_circle_are_refused():
    """The 6205's 7.94 mm balls on a 39.04 mm pitch circle: neighbours sit D sin(pi / n) apart, so at
    most floor(pi / asin(d / D)) = 15 fit (a full-complement bearing); 16 would overlap."""
    d, pd = 7.94e-3, 39.04e-3
    most = math.floor(math.pi / math.asin(d / pd))
    assert most == 15
    BearingGeometry(n_balls=most, ball_diameter=d, pitch_diameter=pd)
    with pytest.raises(ValueError, match="16 balls of 0.00794 m do not fit.*at most 15"):
        BearingGeometry(n_balls=most + 1, ball_diameter=d, pitch_diameter=pd)
