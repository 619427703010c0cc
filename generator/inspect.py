"""``rotorfault info``: what a corpus holds, from its manifest and metadata columns."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from .storage import decoding, read_manifest, verify_shards, window_description

CONDITION_COLUMNS = ("rpm", "load_n")


def corpus_info(corpus_dir: str | Path, verify: bool = True) -> str:
    """A one-screen summary: windows per label and condition, parameter ranges, size.
    ``verify`` checks every shard against the manifest's sha256 first."""
    corpus_dir = Path(corpus_dir)
    man = read_manifest(corpus_dir)
    files = [corpus_dir / s["file"] for s in man["shards"]]
    if verify:
        verify_shards(corpus_dir, man)
    for f in files:
        if not f.is_file():
            raise ValueError(f"{corpus_dir}: shard {f.name} listed in the manifest is missing")
    with decoding(files[0]):
        schema = pq.read_schema(files[0])
    scalar = [n for n in schema.names if n not in man["channels"]]
    tables = []
    for f in files:
        with decoding(f):
            tables.append(pq.read_table(f, columns=scalar))
    table = pa.concat_tables(tables)
    size = sum(f.stat().st_size for f in files)
    window = window_description(man)
    fs = man["fs_hz"]
    fs = f"{fs:g} Hz" if isinstance(fs, (int, float)) else f"{', '.join(f'{v:g}' for v in fs)} Hz"
    head = (f"{corpus_dir}: {table.num_rows} windows, {man['runs']} runs, {len(files)} shards, "
            f"{size / 1e6:.1f} MB on disk")
    what = (f"  origin {man.get('origin', '?')}, {fs}, {window}, channels {', '.join(man['channels'])}, "
            f"units {man['units']}, rotorfault {man['rotorfault_version']}")
    lines = [head, what, "", "windows per label:"]
    labels = table.column("label").to_numpy(zero_copy_only=False)
    for lab, n in zip(*np.unique(labels, return_counts=True)):
        lines.append(f"  {lab:32s} {n:8d}")
    for col in CONDITION_COLUMNS:
        if col in table.column_names:
            x = table.column(col).to_numpy()
            if np.isnan(x).all():  # an imported rig's load, where its manifest does not tell it
                lines.append(f"windows per {col}: not known")
                continue
            x = x[~np.isnan(x)]
            edges = np.unique(np.quantile(x, [0, 0.25, 0.5, 0.75, 1.0]))
            if len(edges) < 2:
                lines.append(f"windows per {col}: all at {edges[0]:g}")
                continue
            counts, _ = np.histogram(x, bins=edges)
            lines.append(f"windows per {col}: " + ", ".join(
                f"[{a:.0f}, {b:.0f}]: {c}" for a, b, c in zip(edges[:-1], edges[1:], counts)))
    lines.append("")
    lines.append("parameter ranges (SI):")
    for name in scalar:
        col = table.column(name)
        if col.type in ("double", "float", "int64", "int32") or str(col.type) in ("double", "int64", "int32"):
            mm = pc.min_max(col)
            lo, hi = mm["min"].as_py(), mm["max"].as_py()
            if lo is not None:
                lines.append(f"  {name:34s} {lo:12.6g} .. {hi:<12.6g}" + NOTES.get(name, ""))
    return "\n".join(lines)


# columns whose name a reader could take for a config setting of the same name
NOTES = {"snr_db": "  (achieved: signal over all disturbances; the snr_db setting is the cap, column snr_cap_db)",
         "snr_cap_db": "  (the drawn snr_db setting: the noise floor rises to keep the SNR at or below it)"}
