"""Ensembles of several training seeds pooled into one: what more members do to a rig's calls.

One 3-member ensemble's calls on a healthy recording move from seed to seed (on the emulated 6205 rig at
300-900 rpm the worst healthy recording ranges 0-33 % across seeds). This pools the members of finished
runs (``train`` or ``sim2real.py`` / ``emulated_rig.py`` run folders, one input transform) into one
ensemble that averages all their class probabilities, scores each run and the pool on the same
imported recordings with ``evaluate``, and prints, per model, the balanced accuracy, that on the
recordings the envelope reading sees, per speed, and the share of each healthy recording's windows
called faulty (worst and mean).

Usage: python benchmarks/pool_members.py --real DIR --reading FILE --out DIR RUN [RUN ...]
  (``--real``: the imported recordings, ``--reading``: the envelope reading's JSON that sim2real.py or
  emulated_rig.py left beside them, ``--out``: the pooled run folder, written new)
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent


def run_seeds(cfg: dict) -> list[int]:
    """The training seed of each member of the run whose config.json is ``cfg`` (one model: its seed)."""
    return cfg.get("member_seeds") or [cfg["seed"]]


def members(runs: list[Path]) -> tuple[list, list[int], list[dict]]:
    """The member networks of the finished runs ``runs`` (ensembles or single models), each member's
    training seed, and the runs' configs; refuses runs of different input transforms or classes."""
    from rotorfault.datasets.transforms import make_transform
    from rotorfault.models.cnn import Ensemble
    from rotorfault.models.train import load_model

    def fed(cfg):  # the input as built (a key saved before an option existed reads as its default)
        t = make_transform(cfg["input"], cfg["transform"])
        return cfg["input"], cfg["classes"], {k: (v.tolist() if hasattr(v, "tolist") else v) for k, v in vars(t).items()}

    nets, seeds, cfgs = [], [], []
    for run in runs:
        model, cfg = load_model(run)
        nets += list(model.members) if isinstance(model, Ensemble) else [model]
        seeds += run_seeds(cfg)
        cfgs.append(cfg)
    if any(fed(c) != fed(cfgs[0]) for c in cfgs):
        raise SystemExit(f"{', '.join(map(str, runs))}: not one input transform and class list, cannot be pooled")
    return nets, seeds, cfgs


def pool(runs: list[Path], out: Path) -> Path:
    """The members of the ensembles ``runs`` (one input transform) as one ensemble in ``out``: a
    run folder as train writes it (model.pt, config.json), their class probabilities averaged."""
    import torch
    from rotorfault.models.cnn import Ensemble

    nets, _, cfgs = members(runs)
    cfg = {**cfgs[0], "members": len(nets)}
    # a one-member run keeps its seed, score and history unprefixed (what train writes for members=1)
    for key, single in (("member_seeds", "seed"), ("member_heldout_balanced_accuracy", "heldout_balanced_accuracy"),
                        ("member_history", "history")):
        cfg[key] = [v for c in cfgs for v in (c[key] if key in c else [c.get(single)])]
    out.mkdir(exist_ok=True)
    torch.save(Ensemble(nets).state_dict(), out / "model.pt")
    (out / "config.json").write_text(json.dumps(cfg, indent=2) + "\n")
    return out


def score(run: Path, real: Path, reading: dict, report: Path) -> dict:
    """``evaluate`` of ``run`` on ``real`` (written to ``report``) with sim2real's tables: balanced
    accuracy, on the recordings the reading sees, per speed, healthy windows called faulty, votes."""
    import rotorfault as rf

    if str(HERE) not in sys.path:  # sim2real.py lies beside this file
        sys.path.insert(0, str(HERE))
    from sim2real import _window_tables

    rep = rf.evaluate(run, real, report)
    tab = _window_tables(rep, reading, real)
    alarms = [h["called_faulty"] for h in tab["false_alarms"]] or [float("nan")]
    return {"balanced_accuracy": rep["balanced_accuracy"], "seen": tab["balanced_accuracy_where_reading_sees"],
            "per_speed": {k: v["balanced_accuracy"] for k, v in tab["per_speed"].items()},
            "healthy_worst": max(alarms), "healthy_mean": sum(alarms) / len(alarms),
            "threshold": rep["fault_threshold"],
            "votes": {v["recording"]: v["predicted"] for v in rep["per_recording"]["votes"]}}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--real", required=True, help="the imported recordings (an import-rig corpus)")
    ap.add_argument("--reading", required=True, help="the envelope reading's JSON beside them")
    ap.add_argument("--out", required=True, help="the pooled run folder (new)")
    ap.add_argument("runs", nargs="+", help="finished run folders (config.json, model.pt)")
    args = ap.parse_args(argv)
    real, out, runs = Path(args.real), Path(args.out), [Path(r) for r in args.runs]
    for p in (real, Path(args.reading), *runs):
        if not p.exists():
            raise SystemExit(f"{p} does not exist")
    if out.exists():
        raise SystemExit(f"{out} exists: the pool is written to a new folder")
    if len(runs) < 2:
        raise SystemExit("pool needs at least two runs")
    reading = json.loads(Path(args.reading).read_text())
    pooled = pool(runs, out)
    print("| model | members (seeds) | balanced accuracy | on the seen recordings | per speed | healthy windows called "
          "faulty: worst / mean |")
    print("|---|---|---|---|---|---|")
    for run in [*runs, pooled]:
        cfg = json.loads((run / "config.json").read_text())
        r = score(run, real, reading, out.parent / f"report_{out.name}_{run.name}.json")
        seeds = run_seeds(cfg)
        seen = "n/a" if r["seen"] is None else f"{r['seen']:.3f}"
        speeds = ", ".join(f"{k} rpm {v:.3f}" for k, v in r["per_speed"].items())
        print(f"| {run.name} | {cfg.get('members', 1)} ({', '.join(map(str, seeds))}) | {r['balanced_accuracy']:.3f} | "
              f"{seen} | {speeds} | {r['healthy_worst']:.1%} / {r['healthy_mean']:.1%} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
