"""Sim-to-real, measured: generate -> train (synthetic only) -> evaluate on real recordings.

For each target rig in ``ROTORFAULT_RIGDATA`` (default ``../shared/rigdata``): generate
the corpus of its config from a clean state, import the real recordings with the
published-layout recipe, train the CNN on the synthetic corpus (model selection on
held-out synthetic runs only), evaluate on the real data, and write a Markdown table
(rig, classes, input, balanced accuracy, macro-F1, per-recording majority vote) to
``benchmarks/results/sim2real.md``. No real label is used before scoring.

Run: python benchmarks/sim2real.py [--targets cwru12k,cwru48k,femto,mfpt,general]
     [--windows N] [--inputs time,order_envelope] [--epochs 15] [--seeds 0,1,2] [--work DIR]
     [--calibrate] [--snapshot-fraction F] [--corpus-seeds 0,1] [--results NAME] [--val-rig RIG]
     [--members N] [--config FILE] [--keep]
(the user route: --targets user_cwru12k,user_cwru48k,user_femto,user_mfpt; --keep reuses corpora and
finished models already in --work, so user_cwru48k can read user_cwru12k's, copied beside it)
Besides the main table: the envelope reading's score and the CNN's on the recordings whose
fault the reading sees, the same reading applied to each scored window by itself (what any
per-window diagnoser can be expected to see, on all recordings and on those the reading sees), false alarms on every healthy recording (at evaluate's cut and at four cut phases), balanced accuracy per speed,
and with --calibrate the same beside a corpus calibrated to half of the healthy recordings.
With several seeds, each (target, input) is trained once per seed on the same corpus and
the table gives the mean with the [min, max] over seeds: the spread is part of the result.
With --corpus-seeds, each corpus seed gets its own corpus and every training seed on it; the
"seeds" column then counts the trained models (corpora x seeds) and the spread covers both.
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import time
from pathlib import Path

from false_alarm_phases import alarm_shares, evaluate_threshold, phase_probabilities
from rotorfault.generator.storage import manifest_path
from rotorfault.models.train import MEMBERS

HERE = Path(__file__).resolve().parent
REPO = HERE.parent

# name: (config, overrides, real-data recipe, recipe kwargs, import kwargs, label mapping, real folder)
TARGETS = {
    "cwru12k": ("cwru_6205_12k.toml", {}, "cwru", {}, {}, "location", "CWRU"),
    "cwru48k": ("cwru_6205_48k.toml", {}, "cwru", {"rate_khz": 48}, {"window": 16384}, "location", "CWRU"),
    # the shipped FEMTO config with 0.1 s windows (one snapshot each). As shipped (session 14 on) it
    # is the general config aimed at FEMTO, whose runs are user_femto's: windows of 16 revolutions,
    # evaluate re-cutting the stitched snapshots of each run segment (20 x 0.1 s, in time order).
    # Before, it had 0.1 s windows and ranges of its own ("femto" and "femto_rev16" in rounds 3-8)
    "femto": ("femto_25k6.toml", {"window_length": 2560}, "femto", {}, {"window": 2560}, "binary", "FEMTO"),
    "mfpt": ("mfpt_48k8.toml", {}, "mfpt", {}, {"window": 16384}, "location", "MFPT"),
    "general": ("rig_25k6.toml", {"rig": "femto", "window_length": 2560, "rpm": "1400:1900"},
                "femto", {}, {"window": 2560}, "binary", "FEMTO"),
    # what a user gets (issue 13): the general config as shipped (windows of 16 revolutions), told
    # only the rig's bearing, speed range and classes; evaluate re-cuts the real windows to match
    "user_cwru12k": ("rig_25k6.toml", {"rig": "cwru_6205", "rpm": "1700:1800", "classes": "normal,inner,outer,ball"},
                     "cwru", {}, {}, "location", "CWRU"),
    # CWRU's 48 kHz records read by the same user's model: the corpus is user_cwru12k's, draw for
    # draw (same config, overrides and seed), so --keep with that corpus and model reuses both
    "user_cwru48k": ("rig_25k6.toml", {"rig": "cwru_6205", "rpm": "1700:1800", "classes": "normal,inner,outer,ball"},
                     "cwru", {"rate_khz": 48}, {}, "location", "CWRU"),
    "user_femto": ("rig_25k6.toml", {"rig": "femto", "rpm": "1400:1900", "classes": "normal,inner,outer,ball"},
                   "femto", {}, {"window": 2560}, "binary", "FEMTO"),
    "user_mfpt": ("rig_25k6.toml", {"rig": "mfpt", "rpm": "1450:1550", "classes": "inner,outer"},
                  "mfpt", {}, {"window": 16384}, "location", "MFPT"),
}


VAL_SEED = 9973  # --val-rig corpora (corpus seeds are small integers)
PHASES = (0.0, 0.25, 0.5, 0.75)  # first-window offsets (fractions of a window) for the false alarms


def main() -> None:
    import rotorfault as rf
    from rotorfault.datasets.recipes import make_manifest
    from rotorfault.datasets.rigdata import rigdata_root

    ap = argparse.ArgumentParser()
    ap.add_argument("--targets", default=",".join(TARGETS))
    ap.add_argument("--inputs", default="time,order_envelope")
    ap.add_argument("--windows", type=int, help="override every config's window count")
    ap.add_argument("--epochs", type=int, default=15)
    ap.add_argument("--seeds", default="0", help="training seeds, comma-separated")
    ap.add_argument("--corpus-seeds", default=None,
                    help="corpus seeds, comma-separated: one corpus of each target's config per seed (work dir "
                         "corpus_seedN), every training seed on each, the tables over all of them (default: one "
                         "corpus at the config's own seed). The spread from one corpus to the next is 0.03-0.08, "
                         "larger than from one training seed to the next; --calibrate uses the first")
    ap.add_argument("--work", default=str(REPO / "out" / "sim2real"))
    ap.add_argument("--keep", action="store_true",
                    help="reuse corpora and finished models (a run folder with its config.json) already in --work")
    ap.add_argument("--results", default="sim2real", help="name of the tables in benchmarks/results (.md, .json)")
    ap.add_argument("--snapshot-fraction", type=float, default=None,
                    help="train's snapshot_fraction (default: train's own, 0.5): the share of training windows "
                         "joined from short snapshots (docs/SIM2REAL.md, rounds 8 and 10)")
    ap.add_argument("--calibrate", action="store_true",
                    help="where the rig has healthy recordings: also train on a corpus calibrated to half of "
                         "them (generate --calibrate) and score both models on the other half and every fault")
    ap.add_argument("--val-rig", default=None,
                    help="select each model's epoch on a synthetic corpus of this other rig preset (train --val; "
                         "the target's speeds and classes, --val-windows windows) instead of held-out runs of its own")
    ap.add_argument("--val-windows", type=int, default=3000)
    ap.add_argument("--config", default=None,
                    help="generate every target's corpus from this config file instead of its own (the target's "
                         "overrides still apply): a variant of a shipped config, measured as a user would get it")
    ap.add_argument("--members", type=int, default=None,
                    help="train's members (default: train's own, 3): each model an ensemble of N seeds "
                         "(SEED..SEED+N-1), scored beside its members alone, its run folders named ..._membersN; "
                         "give --seeds N apart (0,3) for ensembles without a shared member")
    ap.add_argument("--speed-jitter", type=float, default=None,
                    help="train's speed_jitter (default: train's own, 0.02): the speed the model is told is off by up "
                         "to this fraction; its run folders named ..._jitterP (P in %%)")
    args = ap.parse_args()
    try:
        seeds = [int(x) for x in args.seeds.split(",")]
    except ValueError:
        raise SystemExit(f"--seeds must be comma-separated integers, got {args.seeds!r}") from None
    try:
        corpus_seeds = [None] if args.corpus_seeds is None else [int(x) for x in args.corpus_seeds.split(",")]
    except ValueError:
        raise SystemExit(f"--corpus-seeds must be comma-separated integers, got {args.corpus_seeds!r}") from None
    if args.snapshot_fraction is not None and not 0 <= args.snapshot_fraction <= 1:
        raise SystemExit(f"--snapshot-fraction must be in [0, 1], got {args.snapshot_fraction}")
    if args.config is not None and not Path(args.config).is_file():
        raise SystemExit(f"--config: no such file {args.config}")
    if args.members is not None and args.members < 1:
        raise SystemExit(f"--members must be >= 1, got {args.members}")
    train_kw = {} if args.snapshot_fraction is None else {"snapshot_fraction": args.snapshot_fraction}
    if args.members is not None:
        train_kw["members"] = args.members
    if args.speed_jitter is not None:
        if not 0 <= args.speed_jitter < 0.5:
            raise SystemExit(f"--speed-jitter must be in [0, 0.5), got {args.speed_jitter}")
        train_kw["speed_jitter"] = args.speed_jitter
    root = rigdata_root()
    if not (root / "MANIFEST.json").is_file():
        raise SystemExit(f"real rig data not found at {root}; set ROTORFAULT_RIGDATA")
    work = Path(args.work)
    rows, calibration_rows = [], []
    for name in args.targets.split(","):
        config, over, recipe, rkw, ikw, labels, folder = TARGETS[name]
        config_path = REPO / "configs" / config if args.config is None else Path(args.config).resolve()
        config = config_path.name
        d = work / name
        t0 = time.perf_counter()
        real = d / "real"
        if not (args.keep and manifest_path(real).exists()):
            d.mkdir(parents=True, exist_ok=True)
            (d / "rig.toml").write_text(make_manifest(recipe, root / folder, **rkw))
            rf.import_rig(d / "rig.toml", real, overwrite=True, **ikw)
        if args.val_rig is not None:
            val = d / f"val_{args.val_rig}"
            if not (args.keep and manifest_path(val).exists()):
                if val.exists():
                    shutil.rmtree(val)
                # its own seed: the training corpora's draws (speeds, severities, noise) on another bearing
                # would tie the selection to them
                rf.generate(config_path, val, windows=args.val_windows,
                            **{**over, "rig": args.val_rig, "seed": VAL_SEED})
            train_kw = {**train_kw, "val_corpus": val}
        first = None
        for cs in corpus_seeds:
            corpus = d / ("corpus" if cs is None else f"corpus_seed{cs}")
            first = first or corpus
            if not (args.keep and manifest_path(corpus).exists()):
                if corpus.exists():
                    shutil.rmtree(corpus)
                rf.generate(config_path, corpus, windows=args.windows, **over,
                            **({} if cs is None else {"seed": cs}))
            gen_s = time.perf_counter() - t0
            for inp in args.inputs.split(","):
                for seed in seeds:
                    tag = None if cs is None else f"{inp}_seed{seed}_corpus{cs}"
                    rows.append({**_train_and_score(name, config, corpus, real, d, inp, seed, labels, args.epochs,
                                                    gen_s, run_tag=tag, train_kw=train_kw, keep=args.keep),
                                 "corpus_seed": cs})
                    print(json.dumps(rows[-1]))
            t0 = time.perf_counter()
        corpus = first
        real_man = json.loads(manifest_path(real).read_text())
        if args.calibrate and "normal" in real_man["labels"]:
            held, evaluated = _split_for_calibration(real, d)
            cal_corpus = d / "corpus_calibrated"
            if not (args.keep and manifest_path(cal_corpus).exists()):
                if cal_corpus.exists():
                    shutil.rmtree(cal_corpus)
                # as a user would: a calibration is at the healthy recordings' rate, so where the
                # config's differs (the general config at 25.6 kHz, CWRU at 12 kHz) generate at theirs
                real_fs = real_man.get("fs_hz")
                cal_over = dict(over)
                if isinstance(real_fs, (int, float)) and "fs" not in cal_over:
                    cal_over["fs"] = float(real_fs)
                rf.generate(config_path, cal_corpus, calibrate=held, windows=args.windows, **cal_over)
            for inp in args.inputs.split(","):
                for seed in seeds:
                    for tag, c in (("uncalibrated", corpus), ("calibrated", cal_corpus)):
                        row = _train_and_score(name, config, c, evaluated, d, inp, seed, labels, args.epochs, 0.0,
                                               run_tag=f"{tag}_{inp}_seed{seed}", train_kw=train_kw,
                                               reading_name="reading_evaluated", keep=args.keep)
                        calibration_rows.append({**row, "calibration": tag})
                        print(json.dumps(calibration_rows[-1]))
    table = _markdown(rows) + ("\n\n" + _calibration_markdown(calibration_rows) if calibration_rows else "")
    out = HERE / "results"
    out.mkdir(exist_ok=True)
    (out / f"{args.results}.md").write_text(table + "\n")
    (out / f"{args.results}.json").write_text(json.dumps(rows + calibration_rows, indent=2) + "\n")
    print(table)


def _split_for_calibration(real: Path, d: Path) -> tuple[Path, Path]:
    """Two disjoint corpora from the real one: healthy windows to calibrate on, and all the rest
    to score. With several healthy recordings, every other one (by name) calibrates; with one,
    the first half of its windows does."""
    import numpy as np
    import pyarrow as pa
    import pyarrow.parquet as pq
    from rotorfault.generator.storage import sha256_file, write_atomic, write_json_atomic

    man = json.loads(manifest_path(real).read_text())
    t = pa.concat_tables([pq.read_table(real / s["file"]) for s in man["shards"]])
    runs = t.column("run_id").to_numpy(zero_copy_only=False)
    labels = t.column("label").to_numpy(zero_copy_only=False)
    index = t.column("window_index").to_numpy()
    healthy = sorted(set(runs[labels == "normal"]))
    if len(healthy) >= 2:
        held = np.isin(runs, healthy[::2])
    else:
        n = index[runs == healthy[0]].max() + 1
        held = (runs == healthy[0]) & (index < n // 2)
    out = []
    for name, mask in (("calibration_healthy", held), ("evaluated", ~held)):
        folder = d / name
        if folder.exists():
            shutil.rmtree(folder)
        folder.mkdir(parents=True)
        part = t.filter(pa.array(mask))
        write_atomic(part, folder / "part-00000.parquet", row_group_size=64)
        sub = part.column("label").to_numpy(zero_copy_only=False)
        write_json_atomic({**man, "windows": part.num_rows, "runs": len(set(part.column("run_id").to_pylist())),
                           "labels": {lab: int((sub == lab).sum()) for lab in sorted(set(sub))},
                           "shards": [{"file": "part-00000.parquet", "rows": part.num_rows,
                                       "runs": len(set(part.column("run_id").to_pylist())),
                                       "sha256": sha256_file(folder / "part-00000.parquet")}]},
                          folder / "_manifest.json")
        out.append(folder)
    return out[0], out[1]


def _calibration_markdown(rows) -> str:
    """With and without --calibrate, on the same disjoint evaluation windows."""
    lines = [("With `--calibrate` (half of the healthy recordings, or the first half of the only one, calibrate; "
             "both models are scored on everything else; mean over seeds):"), "",
             ("| rig | input | corpus | balanced accuracy | bal. acc. where the reading sees | false alarms (share of "
             "healthy windows called faulty, per recording) |"), "|---|---|---|---|---|---|"]
    groups: dict = {}
    for r in rows:
        groups.setdefault((r["target"], r["input"], r["calibration"]), []).append(r)
    for (target, inp, tag), rs in groups.items():
        ba = sum(x["balanced_accuracy"] for x in rs) / len(rs)
        seen = sum(x["balanced_accuracy_where_reading_sees"] for x in rs) / len(rs)
        fa = ", ".join(f"{sum(x['false_alarms'][j]['called_faulty'] for x in rs) / len(rs):.1%}"
                       for j in range(len(rs[0]["false_alarms"])))
        lines.append(f"| {target} | {inp} | {tag} | {ba:.3f} | {seen:.3f} | {fa} |")
    return "\n".join(lines)


def _train_and_score(name, config, corpus, real, d, inp, seed, labels, epochs, gen_s, run_tag=None,
                     train_kw=None, reading_name="reading", keep=False) -> dict:
    """Train one model (synthetic only; ``train_kw``: more of train's options), then score it on the
    real corpus (whose envelope reading is kept as ``d / reading_name``.json). ``keep``: a finished
    model already in its folder is scored as it is (train writes the folder whole or not at all)."""
    import rotorfault as rf

    t1 = time.perf_counter()
    tag = run_tag or (inp if seed == 0 else f"{inp}_seed{seed}")
    members = (train_kw or {}).get("members", MEMBERS)
    if members > 1:
        tag += f"_members{members}"
    if "speed_jitter" in (train_kw or {}):
        tag += f"_jitter{100 * train_kw['speed_jitter']:g}"
    done = d / f"run_{tag}" / "config.json"
    if keep and done.is_file():
        cfg = json.loads(done.read_text())
    else:
        cfg = rf.train(corpus, d / f"run_{tag}", input_kind=inp, labels=labels, epochs=epochs, seed=seed, log=None,
                       overwrite=True, **(train_kw or {}))  # without --keep a run is trained anew
    r = rf.evaluate(d / f"run_{tag}", real, d / f"report_{tag}.json")
    reading = _reading(real, labels, d, reading_name)
    phases = _phase_alarms(d / f"run_{tag}", real, r)
    # the same reading on each window the model was scored on (re-cut as evaluate cut them)
    revs = cfg.get("window_revolutions") if r.get("reframed_to_samples") is not None else None
    per_window = _reading(real, labels, d, reading_name, per_window=True, revolutions=revs)
    tables = _window_tables(r, reading, real)
    for h in tables["false_alarms"]:  # evaluate's cut is phase 0 of these
        h["called_faulty_phases"] = phases.get(h["recording"])
    alone = {} if members == 1 else {"members_alone": members_alone(d / f"run_{tag}", real, reading)}
    return {"target": name, "config": config, "classes": cfg["classes"], "input": inp, "seed": seed,
            "members": members, **alone, **tables, **_window_reading_scores(per_window, reading),
            "train_s": cfg.get("train_s"),
            "real_windows": r["windows_scored"], "balanced_accuracy": r["balanced_accuracy"],
            "macro_f1": r["macro_f1"], "per_class_recall": r["per_class_recall"],
            "recording_accuracy": r["per_recording"].get("accuracy"),
            "recordings": r["per_recording"].get("recordings"),
            "heldout_synthetic": cfg["heldout_balanced_accuracy"],
            "generate_s": gen_s, "train_eval_s": time.perf_counter() - t1}


def members_alone(run: Path, real: Path, reading: dict) -> list[dict]:
    """Each member of the ensemble ``run`` scored by itself, as a run of its own seed would be (a
    member is that run, weight for weight): balanced accuracy and false alarms per healthy
    recording, at evaluate's cut and over PHASES. The single-member runs are kept beside ``run``."""
    import rotorfault as rf
    from rotorfault.models.train import save_member

    n = json.loads((run / "config.json").read_text())["members"]
    out = []
    for i in range(n):
        one = run.parent / f"{run.name}_member{i}"
        seed = save_member(run, i, one)["seed"]
        r = rf.evaluate(one, real)
        phases = _phase_alarms(one, real, r)
        alarms = _window_tables(r, reading, real)["false_alarms"]
        for h in alarms:
            h["called_faulty_phases"] = phases.get(h["recording"])
        out.append({"seed": seed, "balanced_accuracy": r["balanced_accuracy"], "false_alarms": alarms})
    return out


def _phase_alarms(run: Path, real: Path, report: dict | None = None) -> dict:
    """{healthy recording: share of windows called faulty at each of PHASES} (false_alarm_phases.py):
    the false alarms with the windows cut from other starting points, not only evaluate's, each cut
    called as evaluate calls a recording of its windows (``report``, evaluate's: its rates, gate and
    window counts; a recording's threshold and gate follow its window count and mean at that cut, and at
    evaluate's own cut are its report's), its fixed threshold where it had one; None: the most probable
    class."""
    from rotorfault.models.train import load_model

    model, cfg = load_model(run)
    classes, probabilities = phase_probabilities(model, cfg, real, list(PHASES))
    if "normal" not in classes:
        return {}
    if report is None:
        return alarm_shares(classes, probabilities)
    if not report.get("recording_thresholds"):  # one threshold for every window (or None)
        return alarm_shares(classes, probabilities, report.get("fault_threshold"))
    counts = {rec: row["windows"] for rec, row in report["recording_thresholds"].items()}
    calls = evaluate_threshold(model, cfg, real, report["false_alarm_rate"], report["recording_alarm_rate"],
                               gate=bool(report.get("recording_gate")), counts=counts)
    return alarm_shares(classes, probabilities, *calls)


def _reading(real: Path, labels: str, d: Path, name: str = "reading", per_window: bool = False,
             revolutions=None) -> dict:
    """The envelope reading (label-blind, ``rotorfault signatures``) of every real recording, or
    with ``per_window`` of every window by itself at the windows a model is scored on (re-cut to
    ``revolutions``); computed once per target and kind, kept beside the corpus."""
    import rotorfault as rf

    suffix = "" if not per_window else "_per_window" + ("" if revolutions is None else f"_rev{float(revolutions):g}")
    cache = d / f"{name}{suffix}.json"
    if cache.exists() and cache.stat().st_mtime >= manifest_path(real).stat().st_mtime:
        return json.loads(cache.read_text())
    rep = rf.signatures(real, labels=labels, per_window=per_window, revolutions=revolutions)
    cache.write_text(json.dumps(rep, indent=2) + "\n")
    return rep


def _seen(reading: dict) -> set:
    """The recordings whose label the recording-level reading sees."""
    return {r["recording"] for r in reading["per_recording"] if r["verdict"] == r["label"]}


def _window_reading_scores(per_window: dict, reading: dict) -> dict:
    """The per-window reading's balanced accuracy over windows: on all recordings, and on those
    whose label the recording-level reading sees (the bound beside the model's own columns)."""
    from rotorfault.models.signatures import window_balanced

    return {"window_reading_balanced_accuracy": per_window["window_balanced_accuracy"],
            "window_reading_where_reading_sees": window_balanced(per_window["per_recording"], _seen(reading))}


def _window_tables(report: dict, reading: dict, real: Path) -> dict:
    """From the per-recording window counts of an evaluation: balanced accuracy on the
    recordings whose label the envelope reading sees, false alarms on every healthy
    recording, and balanced accuracy per speed (the recordings' nominal rpm)."""
    from rotorfault.datasets.corpus import CorpusDataset

    # the evaluation's votes have the per-window reading's layout
    from rotorfault.models.signatures import window_balanced

    votes = report["per_recording"].get("votes", [])
    classes = report["classes"]
    sees = _seen(reading)
    ds = CorpusDataset(real, verify=False)
    rpm_col = "rpm_nominal" if "rpm_nominal" in ds.meta else "rpm"
    rpm_of = dict(zip(ds.meta["run_id"], ds.meta[rpm_col]))

    healthy = [{"recording": v["recording"], "windows": sum(v["predicted"].values()),
                "called_faulty": 1 - v["predicted"].get("normal", 0) / sum(v["predicted"].values())}
               for v in votes if v["label"] == "normal"]
    speeds: dict = {}
    for v in votes:
        speeds.setdefault(round(float(rpm_of.get(v["recording"], float("nan"))), -1), []).append(v)
    return {"reading_balanced_accuracy": reading["window_balanced_accuracy"],
            "seen_recordings": f"{sum(v['recording'] in sees for v in votes)}/{len(votes)}",
            "balanced_accuracy_where_reading_sees": window_balanced([v for v in votes if v["recording"] in sees]),
            "false_alarms": healthy,
            # per speed also on the recordings the reading sees: which recordings show their signature
            # differs from speed to speed, and the must-show's "low speeds no worse than high" is about speed
            "per_speed": {f"{k:.0f}": {"recordings": len(vs), "balanced_accuracy": window_balanced(vs),
                                       "classes": sorted({v["label"] for v in vs}),
                                       "seen_recordings": sum(v["recording"] in sees for v in vs),
                                       "balanced_accuracy_where_reading_sees": window_balanced(vs, sees)}
                          for k, vs in sorted(speeds.items())},
            "classes_scored": classes}


def _mean_of(values) -> float | None:
    """The mean of the values that are numbers (not None or NaN: no recording of that kind), or None."""
    vals = [v for v in values if v is not None and not math.isnan(v)]
    return sum(vals) / len(vals) if vals else None


def _phase_cell(models: list[dict]) -> str:
    """Mean / worst share of healthy windows called faulty over the models' recordings and phases."""
    return _mean_worst(_phase_shares(h for m in models for h in m["false_alarms"]), "(no healthy data)")


def _phase_shares(alarms) -> list[float]:
    """The shares called faulty at each cut phase of these false-alarm entries (NaN, a phase too late
    for any window, left out)."""
    return [v for h in alarms for v in (h.get("called_faulty_phases") or []) if not math.isnan(v)]


def _mean_worst(shares: list[float], empty: str = "") -> str:
    """``mean / worst`` of ``shares`` as percentages, or ``empty`` when there are none."""
    return f"{sum(shares) / len(shares):.1%} / {max(shares):.1%}" if shares else empty


def _window_reading_cell(r: dict) -> str:
    """The per-window reading's two figures (rows from before it was measured have none)."""
    if "window_reading_balanced_accuracy" not in r:
        return "-"
    return f"{r['window_reading_balanced_accuracy']:.3f} / {r['window_reading_where_reading_sees']:.3f}"


def _markdown(rows) -> str:
    """One line per (target, input); with several seeds, mean [min, max] over them."""
    lines = [("| rig (real data) | corpus config | classes | input | seeds | real windows | balanced accuracy "
             "| macro-F1 | per-recording vote accuracy | held-out synthetic bal. acc. | envelope reading's bal. acc. "
             "| bal. acc. on the recordings the reading sees | the reading per window: all / where it sees "
             "| train time (s) |"),
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    groups: dict = {}
    for r in rows:
        groups.setdefault((r["target"], r["input"]), []).append(r)

    def stat(rs, key):
        v = [x[key] for x in rs]
        mean = sum(v) / len(v)
        return f"{mean:.3f}" if len(v) == 1 else f"{mean:.3f} [{min(v):.3f}, {max(v):.3f}]"

    for rs in groups.values():
        r = rs[0]
        models = f"{len(rs)}" if r.get("members", 1) == 1 else f"{len(rs)} ensembles of {r['members']}"
        lines.append(f"| {r['target']} | {r['config']} | {', '.join(r['classes'])} | {r['input']} | {models} | "
                     f"{r['real_windows']} | {stat(rs, 'balanced_accuracy')} | {stat(rs, 'macro_f1')} | "
                     f"{stat(rs, 'recording_accuracy')} ({r['recordings']}) | {stat(rs, 'heldout_synthetic')} | "
                     f"{r['reading_balanced_accuracy']:.3f} | {stat(rs, 'balanced_accuracy_where_reading_sees')} "
                     f"({r['seen_recordings']} recordings) | {_window_reading_cell(r)} | {stat(rs, 'train_s')} |")
    lines += ["", ("False alarms: share of each healthy recording's windows called faulty (mean over seeds; "
              "target <= 5 %), at evaluate's cut and with the first window moved by 0, 1/4, 1/2 and 3/4 of a "
              "window (benchmarks/false_alarm_phases.py): mean over seeds and phases, and the worst seed x phase."),
              "", "| rig | input | healthy recording | windows | called faulty | over 4 cut phases: mean / worst |",
              "|---|---|---|---|---|---|"]
    for (target, inp), rs in groups.items():
        for j, h in enumerate(rs[0]["false_alarms"]):
            share = sum(x["false_alarms"][j]["called_faulty"] for x in rs) / len(rs)
            cell = _mean_worst(_phase_shares(x["false_alarms"][j] for x in rs))
            lines.append(f"| {target} | {inp} | {h['recording']} | {h['windows']} | {share:.1%} | {cell} |")
    ensembles = [r for r in rows if r.get("members_alone")]
    if ensembles:
        lines += ["", ("Ensembles beside their members scored alone (each member is the single run of its seed): "
                  "balanced accuracy, and the false alarms over all healthy recordings at 4 cut phases "
                  "(mean / worst recording x phase)."), "",
                  ("| rig | input | ensemble of seeds | ensemble | members alone | false alarms, ensemble | "
                   "false alarms, members alone |"), "|---|---|---|---|---|---|---|"]
        for r in ensembles:
            alone = r["members_alone"]
            accs = [m["balanced_accuracy"] for m in alone]
            lines.append(f"| {r['target']} | {r['input']} | {', '.join(str(m['seed']) for m in alone)} | "
                         f"{r['balanced_accuracy']:.3f} | {sum(accs) / len(accs):.3f} ({', '.join(f'{a:.3f}' for a in accs)}) | "
                         f"{_phase_cell([r])} | {_phase_cell(alone)} |")
    lines += ["", ("Per speed (the recordings' nominal rpm): balanced accuracy over the classes recorded at "
              "that speed (mean over seeds), and over the recordings there whose label the envelope reading sees."),
              "", ("| rig | input | rpm | recordings | classes | balanced accuracy | "
                   "on the recordings the reading sees |"), "|---|---|---|---|---|---|---|"]
    for (target, inp), rs in groups.items():
        for rpm, v in rs[0]["per_speed"].items():
            acc = sum(x["per_speed"][rpm]["balanced_accuracy"] for x in rs) / len(rs)
            seen = _mean_of(x["per_speed"][rpm].get("balanced_accuracy_where_reading_sees") for x in rs)
            cell = "-" if seen is None else f"{seen:.3f} ({v['seen_recordings']})"
            lines.append(f"| {target} | {inp} | {rpm} | {v['recordings']} | {', '.join(v['classes'])} | {acc:.3f} | "
                         f"{cell} |")
    return "\n".join(lines)


if __name__ == "__main__":
    main()
