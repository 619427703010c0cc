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
import shutil
import time
from collections import Counter
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from .limits import is_whole
from .output import OutputError, claimed_files, output_lock, staged_folder
from .processes import (
    boot_corpus_worker,
    kill_pool,
    main_hidden,
    one_thread_each,
    usable_cores,
    workers_born_ignoring_sigint,
)
from .run import simulate_run  # what the workers run (submitted by reference)
from .sampling import CorpusPlan
from .spec import describe, parameter_columns
from .storage import (
    CONTRACT_COLUMNS,
    LEGACY_MANIFEST,
    MANIFEST,
    PLAN_FILE,
    SHARD_GLOB,
    Store,
    corpus_files,
    corpus_manifest,
    corpus_owned,
    finish_corpus,
    json_bytes,
    read_manifest,
    refuse_inside_corpus,
    shard_name,
    write_shard,
)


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
    # summed wall s of each stage over the runs simulated here (workers' build, setup, kernel,
    # decimate, measure; the client's write), beside wall_s x workers: where the time went
    timings: dict = field(default_factory=dict)
    workers: int = 1

    def time_breakdown(self) -> str:
        """One line: each worker stage's share of the workers' wall time (wall_s x workers), and
        the client's shard writes (which overlap the workers' work)."""
        total = self.wall_s * max(self.workers, 1)
        if not self.timings or total <= 0:
            return "no runs simulated here"
        stages = {k: v for k, v in self.timings.items() if k != "write_s"}
        parts = [f"{k.removesuffix('_s')} {v:.1f} s ({v / total:.1%})" for k, v in stages.items()]
        rest = 1 - sum(stages.values()) / total
        return (f"of {self.wall_s:.1f} s x {self.workers} workers: " + ", ".join(parts)
                + f", other {rest:.1%} (process start, numba cache load, transfers, idle); "
                + f"the client wrote shards for {self.timings.get('write_s', 0.0):.1f} s meanwhile")

    def text(self) -> str:
        size = sum(self.out.size(n) for n in self.out.names() if fnmatch.fnmatch(n, SHARD_GLOB)) / 1e6
        lines = [f"corpus {self.out}: {self.windows} windows from {self.runs} runs in {self.shards} shards "
                 f"({size:.1f} MB), {self.wall_s:.1f} s"
                 + (f", {self.reused_shards} shards kept from an earlier run" if self.reused_shards else "")]
        for label, n in sorted(self.labels.items()):
            lines.append(f"  {label:32s} {n:8d} windows")
        for r in self.retried:
            lines.append(f"  retried at a finer step: {r}")
        if self.timings:
            lines.append(f"  time {self.time_breakdown()}")
        return "\n".join(lines)


def generate(plan: CorpusPlan, out_dir: str | Path, workers: int | None = None, resume: bool = False,
             overwrite: bool = False, progress: bool = True, backend: str = "local",
             scheduler: str | None = None, say=print, pool=None) -> Summary:
    """Write ``plan`` as a corpus at ``out_dir`` (a folder or an fsspec URL).

    ``backend = "local"`` runs the runs in a pool of processes on this machine; ``"dask"``
    on Dask distributed workers (``scheduler`` address, or a local cluster when None).
    Both give the same bytes. A local output is locked for the duration (a second writer
    refuses), and ``overwrite`` builds the new corpus beside the old one and swaps them
    only when it is complete. Worker processes are spawned without re-running the
    caller's ``__main__``, so a script without an ``if __name__ == "__main__":`` guard,
    a notebook or stdin work as they are. ``pool``: a ``WorkerPool`` started earlier (the local
    backend takes its processes over; ``workers`` is then its size).
    """
    if backend not in ("local", "dask"):
        raise CorpusError(f"backend must be 'local' or 'dask', got {backend!r}")
    if scheduler and backend != "dask":
        raise CorpusError("a scheduler address needs backend='dask'")
    if plan.n_windows == 0:
        raise CorpusError("the plan has no windows")
    if workers is not None and (not is_whole(workers) or workers < 1):
        raise ValueError(f"workers must be a whole number >= 1 (or None: one per usable core), got {workers!r}")
    if pool is not None:
        if backend != "local":
            raise CorpusError("a started worker pool serves the local backend only")
        if not pool.available:
            raise RuntimeError("this worker pool was already used or closed: a pool serves one generate")
        if workers is not None and workers != pool.workers:
            raise ValueError(f"workers={workers} but the started pool has {pool.workers}")
        workers = pool.workers
    store = Store(out_dir)
    if store.local is None:  # object stores: no lock; overwrite removes only the files our manifest names
        return _generate_into(store, plan, workers, resume, overwrite, progress, backend, scheduler, say, pool)
    try:
        refuse_inside_corpus(store.local)  # before the lock, whose file would lie in that corpus
        with output_lock(store.local):
            return _generate_local(store, plan, workers, resume, overwrite, progress, backend, scheduler, say,
                                   pool)
    except OutputError as exc:
        raise CorpusError(str(exc)) from None


def _generate_local(store, plan, workers, resume, overwrite, progress, backend, scheduler, say,
                    pool=None) -> Summary:
    """A local output, under its lock: checked to be ours, replaced beside itself on overwrite."""
    owned = claimed_files(store.local, corpus_owned, "corpus")
    _check_disk(store.local, plan, bool(owned) and overwrite and not resume)
    if owned and overwrite and not resume:
        with staged_folder(store.local, owned) as tmp:
            summary = _generate_into(Store(tmp), plan, workers, False, False, progress, backend,
                                     scheduler, say, pool)
        summary.out = store
        return summary
    return _generate_into(store, plan, workers, resume, overwrite, progress, backend, scheduler, say, pool)


def _generate_into(store: Store, plan: CorpusPlan, workers, resume, overwrite, progress, backend, scheduler,
                   say, pool=None) -> Summary:
    t0 = time.perf_counter()
    hashes, fresh = _prepare_output(store, plan, resume, overwrite)
    k = plan.runs_per_shard
    shards = [plan.runs[j * k:(j + 1) * k] for j in range(plan.n_shards)]
    done = {j for j, runs in enumerate(shards) if _shard_complete(store, shard_name(j), runs, hashes)}
    hashes = {n: h for n, h in hashes.items() if n in {shard_name(j) for j in done}}
    unrecorded = [shard_name(j) for j in sorted(done) if shard_name(j) not in hashes]
    for name in unrecorded:  # renamed into place whole, but killed before the plan recorded its checksum
        hashes[name] = hashlib.sha256(store.read_bytes(name)).hexdigest()
    if unrecorded:
        _write_plan(store, plan, hashes)  # the plan an uninterrupted run ends with
    for m in (MANIFEST, LEGACY_MANIFEST):
        if resume and len(done) < len(shards) and store.exists(m):
            store.remove(m)  # a corrupt shard is being redone: the corpus is not complete meanwhile
    todo = [r for j, runs in enumerate(shards) if j not in done for r in runs]
    cores = usable_cores()
    workers = max(1, min(workers or cores, len(todo) or 1))
    if backend == "local" and workers > cores:  # only when asked for: each worker is one busy core
        say(f"warning: {workers} workers on {cores} usable cores: they share cores, so the corpus is no "
            f"faster than with {cores}, and each worker holds its own memory")
    retried, pending = [], {}
    timings = Counter()
    keys = _column_order(plan)
    current = None
    if todo:
        with one_thread_each():  # deterministic, one core per worker
            try:
                runner = partial(_run_local, pool=pool) if backend == "local" else _run_dask
                bar = _progress(len(todo), progress)
                windows_done = 0
                for plan_run, res in runner(todo, workers, scheduler, plan.config_hash, say):
                    current = plan_run
                    if "error" in res:
                        raise CorpusError(f"{res['error']}; configuration: {describe(plan_run.spec)}, "
                                          f"seed {plan_run.seed}. Complete shards are kept; fix the "
                                          f"config and rerun, or --resume after a transient failure.")
                    if res["retried"]:
                        retried.append(res["retried"])
                    timings.update(res.get("timings", {}))
                    j = plan_run.index // k
                    pending.setdefault(j, []).append((plan_run.index, res))
                    if len(pending[j]) == len(shards[j]):
                        name = shard_name(j)
                        tw = time.perf_counter()
                        # in plan order whatever order the runs finished in: the same shard bytes
                        results = [res_ for _, res_ in sorted(pending.pop(j), key=lambda p: p[0])]
                        hashes[name] = _write_shard(store, j, results, keys, in_revolutions(plan))
                        _write_plan(store, plan, hashes)  # the checksum --resume verifies against
                        timings["write_s"] += time.perf_counter() - tw
                    windows_done += plan_run.n_windows
                    if bar is not None:
                        bar.update(1)
                        bar.set_postfix(windows_per_s=f"{windows_done / (time.perf_counter() - t0):.1f}")
                if bar is not None:
                    bar.close()
            except WorkerDied as exc:
                raise CorpusError(f"{exc}. The complete shards are kept: generate again with resume=True "
                                  "(--resume) to continue") from None
            except KeyboardInterrupt:
                raise GenerationInterrupted(f"interrupted{f' at {current.run_id}' if current else ''}: the "
                                            f"{len(hashes)} complete shards are kept; run the same command "
                                            "with --resume to continue") from None
            except Exception:  # a failing run, an unreachable scheduler: before any shard, the plan goes too
                if fresh and not hashes and store.exists(PLAN_FILE):
                    store.remove(PLAN_FILE)  # a rerun then needs neither --resume nor --overwrite
                raise
    _write_manifest(store, plan, shards, hashes)  # last: a reader never sees a half corpus as complete
    labels = Counter()
    for r in plan.runs:
        labels[r.label] += r.n_windows
    return Summary(store, len(plan.runs), plan.n_windows, plan.n_shards, len(done), dict(labels),
                   time.perf_counter() - t0, retried, dict(timings), workers if todo else 1)


class WorkerDied(RuntimeError):
    """A worker process ended without a result (killed, out of memory)."""


class GenerationInterrupted(KeyboardInterrupt):
    """Ctrl-C during ``generate``: workers stopped, complete shards kept; the message says how to go on."""


IN_FLIGHT = 4  # runs submitted per worker (each result is a few MB at most: 8 windows of 16384 float32)


def _run_local(todo, workers, scheduler, tag, say, pool=None):
    """Runs from a pool of spawned processes on this machine, yielded as they finish, with at most
    ``IN_FLIGHT`` per worker submitted: enough queued that a worker finding its next run waits on no
    shard the client is writing meanwhile (issue 15: at two per worker the workers of the shipped
    config stood idle 2 % of their time). A worker that dies ends the pool at once (``BrokenProcessPool``),
    never a hang; on any exit other than completion (error, Ctrl-C) the workers are killed, not waited for."""
    ctx = mp.get_context("spawn")
    if pool is None:
        ex = ProcessPoolExecutor(workers, mp_context=ctx, initializer=boot_corpus_worker)
    else:  # started while the caller planned (its workers already import what a run needs)
        ex = pool.take()
    it, inflight, finished = iter(todo), {}, False

    def fill():
        while len(inflight) < IN_FLIGHT * workers:
            r = next(it, None)
            if r is None:
                return
            with main_hidden(), workers_born_ignoring_sigint():  # processes start inside submit
                inflight[ex.submit(simulate_run, r)] = r

    r = todo[0]
    try:
        try:
            fill()
            while inflight:
                done, _ = wait(inflight, return_when=FIRST_COMPLETED)
                for fut in sorted(done, key=lambda f: inflight[f].index):
                    r = inflight.pop(fut)
                    res = fut.result()
                    yield r, res
                fill()
        except BrokenProcessPool:  # from result() or from submit() once the pool is broken
            raise WorkerDied(f"a worker process died (killed, or out of memory) while simulating "
                             f"{r.run_id} or a run beside it") from None
        finished = True
    finally:
        if finished:
            ex.shutdown(wait=True)
        else:
            kill_pool(ex)


def _run_dask(todo, workers, scheduler, tag, say):
    """Runs in order from Dask distributed workers; a worker that dies has its runs
    rescheduled by Dask (and a failing task is retried), the results are the same."""
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise CorpusError("backend='dask' (--backend dask) needs Dask: pip install 'rotorfault[dask]'") from None
    cluster = None
    if scheduler:
        client = Client(scheduler)
    else:
        with main_hidden():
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


def _prepare_output(store: Store, plan: CorpusPlan, resume: bool, overwrite: bool) -> tuple[dict, bool]:
    """Check the output and write the plan; returns the shard checksums recorded so far, and whether
    the output was empty (a failure before the first shard then leaves nothing either)."""
    entries = store.names()
    recorded: dict = {}
    if entries:
        owned = corpus_files(entries, store.read_bytes)
        if owned is None or any(n not in owned for n in entries):
            raise CorpusError(f"output {store} holds files that are not part of a rotorfault corpus; "
                              "nothing there is touched: choose a new or empty directory")
        same = _plan_hash(store) == plan.config_hash
        if resume:
            if not same:
                raise CorpusError(f"resume: {store} holds a corpus of another config (or none); "
                                  "use the same config and seed, or overwrite=True (--overwrite)")
            recorded = _recorded_hashes(store)
            for n in entries:
                if ".tmp-" in n:
                    store.remove(n)  # leftovers of a killed writer (ours: checked above)
        elif overwrite:  # object stores only: local outputs are rebuilt beside the old corpus
            for n in entries:
                if n in owned:
                    store.remove(n)
        else:
            complete = MANIFEST in entries or LEGACY_MANIFEST in entries
            what = "an unfinished corpus of this config: resume=True (--resume) continues it" if same and not complete \
                else "a corpus of this config: overwrite=True (--overwrite) redoes it" if same \
                else "another config's corpus: overwrite=True (--overwrite) or a new directory"
            raise CorpusError(f"output {store} is not empty ({what})")
    store.makedirs()
    if not store.exists(PLAN_FILE) or not resume:
        _write_plan(store, plan, recorded)
    return recorded, not entries


def _write_plan(store: Store, plan: CorpusPlan, hashes: dict) -> None:
    store.write_atomic(PLAN_FILE, json_bytes({"config_hash": plan.config_hash, "runs": len(plan.runs),
                                              "runs_per_shard": plan.runs_per_shard, "n_shards": plan.n_shards,
                                              "shards": dict(sorted(hashes.items())), "config": plan.config}))


def _recorded_hashes(store: Store) -> dict:
    """Shard checksums the plan (written after each shard) or the manifest recorded."""
    out = {}
    for name in (LEGACY_MANIFEST, MANIFEST, PLAN_FILE):
        if store.exists(name):
            try:
                data = json.loads(store.read_bytes(name))
            except ValueError:
                continue
            if name in (MANIFEST, LEGACY_MANIFEST):
                out.update({s["file"]: s.get("sha256") for s in data.get("shards", []) if s.get("sha256")})
            else:
                out.update(data.get("shards") or {})
    return out


def _plan_hash(store: Store):
    try:
        return json.loads(store.read_bytes(PLAN_FILE))["config_hash"]
    except (OSError, ValueError, KeyError, FileNotFoundError):
        return None


def _shard_complete(store: Store, name: str, runs, hashes: dict) -> bool:
    """A shard is kept only if it decodes, has its rows and matches its recorded checksum."""
    if not store.exists(name):
        return False
    try:
        data = store.read_bytes(name)
        if name in hashes and hashlib.sha256(data).hexdigest() != hashes[name]:
            return False  # corrupt: simulated again
        meta = pq.ParquetFile(pa.BufferReader(data)).metadata
        return meta.num_rows == sum(r.n_windows for r in runs)
    except Exception:  # noqa: BLE001 - unreadable in any way (truncated, bad thrift, bad page): rewrite it
        return False


def _check_disk(folder: Path, plan: CorpusPlan, beside: bool) -> None:
    """Refuse a corpus that cannot fit on the output's file system, with the estimate."""
    need = estimated_corpus_bytes(plan)
    parent = folder if folder.is_dir() else folder.absolute().parent
    try:
        free = shutil.disk_usage(parent).free
    except OSError:
        return
    if need > free:
        raise CorpusError(f"the corpus needs about {need / 1e9:.2f} GB on disk"
                          f"{' (beside the old one until it is replaced)' if beside else ''}, but "
                          f"{parent} has {free / 1e9:.2f} GB free: fewer windows or another --out")


def estimated_corpus_bytes(plan: CorpusPlan) -> int:
    """Disk estimate: float32 samples (noise barely compresses under zstd) plus the scalar columns."""
    first = plan.runs[0]
    return int(sum(r.n_windows * (4 * r.window_length * len(first.channels) + 600) for r in plan.runs))


def _column_order(plan: CorpusPlan) -> list[str]:
    """Scalar columns, identical in every shard: contract first, then parameters sorted."""
    first = list(CONTRACT_COLUMNS)
    params = set()
    for r in plan.runs:
        params |= set(r.params)
    spec_cols = set(parameter_columns(plan.runs[0].spec)) if plan.runs else set()
    peaks = {f"b{b + 1}_ball_load_peak_n" for b in range(len(plan.runs[0].spec.rig.bearings))} if plan.runs else set()
    if in_revolutions(plan):
        first.append("hop_samples")
    return first + sorted((params | spec_cols | peaks) - set(first))


def in_revolutions(plan: CorpusPlan) -> bool:
    """Windows defined in shaft revolutions: their sample count varies from run to run."""
    return (plan.config.get("window") or {}).get("revolutions") is not None


def _write_shard(store: Store, index: int, results: list[dict], keys: list[str], ragged: bool = False) -> str:
    """Write shard ``index`` from simulated runs (``ragged``: windows of varying length, as
    lists) through the one corpus writer (``storage.write_shard``); returns its sha256."""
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
    if ragged:
        channels = {ch: [w for x in xs for w in x] for ch, xs in channels.items()}
    else:
        channels = {ch: np.concatenate(xs) for ch, xs in channels.items()}
    return write_shard(store, index, scalars, channels, ragged, len(results))["sha256"]


def _write_manifest(store: Store, plan: CorpusPlan, shards, hashes: dict) -> None:
    labels = Counter()
    for r in plan.runs:
        labels[r.label] += r.n_windows
    entries = []
    for j, runs in enumerate(shards):
        name = shard_name(j)
        entries.append({"file": name, "rows": sum(r.n_windows for r in runs), "runs": len(runs),
                        "sha256": hashes.get(name) or hashlib.sha256(store.read_bytes(name)).hexdigest()})
    first = plan.runs[0]
    extra = {}
    length, hop = first.window_length, first.hop
    if in_revolutions(plan):
        w = plan.config["window"]
        length = hop = None
        extra = {"window_revolutions": float(w["revolutions"]),
                 "hop_revolutions": float(w.get("hop_revolutions", w["revolutions"])),
                 "window_length_range": [min(r.window_length for r in plan.runs),
                                         max(r.window_length for r in plan.runs)]}
    man = corpus_manifest("synthetic", plan.config, plan.n_windows, len(plan.runs), length, hop,
                          first.measurement.fs, first.channels, first.measurement.units, labels, entries,
                          config_hash=plan.config_hash, **extra)
    finish_corpus(store, man)


__all__ = ["CorpusError", "GenerationInterrupted", "Summary", "generate", "read_manifest", "simulate_run"]
