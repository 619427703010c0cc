"""A corpus laid out for the Hugging Face Hub: ``README.md`` (the dataset card) and
``_manifest.json`` at the top, the shards under ``data/``.

A corpus folder keeps its card as ``_README.md``, because folder-level Parquet readers
(pyarrow, pandas) skip names starting with ``_`` but would try to read a ``README.md``;
the Hub wants ``README.md`` beside the data, its YAML header naming the data files. The
export gives that layout. Its manifest lists the shards as ``data/part-*.parquet``, so the
exported folder is still a complete rotorfault corpus (``rf.load_corpus(DEST)``), and
``DEST/data`` holds nothing but Parquet (``pandas.read_parquet(DEST / "data")``).
"""

from __future__ import annotations

import copy
import os
import shutil
from pathlib import Path

from .output import OutputError, output_lock, staged_folder
from .storage import (
    MANIFEST,
    Store,
    dataset_card,
    json_bytes,
    read_manifest,
    record_columns,
    refuse_inside_corpus,
    verify_shards,
)

DATA = "data"


def export_hub(corpus: str | Path, dest: str | Path, copy_files: bool = False) -> Path:
    """Write ``dest`` (new or empty) from the checked ``corpus``: shards under ``data/``
    (hard-linked; copied with ``copy_files`` or across file systems), ``README.md`` (the card,
    pointing at ``data/part-*.parquet``) and the manifest. Built beside ``dest`` and renamed into
    place, so a failure leaves nothing half-written; returns ``dest``."""
    src = Path(corpus)
    man = read_manifest(src)
    verify_shards(src, man)  # a corrupt shard is refused, not published
    dest = Path(dest)
    refuse_inside_corpus(dest)  # the source itself included
    with output_lock(dest):
        if dest.exists() and (not dest.is_dir() or any(dest.iterdir())):
            raise OutputError(f"{dest} exists and is not an empty folder; export_hub writes a new one")
        out = copy.deepcopy(man)
        record_columns(Store(src), out)  # shard paths are still the corpus's here
        # by their own names under data/: a hub layout exported again lists them as data/part-*.parquet already
        for entry in out["shards"]:
            entry["file"] = f"{DATA}/{Path(entry['file']).name}"
        with staged_folder(dest) as tmp:
            (tmp / DATA).mkdir()
            for entry in man["shards"]:
                _place(src / entry["file"], tmp / DATA / Path(entry["file"]).name, copy_files)
            (tmp / "README.md").write_text(dataset_card(out, f"{DATA}/part-*.parquet"))
            (tmp / MANIFEST).write_bytes(json_bytes(out))
    return dest


def _place(src: Path, dst: Path, copy_files: bool) -> None:
    if not copy_files:
        try:
            os.link(src, dst)
            return
        except OSError:
            pass  # another file system, or links not allowed: copy instead
    shutil.copy2(src, dst)
