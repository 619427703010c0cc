"""Command-line interface: the only module that knows every command; it only wires."""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
import traceback
from pathlib import Path

from rotorfault import __version__
from rotorfault.generator.schema import UNITS


def main(argv: list[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    debug = args.debug or os.environ.get("ROTORFAULT_DEBUG", "") not in ("", "0")
    code = _run(args, debug)
    if code and args.command in ("generate", "quickstart"):
        # the worker pool was killed: leave without the interpreter's exit-time join of the pool's
        # threads, which can wait for ever on a queue lock that a killed worker held
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    return code


def _run(args, debug: bool) -> int:
    try:
        return args.func(args) or 0
    except KeyboardInterrupt as exc:  # GenerationInterrupted carries how to continue
        text = str(exc) or "interrupted"
        if args.command == "generate" and "--resume" not in text:
            text += ": complete shards are kept; run the same command with --resume to continue"
        print(f"rotorfault {args.command}: {text}", file=sys.stderr)
        if debug:
            traceback.print_exc()
        return 130
    except BrokenPipeError:  # output piped into head, less...: stop quietly, as Unix tools do
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 141
    except (ValueError, FileNotFoundError) as exc:  # ConfigError, OutputError, integrity and bad input
        return _fail(args, exc, 2, debug)
    except OSError as exc:  # disk full, read-only, not a directory, permission
        return _fail(args, exc, 1, debug)
    except RuntimeError as exc:
        return _fail(args, exc, 1, debug)


def _fail(args, exc: BaseException, code: int, debug: bool) -> int:
    """One line naming the problem (and the path, for operating-system errors)."""
    text = str(exc) or type(exc).__name__
    if isinstance(exc, OSError) and exc.strerror:
        text = f"{exc.filename}: {exc.strerror}" if exc.filename else exc.strerror
    if isinstance(exc, OSError) and not debug:
        text += "  (--debug shows the traceback)"
    print(f"rotorfault {args.command}: error: {text}", file=sys.stderr)
    if debug:
        traceback.print_exc()
    return code


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="rotorfault",
        description="Physics-based synthetic vibration data for diagnosing rolling bearings and rotor "
                    "misalignment: simulate records, generate labelled corpora, import real recordings, "
                    "train diagnosers on synthetic data and evaluate them on real rigs.",
        epilog="Start with: rotorfault quickstart. Every command has --help; the Python API is rotorfault.api.")
    p.add_argument("--version", action="version", version=f"rotorfault {__version__}")
    p.add_argument("--debug", action="store_true",
                   help="show the full traceback on errors (also: ROTORFAULT_DEBUG=1)")
    sub = p.add_subparsers(dest="command")

    s = sub.add_parser("simulate", help="simulate one record and write one Parquet row")
    s.add_argument("config", help="simulation config: a TOML path or a bundled name, e.g. examples/outer")
    s.add_argument("--out", required=True, help="output FILE.parquet")
    s.add_argument("--duration", type=float, help="record length in s (overrides measurement.duration_s)")
    s.add_argument("--seed", type=int, help="random seed (overrides seed)")
    s.add_argument("--set", action="append", default=[], metavar="dotted.key=value",
                   help="override any config value, e.g. --set operating.rpm=1500")
    s.set_defaults(func=_simulate)

    c = sub.add_parser("configs", help="list the bundled corpus configs (usable by name)")
    c.set_defaults(func=_configs)

    g = sub.add_parser("generate", help="generate a labelled corpus of windows (Parquet shards)")
    g.add_argument("config", help="corpus config: a TOML path or a bundled name (rotorfault configs), "
                                  "e.g. rig_25k6")
    g.add_argument("--out", required=True, help="output directory or fsspec URL")
    g.add_argument("--backend", choices=("local", "dask"), default="local",
                   help="local process pool, or Dask distributed workers")
    g.add_argument("--scheduler", metavar="ADDRESS", help="Dask scheduler (default: start a local cluster)")
    g.add_argument("--workers", type=_positive_int, help="worker processes (default: the cores this process may use)")
    g.add_argument("--resume", action="store_true", help="finish an interrupted corpus of the same config")
    g.add_argument("--overwrite", action="store_true", help="replace an existing corpus in --out")
    g.add_argument("--rig", help="rig preset name or RIG.toml (overrides rig)")
    g.add_argument("--bearing", metavar="PRESET|KEY=VALUE,...",
                   help="your bearing on the rig's structure: a rig preset's bearing, or its geometry as "
                        "[rig.bearing] keys, e.g. n_balls=8,ball_diameter_mm=6.75,pitch_diameter_mm=28.5 "
                        "(generate --dry-run prints its fault orders)")
    g.add_argument("--rpm", metavar="MIN:MAX", help="speed range in rpm")
    g.add_argument("--load-n", metavar="MIN:MAX", help="radial load range in N")
    g.add_argument("--fs", type=float, metavar="HZ", help="output sampling rate")
    g.add_argument("--classes", help="comma-separated classes, e.g. normal,inner,outer,inner+outer")
    g.add_argument("--windows", type=_positive_int, help="total windows, split over the classes by their weights")
    g.add_argument("--window-length", type=_positive_int, help="samples per window (replaces window.revolutions)")
    g.add_argument("--window-revolutions", type=_positive_float, metavar="R",
                   help="windows of R shaft revolutions at each run's speed, no overlap (replaces "
                        "window.length): the same order resolution at every speed")
    g.add_argument("--seed", type=int, help="corpus seed")
    g.add_argument("--calibrate", metavar="HEALTHY",
                   help="healthy recordings of the target machine (an imported corpus folder, or a rig "
                        "manifest .toml): the noise floor's level and shape, its resonances, the 1x and "
                        "electrical lines are estimated from them and the corpus is drawn around them")
    g.add_argument("--no-progress", action="store_true", help="no progress bar")
    g.add_argument("--dry-run", action="store_true",
                   help="validate and draw the plan, print what it would make (windows, simulated time, disk, "
                        "memory), write nothing")
    g.set_defaults(func=_generate)

    i = sub.add_parser("info", help="summarise a corpus directory")
    i.add_argument("corpus")
    i.add_argument("--no-verify", action="store_true", help="skip checking the shards' sha256")
    i.set_defaults(func=_info)

    eh = sub.add_parser("export-hub", help="lay a corpus out for the Hugging Face Hub in a new folder: README.md "
                                           "(the dataset card), the manifest, and the shards under data/")
    eh.add_argument("corpus")
    eh.add_argument("dest", help="a new (or empty) folder")
    eh.add_argument("--copy", action="store_true", help="copy the shards (default: hard links where possible)")
    eh.set_defaults(func=_export_hub)

    pl = sub.add_parser("plot", help="per class: waveform, spectrum and envelope spectrum (PNG)")
    pl.add_argument("input", help="corpus directory or a record .parquet from simulate")
    pl.add_argument("--out", required=True, help="output directory for PNG files")
    pl.add_argument("--channel", help="channel to plot (default: the first)")
    pl.add_argument("--compare", metavar="CORPUS",
                    help="another corpus (e.g. imported real recordings): per shared label, both side by side")
    pl.add_argument("--compare-channel", help="channel of the --compare corpus (default: its first)")
    pl.set_defaults(func=_plot)

    im = sub.add_parser("import-rig", help="import real recordings described by a rig manifest")
    im.add_argument("manifest", help="rig manifest (TOML)")
    im.add_argument("--out", required=True, help="output corpus directory")
    im.add_argument("--fs", type=float, metavar="HZ", help="resample to this rate (polyphase, anti-aliased)")
    im.add_argument("--window", type=_positive_int, help="samples per window (default 4096)")
    im.add_argument("--hop", type=_positive_int, help="hop between windows (default: the window, no overlap)")
    im.add_argument("--window-revolutions", type=_positive_float, metavar="R",
                    help="instead of --window: windows of R shaft revolutions at each recording's (estimated) "
                         "speed, so that slow recordings get longer windows rather than coarser orders")
    im.add_argument("--hop-revolutions", type=_positive_float, metavar="R",
                    help="hop between windows in revolutions (default: --window-revolutions, no overlap)")
    im.add_argument("--units", choices=UNITS, default="m/s2", help="output units (default m/s2)")
    im.add_argument("--overwrite", action="store_true", help="replace an existing corpus in --out")
    im.add_argument("--no-progress", action="store_true", help="no progress bar (default: one on a terminal)")
    im.add_argument("--speed", choices=("estimate", "exact"), default="estimate",
                    help="estimate (default): find each recording's shaft speed from its vibration, near the "
                         "manifest's rpm; exact: the manifest's rpm is the shaft's (a tachometer)")
    im.add_argument("--speed-tolerance", type=float, default=0.15, metavar="FRACTION",
                    help="search the shaft speed within this fraction of the nominal rpm (default 0.15)")
    im.set_defaults(func=_import_rig)

    mm = sub.add_parser("make-manifest", help="write a rig manifest for a published data set layout")
    mm.add_argument("recipe", choices=("cwru", "cwru48k", "mfpt", "femto", "xjtu"))
    mm.add_argument("root", help="folder in the data set's published layout")
    mm.add_argument("--out", required=True, help="manifest file to write (TOML)")
    mm.set_defaults(func=_make_manifest)

    t = sub.add_parser("train", help="train a diagnoser on a synthetic corpus")
    t.add_argument("corpus", help="synthetic corpus directory")
    t.add_argument("--out", required=True, help="run directory (model.pt, config.json, curves, log)")
    t.add_argument("--input", choices=("time", "order_envelope"), default="order_envelope",
                   help="order_envelope (default: speed- and rate-independent, the input that "
                        "transfers to real rigs) or time (windows at the corpus rate)")
    t.add_argument("--labels", default="location",
                   help="label mapping: full, location (default: misalignment folded into the bearing "
                        "label), binary or a=b,c=d")
    t.add_argument("--channel", help="channel to train on (default: the corpus's first)")
    t.add_argument("--epochs", type=_positive_int, default=15, help="training epochs (default 15)")
    t.add_argument("--seed", type=int, default=0, help="seed of the split, initialisation and batches (default 0)")
    t.add_argument("--val", help="synthetic validation corpus of the same bearing for model selection (default: "
                   "held-out runs; another bearing cannot rank an order-envelope model's epochs, and train says so)")
    t.add_argument("--snapshot-fraction", type=_fraction, default=None,
                   help="share of the training windows cut into short snapshots (0.05-0.5 s) joined in a random "
                        "order, as run-to-failure recordings are imported (order_envelope input; default 0.5, "
                        "which also helped on continuous recordings at 10 000 windows; 0: off)")
    t.add_argument("--speed-jitter", type=_jitter, default=None, metavar="FRACTION",
                   help="the order_envelope model is told a shaft speed off by up to this fraction, drawn per window "
                        "(default 0.02: a tacholess estimate's residual). Where the recordings to diagnose carry no "
                        "speed of their own (0.1 s snapshots: the estimate is unsure and the nominal is kept) and the "
                        "nominal may be off, 0.1 held FEMTO at 0.925-1.000 from 3 to 10 %% of speed error and 0.972 at the "
                        "speed told, where 0.02 fell from 0.972 to 0.67-0.86 (docs/SIM2REAL.md, rounds 30-31)")
    t.add_argument("--overwrite", action="store_true",
                   help="replace an earlier training run in OUT (only once the new one is complete)")
    t.add_argument("--members", type=_positive_int, default=None,
                   help="train N models (seeds SEED..SEED+N-1) saved as one ensemble that averages their class "
                        "probabilities: steadier calls on healthy recordings, N times the training time (default 3; "
                        "1: one model)")
    t.add_argument("--transform", type=_option, action="append", default=[], metavar="KEY=VALUE",
                   help="an option of the input transform over its default, saved with the model (repeatable; "
                        "VALUE read as --set reads it: true, 3, [500, 8000]), e.g. fast_length=true")
    t.add_argument("--no-verify", action="store_true",
                   help="skip checking the shards' sha256 against the manifest (faster, no corruption check)")
    t.set_defaults(func=_train)

    e = sub.add_parser("evaluate", help="evaluate a trained diagnoser on a corpus (synthetic or real)")
    e.add_argument("run", help="run directory written by train")
    e.add_argument("data", help="corpus directory (generate or import-rig)")
    e.add_argument("--out", help="REPORT.json (a confusion-matrix PNG is written beside it)")
    e.add_argument("--channel", help="channel of DATA to use (default: the model's, else the first)")
    from rotorfault.models.metrics import FALSE_ALARM_RATE, RECORDING_ALARM_RATE

    e.add_argument("--false-alarm-rate", type=_probability, metavar="A", default=FALSE_ALARM_RATE,
                   help="the alarm threshold: a window's most probable fault is called at the probability that "
                        "calls this share of featureless windows (white noise shaped as the data's) faulty, "
                        f"else normal (default {FALSE_ALARM_RATE}; lower: fewer false alarms, weak faults missed; "
                        "a two-class model surer of noise than that gets one below 0.5)")
    e.add_argument("--fault-threshold", type=_probability, metavar="P",
                   help="a fixed alarm threshold instead: a fault called only at probability >= P (a two-class "
                        "model's fault at >= P also below 0.5)")
    e.add_argument("--most-probable", action="store_true",
                   help="no alarm threshold: each window its most probable class, fault or not")
    e.add_argument("--recording-alarm-rate", type=_probability, metavar="B", default=RECORDING_ALARM_RATE,
                   help="with --false-alarm-rate: also hold to B the chance that a featureless recording has "
                        "more than 5 %% of its windows called faulty; each recording's windows are called at "
                        "the per-window rate its window count allows (at most A), so short recordings get "
                        f"stricter thresholds (default {RECORDING_ALARM_RATE}; docs/SIM2REAL.md, round 33)")
    e.add_argument("--window-alarm-only", action="store_true",
                   help="hold only the per-window false-alarm rate, whatever a recording's length (before round 33)")
    e.add_argument("--no-recording-gate", action="store_true",
                   help="with --recording-alarm-rate: call each window at its recording's threshold even where "
                        "the recording as a whole stands no higher than as many featureless windows in all but B "
                        "of draws (by default all its windows are called normal there; round 35)")
    e.add_argument("--no-progress", action="store_true", help="no progress bar (default: one on a terminal)")
    e.add_argument("--no-verify", action="store_true",
                   help="skip checking the shards' sha256 against the manifest (faster, no corruption check)")
    e.set_defaults(func=_evaluate)

    q = sub.add_parser("quickstart", help="generate a small corpus, train, evaluate (the main job, end to end)")
    q.add_argument("--out", default="quickstart", help="working directory (default ./quickstart)")
    q.add_argument("--real", help="also evaluate on this real corpus directory or rig manifest (TOML)")
    q.add_argument("--workers", type=_positive_int, help="worker processes (default: the cores this process may use)")
    q.add_argument("--epochs", type=_positive_int, default=12, help="training epochs (default 12)")
    q.set_defaults(func=_quickstart)

    bf = sub.add_parser("bench-features", help="classic features + simple classifier vs the CNN, synthetic -> real")
    bf.add_argument("corpus", help="synthetic training corpus")
    bf.add_argument("data", help="evaluation corpus (e.g. imported real recordings)")
    bf.add_argument("--labels", default="location", help="label mapping (default location)")
    bf.add_argument("--run", help="a trained CNN run to put side by side")
    bf.add_argument("--out", help="also write the table to this Markdown file (replaces only a table of ours)")
    bf.set_defaults(func=_bench_features)

    sg = sub.add_parser("signatures", help="per recording: which fault lines its envelope spectrum shows, vs its label")
    sg.add_argument("data", help="labelled corpus directory (import-rig or generate)")
    sg.add_argument("--labels", default="location", help="label mapping (default location)")
    sg.add_argument("--threshold", type=float, default=3.0,
                    help="a line counts when it is this many times its neighbourhood (default 3)")
    sg.add_argument("--channel", help="channel of DATA (default: the first)")
    sg.add_argument("--out", help="REPORT.json")
    sg.add_argument("--per-window", action="store_true",
                    help="read each window by itself (what a per-window diagnoser sees) instead of each recording")
    sg.add_argument("--window-revolutions", type=float,
                    help="with --per-window: re-cut the recordings into windows of this many shaft revolutions")
    sg.add_argument("--no-progress", action="store_true", help="no progress bar (default: one on a terminal)")
    sg.set_defaults(func=_signatures)

    r = sub.add_parser("rigs", help="list the rig presets with their characteristic orders")
    r.set_defaults(func=_rigs)
    return p


def _simulate(args) -> int:
    from rotorfault import api

    t0 = time.perf_counter()
    record = api.simulate(args.config, seed=args.seed, duration_s=args.duration, set=args.set, out=args.out)
    wall = time.perf_counter() - t0
    n = len(next(iter(record.channels.values())))
    print(f"{args.out}: label={record.meta['label']} {n} samples at {record.fs:g} Hz, "
          f"{len(record.channels)} channels, {wall:.1f} s wall")
    return 0


def _positive_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}") from None
    if not 0 < v < float("inf"):
        raise argparse.ArgumentTypeError(f"expected a positive finite number, got {text}")
    return v


def _number_in(noun: str, low: float, high: float, closed: str = "[]"):
    """argparse type: a number between ``low`` and ``high``, each end included where ``closed`` has its
    bracket ("[]", "[)", "()"); NaN is refused with the rest."""
    interval = f"{'[' if closed[0] == '[' else '('}{low:g}, {high:g}{']' if closed[1] == ']' else ')'}"

    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a {noun} in {interval}, got {text!r}") from None
        above = low <= v if closed[0] == "[" else low < v
        below = v <= high if closed[1] == "]" else v < high
        if not (above and below):
            raise argparse.ArgumentTypeError(f"expected a {noun} in {interval}, got {text}")
        return v

    return parse


_fraction = _number_in("number", 0, 1)
_jitter = _number_in("fraction", 0, 0.5, "[)")  # train's own check on speed_jitter, said as a flag's
_probability = _number_in("probability", 0, 1, "()")


def _option(text: str) -> tuple[str, object]:
    """argparse type: KEY=VALUE, the value read as ``--set`` reads its values (a TOML literal: true, 3,
    [500, 8000]; else the text)."""
    from rotorfault.generator.config import literal

    key, sep, value = text.partition("=")
    if not sep or not key.strip():
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE, got {text!r}")
    return key.strip(), literal(value)


def _positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {v}")
    return v


def _configs(args) -> int:
    from rotorfault import api

    for name in api.bundled_configs():
        first = next((ln.lstrip("# ").strip() for ln in api.config_path(name).read_text().splitlines()
                      if ln.startswith("#")), "")
        print(f"{name:16s} {first}")
    print("examples (simulate): " + ", ".join(f"examples/{p.stem}" for p in
                                               sorted((api.config_path("quickstart").parent / "examples").glob("*.toml"))))
    return 0


def _generate(args) -> int:
    from contextlib import nullcontext

    from rotorfault.generator.processes import WorkerPool, usable_cores

    if args.seed is not None and args.seed < 0:
        raise ValueError("--seed must be >= 0")
    # the workers start first, so that their interpreter start and imports overlap the plan's;
    # a bad config or output still ends the command with its one-line error (an unused pool is
    # shut down on the way out, within about a second of its start)
    local = args.backend == "local" and not args.dry_run
    with WorkerPool(args.workers or usable_cores()) if local else nullcontext() as pool:
        return _generate_with(args, pool)


def _generate_with(args, pool) -> int:
    from rotorfault import api

    cal = None
    if args.calibrate:
        cal = api.calibrate(args.calibrate)
        res = ", ".join(f"{h:.0f} Hz (Q {q:.0f})" for h, q in zip(cal.resonances_hz, cal.resonance_q)) or "none"
        print(f"calibrated to {cal.recordings} healthy recordings ({cal.windows} windows): floor "
              f"{cal.rms_ms2:.3g} m/s2 RMS, resonances {res}, 1x {cal.shaft_1x_ms2:.3g} m/s2, "
              + (f"{cal.line_hz:g} Hz line {cal.line_ms2:.3g} m/s2" if cal.line_hz else "no electrical line"))
    # validates everything before any output
    plan = api.plan(args.config, calibrate=cal, rig=args.rig, bearing=args.bearing, rpm=args.rpm,
                    load_n=args.load_n, fs=args.fs, classes=args.classes, windows=args.windows,
                    window_length=args.window_length,
                    window_revolutions=args.window_revolutions, seed=args.seed)
    for w in plan.warnings:
        print(f"rotorfault generate: warning: {w}", file=sys.stderr)
    if args.dry_run:
        print(_plan_text(plan))
        return 0
    summary = api.generate(plan, args.out, workers=args.workers, resume=args.resume,
                           overwrite=args.overwrite, progress=not args.no_progress, backend=args.backend,
                           scheduler=args.scheduler, pool=pool)
    print(summary.text())
    return 0


def _plan_text(plan) -> str:
    """What a corpus would be, before anything is simulated (``generate --dry-run``)."""
    from collections import Counter

    from rotorfault.generator.corpus import estimated_corpus_bytes
    from rotorfault.generator.sampling import worker_memory_bytes

    runs = plan.runs
    fs = runs[0].measurement.fs
    lengths = [r.window_length for r in runs]
    simulated = sum(r.spec.solver.duration + r.spec.solver.transient for r in runs)
    rpm = [r.spec.operating.rpm for r in runs]
    labels = Counter()
    for r in runs:
        labels[r.label] += r.n_windows
    windows = (f"  windows {min(lengths)}-{max(lengths)} samples at {fs:g} Hz "
               f"({min(lengths) / fs:.3g}-{max(lengths) / fs:.3g} s), {min(rpm):.0f}-{max(rpm):.0f} rpm")
    cost = (f"  {simulated:.0f} s to simulate in all (transients included); about "
            f"{estimated_corpus_bytes(plan) / 1e6:.0f} MB on disk; up to "
            f"{max(worker_memory_bytes(r) for r in runs) / 2**30:.2f} GiB per worker")
    lines = [f"plan: {plan.n_windows} windows from {len(runs)} runs in {plan.n_shards} shards, nothing written",
             windows, cost, _bearing_text(runs[0].spec.rig.bearings[0])]
    lines += [f"  {lab:32s} {n:8d} windows" for lab, n in sorted(labels.items())]
    return "\n".join(lines)


def _bearing_text(g) -> str:
    """A bearing's geometry and its fault orders, to check against the maker's data sheet."""
    o = g.characteristic_orders()
    from rotorfault.generator.rig import HERTZ_ROLLER

    return (f"  bearing {g.n_balls} {'rollers' if g.hertz_exponent == HERTZ_ROLLER else 'balls'} of "
            f"{g.ball_diameter * 1e3:.3g} mm on a {g.pitch_diameter * 1e3:.4g} mm pitch, contact "
            f"{math.degrees(g.contact_angle):.3g} deg: BPFO {o['bpfo']:.3f}, BPFI {o['bpfi']:.3f}, "
            f"BSF {o['bsf']:.3f}, FTF {o['ftf']:.4f} x shaft")


def _train(args) -> int:
    from rotorfault.api import train

    train(args.corpus, args.out, input_kind=args.input, labels=args.labels, channel=args.channel,
          epochs=args.epochs, seed=args.seed, val_corpus=args.val, verify=not args.no_verify, overwrite=args.overwrite,
          **({} if args.snapshot_fraction is None else {"snapshot_fraction": args.snapshot_fraction}),
          **({} if args.members is None else {"members": args.members}),
          **({} if args.speed_jitter is None else {"speed_jitter": args.speed_jitter}),
          **({"transform": dict(args.transform)} if args.transform else {}))
    return 0


def _evaluate(args) -> int:
    from rotorfault.api import evaluate

    r = evaluate(args.run, args.data, args.out, channel=args.channel, verify=not args.no_verify,
                 progress=_bars(args), fault_threshold=None if args.most_probable else args.fault_threshold,
                 false_alarm_rate=None if args.most_probable else args.false_alarm_rate,
                 recording_alarm_rate=None if args.window_alarm_only else args.recording_alarm_rate,
                 recording_gate=not args.no_recording_gate)
    print(_report_text(r))
    return 0


def _report_text(r: dict) -> str:
    from rotorfault.models.evaluate import lone_fault

    lines = [f"{r['data']} ({r['origin']}, {r['windows']} windows, channel {r['channel']}, input {r['input']}):",
             (f"  balanced accuracy {r['balanced_accuracy']:.3f}   macro-F1 {r['macro_f1']:.3f}   "
             f"per-recording majority vote: accuracy {r['per_recording'].get('accuracy', float('nan')):.3f} "
             f"over {r['per_recording']['recordings']} recordings")]
    for c, rec in r["per_class_recall"].items():
        lines.append(f"  recall {c:28s} {rec:.3f}  ({r['windows_per_class'][c]} windows)")
    rate, threshold = r.get("false_alarm_rate"), r.get("fault_threshold")
    if threshold is not None:
        why = f" (calls {rate:g} of featureless windows faulty)" if rate is not None else ""
        if not threshold:
            lines.append(f"  alarm threshold: none needed, the model calls under {rate:g} of featureless windows faulty")
        elif threshold < 0.5 and lone_fault(r["classes"]) is not None:
            lines.append(f"  alarm threshold: the fault called at probability >= {threshold:.3f}{why}, also where "
                         "normal is a little more probable")
        else:
            lines.append(f"  alarm threshold: a fault called only at probability >= {threshold:.3f}{why}, else normal")
    per = r.get("recording_thresholds")
    if per:
        ts = [row["threshold"] for row in per.values()]
        ws = [row["window_rate"] for row in per.values()]
        held = (f"thresholds {min(ts):.3f}-{max(ts):.3f}" if max(ts) > 0 else
                "none needed at any of them")
        lines.append(f"  per recording (at most {r['recording_alarm_rate']:g} of featureless recordings over 5 % "
                     f"faulty): window rates {min(ws):.4f}-{max(ws):.4f}, {held}")
        gated = [rec for rec, row in per.items() if row.get("gated")]
        if r.get("recording_gate"):
            out = sum(bool(row.get("stands_out")) for row in per.values())
            lines.append(f"  recording gate: {len(gated)} of {len(per)} recordings stand no higher as a whole than "
                         f"featureless ones, all their windows called normal"
                         + (f" ({', '.join(gated[:3])}{', ...' if len(gated) > 3 else ''})" if gated else "")
                         + f"; {out} stand far out, their windows called at the window-level threshold")
    h = r.get("healthy_recordings")
    if h:
        over = h["over_limit"]
        lines.append(f"  healthy recordings: {h['recordings']}, {len(over)} with over {h['share_limit']:.0%} of their "
                     f"windows called faulty (worst {h['worst_share']:.1%}, mean {h['mean_share']:.1%})"
                     + (f": {', '.join(map(str, over[:3]))}{', ...' if len(over) > 3 else ''}" if over else ""))
    if r.get("reframed_to_samples"):
        n = r["reframed_to_samples"]
        n = f"{n[0]}-{n[1]}" if isinstance(n, list) else n
        lines.append(f"  windows re-cut to {n} samples, the training windows' duration or revolutions")
    lines += [f"  warning: {w}" for w in r.get("warnings", [])]
    for lab, u in r["unpredictable_labels"].items():
        lines.append(f"  not predictable by this model: {lab} ({u['windows']} windows), predicted as {u['predicted_as']}")
    if r.get("origin") == "real":
        lines += _recording_lines(r["per_recording"])
    return "\n".join(lines)


def _recording_lines(per: dict, most: int = 60) -> list[str]:
    """Real recordings one per line (each recording's vote, the share of its windows behind it and its
    mean probability): every one up to ``most`` recordings, beyond that the missed ones only."""
    votes = per.get("votes", []) + per.get("unscored", [])
    shown = votes if len(votes) <= most else [v for v in votes if v["vote"] != v["label"]][:most]
    if not shown:
        return [f"  all {len(votes)} recordings voted their label"]
    width = min(max(len(str(v["recording"])) for v in shown), 70)
    head = ("  per recording (the vote of its windows, their share, the vote's mean probability):"
            if len(shown) == len(votes) else
            f"  the {len(shown)} of {len(votes)} recordings whose vote is not their label:")
    out = [head]
    for v in shown:
        n = sum(v["predicted"].values())
        mark = "  " if v["vote"] == v["label"] else "x "
        name = str(v["recording"])
        name = name if len(name) <= width else "..." + name[-(width - 3):]
        p = v.get("mean_probability", {}).get(v["vote"])
        out.append(f"    {mark}{name:{width}s}  {v['label']:>12s} -> {v['vote']:12s} {v['predicted'].get(v['vote'], 0):>4d}/{n:<4d}"
                   + (f" p {p:.2f}" if p is not None else ""))
    return out


def _quickstart(args) -> int:
    from rotorfault import api

    work = Path(args.out)
    work.mkdir(parents=True, exist_ok=True)
    config, _ = api.load_config("quickstart")
    print("1/4 generate the training corpus")
    print(api.generate(config, work / "corpus", workers=args.workers, overwrite=True).text())
    print("2/4 generate held-out synthetic runs (another seed)")
    print(api.generate(config, work / "heldout", workers=args.workers, overwrite=True,
                       seed=int(config.get("seed", 0)) + 1000, windows=300).text())
    print("3/4 train")
    api.train(work / "corpus", work / "run", epochs=args.epochs, overwrite=True)  # as its corpora: a rerun replaces them
    print("4/4 evaluate")
    print(_report_text(api.evaluate(work / "run", work / "heldout", work / "report_heldout.json")))
    if args.real:
        real = Path(args.real)
        if real.suffix == ".toml":
            api.import_rig(real, work / "real", overwrite=True)  # evaluate re-cuts to the training duration
            real = work / "real"
        print(_report_text(api.evaluate(work / "run", real, work / "report_real.json")))
    return 0


def _bench_features(args) -> int:
    from rotorfault.generator.output import OutputError, file_is_ours
    from rotorfault.models.features import bench_features

    out = Path(args.out) if args.out else None
    mark = "<!-- rotorfault bench-features -->"
    if out is not None:
        if not out.parent.is_dir():
            raise OutputError(f"--out folder does not exist: {out.parent}")
        if not file_is_ours(out, lambda p: p.read_text(errors="ignore").startswith(mark)):
            raise OutputError(f"{out} exists and is not a bench-features table of ours; refusing to replace it")
    print("bench-features: extracting features from both corpora and fitting the classifiers "
          "(about a minute per 10 000 windows)...", file=sys.stderr, flush=True)
    table = bench_features(args.corpus, args.data, labels=args.labels, run=args.run)
    print(table)
    if out is not None:
        from rotorfault.generator.storage import replace_atomic

        replace_atomic(out, (mark + "\n" + table + "\n").encode())
    return 0


def _signatures(args) -> int:
    from rotorfault.api import signatures
    from rotorfault.generator.output import file_is_ours
    from rotorfault.generator.storage import write_json_atomic
    from rotorfault.models.signatures import markdown, window_markdown

    if args.out and not Path(args.out).resolve().parent.is_dir():
        raise ValueError(f"--out folder does not exist: {Path(args.out).parent}")
    if args.out and not file_is_ours(Path(args.out), _signatures_report):  # before minutes of reading
        raise ValueError(f"{args.out} exists and is not a signatures report of ours; refusing to replace it")
    if args.window_revolutions is not None and not args.per_window:
        raise ValueError("--window-revolutions needs --per-window")
    report = signatures(args.data, labels=args.labels, threshold=args.threshold, channel=args.channel,
                        progress=_bars(args), per_window=args.per_window, revolutions=args.window_revolutions)
    print(window_markdown(report) if args.per_window else markdown(report))
    if args.out:
        write_json_atomic(report, args.out)
    return 0


def _signatures_report(path: Path) -> bool:
    """A ``file_is_ours`` check: a JSON report of ``signatures`` (per recording and per window alike)."""
    obj = json.loads(path.read_text())
    return isinstance(obj, dict) and {"threshold", "per_recording"} <= obj.keys()


def _bars(args) -> bool:
    """Progress bars: on where stderr is a terminal, off with --no-progress."""
    from rotorfault.generator.progress import interactive

    return interactive() and not getattr(args, "no_progress", False)


def _import_rig(args) -> int:
    from rotorfault.api import import_rig

    man = import_rig(args.manifest, args.out, fs=args.fs, window=args.window, hop=args.hop,
                     units=args.units, overwrite=args.overwrite, speed=args.speed,
                     speed_tolerance=args.speed_tolerance, window_revolutions=args.window_revolutions,
                     hop_revolutions=args.hop_revolutions, progress=_bars(args))
    print(f"{args.out}: {man['windows']} windows from {man['runs']} recordings/groups, "
          + ", ".join(f"{k} {v}" for k, v in man["labels"].items()))
    sp = man["speed"]
    print(f"  shaft speed: {sp['estimated']} estimated from the vibration, {sp['exact']} taken as exact, "
          f"{len(sp['unsure'])} unsure (nominal kept)"
          + (f": {', '.join(sp['unsure'][:5])}{' ...' if len(sp['unsure']) > 5 else ''}" if sp["unsure"] else ""))
    tracked = sp.get("tracked") or {}
    if tracked:
        print(f"  {len(tracked)} drifting (each window at its own speed): "
              + ", ".join(f"{g} {c:+.1%}" for g, c in list(tracked.items())[:5]) + (" ..." if len(tracked) > 5 else ""))
    return 0


def _make_manifest(args) -> int:
    from rotorfault.datasets.recipes import MANIFEST_HEADER, make_manifest
    from rotorfault.generator.output import file_is_ours
    from rotorfault.generator.storage import replace_atomic

    recipe, kw = args.recipe, {}
    if recipe == "cwru48k":
        recipe, kw = "cwru", {"rate_khz": 48}
    out = Path(args.out)
    if not out.parent.is_dir():
        raise ValueError(f"--out folder does not exist: {out.parent}")
    if not file_is_ours(out, lambda p: p.read_text().startswith(MANIFEST_HEADER)):
        raise ValueError(f"{out} exists and is not a manifest written by make-manifest; refusing to replace it")
    text = make_manifest(recipe, args.root, **kw)
    replace_atomic(out, text.encode())  # never half-written
    print(f"{out}: {text.count('[[recording]]')} recordings")
    return 0


def _info(args) -> int:
    from rotorfault.generator.inspect import corpus_info

    print(corpus_info(args.corpus, verify=not args.no_verify))
    return 0


def _export_hub(args) -> int:
    import rotorfault as rf

    dest = rf.export_hub(args.corpus, args.dest, copy_files=args.copy)
    print(f"{dest}: README.md (dataset card), _manifest.json and data/ (the shards); "
          f"datasets.load_dataset(\"{dest}\") reads it, and so does rotorfault")
    return 0


def _plot(args) -> int:
    from rotorfault.generator.plots import plot_classes

    for path in plot_classes(args.input, args.out, args.channel, args.compare, args.compare_channel):
        print(path)
    return 0


def _rigs(args) -> int:
    from rotorfault.generator.config import rig_from, rig_presets

    for name in rig_presets():
        rig = rig_from(name)
        orders = rig.bearings[0].characteristic_orders()
        print(f"{name:12s} " + " ".join(f"{k}={v:.4f}" for k, v in orders.items())
              + f"  housing {rig.rotor.housings[0].natural_frequency_hz:.0f} Hz")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
