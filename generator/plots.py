"""``rotorfault plot``: per class, waveform, spectrum and envelope spectrum with the
characteristic-frequency markers (f_r, FTF, BPFO, BPFI, BSF and harmonics), as PNG."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

from .output import replaced_folder
from .signal import amplitude_spectrum, envelope_spectrum

MARKERS = (("shaft_hz", "f_r", "k"), ("ftf_hz", "FTF", "tab:gray"), ("bpfo_hz", "BPFO", "tab:red"),
           ("bpfi_hz", "BPFI", "tab:blue"), ("bsf_hz", "BSF", "tab:green"))


def plot_classes(input_path: str | Path, out_dir: str | Path, channel: str | None = None,
                 compare: str | Path | None = None, compare_channel: str | None = None) -> list[Path]:
    """One PNG per label found in ``input_path`` (a corpus dir or a record file); with ``compare``
    (another corpus, e.g. real recordings), one PNG per label both hold, the two side by side."""
    examples = _one_example_per_label(Path(input_path), channel)
    other = None
    if compare is not None:
        other = _one_example_per_label(Path(compare), compare_channel)
        shared = sorted(set(examples) & set(other))
        if not shared:
            raise ValueError(f"{input_path} ({', '.join(sorted(examples))}) and {compare} "
                             f"({', '.join(sorted(other))}) share no label to compare")
    out = Path(out_dir)
    with replaced_folder(out, _plots_owned, "plot folder") as tmp:
        names = _draw(examples, tmp, other, (Path(input_path).name, Path(compare).name if compare else ""))
        (tmp / PLOT_INDEX).write_text(json.dumps({"rotorfault_plots": names}, indent=2) + "\n")
    return [out / n for n in names]


PLOT_INDEX = ".rotorfault-plots.json"


def _plots_owned(folder: Path, names: list[str]) -> set[str] | None:
    try:
        return set(json.loads((folder / PLOT_INDEX).read_text())["rotorfault_plots"]) | {PLOT_INDEX}
    except (OSError, ValueError, KeyError, TypeError):
        return None


SEVERITY_COLUMNS = (("outer_defect_length_m", "outer defect", 1e3, "mm"), ("inner_defect_length_m", "inner defect", 1e3,
                    "mm"), ("ball_defect_length_m", "ball defect", 1e3, "mm"), ("misalignment_rad", "misalignment",
                                                                                   180 / np.pi, "deg"))
UNIT_TEXT = {"m/s2": "m/s²", "g": "g"}


def _title(label: str, row: dict) -> str:
    """What the window is: label, run, window, speed, load, rate, and the defect's size."""
    parts = [f"{label}: run {row.get('run_id', '?')}, window {row.get('window_index', 0)}",
             f"{row['rpm']:.0f} rpm", f"{row['fs_hz']:g} Hz"]
    if isinstance(row.get("load_n"), (int, float)) and np.isfinite(row["load_n"]):
        parts.insert(2, f"{row['load_n']:.0f} N")
    for col, name, scale, unit in SEVERITY_COLUMNS:
        v = row.get(col)
        if isinstance(v, (int, float)) and np.isfinite(v) and v > 0:
            parts.append(f"{name} {v * scale:.3g} {unit}")
    return ", ".join(parts)


def _draw_column(ax, label: str, x, row: dict, ch: str) -> None:
    """One window's four panels on ``ax`` (4 axes): waveform, spectrum, low orders (shaft and
    misalignment lines) and envelope spectrum with the characteristic-frequency markers."""
    fs = row["fs_hz"]
    unit = UNIT_TEXT.get(row.get("units") or "m/s2", row.get("units"))
    t = np.arange(len(x)) / fs
    ax[0].plot(t, x, lw=0.5)
    ax[0].set(xlabel="time (s)", ylabel=f"{ch} ({unit})", title=_title(label, row))
    ax[0].title.set_fontsize(9)
    f, a = amplitude_spectrum(x, fs)
    ax[1].semilogy(f, a + 1e-12, lw=0.5)
    ax[1].set(xlabel="frequency (Hz)", ylabel=f"amplitude ({unit})", xlim=(0, fs / 2),
              title=f"spectrum of one window ({len(x)} samples)")
    orders = f / row["shaft_hz"]
    low = orders <= 10
    ax[2].plot(orders[low], a[low], lw=0.8)
    for k in range(1, 6):
        ax[2].axvline(k, color="k", ls=":", lw=0.7, alpha=0.7, label="shaft harmonics 1x-5x" if k == 1 else None)
    ax[2].set(xlabel="order (multiples of the shaft frequency)", ylabel=f"amplitude ({unit})", xlim=(0, 10),
              title="low orders: unbalance (1x) and misalignment (2x) lines")
    ax[2].legend(loc="upper right", fontsize=8)
    band = (min(1000.0, 0.1 * fs), 0.45 * fs)
    fe, ae = envelope_spectrum(x, fs, band)
    top = 6 * max(row["bpfi_hz"], 2 * row["bsf_hz"])
    keep = fe <= top
    ax[3].plot(fe[keep], ae[keep], lw=0.8)
    for key, name, color in MARKERS:
        for k in (1, 2, 3):
            f0 = k * row[key]
            if f0 < top:
                ax[3].axvline(f0, color=color, ls="--", lw=0.7, alpha=0.8,
                              label=f"{name} {row[key]:.1f} Hz and harmonics" if k == 1 else None)
    ax[3].set(xlabel="frequency (Hz)", ylabel=f"envelope amplitude ({unit})",
              title=f"envelope spectrum (band {band[0]:g} Hz - {band[1]:g} Hz)", xlim=(0, top))
    ax[3].legend(loc="upper right", fontsize=8)


def _draw(examples, out: Path, compare=None, names_of=("", "")) -> list[str]:
    """One PNG per label in ``out`` (with ``compare``: per label both corpora have, side by side);
    returns the file names."""
    from matplotlib.figure import Figure  # no pyplot: the caller's backend is left alone

    names = []
    for label, (x, row, ch) in examples.items():
        if compare is not None and label not in compare:
            continue
        cols = 1 if compare is None else 2
        fig = Figure(figsize=(10 * cols, 12))
        ax = fig.subplots(4, cols, squeeze=False)
        _draw_column(ax[:, 0], label, x, row, ch)
        if compare is not None:
            _draw_column(ax[:, 1], label, *compare[label])
            fig.suptitle(f"{label}: {names_of[0]} (left) and {names_of[1]} (right)", fontsize=11)
        fig.tight_layout()
        name = f"{label.replace('+', '_')}{'_compare' if compare is not None else ''}.png"
        fig.savefig(out / name, dpi=110)
        names.append(name)
    return names


def _one_example_per_label(path: Path, channel):
    channels = None
    if path.is_dir():
        files = sorted(path.glob("part-*.parquet"))
        if not files:
            raise ValueError(f"{path}: no part-*.parquet shards")
        try:
            from .storage import manifest_path

            channels = json.loads(manifest_path(path).read_text())["channels"]
        except (OSError, ValueError, KeyError):
            channels = None
    elif path.suffix == ".parquet" and path.is_file():
        files = [path]
    else:
        raise ValueError(f"plot input must be a corpus directory or a .parquet file, got {path}")
    found = {}
    for f in files:
        table = pq.read_table(f)
        signal_cols = channels or [n for n in table.column_names if n.startswith("b") and "_housing_" in n]
        if not signal_cols:
            raise ValueError(f"{f}: no signal channel (a corpus's manifest lists them; a record has b*_housing_*)")
        ch = channel or signal_cols[0]
        if ch not in table.column_names:
            raise ValueError(f"{f}: no channel {ch!r} (has {', '.join(signal_cols)})")
        labels = table.column("label").to_pylist()
        wanted = ("fs_hz", "rpm", "shaft_hz", "ftf_hz", "bpfo_hz", "bpfi_hz", "bsf_hz", "run_id", "window_index",
                  "load_n", "units", *(c for c, *_ in SEVERITY_COLUMNS))
        for i, lab in enumerate(labels):
            if lab not in found:
                row = {k: table.column(k)[i].as_py() for k in wanted if k in table.column_names}
                found[lab] = (np.asarray(table.column(ch)[i].as_py(), dtype=float), row, ch)
    return found
