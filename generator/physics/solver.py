"""Newmark-beta integration with Newton-Raphson condensed onto the bearing DOFs.

At constant speed the linear part M, C + Omega G, K is constant, so the effective
stiffness K_eff = K + M/(beta dt^2) + gamma/(beta dt) C_t is inverted once. With
q_{n+1} = q_lin + W f(r) (W = K_eff^-1 P) the step reduces to the few relative
bearing displacements r = P^T q: solve g(r) = r - r_lin - S f(r) = 0, S = P^T W, by
Newton with the exact Hertz Jacobian. A Newton step after which a bound on the residual is
already below tolerance is accepted with f taken to first order (``_linear_residual_bound``):
one contact evaluation a step instead of two. The loop is compiled with numba.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from numba import njit

from .assembly import LinearSystem
from .bearing import B_CAGE, B_CB, B_EXP, B_NBALLS, B_PHASE, BearingArrays, allocate_ball_states
from .contact import ball_states, ball_states_rotated, contact_forces
from .jit import INLINE, NO_REFCOUNT
from .loads import N_HARMONICS, Loads

STATIC_TOL = 1e-13  # m: the static equilibrium's residual on the bearing coordinates at convergence
GAMMA, BETA = 0.5, 0.25  # average acceleration: unconditionally stable, no numerical damping


class SimulationDiverged(RuntimeError):
    """The integration produced a non-finite or runaway state, or Newton failed."""


@dataclass(frozen=True)
class Trajectory:
    """Recorded states at t = 0, dt, ..., n dt (s): acc/disp at chosen DOFs, max ball load."""

    dt: float  # s between recorded states (the internal step)
    acceleration: np.ndarray  # (n_steps, len(acc_dofs)) m/s^2
    displacement: np.ndarray  # (n_steps, len(disp_dofs)) m
    ball_load_max: np.ndarray  # (n_steps, n_bearings) N
    newton_iterations_max: int
    final_state: tuple[np.ndarray, np.ndarray, np.ndarray]  # q, qdot, qddot at the last step
    kernel_s: float = 0.0  # wall s inside the Newmark kernel (the rest of ``integrate`` is setup)

    @property
    def t(self) -> np.ndarray:
        """Times of the recorded states (s), made on demand: a corpus run never reads them, and at
        the internal rate they are 1.7 MB per simulated second to allocate, fill and free."""
        return self.dt * np.arange(self.acceleration.shape[0])


def static_equilibrium(system: LinearSystem, loads: Loads, bearings: BearingArrays,
                       omega: float, max_iter: int = 2000) -> np.ndarray:
    """q with K q = F_const + P f(P^T q) at t = 0 (balls at their initial angles).

    The free-floating shaft makes K singular, so a reference stiffness k_ref between
    journal and housing is moved from the contact law into K (exact, not an
    approximation); Newton steps on r are length-limited, and a small regulariser
    keeps the Jacobian invertible when one ball carries the load (MODEL_NOTES).
    """
    P = system.coupling
    m = P.shape[1]
    k_ref = 1e7
    Kreg = system.K + k_ref * P @ P.T
    Kinv_F = np.linalg.solve(Kreg, system.dof_vector(loads.constant))
    Kinv_P = np.linalg.solve(Kreg, P)
    r0, S = P.T @ Kinv_F, P.T @ Kinv_P
    states = allocate_ball_states(bearings)
    ball_states(0.0, omega, bearings.bearing, bearings.tilt_clearance, bearings.tilt_cos,
                bearings.defect, bearings.rough, *states)
    f, jac, qmax = np.zeros(m), np.zeros((m, m)), np.zeros(len(bearings.bearing))
    # Newton from the centred journal, steps length-limited to 2 um (largest component): the
    # equilibrium lies within tens of um of it (contact deflection plus clearance), where r0 (the
    # reference stiffness alone) can be 0.1-1 mm away and cost ~60 limited steps. The equilibrium is
    # unique (a convex contact energy plus K), so the start does not change the point reached.
    # (Steps doubled while the residual fell were tried: near a one-ball contact they cycle.)
    # The loop is compiled (_static_newton): in Python it was 3 ms of every corpus run.
    r = np.zeros(m)
    residual = _static_newton(r, r0, np.ascontiguousarray(S), k_ref, 2e-6, STATIC_TOL, max_iter, bearings.bearing,
                              *states, f, jac, qmax, np.zeros(m), np.zeros((m, m)))
    if residual >= STATIC_TOL:
        raise SimulationDiverged(f"static equilibrium did not converge (residual {residual:.3e} m)")
    return Kinv_F + Kinv_P @ (f + k_ref * r)


@njit(cache=True, **NO_REFCOUNT)
def _static_newton(r, r0, S, k_ref, step_limit, tol, max_iter, bearing, cos_t, sin_t, gap, cos_a, f, jac, qmax,
                   g, J):
    """Solve g(r) = r - r0 - S (f(r) + k_ref r) = 0 in place from ``r`` (f, jac at the solution);
    returns the max |g| reached (< ``tol`` m when converged). A small regulariser (1e-3 k_ref)
    keeps J invertible when one ball carries the load (MODEL_NOTES)."""
    m = r.shape[0]
    err = math.inf
    for _ in range(max_iter):
        contact_forces(r, bearing, cos_t, sin_t, gap, cos_a, f, jac, qmax)
        err = 0.0
        for i in range(m):
            s = r[i] - r0[i]
            for k in range(m):
                s -= S[i, k] * (f[k] + k_ref * r[k])
            g[i] = -s
            err = max(err, abs(s))
        if err < tol:
            return err
        for i in range(m):  # J = I - S (jac + (1 - 1e-3) k_ref I)
            for k in range(m):
                J[i, k] = (1.0 if i == k else 0.0) - S[i, k] * (1.0 - 1e-3) * k_ref
                for l in range(m):
                    J[i, k] -= S[i, l] * jac[l, k]
        _solve_small(J, g)  # g becomes the step dr
        big = 0.0
        for i in range(m):
            big = max(big, abs(g[i]))
        scale = step_limit / big if big > step_limit else 1.0
        for i in range(m):
            r[i] += g[i] * scale
    return err


def integrate(system: LinearSystem, loads: Loads, bearings: BearingArrays, omega: float,
              dt: float, n_steps: int, acc_dofs: np.ndarray, disp_dofs: np.ndarray,
              q0: np.ndarray | None = None, newton_tol: float = 1e-12,
              max_newton: int = 30, runaway: float = 0.01) -> Trajectory:
    """Integrate ``n_steps`` of ``dt`` s from static equilibrium (or ``q0``), at rest.

    Newmark enforces the equation of motion at every step, so a_n = M^-1 (u_n - C_t v_n - K q_n)
    with u = F + P f, and the recursion needs only (q, v):
    q_{n+1} = K_eff^-1 (u_{n+1} + A_a M^-1 u_n) + B_q q_n + B_v v_n, and for gamma = 1/2,
    beta = 1/4, v_{n+1} = 2 (q_{n+1} - q_n)/dt - v_n. Accelerations are carried only at
    the recorded DOFs. Exactly the standard algorithm, with one n x (2n + m + 2 n_harmonics) product per step.
    """
    assert GAMMA == 0.5 and BETA == 0.25  # the velocity update below is specific to them
    M, K = system.M, system.K
    Ct = system.C + omega * system.G
    P = system.coupling
    a0, a1 = 1.0 / (BETA * dt**2), GAMMA / (BETA * dt)
    a2, a3 = 1.0 / (BETA * dt), 1.0 / (2 * BETA) - 1.0
    a4, a5 = GAMMA / BETA - 1.0, dt / 2.0 * (GAMMA / BETA - 2.0)
    Keff_inv = np.linalg.inv(K + a0 * M + a1 * Ct)
    Aa_Minv = np.linalg.solve(M.T, (a3 * M + a5 * Ct).T).T  # A_a M^-1
    E = Keff_inv @ Aa_Minv  # maps u_n into q_{n+1}
    Bqv = np.hstack([Keff_inv @ (a0 * M + a1 * Ct - Aa_Minv @ K),
                     Keff_inv @ (a2 * M + a4 * Ct - Aa_Minv @ Ct)])
    active = [k for k in range(N_HARMONICS) if np.any(loads.cosine[k]) or np.any(loads.sine[k])]
    n_active = max(active) + 1 if active else 0  # skip harmonics that carry no load

    def proj(mat, vecs):
        out = np.zeros((len(vecs), mat.shape[0]))
        for i, x in enumerate(vecs):
            out[i] = mat @ system.dof_vector(x)
        return out

    f0 = system.dof_vector(loads.constant)
    g0 = (Keff_inv + E) @ f0
    gc, gs = proj(Keff_inv, loads.cosine[:n_active]), proj(Keff_inv, loads.sine[:n_active])
    ec, es = proj(E, loads.cosine[:n_active]), proj(E, loads.sine[:n_active])
    # harmonic h enters as c1 gc + s1 gs + c0 ec + s0 es, (c0, s0) its phase at t_n and (c1, s1) at
    # t_{n+1} = t_n + dt; with c0 = c1 cos D + s1 sin D, s0 = s1 cos D - c1 sin D (D = (h+1) omega dt)
    # that is c1 hc + s1 hs: two columns of the step's one product instead of a loop of four
    dh = (np.arange(n_active) + 1) * omega * dt
    hc = gc + np.cos(dh)[:, None] * ec - np.sin(dh)[:, None] * es
    hs = gs + np.sin(dh)[:, None] * ec + np.cos(dh)[:, None] * es
    W = Keff_inv @ P
    # one product per step: q_{n+1} (linear part) = B (q_n, v_n, f_n, cos, sin of each harmonic at
    # t_{n+1}), f_n entering through E P
    harmonic_columns = np.empty((len(P), 2 * n_active))
    harmonic_columns[:, 0::2], harmonic_columns[:, 1::2] = hc.T, hs.T
    B = np.hstack([Bqv, E @ P, harmonic_columns])
    S = P.T @ W
    q = static_equilibrium(system, loads, bearings, omega) if q0 is None else q0.copy()
    v = np.zeros_like(q)

    def eom_acceleration(t):
        """qddot from the equations of motion at the current (q, v), and the max ball loads."""
        f, qmax = _journal_forces(q, P, bearings, omega, t)
        return np.linalg.solve(M, system.dof_vector(loads.at(t, omega)) + P @ f - K @ q - Ct @ v), qmax

    a, qmax = eom_acceleration(0.0)

    acc_dofs = np.asarray(acc_dofs, np.int64)
    disp_dofs = np.asarray(disp_dofs, np.int64)
    # row 0 is the initial state (t = 0), row k the state at t = k dt
    acc = np.empty((n_steps + 1, len(acc_dofs)))
    disp = np.empty((n_steps + 1, len(disp_dofs)))
    qm = np.empty((n_steps + 1, len(bearings.bearing)))
    acc[0], disp[0], qm[0] = a[acc_dofs], q[disp_dofs], qmax
    status = np.zeros(3)
    a_rec = a[acc_dofs].copy()
    t_kernel = time.perf_counter()
    p_rows, p_vals = _sparse_columns(P)
    _newmark_loop(n_steps, dt, omega, q, v, a_rec, B, g0, n_active, np.ascontiguousarray(W.T), S, p_rows, p_vals,
                  bearings.bearing, bearings.tilt_clearance,
                  bearings.tilt_cos, bearings.defect, bearings.rough, bearings.max_balls,
                  acc_dofs, disp_dofs, acc, disp, qm, a0, a2, a3, newton_tol, max_newton,
                  runaway, status, np.ascontiguousarray(bearings.slip), bearings.slip_dt,
                  np.ascontiguousarray(bearings.race))
    kernel_s = time.perf_counter() - t_kernel
    if status[0] != 0:
        step = int(status[1])
        why = {1: "Newton did not converge", 2: "non-finite state", 3: "runaway displacement"}
        raise SimulationDiverged(f"{why[int(status[0])]} at step {step} (t = {step * dt:.6f} s)")
    a_final, _ = eom_acceleration(n_steps * dt)  # q, v now hold the last step (updated in place)
    return Trajectory(dt, acc, disp, qm, int(status[2]), (q, v, a_final), kernel_s)


def _sparse_columns(P):
    """Each column of the coupling P (journal +1, housing -1 at the bearing's DOFs) as padded
    rows and values (m, k): P^T q costs 2 m products a step instead of m n."""
    nz = [np.flatnonzero(P[:, j]) for j in range(P.shape[1])]
    k = max(1, max(len(i) for i in nz))
    rows, vals = np.zeros((P.shape[1], k), np.int64), np.zeros((P.shape[1], k))
    for j, i in enumerate(nz):
        rows[j, :len(i)], vals[j, :len(i)] = i, P[i, j]
    return rows, vals


def _journal_forces(q, P, bearings, omega, t):
    """Contact force on the journals (N) at state q and time t, and each bearing's max ball load."""
    states = allocate_ball_states(bearings)
    ball_states(t, omega, bearings.bearing, bearings.tilt_clearance, bearings.tilt_cos,
                bearings.defect, bearings.rough, *states)
    m = P.shape[1]
    f, qmax = np.zeros(m), np.zeros(len(bearings.bearing))
    contact_forces(P.T @ q, bearings.bearing, *states, f, np.zeros((m, m)), qmax)
    return f, qmax


@njit(cache=True, **INLINE, fastmath={"reassoc", "contract"}, **NO_REFCOUNT)
def _matvec_add(A, x, out):
    """out += A @ x, eight rows at a time: each load of x serves eight accumulator chains, and
    reassociation lets the compiler vectorise each row's sum along its (contiguous) columns
    (8 rows: 14 % faster than 4 on the step's product, 24 x 52, measured in session 23)."""
    nr, nc = A.shape
    i = 0
    while i + 8 <= nr:
        s0 = s1 = s2 = s3 = s4 = s5 = s6 = s7 = 0.0
        for k in range(nc):
            xk = x[k]
            s0 += A[i, k] * xk
            s1 += A[i + 1, k] * xk
            s2 += A[i + 2, k] * xk
            s3 += A[i + 3, k] * xk
            s4 += A[i + 4, k] * xk
            s5 += A[i + 5, k] * xk
            s6 += A[i + 6, k] * xk
            s7 += A[i + 7, k] * xk
        out[i] += s0
        out[i + 1] += s1
        out[i + 2] += s2
        out[i + 3] += s3
        out[i + 4] += s4
        out[i + 5] += s5
        out[i + 6] += s6
        out[i + 7] += s7
        i += 8
    while i < nr:
        s = 0.0
        for k in range(nc):
            s += A[i, k] * x[k]
        out[i] += s
        i += 1


@njit(cache=True, **INLINE, **NO_REFCOUNT)
def _coupling_product(p_rows, p_vals, x, out):
    """out = P^T x from the coupling's nonzeros (``_sparse_columns``)."""
    for i in range(p_rows.shape[0]):
        s = 0.0
        for k in range(p_rows.shape[1]):
            s += p_vals[i, k] * x[p_rows[i, k]]
        out[i] = s


@njit(cache=True, **INLINE, fastmath={"reassoc", "contract"}, **NO_REFCOUNT)
def _columns_add(At, x, out):
    """out += At.T @ x for a few columns (At is their transpose, (k, n)): one pass along the
    contiguous n per column, which the compiler vectorises; the row-wise sums of ``_matvec_add``
    would be four products long."""
    nk, n = At.shape
    for k in range(nk):
        xk = x[k]
        for i in range(n):
            out[i] += At[k, i] * xk


@njit(cache=True, **INLINE, **NO_REFCOUNT)
def _linear_residual_bound(dr, S, bearing, work):
    """Upper bound (m) on the condensed residual max |g(r + dr)| once f(r + dr) is taken as
    f(r) + J dr, the Newton step ``dr`` having zeroed the linearised residual.

    Per ball, |q(d + e) - q(d) - q'(d) e| <= c_b |e|^n for a contact law q = c_b max(d, 0)^n with
    1 <= n <= 2 (the sup over d is 1 at d = 0, |e| scaled out), and |e| <= |dx| + |dy| of its
    bearing; so each force component is off by at most n_balls c_b (|dx| + |dy|)^n, and the
    residual r - r_lin - S f by S's row sums of that. Another exponent returns inf (evaluate)."""
    nb = bearing.shape[0]
    for b in range(nb):
        ex = bearing[b, B_EXP]
        if ex < 1.0 or ex > 2.0:
            return math.inf
        e = abs(dr[2 * b]) + abs(dr[2 * b + 1])
        eb = e * math.sqrt(e) if ex == 1.5 else e**ex
        work[2 * b] = work[2 * b + 1] = bearing[b, B_NBALLS] * bearing[b, B_CB] * eb
    m = dr.shape[0]
    worst = 0.0
    for i in range(m):
        s = 0.0
        for k in range(m):
            s += abs(S[i, k]) * work[k]
        worst = max(worst, s)
    return worst


@njit(cache=True, **INLINE, **NO_REFCOUNT)
def _solve_small(A, b):
    """Gaussian elimination with partial pivoting for the few bearing DOFs (in place);
    one division per pivot (divisions are the slow part at this size)."""
    n = b.shape[0]
    for k in range(n):
        p = k
        for i in range(k + 1, n):
            if abs(A[i, k]) > abs(A[p, k]):
                p = i
        if p != k:
            for j in range(n):
                A[k, j], A[p, j] = A[p, j], A[k, j]
            b[k], b[p] = b[p], b[k]
        inv = 1.0 / A[k, k]
        A[k, k] = inv  # kept for the back substitution
        for i in range(k + 1, n):
            fct = A[i, k] * inv
            for j in range(k + 1, n):
                A[i, j] -= fct * A[k, j]
            b[i] -= fct * b[k]
    for k in range(n - 1, -1, -1):
        s = b[k]
        for j in range(k + 1, n):
            s -= A[k, j] * b[j]
        b[k] = s * A[k, k]
    return b


@njit(cache=True)
def _newmark_loop(n_steps, dt, omega, q, v, a_rec, B, g0, nh, Wt, S, p_rows, p_vals,
                  bearing, tilt_clearance, tilt_cos, defect, rough, max_balls,
                  acc_dofs, disp_dofs, acc_out, disp_out, qmax_out,
                  a0, a2, a3, tol, max_newton, runaway, status, slip, slip_dt, race):
    """Allocate the work arrays, then run the steps in ``_newmark_steps``."""
    m, nb = p_rows.shape[0], bearing.shape[0]
    _newmark_steps(n_steps, dt, omega, q, v, a_rec, B, g0, nh, Wt, S, p_rows, p_vals,
                   bearing, tilt_clearance, tilt_cos, defect, rough,
                   acc_dofs, disp_dofs, acc_out, disp_out, qmax_out,
                   a0, a2, a3, tol, max_newton, runaway, status, slip, slip_dt, race,
                   np.zeros((4, nb, max_balls)), np.zeros((7, B.shape[1])), np.zeros((2, m, m)),
                   np.zeros((6, nb)), np.zeros((2, max(nh, 1))))


# Compiled without reference counting (jit.NO_REFCOUNT): nothing here allocates, all work
# arrays come from the caller.
@njit(cache=True, fastmath={"reassoc", "contract"}, **NO_REFCOUNT)
def _newmark_steps(n_steps, dt, omega, q, v, a_rec, B, g0, nh, Wt, S, p_rows, p_vals,
                   bearing, tilt_clearance, tilt_cos, defect, rough,
                   acc_dofs, disp_dofs, acc_out, disp_out, qmax_out,
                   a0, a2, a3, tol, max_newton, runaway, status, slip, slip_dt, race,
                   work_ball, work_vec, work_mat, work_bearing, work_harm):
    n = q.shape[0]
    m = p_rows.shape[0]
    nb = bearing.shape[0]
    cos_t, sin_t, gap, cos_a = work_ball[0], work_ball[1], work_ball[2], work_ball[3]
    f, rlin, r, g = work_vec[0, :m], work_vec[1, :m], work_vec[2, :m], work_vec[3, :m]
    qlin, z, fbound = work_vec[4, :n], work_vec[5], work_vec[6, :m]
    jac, A = work_mat[0], work_mat[1]
    qmax, cage_c, cage_s, cage_slip, rot_c, rot_s = (work_bearing[0], work_bearing[1], work_bearing[2],
                                                     work_bearing[3], work_bearing[4], work_bearing[5])
    hrc, hrs = work_harm[0], work_harm[1]
    zh = 2 * n + m  # z = (q_n, v_n, f_n, cos and sin of each load harmonic at t_{n+1})
    _coupling_product(p_rows, p_vals, q, r)
    worst = 0
    two_dt = 2.0 / dt
    # cage angles advance by a constant rotation per step; re-anchored on trig every
    # 1024 steps so that rounding never accumulates beyond ~1e-13 rad
    has_slip = slip.shape[0] == nb and slip.shape[1] > 1
    for b in range(nb):
        rot_c[b] = math.cos(bearing[b, B_CAGE] * omega * dt)
        rot_s[b] = math.sin(bearing[b, B_CAGE] * omega * dt)
        cage_c[b], cage_s[b] = math.cos(bearing[b, B_PHASE]), math.sin(bearing[b, B_PHASE])
        cage_slip[b] = 0.0
    for h in range(nh):
        z[zh + 2 * h], z[zh + 2 * h + 1] = 1.0, 0.0  # cos, sin of (h+1) omega t at t = 0
        hrc[h], hrs[h] = math.cos((h + 1) * omega * dt), math.sin((h + 1) * omega * dt)
    # the initial state is the static equilibrium's: kinematic cage, smooth races
    ball_states_rotated(0.0, omega, cage_c, cage_s, cage_slip, bearing, tilt_clearance, tilt_cos, defect,
                        rough, cos_t, sin_t, gap, cos_a, race[:0])
    contact_forces(r, bearing, cos_t, sin_t, gap, cos_a, f, jac, qmax)
    for step in range(n_steps):
        t = (step + 1) * dt
        for b in range(nb):
            if has_slip:  # contact.slip_angle, inline: a call changes the fastmath rounding
                x = t / slip_dt
                i0 = min(int(x), slip.shape[1] - 2)
                w = x - i0
                cage_slip[b] = (1.0 - w) * slip[b, i0] + w * slip[b, i0 + 1]
                cage = bearing[b, B_CAGE] * omega * t + bearing[b, B_PHASE] + cage_slip[b]
                cage_c[b], cage_s[b] = math.cos(cage), math.sin(cage)
            elif (step + 1) % 1024 == 0:
                cage = bearing[b, B_CAGE] * omega * t + bearing[b, B_PHASE]
                cage_c[b], cage_s[b] = math.cos(cage), math.sin(cage)
            else:
                c, s_ = cage_c[b], cage_s[b]
                cage_c[b] = c * rot_c[b] - s_ * rot_s[b]
                cage_s[b] = s_ * rot_c[b] + c * rot_s[b]
        for h in range(nh):  # each load harmonic advanced to t_{n+1}
            c0, s0 = z[zh + 2 * h], z[zh + 2 * h + 1]
            if (step + 1) % 1024 == 0:
                z[zh + 2 * h], z[zh + 2 * h + 1] = math.cos((h + 1) * omega * t), math.sin((h + 1) * omega * t)
            else:
                z[zh + 2 * h], z[zh + 2 * h + 1] = c0 * hrc[h] - s0 * hrs[h], s0 * hrc[h] + c0 * hrs[h]
        for k in range(n):
            qlin[k] = g0[k]
            z[k], z[n + k] = q[k], v[k]
        for k in range(m):
            z[2 * n + k] = f[k]  # the previous step's contact force
        _matvec_add(B, z, qlin)
        _coupling_product(p_rows, p_vals, qlin, rlin)
        for i in range(m):
            s = rlin[i]
            for k in range(m):
                s += S[i, k] * f[k]  # predictor: the previous step's force
            r[i] = s
        ball_states_rotated(t, omega, cage_c, cage_s, cage_slip, bearing, tilt_clearance, tilt_cos, defect,
                            rough, cos_t, sin_t, gap, cos_a, race)
        converged = False
        for it in range(max_newton):
            contact_forces(r, bearing, cos_t, sin_t, gap, cos_a, f, jac, qmax)
            err = 0.0
            for i in range(m):
                s = r[i] - rlin[i]
                for k in range(m):
                    s -= S[i, k] * f[k]
                g[i] = -s
                err = max(err, abs(s))
            if err < tol:
                converged = True
                worst = max(worst, it)
                break
            for i in range(m):
                for k in range(m):
                    k0 = k - (k & 1)  # jac is 2x2 block-diagonal (one block per bearing)
                    A[i, k] = (1.0 if i == k else 0.0) - S[i, k0] * jac[k0, k] - S[i, k0 + 1] * jac[k0 + 1, k]
            _solve_small(A, g)
            for i in range(m):
                r[i] += g[i]
            if _linear_residual_bound(g, S, bearing, fbound) < tol:
                # the residual at the updated r is below tol (bound above): take f there to first
                # order instead of evaluating the contacts again (one evaluation a step, not two)
                for b in range(nb):
                    i = 2 * b
                    dx, dy = g[i], g[i + 1]
                    f[i] += jac[i, i] * dx + jac[i, i + 1] * dy
                    f[i + 1] += jac[i + 1, i] * dx + jac[i + 1, i + 1] * dy
                converged = True
                worst = max(worst, it + 1)
                break
        if not converged:
            status[0], status[1] = 1, step
            return
        for j in range(acc_dofs.shape[0]):
            a_rec[j] = -a2 * v[acc_dofs[j]] - a3 * a_rec[j] - a0 * q[acc_dofs[j]]
        _columns_add(Wt, f, qlin)  # q_{n+1} = q_lin + W f_{n+1}
        total = 0.0
        for i in range(n):
            total += qlin[i]  # a NaN or inf anywhere makes the sum non-finite
        if not math.isfinite(total):
            status[0], status[1] = 2, step
            return
        for i in range(n):
            v[i] = two_dt * (qlin[i] - q[i]) - v[i]  # trapezoidal rule (gamma 1/2, beta 1/4)
            q[i] = qlin[i]
        big = 0.0
        for i in range(m):
            big = max(big, abs(r[i]))
        if big > runaway:
            status[0], status[1] = 3, step
            return
        for j in range(acc_dofs.shape[0]):
            a_rec[j] += a0 * q[acc_dofs[j]]  # a_{n+1} = a0 (q_{n+1} - q_n) - a2 v_n - a3 a_n
            acc_out[step + 1, j] = a_rec[j]
        for i in range(disp_dofs.shape[0]):
            disp_out[step + 1, i] = q[disp_dofs[i]]
        for b in range(nb):
            qmax_out[step + 1, b] = qmax[b]
    status[2] = worst + 1
