"""How steady a rig's calls are against the number of ensemble members, from finished runs' members.

An ensemble's calls are its members' mean class probabilities, and its alarm threshold is taken from
that mean on featureless windows, per recording (``evaluate``'s default), so the scores of every ensemble that can be
drawn from a set of trained members follow from each member's probabilities on the rig's windows and
on the noise, computed once. This pools the members of finished runs (``train``, ``sim2real.py`` or
``emulated_rig.py`` run folders, one input transform) and scores every subset of each size
(or a seeded sample of ``--subsets`` of them where there are more): balanced accuracy, that on the
recordings the envelope reading sees, and the worst healthy recording's share of windows called faulty,
as mean and range over the subsets, with the share of subsets that meet the must-show (seen >= 0.95,
every healthy recording <= 5 %). Ensembles that ``train --members K --seed S`` would write (seeds S to
S + K - 1 of one corpus, where all are among the members) are listed apart. Runs trained on different
corpora (another ``generate --seed``) may be pooled: each size is then scored apart for the subsets
whose members share one corpus and for those that span several. Before any of it, the first run is scored
by ``evaluate`` and from the cached members, and the two must agree.

Usage: python benchmarks/members_probe.py --real DIR --reading FILE [--subsets N] [--seed S] RUN [RUN ...]
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
SEEN_TARGET, HEALTHY_TARGET = 0.95, 0.05  # issue 13's must-show


def member_probabilities(runs: list[Path], real: Path) -> dict:
    """Each member's class probabilities on the windows of ``real`` and on evaluate's featureless
    windows, with what scoring needs (labels, recordings, classes, seeds)."""
    from pool_members import members, run_seeds
    from rotorfault.models.evaluate import (
        _window_shapes,
        label_targets,
        model_corpus,
        model_inputs,
        null_inputs,
        null_window_count,
        recording_rates,
        window_counts,
    )
    from rotorfault.models.metrics import FALSE_ALARM_RATE, RECORDING_ALARM_RATE
    from rotorfault.models.train import predict_proba

    nets, seeds, cfgs = members(runs)
    cfg = cfgs[0]
    # the windows are cut once, as the first run's model reads them: every run must read them alike
    shape = {(c.get("window_revolutions"), c["window_length"], c["fs_hz"]) for c in cfgs}
    if len(shape) > 1:
        raise SystemExit(f"the runs were trained on windows of different lengths ({sorted(map(str, shape))}): "
                         "their members cannot be scored on one cut of the recordings")
    if "normal" not in cfg["classes"]:
        raise SystemExit(f"the models have no normal class ({cfg['classes']}): no alarm threshold to take")
    run_of = [i for i, c in enumerate(cfgs) for _ in run_seeds(c)]  # each member's run (index into runs)
    ds = model_corpus(cfg, real, in_memory=True)
    X, stored, groups, _, _ = model_inputs(cfg, ds)
    # each recording's window rate as evaluate's default sets it, and as many featureless windows
    rates = recording_rates(window_counts(np.asarray(groups)), FALSE_ALARM_RATE, RECORDING_ALARM_RATE)
    noise = null_inputs(cfg, _window_shapes(cfg, ds), n_windows=null_window_count(rates.values()))
    true, known, target = label_targets(stored, cfg["labels"], cfg["classes"])
    return {"classes": cfg["classes"], "seeds": seeds, "run": run_of, "corpus": [cfgs[i]["corpus"] for i in run_of],
            "true": true, "known": known, "target": target, "groups": groups, "rates": rates,
            "real": np.stack([predict_proba(n, X) for n in nets]),
            "noise": np.stack([predict_proba(n, noise) for n in nets])}


def score_subset(m: dict, subset, reading: dict, real: Path, tables) -> dict:
    """Scores of the ensemble of members ``subset`` (indices into ``m``'s members) as evaluate reads
    it by default: the mean probabilities, each recording's alarm threshold from the noise at the window
    rate its window count allows (``m["rates"]``; the threshold at FALSE_ALARM_RATE reported), and each
    recording's gates (the gate and the stricter one above which it stands out) from the same noise."""
    from rotorfault.models.evaluate import (
        _majority_vote,
        fault_statistic,
        gate_levels,
        gate_rows,
        recording_calls,
        threshold_at_rate,
        thresholds_at_rates,
        window_counts,
    )
    from rotorfault.models.metrics import (
        FALSE_ALARM_RATE,
        RECORDING_ALARM_RATE,
        confusion_matrix,
        summary,
    )

    classes, true, known, y = m["classes"], m["true"], m["known"], m["target"]
    sel = list(subset)
    p = m["real"][sel].mean(axis=0)
    pn = m["noise"][sel].mean(axis=0)
    t = threshold_at_rate(pn, classes, FALSE_ALARM_RATE)
    groups = np.asarray(m["groups"])
    at = thresholds_at_rates(pn, classes, m["rates"])
    rows = {r: {"threshold": at[r], **levels}
            for r, levels in gate_levels(fault_statistic(pn, classes), window_counts(groups),
                                         RECORDING_ALARM_RATE).items()}
    gates = gate_rows(rows, p, classes, groups, t)  # evaluate's default: the gate, stand-out recordings
    pred = recording_calls(p, classes, groups, {r: row["threshold"] for r, row in rows.items()}, gates)
    rep = summary(confusion_matrix(y[known], pred[known], len(classes)), classes)
    rep["per_recording"] = _majority_vote(m["groups"], true, pred, known, classes, p)
    tab = tables(rep, reading, real)
    alarms = [h["called_faulty"] for h in tab["false_alarms"]]
    return {"balanced_accuracy": rep["balanced_accuracy"], "seen": tab["balanced_accuracy_where_reading_sees"],
            "healthy_worst": max(alarms) if alarms else float("nan"), "threshold": t,
            "seeds": [m["seeds"][i] for i in sel], "corpus": [m["corpus"][i] for i in sel]}


def subsets_of(n: int, k: int, limit: int, rng: np.random.Generator) -> list[tuple]:
    """Every k-subset of range(n), or ``limit`` of them drawn without repetition where there are more."""
    if math.comb(n, k) <= limit:
        return list(itertools.combinations(range(n), k))
    picked: set = set()
    while len(picked) < limit:
        picked.add(tuple(sorted(rng.choice(n, size=k, replace=False).tolist())))
    return sorted(picked)


def consecutive(seeds: list[int], corpus: list[str], k: int) -> list[tuple]:
    """The member subsets that ``train --members k --seed s`` writes (seeds s..s+k-1 of one corpus, all
    present)."""
    at = {(c, s): i for i, (c, s) in enumerate(zip(corpus, seeds))}
    return [tuple(at[c, s + j] for j in range(k)) for c, s in sorted(at) if all((c, s + j) in at for j in range(k))]


def _range(vals: list[float], fmt: str = ".3f") -> str:
    vals = [v for v in vals if not math.isnan(v)]
    if not vals:
        return "n/a"
    return f"{np.mean(vals):{fmt}} [{min(vals):{fmt}}, {max(vals):{fmt}}]"


def _share(vals: list[float], ok) -> str:
    vals = [v for v in vals if not math.isnan(v)]
    return f"{sum(map(ok, vals))}/{len(vals)}" if vals else "n/a"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--real", required=True, help="the imported recordings (an import-rig corpus)")
    ap.add_argument("--reading", required=True, help="the envelope reading's JSON beside them")
    ap.add_argument("--subsets", type=int, default=126, help="most subsets scored per size (default 126)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the subsets drawn where there are more")
    ap.add_argument("runs", nargs="+", help="finished run folders (config.json, model.pt) of one corpus")
    args = ap.parse_args(argv)
    real, runs = Path(args.real), [Path(r) for r in args.runs]
    for p in (real, Path(args.reading), *runs):
        if not p.exists():
            raise SystemExit(f"{p} does not exist")
    if args.subsets < 1:
        raise SystemExit(f"--subsets must be >= 1, got {args.subsets}")
    if str(HERE) not in sys.path:  # sim2real.py and pool_members.py lie beside this file
        sys.path.insert(0, str(HERE))
    from pool_members import score
    from sim2real import _window_tables

    reading = json.loads(Path(args.reading).read_text())
    m = member_probabilities(runs, real)
    n = len(m["seeds"])
    if len(set(zip(m["corpus"], m["seeds"]))) < n:
        raise SystemExit(f"members of one training seed and corpus appear twice ({m['seeds']}): pool runs of "
                         "distinct seeds")
    corpora = list(dict.fromkeys(m["corpus"]))
    # the cached members must score the first run as evaluate does
    first = [i for i, r in enumerate(m["run"]) if r == 0]
    check = score_subset(m, first, reading, real, _window_tables)
    ref = score(runs[0], real, reading, real.parent / f"report_members_probe_{runs[0].name}.json")
    print(f"check, {runs[0].name}: evaluate {ref['balanced_accuracy']:.4f} / seen {ref['seen']:.4f} / healthy "
          f"worst {ref['healthy_worst']:.4f}; from the cached members {check['balanced_accuracy']:.4f} / "
          f"{check['seen']:.4f} / {check['healthy_worst']:.4f}", flush=True)
    if not (abs(ref["balanced_accuracy"] - check["balanced_accuracy"]) < 1e-9
            and abs(ref["healthy_worst"] - check["healthy_worst"]) < 1e-9):
        raise SystemExit("the cached members do not score the first run as evaluate does")
    rng = np.random.default_rng(args.seed)
    tag = {c: chr(ord("A") + i) for i, c in enumerate(corpora)}
    print(f"\n{real.name}: {n} members (seeds {', '.join(f'{tag[c]}{s}' for c, s in zip(m['corpus'], m['seeds']))}"
          f"), every subset of each size (at most {args.subsets}, drawn with seed {args.seed})")
    for c in corpora:
        print(f"  corpus {tag[c]}: {c}")
    print()
    split = len(corpora) > 1
    print(f"| members |{' corpora |' if split else ''} subsets | balanced accuracy: mean [min, max] | seen: mean [min, "
          f"max] | seen >= {SEEN_TARGET} | worst healthy recording called faulty: mean [min, max] | every healthy "
          f"<= {HEALTHY_TARGET:.0%} |")
    print("|---|" + ("---|" if split else "") + "---|---|---|---|---|---|")
    named = []
    for k in range(1, n + 1):
        drawn = subsets_of(n, k, args.subsets, rng)
        kinds = {"": drawn} if not split else {
            "one": [s for s in drawn if len({m["corpus"][i] for i in s}) == 1],
            "several": [s for s in drawn if len({m["corpus"][i] for i in s}) > 1]}
        for kind, subsets in kinds.items():
            if not subsets:
                continue
            rows = [score_subset(m, s, reading, real, _window_tables) for s in subsets]
            seen, worst = [r["seen"] for r in rows], [r["healthy_worst"] for r in rows]
            print(f"| {k} |{f' {kind} |' if split else ''} {len(rows)} | {_range([r['balanced_accuracy'] for r in rows])} "
                  f"| {_range(seen)} | {_share(seen, lambda v: v >= SEEN_TARGET)} | {_range(worst, '.1%')} | "
                  f"{_share(worst, lambda v: v <= HEALTHY_TARGET)} |", flush=True)
        named += [(k, score_subset(m, s, reading, real, _window_tables))
                  for s in consecutive(m["seeds"], m["corpus"], k) if k > 1]
    print("\nWhat `train --members K --seed S` writes, where its seeds are all among the members:\n")
    print("| members | seeds | balanced accuracy | seen | worst healthy recording called faulty | threshold |")
    print("|---|---|---|---|---|---|")
    for k, r in named:
        seen = "n/a" if math.isnan(r["seen"]) else f"{r['seen']:.3f}"
        print(f"| {k} | {', '.join(f'{tag[c]}{s}' for c, s in zip(r['corpus'], r['seeds']))} | "
              f"{r['balanced_accuracy']:.3f} | {seen} | "
              f"{r['healthy_worst']:.1%} | {r['threshold']:.3f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
