"""Parquet storage of records (one row each), shared by synthetic and real data.

Signals are ``list<float32>`` columns named by channel; scalars are SI columns; the
resolved config travels as key-value metadata. Files are written to a temporary name
in the same folder and renamed when complete, so a crash never leaves a half file.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

SCHEMA_VERSION = "1"


def record_table(channels: dict[str, np.ndarray], scalars: dict, metadata: dict | None = None) -> pa.Table:
    """One-row table: a list<float32> column per channel, then the scalar columns."""
    cols, names = [], []
    for name, x in channels.items():
        cols.append(pa.array([np.asarray(x, dtype=np.float32)], type=pa.list_(pa.float32())))
        names.append(name)
    for name, v in scalars.items():
        cols.append(pa.array([v]))
        names.append(name)
    table = pa.Table.from_arrays(cols, names=names)
    meta = {"rotorfault.schema_version": SCHEMA_VERSION}
    for k, v in (metadata or {}).items():
        meta[f"rotorfault.{k}"] = v if isinstance(v, str) else json.dumps(v, default=str)
    return table.replace_schema_metadata(meta)


def write_atomic(table: pa.Table, path: str | Path) -> Path:
    """Write ``table`` as zstd Parquet at ``path`` via a temporary file and a rename."""
    path = Path(path)
    if path.suffix != ".parquet":
        raise ValueError(f"output must end in .parquet, got {path}")
    if not path.parent.is_dir():
        raise ValueError(f"output folder does not exist: {path.parent}")
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        pq.write_table(table, tmp, compression="zstd")
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path
