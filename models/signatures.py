"""What each labelled recording shows: an envelope-analysis reading, per recording.

Before blaming a diagnoser (or the simulator) for a miss, check that the recording
carries the signature of its label at all. This reads each recording the way an
analyst reads an envelope spectrum (Randall & Antoni 2011; the CWRU benchmark of Smith
& Randall 2015): the pre-whitened, band-passed signal's envelope spectrum, averaged
over 1 s segments of the recording (its windows joined back), and the prominence of
the lines at each fault's
characteristic frequency and its first harmonics (BPFO: outer race, BPFI: inner race,
BSF: ball; a ball spot strikes both races, so its lines sit at multiples of BSF).

The verdict is the fault with the most prominent line series, or ``normal`` when no
line reaches ``threshold`` times its neighbourhood. Training-free and label-blind (the
labels are compared afterwards), so it is also a classical baseline beside the CNN.
Where it disagrees with the label, the signature a model reads is not in the data.
A compound label (``inner+outer``) is read as its most prominent part, so it always
differs; a label of unknown kind (``fault``) needs ``labels="binary"`` to be compared.
"""

from __future__ import annotations

import math
from collections import defaultdict
from pathlib import Path

import numpy as np
from rotorfault.datasets.corpus import CorpusDataset
from rotorfault.datasets.labels import get_mapping
from rotorfault.datasets.transforms import WINDOW_RATIO, prewhiten
from rotorfault.generator.limits import is_number
from rotorfault.generator.progress import progress as bar
from rotorfault.generator.signal import envelope_spectrum, peak_prominence

from .metrics import confusion_matrix, summary

# fault class -> characteristic-frequency column of the corpus (Hz per window)
FAULT_LINES = {"outer": "bpfo_hz", "inner": "bpfi_hz", "ball": "bsf_hz"}
HARMONICS = (1, 2, 3)
BAND_HZ = (500.0, 10000.0)  # demodulation band, clipped to 0.45 fs (as the order-envelope input)
SMOOTH_HZ = 500.0  # pre-whitening against the 500 Hz-smoothed magnitude (as the order-envelope input)
SEGMENT_S = 1.0  # spectrum segments of 1 s: 1 Hz lines
SLIP = 0.02  # real lines sit up to ~2 % off the kinematic frequency (rolling-element slip)


def recording_spectra(ds: CorpusDataset, segment_s: float = SEGMENT_S, progress: bool = False) -> dict:
    """Per recording (``run_id``): the mean linear envelope spectrum of its segments.

    The windows are joined back into their continuous signals (``CorpusDataset.pieces``)
    and cut into segments of ``segment_s`` seconds, so that the resolution (1 / segment_s
    Hz) separates fault lines from shaft harmonics even where a window is short (4096
    samples at 48 kHz: 11.7 Hz bins); a piece shorter than that (a snapshot) is one
    segment. Returns ``{run_id: (f Hz, amplitude, meta, windows)}``.
    """
    length = int(ds.manifest.get("window_length") or 0)  # none where windows are in revolutions
    by_run: dict = defaultdict(list)
    for ks, x in ds.pieces():
        by_run[ds.meta["run_id"][ks[0]]].append((ks, x[0].astype(np.float64)))
    out = {}
    for run, pieces in bar(by_run.items(), len(by_run), "read", "recording", progress):
        meta = ds.row_meta(pieces[0][0][0])
        fs = float(meta["fs_hz"])
        # one segment length per recording (same bins): segment_s, or its longest piece
        n_seg = min(max(length, round(segment_s * fs)), max(len(x) for _, x in pieces))
        total, n = None, 0
        for _, x in pieces:
            for s0 in range(0, len(x) - n_seg + 1, n_seg):
                f, a = _segment_spectrum(x[s0:s0 + n_seg], fs)
                total = a if total is None else total + a
                n += 1
        out[run] = (f, total / n, meta, sum(len(ks) for ks, _ in pieces))
    return out


def _segment_spectrum(x: np.ndarray, fs: float) -> tuple[np.ndarray, np.ndarray]:
    """One segment's envelope spectrum (Hz, linear amplitude), pre-whitened and band-passed as the
    order-envelope input is."""
    return envelope_spectrum(prewhiten(x, fs, SMOOTH_HZ), fs, (min(BAND_HZ[0], 0.05 * fs), BAND_HZ[1]))


def _verdict(scores: dict[str, float], threshold: float) -> str:
    """The fault with the most prominent line series, or normal when none reaches ``threshold``."""
    fault = max(scores, key=scores.get)
    return fault if scores[fault] >= threshold else "normal"


def _open(data: str | Path, threshold: float, channel: str | None) -> tuple[CorpusDataset, str]:
    """``data`` in memory on ``channel`` (default: its first), after checking the threshold and
    the speed and bearing columns a reading needs."""
    if not is_number(threshold) or not threshold > 1:  # NaN too
        raise ValueError(f"threshold must be > 1 (a line over its neighbourhood), got {threshold!r}")
    probe = CorpusDataset(data, verify=False)
    ch = channel or probe.channels[0]
    ds = CorpusDataset(data, channels=[ch], in_memory=True)
    for col in ("run_id", "shaft_hz", *FAULT_LINES.values()):
        if col not in ds.meta:
            raise ValueError(f"{data}: no {col!r} column; the audit needs the speed and bearing metadata")
    return ds, ch


def line_scores(f: np.ndarray, a: np.ndarray, meta: dict) -> dict[str, float]:
    """Per fault: the largest prominence of its lines at 1-3 x its frequency.

    Real machines show shaft lines whatever the bearing's condition, so a fault harmonic that
    lies within slip of a shaft harmonic is read two ways, and the larger counts: its line
    searched away from the shaft harmonic's own bins, and the shaft harmonic's level against
    the neighbouring shaft harmonics (m-2, m-1, m+1, m+2): a fault line on top of harmonic m
    lifts it above the comb it belongs to. The second reading is for the fault's fundamental
    only: a healthy machine's comb varies by 3x and more between neighbours at high harmonic
    numbers (CWRU's healthy record: 3.5x at 16x shaft, where 3 x BPFI lies), so there it
    would read comb variation as a fault.
    """
    df = f[1] - f[0]
    shaft = float(meta["shaft_hz"])
    out = {}
    for fault, col in FAULT_LINES.items():
        base = float(meta[col])
        best = 0.0
        for h in HARMONICS:
            f0 = h * base
            tol = max(1, math.ceil(SLIP * f0 / df))
            if f0 + (tol + 16) * df >= f[-1]:
                continue
            m = round(f0 / shaft)
            if m >= 1 and abs(f0 - shaft * m) <= (tol + 1) * df:
                best = max(best, _away_from_harmonic(a, f0, shaft * m, df, tol))
                if h == 1:  # only the fundamental: a healthy comb's high harmonics vary by 3x and more
                    best = max(best, _harmonic_excess(a, shaft, m, df))
                continue
            best = max(best, peak_prominence(f, a, f0, tol_bins=tol, guard_bins=tol + 2, span_bins=tol + 17)[1])
        out[fault] = best
    return out


def _away_from_harmonic(a: np.ndarray, f0: float, fh: float, df: float, tol: int) -> float:
    """Largest line within ``tol`` bins of ``f0`` but more than one bin from the shaft harmonic
    ``fh``, over the median of its neighbourhood (shaft-harmonic bins excluded)."""
    i0, ih = round(f0 / df), round(fh / df)
    cand = [i for i in range(max(i0 - tol, 1), min(i0 + tol + 1, len(a))) if abs(i - ih) > 1]
    if not cand:
        return 0.0
    i = max(cand, key=lambda j: a[j])
    span, guard = tol + 17, tol + 2
    idx = [j for j in range(max(i - span, 1), min(i + span + 1, len(a))) if abs(j - i) > guard and abs(j - ih) > 1]
    return float(a[i] / np.median(a[idx])) if idx else 0.0


def _harmonic_excess(a: np.ndarray, shaft: float, m: int, df: float) -> float:
    """Level of shaft harmonic ``m`` over the median level of harmonics m-2, m-1, m+1, m+2."""
    def level(k):
        i = round(k * shaft / df)
        return float(a[max(i - 1, 1):i + 2].max()) if 1 <= i < len(a) - 2 else None

    ref = [v for v in (level(k) for k in (m - 2, m - 1, m + 1, m + 2) if k >= 1) if v is not None]
    here = level(m)
    if here is None or len(ref) < 2:
        return 0.0
    return here / (float(np.median(ref)) + 1e-30)


def audit(data: str | Path, labels: str = "location", threshold: float = 3.0, channel: str | None = None,
          progress: bool = False) -> dict:
    """Envelope-analysis verdict per recording of ``data``, then compared with the labels.

    Returns a report: per recording (label, verdict, line scores, windows), the verdict's
    balanced accuracy over recordings and over windows (each window counted with its
    recording's verdict), and the confusion matrix of labels vs verdicts.
    """
    ds, ch = _open(data, threshold, channel)
    spectra = recording_spectra(ds, progress=progress)  # label-blind: verdicts first
    verdicts = {}
    for run, (f, a, meta, n) in spectra.items():
        scores = line_scores(f, a, meta)
        verdicts[run] = {"verdict": _verdict(scores, threshold),
                         "scores": {k: round(v, 3) for k, v in scores.items()}, "windows": n}
    mapping = get_mapping(labels)
    for v in verdicts.values():  # e.g. outer -> fault under the binary mapping
        v["verdict"] = mapping(v["verdict"])
    label_of = {}
    for run, lab in zip(ds.meta["run_id"], ds.stored_labels):
        label_of.setdefault(run, mapping(lab))
    classes = sorted(set(label_of.values()) | {v["verdict"] for v in verdicts.values()})
    lookup = {c: i for i, c in enumerate(classes)}
    runs = list(verdicts)
    yt = [lookup[label_of[r]] for r in runs]
    yp = [lookup[verdicts[r]["verdict"]] for r in runs]
    weights = [verdicts[r]["windows"] for r in runs]
    by_rec = summary(confusion_matrix(yt, yp, len(classes)), classes)
    by_win = summary(confusion_matrix(np.repeat(yt, weights), np.repeat(yp, weights), len(classes)), classes)
    present = sorted(set(label_of.values()))
    return {"data": str(Path(data).resolve()), "channel": ch, "labels": labels, "threshold": threshold,
            "classes": classes, "recordings": len(runs),
            "recording_balanced_accuracy": _balanced(by_rec, present),
            "window_balanced_accuracy": _balanced(by_win, present),
            "recording_confusion_matrix": by_rec["confusion_matrix"],
            "per_recording": [{"recording": r, "label": label_of[r], **verdicts[r]} for r in runs]}


def window_audit(data: str | Path, labels: str = "location", threshold: float = 3.0, channel: str | None = None,
                 revolutions: float | None = None, progress: bool = False) -> dict:
    """The same reading applied to each window by itself, without averaging over the recording.

    This is the analyst's rule on exactly what a per-window diagnoser sees: where a recording's
    line shows only in the 1 s segments averaged over the whole recording (``audit``), no
    per-window reading (nor model) can be expected to see it in every window. ``revolutions``:
    re-cut each recording into windows of that many shaft revolutions, as ``evaluate`` does for a
    model trained on such windows (a recording a little shorter is one window; one shorter than
    1 / WINDOW_RATIO of that, e.g. a snapshot, keeps its stored windows).
    Returns per recording its windows' verdict counts (``predicted``), and the balanced accuracy
    over windows.
    """
    if revolutions is not None and not revolutions > 0:
        raise ValueError(f"revolutions must be > 0, got {revolutions}")
    ds, ch = _open(data, threshold, channel)
    cut, kept = None, []
    if revolutions is not None:
        # as evaluate cuts them: a recording down to 1 / WINDOW_RATIO of a window is one window,
        # one shorter still keeps its stored windows (and is named, so the headline does not claim the cut)
        def length_of(m):
            return round(revolutions * float(m["fs_hz"]) / float(m["shaft_hz"]))

        cut = ds.recut(length_of, shortest=1 / WINDOW_RATIO, keep_short=True, revolutions=revolutions)
        kept = ds.short_pieces(length_of, 1 / WINDOW_RATIO)
    if cut is None:
        windows = [(ds.window(k), ds.row_meta(k)) for k in ds.indices]
        stored, runs = ds.stored_labels[ds.indices], np.asarray(ds.meta["run_id"])[ds.indices]
    else:
        windows, stored, runs, _ = cut
    mapping = get_mapping(labels)
    counts: dict = defaultdict(lambda: defaultdict(int))
    label_of = {}
    for (x, meta), lab, run in zip(bar(windows, len(windows), "read", "window", progress), stored, runs):
        f, a = _segment_spectrum(x[0].astype(np.float64), float(meta["fs_hz"]))
        counts[run][mapping(_verdict(line_scores(f, a, meta), threshold))] += 1
        label_of.setdefault(run, mapping(lab))
    per = [{"recording": r, "label": label_of[r], "windows": sum(c.values()), "predicted": dict(sorted(c.items()))}
           for r, c in counts.items()]
    return {"data": str(Path(data).resolve()), "channel": ch, "labels": labels, "threshold": threshold,
            "revolutions": revolutions if cut is not None else None, "windows": len(windows),
            "kept_stored_windows": [str(r) for r in kept],
            "window_balanced_accuracy": window_balanced(per), "per_recording": per}


def window_balanced(per_recording: list[dict], recordings: set | None = None) -> float:
    """Balanced accuracy over windows from per-recording verdict counts (``predicted``), over
    the labels present, optionally only on ``recordings``; NaN where none is left."""
    hit: dict = defaultdict(lambda: [0, 0])
    for r in per_recording:
        if recordings is None or r["recording"] in recordings:
            hit[r["label"]][0] += r["predicted"].get(r["label"], 0)
            hit[r["label"]][1] += sum(r["predicted"].values())
    return float(np.mean([a / b for a, b in hit.values() if b])) if hit else float("nan")


def _balanced(s: dict, present: list[str]) -> float:
    """Balanced accuracy over the classes that are labels of the data (a verdict class
    no recording carries, e.g. ``ball`` on an inner/outer set, is not averaged in)."""
    return float(np.mean([s["per_class_recall"][c] for c in present]))


def markdown(report: dict) -> str:
    """The report as a headline and one Markdown table row per recording."""
    lines = [(f"{report['data']} ({report['recordings']} recordings, channel {report['channel']}, "
             f"threshold {report['threshold']:g}): verdict balanced accuracy "
             f"{report['recording_balanced_accuracy']:.3f} over recordings, "
             f"{report['window_balanced_accuracy']:.3f} over windows"), "",
             "| recording | label | verdict | " + " | ".join(f"{k} lines" for k in FAULT_LINES) + " | windows |",
             "|---|---|---|" + "---|" * len(FAULT_LINES) + "---|"]
    for r in report["per_recording"]:
        mark = "" if r["verdict"] == r["label"] else " (differs)"
        lines.append(f"| {r['recording']} | {r['label']} | {r['verdict']}{mark} | "
                     + " | ".join(f"{r['scores'][k]:.2f}" for k in FAULT_LINES) + f" | {r['windows']} |")
    return "\n".join(lines)


def window_markdown(report: dict) -> str:
    """The per-window report as a headline and one Markdown row per recording."""
    cut = f"windows of {report['revolutions']:g} revolutions" if report["revolutions"] else "the corpus's windows"
    kept = report.get("kept_stored_windows") or []
    if kept:
        cut += (f" ({len(kept)} of {len(report['per_recording'])} recordings shorter than one: their stored "
                "windows)" if len(kept) < len(report["per_recording"]) else
                " (every recording is shorter than one: their stored windows)")
    lines = [(f"{report['data']} ({report['windows']} windows, {cut}, channel {report['channel']}, threshold "
              f"{report['threshold']:g}): per-window verdict balanced accuracy {report['window_balanced_accuracy']:.3f}"),
             "", "| recording | label | windows | verdicts | right |", "|---|---|---|---|---|"]
    for r in report["per_recording"]:
        verdicts = ", ".join(f"{k} {n}" for k, n in r["predicted"].items())
        lines.append(f"| {r['recording']} | {r['label']} | {r['windows']} | {verdicts} | "
                     f"{r['predicted'].get(r['label'], 0) / r['windows']:.0%} |")
    return "\n".join(lines)


def class_counts(report: dict) -> dict[str, dict[str, int]]:
    """Per label: recordings whose verdict agrees, and all recordings."""
    out: dict = defaultdict(lambda: {"agree": 0, "recordings": 0})
    for r in report["per_recording"]:
        out[r["label"]]["recordings"] += 1
        out[r["label"]]["agree"] += int(r["verdict"] == r["label"])
    return dict(out)
