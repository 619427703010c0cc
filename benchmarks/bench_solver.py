"""Solver speed, one core: the compiled condensed Newmark integrator against scipy's LSODA.

For each rig (the paper rig and the two-bearing ``cwru_6205`` rig, each with an outer-race
defect at 1500 rpm), at the production step: Newmark repeated ``--repeats`` times over
``--seconds`` simulated seconds, LSODA (rtol 1e-6, the same equations) repeated over
``--ivp-seconds`` (>= 0.2 s by default, so one noisy second cannot move the ratio), in each of
``--processes`` fresh interpreters run one after another (on a shared machine a whole process
can run slow), min and median over all runs printed, and the speed-up taken as the ratio of the
minima (the least disturbed runs). The two solutions are compared first. Last lines, per rig
and then overall (the slower rig):

  wall_s_per_simulated_s=<min Newmark wall s per simulated s>
  speedup_vs_solve_ivp=<min LSODA / min Newmark>

Run: python benchmarks/bench_solver.py [--rigs paper,cwru_6205] [--seconds 2] [--ivp-seconds 0.2]
     [--repeats 3] [--processes 3]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time

os.environ.setdefault("NUMBA_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np
from rotorfault.generator.config import parse_simulation, resolve_config
from rotorfault.generator.physics.reference import solve_reference
from rotorfault.generator.physics.solver import integrate, static_equilibrium
from rotorfault.generator.simulate import build_model

HERE = os.path.dirname(os.path.abspath(__file__))
CONFIG = os.path.join(HERE, "..", "configs", "examples", "outer.toml")


def bench(rig: str, seconds: float, ivp_seconds: float, repeats: int) -> tuple[list[float], list[float]]:
    """Newmark and LSODA wall s per simulated s of each of ``repeats`` runs, for one rig."""
    spec, seed = parse_simulation(resolve_config(CONFIG, [f"rig='{rig}'", "operating.rpm=1500"]))
    m = build_model(spec, seed)
    fs, k = spec.solver.fs, spec.solver.oversample
    dt = 1.0 / (fs * k)
    q0 = static_equilibrium(m.system, m.loads, m.bearings, m.omega)
    integrate(m.system, m.loads, m.bearings, m.omega, dt, 10, m.acc_dofs, m.disp_dofs, q0=q0)  # compile
    n = int(seconds / dt)
    newmark, tr = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        tr = integrate(m.system, m.loads, m.bearings, m.omega, dt, n, m.acc_dofs, m.disp_dofs, q0=q0)
        newmark.append((time.perf_counter() - t0) / seconds)
    print(f"rig={rig}, outer defect, 1500 rpm: {m.system.n_dof} coordinates (Craig-Bampton), internal rate "
          f"{fs * k:.0f} Hz (x{k}), Newton iterations <= {tr.newton_iterations_max}")
    n_ivp = int(ivp_seconds / dt)
    t_eval = dt * np.arange(1, n_ivp + 1)
    solve_reference(m.system, m.loads, m.bearings, m.omega, q0, t_eval[:5], m.acc_dofs, m.disp_dofs)
    ivp, ref, calls = [], None, 0
    for _ in range(repeats):
        t0 = time.perf_counter()
        ref, _, calls = solve_reference(m.system, m.loads, m.bearings, m.omega, q0, t_eval,
                                        m.acc_dofs, m.disp_dofs, method="LSODA", rtol=1e-6)
        ivp.append((time.perf_counter() - t0) / ivp_seconds)
    a, b = tr.acceleration[1:n_ivp + 1, 1], ref[:, 1]
    level = abs(a.std() / b.std() - 1.0)
    # waveforms over the first 0.05 s: past that, tiny phase differences of two correct solutions of a
    # nonlinear contact problem accumulate (0.2 s: 26 % waveform difference at 0.7 % RMS level)
    w = min(len(a), int(0.05 / dt))
    wave = np.sqrt(np.mean((a[:w] - b[:w]) ** 2)) / np.sqrt(np.mean(b[:w] ** 2))
    print(f"  agreement: RMS level over {ivp_seconds} s {level:.2%}, waveform RMS difference over the first "
          f"{w * dt:.2f} s {wave:.2%}; LSODA {calls} right-hand sides")
    if level > 0.01 or wave > 0.05:
        raise SystemExit(f"{rig}: solvers disagree: the speed-up would not be meaningful")
    return newmark, ivp


def report(rig: str, newmark: list[float], ivp: list[float], seconds: float, ivp_seconds: float,
           processes: int) -> tuple[float, float]:
    """Print min and median of each integrator's runs (from every process); returns the minima."""
    where = f"{len(newmark)} runs in {processes} processes" if processes > 1 else f"{len(newmark)} runs"
    print(f"  Newmark wall s per simulated s over {where} of {seconds} s: min {min(newmark):.4f}, "
          f"median {statistics.median(newmark):.4f}")
    print(f"  LSODA   wall s per simulated s over {where} of {ivp_seconds} s: min {min(ivp):.2f}, "
          f"median {statistics.median(ivp):.2f}")
    print(f"  {rig}: wall_s_per_simulated_s={min(newmark):.4f} speedup_vs_solve_ivp={min(ivp) / min(newmark):.0f}")
    return min(newmark), min(ivp)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--rigs", default="paper,cwru_6205")
    ap.add_argument("--seconds", type=float, default=2.0, help="simulated seconds per Newmark run")
    ap.add_argument("--ivp-seconds", type=float, default=0.2, help="simulated seconds per LSODA run")
    ap.add_argument("--repeats", type=int, default=3, help="runs of each integrator per process")
    ap.add_argument("--processes", type=int, default=3,
                    help="fresh interpreters, one after another, each running --repeats of both")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.repeats < 1 or args.processes < 1 or args.seconds <= 0 or args.ivp_seconds <= 0:
        raise SystemExit("--repeats and --processes must be >= 1 and the durations > 0")
    rigs = args.rigs.split(",")
    if args.child:  # one process's runs, as a JSON line after its description
        print(json.dumps({r: bench(r, args.seconds, args.ivp_seconds, args.repeats) for r in rigs}))
        return
    # On a shared (virtual) machine one process can run the same kernel 1.5-2x slower than the
    # next for its whole life while a scalar loop keeps its pace (measured in session 17: 0.085-0.169
    # s per simulated s in five processes of one hour): repeats within one process do not sample
    # that, so the runs are spread over fresh processes and the minimum taken over all of them
    runs = {r: ([], []) for r in rigs}
    for k in range(args.processes):
        cmd = [sys.executable, os.path.abspath(__file__), "--child", "--rigs", args.rigs, "--seconds",
               str(args.seconds), "--ivp-seconds", str(args.ivp_seconds), "--repeats", str(args.repeats)]
        out = subprocess.run(cmd, check=False, capture_output=True, text=True)
        if out.returncode != 0:
            raise SystemExit(f"benchmark process {k} failed:\n{out.stdout}{out.stderr}")
        *lines, last = out.stdout.strip().splitlines()
        if k == 0:  # each rig's description (coordinates, rate) and the two solvers' agreement
            described, current = {}, None
            for line in lines:
                if line.startswith("rig="):
                    current = line[4:].split(",")[0]
                described.setdefault(current, []).append(line)
        for r, (nm, ivp) in json.loads(last).items():
            runs[r][0].extend(nm)
            runs[r][1].extend(ivp)
    results = []
    for r in rigs:
        print("\n".join(described.get(r, [])))
        results.append(report(r, *runs[r], args.seconds, args.ivp_seconds, args.processes))
    newmark = max(r[0] for r in results)  # the slower rig
    speedup = min(r[1] / r[0] for r in results)
    print(f"wall_s_per_simulated_s={newmark:.4f}")
    print(f"speedup_vs_solve_ivp={speedup:.0f}")


if __name__ == "__main__":
    main()
