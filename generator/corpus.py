"""Plan runs -> simulate them in parallel -> write labelled windows to Parquet shards.

Determinism: every run is simulated in a worker process with single-threaded BLAS, from
seeds fixed by the plan, so the corpus is bit-identical for any number of workers.
Crash safety: shard j holds the windows of runs [j k, (j + 1) k); it is written to a
temporary name and renamed when complete; the manifest is written last. ``resume``
keeps the complete shards and simulates the rest, giving the same corpus as an
uninterrupted run. Divergence policy: a run whose integration diverges is retried once
at twice the internal rate; if it fails again the corpus stops cleanly (complete shards
kept, the failing run named with its parameters and seed).
"""

from __future__ import annotations

import multiprocessing as mp
import os
import time
from collections import Counter
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

from .physics.solver import SimulationDiverged
from .sampling import CorpusPlan, RunPlan
from .sensors import measure
from .simulate import describe, parameter_columns, simulate
from .storage import (MANIFEST, PLAN_FILE, SCHEMA_VERSION, SHARD_GLOB, read_manifest, sha256_file,
                      shard_name, window_table, write_atomic, write_json_atomic, WINDOW_ROW_GROUP)

_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS")


class CorpusError(RuntimeError):
    """The corpus cannot be generated as asked (output folder, failed run)."""


@dataclass
class Summary:
    out: Path
    runs: int
    windows: int
    shards: int
    reused_shards: int
    labels: dict
    wall_s: float
    retried: list

    def text(self) -> str:
        size = sum(f.stat().st_size for f in self.out.glob(SHARD_GLOB)) / 1e6
        lines = [f"corpus {self.out}: {self.windows} windows from {self.runs} runs in {self.shards} shards "
                 f"({size:.1f} MB), {self.wall_s:.1f} s"
                 + (f", {self.reused_shards} shards kept from an earlier run" if self.reused_shards else "")]
        for label, n in sorted(self.labels.items()):
            lines.append(f"  {label:32s} {n:8d} windows")
        for r in self.retried:
            lines.append(f"  retried at a finer step: {r}")
        return "\n".join(lines)


def simulate_run(plan: RunPlan) -> dict:
    """Simulate one run and cut its windows (executed in a worker process)."""
    spec = plan.spec
    retried = None
    try:
        record = simulate(spec, plan.seed)
    except SimulationDiverged as first:
        finer = replace(spec, solver=replace(spec.solver, min_internal_rate=2 * spec.solver.min_internal_rate))
        try:
            record = simulate(finer, plan.seed)
            retried = f"{plan.run_id}: {first}"
        except SimulationDiverged as second:
            return {"error": f"{plan.run_id} ({plan.label}) diverged twice: {second}"}
    rng = np.random.default_rng(plan.noise_seed)
    channels, snrs = {}, []
    for ch in plan.channels:
        x, snr = measure(record.channels[ch], plan.measurement, rng)
        snrs.append(snr)
        idx = np.arange(plan.n_windows)[:, None] * plan.hop + np.arange(plan.window_length)[None, :]
        channels[ch] = x[idx].astype(np.float32)
    meta = record.meta
    scalars = {
        "run_id": plan.run_id, "label": plan.label, "origin": "synthetic",
        "fs_hz": meta["fs_hz"], "rpm": meta["rpm"], "shaft_hz": meta["shaft_hz"], "ftf_hz": meta["ftf_hz"],
        "bpfo_hz": meta["bpfo_hz"], "bpfi_hz": meta["bpfi_hz"], "bsf_hz": meta["bsf_hz"],
        "snr_db": float(np.mean(snrs)), "seed": plan.seed, "units": plan.measurement.units,
        **parameter_columns(spec), **plan.params,
        **{k: v for k, v in meta.items() if k.endswith("_ball_load_peak_n")},
    }
    return {"scalars": scalars, "channels": channels, "retried": retried}


def generate(plan: CorpusPlan, out_dir: str | Path, workers: int | None = None, resume: bool = False,
             overwrite: bool = False, progress: bool = True) -> Summary:
    """Write ``plan`` as a corpus in ``out_dir`` (see the module doc for the guarantees)."""
    t0 = time.perf_counter()
    out = Path(out_dir)
    _prepare_output(out, plan, resume, overwrite)
    k = plan.runs_per_shard
    shards = [plan.runs[j * k:(j + 1) * k] for j in range(plan.n_shards)]
    done = {j for j, runs in enumerate(shards) if _shard_complete(out / shard_name(j), runs)}
    todo = [r for j, runs in enumerate(shards) if j not in done for r in runs]
    workers = max(1, min(workers or os.cpu_count() or 1, len(todo) or 1))
    retried, pending = [], {}
    keys = _column_order(plan)
    if todo:
        saved = {v: os.environ.get(v) for v in _THREAD_VARS}
        os.environ.update({v: "1" for v in _THREAD_VARS})  # deterministic, one core per worker
        try:
            ctx = mp.get_context("spawn")
            with ctx.Pool(workers) as pool:
                bar = _progress(len(todo), progress)
                windows_done = 0
                for plan_run, res in zip(todo, pool.imap(simulate_run, todo, chunksize=1)):
                    if "error" in res:
                        pool.terminate()
                        raise CorpusError(f"{res['error']}; configuration: {describe(plan_run.spec)}, "
                                          f"seed {plan_run.seed}. Complete shards are kept; fix the "
                                          f"config and rerun, or --resume after a transient failure.")
                    if res["retried"]:
                        retried.append(res["retried"])
                    j = plan_run.index // k
                    pending.setdefault(j, []).append(res)
                    if len(pending[j]) == len(shards[j]):
                        _write_shard(out / shard_name(j), pending.pop(j), keys)
                    windows_done += plan_run.n_windows
                    if bar is not None:
                        bar.update(1)
                        bar.set_postfix(windows_per_s=f"{windows_done / (time.perf_counter() - t0):.1f}")
                if bar is not None:
                    bar.close()
        finally:
            for v, old in saved.items():
                if old is None:
                    os.environ.pop(v, None)
                else:
                    os.environ[v] = old
    _write_manifest(out, plan, shards)
    labels = Counter()
    for r in plan.runs:
        labels[r.label] += r.n_windows
    return Summary(out, len(plan.runs), plan.n_windows, plan.n_shards, len(done), dict(labels),
                   time.perf_counter() - t0, retried)


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("rotorfault")
    except PackageNotFoundError:
        return "unknown"


def _progress(total, enabled):
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, unit="run", desc="generate", dynamic_ncols=True)


def _prepare_output(out: Path, plan: CorpusPlan, resume: bool, overwrite: bool) -> None:
    ours = lambda p: p.name in (MANIFEST, PLAN_FILE) or p.match(SHARD_GLOB) or ".tmp-" in p.name  # noqa: E731
    if out.exists() and not out.is_dir():
        raise CorpusError(f"--out {out} exists and is not a directory")
    entries = list(out.iterdir()) if out.exists() else []
    if entries:
        foreign = [p.name for p in entries if not ours(p)]
        same = _plan_hash(out) == plan.config_hash
        if overwrite:
            if foreign:
                raise CorpusError(f"--out {out} holds files that are not part of a rotorfault corpus "
                                  f"({', '.join(sorted(foreign)[:5])}); refusing to overwrite: choose a new directory")
            for p in entries:
                p.unlink()
        elif resume:
            if not same:
                raise CorpusError(f"--resume: {out} holds a corpus of another config (or none); "
                                  "use the same config and seed, or --overwrite")
            for p in entries:
                if ".tmp-" in p.name:
                    p.unlink()  # leftovers of a killed writer
        else:
            what = "an unfinished corpus of this config: add --resume" if same and not (out / MANIFEST).exists() \
                else "a corpus of this config: add --overwrite to redo it" if same \
                else "other files or another config's corpus: use --overwrite or a new directory"
            raise CorpusError(f"--out {out} is not empty ({what})")
    out.mkdir(parents=True, exist_ok=True)
    if not (out / PLAN_FILE).exists():
        write_json_atomic({"config_hash": plan.config_hash, "runs": len(plan.runs),
                           "runs_per_shard": plan.runs_per_shard, "config": plan.config}, out / PLAN_FILE)


def _plan_hash(out: Path):
    import json

    try:
        return json.loads((out / PLAN_FILE).read_text())["config_hash"]
    except (OSError, ValueError, KeyError):
        return None


def _shard_complete(path: Path, runs) -> bool:
    if not path.exists():
        return False
    try:
        return pq.ParquetFile(path).metadata.num_rows == sum(r.n_windows for r in runs)
    except Exception:  # unreadable: rewrite it
        return False


def _column_order(plan: CorpusPlan) -> list[str]:
    """Scalar columns, identical in every shard: contract first, then parameters sorted."""
    first = ["run_id", "window_index", "label", "origin", "fs_hz", "rpm", "shaft_hz", "ftf_hz", "bpfo_hz",
             "bpfi_hz", "bsf_hz", "load_n", "snr_db", "seed", "units"]
    params = set()
    for r in plan.runs:
        params |= set(r.params)
    spec_cols = set(parameter_columns(plan.runs[0].spec)) if plan.runs else set()
    peaks = {f"b{b + 1}_ball_load_peak_n" for b in range(len(plan.runs[0].spec.rig.bearings))} if plan.runs else set()
    return first + sorted((params | spec_cols | peaks) - set(first))


def _write_shard(path: Path, results: list[dict], keys: list[str]) -> None:
    scalars = {k: [] for k in keys}
    channels = {}
    for res in results:
        s = res["scalars"]
        n = len(next(iter(res["channels"].values())))
        for k in keys:
            if k == "window_index":
                scalars[k].extend(range(n))
            else:
                v = s.get(k, "" if k == "misalignment_kind" else float("nan"))
                scalars[k].extend([v] * n)
        for ch, x in res["channels"].items():
            channels.setdefault(ch, []).append(x)
    table = window_table(scalars, {ch: np.concatenate(xs) for ch, xs in channels.items()})
    write_atomic(table, path, row_group_size=WINDOW_ROW_GROUP)


def _write_manifest(out: Path, plan: CorpusPlan, shards) -> None:
    labels = Counter()
    for r in plan.runs:
        labels[r.label] += r.n_windows
    entries = []
    for j, runs in enumerate(shards):
        p = out / shard_name(j)
        entries.append({"file": p.name, "rows": sum(r.n_windows for r in runs), "runs": len(runs),
                        "sha256": sha256_file(p)})
    first = plan.runs[0]
    write_json_atomic({
        "schema_version": SCHEMA_VERSION, "rotorfault_version": _version(), "origin": "synthetic",
        "config": plan.config, "config_hash": plan.config_hash,
        "windows": plan.n_windows, "runs": len(plan.runs), "window_length": first.window_length,
        "hop": first.hop, "fs_hz": first.measurement.fs, "channels": list(first.channels),
        "units": first.measurement.units, "labels": dict(sorted(labels.items())), "shards": entries,
    }, out / MANIFEST)


__all__ = ["generate", "simulate_run", "CorpusError", "Summary", "read_manifest"]
