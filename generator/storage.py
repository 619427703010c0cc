"""Parquet storage of records (one row each), shared by synthetic and real data.

Signals are ``list<float32>`` columns named by channel; scalars are SI columns; the
resolved config travels as key-value metadata. Files are written to a temporary name
in the same folder and renamed when complete, so a crash never leaves a half file.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from contextlib import contextmanager
from pathlib import Path, PurePosixPath, PureWindowsPath

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

SCHEMA_VERSION = "1"


def package_version() -> str:
    """The installed rotorfault version, recorded in every manifest."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("rotorfault")
    except PackageNotFoundError:
        return "unknown"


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


WINDOW_ROW_GROUP = 64  # rows per row group: small reads for random access by the data layer


def write_atomic(table: pa.Table, path: str | Path, row_group_size: int | None = None) -> Path:
    """Write ``table`` as zstd Parquet at ``path`` via a temporary file and a rename."""
    path = Path(path)
    if path.suffix != ".parquet":
        raise ValueError(f"output must end in .parquet, got {path}")
    if not path.parent.is_dir():
        raise ValueError(f"output folder does not exist: {path.parent}")
    replace_atomic(path, table_bytes(table, row_group_size))
    return path


def replace_atomic(path: Path, data: bytes) -> None:
    """Write ``data`` to a temporary name beside ``path`` and rename it into place."""
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        tmp.write_bytes(data)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


# names Parquet readers skip (a leading "_" or "."), so that pd.read_parquet(DIR),
# pq.read_table(DIR) and pyarrow.dataset.dataset(DIR) open a corpus folder as one data set
MANIFEST = "_manifest.json"
LEGACY_MANIFEST = "manifest.json"  # corpora written before: still read, replaced when rewritten
PLAN_FILE = ".rotorfault-plan.json"
SHARD_GLOB = "part-*.parquet"


def shard_name(index: int) -> str:
    return f"part-{index:05d}.parquet"


def window_table(scalars: dict[str, list], channels: dict, ragged: bool = False) -> pa.Table:
    """Rows of windows: scalar columns, then one fixed_size_list<float32>[L] per channel
    (``channels``: name -> (rows, L) array); ``ragged``: one list<float32> per channel instead,
    for windows whose length varies (windows in shaft revolutions; name -> list of 1-D arrays)."""
    cols, names = [], []
    for name, values in scalars.items():
        if name == "window_index":
            cols.append(_arrow(np.asarray(values, dtype=np.int32)))
        elif name == "seed":
            cols.append(_arrow(np.asarray(values, dtype=np.int64)))
        else:
            cols.append(_arrow(values))
        names.append(name)
    for name, x in channels.items():
        if ragged:
            offsets = np.concatenate([[0], np.cumsum([len(w) for w in x])]).astype(np.int32)
            flat = _arrow(np.concatenate(x).astype(np.float32, copy=False))
            cols.append(pa.ListArray.from_arrays(_arrow(offsets), flat))
            names.append(name)
            continue
        x = np.ascontiguousarray(x, dtype=np.float32)
        cols.append(pa.FixedSizeListArray.from_arrays(_arrow(x.reshape(-1)), x.shape[1]))
        names.append(name)
    return pa.Table.from_arrays(cols, names=names).replace_schema_metadata(
        {"rotorfault.schema_version": SCHEMA_VERSION})


def _arrow(values) -> pa.Array:
    """``pa.array(values)`` for the columns a corpus writes (numbers, strings), built on their
    buffers: ``pa.array`` imports pandas on its first call (0.3-0.6 s of the client's CPU while two
    workers hold a 2-core machine's cores, issue 15). Anything else (None, mixed, bool) takes
    ``pa.array``."""
    if isinstance(values, np.ndarray):
        arr = values
    elif values and all(type(v) is str for v in values):
        data = [v.encode() for v in values]
        ends = np.cumsum([len(b) for b in data])
        if ends[-1] > np.iinfo(np.int32).max:  # beyond a string array's 32-bit offsets: pa.array's own handling
            return pa.array(values)
        offsets = np.concatenate([[0], ends]).astype(np.int32)
        return pa.Array.from_buffers(pa.string(), len(data), [None, pa.py_buffer(offsets),
                                                              pa.py_buffer(b"".join(data))])
    elif values and all(type(v) in (int, float) for v in values):
        arr = np.asarray(values)  # ints alone int64, with any float float64: as pa.array infers them
    else:
        return pa.array(values)
    if arr.dtype.kind not in "fiu" or not arr.dtype.isnative or arr.ndim != 1:  # Arrow's bools are bits
        return pa.array(arr)
    arr = np.ascontiguousarray(arr)
    return pa.Array.from_buffers(pa.from_numpy_dtype(arr.dtype), len(arr), [None, pa.py_buffer(arr)])


def sha256_file(path: str | Path) -> str:
    import hashlib

    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def write_json_atomic(obj, path: str | Path) -> None:
    replace_atomic(Path(path), json_bytes(obj))


def corpus_manifest(origin: str, config: dict, windows: int, runs: int, window_length: int, hop: int,
                    fs_hz, channels: list[str], units: str, labels: dict, shards: list[dict], **extra) -> dict:
    """The manifest of a corpus, the same contract for synthetic and imported real data."""
    return {"schema_version": SCHEMA_VERSION, "rotorfault_version": package_version(), "origin": origin,
            "config": config, **extra, "windows": windows, "runs": runs, "window_length": window_length,
            "hop": hop, "fs_hz": fs_hz, "channels": list(channels), "units": units,
            "labels": dict(sorted(labels.items())), "shards": shards}


CARD = "_README.md"  # the dataset card a corpus carries
LEGACY_CARD = "README.md"


COLUMN_NOTES = {
    "run_id": "one simulated run or one real recording (or stitched group); never split across train and test",
    "window_index": "position of the window in its run (int32)", "label": "fault class, e.g. normal, inner, "
    "outer, ball, misalignment, inner+outer", "origin": "synthetic or real", "fs_hz": "sampling rate (Hz)",
    "rpm": "shaft speed (rpm; for real data, estimated from the vibration unless exact)",
    "shaft_hz": "shaft frequency (Hz)", "ftf_hz": "cage (fundamental train) frequency (Hz)",
    "bpfo_hz": "ball-pass frequency, outer race (Hz)", "bpfi_hz": "ball-pass frequency, inner race (Hz)",
    "bsf_hz": "ball spin frequency (Hz)", "load_n": "radial load (N)",
    "snr_db": "achieved signal-to-disturbance ratio (dB; NaN for real data)", "seed": "physics seed of the run",
    "units": "units of the signal channels", "hop_samples": "hop between windows of the run (samples)",
    "rpm_nominal": "the speed the recording's metadata gave (rpm)", "speed_source": "estimated, exact, or nominal",
}


def generated_from(man: dict, config_hash: str | None) -> bool:
    """Whether the corpus of manifest ``man`` is the synthetic corpus that ``config_hash`` made (the
    same config and seed, so the same windows): what a model trained on it learnt and was selected
    on. The one rule ``train --val``, ``bench-features`` and ``evaluate`` apply before they score."""
    return bool(config_hash) and man.get("origin") == "synthetic" and man.get("config_hash") == config_hash


def window_description(man: dict) -> str:
    """How a corpus's windows are cut, from its manifest: samples, or shaft revolutions."""
    if man.get("window_revolutions") is not None:
        lo, hi = man.get("window_length_range", ["?", "?"])
        return (f"{man['window_revolutions']:g} shaft revolutions per window ({lo}-{hi} samples), hop "
                f"{man['hop_revolutions']:g} revolutions")
    return f"{man.get('window_length')} samples per window, hop {man.get('hop')}"


def dataset_card(man: dict, data_files: str = SHARD_GLOB) -> str:
    """A dataset card (Markdown) for a corpus, from its manifest alone (so it is as deterministic
    as the manifest): what it holds, its columns and units, how to load it, where it came from.
    ``data_files``: where the shards lie relative to the card (``data/part-*.parquet`` in a
    folder made by ``export_hub``)."""
    origin = man.get("origin", "?")
    window = window_description(man)
    cfg = man.get("config") or {}
    if origin == "synthetic":
        rig = cfg.get("rig", {})
        what = ("Synthetic vibration from rotorfault's physics model (finite-element rotor on two ball bearings "
                "with nonlinear Hertz contacts, localized race and ball defects, misalignment; Lu et al. 2025), "
                f"bearing {rig.get('bearing', {}).get('name', rig.get('name', 'of the config'))}, corpus seed "
                f"{cfg.get('seed')}, config hash {man.get('config_hash', '?')[:12]}.")
        if cfg.get("calibration"):
            what += (f" Calibrated to {cfg['calibration'].get('recordings')} healthy recordings of the target "
                     "machine (`config.calibration` in _manifest.json).")
        licence = "Synthetic data: cite rotorfault and Lu et al. 2025 where you publish results on it."
    else:
        what = f"Real recordings imported by rotorfault from the rig manifest {cfg.get('manifest', '?')}."
        licence = "Real recordings keep the licence and citation of the data set they came from."
    labels = "\n".join(f"| {k} | {v} |" for k, v in man.get("labels", {}).items())
    cols = "\n".join(f"- `{k}`: {v}" for k, v in COLUMN_NOTES.items())
    fs = man.get("fs_hz")
    folder = "THIS_FOLDER" if "/" not in data_files else "THIS_FOLDER/" + data_files.rsplit("/", 1)[0]
    hub = ("" if folder == "THIS_FOLDER" else "\n\nThis folder is laid out for the Hugging Face Hub (`rotorfault export-hub`): "
           f"`datasets.load_dataset(\"THIS_FOLDER\")` reads `{data_files}` as this header says, "
           f"`pandas.read_parquet(\"{folder}\")` reads the windows, and the folder is still a rotorfault corpus.")
    return _card_front_matter(man, origin, data_files) + f"""# rotorfault corpus ({origin}): {man.get('windows')} windows

{what}{hub}

- {man.get('windows')} windows from {man.get('runs')} runs in {len(man.get('shards', []))} Parquet shards (zstd)
- sampled at {fs} Hz; {window}
- channels: {', '.join(man.get('channels', []))} (one float32 list per window), units {man.get('units')}
- written by rotorfault {man.get('rotorfault_version')}, schema version {man.get('schema_version')};
  `_manifest.json` holds the resolved config and every shard's sha256 (names starting with `_` or
  `.` are skipped by Parquet readers, so `pandas.read_parquet(THIS_FOLDER)` reads the windows)

| label | windows |
|---|---|
{labels}

## Columns

One row per window; besides the channels and every sampled physical parameter (SI, the unit in the name):

{cols}

## Loading

```python
import rotorfault as rf
ds = rf.load_corpus("THIS_FOLDER", labels="location")     # a PyTorch Dataset: (signal[C, L], label index)
import pyarrow.dataset as pads                             # or without rotorfault:
table = pads.dataset("{folder}", format="parquet").to_table(columns=["run_id", "label"])
```

Split by `run_id` (or `group` for real data), never by window: windows of one run overlap and share
its physics.

## Licence

{licence}
"""


# the columns every corpus row carries first, synthetic or imported, with their types (the card's too)
CONTRACT_COLUMNS = {"run_id": "string", "window_index": "int32", "label": "string", "origin": "string",
              "fs_hz": "float64", "rpm": "float64", "shaft_hz": "float64", "ftf_hz": "float64", "bpfo_hz": "float64",
              "bpfi_hz": "float64", "bsf_hz": "float64", "load_n": "float64", "snr_db": "float64", "seed": "int64",
              "units": "string"}


def _card_front_matter(man: dict, origin: str, data_files: str = SHARD_GLOB) -> str:
    """The card's YAML header in the Hugging Face dataset-card format (features of every column,
    one split, licence, size category, the Parquet files)."""
    n = int(man.get("windows") or 0)
    size = next((c for lim, c in ((1e3, "n<1K"), (1e4, "1K<n<10K"), (1e5, "10K<n<100K"), (1e6, "100K<n<1M"))
                 if n < lim), "1M<n<10M")
    lines = ["---", "license: other",  # the user's data, their licence (the text says whom to cite)
             "task_categories:", "- other",
             "tags:", "- vibration", "- bearing-fault-diagnosis", "- condition-monitoring", f"- {origin}",
             "size_categories:", f"- {size}",
             "configs:", "- config_name: default", "  data_files:", "  - split: train", f"    path: {data_files}",
             "dataset_info:", "  features:"]
    # every column of the shards, as written (``columns``: recorded by ``finish_corpus``); a
    # feature list that names only some of them makes the Hub's loader refuse the files
    columns = man.get("columns") or [*({"name": k, "dtype": v} for k, v in CONTRACT_COLUMNS.items()),
                                     *({"name": ch, "sequence": "float32"} for ch in man.get("channels", []))]
    for c in columns:
        kind = "sequence" if "sequence" in c else "dtype"
        lines += [f"  - name: {c['name']}", f"    {kind}: {c[kind]}"]
    lines += ["  splits:", "  - name: train", f"    num_examples: {n}", "---", ""]
    return "\n".join(lines) + "\n"


def corpus_owned(folder: Path, names: list[str]) -> set[str] | None:
    """The file names our corpus marker claims in the local ``folder`` (for
    ``output.claimed_files``); see :func:`corpus_files`."""
    return corpus_files(names, lambda n: (folder / n).read_bytes())


def corpus_files(names: list[str], read) -> set[str] | None:
    """The file names our corpus marker claims among ``names`` (``read(name) -> bytes`` reads
    one of them, locally or from an object store): the manifest's shards, or the plan's shard
    slots for an unfinished corpus, plus their temporary names; None when neither a manifest
    nor a plan of ours is there."""
    shard_names: set[str] = set()
    for m in (MANIFEST, LEGACY_MANIFEST):
        if m in names:
            try:
                shard_names |= {s["file"] for s in json.loads(read(m))["shards"]}
            except (OSError, ValueError, KeyError, TypeError):
                return None
    if PLAN_FILE in names:
        try:
            plan = json.loads(read(PLAN_FILE))
            n = plan.get("n_shards") or -(-int(plan["runs"]) // int(plan["runs_per_shard"]))
        except (OSError, ValueError, KeyError, TypeError, ZeroDivisionError):
            return None
        shard_names |= {shard_name(j) for j in range(int(n))}
    elif MANIFEST not in names and LEGACY_MANIFEST not in names:
        return None
    ours = shard_names | {MANIFEST, LEGACY_MANIFEST, PLAN_FILE, CARD, LEGACY_CARD}
    return ours | {n for n in names if n.startswith(".") and ".tmp-" in n and n[1:].split(".tmp-")[0] in ours}


def enclosing_corpus(path: str | Path) -> Path | None:
    """The corpus folder of ours that the local ``path`` would lie inside (a folder above it holding
    our manifest or plan), else None. A corpus opens as one Parquet data set (``pd.read_parquet``,
    ``pyarrow.dataset``) and those read every Parquet file below it, so shards written inside
    another corpus would be read twice as its rows."""
    p = Path(path).resolve()
    for parent in p.parents:
        names = [n for n in (MANIFEST, LEGACY_MANIFEST, PLAN_FILE) if (parent / n).is_file()]
        if names and corpus_files(names, lambda n, d=parent: (d / n).read_bytes()) is not None:
            return parent
    return None


def refuse_inside_corpus(path: str | Path, what: str = "these shards") -> None:
    """Refuse (``OutputError``) an output at ``path`` (a corpus, or ``what`` else it writes as
    Parquet) inside a corpus folder."""
    parent = enclosing_corpus(path)
    if parent is not None:
        from .output import OutputError

        raise OutputError(f"{path} lies inside the corpus {parent}: read as one Parquet data set, that corpus "
                          f"would count {what} as its own rows; choose a folder outside it")


class CorpusIntegrityError(ValueError):
    """A shard is missing, unreadable or differs from the checksum its manifest records."""


def verify_shards(corpus_dir: str | Path, manifest: dict, hint: str | None = None) -> None:
    """Check every shard the manifest lists against its recorded sha256 (and that it decodes
    as Parquet); the error names the shard and what to do. Cost: one sequential read."""
    corpus_dir = Path(corpus_dir)
    hint = hint or _repair_hint(manifest, corpus_dir)
    for s in manifest.get("shards", []):
        f = corpus_dir / s["file"]
        if not f.is_file():
            raise CorpusIntegrityError(f"{corpus_dir}: shard {s['file']} listed in the manifest is missing; {hint}")
        want = s.get("sha256")
        if want and sha256_file(f) != want:
            raise CorpusIntegrityError(f"{f}: checksum differs from the manifest (the file is corrupt or was "
                                       f"changed after it was written); {hint}")
        check_parquet(f, hint, rows=s.get("rows"))


def check_parquet(path: Path, hint: str = "", rows: int | None = None) -> None:
    """Open ``path``'s Parquet footer; a file that cannot be decoded is one clear error."""
    with decoding(path, hint):
        meta = pq.ParquetFile(path).metadata
    if rows is not None and meta.num_rows != rows:
        raise CorpusIntegrityError(f"{path}: {meta.num_rows} rows, the manifest says {rows}"
                                   f"{'; ' + hint if hint else ''}")


@contextmanager
def decoding(path: Path, hint: str = ""):
    """A shard that cannot be decoded is one clear error naming it (and ``hint``, what to do),
    never a thrift traceback."""
    try:
        yield
    except (OSError, ValueError, pa.ArrowException) as exc:
        if isinstance(exc, CorpusIntegrityError):
            raise
        first = str(exc).splitlines()[0][:120] if str(exc) else ""
        hint = hint or "the corpus is damaged: regenerate it (generate --resume) or import it again"
        raise CorpusIntegrityError(f"{path}: cannot be decoded as Parquet ({type(exc).__name__}: {first}); "
                                   f"{hint}") from None


def _repair_hint(manifest: dict, corpus_dir: Path) -> str:
    if manifest.get("origin") == "real":
        return "import the recordings again (rotorfault import-rig MANIFEST --out DIR --overwrite)"
    return (f"regenerate it with the same config: rotorfault generate CONFIG --out {corpus_dir} --resume "
            "(corrupt shards are simulated again)")


def manifest_path(corpus_dir: str | Path) -> Path:
    """The corpus's manifest file: ``_manifest.json``, or ``manifest.json`` in corpora written
    before the rename (the new name where neither exists)."""
    d = Path(corpus_dir)
    return d / LEGACY_MANIFEST if not (d / MANIFEST).is_file() and (d / LEGACY_MANIFEST).is_file() else d / MANIFEST


def read_manifest(corpus_dir: str | Path) -> dict:
    """The manifest of a complete corpus, or a clear error naming what is wrong."""
    p = manifest_path(corpus_dir)
    if not p.is_file():
        d = Path(corpus_dir)
        if not d.exists():
            raise ValueError(f"{corpus_dir}: no such folder")
        if d.is_file():
            inside = f" (the corpus is the folder that holds it: {d.parent})" if manifest_path(d.parent).is_file() else ""
            raise ValueError(f"{corpus_dir}: a file, not a corpus folder{inside}")
        if (d / PLAN_FILE).is_file():
            raise ValueError(f"{corpus_dir}: no {MANIFEST}: an unfinished corpus (generate it again with "
                             "--resume to finish it)")
        raise ValueError(f"{corpus_dir}: no {MANIFEST}: not a rotorfault corpus (generate or import-rig writes one)")
    try:
        man = json.loads(p.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"{p}: not valid JSON: {exc}") from None
    if not isinstance(man, dict) or not isinstance(man.get("shards"), list) or not man["shards"]:
        raise ValueError(f"{p}: not a rotorfault corpus manifest (no shard list)")
    for entry in man["shards"]:
        f = entry.get("file") if isinstance(entry, dict) else None
        if not _inside_name(f):
            raise ValueError(f"{p}: a shard entry names {f!r}, not a file inside the corpus folder (a relative "
                             "path without '..'); the manifest is damaged or was edited")
    rates = man.get("fs_hz") if isinstance(man.get("fs_hz"), list) else [man.get("fs_hz")]
    if not all(isinstance(v, (int, float)) and math.isfinite(v) and v > 0 for v in rates):
        raise ValueError(f"{p}: fs_hz = {man.get('fs_hz')!r} is not a finite positive number")
    return man


def _inside_name(name) -> bool:
    """``name`` is a relative path that stays inside its folder (``part-00000.parquet``, or
    ``data/part-00000.parquet`` in a hub layout): a manifest is read, and what it names opened."""
    if not isinstance(name, str) or not name.strip():
        return False
    posix, win = PurePosixPath(name), PureWindowsPath(name)
    return not (posix.is_absolute() or win.is_absolute() or win.drive or ".." in win.parts)


class Store:
    """Where a corpus lives: a local folder, or any fsspec URL (``s3://``, ``gs://``,
    ``memory://``...; the matching fsspec package must be installed). Every write goes
    to a temporary name and is moved into place, so readers never see half a file."""

    def __init__(self, location: str | Path):
        text = str(location)
        if "://" in text and not text.startswith("file://"):
            import fsspec

            self.fs, self.root = fsspec.core.url_to_fs(text)
            self.local = None
        else:
            self.fs, self.root = None, text.removeprefix("file://")
            self.local = Path(self.root)
        self.url = text

    def __str__(self) -> str:
        return self.url

    def _p(self, name: str) -> str:
        return f"{self.root.rstrip('/')}/{name}"

    def names(self) -> list[str]:
        if self.local is not None:
            return sorted(p.name for p in self.local.iterdir()) if self.local.is_dir() else []
        if not self.fs.exists(self.root):
            return []
        return sorted(p.rstrip("/").rsplit("/", 1)[-1] for p in self.fs.ls(self.root, detail=False))

    def exists(self, name: str) -> bool:
        return (self.local / name).exists() if self.local is not None else self.fs.exists(self._p(name))

    def read_bytes(self, name: str) -> bytes:
        return (self.local / name).read_bytes() if self.local is not None else self.fs.cat_file(self._p(name))

    def size(self, name: str) -> int:
        return (self.local / name).stat().st_size if self.local is not None else self.fs.size(self._p(name))

    def parquet_schema(self, name: str) -> pa.Schema:
        """The schema of a Parquet file here, read from its footer (not the whole file)."""
        if self.local is not None:
            return pq.read_schema(self.local / name)
        with self.fs.open(self._p(name), "rb") as f:
            return pq.read_schema(f)

    def makedirs(self) -> None:
        if self.local is not None:
            self.local.mkdir(parents=True, exist_ok=True)
        else:
            self.fs.makedirs(self.root, exist_ok=True)

    def remove(self, name: str) -> None:
        if self.local is not None:
            (self.local / name).unlink()
        else:
            self.fs.rm(self._p(name))

    def write_atomic(self, name: str, data: bytes) -> None:
        if self.local is not None:
            replace_atomic(self.local / name, data)
        else:
            tmp = f".{name}.tmp-{os.getpid()}"
            self.fs.pipe_file(self._p(tmp), data)
            self.fs.mv(self._p(tmp), self._p(name))


def table_bytes(table: pa.Table, row_group_size: int | None = None) -> bytes:
    """A table as zstd Parquet bytes. Only the string columns are dictionary-encoded: on float
    signals a dictionary never pays (every sample differs) and costs a third more bytes and
    about ten times the encoding time (measured on a 16-run shard, issue 15)."""
    sink = pa.BufferOutputStream()
    strings = [f.name for f in table.schema if pa.types.is_string(f.type) or pa.types.is_large_string(f.type)]
    pq.write_table(table, sink, compression="zstd", row_group_size=row_group_size, use_dictionary=strings)
    return sink.getvalue().to_pybytes()


def write_shard(store: Store, index: int, scalars: dict[str, list], channels: dict, ragged: bool = False,
                runs: int | None = None) -> dict:
    """Shard ``index`` of a corpus (synthetic or imported alike) through ``store``: one
    ``window_table`` as Parquet, written atomically; returns its manifest entry (file,
    rows, runs, sha256 of the bytes written)."""
    table = window_table(scalars, channels, ragged)
    data = table_bytes(table, WINDOW_ROW_GROUP)
    name = shard_name(index)
    store.write_atomic(name, data)
    return {"file": name, "rows": table.num_rows, "runs": runs, "sha256": hashlib.sha256(data).hexdigest()}


def finish_corpus(store: Store, man: dict) -> None:
    """Close a corpus (synthetic or imported alike): the columns of its shards recorded in the
    manifest (``columns``, what the card's features list), its dataset card, then its manifest,
    last, because the manifest's presence is what says a corpus is complete; a manifest or card
    of the layout before the rename is removed."""
    record_columns(store, man)
    store.write_atomic(CARD, dataset_card(man).encode())
    store.write_atomic(MANIFEST, json_bytes(man))
    for old in (LEGACY_MANIFEST, LEGACY_CARD):
        if store.exists(old):
            store.remove(old)


def record_columns(store: Store, man: dict) -> None:
    """``man["columns"]`` from the first shard's footer (``shard_columns``), where the manifest
    does not record them yet (a corpus written before it did)."""
    if man.get("shards") and "columns" not in man:
        man["columns"] = shard_columns(store.parquet_schema(man["shards"][0]["file"]))


def shard_columns(schema: pa.Schema) -> list[dict]:
    """A shard's columns in the Hugging Face features vocabulary: ``{"name", "dtype"}``, or
    ``{"name", "sequence"}`` for a list column (the signal windows)."""
    names = {"double": "float64", "float": "float32", "halffloat": "float16"}

    def hf(t) -> str:
        return "string" if pa.types.is_string(t) or pa.types.is_dictionary(t) else names.get(str(t), str(t))

    out = []
    for f in schema:
        t = f.type
        if pa.types.is_list(t) or pa.types.is_fixed_size_list(t) or pa.types.is_large_list(t):
            out.append({"name": f.name, "sequence": hf(t.value_type)})
        else:
            out.append({"name": f.name, "dtype": hf(t)})
    return out


def json_bytes(obj) -> bytes:
    return (json.dumps(obj, indent=2, sort_keys=True, default=str) + "\n").encode()
