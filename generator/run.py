"""One corpus run, in a worker: simulate it, measure it, cut its windows.

Apart from ``corpus.py`` (the client: plans in, shards and manifest out, which needs pyarrow) so
that a worker imports neither pyarrow nor the client's writing, and apart from the simulation's
modules (imported inside the functions here) so that the client, which submits ``simulate_run``
by reference, imports no compiled kernel (issue 15: both on a corpus's critical path).
"""

from __future__ import annotations

import signal
import time
from dataclasses import replace

import numpy as np

from .sampling import RunPlan
from .signal import frames
from .spec import parameter_columns


def simulate_run(plan: RunPlan) -> dict:
    """Simulate one run and cut its windows (executed in a worker process)."""
    # the simulation's modules (the compiled kernels, numba) are imported here, in the workers: the
    # client plans, writes and never simulates, and leaves their 0.4 s import to them (issue 15)
    from .physics.solver import SimulationDiverged
    from .sensors import measure

    spec = plan.spec
    retried = None
    t0 = time.perf_counter()
    try:
        record = _simulate_finite(spec, plan)
    except SimulationDiverged as first:
        finer = replace(spec, solver=replace(spec.solver, min_internal_rate=2 * spec.solver.min_internal_rate))
        try:
            record = _simulate_finite(finer, plan)
            retried = f"{plan.run_id}: {first}"
        except SimulationDiverged as second:
            return {"error": f"{plan.run_id} ({plan.label}) diverged twice: {second}"}
    t1 = time.perf_counter()
    rng = np.random.default_rng(plan.noise_seed)
    channels, snrs = {}, []
    for ch in plan.channels:
        x, snr = measure(record.channels[ch], plan.measurement, rng)
        if not np.all(np.isfinite(x)):
            return {"error": f"{plan.run_id} ({plan.label}): the measurement chain gave non-finite samples "
                             f"on {ch} (sensor or noise settings)"}
        snrs.append(snr)
        channels[ch] = frames(x, plan.n_windows, plan.window_length, plan.hop).astype(np.float32)
    meta = record.meta
    scalars = {
        "run_id": plan.run_id, "label": plan.label, "origin": "synthetic",
        "fs_hz": meta["fs_hz"], "rpm": meta["rpm"], "shaft_hz": meta["shaft_hz"], "ftf_hz": meta["ftf_hz"],
        "bpfo_hz": meta["bpfo_hz"], "bpfi_hz": meta["bpfi_hz"], "bsf_hz": meta["bsf_hz"],
        "snr_db": float(np.mean(snrs)), "seed": plan.seed, "units": plan.measurement.units,
        "hop_samples": plan.hop,  # a column only where windows are in revolutions (hop varies by run)
        **parameter_columns(spec), **plan.params,
        **{k: v for k, v in meta.items() if k.endswith("_ball_load_peak_n")},
    }
    # a retried run's first try counts as setup (it was spent, and not in the kernel that gave the record)
    timings = {**record.timings, "measure_s": time.perf_counter() - t1}
    timings["setup_s"] += (t1 - t0) - sum(record.timings.values())
    return {"scalars": scalars, "channels": channels, "retried": retried, "timings": timings}


def _simulate_finite(spec, plan: RunPlan):
    """``simulate``, with a non-finite sample in any channel treated as a divergence."""
    from .physics.solver import SimulationDiverged
    from .simulate import simulate

    record = simulate(spec, plan.seed, channels=plan.channels)
    for ch in plan.channels:
        bad = int(np.sum(~np.isfinite(record.channels[ch])))
        if bad:
            raise SimulationDiverged(f"{bad} non-finite samples in {ch}")
    return record


def worker_init() -> None:
    """A worker's start: it leaves Ctrl-C to the client, which stops them (no tracebacks from every
    worker), and loads numba's cache machinery (its typing registries, a third of a second) on a
    compiled function of three samples, before the first run rather than inside it."""
    from .sensors import Measurement, measure

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    measure(np.zeros(3), Measurement(fs=1000.0, resonance_hz=100.0), np.random.default_rng(0))
