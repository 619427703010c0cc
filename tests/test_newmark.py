"""Newmark-beta integrator against analytic free vibration."""

import math

import numpy as np
import pytest
from rotorfault.generator.physics.assembly import LinearSystem
from rotorfault.generator.physics.bearing import RingTilt, build_bearing_arrays
from rotorfault.generator.physics.solver import N_HARMONICS, Loads, integrate
from rotorfault.generator.rig import BearingGeometry


def _two_dof_system():
    m1, m2, k1, k2 = 2.0, 1.0, 4e6, 1e6
    M = np.diag([m1, m2])
    K = np.array([[k1 + k2, -k2], [-k2, k2]])
    z = np.zeros((2, 2))
    # one "bearing" whose contact never closes (huge clearance): a purely linear run
    coupling = np.array([[1.0, 0.0], [0.0, 1.0]])
    sys_ = LinearSystem(M, K, z, z, coupling, np.zeros(2), np.array([[0, 1, -1, -1]]), np.array([[0, 1]]))
    geom = BearingGeometry(7, 40e-3, 100e-3, radial_clearance=1.5e-3)  # 7 such balls fit on the pitch circle
    arrays = build_bearing_arrays([geom], [RingTilt()], [], 1.0, np.random.default_rng(0))
    loads = Loads(np.zeros(2), np.zeros((N_HARMONICS, 2)), np.zeros((N_HARMONICS, 2)))
    return sys_, arrays, loads


def test_undamped_free_vibration_conserves_energy_and_period():
    sys_, arrays, loads = _two_dof_system()
    w2, phi = np.linalg.eig(np.linalg.solve(sys_.M, sys_.K))
    w = np.sqrt(w2.real)
    mode = phi[:, np.argmin(w)].real
    omega = w.min()
    period = 2 * math.pi / omega
    dt = period / 200
    q0 = 1e-5 * mode / np.abs(mode).max()
    n = 10_000
    tr = integrate(sys_, loads, arrays, 1.0, dt, n, np.array([0]), np.array([0, 1]), q0=q0)
    q, v, _ = tr.final_state
    e0 = 0.5 * q0 @ sys_.K @ q0
    e1 = 0.5 * q @ sys_.K @ q + 0.5 * v @ sys_.M @ v
    assert abs(e1 - e0) / e0 < 1e-6
    # period from upward zero crossings of the first DOF (single-mode motion)
    x = tr.displacement[:, 0]
    t = tr.t
    up = np.where((x[:-1] < 0) & (x[1:] >= 0))[0]
    tc = t[up] - x[up] * (t[up + 1] - t[up]) / (x[up + 1] - x[up])
    measured = np.mean(np.diff(tc))
    # trapezoidal rule: period elongation (omega dt)^2 / 12 = 8e-5 here
    assert measured == pytest.approx(period * (1 + (omega * dt) ** 2 / 12), rel=2e-5)
    assert measured == pytest.approx(period, rel=2e-4)


def test_small_pivoting_solver_matches_lapack():
    from rotorfault.generator.physics.solver import _solve_small

    rng = np.random.default_rng(7)
    for _ in range(100):
        A = rng.standard_normal((4, 4))
        A[0, 0] = 1e-14  # forces a row swap: without pivoting this system is ill-conditioned
        b = rng.standard_normal(4)
        assert np.allclose(_solve_small(A.copy(), b.copy()), np.linalg.solve(A, b), rtol=1e-9, atol=1e-9)


def test_recording_fewer_channels_leaves_every_record_unchanged():
    """A corpus run records only the DOFs its kept channels read; the state, and so each channel,
    must be bit for bit what a run recording all of them gives."""
    from rotorfault.generator.config import parse_simulation, resolve_config
    from rotorfault.generator.simulate import simulate
    spec, seed = parse_simulation(resolve_config("configs/examples/outer.toml",
                                                 ["rig='cwru_6205'", "measurement.duration_s=0.05", "measurement.transient_s=0.01"]))
    full = simulate(spec, seed)
    for keep in (("b1_housing_y",), ("b2_shaft_x", "b1_ball_load_max", "b2_housing_x")):
        part = simulate(spec, seed, channels=keep)
        assert list(part.channels) == list(keep)
        for name in keep:
            assert np.array_equal(part.channels[name], full.channels[name]), name
        assert part.meta == full.meta


def test_linear_residual_bound_holds_where_balls_enter_and_leave_contact():
    """The kernel accepts a Newton step without evaluating the contacts again when the bound says
    the residual left by taking f(r + dr) as f(r) + J dr is below tolerance; the bound must hold
    against the contact law itself (balls crossing d = 0 included) and not be vacuous."""
    from rotorfault.generator.physics.bearing import allocate_ball_states
    from rotorfault.generator.physics.contact import ball_states, contact_forces
    from rotorfault.generator.physics.solver import _linear_residual_bound

    paper = BearingGeometry.from_raceway_radii(8, 14.55e-3, 19.98e-3, 2e-6)
    cwru = BearingGeometry(9, 7.94e-3, 39.04e-3)
    arrays = build_bearing_arrays([paper, cwru], [RingTilt(), RingTilt()], [], 1.0, np.random.default_rng(0))
    states = allocate_ball_states(arrays)
    ball_states(0.0137, 157.0, arrays.bearing, arrays.tilt_clearance, arrays.tilt_cos, arrays.defect,
                arrays.rough, *states)
    rng = np.random.default_rng(3)
    ratios = []

    def forces(r):
        f, jac = np.zeros(4), np.zeros((4, 4))
        contact_forces(r, arrays.bearing, *states, f, jac, np.zeros(2))
        return f, jac

    for _ in range(3000):
        r = rng.uniform(-25e-6, 25e-6, 4)  # some balls deep in contact, some just touching, some free
        dr = rng.standard_normal(4) * 10.0 ** rng.uniform(-12, -6)
        S = rng.standard_normal((4, 4)) * 1e-9  # a compliance (m/N) of the condensed step's order
        f, jac = forces(r)
        f_next, _ = forces(r + dr)
        actual = np.abs(S @ (f_next - f - jac @ dr)).max()
        bound = _linear_residual_bound(dr, S, arrays.bearing, np.zeros(4))
        assert actual <= bound * (1 + 1e-9) + 1e-30
        ratios.append(actual / bound)
    # not vacuous: one ball crossing d = 0 attains it to within its bearing's ball count (0.04 here)
    assert max(ratios) > 0.02
