"""False alarms at other window cut phases: how much the healthy recordings' 0 % depends on where
the windows start.

``evaluate`` cuts each recording into windows from its first sample, so a false-alarm share is one
draw of where the windows fall. A user's recording starts anywhere. For every model that
``sim2real.py`` left in ``--work`` (``run_order_envelope*``), this cuts each healthy real recording
again with its first window moved by 0, 1/4, 1/2 and 3/4 of a window (the model's window: its
revolutions at the recording's speed, or its seconds) and prints the share of windows called
faulty: per phase, the mean over phases, and the worst model, recording and phase. With
``--ensemble`` the models count as one, their class probabilities averaged window by window. Windows
are called as ``evaluate`` calls them by default: a fault below the alarm threshold that
``--false-alarm-rate`` sets on the model's own calls on noise is called normal (``--most-probable``:
each window's most probable class, as before round 25).

Usage: python benchmarks/false_alarm_phases.py [--work out/sim2real] [--targets user_cwru12k,user_femto]
       [--runs 'run_order_envelope*'] [--ensemble] [--real real] [--phases 0,0.25,0.5,0.75]
       [--false-alarm-rate 0.02 | --most-probable] [--recording-alarm-rate 0.05 | --window-alarm-only]
       [--results false_alarm_phases]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
REPO = HERE.parent


def phase_probabilities(model, cfg: dict, real: Path, phases: list[float]) -> tuple[list[str], dict]:
    """The classes of ``model`` (with its run's ``cfg``), and {recording: [[class probabilities
    (windows, classes)] per piece] per phase} for the healthy recordings of ``real``, cut at each
    phase of ``phases``."""
    import torch
    from rotorfault.datasets.transforms import WINDOW_RATIO
    from rotorfault.models.evaluate import model_corpus, model_window_samples, window_ratio
    from rotorfault.models.train import transform_windows

    if "normal" not in cfg["classes"]:
        return list(cfg["classes"]), {}
    ds = model_corpus(cfg, real, in_memory=True)
    healthy = ds.subset(ds.indices[np.asarray(ds.stored_labels)[ds.indices] == "normal"])
    out: dict = {}
    if len(healthy.indices) == 0:  # a rig without healthy recordings (CWRU at 48 kHz)
        return list(cfg["classes"]), out
    revolutions = cfg.get("window_revolutions")
    if cfg["input"] != "order_envelope" or 1 / WINDOW_RATIO <= window_ratio(cfg, ds) <= WINDOW_RATIO:
        # evaluate reads the stored windows (model_inputs): cut each recording at its stored length
        stored = {ds.meta["run_id"][k]: ds.window(k).shape[1] for k in healthy.indices}

        def length_of(meta):
            return stored[meta["run_id"]]
        revolutions = None
    else:
        def length_of(meta):
            return model_window_samples(cfg, meta)
    for j, phase in enumerate(phases):
        # as evaluate cuts them (a recording shorter than a window is one window, or its stored ones)
        cut = healthy.recut(length_of, offset=phase, shortest=1 / WINDOW_RATIO, keep_short=True,
                            revolutions=revolutions)
        windows, _, runs, _ = cut
        X = transform_windows(windows, len(windows), cfg["input"], cfg["transform"])
        with torch.no_grad():
            p = torch.softmax(model(torch.from_numpy(X)), 1).numpy()
        runs = np.asarray(runs, dtype=str)
        for rec in dict.fromkeys(runs):
            out.setdefault(rec, [[] for _ in phases])[j].append(p[runs == rec])
    return list(cfg["classes"]), out


def alarm_shares(classes: list[str], probabilities: dict, fault_threshold=None, gate=None) -> dict:
    """{recording: [share of windows called faulty, per phase]}: their most probable class not normal,
    or with ``fault_threshold`` (evaluate's alarm threshold) a fault at that probability or more; a
    function of the class probabilities of a recording's windows at a phase gives its threshold there
    (``evaluate_threshold`` with a recording alarm rate). ``gate`` (evaluate's recording gate, such a
    function too): none of a phase's windows is called faulty where their mean fault statistic is below it."""
    from rotorfault.models.evaluate import alarm_calls, fault_statistic

    def at(given, p):
        return given(p) if callable(given) else given

    normal = classes.index("normal")
    out = {}
    for rec, per_phase in probabilities.items():
        pieces = [np.concatenate(p) if p else None for p in per_phase]
        out[rec] = [float("nan") if p is None else
                    0.0 if gate is not None and fault_statistic(p, classes).mean() < at(gate, p) else
                    float(np.mean(alarm_calls(p, classes, at(fault_threshold, p)) != normal)) for p in pieces]
    return out


def as_ensemble(runs: list[Path]):
    """The models of ``runs`` read as one ``Ensemble`` (class probabilities averaged, each run
    weighted alike), with the first run's config; the runs must read their windows alike."""
    from rotorfault.models.cnn import Ensemble
    from rotorfault.models.train import load_model

    loaded = [load_model(r) for r in runs]
    cfg = loaded[0][1]
    keys = ("classes", "input", "transform", "channel", "window_length", "window_revolutions", "fs_hz")
    for r, (_, c) in zip(runs, loaded):
        if any(c.get(k) != cfg.get(k) for k in keys):
            raise SystemExit(f"--ensemble: {r} and {runs[0]} differ in classes, input or window ({', '.join(keys)})")
    return Ensemble([m for m, _ in loaded]).eval(), cfg


def evaluate_threshold(model, cfg: dict, real: Path, false_alarm_rate: float | None,
                       recording_alarm_rate: float | None = None, gate: bool = False, counts: dict | None = None):
    """(threshold, gate): the alarm threshold ``evaluate`` sets for ``model`` on the corpus ``real`` at
    ``false_alarm_rate`` (None, or a model without a normal class: none, the most probable class); with
    ``recording_alarm_rate``, a function of a recording's windows' class probabilities giving its
    threshold (``recording_window_rate`` at its window count), from NULL_WINDOWS_MAX featureless windows,
    and with ``gate`` another giving its recording gate (``gate_levels``) from the same windows, the
    threshold then the window-level one where the recording stands out (``gate_rows``); else the gate
    None. With ``counts`` (the recordings' windows at evaluate's cut: its report's ``recording_thresholds``)
    the featureless windows are as many as evaluate drew, so that at its cut the calls are evaluate's own;
    else NULL_WINDOWS_MAX."""
    from functools import cache

    from rotorfault.models.evaluate import (
        NULL_WINDOWS_MAX,
        _window_shapes,
        fault_statistic,
        gate_levels,
        gate_rows,
        model_corpus,
        null_inputs,
        null_threshold,
        null_window_count,
        recording_rates,
        threshold_at_rate,
    )
    from rotorfault.models.metrics import recording_window_rate
    from rotorfault.models.train import predict_proba

    if false_alarm_rate is None or "normal" not in cfg["classes"]:
        return None, None
    shapes = _window_shapes(cfg, model_corpus(cfg, real))
    if recording_alarm_rate is None:
        return null_threshold(model, cfg, shapes, false_alarm_rate), None
    n_null = NULL_WINDOWS_MAX if counts is None else null_window_count(
        recording_rates(counts, false_alarm_rate, recording_alarm_rate).values())
    pn = predict_proba(model, null_inputs(cfg, shapes, n_windows=n_null))
    statistic = fault_statistic(pn, cfg["classes"])

    window_threshold = threshold_at_rate(pn, cfg["classes"], false_alarm_rate)

    @cache
    def levels(n):
        return gate_levels(statistic, {"n": n}, recording_alarm_rate)["n"]

    def threshold(p):
        n = len(p)
        row = {"threshold": threshold_at_rate(
            pn, cfg["classes"], recording_window_rate(n, recording_alarm_rate, false_alarm_rate))}
        if gate:  # evaluate's gate_rows: a recording that stands out is called at the window-level threshold
            row.update(levels(n))
            gate_rows({0: row}, p, cfg["classes"], np.zeros(n, dtype=int), window_threshold)
        return row["threshold"]

    return threshold, (lambda p: levels(len(p))["gate"]) if gate else None


def main(argv=None) -> int:
    from rotorfault.models.metrics import FALSE_ALARM_RATE, RECORDING_ALARM_RATE
    from rotorfault.models.train import load_model

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--work", default=str(REPO / "out" / "sim2real"))
    ap.add_argument("--targets", default="user_cwru12k,user_femto")
    ap.add_argument("--runs", default="run_order_envelope*", help="the models in each target's folder (a glob)")
    ap.add_argument("--ensemble", action="store_true",
                    help="score the models of --runs as one ensemble (their class probabilities averaged)")
    ap.add_argument("--real", default="real", help="the real corpus in each target's folder (sim2real --calibrate "
                                                    "scores on 'evaluated', the healthy data it did not calibrate on)")
    ap.add_argument("--phases", default="0,0.25,0.5,0.75", help="first-window offsets, fractions of a window")
    calls = ap.add_mutually_exclusive_group()
    calls.add_argument("--false-alarm-rate", type=float, default=FALSE_ALARM_RATE,
                       help="evaluate's alarm threshold: the share of featureless windows called faulty (default "
                            f"{FALSE_ALARM_RATE})")
    calls.add_argument("--most-probable", action="store_true", help="call each window its most probable class")
    ap.add_argument("--recording-alarm-rate", type=float, default=RECORDING_ALARM_RATE,
                    help="evaluate's per-recording rate: each recording's threshold at the window rate its window "
                         f"count allows (default {RECORDING_ALARM_RATE})")
    ap.add_argument("--window-alarm-only", action="store_true", help="the window rate alone (before round 33)")
    ap.add_argument("--no-recording-gate", action="store_true",
                    help="per recording, the thresholds without evaluate's recording gate (before round 35)")
    ap.add_argument("--results", default="false_alarm_phases", help="name of the table in benchmarks/results (.md)")
    args = ap.parse_args(argv)
    rate = None if args.most_probable else args.false_alarm_rate
    if rate is not None and not 0 < rate < 1:
        raise SystemExit(f"--false-alarm-rate must be a fraction in (0, 1), got {rate!r}")
    per_recording = None if args.window_alarm_only or rate is None else args.recording_alarm_rate
    if per_recording is not None and not 0 < per_recording < 1:
        raise SystemExit(f"--recording-alarm-rate must be a fraction in (0, 1), got {per_recording!r}")
    try:
        phases = [float(p) for p in args.phases.split(",")]
    except ValueError:
        raise SystemExit(f"--phases must be comma-separated fractions, got {args.phases!r}") from None
    if not all(0 <= p < 1 for p in phases):
        raise SystemExit(f"--phases must lie in [0, 1), got {args.phases!r}")
    lines = ["# False alarms at other window cut phases", "",
             ("Share of each healthy recording's windows called faulty with the first window moved by a fraction "
             "of a window (phase 0: as `evaluate` cuts); mean over models, then the mean over phases and the worst "
             "model x phase. Windows called "
             + ("their most probable class." if rate is None else
                f"as evaluate calls them: a fault below the alarm threshold at false-alarm rate {rate:g} is normal"
                + ("." if per_recording is None else
                   f", each recording's threshold at the window rate its window count allows at a recording "
                   f"alarm rate of {per_recording:g}" + (", without the recording gate." if args.no_recording_gate else
                                                        ", and the recording gate at that rate.")))),
             "",
             "| target | healthy recording | models | " + " | ".join(f"phase {p:g}" for p in phases)
             + " | mean over phases | worst model x phase |",
             "|---|---|---|" + "---|" * len(phases) + "---|---|"]
    for target in args.targets.split(","):
        d = Path(args.work) / target
        runs = sorted(p for p in d.glob(args.runs) if (p / "model.pt").exists())
        if not runs or not (d / args.real).is_dir():
            print(f"{d}: no trained runs or real corpus: run benchmarks/sim2real.py --targets {target} first")
            return 1
        models = [as_ensemble(runs)] if args.ensemble else [load_model(r) for r in runs]
        probabilities = [phase_probabilities(m, cfg, d / args.real, phases) for m, cfg in models]
        calls = [evaluate_threshold(m, cfg, d / args.real, rate, per_recording, gate=not args.no_recording_gate)
                 for m, cfg in models]
        per_model = [alarm_shares(c, p, t, g) for (c, p), (t, g) in zip(probabilities, calls) if "normal" in c]
        for rec in sorted(set().union(*per_model)):
            m = np.array([pm[rec] for pm in per_model if rec in pm])
            count = f"ensemble of {len(runs)}" if args.ensemble else str(len(m))
            lines.append(f"| {target} | {rec} | {count} | " + " | ".join(f"{v:.1%}" for v in np.nanmean(m, axis=0))
                         + f" | {np.nanmean(m):.1%} | {np.nanmax(m):.1%} |")
    text = "\n".join(lines)
    (HERE / "results" / f"{args.results}.md").write_text(text + "\n")
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
