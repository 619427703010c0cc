"""A PyTorch ``Dataset`` over a rotorfault corpus directory (synthetic or imported real).

Lazy by default: only the scalar columns are read up front; a window's signal is read
from its Parquet row group on access, through a file handle opened per worker process
(safe with ``DataLoader(num_workers=N)``), with a small cache of decoded row groups.
``in_memory=True`` decodes the selected channels once, for fast training.
"""

from __future__ import annotations

import os
from collections import OrderedDict
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq
import torch
from rotorfault.generator.storage import (
    CorpusIntegrityError,
    decoding,
    read_manifest,
    verify_shards,
)
from torch.utils.data import Dataset

from .labels import get_mapping


class CorpusDataset(Dataset):
    """Windows of a corpus as ``(signal[channels, length] float32, label_index)``.

    Parameters
    ----------
    root : corpus directory (``_manifest.json`` + ``part-*.parquet``)
    channels : channel columns to stack (default: all signal channels of the corpus)
    labels : a label mapping name (``full``, ``location``, ``binary``) or ``a=b`` pairs
    classes : the class order for label indices (default: sorted mapped labels); labels
        outside it get index -1 (reported, never silently dropped)
    transform : callable ``(x, meta) -> x`` (see ``transforms.py``)
    with_meta : also return the row's scalar metadata as a dict
    indices : restrict to these window indices (e.g. one side of a split)
    in_memory : decode the selected channels once (fast training) instead of lazily
    verify : check every shard's sha256 against the manifest when the corpus is opened (one
        sequential read of the shards; ``False`` for users who accept the risk of silent corruption)
    """

    def __init__(self, root: str | Path, channels: list[str] | None = None, labels: str = "full",
                 classes: list[str] | None = None, transform: Callable | None = None,
                 with_meta: bool = False, indices=None, in_memory: bool = False, verify: bool = True):
        self.root = Path(root)
        self.manifest = read_manifest(self.root)
        self.files = [self.root / s["file"] for s in self.manifest["shards"]]
        for f in self.files:
            if not f.is_file():
                raise CorpusIntegrityError(f"{self.root}: shard {f.name} listed in the manifest is missing")
        if verify:
            verify_shards(self.root, self.manifest)
        available = list(self.manifest["channels"])
        self.channels = list(channels or available)
        for ch in self.channels:
            if ch not in available:
                raise ValueError(f"{self.root}: no channel {ch!r} (has {', '.join(available)})")
        with decoding(self.files[0]):
            schema = pq.read_schema(self.files[0])
        self.scalar_columns = [n for n in schema.names if n not in available]
        tables, loc = [], []
        for fi, f in enumerate(self.files):
            with decoding(f):
                pf = pq.ParquetFile(f)
                t = pf.read(columns=self.scalar_columns)
            tables.append(t)
            for rg in range(pf.num_row_groups):
                n = pf.metadata.row_group(rg).num_rows
                loc.extend((fi, rg, r) for r in range(n))
        self.meta = _concat_columns(tables)
        self._loc = np.array(loc, dtype=np.int64).reshape(-1, 3)
        mapping = get_mapping(labels)
        self.stored_labels = np.asarray(self.meta["label"])
        self.mapped_labels = np.array([mapping(x) for x in self.stored_labels])
        self.classes = list(classes) if classes is not None else sorted(set(self.mapped_labels))
        lookup = {c: i for i, c in enumerate(self.classes)}
        self.targets = np.array([lookup.get(x, -1) for x in self.mapped_labels], dtype=np.int64)
        self.indices = np.arange(len(self._loc)) if indices is None else np.asarray(indices, dtype=np.int64)
        self.transform = transform
        self.with_meta = with_meta
        self._handles: dict = {}
        self._pid = None
        self._cache: OrderedDict = OrderedDict()
        self._memory = self._load_all() if in_memory else None

    # --- public -------------------------------------------------------------
    def __len__(self) -> int:
        return len(self.indices)

    def __getitem__(self, i: int):
        k = int(self.indices[i])
        x = self.window(k)
        meta = self.row_meta(k)
        if self.transform is not None:
            x = self.transform(x, meta)
        out = (torch.from_numpy(np.ascontiguousarray(x, dtype=np.float32)), int(self.targets[k]))
        return (*out, meta) if self.with_meta else out

    def window(self, k: int) -> np.ndarray:
        """The raw selected channels of window ``k`` (position in the full corpus), (C, L)."""
        k = int(k)
        return self._memory[k] if self._memory is not None else self._read(k)

    @property
    def metadata(self):
        """The selected windows' scalar columns as a pandas ``DataFrame`` (one row per window, in
        dataset order; ``label_index`` added): for filtering, grouping and joining with results."""
        import pandas as pd

        frame = pd.DataFrame({c: self.meta[c][self.indices] for c in self.scalar_columns})
        frame["label_index"] = self.targets[self.indices]
        return frame

    def row_meta(self, k: int) -> dict:
        return {c: _py(self.meta[c][k]) for c in self.scalar_columns}

    def groups(self) -> np.ndarray:
        """Split groups per window: ``group`` for real data, ``run_id`` for synthetic."""
        return np.asarray(self.meta["group"] if "group" in self.meta else self.meta["run_id"])

    def pieces(self) -> list[tuple[list[int], np.ndarray]]:
        """The continuous signals behind the selected windows: per recording (``run_id``)
        and source file, runs of consecutive ``window_index`` joined back (the first
        ``hop`` samples of each window, the whole last one) when the corpus hop tiles the
        signal (hop <= window length), else each window alone. Returns
        ``[(window positions, signal[channels, samples])]`` in corpus order."""
        per_row_hop = "hop_samples" in self.meta  # windows in revolutions: the hop follows the run's speed
        if not per_row_hop:
            length = int(self.manifest["window_length"])
            hop = int(self.manifest.get("hop") or length)
        groups: dict = {}
        for k in self.indices:
            src = self.meta["source_file"][k] if "source_file" in self.meta else None
            groups.setdefault((self.meta["run_id"][k], src), []).append((int(self.meta["window_index"][k]), int(k)))
        out = []
        for items in groups.values():
            items.sort()
            if per_row_hop:
                k0 = items[0][1]
                hop, length = int(self.meta["hop_samples"][k0]), self.window(k0).shape[1]
            start = 0
            for j in range(1, len(items) + 1):
                if j < len(items) and hop <= length and items[j][0] == items[j - 1][0] + 1:
                    continue
                ks = [k for _, k in items[start:j]]
                parts = [self.window(k)[:, :hop] for k in ks[:-1]] + [self.window(ks[-1])]
                out.append((ks, np.concatenate(parts, axis=1)))
                start = j
        return out

    def recut(self, length_of, offset: float = 0.0, shortest: float = 1.0, keep_short: bool = False,
              revolutions: float | None = None):
        """Windows of ``length_of(meta)`` samples (no overlap; per recording, so that a length in
        revolutions follows each recording's speed) cut from the continuous signals behind the
        windows (``pieces``), as ``(windows [(signal, meta)], stored labels, run ids, lengths)``.
        ``offset``: the first window of each signal starts this fraction of a window in (the cut
        phase; 0: at its first sample).
        A signal shorter than its length but at least ``shortest`` of it is one window, the whole
        signal (a model's lines a little broader than in training, instead of none). A signal
        shorter still (a snapshot) keeps its stored windows with ``keep_short``; without it, the
        answer is None (``short_pieces`` names them). ``lengths``: the window length in samples, or
        [shortest, longest] where they differ; None for an empty dataset (no windows).
        ``revolutions``: the windows are this many shaft revolutions (``length_of`` their samples at a
        recording's speed); where a recording's windows carry speeds that differ (a drifting shaft,
        ``import-rig``'s ``speed_change``), each is cut to that many revolutions of the speed
        interpolated between its windows' middles, its meta carrying its own mean speed."""
        if not 0 <= offset < 1:
            raise ValueError(f"offset must be a fraction of a window in [0, 1), got {offset}")
        if not 0 < shortest <= 1:
            raise ValueError(f"shortest must be a fraction of a window in (0, 1], got {shortest}")
        pieces = [(ks, x, self.row_meta(ks[0])) for ks, x in self.pieces()]
        if not keep_short and any(_too_short(x, length_of(meta), shortest) for _, x, meta in pieces):
            return None
        windows, labels, runs, lengths = [], [], [], set()
        for ks, x, meta in pieces:
            length = length_of(meta)
            if _too_short(x, length, shortest):
                cuts = [(self.window(k), self.row_meta(k)) for k in ks]  # as stored
            elif len({float(self.meta["shaft_hz"][k]) for k in ks}) > 1:  # a drifting shaft's windows
                cuts = self._cut_tracked(ks, x, offset, length, revolutions)
            elif x.shape[1] < length:
                cuts = [(x, meta)]  # the whole signal, at every phase
            else:
                cuts = [(x[:, s0:s0 + length], meta)
                        for s0 in range(int(offset * length), x.shape[1] - length + 1, length)]
            for w, m in cuts:
                windows.append((w, m))
                labels.append(self.stored_labels[ks[0]])
                runs.append(self.meta["run_id"][ks[0]])
                lengths.add(w.shape[1])
        span = sorted(lengths)
        return (windows, np.array(labels, dtype=object), np.array(runs, dtype=object),
                None if not span else span[0] if len(span) == 1 else [span[0], span[-1]])

    def _cut_tracked(self, ks: list, x: np.ndarray, offset: float, length: int,
                     revolutions: float | None) -> list:
        """``recut``'s windows of the signal ``x`` behind the windows ``ks`` (``pieces``), whose speeds
        differ: the shaft rate interpolated between the windows' middles and integrated into
        revolutions; windows of ``revolutions`` of it (else of ``length`` samples; a signal shorter
        than that is one window), no overlap, the first ``offset`` of one in, each window's meta that
        of the stored window nearest its middle, carrying the window's own mean speed."""
        n, last = x.shape[1], self.window(ks[-1]).shape[1]
        hop = (n - last) / (len(ks) - 1) if len(ks) > 1 else 0.0
        mids = np.arange(len(ks)) * hop + last / 2
        rates = np.array([float(self.meta["shaft_hz"][k]) for k in ks])
        fs = float(self.meta["fs_hz"][ks[0]])
        turned = np.concatenate([[0.0], np.cumsum(np.interp(np.arange(n) + 0.5, mids, rates) / fs)])  # at sample edges
        if revolutions is not None:
            starts = np.arange(offset * revolutions, turned[-1] - revolutions + 1e-9, revolutions)
            spans = [tuple(int(v) for v in np.searchsorted(turned, [r, r + revolutions])) for r in starts]
        elif n < length:
            spans = [(0, n)]
        else:
            spans = [(s0, s0 + length) for s0 in range(int(offset * length), n - length + 1, length)]
        cuts = []
        for s0, s1 in spans:
            s1 = min(s1, n)
            meta = self.row_meta(ks[int(np.argmin(np.abs(mids - (s0 + s1) / 2)))])
            scale = (turned[s1] - turned[s0]) * fs / (s1 - s0) / float(meta["shaft_hz"])  # its mean rate
            for col in ("rpm", "shaft_hz", "ftf_hz", "bpfo_hz", "bpfi_hz", "bsf_hz"):
                if col in meta:
                    meta[col] = float(meta[col]) * scale
            cuts.append((x[:, s0:s1], meta))
        return cuts

    def short_pieces(self, length_of, shortest: float = 1.0) -> list[str]:
        """The recordings (run ids, in corpus order, once each) with a continuous signal shorter
        than ``shortest`` of ``length_of(meta)`` samples: those ``recut`` cannot serve."""
        out = [self.meta["run_id"][ks[0]] for ks, x in self.pieces()
               if _too_short(x, length_of(self.row_meta(ks[0])), shortest)]
        return list(dict.fromkeys(out))

    def subset(self, indices) -> CorpusDataset:
        """The same dataset restricted to ``indices`` (positions in the full corpus)."""
        new = object.__new__(CorpusDataset)
        new.__dict__.update(self.__dict__)
        new.indices = np.asarray(indices, dtype=np.int64)
        new._handles, new._cache, new._pid = {}, OrderedDict(), None
        return new

    # --- reading ------------------------------------------------------------
    def _read(self, k: int) -> np.ndarray:
        fi, rg, r = (int(v) for v in self._loc[k])
        return self._row_group(fi, rg)[r]

    def _row_group(self, fi: int, rg: int) -> np.ndarray:
        if self._pid != os.getpid():  # a new DataLoader worker: own handles
            self._handles, self._cache, self._pid = {}, OrderedDict(), os.getpid()
        key = (fi, rg)
        if key in self._cache:
            self._cache.move_to_end(key)
            return self._cache[key]
        with decoding(self.files[fi]):
            pf = self._handles.get(fi)
            if pf is None:
                pf = self._handles[fi] = pq.ParquetFile(self.files[fi])
            t = pf.read_row_group(rg, columns=self.channels)
        block = _windows(t, self.channels)
        self._cache[key] = block
        if len(self._cache) > 4:
            self._cache.popitem(last=False)
        return block

    def _load_all(self):
        parts = []
        for f in self.files:
            with decoding(f):
                t = pq.read_table(f, columns=self.channels)
            parts.append(_windows(t, self.channels))
        if all(isinstance(p, np.ndarray) for p in parts):
            return np.concatenate(parts)
        return [w for p in parts for w in p]

    def __getstate__(self):
        state = dict(self.__dict__)
        state["_handles"], state["_cache"], state["_pid"] = {}, OrderedDict(), None
        return state


def _windows(t, channels):
    """The windows of table ``t``, indexable by row: a (rows, C, L) array where every window
    has L samples (fixed_size_list columns), else a list of (C, L_row) arrays (list columns:
    windows in shaft revolutions, whose length follows the speed)."""
    cols = [t.column(ch).combine_chunks() for ch in channels]
    if all(pa.types.is_fixed_size_list(c.type) for c in cols):
        return np.stack([c.values.to_numpy(zero_copy_only=False).reshape(-1, c.type.list_size)
                         for c in cols], axis=1).astype(np.float32, copy=False)
    rows = []
    flats = [c.flatten().to_numpy(zero_copy_only=False).astype(np.float32, copy=False) for c in cols]
    offsets = [_offsets(c) for c in cols]
    for r in range(len(t)):
        rows.append(np.stack([flat[o[r]:o[r + 1]] for flat, o in zip(flats, offsets)]))
    return rows


def _offsets(c) -> np.ndarray:
    """Start of each row of a list column in its flattened values (lengths summed: the
    column may be a slice, so its raw offsets need not start at 0)."""
    if pa.types.is_fixed_size_list(c.type):
        return np.arange(len(c) + 1) * c.type.list_size
    lengths = pc.list_value_length(c).to_numpy(zero_copy_only=False)
    return np.concatenate([[0], np.cumsum(lengths)])


def _concat_columns(tables) -> dict[str, np.ndarray]:
    out = {}
    for name in tables[0].column_names:
        out[name] = np.concatenate([t.column(name).to_numpy(zero_copy_only=False) for t in tables])
    return out


def _py(v):
    return v.item() if isinstance(v, np.generic) else v


def _too_short(x: np.ndarray, length: int, shortest: float) -> bool:
    """Whether signal ``x`` (channels, samples) holds less than ``shortest`` of a ``length``-sample
    window (1e-9: a length that is exactly that share is not short)."""
    return x.shape[1] < shortest * length - 1e-9
