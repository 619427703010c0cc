"""Plan runs -> simulate them in parallel -> write labelled windows to Parquet shards.

Determinism: every run is simulated in a worker process with single-threaded BLAS, from
seeds fixed by the plan, so the corpus is bit-identical for any number of workers.
Backends: a local process pool, or Dask distributed workers (``backend="dask"``); the
output may be a folder or an fsspec URL. Crash safety: shard j holds the windows of runs [j k, (j + 1) k); it is written to a
temporary name and renamed when complete; the manifest is written last. ``resume``
keeps the complete shards and simulates the rest, giving the same corpus as an
uninterrupted run. Divergence policy: a run whose integration diverges is retried once
at twice the internal rate; if it fails again the corpus stops cleanly (complete shards
kept, the failing run named with its parameters and seed).
"""

from __future__ import annotations

import fnmatch
import hashlib
import json
import multiprocessing as mp
import os
import time
from collections import Counter
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from .physics.solver import SimulationDiverged
from .sampling import CorpusPlan, RunPlan
from .sensors import measure
from .signal import frames
from .simulate import describe, parameter_columns, simulate
from .storage import (MANIFEST, PLAN_FILE, SHARD_GLOB, WINDOW_ROW_GROUP, Store, corpus_manifest, json_bytes,
                      read_manifest, shard_name, table_bytes, window_table)

_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS")


class CorpusError(RuntimeError):
    """The corpus cannot be generated as asked (output folder, failed run)."""


@dataclass
class Summary:
    out: Store
    runs: int
    windows: int
    shards: int
    reused_shards: int
    labels: dict
    wall_s: float
    retried: list

    def text(self) -> str:
        size = sum(self.out.size(n) for n in self.out.names() if fnmatch.fnmatch(n, SHARD_GLOB)) / 1e6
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
        channels[ch] = frames(x, plan.n_windows, plan.window_length, plan.hop).astype(np.float32)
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
             overwrite: bool = False, progress: bool = True, backend: str = "local",
             scheduler: str | None = None, say=print) -> Summary:
    """Write ``plan`` as a corpus at ``out_dir`` (a folder or an fsspec URL).

    ``backend = "local"`` runs the runs in a pool of processes on this machine; ``"dask"``
    on Dask distributed workers (``scheduler`` address, or a local cluster when None).
    Both give the same bytes. From a script, call this under ``if __name__ == "__main__":``
    (worker processes are spawned).
    """
    if backend not in ("local", "dask"):
        raise CorpusError(f"--backend must be local or dask, got {backend!r}")
    if scheduler and backend != "dask":
        raise CorpusError("--scheduler needs --backend dask")
    t0 = time.perf_counter()
    store = Store(out_dir)
    _prepare_output(store, plan, resume, overwrite)
    k = plan.runs_per_shard
    shards = [plan.runs[j * k:(j + 1) * k] for j in range(plan.n_shards)]
    done = {j for j, runs in enumerate(shards) if _shard_complete(store, shard_name(j), runs)}
    todo = [r for j, runs in enumerate(shards) if j not in done for r in runs]
    workers = max(1, min(workers or os.cpu_count() or 1, len(todo) or 1))
    retried, pending = [], {}
    keys = _column_order(plan)
    if todo:
        saved = {v: os.environ.get(v) for v in _THREAD_VARS}
        os.environ.update({v: "1" for v in _THREAD_VARS})  # deterministic, one core per worker
        try:
            runner = _run_local if backend == "local" else _run_dask
            bar = _progress(len(todo), progress)
            windows_done = 0
            for plan_run, res in runner(todo, workers, scheduler, plan.config_hash, say):
                if "error" in res:
                    raise CorpusError(f"{res['error']}; configuration: {describe(plan_run.spec)}, "
                                      f"seed {plan_run.seed}. Complete shards are kept; fix the "
                                      f"config and rerun, or --resume after a transient failure.")
                if res["retried"]:
                    retried.append(res["retried"])
                j = plan_run.index // k
                pending.setdefault(j, []).append(res)
                if len(pending[j]) == len(shards[j]):
                    _write_shard(store, shard_name(j), pending.pop(j), keys)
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
    _write_manifest(store, plan, shards)  # last: a reader never sees a half corpus as complete
    labels = Counter()
    for r in plan.runs:
        labels[r.label] += r.n_windows
    return Summary(store, len(plan.runs), plan.n_windows, plan.n_shards, len(done), dict(labels),
                   time.perf_counter() - t0, retried)


def _run_local(todo, workers, scheduler, tag, say):
    """Runs in order from a pool of spawned processes on this machine."""
    ctx = mp.get_context("spawn")
    with ctx.Pool(workers) as pool:
        yield from zip(todo, pool.imap(simulate_run, todo, chunksize=1))


def _run_dask(todo, workers, scheduler, tag, say):
    """Runs in order from Dask distributed workers; a worker that dies has its runs
    rescheduled by Dask (and a failing task is retried), the results are the same."""
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise CorpusError("--backend dask needs Dask: pip install 'rotorfault[dask]'") from None
    cluster = None
    if scheduler:
        client = Client(scheduler)
    else:
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               dashboard_address=":0")
        client = Client(cluster)
    try:
        if client.dashboard_link:
            say(f"Dask dashboard: {client.dashboard_link}")
        futures = [client.submit(simulate_run, r, key=f"rotorfault-{tag[:12]}-run-{r.index}", pure=False,
                                 retries=3) for r in todo]
        for r, fut in zip(todo, futures):
            yield r, fut.result()
            fut.release()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def _progress(total, enabled):
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, unit="run", desc="generate", dynamic_ncols=True)


def _prepare_output(store: Store, plan: CorpusPlan, resume: bool, overwrite: bool) -> None:
    def ours(name):
        return name in (MANIFEST, PLAN_FILE) or fnmatch.fnmatch(name, SHARD_GLOB) or ".tmp-" in name

    if store.is_file_location():
        raise CorpusError(f"--out {store} exists and is not a directory")
    entries = store.names()
    if entries:
        foreign = [n for n in entries if not ours(n)]
        same = _plan_hash(store) == plan.config_hash
        if overwrite:
            if foreign:
                raise CorpusError(f"--out {store} holds files that are not part of a rotorfault corpus "
                                  f"({', '.join(sorted(foreign)[:5])}); refusing to overwrite: choose a new directory")
            for n in entries:
                store.remove(n)
        elif resume:
            if not same:
                raise CorpusError(f"--resume: {store} holds a corpus of another config (or none); "
                                  "use the same config and seed, or --overwrite")
            for n in entries:
                if ".tmp-" in n:
                    store.remove(n)  # leftovers of a killed writer
        else:
            what = "an unfinished corpus of this config: add --resume" if same and MANIFEST not in entries \
                else "a corpus of this config: add --overwrite to redo it" if same \
                else "other files or another config's corpus: use --overwrite or a new directory"
            raise CorpusError(f"--out {store} is not empty ({what})")
    store.makedirs()
    if not store.exists(PLAN_FILE):
        store.write_atomic(PLAN_FILE, json_bytes({"config_hash": plan.config_hash, "runs": len(plan.runs),
                                                  "runs_per_shard": plan.runs_per_shard, "config": plan.config}))


def _plan_hash(store: Store):
    try:
        return json.loads(store.read_bytes(PLAN_FILE))["config_hash"]
    except (OSError, ValueError, KeyError, FileNotFoundError):
        return None


def _shard_complete(store: Store, name: str, runs) -> bool:
    if not store.exists(name):
        return False
    try:
        meta = pq.ParquetFile(pa.BufferReader(store.read_bytes(name))).metadata
        return meta.num_rows == sum(r.n_windows for r in runs)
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


def _write_shard(store: Store, name: str, results: list[dict], keys: list[str]) -> None:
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
    store.write_atomic(name, table_bytes(table, WINDOW_ROW_GROUP))


def _write_manifest(store: Store, plan: CorpusPlan, shards) -> None:
    labels = Counter()
    for r in plan.runs:
        labels[r.label] += r.n_windows
    entries = []
    for j, runs in enumerate(shards):
        name = shard_name(j)
        entries.append({"file": name, "rows": sum(r.n_windows for r in runs), "runs": len(runs),
                        "sha256": hashlib.sha256(store.read_bytes(name)).hexdigest()})
    first = plan.runs[0]
    store.write_atomic(MANIFEST, json_bytes(corpus_manifest(
        "synthetic", plan.config, plan.n_windows, len(plan.runs), first.window_length, first.hop,
        first.measurement.fs, first.channels, first.measurement.units, labels, entries,
        config_hash=plan.config_hash)))


__all__ = ["generate", "simulate_run", "CorpusError", "Summary", "read_manifest"]
