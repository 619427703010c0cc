"""Helpers shared by the tests that drive the CLI and compare corpus folders byte for byte."""

import subprocess
import sys
from pathlib import Path


def cli(*args, **kw):
    """``python -m rotorfault ARGS`` in a subprocess, output captured as text."""
    return subprocess.run([sys.executable, "-m", "rotorfault", *args], capture_output=True, text=True,
                          check=False, **kw)


class Files(dict):
    """Every file of a folder by name, with its bytes; compared as a dict, but a failed
    comparison says which files differ and, for Parquet shards, in which columns and rows."""


def files(d: Path) -> Files:
    """Every file of folder ``d`` by name, with its bytes."""
    return Files({p.name: p.read_bytes() for p in sorted(d.iterdir())})


def explain_difference(a: Files, b: Files) -> list[str]:
    """Lines naming what differs between two folders' files (for pytest's assertion report)."""
    import io

    import numpy as np
    import pyarrow.parquet as pq

    out = ["folders differ:"]
    for name in sorted(set(a) ^ set(b)):
        out.append(f"  {name}: only on the {'left' if name in a else 'right'}")
    for name in sorted(set(a) & set(b)):
        if a[name] == b[name]:
            continue
        if not name.endswith(".parquet"):
            out.append(f"  {name}: {len(a[name])} vs {len(b[name])} bytes, contents differ")
            continue
        try:
            ta, tb = pq.read_table(io.BytesIO(a[name])), pq.read_table(io.BytesIO(b[name]))
        except Exception as exc:  # noqa: BLE001 - a report, never a second failure
            out.append(f"  {name}: differs, and one side does not decode ({exc})")
            continue
        if ta.schema != tb.schema or ta.num_rows != tb.num_rows:
            out.append(f"  {name}: schema or row count differs ({ta.num_rows} vs {tb.num_rows} rows)")
            continue
        found = False
        for c in ta.column_names:
            xa = ta.column(c).to_pylist()
            xb = tb.column(c).to_pylist()
            rows = [i for i, (u, v) in enumerate(zip(xa, xb)) if not _same(u, v)]
            if not rows:
                continue
            found = True
            try:
                da, db = np.asarray(xa, float)[rows], np.asarray(xb, float)[rows]
                detail = f", max |difference| {np.nanmax(np.abs(da - db)):.3g} (of max |value| {np.nanmax(np.abs(da)):.3g})"
            except (TypeError, ValueError):
                detail = f", e.g. {xa[rows[0]]!r} vs {xb[rows[0]]!r}"
            runs = sorted({ta.column("run_id")[i].as_py() for i in rows}) if "run_id" in ta.column_names else []
            out.append(f"  {name}: column {c} differs in rows {rows[:10]}{'...' if len(rows) > 10 else ''}{detail}"
                       + (f" (runs {runs[:5]})" if runs else ""))
        if not found:
            out.append(f"  {name}: same columns and values, different bytes (metadata or encoding)")
    return out


def _same(u, v) -> bool:
    """Equal values, NaN equal to NaN (numbers and lists of numbers)."""
    import numpy as np

    try:
        return bool(np.array_equal(np.asarray(u, float), np.asarray(v, float), equal_nan=True))
    except (TypeError, ValueError):
        return u == v
