"""Import real test-rig recordings into the corpus schema (``origin = "real"``).

A rig manifest (TOML) describes any rig without code changes: ``[defaults]`` applying
to every ``[[recording]]`` unless overridden. Readers: MATLAB v5 ``.mat`` (scipy),
delimited text with or without header, ``.npy``, Parquet, WAV (PCM or float). Recordings sharing a
``group`` with ``stitch = true`` are joined in manifest (time) order. Every recording
is read and checked before anything is written; the corpus is written into a
temporary folder and renamed into place when complete.
"""

from __future__ import annotations

import csv
import io
import os
import re
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import scipy.io
import scipy.io.wavfile
import scipy.signal
import tomllib
from rotorfault.generator.config import (
    ConfigError,
    bearing_from,
    reject_non_finite,
    resolve_rig,
)
from rotorfault.generator.limits import is_number, is_whole
from rotorfault.generator.output import replaced_folder
from rotorfault.generator.progress import progress as bar
from rotorfault.generator.rig import BearingGeometry, characteristic_columns
from rotorfault.generator.sampling import available_memory_bytes
from rotorfault.generator.schema import UNITS, canonical_label
from rotorfault.generator.sensors import G0
from rotorfault.generator.signal import frames
from rotorfault.generator.storage import (
    CONTRACT_COLUMNS,
    Store,
    corpus_manifest,
    corpus_owned,
    finish_corpus,
    refuse_inside_corpus,
    write_shard,
)

from .speed import DEFAULT_TOLERANCE, SpeedEstimate, estimate_shaft_hz, shaft_trend
from .transforms import WINDOW_RATIO

FORMATS = ("mat", "csv", "npy", "parquet", "wav")
DEFAULT_WINDOW = 4096  # samples per imported window unless told (window) or cut in revolutions
RECORDING_KEYS = ("path", "format", "variable", "column", "delimiter", "skip_rows", "fs_hz", "units", "scale",
                  "bearing", "label", "rpm", "load_n", "group", "channel", "stitch", "speed_exact", "root")
SPEED_MODES = ("estimate", "exact")
ROWS_PER_SHARD = 2048
# one recording's windows are cut in memory at once (float32): a hop of a few samples on a long
# recording (--hop 1, --hop-revolutions 0.001: 116 000 windows of one 10 s record) would take
# gigabytes before anything is written, so it is refused, naming the hop
MAX_RECORDING_WINDOW_BYTES = 2 * 2**30


@dataclass(frozen=True)
class Recording:
    """One recording file as the manifest describes it (SI, absolute path)."""

    path: Path
    rel: str
    format: str
    variable: str | None
    column: int | str | None
    delimiter: str | None
    fs_hz: float
    units: str
    bearing: BearingGeometry
    label: str
    rpm: float
    load_n: float
    group: str
    channel: str
    stitch: bool
    speed_exact: bool = False  # the manifest's rpm is the shaft's (a tachometer), not a set-point
    scale: float = 1.0  # the file's numbers times this are in ``units`` (volts of a 100 mV/g sensor: 10)
    skip_rows: int = 0  # csv: lines before the table (an instrument's preamble), not read


def read_rig_manifest(path: str | Path) -> tuple[list[Recording], dict]:
    """Parse and validate a rig manifest; returns the recordings and the raw dict."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"rig manifest not found: {path}")
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML: {exc}") from None
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: not a text (TOML) file") from None
    try:
        reject_non_finite(data)
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from None
    unknown = set(data) - {"defaults", "recording"}
    if unknown:
        raise ConfigError(f"{path}: unknown top-level key {min(unknown)} (accepted: defaults, recording)")
    defaults = data.get("defaults", {})
    recs = data.get("recording", [])
    if not isinstance(recs, list) or not recs:
        raise ConfigError(f"{path}: no [[recording]] entries")
    for k in defaults:
        if k not in RECORDING_KEYS:
            raise ConfigError(f"{path}: unknown key defaults.{k} (accepted: {', '.join(RECORDING_KEYS)})")
    out, bearings = [], {}
    for i, r in enumerate(recs):
        where = f"{path}: recording[{i}]"
        for k in r:
            if k not in RECORDING_KEYS or k == "root":
                raise ConfigError(f"{where}: unknown key {k} (accepted: {', '.join(RECORDING_KEYS[:-1])})")
        e = {**defaults, **r}
        if "path" not in e:
            raise ConfigError(f"{where}: missing key path")
        root = path.parent
        if "root" in e:  # relative to the manifest's folder
            root = Path(os.path.expandvars(str(e["root"])))
            if not root.is_absolute():
                root = path.parent / root
        file = root / e["path"]
        fmt = e.get("format") or _format_from_suffix(file, where)
        if fmt not in FORMATS:
            raise ConfigError(f"{where}: format {fmt!r} is not one of {', '.join(FORMATS)}")
        label = _check_label(e.get("label"), where)
        for key in ("fs_hz", "rpm"):
            v = e.get(key)
            if not is_number(v) or not v > 0:  # inf: refused above
                raise ConfigError(f"{where}: {key} must be a number > 0, got {v!r}")
        if e["fs_hz"] / 2 <= e["rpm"] / 60:  # no line of the machine fits, not even its 1x
            raise ConfigError(f"{where}: fs_hz = {e['fs_hz']:g} Hz cannot hold the shaft's own {e['rpm'] / 60:g} Hz "
                              f"at {e['rpm']:g} rpm (Nyquist {e['fs_hz'] / 2:g} Hz): is the rate or the speed wrong?")
        load = e.get("load_n", float("nan"))
        if not is_number(load) or load < 0:  # NaN: not known
            raise ConfigError(f"{where}: load_n must be a number >= 0 (or left out where not known), got {load!r}")
        units = e.get("units", "g")
        if units not in UNITS:
            raise ConfigError(f"{where}: units must be g or m/s2, got {units!r}")
        scale = e.get("scale", 1.0)
        if not is_number(scale) or not scale > 0:
            raise ConfigError(f"{where}: scale must be a number > 0 (the file's numbers times it are in {units}), "
                              f"got {scale!r}")
        skip = e.get("skip_rows", 0)
        if not (is_whole(skip) and skip >= 0):
            raise ConfigError(f"{where}: skip_rows must be a whole number >= 0 (lines before a csv file's table), "
                              f"got {skip!r}")
        if skip and fmt != "csv":
            raise ConfigError(f"{where}: skip_rows is for csv files (lines before the table); this one is {fmt}")
        bkey = repr(e.get("bearing"))
        if bkey not in bearings:
            bearings[bkey] = _bearing(e.get("bearing"), where)
        out.append(Recording(
            path=file, rel=str(e["path"]), format=fmt, variable=e.get("variable"), column=e.get("column"),
            delimiter=e.get("delimiter"), fs_hz=float(e["fs_hz"]), units=units, bearing=bearings[bkey],
            label=label, rpm=float(e["rpm"]), load_n=float(load), group=str(e.get("group", e["path"])),
            channel=str(e.get("channel", "acc")), stitch=_flag(e.get("stitch", False), f"{where}: stitch"),
            speed_exact=_flag(e.get("speed_exact", False), f"{where}: speed_exact"), scale=float(scale),
            skip_rows=int(skip)))
    seen: dict = {}
    for i, r in enumerate(out):  # one signal imported twice would be counted twice, and could sit on
        key = (r.path.resolve(), r.variable, r.column)  # both sides of calibrate's or a split's halves
        if key in seen:
            raise ConfigError(f"{path}: recording[{i}] reads the same signal as recording[{seen[key]}] "
                              f"({r.rel}{f', variable {r.variable}' if r.variable else ''}"
                              f"{f', column {r.column}' if r.column is not None else ''}): list each once")
        seen[key] = i
    if len({r.channel for r in out}) > 1:
        raise ConfigError(f"{path}: all recordings must use one channel name, got "
                          f"{sorted({r.channel for r in out})}")
    return out, data


def read_signal(rec: Recording) -> np.ndarray:
    """The recording's samples as float64 in its ``units`` (the file's numbers times ``scale``),
    checked (numeric, finite, not constant)."""
    if not rec.path.is_file():
        raise ValueError(f"{rec.path}: file not found")
    try:
        x = {"mat": _read_mat, "csv": _read_csv, "npy": _read_npy, "parquet": _read_parquet,
             "wav": _read_wav}[rec.format](rec)
    except ValueError:
        raise
    except Exception as exc:  # noqa: BLE001 - whatever a reader raises (scipy.io, csv, numpy), name the file
        raise ValueError(f"{rec.path}: cannot read as {rec.format}: {exc}") from None
    x = np.asarray(x)
    if x.dtype.kind not in "fiu":
        raise ValueError(f"{rec.path}: data is not numeric ({x.dtype})")
    x = x.astype(np.float64).ravel()
    if x.size == 0:
        raise ValueError(f"{rec.path}: no samples")
    if not np.all(np.isfinite(x)):
        raise ValueError(f"{rec.path}: {int(np.sum(~np.isfinite(x)))} NaN or infinite samples")
    if np.ptp(x) == 0:
        raise ValueError(f"{rec.path}: constant signal")
    d = np.diff(x[:4096])  # a time column rises everywhere; vibration is never monotonic over 16 samples
    if x.size >= 16 and (np.all(d > 0) or np.all(d < 0)):
        raise ValueError(f"{rec.path}: the data only {'rises' if d[0] > 0 else 'falls'}, like a time or index "
                         "column, not a vibration signal; check column / variable")
    return x * rec.scale if rec.scale != 1.0 else x


def resample(x: np.ndarray, fs_in: float, fs_out: float) -> tuple[np.ndarray, float]:
    """Polyphase, anti-aliased resampling; returns (signal, exact output rate)."""
    if fs_in == fs_out:
        return x, fs_in
    ratio = Fraction(str(fs_out)) / Fraction(str(fs_in))
    if ratio.denominator > 20000 or ratio.numerator > 20000:
        ratio = ratio.limit_denominator(2000)
    # the output and its float64 working copy: refused before they are made (--fs 1e9 on a 48 kHz
    # recording had asked for 24 GiB and been killed by the kernel's OOM killer)
    need = 2 * 8 * len(x) * ratio.numerator / ratio.denominator
    have = available_memory_bytes()
    if need > have:
        raise ValueError(f"resampling {len(x)} samples from {fs_in:g} Hz to {fs_out:g} Hz needs about "
                         f"{need / 2**30:.1f} GiB; this machine has {have / 2**30:.1f} GiB available: "
                         "is the rate right? (import at the recordings' own rate by leaving --fs out)")
    y = scipy.signal.resample_poly(x, ratio.numerator, ratio.denominator, window=("kaiser", 8.0))
    return y, fs_in * ratio.numerator / ratio.denominator


def import_rig(manifest: str | Path, out_dir: str | Path, fs: float | None = None, window: int | None = None,
               hop: int | None = None, units: str = "m/s2", overwrite: bool = False, speed: str = "estimate",
               speed_tolerance: float = DEFAULT_TOLERANCE, window_revolutions: float | None = None,
               hop_revolutions: float | None = None, progress: bool = False,
               only_labels: tuple[str, ...] | None = None) -> dict:
    """Write the recordings of ``manifest`` as a corpus in ``out_dir``; returns its manifest.

    ``speed = "estimate"`` (default) finds each recording's shaft speed from its vibration,
    within ``speed_tolerance`` of the manifest's rpm (``datasets.speed``): the rows carry it as
    ``rpm``/``shaft_hz`` (and the fault frequencies from it), the manifest's value as
    ``rpm_nominal``; an unsure estimate keeps the nominal value and is listed in the returned
    manifest's ``speed`` entry. ``"exact"``, or ``speed_exact = true`` on a recording, keeps the
    manifest's rpm as it is. ``window`` defaults to DEFAULT_WINDOW samples. ``window_revolutions``
    (instead of ``window``/``hop``, which it excludes): windows of that
    many shaft revolutions at each recording's speed (hop ``hop_revolutions``, default the same),
    so that a slow recording gets longer windows in time rather than coarser orders. ``only_labels``:
    import only the recordings of these labels (a calibration reads the healthy ones)."""
    if speed not in SPEED_MODES:
        raise ValueError(f"speed must be one of {', '.join(SPEED_MODES)}, got {speed!r}")
    if units not in UNITS:
        raise ValueError(f"units (--units) must be g or m/s2, got {units!r}")
    if not 0 < speed_tolerance < 0.5:
        raise ValueError(f"speed_tolerance must be in (0, 0.5), got {speed_tolerance}")
    if window_revolutions is not None and (window is not None or hop is not None):
        raise ValueError("window/hop (--window, --hop) and window_revolutions (--window-revolutions) exclude each other")
    recs, raw = read_rig_manifest(manifest)
    if only_labels is not None:
        recs = [r for r in recs if r.label in only_labels]
        if not recs:
            raise ValueError(f"{manifest}: no recording is labelled {' or '.join(only_labels)}")
    window = DEFAULT_WINDOW if window is None else window
    hop = hop or window
    if window < 16 or hop < 1:
        raise ValueError(f"window (--window) must be >= 16 samples and hop (--hop) >= 1, got {window}, {hop}")
    if window_revolutions is not None:
        hop_revolutions = hop_revolutions or window_revolutions
        if not (1 <= window_revolutions <= 10000 and 0 < hop_revolutions < float("inf")):
            raise ValueError(f"window_revolutions (--window-revolutions) must be in 1 - 10000 and hop_revolutions > 0, got "
                             f"{window_revolutions}, {hop_revolutions}")
    elif hop_revolutions is not None:
        raise ValueError("hop_revolutions (--hop-revolutions) needs window_revolutions (--window-revolutions)")
    if fs is not None and not 0 < fs < float("inf"):
        raise ValueError(f"fs must be a finite rate > 0 Hz, got {fs}")
    groups = _groups(recs)
    # the output is checked (and locked) first; the old corpus (ours) is replaced only when this
    # one is complete
    refuse_inside_corpus(out_dir)
    with replaced_folder(out_dir, corpus_owned, "corpus", overwrite) as tmp:
        store = Store(tmp)
        # pass 1: every recording read and checked, its speed found and its windows counted
        plans = _window_counts(groups, fs, window, hop, speed, speed_tolerance, window_revolutions,
                               hop_revolutions, progress)
        ragged = window_revolutions is not None
        shards, buf, labels = [], [], {}
        sources = {}
        for gname, members, n, est, source, length, step, trend in bar(plans, len(plans), "write", "recording",
                                                                        progress):
            x, rate, _ = _load_group(members, fs)
            sources[gname if len(members) > 1 else members[0].rel] = source  # per recording (run_id)
            if members[0].units == "g" and units == "m/s2":
                x = x * G0
            elif members[0].units == "m/s2" and units == "g":
                x = x / G0
            buf.append((gname, members, frames(x, n, length, step).astype(np.float32), rate, est, source, step,
                        trend))
            labels[members[0].label] = labels.get(members[0].label, 0) + n
            if sum(len(b[2]) for b in buf) >= ROWS_PER_SHARD:
                shards.append(_write(store, len(shards), buf, units, ragged))
                buf = []
        if buf:
            shards.append(_write(store, len(shards), buf, units, ragged))
        extra = {} if not ragged else {
            "window_revolutions": float(window_revolutions), "hop_revolutions": float(hop_revolutions),
            "window_length_range": [min(p[5] for p in plans), max(p[5] for p in plans)]}
        man = corpus_manifest("real", {"manifest": str(Path(manifest).resolve()), **raw},
                              sum(s["rows"] for s in shards), len(plans), None if ragged else window,
                              None if ragged else hop, _rate_of(plans, fs),
                              [recs[0].channel], units, labels, shards, **extra,
                              speed={"mode": speed, "tolerance": speed_tolerance,
                                     "estimated": sum(v == "estimated" for v in sources.values()),
                                     "exact": sum(v == "exact" for v in sources.values()),
                                     "unsure": [g for g, v in sources.items() if v.startswith("nominal")],
                                     # per recording (run_id, as unsure): its ramp, start to end
                                     "tracked": {p[1][0].rel: round(float(p[7].change), 4) for p in plans
                                                 if p[7] is not None}})
        finish_corpus(store, man)
    return man


# --- helpers ----------------------------------------------------------------------------
def _window_counts(groups, fs, window, hop, speed, tolerance, revolutions, hop_revolutions, progress=False) -> list:
    """``(group, members, windows, speed estimate, speed source, window length, hop, trend)`` per
    group, after reading every recording and finding its speed (``trend``: its drift, a
    ``SpeedTrend``, where the shaft's speed ramps over the recording; else None): a recording shorter than one
    window stops the import before anything is written, except that with windows in revolutions
    one down to 1 / WINDOW_RATIO of a window is one window of all of it (as ``evaluate`` cuts)."""
    plans = []
    for gname, members in bar(groups, len(groups), "read", "recording", progress):
        x, rate, segment = _load_group(members, fs)
        nominal = members[0].rpm / 60.0
        trend = None
        if speed == "exact" or members[0].speed_exact:
            est, source = SpeedEstimate(nominal, nominal, float("nan"), False), "exact"
        else:  # stitched snapshots: their spectra averaged, since the joins would smear the lines
            cage = members[0].bearing.characteristic_orders()["ftf"]
            est = estimate_shaft_hz(x, rate, nominal, tolerance, segment=segment, cage_order=cage)
            # a drifting shaft (its parts' speeds on one ramp); not for a stitched group (snapshots,
            # or files joined end to end), whose joins are no continuous angle
            trend = None if len(members) > 1 else shaft_trend(x, rate, nominal, est, tolerance, cage)
            if trend is not None:
                est = SpeedEstimate(trend.mean_hz, nominal, est.confidence, False)
            source = "nominal (estimate unsure)" if est.unsure else "estimated"
        length, step = window, hop
        if revolutions is not None:  # the window follows this recording's (estimated) speed
            length = round(revolutions * rate / est.shaft_hz)
            step = max(1, round(hop_revolutions * rate / est.shaft_hz))
        n = 0 if len(x) < length else 1 + (len(x) - length) // step
        if n == 0 and revolutions is not None and len(x) >= length / WINDOW_RATIO - 1e-9:
            n, length = 1, len(x)  # a slow machine's short record: one window, all of it (lines a little broader)
        if n == 0:
            what = f"{revolutions:g} revolutions = {length} samples" if revolutions is not None else str(length)
            raise ValueError(f"{members[0].path}: {len(x)} samples at {rate:g} Hz is shorter than the "
                             f"window ({what})" + (" even after stitching its group" if len(members) > 1 else ""))
        if n * length * 4 > MAX_RECORDING_WINDOW_BYTES:
            flag = (f"--hop-revolutions {hop_revolutions:g} ({step} sample{'' if step == 1 else 's'})"
                    if revolutions is not None
                    else f"--hop {step}")
            raise ValueError(f"{members[0].path}: {n} windows of {length} samples with {flag} are "
                             f"{n * length * 4 / 2**30:.1f} GiB of float32, more than the "
                             f"{MAX_RECORDING_WINDOW_BYTES / 2**30:.0f} GiB one recording's windows may take: "
                             "give a larger hop (windows that share all but a few samples add no information)")
        plans.append((gname, members, n, est, source, length, step, trend))
    return plans


def _rate_of(plans, fs):
    rates = {_load_rate(p[1][0], fs) for p in plans}
    return rates.pop() if len(rates) == 1 else sorted(rates)


def _load_rate(rec, fs):
    return rec.fs_hz if fs is None else float(fs)


def _groups(recs):
    order, members = [], {}
    for r in recs:
        key = r.group if r.stitch else f"{r.group}\x00{r.rel}"
        if key not in members:
            order.append(key)
            members[key] = []
        members[key].append(r)
    out = []
    for key in order:
        ms = members[key]
        for field in ("label", "fs_hz", "rpm", "units", "channel"):
            if len({getattr(m, field) for m in ms}) > 1:
                raise ConfigError(f"group {ms[0].group!r}: stitched recordings differ in {field}")
        out.append((ms[0].group, ms))
    return out


def _load_group(members, fs):
    """A group's samples joined, its rate (Hz), and the snapshot length (samples) where the group
    is several recordings of one length (``None`` otherwise)."""
    parts = [read_signal(m) for m in members]
    x = np.concatenate(parts)
    rate = members[0].fs_hz
    if fs is not None:
        try:
            x, rate = resample(x, members[0].fs_hz, float(fs))
        except ValueError as exc:
            raise ValueError(f"{members[0].path}: {exc}") from None
    same = len(parts) > 1 and len({len(p) for p in parts}) == 1
    return x, rate, (round(len(parts[0]) * rate / members[0].fs_hz) if same else None)


def _write(store: Store, index: int, buf, units, ragged: bool = False) -> dict:
    """Shard ``index`` of imported windows (``ragged``: windows in revolutions, of varying
    length) through the one corpus writer (``storage.write_shard``); returns its entry."""
    scalars = {k: [] for k in (*CONTRACT_COLUMNS, "source_file", "group", "rpm_nominal", "speed_source",
                               "speed_confidence", "speed_change", *(("hop_samples",) if ragged else ()))}
    sigs = []
    for gname, members, w, rate, est, source, step, trend in buf:
        n, length = len(w), w.shape[1]
        r0 = members[0]
        # per window its shaft speed: the recording's, or where it drifts the ramp's at the window's middle
        rpms = np.full(n, est.shaft_hz * 60.0) if trend is None else (
            60.0 * trend.rate_at((np.arange(n) * step + length / 2) / rate))
        files = r0.rel if len(members) == 1 else f"{r0.rel} .. {members[-1].rel} ({len(members)} files)"
        run_id = gname if len(members) > 1 else r0.rel  # one recording (or stitched group) = one run
        row = {"run_id": run_id, "label": r0.label, "origin": "real", "fs_hz": float(rate),
               "load_n": r0.load_n, "snr_db": float("nan"), "seed": 0, "units": units,
               "source_file": files, "group": gname, "rpm_nominal": r0.rpm, "speed_source": source,
               "speed_confidence": est.confidence, "speed_change": 0.0 if trend is None else trend.change,
               "hop_samples": step}
        per_window = {"rpm": rpms, **characteristic_columns(r0.bearing, rpms)}  # one array per column
        for k, col in scalars.items():
            if k == "window_index":
                col.extend(range(n))
            elif k in per_window:
                col.extend(per_window[k].tolist())
            else:
                col.extend([row[k]] * n)
        sigs.append(w)
    channel = buf[0][1][0].channel
    signals = [x for w in sigs for x in w] if ragged else np.concatenate(sigs)
    return write_shard(store, index, scalars, {channel: signals}, ragged, len(buf))


def _flag(v, where) -> bool:
    if not isinstance(v, bool):
        raise ConfigError(f"{where} must be true or false, got {v!r}")
    return v


def _format_from_suffix(path: Path, where: str) -> str:
    suffix = path.suffix.lower().lstrip(".")
    if suffix in ("mat", "npy", "parquet", "wav"):
        return suffix
    if suffix in ("csv", "txt", "tsv"):
        return "csv"
    raise ConfigError(f"{where}: cannot tell the format of {path.name}; set format = mat|csv|npy|parquet|wav")


def _check_label(label, where) -> str:
    if not isinstance(label, str):
        raise ConfigError(f"{where}: missing or non-string label")
    try:
        return canonical_label(label, allow_unknown=True)
    except ValueError as exc:
        raise ConfigError(f"{where}: {exc}") from None


def _bearing(value, where) -> BearingGeometry:
    if value is None:
        raise ConfigError(f"{where}: missing key bearing (a rig preset name or an inline table)")
    try:
        if isinstance(value, str):
            table = resolve_rig(value)["bearing"]
        elif isinstance(value, dict):
            table = dict(value)
        else:
            raise ConfigError(f"bearing must be a preset name or a table, got {value!r}")
        return bearing_from(table, "bearing")
    except ConfigError as exc:
        raise ConfigError(f"{where}: {exc}") from None


def _read_mat(rec: Recording):
    try:
        data = scipy.io.loadmat(rec.path, squeeze_me=True, struct_as_record=False)
    except NotImplementedError:  # scipy reads MATLAB v4-v7.2; v7.3 files are HDF5
        raise ValueError(f"{rec.path}: a MATLAB v7.3 (HDF5) file, which scipy cannot read: save it with "
                         "save(..., '-v7') or export the signal to .npy or .csv") from None
    names = [k for k in data if not k.startswith("__")]
    if rec.variable:
        v = _mat_path(data, names, rec)
        return _one_channel(v, rec, f"variable {rec.variable}")
    vectors = [k for k in names if isinstance(data[k], np.ndarray) and data[k].dtype.kind in "fiu"
               and data[k].size > 16 and min(np.atleast_2d(data[k]).shape) == 1]
    if len(vectors) != 1:
        raise ValueError(f"{rec.path}: variable is ambiguous or missing ({len(vectors)} numeric vectors: "
                         f"{', '.join(vectors) or 'none'}); set variable = ...")
    return data[vectors[0]]


def _mat_path(data: dict, names: list, rec: Recording):
    """The value at ``rec.variable``: a variable, then struct fields, dotted; ``name(i)`` picks the
    i-th element (1-based, as MATLAB writes it) of a struct array, e.g. ``X.Y(7).Data``."""
    v, where = data, ""
    for i, part in enumerate(rec.variable.split(".")):
        m = re.fullmatch(r"([A-Za-z_]\w*)(?:\((\d+)\))?", part)
        if m is None:
            raise ValueError(f"{rec.path}: variable {rec.variable!r}: cannot read {part!r} (write names, dotted, "
                             "and name(i) for the i-th element of a struct array, 1-based)")
        name, index = m.group(1), m.group(2)
        if i == 0:
            if name not in data:
                raise ValueError(f"{rec.path}: no variable {name!r} (has {', '.join(names)})")
            v = data[name]
        else:
            if not hasattr(v, name):
                fields = getattr(v, "_fieldnames", None)
                raise ValueError(f"{rec.path}: {where} has no field {name!r}"
                                 + (f" (has {', '.join(fields)})" if fields else ""))
            v = getattr(v, name)
        where = f"{where}.{name}" if where else name
        if index is not None:
            arr = np.atleast_1d(v if isinstance(v, np.ndarray) else np.asarray(v, dtype=object))
            k = int(index)
            if arr.ndim != 1 or not 1 <= k <= len(arr):
                raise ValueError(f"{rec.path}: {where}({k}): {where} has {arr.size} element(s) "
                                 f"(indices are 1-based, as in MATLAB)")
            v = arr[k - 1]
            where = f"{where}({k})"
    return v


def _one_channel(x: np.ndarray, rec: Recording, what: str) -> np.ndarray:
    """One channel of ``x``: a vector as it is; of a matrix (samples along the longer side), the
    ``column`` the manifest names (0-based), which it must name when there are several. Raveling a
    matrix would interleave its channels into one signal, silently."""
    x = np.asarray(x)
    if x.dtype.kind not in "fiu":
        return x  # read_signal names the type
    if x.ndim <= 1 or min(x.shape) == 1 and x.ndim == 2:
        return x.ravel()
    if x.ndim > 2:
        raise ValueError(f"{rec.path}: {what} has {x.ndim} dimensions {x.shape}; a recording is a vector "
                         "or a samples x channels matrix")
    channels = min(x.shape)
    if rec.column is None:
        raise ValueError(f"{rec.path}: {what} is a {x.shape[0]} x {x.shape[1]} matrix ({channels} channels); "
                         f"set column = 0..{channels - 1} to pick one")
    if not is_whole(rec.column) or not 0 <= rec.column < channels:
        raise ValueError(f"{rec.path}: column must be an integer in 0..{channels - 1} for {what} "
                         f"({x.shape[0]} x {x.shape[1]}), got {rec.column!r}")
    return x[:, rec.column] if x.shape[0] >= x.shape[1] else x[rec.column]


def _read_csv(rec: Recording):
    text = rec.path.read_text()
    if rec.skip_rows:
        lines = text.splitlines(keepends=True)
        if len(lines) <= rec.skip_rows:
            raise ValueError(f"{rec.path}: skip_rows = {rec.skip_rows} skips all of its {len(lines)} lines")
        text = "".join(lines[rec.skip_rows:])
    delim = rec.delimiter
    if delim is None:
        sample = text[:4096]
        try:
            delim = csv.Sniffer().sniff(sample, delimiters=",;\t ").delimiter
        except csv.Error:
            delim = ","
    if delim == " ":  # space-aligned columns: runs of spaces are one separator
        rows = [line.split() for line in text.splitlines()]
    else:
        rows = list(csv.reader(io.StringIO(text), delimiter=delim))
    rows = [r for r in rows if any(c.strip() for c in r)]
    header = None
    if rows and not _numeric_row(rows[0]):
        header, rows = rows[0], rows[1:]
    if rows and not _numeric_row(rows[0]):  # words on a second line: a preamble before the table
        raise ValueError(_preamble_message(rec, text, delim))
    width = len([c for c in rows[0] if c.strip()]) if rows else 0
    if rec.column is None and width > 1:
        raise ValueError(f"{rec.path}: {width} columns" + (f" ({', '.join(h.strip() for h in header)})" if header else "")
                         + f"; set column = 0..{width - 1}" + (" or a header name" if header else "") + " to pick one")
    col = rec.column if rec.column is not None else 0
    if isinstance(col, str):
        if header is None or col not in [h.strip() for h in header]:
            raise ValueError(f"{rec.path}: no column named {col!r}"
                             + (f" (header: {', '.join(header)})" if header else " (file has no header)"))
        col = [h.strip() for h in header].index(col)
    try:
        return np.array([float(r[col]) for r in rows])
    except IndexError:
        raise ValueError(f"{rec.path}: column {col} does not exist (rows have {len(rows[0])} columns)") from None
    except ValueError as exc:
        hint = "" if rec.skip_rows else " (lines before the table: set skip_rows to their number)"
        raise ValueError(f"{rec.path}: non-numeric data in column {col}: {exc}{hint}") from None


def _preamble_message(rec: Recording, text: str, delim: str) -> str:
    """What to set where a csv file's table starts after lines of words: the lines before its first row
    of numbers, counted as skip_rows counts them (every line, blank ones too)."""
    lines = text.splitlines()
    first = next((i for i, line in enumerate(lines) if line.strip() and _numeric_row(
        line.split() if delim == " " else line.split(delim))), None)
    if first is None:
        return f"{rec.path}: no row of numbers found (is this a table of samples?)"
    lead = rec.skip_rows + first
    return (f"{rec.path}: {lead} lines before its first row of numbers (line {lead + 1}), "
            f"starting {lines[0].strip()[:40]!r}: set skip_rows = {lead - 1} if the last of them names the "
            f"columns, else {lead}")


def _numeric_row(row) -> bool:
    try:
        [float(c) for c in row if c.strip()]
        return True
    except ValueError:
        return False


def _read_npy(rec: Recording):
    return _one_channel(np.load(rec.path, allow_pickle=False), rec, "the array")


def _read_wav(rec: Recording):
    """A WAV file's samples (PCM counts, or floats as written; ``scale`` turns them into ``units``), one
    channel of several by ``column``. Its header carries the rate, which must be the manifest's: a
    recorder's file re-rated by hand would put every line at the wrong frequency."""
    rate, x = scipy.io.wavfile.read(rec.path)
    if abs(rate - rec.fs_hz) > 0.5:  # a WAV header holds a whole number of Hz
        raise ValueError(f"{rec.path}: the WAV header's rate is {rate} Hz, the manifest's fs_hz {rec.fs_hz:g} Hz; "
                         "set fs_hz to the file's rate (import-rig --fs resamples)")
    if x.dtype == np.uint8:  # 8-bit PCM is unsigned, centred on 128
        x = x.astype(np.int16) - 128
    return _one_channel(x, rec, "the WAV data")


def _read_parquet(rec: Recording):
    t = pq.read_table(rec.path)
    if rec.column is None and t.num_columns > 1:
        raise ValueError(f"{rec.path}: {t.num_columns} columns ({', '.join(t.column_names)}); set column = a name "
                         f"or 0..{t.num_columns - 1} to pick one")
    col = rec.column if rec.column is not None else t.column_names[0]
    if isinstance(col, int):
        col = t.column_names[col]
    if col not in t.column_names:
        raise ValueError(f"{rec.path}: no column {col!r} (has {', '.join(t.column_names)})")
    return t.column(col).to_numpy()

