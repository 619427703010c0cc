"""Starting spawned worker processes safely from any caller: a script without a ``__main__``
guard, a notebook or stdin, and a terminal's Ctrl-C while they boot (generate's pool, Dask's local
cluster, the input transforms' pool in training)."""

from __future__ import annotations

import os
import signal
import sys
import threading
from contextlib import contextmanager

from .limits import is_whole


def usable_cores() -> int:
    """Cores this process may run on: its CPU affinity where the platform tells it (a container,
    a Slurm allocation or ``taskset`` restrict it below ``os.cpu_count()``, which counts the host's)."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


@contextmanager
def main_hidden():
    """Spawned workers re-import the caller's ``__main__`` unless it has no file or spec; the
    worker function lives in a module of ours, so hiding them while processes start lets a script
    without a ``__main__`` guard, a notebook or stdin start workers safely."""
    main = sys.modules.get("__main__")
    saved = {a: getattr(main, a) for a in ("__file__", "__spec__") if main is not None and hasattr(main, a)}
    try:
        if "__file__" in saved:
            del main.__file__
        if "__spec__" in saved:
            main.__spec__ = None
        yield
    finally:
        for a, v in saved.items():
            setattr(main, a, v)


@contextmanager
def workers_born_ignoring_sigint():
    """Processes started in this block ignore Ctrl-C from their first instruction (an ignored
    signal stays ignored across exec), so a Ctrl-C while a worker boots prints no traceback
    from it. The client's own Ctrl-C is held blocked meanwhile (Linux queues a blocked
    signal even while it is ignored) and delivered when the block ends."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old_mask = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)
        signal.pthread_sigmask(signal.SIG_SETMASK, old_mask)


# one core per worker: numpy's BLAS and numba's threads would otherwise each take every core
THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS")


@contextmanager
def one_thread_each():
    """Processes started in this block see one thread per library (deterministic, one core per worker)."""
    saved = {v: os.environ.get(v) for v in THREAD_VARS}
    os.environ.update({v: "1" for v in THREAD_VARS})
    try:
        yield
    finally:
        for v, old in saved.items():
            if old is None:
                os.environ.pop(v, None)
            else:
                os.environ[v] = old


def kill_pool(ex) -> None:
    """Kill a ProcessPoolExecutor's workers now (not waiting for their runs) and shut it down."""
    procs = list((getattr(ex, "_processes", None) or {}).values())  # no public handle on the workers
    for p in procs:
        try:
            p.kill()
        except (OSError, ValueError):
            pass
    ex.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        p.join(timeout=2)


class WorkerPool:
    """``generate``'s local worker processes, started ahead of the work: the command line starts
    them before it plans, so that each worker's interpreter start, imports and numba cache load
    (about 0.9 s) overlap the client's own (about 1 s) instead of following them (issue 15).

    A context manager: ``generate(..., pool=p)`` takes the processes over (it shuts them down or
    kills them as it would its own); a pool that was never taken is shut down on exit.
    """

    def __init__(self, workers: int):
        if not is_whole(workers) or workers < 1:
            raise ValueError(f"workers must be a whole number >= 1, got {workers!r}")
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor

        self.workers = workers
        self._executor = ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn"),
                                             initializer=boot_corpus_worker)
        with main_hidden(), workers_born_ignoring_sigint(), one_thread_each():
            for _ in range(workers):  # each submit spawns one process while none is idle
                self._executor.submit(int)

    @property
    def available(self) -> bool:
        """True until a generate takes the processes over, or the pool is closed."""
        return self._executor is not None

    def take(self):
        """The executor, now the caller's to shut down; a pool is taken once."""
        if self._executor is None:
            raise RuntimeError("this worker pool was already used or closed")
        ex, self._executor = self._executor, None
        return ex

    def close(self) -> None:
        """An unused pool's workers are let finish their start and leave (at most about a second):
        killed, they would leave their queues' semaphores to the resource tracker, which reports
        them on stderr below a command's one-line error."""
        if self._executor is not None:
            self.take().shutdown(wait=True, cancel_futures=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def boot_corpus_worker() -> None:
    """A corpus worker's start: Ctrl-C left to the client, the simulation modules imported and
    numba's cache machinery loaded, before the first run arrives."""
    from rotorfault.generator.run import worker_init

    worker_init()
