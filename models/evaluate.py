"""Evaluating a trained diagnoser on any corpus (synthetic, or imported real recordings).

Predictions are computed first, from the signals and the speed metadata only; the true
labels are read afterwards to score them. Windows whose label the model cannot predict
(e.g. ``ball`` for a model trained without it, or ``fault`` of unknown kind) are
reported apart with what they were predicted as, never silently dropped. Besides the
window scores, a per-recording majority vote (what a user acting on a recording sees).
"""

from __future__ import annotations

import math
from collections import Counter, defaultdict
from pathlib import Path

import numpy as np
from rotorfault.datasets.corpus import CorpusDataset
from rotorfault.datasets.labels import get_mapping
from rotorfault.datasets.transforms import WINDOW_RATIO  # data windows read as a model's own
from rotorfault.generator.limits import is_number
from rotorfault.generator.output import OutputError, file_is_ours, json_has_key, output_lock
from rotorfault.generator.schema import NORMAL
from rotorfault.generator.storage import generated_from, write_json_atomic

from .metrics import (
    FALSE_ALARM_RATE,
    RECORDING_ALARM_RATE,
    RECORDING_SHARE,
    confusion_matrix,
    recording_window_rate,
    summary,
)
from .train import (
    fault_orders,
    load_model,
    most_probable,
    other_orders,
    predict_proba,
    prepare_inputs,
    transform_windows,
    window_revolutions,
)

REPORT_KEY = "label_mapping"  # a report of ours carries it: --out replaces only such a file


def evaluate(run: str | Path, data: str | Path, out: str | Path | None = None,
             channel: str | None = None, verify: bool = True, progress: bool = False,
             fault_threshold: float | None = None, false_alarm_rate: float | None = FALSE_ALARM_RATE,
             recording_alarm_rate: float | None = RECORDING_ALARM_RATE, recording_gate: bool = True) -> dict:
    """Score the model of ``run`` on the corpus ``data``; with ``out``, write the report
    (JSON) and its confusion-matrix PNG beside it. ``out`` may replace only a report of ours.
    Each window is called its most probable class, except that a fault below the alarm threshold is
    called normal (``alarm_calls``; a two-class model's fault is called at the threshold also below 0.5):
    by default the threshold at which ``false_alarm_rate`` of
    featureless windows shaped as the data's are called faulty (``null_threshold``), or a fixed
    ``fault_threshold`` (which then wins). Both None: the most probable class. A model without a
    normal class calls its most probable class. With the false-alarm rate, ``recording_alarm_rate`` (None:
    the window-level threshold alone) also holds per recording: each recording's windows are called at
    the per-window rate (at most ``false_alarm_rate``) at which a featureless recording of as many windows
    has more than RECORDING_SHARE of them called faulty with at most that probability
    (``recording_window_rate``), so a short recording gets a stricter threshold; with a fixed threshold or
    the most probable class it has nothing to set and is not used. With it, ``recording_gate`` also asks
    the recording as a whole to stand out: where the mean of its windows' fault statistic is below what
    as many featureless windows give in all but ``recording_alarm_rate`` of draws (``recording_gates``),
    every window of it is called normal (one window over its threshold in a featureless recording is
    chance; a fault shows in its recording's windows together: docs/SIM2REAL.md, round 35); where the mean
    is beyond what featureless ones reach in all but STRICT_GATE_SHARE of that rate, the recording stands
    out and its windows are called at the window-level threshold (``false_alarm_rate``)."""
    if fault_threshold is not None and not (is_number(fault_threshold) and 0 < fault_threshold < 1):
        raise ValueError(f"fault_threshold must be a probability in (0, 1), got {fault_threshold!r}")
    if false_alarm_rate is not None and not (is_number(false_alarm_rate) and 0 < false_alarm_rate < 1):
        raise ValueError(f"false_alarm_rate must be a fraction in (0, 1), got {false_alarm_rate!r}")
    if recording_alarm_rate is not None and not (is_number(recording_alarm_rate) and 0 < recording_alarm_rate < 1):
        raise ValueError(f"recording_alarm_rate must be a fraction in (0, 1), got {recording_alarm_rate!r}")
    if fault_threshold is not None:
        false_alarm_rate = None
    if false_alarm_rate is None:
        recording_alarm_rate = None  # per-recording thresholds come from the false-alarm rate
    if not isinstance(recording_gate, bool):
        raise TypeError(f"recording_gate must be True or False, got {recording_gate!r}")
    out_png = None
    if out is not None:
        out = Path(out)
        out_png = out.with_suffix(".png")
        if out.suffix != ".json":
            raise OutputError(f"the report must be a .json file, got {out}")
        if not out.parent.is_dir():
            raise OutputError(f"output folder does not exist: {out.parent}")
        if not file_is_ours(out, json_has_key(REPORT_KEY)):
            raise OutputError(f"{out} exists and is not an evaluation report of ours; refusing to replace it")
        if out_png.exists() and not out.exists():
            raise OutputError(f"{out_png} exists and belongs to no report of ours; refusing to replace it")
    model, cfg = load_model(run)
    if NORMAL not in cfg["classes"]:
        fault_threshold = false_alarm_rate = recording_alarm_rate = None  # nothing to call instead of a fault: the most probable class
    ds = model_corpus(cfg, data, channel, in_memory=True, verify=verify)
    X, stored, runs, reframed, warnings = model_inputs(cfg, ds, progress)
    trained_at = cfg.get("fault_orders") if cfg["input"] == "order_envelope" else None
    here = fault_orders(ds) if trained_at else None
    other = other_orders(trained_at, here) if here else None
    if other:  # the model reads lines at its training bearing's orders: another bearing's faults lie elsewhere
        warnings.append(f"{data} is of another bearing than the model was trained on ({other}): the model reads "
                        "fault lines at its own bearing's orders, so this data's faults are read at the wrong "
                        "orders; train on a corpus of this bearing (generate --rig <its bearing>)")
    if generated_from(ds.manifest, cfg.get("corpus_config_hash")):
        warnings.append(f"{data} is the corpus the model was trained on (the same config and seed): its score "
                        "counts the windows the model learnt and was selected on, so it says nothing about "
                        "unseen data; evaluate on a corpus of another seed (generate --seed N) or on real "
                        "recordings")
    speeds, unsure = _speed_sources(ds)
    if unsure:
        warnings.append(
            f"{len(unsure)} of {len(speeds)} recordings are scored at their nominal speed, the estimate from "
            f"the vibration being unsure ({', '.join(map(str, unsure[:3]))}{', ...' if len(unsure) > 3 else ''}): "
            "their fault orders are off by as much as the nominal is; mark a measured speed exact "
            "(speed_exact = true, or import-rig --speed exact)" + _jitter_advice(cfg))
    proba = predict_proba(model, X)  # no label has been looked at so far
    per_recording_thresholds = None
    if recording_alarm_rate is not None:
        fault_threshold, rows = _recording_thresholds(
            model, cfg, _window_shapes(cfg, ds), runs, false_alarm_rate, recording_alarm_rate, recording_gate)
        gates = gate_rows(rows, proba, cfg["classes"], runs, fault_threshold) if recording_gate else None
        pred = recording_calls(proba, cfg["classes"], runs, {r: row["threshold"] for r, row in rows.items()}, gates)
        per_recording_thresholds = {str(r): row for r, row in rows.items()}
    else:
        if false_alarm_rate is not None:
            fault_threshold = null_threshold(model, cfg, _window_shapes(cfg, ds), false_alarm_rate)
        pred = alarm_calls(proba, cfg["classes"], fault_threshold)
    classes = cfg["classes"]
    true, known, y = label_targets(stored, cfg["labels"], classes)
    report = {"run": str(Path(run).resolve()), "data": str(Path(data).resolve()),
              "origin": ds.manifest.get("origin"), "channel": ds.channels[0], "input": cfg["input"],
              "members": cfg.get("members", 1), "fault_threshold": fault_threshold,
              "false_alarm_rate": false_alarm_rate, "recording_alarm_rate": recording_alarm_rate,
              "recording_gate": recording_gate if recording_alarm_rate is not None else None,
              "recording_thresholds": per_recording_thresholds,
              "label_mapping": cfg["labels"], "windows": len(stored), "windows_scored": int(known.sum()),
              "reframed_to_samples": reframed, "warnings": warnings,
              "speed_sources": dict(Counter(speeds.values())) if speeds else None}
    cm = confusion_matrix(y[known], pred[known], len(classes))
    report.update(summary(cm, classes))
    report["unpredictable_labels"] = {
        lab: {"windows": int(np.sum(true == lab)),
              "predicted_as": dict(Counter(classes[p] for p in pred[true == lab]))}
        for lab in sorted(set(true[~known]))}
    report["per_recording"] = _majority_vote(runs, true, pred, known, classes, proba)
    report["per_recording"]["unscored"] = _unscored(runs, true, pred, known, classes, proba)
    report["healthy_recordings"] = _healthy_recordings(report["per_recording"].get("votes", []), classes)
    if out is not None:
        with output_lock(out):
            _plot_confusion(cm, classes, out_png, report.get("balanced_accuracy"))
            write_json_atomic(report, out)
    return report


def _jitter_advice(cfg: dict) -> str:
    """What the nominal-speed warning adds for an order-envelope model told speeds within a few per cent:
    the wider training jitter that holds where the nominal may be off (docs/SIM2REAL.md, rounds 30-31)."""
    jitter = float(cfg.get("speed_jitter") or 0.0)
    if cfg.get("input") != "order_envelope" or jitter >= 0.05:
        return ""
    return (f", or, where the nominal may be several per cent off, train with --speed-jitter 0.1 (this model "
            f"was told speeds within +-{100 * jitter:g} %: docs/SIM2REAL.md, round 30)")


def label_targets(stored, labels: str, classes: list[str]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The windows' stored labels under the model's mapping ``labels``, whether each is one of the
    model's ``classes`` (scored), and its class index (-1 where not)."""
    mapping = get_mapping(labels)
    true = np.array([mapping(x) for x in stored])
    lookup = {c: i for i, c in enumerate(classes)}
    return true, np.array([t in lookup for t in true], dtype=bool), np.array([lookup.get(t, -1) for t in true])


def alarm_calls(proba: np.ndarray, classes: list[str], fault_threshold: float | None = None) -> np.ndarray:
    """The class index of each row of ``proba``: the most probable class, except that with
    ``fault_threshold`` a most probable fault below the threshold is called normal instead; and for a
    two-class model (normal and one fault) the fault is called wherever its probability reaches the
    threshold, also below 0.5.

    The most probable class among four can be a fault at 0.35: a window without evidence (a
    featureless floor, whose chance lines reach a weak fault's height in one window in five at 16
    revolutions) is then called faulty. A threshold cuts those false alarms and costs windows of
    recordings that show no line of their label (docs/SIM2REAL.md, round 25). A fixed one depends on
    how sure the model is (a soft one, from a small corpus, calls every window normal at 0.5), so the
    default takes it from the model's own calls on noise (``null_threshold``). A two-class model is a
    detector of one statistic, p(fault), and its rate holds both ways: one surer of noise than the rate
    asks for gets a threshold below 0.5 (0.44-0.49 for FEMTO's binary ensembles, which call 0.75 % of
    noise faulty; round 31). With several faults a threshold below the most probable class's would call a
    fault at a small share of the probability (0.11 on the quickstart's five classes), so there it only
    turns fault calls into normal ones."""
    pred = most_probable(proba)
    if fault_threshold is None or not len(proba) or fault_threshold <= 0:  # 0: noise never called faulty
        return pred
    k, fault = classes.index(NORMAL), lone_fault(classes)
    if fault is not None:
        return np.where(proba[:, fault] >= fault_threshold, fault, k)
    return np.where(proba[np.arange(len(pred)), pred] >= fault_threshold, pred, k)


def lone_fault(classes: list[str]) -> int | None:
    """The fault's index where ``classes`` are normal and one fault (a detector of p(fault), whose alarm
    threshold may fall below 0.5), else None."""
    return 1 - classes.index(NORMAL) if len(classes) == 2 and NORMAL in classes else None


NULL_WINDOWS = 400  # featureless windows behind a false-alarm-rate threshold (null_threshold)
# per-recording rates (evaluate's recording_alarm_rate) go far below 2 %: as many featureless windows as
# keep NULL_EXCEEDANCES of them above the lowest rate's threshold (400 x 2 % = 8), up to NULL_WINDOWS_MAX
NULL_EXCEEDANCES = 8
NULL_WINDOWS_MAX = 4000


def null_threshold(model, cfg: dict, shapes: list, false_alarm_rate: float, seed: int = 0) -> float:
    """The alarm threshold at which at most ``false_alarm_rate`` of featureless windows are called
    faulty: a constant-false-alarm-rate detector. White Gaussian noise (the order-envelope input
    pre-whitens, so a coloured floor reads alike), NULL_WINDOWS windows shaped as ``shapes`` (per
    recording: its window length in samples and its metadata, rate and speed), through the model."""
    return threshold_at_rate(predict_proba(model, null_inputs(cfg, shapes, seed)), cfg["classes"], false_alarm_rate)


def _recording_thresholds(model, cfg: dict, shapes: list, runs: np.ndarray, false_alarm_rate: float,
                          recording_alarm_rate: float, gate: bool = False) -> tuple[float, dict]:
    """The threshold at ``false_alarm_rate`` and, per recording (by run id), its window count, the
    per-window rate ``recording_window_rate`` gives it and the threshold at that rate, all from one
    set of featureless windows (more of them where a rate is low: NULL_EXCEEDANCES); with ``gate``,
    also its ``recording_gates`` level from the same windows, and the stricter one (at
    STRICT_GATE_SHARE of the rate) above which its recording stands out."""
    counts = window_counts(runs)
    rates = recording_rates(counts, false_alarm_rate, recording_alarm_rate)
    pn = predict_proba(model, null_inputs(cfg, shapes, n_windows=null_window_count(rates.values())))
    at = thresholds_at_rates(pn, cfg["classes"], rates)
    rows = {r: {"windows": n, "window_rate": rates[r], "threshold": at[r]} for r, n in counts.items()}
    if gate:
        for r, levels in gate_levels(fault_statistic(pn, cfg["classes"]), counts, recording_alarm_rate).items():
            rows[r].update(levels)
    return threshold_at_rate(pn, cfg["classes"], false_alarm_rate), rows


def gate_levels(null_statistic: np.ndarray, counts: dict, recording_alarm_rate: float) -> dict:
    """{run id: {"gate": its ``recording_gates`` level at ``recording_alarm_rate``, "strict_gate": the one at
    STRICT_GATE_SHARE of it, at least STAND_OUT_FLOOR}} from the featureless windows' statistics
    (``counts``: {run id: windows})."""
    strict = recording_gates(null_statistic, counts, STRICT_GATE_SHARE * recording_alarm_rate)
    return {r: {"gate": g, "strict_gate": max(strict[r], STAND_OUT_FLOOR)}
            for r, g in recording_gates(null_statistic, counts, recording_alarm_rate).items()}


def gate_rows(rows: dict, proba: np.ndarray, classes: list[str], runs: np.ndarray, window_threshold: float) -> dict:
    """Each recording's row (``_recording_thresholds`` with its gates) given its ``mean_statistic``, whether it is
    ``gated`` (below its gate: all its windows normal) and whether it ``stands_out`` (at or above its strict
    gate: its ``threshold`` lowered to the window-level ``window_threshold``); returns {run id: gate} for
    ``recording_calls``."""
    statistic = fault_statistic(proba, classes)
    for r, row in rows.items():
        row["mean_statistic"] = float(statistic[runs == r].mean())
        row["gated"] = row["mean_statistic"] < row["gate"]
        row["stands_out"] = row["mean_statistic"] >= row["strict_gate"]
        if row["stands_out"]:
            row["threshold"] = min(row["threshold"], window_threshold)
    return {r: row["gate"] for r, row in rows.items()}


GATE_DRAWS = 2_000_000  # featureless windows' statistics summed per window count behind a recording gate
GATE_MEANS = 2000  # at least this many means of featureless recordings per window count
# a recording whose mean fault statistic featureless ones reach in under this share of B's draws (0.001 at
# B = 0.05) stands out: its windows are called at the window-level rate, not its length's stricter one, so
# the faint windows of a plainly faulty recording count (docs/SIM2REAL.md, round 35)
STRICT_GATE_SHARE = 0.02
# ... and only where its windows' mean fault statistic is at least this: on a long recording the strict
# gate nears the featureless mean (0.098 at 31 windows), so a long healthy recording with lines of its
# own could otherwise stand out and be read at the window-level rate (docs/SIM2REAL.md, round 36)
STAND_OUT_FLOOR = 0.3


def recording_gates(null_statistic: np.ndarray, counts: dict, recording_alarm_rate: float, seed: int = 0) -> dict:
    """{run id: the level a recording's mean ``fault_statistic`` must reach for any window of it to be
    called faulty}: just above the 1 - ``recording_alarm_rate`` quantile of the mean over as many
    featureless windows (``counts``: {run id: windows}), the featureless recordings drawn from the
    windows' statistics ``null_statistic`` with replacement (a bootstrap; seeded per window count, so a
    recording's gate is the same whichever other recordings are called with it)."""
    per_count = {}
    for n in sorted(set(counts.values())):
        rng = np.random.default_rng([seed, n])
        means, drawn = [], 0
        total = max(GATE_MEANS, GATE_DRAWS // n)
        chunk = max(1, GATE_DRAWS // n)  # at most GATE_DRAWS draws in memory at once
        while drawn < total:
            k = min(chunk, total - drawn)
            means.append(null_statistic[rng.integers(0, len(null_statistic), (k, n))].mean(axis=1))
            drawn += k
        q = float(np.quantile(np.concatenate(means), 1 - recording_alarm_rate, method="higher"))
        per_count[n] = float(np.nextafter(q, np.inf))  # reached only above the quantile: at most the rate
    return {r: per_count[n] for r, n in counts.items()}


def thresholds_at_rates(proba: np.ndarray, classes: list[str], rates: dict) -> dict:
    """{run id: ``threshold_at_rate`` of the featureless windows' ``proba`` at its rate} for ``rates``
    ({run id: per-window rate}, ``recording_rates``), each distinct rate's quantile taken once."""
    at = {rate: threshold_at_rate(proba, classes, rate) for rate in set(rates.values())}
    return {r: at[rate] for r, rate in rates.items()}


def window_counts(runs: np.ndarray) -> dict:
    """{run id: its windows} for the windows' run ids ``runs``."""
    ids, counts = np.unique(runs, return_counts=True)
    return {r: int(n) for r, n in zip(ids, counts)}


def recording_rates(counts: dict, false_alarm_rate: float, recording_alarm_rate: float) -> dict:
    """{run id: the per-window rate ``recording_window_rate`` gives a recording of its window count}
    for ``counts`` ({run id: windows}), solved once per distinct count."""
    per_count = {n: recording_window_rate(n, recording_alarm_rate, false_alarm_rate) for n in set(counts.values())}
    return {r: per_count[n] for r, n in counts.items()}


def recording_calls(proba: np.ndarray, classes: list[str], runs: np.ndarray, thresholds: dict,
                    gates: dict | None = None) -> np.ndarray:
    """``alarm_calls`` of each recording's windows at its own threshold (``thresholds``: {run id: threshold});
    with ``gates`` ({run id: level}, ``recording_gates``), every window of a recording whose mean
    ``fault_statistic`` is below its level is called normal."""
    pred = np.empty(len(runs), dtype=np.int64)
    statistic = fault_statistic(proba, classes) if gates else None
    for r, t in thresholds.items():
        at = runs == r
        if gates and statistic[at].mean() < gates[r]:
            pred[at] = classes.index(NORMAL)
        else:
            pred[at] = alarm_calls(proba[at], classes, t)
    return pred


def null_window_count(rates) -> int:
    """Featureless windows behind thresholds at ``rates``: NULL_EXCEEDANCES above the lowest one's
    threshold, at least NULL_WINDOWS, at most NULL_WINDOWS_MAX."""
    return int(min(NULL_WINDOWS_MAX, max(NULL_WINDOWS, math.ceil(NULL_EXCEEDANCES / min(rates)))))


def null_inputs(cfg: dict, shapes: list, seed: int = 0, n_windows: int = NULL_WINDOWS) -> np.ndarray:
    """``n_windows`` featureless windows (white Gaussian noise) shaped as ``shapes``, as the model of
    ``cfg`` reads them: what ``null_threshold`` feeds the model."""
    rng = np.random.default_rng(seed)
    noise = [(rng.standard_normal((1, n)).astype(np.float32), meta)
             for n, meta in (shapes[i % len(shapes)] for i in range(n_windows))]
    # the 400 of a window-level threshold on one core; the thousands of per-recording ones on the pool
    return transform_windows(noise, len(noise), cfg["input"], cfg["transform"],
                             workers=1 if n_windows <= NULL_WINDOWS else None)


def threshold_at_rate(proba: np.ndarray, classes: list[str], false_alarm_rate: float) -> float:
    """The alarm threshold at which at most ``false_alarm_rate`` of the featureless windows whose class
    probabilities are ``proba`` are called faulty (``alarm_calls``)."""
    t = float(np.quantile(fault_statistic(proba, classes), 1 - false_alarm_rate, method="higher"))
    # called faulty at >= the threshold: just above the quantile, so at most the rate of the noise is
    return float(np.nextafter(t, np.inf)) if t > 0 else 0.0


def fault_statistic(proba: np.ndarray, classes: list[str]) -> np.ndarray:
    """Per window, what an alarm threshold is held against (``alarm_calls``): a two-class model's
    p(fault), which may be called also below 0.5; else the most probable class's probability where
    it is a fault and 0 where it is normal (a threshold there only turns faults into normal)."""
    fault = lone_fault(classes)
    if fault is not None:
        return proba[:, fault]
    pred = most_probable(proba)
    return np.where(pred != classes.index(NORMAL), proba[np.arange(len(pred)), pred], 0.0)


def _window_shapes(cfg: dict, ds: CorpusDataset) -> list:
    """Per recording of ``ds``: (samples of a window as the model reads it, its first window's metadata)."""
    first = {}
    for k in ds.indices:
        first.setdefault(ds.meta["run_id"][k], int(k))
    return [(model_window_samples(cfg, ds.row_meta(k)) if cfg["input"] == "order_envelope" else ds.window(k).shape[-1],
             ds.row_meta(k)) for k in first.values()]


def _speed_sources(ds: CorpusDataset) -> tuple[dict, list]:
    """Per recording, where its speed came from (import-rig's ``speed_source``: estimated, exact, or
    the nominal where the estimate was unsure), and the recordings of the last kind; ({}, []) for
    data without that column (synthetic corpora, older imports)."""
    if "speed_source" not in ds.meta:
        return {}, []
    src: dict = {}
    for k in ds.indices:
        src.setdefault(ds.meta["run_id"][k], str(ds.meta["speed_source"][k]))
    return src, [r for r, v in src.items() if v.startswith("nominal")]


def model_channel(cfg: dict, channels: list[str], channel: str | None = None) -> str:
    """The channel a model (``cfg``: its config.json) reads from data with ``channels``: the one
    asked for, else the model's own where the data has it, else the data's first."""
    return channel or (cfg["channel"] if cfg["channel"] in channels else channels[0])


def model_corpus(cfg: dict, data: str | Path, channel: str | None = None, in_memory: bool = False,
                 verify: bool = False) -> CorpusDataset:
    """The corpus ``data`` opened on the one channel the model of ``cfg`` reads (``model_channel``);
    ``verify``: check its files' hashes first."""
    ch = model_channel(cfg, CorpusDataset(data, verify=False).channels, channel)
    return CorpusDataset(data, channels=[ch], in_memory=in_memory, verify=verify)


def model_inputs(cfg: dict, ds: CorpusDataset, progress: bool = False):
    """The windows of ``ds`` as the model of ``cfg`` reads them, before any label is looked at:
    ``(inputs, stored labels, run ids, samples re-cut to or None, warnings)``. Order-envelope data
    whose windows last more than WINDOW_RATIO x shorter or longer than the training windows are
    re-cut from the continuous signals behind them (``model_window_samples``), recording by recording
    (one a little shorter than a window is one window; one shorter than 1 / WINDOW_RATIO of it keeps its
    stored windows and is named in a warning); a time-input model needs the training rate."""
    fs = float(np.median(ds.meta["fs_hz"]))
    if cfg["input"] == "time" and abs(fs / float(cfg["fs_hz"]) - 1) > 0.01:
        raise ValueError(f"{ds.root}: sampled at {fs:g} Hz but the time-input model was trained at "
                         f"{cfg['fs_hz']} Hz; re-import with --fs {cfg['fs_hz']} or use an order_envelope model")
    warnings, cut, reframed = [], None, None
    if cfg["input"] == "order_envelope":
        revs = cfg.get("window_revolutions")
        ratio = window_ratio(cfg, ds)
        if revs is not None:
            hint = f"re-import with --window-revolutions {float(revs):g}"
        else:
            hint = f"re-import with --window {round(float(cfg['window_length']) / float(cfg['fs_hz']) * fs)}"
        if not 1 / WINDOW_RATIO <= ratio <= WINDOW_RATIO:
            def length_of(meta):
                return model_window_samples(cfg, meta)

            # per recording: a signal down to 1 / WINDOW_RATIO of a training window is one window (the
            # tolerance the stored windows get); one shorter still keeps its stored windows, named
            short = ds.short_pieces(length_of, 1 / WINDOW_RATIO)
            n_recordings = len(dict.fromkeys(ds.meta["run_id"][k] for k in ds.indices))
            if len(short) < n_recordings:
                cut = ds.recut(length_of, shortest=1 / WINDOW_RATIO, keep_short=True, revolutions=revs)
                reframed = cut[3]
            if short:
                some = "" if len(short) == n_recordings else (
                    f"{len(short)} of {n_recordings} recordings ({', '.join(map(str, short[:3]))}"
                    f"{', ...' if len(short) > 3 else ''}): ")
                warnings.append(
                    f"{some}windows of {ds.root} last {ratio:.2f} x the training windows and are not contiguous "
                    f"enough to re-cut; envelope lines are {'broader' if ratio < 1 else 'sharper'} than "
                    f"the model has seen: {hint}")
    if cut is None:
        X = prepare_inputs(ds, cfg["input"], cfg["transform"], progress=progress)
        return X, ds.stored_labels, ds.meta["run_id"], reframed, warnings
    windows, stored, runs, _ = cut
    return transform_windows(windows, len(windows), cfg["input"], cfg["transform"], progress=progress), \
        stored, runs, reframed, warnings


def window_ratio(cfg: dict, ds: CorpusDataset) -> float:
    """How long the stored windows of ``ds`` are against the training windows of an order-envelope model
    (``cfg``): in shaft revolutions where it was trained on revolutions, else in seconds. ``model_inputs``
    re-cuts the data where it is beyond WINDOW_RATIO either way and keeps the stored windows otherwise."""
    revs = cfg.get("window_revolutions")
    if revs is not None:  # trained on windows of `revs` shaft revolutions: the data's windows alike
        return window_revolutions(ds) / float(revs)
    return _window_s(ds) / (float(cfg["window_length"]) / float(cfg["fs_hz"]))


def model_window_samples(cfg: dict, meta: dict) -> int:
    """Samples of one window as the model of ``cfg`` (its config.json) was trained on, for a
    recording with ``meta`` (``fs_hz``, ``shaft_hz``): its revolutions at that speed, or its seconds."""
    revs = cfg.get("window_revolutions")
    if revs is not None:
        return round(float(revs) * float(meta["fs_hz"]) / float(meta["shaft_hz"]))
    return round(float(cfg["window_length"]) / float(cfg["fs_hz"]) * float(meta["fs_hz"]))


def _window_s(ds: CorpusDataset) -> float:
    """Median duration of the windows of ``ds`` (s)."""
    if ds.manifest.get("window_length") is not None:
        return float(ds.manifest["window_length"]) / float(np.median(ds.meta["fs_hz"]))
    return float(np.median([ds.window(k).shape[1] / ds.meta["fs_hz"][k] for k in ds.indices]))


def _mean_probability(proba, rows, classes) -> dict:
    """The recording's windows' mean class probabilities (how sure the model is, beside the vote)."""
    return {c: round(float(v), 4) for c, v in zip(classes, proba[rows].mean(axis=0))}


def _recording_votes(groups, labels, pred, select, classes, proba) -> dict:
    """Per recording (in order of first window) among the windows ``select``ed: its label, what its
    windows were called, the vote and their mean class probabilities."""
    votes, label, rows = defaultdict(Counter), {}, defaultdict(list)
    for i, (g, t, p, k) in enumerate(zip(groups, labels, pred, select)):
        if k:
            votes[g][int(p)] += 1
            label[g] = str(t)
            rows[g].append(i)
    return {g: {"recording": str(g), "label": label[g], "vote": classes[v.most_common(1)[0][0]],
                "predicted": {classes[c]: n for c, n in sorted(v.items())},
                "mean_probability": _mean_probability(proba, rows[g], classes)} for g, v in votes.items()}


def _majority_vote(groups, true, pred, known, classes, proba) -> dict:
    """The per-recording vote on the windows whose label the model can predict, scored."""
    votes = list(_recording_votes(groups, true, pred, known, classes, proba).values())
    if not votes:
        return {"recordings": 0}
    s = summary(confusion_matrix([classes.index(v["label"]) for v in votes],
                                 [classes.index(v["vote"]) for v in votes], len(classes)), classes)
    return {"recordings": len(votes), "accuracy": s["accuracy"], "balanced_accuracy": s["balanced_accuracy"],
            "confusion_matrix": s["confusion_matrix"], "votes": votes}


def _healthy_recordings(votes: list[dict], classes: list[str]) -> dict | None:
    """The false-alarm criterion on the recordings labelled normal (issue 13: at most RECORDING_SHARE of
    a healthy recording's windows called faulty): how many there are, how many exceed the share, and the
    worst share; None where the model has no normal class or the data no healthy recording."""
    if NORMAL not in classes:
        return None
    shares = {v["recording"]: 1.0 - v["predicted"].get(NORMAL, 0) / sum(v["predicted"].values())
              for v in votes if v["label"] == NORMAL}
    if not shares:
        return None
    over = sorted(r for r, x in shares.items() if x > RECORDING_SHARE + 1e-12)
    return {"recordings": len(shares), "share_limit": RECORDING_SHARE, "over_limit": over,
            "worst_share": max(shares.values()), "mean_share": float(np.mean(list(shares.values())))}


def _unscored(groups, true, pred, known, classes, proba) -> list[dict]:
    """Per recording whose label the model cannot predict (not among its classes): what its
    windows were called, the vote and the mean probabilities, as for the scored ones."""
    return list(_recording_votes(groups, true, pred, ~known, classes, proba).values())


def _plot_confusion(cm, classes, path: Path, balanced_accuracy: float | None = None) -> None:
    """Confusion matrix normalised by true class, with counts, colour bar and the balanced
    accuracy. matplotlib's Figure directly: the caller's backend is never switched."""
    from matplotlib.figure import Figure
    from matplotlib.ticker import PercentFormatter

    cm = np.asarray(cm)
    fig = Figure(figsize=(1.2 * len(classes) + 3, 1.2 * len(classes) + 2))
    ax = fig.subplots()
    norm = cm / np.maximum(cm.sum(axis=1, keepdims=True), 1)
    im = ax.imshow(norm, cmap="Blues", vmin=0, vmax=1)
    for i in range(len(classes)):
        for j in range(len(classes)):
            ax.text(j, i, f"{norm[i, j]:.0%}\n({cm[i, j]})", ha="center", va="center", fontsize=8,
                    color="k" if norm[i, j] < 0.6 else "w")
    ax.set_xticks(range(len(classes)), classes, rotation=45, ha="right")
    ax.set_yticks(range(len(classes)), classes)
    title = "confusion matrix (rows: share of each true class)"
    if balanced_accuracy is not None:
        title += f"\nbalanced accuracy {balanced_accuracy:.3f}"
    ax.set(xlabel="predicted class", ylabel="true class", title=title)
    fig.colorbar(im, ax=ax, format=PercentFormatter(1.0), label="share of the true class's windows")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
