"""The fast solver against an independent integration of the same equations.

scipy's LSODA (rtol 1e-8) integrates the first-order form of the same model; the
Newmark solution must converge onto it at second order as the step shrinks, and
agree with it within 1 % RMS at a fine step. The reduced (Craig-Bampton) model must
agree with the full FE model.
"""

import dataclasses
import itertools

import numpy as np
import pytest
from rotorfault.generator.config import parse_simulation, resolve_config
from rotorfault.generator.physics.reference import solve_reference
from rotorfault.generator.physics.solver import integrate, static_equilibrium
from rotorfault.generator.simulate import build_model, simulate

FS = 25600.0
T = 0.01  # s: short, impacts included (outer defect, 1800 rpm)


@pytest.fixture(scope="module")
def outer_case():
    spec, seed = parse_simulation(resolve_config("configs/examples/outer.toml"))
    m = build_model(spec, seed)
    q0 = static_equilibrium(m.system, m.loads, m.bearings, m.omega)
    t_out = np.arange(1, int(T * FS) + 1) / FS
    ref, _, _ = solve_reference(m.system, m.loads, m.bearings, m.omega, q0, t_out,
                                m.acc_dofs, m.disp_dofs, rtol=1e-8)
    return m, q0, ref


def _newmark(m, q0, oversample):
    n = int(T * FS) * oversample
    tr = integrate(m.system, m.loads, m.bearings, m.omega, 1 / (FS * oversample), n,
                   m.acc_dofs, m.disp_dofs, q0=q0)
    return tr.acceleration[oversample::oversample]


def _rel_rms(a, b):
    return float(np.sqrt(np.mean((a - b) ** 2)) / np.sqrt(np.mean(b**2)))


def test_newmark_matches_solve_ivp_within_1_percent(outer_case):
    m, q0, ref = outer_case
    acc = _newmark(m, q0, 16)
    ch = 1  # bearing 1 housing, vertical
    assert _rel_rms(acc[:, ch], ref[:, ch]) < 0.01
    # at the production step (x6, 153.6 kHz) the RMS level (what a diagnoser sees) agrees to 1 %
    acc6 = _newmark(m, q0, 6)
    assert acc6[:, ch].std() == pytest.approx(ref[:, ch].std(), rel=0.01)


def test_time_step_convergence_is_second_order(outer_case):
    m, q0, ref = outer_case
    errs = [_rel_rms(_newmark(m, q0, k)[:, 1], ref[:, 1]) for k in (4, 8, 16)]
    assert errs[0] > errs[1] > errs[2]
    for coarse, fine in itertools.pairwise(errs):
        assert 3.0 < coarse / fine < 5.0  # halving dt divides the error by ~4


def test_reduced_model_agrees_with_full_model():
    spec, seed = parse_simulation(resolve_config(
        "configs/examples/inner.toml", ["measurement.duration_s=0.1", "measurement.transient_s=0.05"]))
    reduced = simulate(spec, seed)
    spec_full, _ = parse_simulation(resolve_config(
        "configs/examples/inner.toml",
        ["measurement.duration_s=0.1", "measurement.transient_s=0.05", "solver.modal_cutoff_hz=0"]))
    full = simulate(spec_full, seed)
    for ch in ("b1_housing_y", "b1_shaft_y"):
        a, b = reduced.channels[ch], full.channels[ch]
        assert a.std() == pytest.approx(b.std(), rel=0.01)


def test_the_whole_model_simulate_runs_matches_solve_ivp():
    """build_model gives what simulate integrates, cage slip and race roughness included, and
    the reference integrator solves that same model: Newmark at x16 within 1 % of it."""
    spec, seed = parse_simulation(resolve_config(
        "configs/examples/outer.toml",
        ["operating.cage_slip=0.02", "measurement.duration_s=0.01", "measurement.transient_s=0"]))
    rough = tuple(dataclasses.replace(g, race_roughness=0.3e-6) for g in spec.rig.bearings)
    spec = dataclasses.replace(spec, rig=dataclasses.replace(spec.rig, bearings=rough))
    m = build_model(spec, seed)
    assert m.bearings.slip.shape[1] > 1 and m.bearings.race.any()
    q0 = static_equilibrium(m.system, m.loads, m.bearings, m.omega)
    t_out = np.arange(1, int(T * FS) + 1) / FS
    ref, _, _ = solve_reference(m.system, m.loads, m.bearings, m.omega, q0, t_out, m.acc_dofs, m.disp_dofs,
                                rtol=1e-8)
    acc = _newmark(m, q0, 16)
    assert _rel_rms(acc[:, 1], ref[:, 1]) < 0.01
    # and the smooth-race, slip-free reference differs from it: the extra terms are in play
    smooth = dataclasses.replace(m.bearings, slip=np.zeros((0, 0)), race=np.zeros((0, 2, 0)))
    ref0, _, _ = solve_reference(m.system, m.loads, smooth, m.omega, q0, t_out, m.acc_dofs, m.disp_dofs,
                                 rtol=1e-8)
    assert _rel_rms(ref0[:, 1], ref[:, 1]) > 0.02


def test_static_equilibrium_balances_the_loads_across_a_user_corpus():
    """K q = F + P f(P^T q), checked without the solver's reference-stiffness split, for the first
    200 runs of a user corpus (cwru_6205 at 1700-1800 rpm, 20 N to 12 kN, clearances of
    -15 to +15 um, defects under balls; one of them made a step rule that grew the Newton steps
    cycle): the residual is below 1e-6 of the largest load (the solver stops at 1e-13 m on the
    journals, about 2e-7 of it here)."""
    import rotorfault as rf
    from rotorfault.generator.physics.bearing import allocate_ball_states
    from rotorfault.generator.physics.contact import ball_states, contact_forces

    plan = rf.plan("configs/rig_25k6.toml", rig="cwru_6205", rpm="1700:1800",
                   classes="normal,inner,outer,ball", seed=0)
    worst = 0.0
    for run in plan.runs[:200]:
        m = build_model(run.spec, run.seed)
        q = static_equilibrium(m.system, m.loads, m.bearings, m.omega)
        F, P = m.system.dof_vector(m.loads.constant), m.system.coupling
        states = allocate_ball_states(m.bearings)
        ball_states(0.0, m.omega, m.bearings.bearing, m.bearings.tilt_clearance, m.bearings.tilt_cos,
                    m.bearings.defect, m.bearings.rough, *states)
        nc = P.shape[1]
        f, jac, qmax = np.zeros(nc), np.zeros((nc, nc)), np.zeros(len(m.bearings.bearing))
        contact_forces(P.T @ q, m.bearings.bearing, *states, f, jac, qmax)
        residual = m.system.K @ q - F - P @ f
        scale = np.abs(F).max()  # N
        worst = max(worst, np.abs(residual).max() / scale)
    assert worst < 1e-6, worst
