"""Starting spawned worker processes safely from any caller: a script without a ``__main__``
guard, a notebook or stdin, and a terminal's Ctrl-C while they boot (generate's pool, Dask's local
cluster, the input transforms' pool in training)."""

from __future__ import annotations

import os
import signal
import sys
import threading
from contextlib import contextmanager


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
