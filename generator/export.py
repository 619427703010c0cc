"""A corpus laid out for the Hugging Face Hub: ``README.md`` (the dataset card) at the top,
the shards and the manifest under ``data/``.

A corpus folder keeps its card as ``_README.md``, because folder-level Parquet readers
(pyarrow, pandas) skip names starting with ``_`` but would try to read a ``README.md``;
the Hub wants ``README.md`` beside the data. The export gives both: ``DEST`` is a Hub
dataset repository, ``DEST/data`` a complete rotorfault corpus.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

from .output import OutputError, output_lock, staged_folder
from .storage import CARD, MANIFEST, dataset_card, json_bytes, read_manifest, verify_shards

DATA = "data"


def export_hub(corpus: str | Path, dest: str | Path, copy: bool = False) -> Path:
    """Write ``dest`` (new or empty) from the checked ``corpus``: shards hard-linked (copied
    with ``copy`` or across file systems), manifest and card under ``data/``, the card again as
    ``README.md`` pointing at ``data/part-*.parquet``. Built beside ``dest`` and renamed into
    place, so a failure leaves nothing half-written; returns ``dest``."""
    src = Path(corpus)
    man = read_manifest(src)
    verify_shards(src, man)  # a corrupt shard is refused, not published
    dest = Path(dest)
    with output_lock(dest):
        if dest.exists() and (not dest.is_dir() or any(dest.iterdir())):
            raise OutputError(f"{dest} exists and is not an empty folder; export-hub writes a new one")
        with staged_folder(dest) as tmp:
            data = tmp / DATA
            data.mkdir()
            for entry in man["shards"]:
                _place(src / entry["file"], data / entry["file"], copy)
            (data / CARD).write_text(dataset_card(man))
            (data / MANIFEST).write_bytes(json_bytes(man))
            (tmp / "README.md").write_text(dataset_card(man, f"{DATA}/part-*.parquet"))
    return dest


def _place(src: Path, dst: Path, copy: bool) -> None:
    if not copy:
        try:
            os.link(src, dst)
            return
        except OSError:
            pass  # another file system, or links not allowed: copy instead
    shutil.copy2(src, dst)
