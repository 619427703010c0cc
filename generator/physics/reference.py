"""Reference integration of the same equations with scipy's ``solve_ivp`` (validation only).

First-order form y = (q, qdot): qddot = M^-1 (F(t) + P f(P^T q, t) - K q - (C + Omega G) qdot),
with the same compiled contact law as the Newmark solver. Slow by design: it exists to
check the fast solver and to measure its speed-up.
"""

from __future__ import annotations

import numpy as np
import scipy.integrate
from numba import njit

from .assembly import LinearSystem
from .bearing import BearingArrays, allocate_ball_states
from .contact import ball_states_at, contact_forces
from .loads import Loads


def solve_reference(system: LinearSystem, loads: Loads, bearings: BearingArrays, omega: float,
                    q0: np.ndarray, t_eval: np.ndarray, acc_dofs, disp_dofs,
                    method: str = "LSODA", rtol: float = 1e-6, atol: float | None = None):
    """Integrate from (q0, 0) and return (acceleration, displacement, n_rhs_calls) at ``t_eval``."""
    n = system.n_dof
    Minv = np.linalg.inv(system.M)
    A = -Minv @ system.K
    B = -Minv @ (system.C + omega * system.G)
    MP = Minv @ system.coupling
    Pt = np.ascontiguousarray(system.coupling.T)
    f0 = Minv @ system.dof_vector(loads.constant)
    fc = np.array([Minv @ system.dof_vector(c) for c in loads.cosine])
    fs = np.array([Minv @ system.dof_vector(s) for s in loads.sine])
    states = allocate_ball_states(bearings)
    m = Pt.shape[0]
    work = (np.zeros(m), np.zeros((m, m)), np.zeros(len(bearings.bearing)))
    calls = [0]

    def rhs(t, y):
        calls[0] += 1
        return _rhs(t, y, n, omega, A, B, MP, Pt, f0, fc, fs, bearings.bearing, bearings.tilt_clearance,
                    bearings.tilt_cos, bearings.defect, bearings.rough, bearings.slip, bearings.slip_dt,
                    bearings.race, *states, *work)

    y0 = np.concatenate([q0, np.zeros(n)])
    if atol is None:
        atol = np.concatenate([np.full(n, 1e-12), np.full(n, 1e-9)])
    sol = scipy.integrate.solve_ivp(rhs, (0.0, t_eval[-1]), y0, method=method, t_eval=t_eval,
                                    rtol=rtol, atol=atol)
    if not sol.success:
        raise RuntimeError(f"solve_ivp failed: {sol.message}")
    acc = np.array([rhs(t, y)[n:] for t, y in zip(sol.t, sol.y.T)])
    return acc[:, acc_dofs], sol.y[:n][disp_dofs].T, calls[0]


@njit(cache=True)
def _rhs(t, y, n, omega, A, B, MP, Pt, f0, fc, fs, bearing, tilt_clearance, tilt_cos, defect, rough,
         slip, slip_dt, race, cos_t, sin_t, gap, cos_a, f, jac, qmax):
    q = y[:n]
    v = y[n:]
    r = Pt @ np.ascontiguousarray(q)
    ball_states_at(t, omega, bearing, tilt_clearance, tilt_cos, defect, rough, slip, slip_dt, race,
                   cos_t, sin_t, gap, cos_a)
    contact_forces(r, bearing, cos_t, sin_t, gap, cos_a, f, jac, qmax)
    acc = A @ np.ascontiguousarray(q) + B @ np.ascontiguousarray(v) + MP @ f + f0
    for h in range(fc.shape[0]):
        acc += np.cos((h + 1) * omega * t) * fc[h] + np.sin((h + 1) * omega * t) * fs[h]
    out = np.empty(2 * n)
    out[:n] = v
    out[n:] = acc
    return out
