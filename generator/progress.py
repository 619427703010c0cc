"""Progress bars for long work: tqdm on stderr, only where the caller asks for one."""

from __future__ import annotations

import sys


def progress(iterable, total: int | None = None, desc: str = "", unit: str = "it", enabled: bool = False):
    """``iterable`` itself, or wrapped in a tqdm bar when ``enabled``."""
    if not enabled:
        return iterable
    from tqdm import tqdm

    return tqdm(iterable, total=total, desc=desc, unit=unit, dynamic_ncols=True, leave=False, file=sys.stderr)


def interactive() -> bool:
    """Whether stderr is a terminal (the command line's default for its progress bars)."""
    return sys.stderr.isatty()
