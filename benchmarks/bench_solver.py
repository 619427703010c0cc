"""Solver speed on the default (paper) rig with an outer-race defect, one core.

Prints, as its last two lines:
  wall_s_per_simulated_s=<x>   compiled condensed Newmark at the production step
  speedup_vs_solve_ivp=<y>     scipy LSODA (rtol 1e-6) on the same equations, same run
The agreement of the two is checked and printed before.
Run: python benchmarks/bench_solver.py [--seconds 2] [--ivp-seconds 0.05]
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("NUMBA_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np
from rotorfault.generator.config import parse_simulation, resolve_config
from rotorfault.generator.physics.reference import solve_reference
from rotorfault.generator.physics.solver import integrate, static_equilibrium
from rotorfault.generator.simulate import build_model

HERE = os.path.dirname(os.path.abspath(__file__))
CONFIG = os.path.join(HERE, "..", "configs", "examples", "outer.toml")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=2.0, help="simulated seconds for Newmark")
    ap.add_argument("--ivp-seconds", type=float, default=0.05, help="simulated seconds for LSODA")
    args = ap.parse_args()
    spec, seed = parse_simulation(resolve_config(CONFIG, ["rig='paper'", "operating.rpm=1500"]))
    m = build_model(spec, np.random.default_rng(seed))
    fs, k = spec.solver.fs, spec.solver.oversample
    dt = 1.0 / (fs * k)
    q0 = static_equilibrium(m.system, m.loads, m.bearings, m.omega)
    integrate(m.system, m.loads, m.bearings, m.omega, dt, 10, m.acc_dofs, m.disp_dofs, q0=q0)  # compile
    n = int(args.seconds / dt)
    t0 = time.perf_counter()
    tr = integrate(m.system, m.loads, m.bearings, m.omega, dt, n, m.acc_dofs, m.disp_dofs, q0=q0)
    newmark = (time.perf_counter() - t0) / args.seconds
    print(f"rig=paper outer defect 1500 rpm, {m.system.n_dof} coordinates (Craig-Bampton), "
          f"internal rate {fs * k:.0f} Hz (x{k}), Newton iterations <= {tr.newton_iterations_max}")

    n_ivp = int(args.ivp_seconds / dt)
    t_eval = dt * np.arange(1, n_ivp + 1)
    solve_reference(m.system, m.loads, m.bearings, m.omega, q0, t_eval[:5], m.acc_dofs, m.disp_dofs)
    t0 = time.perf_counter()
    ref, _, calls = solve_reference(m.system, m.loads, m.bearings, m.omega, q0, t_eval,
                                    m.acc_dofs, m.disp_dofs, method="LSODA", rtol=1e-6)
    ivp = (time.perf_counter() - t0) / args.ivp_seconds
    a, b = tr.acceleration[1:n_ivp + 1, 1], ref[:, 1]
    wave = np.sqrt(np.mean((a - b) ** 2)) / np.sqrt(np.mean(b**2))
    level = abs(a.std() / b.std() - 1.0)
    print(f"agreement over {args.ivp_seconds} s: RMS level {level:.2%}, waveform RMS difference {wave:.2%}; "
          f"LSODA {calls} right-hand sides, {ivp:.1f} s per simulated s")
    if level > 0.01 or wave > 0.05:
        raise SystemExit("solvers disagree: the speed-up would not be meaningful")
    print(f"wall_s_per_simulated_s={newmark:.4f}")
    print(f"speedup_vs_solve_ivp={ivp / newmark:.0f}")


if __name__ == "__main__":
    main()
