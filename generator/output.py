"""Where results go: which folders and files are ours, one writer at a time, replace only when complete.

One rule for every writer (``generate``, ``import-rig``, ``train``, ``evaluate``, ``simulate``,
``plot``): a folder is ours only if it holds our marker (a corpus manifest or plan, a training
run's ``config.json``, a plot index) and only files that marker names. Replacing builds the new
result beside the old one and swaps the two when the new one is complete; nothing that is not
ours is ever deleted. An advisory lock beside the output makes a second writer refuse at once.
"""

from __future__ import annotations

import errno
import json
import os
import shutil
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

LOCK_SUFFIX = ".lock"


class OutputError(ValueError):
    """The output path cannot be written as asked (foreign files, another writer, not a folder)."""


def lock_path(path: str | Path) -> Path:
    """The advisory lock file of an output: ``.NAME.lock`` beside it (it outlives swaps)."""
    p = Path(path).absolute()
    return p.with_name(f".{p.name}{LOCK_SUFFIX}")


@contextmanager
def output_lock(path: str | Path) -> Iterator[None]:
    """Hold an exclusive, non-blocking advisory lock on ``path`` for the duration of the block.

    A second writer of the same output fails at once with :class:`OutputError` instead of
    interleaving its files with ours. The lock dies with the process (``flock``), so a killed
    writer never leaves a stale lock behind."""
    import fcntl

    lp = lock_path(path)
    if not lp.parent.is_dir():
        raise OutputError(f"output folder does not exist: {lp.parent}")
    fd = os.open(lp, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            if exc.errno not in (errno.EAGAIN, errno.EACCES, errno.EWOULDBLOCK):
                raise
            try:
                holder = os.pread(fd, 64, 0).decode(errors="replace").strip() or "?"
            except OSError:
                holder = "?"
            raise OutputError(f"{path} is being written by another rotorfault process (pid {holder}); "
                              "wait for it to finish or choose another output") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        yield
    finally:
        os.close(fd)


def claimed_files(path: str | Path, owned: Callable[[Path, list[str]], set[str] | None],
                  what: str) -> set[str] | None:
    """The files of the output folder ``path``, when every one of them is ours; None when the
    folder is absent or empty.

    ``owned(folder, names)`` returns the names our marker claims there, or None when no marker
    of ours is present. Anything else raises :class:`OutputError` naming the foreign files."""
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise OutputError(f"{p} exists and is not a folder")
    names = sorted(n.name for n in p.iterdir()) if p.exists() else []
    if not names:
        return None
    claimed = owned(p, names)
    if claimed is None:
        raise OutputError(f"{p} holds files that are not part of a rotorfault {what} ({_few(names)}); "
                          "nothing there is touched: choose a new or empty folder")
    foreign = [n for n in names if n not in claimed]
    if foreign:
        raise OutputError(f"{p} holds a rotorfault {what} but also files that are not part of it "
                          f"({_few(foreign)}); "
                          "nothing there is touched: move them away or choose another folder")
    return set(names)


@contextmanager
def replaced_folder(path: str | Path, owned: Callable[[Path, list[str]], set[str] | None], what: str,
                    overwrite: bool = True) -> Iterator[Path]:
    """Lock ``path``, check that it is new, empty or ours (``claimed_files``), and yield a staging
    folder that replaces it when the block completes; an earlier result of ours is replaced only
    with ``overwrite``."""
    with output_lock(path):
        old = claimed_files(path, owned, what)
        if old and not overwrite:
            raise OutputError(f"{path} holds a {what} already (overwrite=True, or --overwrite, replaces it)")
        with staged_folder(path, old) as tmp:
            yield tmp


def staging_path(path: str | Path, tag: str = "new") -> Path:
    """A hidden sibling of ``path`` to build a replacement in (same file system: rename is atomic)."""
    p = Path(path).absolute()
    return p.with_name(f".{p.name}.{tag}-{os.getpid()}")


@contextmanager
def staged_folder(path: str | Path, owned_names: set[str] | None = None) -> Iterator[Path]:
    """Yield a fresh sibling folder to build a result in; on success swap it into ``path``.

    The old folder (already checked to be ours, ``owned_names`` its files) is moved aside
    first and removed file by file only after the new one is in place; on any error the
    staging folder is removed and the old result stays as it was."""
    target = Path(path).absolute()
    tmp = staging_path(target)
    if tmp.exists():
        shutil.rmtree(tmp)  # our own pid's leftover: the name carries this process's id
    tmp.mkdir(parents=True)
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    swap_into_place(tmp, target, owned_names)


def swap_into_place(new: Path, target: Path, owned_names: set[str] | None = None) -> None:
    """Put the complete folder ``new`` at ``target``; the old ``target`` (ours) goes last."""
    old = None
    if target.exists():
        old = staging_path(target, "old")
        os.replace(target, old)
    try:
        os.replace(new, target)
    except BaseException:
        if old is not None:
            os.replace(old, target)
        raise
    if old is not None:
        remove_owned(old, owned_names)


def remove_owned(folder: Path, names: set[str] | None) -> None:
    """Delete the named files of ``folder`` (and the folder when that empties it), nothing else."""
    for n in names or ():
        f = folder / n
        if f.is_file() or f.is_symlink():
            f.unlink()
    try:
        folder.rmdir()
    except OSError:
        pass  # something else appeared there: left as it is


def file_is_ours(path: Path, check: Callable[[Path], bool]) -> bool:
    """True when ``path`` does not exist or ``check`` recognises it as one of our outputs."""
    if not path.exists():
        return True
    if path.is_dir():
        raise OutputError(f"{path} is a folder, not a file")
    try:
        return bool(check(path))
    except Exception:  # noqa: BLE001 - a file the check cannot even read is not one of ours
        return False


def json_has_key(key: str) -> Callable[[Path], bool]:
    """A ``file_is_ours`` check: a JSON object carrying ``key`` (our report marker)."""
    def check(path: Path) -> bool:
        obj = json.loads(path.read_text())
        return isinstance(obj, dict) and key in obj
    return check


def _few(names: list[str]) -> str:
    return ", ".join(names[:5]) + (f" and {len(names) - 5} more" if len(names) > 5 else "")


__all__ = ["OutputError", "claimed_files", "file_is_ours", "json_has_key", "lock_path", "output_lock",
           "remove_owned", "replaced_folder", "staged_folder", "staging_path", "swap_into_place"]
