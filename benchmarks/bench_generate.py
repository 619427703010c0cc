"""Corpus throughput, in fresh processes on all cores (worker start-up and numba's cache load count).

Two measurements, each printed with the config it ran:

1. the general config as shipped (``configs/rig_25k6.toml``: windows of 16 shaft revolutions,
   hop 8), ``--shipped-windows`` windows (default 2000): windows/s and simulated seconds per
   wall second per worker;
2. the reference figure: ``--windows`` (default 10 000) windows of 4096 samples at 25.6 kHz with
   hop = length, the same config otherwise: its last line is ``windows_per_s=<x>``.

For both, the share of wall time spent outside integration is estimated as 1 - (simulated s x
the solver's wall s per simulated s, measured here on one core) / (wall s x workers), and
measured: the workers time each stage of every run (model build, integrator setup and static
equilibrium, the Newmark kernel, decimation, the sensor chain) and the client its writes
(``generate``'s summary line ``time of ...``); 1 - kernel s / (wall s x workers) is the share
outside the kernel, with process start and numba's cache load in the wall time. Last, the time the
command spends before and after ``generate`` (interpreter start, imports, the plan, exit): the
command's wall time less generate's own.

Run: python benchmarks/bench_generate.py [--windows 10000] [--shipped-windows 2000] [--workers N]
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time

from rotorfault.generator.processes import usable_cores

HERE = os.path.dirname(os.path.abspath(__file__))
CONFIG = os.path.join(HERE, "..", "configs", "rig_25k6.toml")


def _plan_seconds(extra: list[str], windows: int) -> float:
    """Simulated seconds (transients included) of the plan the command would run."""
    import rotorfault as rf

    over = {"windows": windows}
    if "--window-length" in extra:
        over["window_length"] = int(extra[extra.index("--window-length") + 1])
    if "--fs" in extra:
        over["fs"] = float(extra[extra.index("--fs") + 1])
    plan = rf.plan(CONFIG, **over)
    return sum(r.spec.solver.duration + r.spec.solver.transient for r in plan.runs)


def _solver_s_per_s() -> float:
    """Wall s per simulated s of one integration on one core (the rig of the config, 1800 rpm)."""
    from rotorfault.generator.config import parse_simulation, resolve_config
    from rotorfault.generator.physics.solver import integrate, static_equilibrium
    from rotorfault.generator.simulate import build_model

    cfg = resolve_config(os.path.join(HERE, "..", "configs", "examples", "outer.toml"),
                         ["rig='xjtu_uer204'", "operating.rpm=1800"])
    spec, seed = parse_simulation(cfg)
    m = build_model(spec, seed)
    dt = 1.0 / (spec.solver.fs * spec.solver.oversample)
    q0 = static_equilibrium(m.system, m.loads, m.bearings, m.omega)
    # recording what a corpus run of the shipped config records (simulate asks the kernel for the DOFs of
    # the kept channels only): b1_housing_y, acceleration column 1, and no displacement
    acc, disp = m.acc_dofs[[1]], m.disp_dofs[:0]
    integrate(m.system, m.loads, m.bearings, m.omega, dt, 10, acc, disp, q0=q0)
    best = float("inf")
    for _ in range(3):
        t0 = time.perf_counter()
        integrate(m.system, m.loads, m.bearings, m.omega, dt, int(1.0 / dt), acc, disp, q0=q0)
        best = min(best, time.perf_counter() - t0)
    return best


def _run(windows: int, extra: list[str], workers: int) -> tuple[float, str]:
    """Wall s of ``rotorfault generate`` in a fresh process, and its summary's time line."""
    out = tempfile.mkdtemp(prefix="rotorfault-bench-")
    try:
        cmd = [sys.executable, "-m", "rotorfault", "generate", CONFIG, "--out", os.path.join(out, "c"),
               "--windows", str(windows), "--workers", str(workers), "--no-progress", *extra]
        t0 = time.perf_counter()
        done = subprocess.run(cmd, check=True, stdout=subprocess.PIPE, text=True)
        wall = time.perf_counter() - t0
        line = next((ln.strip() for ln in done.stdout.splitlines() if ln.strip().startswith("time of")), "")
        return wall, line
    finally:
        shutil.rmtree(out, ignore_errors=True)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--windows", type=int, default=10000)
    ap.add_argument("--shipped-windows", type=int, default=2000)
    ap.add_argument("--workers", type=int, default=usable_cores())
    args = ap.parse_args()
    solver = _solver_s_per_s()
    print(f"solver alone (xjtu_uer204 rig, 1800 rpm, one core): {solver:.4f} wall s per simulated s")
    for what, windows, extra in (
            ("configs/rig_25k6.toml as shipped (16-revolution windows, hop 8)", args.shipped_windows, []),
            ("configs/rig_25k6.toml, 4096-sample windows at 25.6 kHz, hop = length",
             args.windows, ["--window-length", "4096", "--fs", "25600"])):
        simulated = _plan_seconds(extra, windows)
        wall, line = _run(windows, extra, args.workers)
        per_worker = simulated / wall / args.workers
        estimated = 1 - simulated * solver / (wall * args.workers)
        kernel = re.search(r"kernel ([0-9.]+) s", line)
        measured = "" if kernel is None else (
            f"; measured in the workers: {1 - float(kernel.group(1)) / (wall * args.workers):.1%} of "
            f"{wall:.1f} s x {args.workers} (process start included) outside the Newmark kernel")
        print(f"{what}: {windows} windows on {args.workers} workers in {wall:.1f} s: "
              f"{windows / wall:.1f} windows/s, {per_worker:.2f} simulated s per wall s per worker, "
              f"about {estimated:.0%} of the wall time outside integration at the one-core solver rate{measured}")
        if line:
            print(f"  stages, {line}")
            inner = re.search(r"of ([0-9.]+) s x", line)
            if inner is not None:  # the command's wall time before and after generate's own
                print(f"  before and after generate (interpreter start, imports, the plan, exit): "
                      f"{wall - float(inner.group(1)):.1f} s ({1 - float(inner.group(1)) / wall:.1%} of the wall time)")
    print(f"windows_per_s={args.windows / wall:.1f}")


if __name__ == "__main__":
    main()
