"""What cutting each window to a fast FFT length costs and saves: the route trained with the
order-envelope option ``fast_length`` on and off, over several training seeds, on one machine.

Windows in revolutions have any length, and a length with a large prime factor costs 3-4 x a smooth
one's FFTs, so without the cut most of the order-envelope input's time goes to FFTs of awkward lengths
(training at 300 rpm spent 830 of 1300 s preparing inputs). ``OrderEnvelope(fast_length=True)`` cuts each
window to the largest 11-smooth length at or below it (``transforms.fast_length_below``: above 500 samples at
most 2.2 % of it dropped); off by default since round 27, which this probe decided. On a corpus and recordings that
``emulated_rig.py`` left in ``--work``, this trains the shipped route (its label scheme, three members)
with the cut on and off for each ``--seeds`` (an ensemble of seeds S..S+2; ``<work>/run`` is reused for
its own seed and option), scores each on the rig's recordings and prints, per seed and option, training
time, balanced accuracy, that on the recordings the envelope reading sees, and the healthy windows called
faulty, then the recordings whose votes differ between the options at a seed; last, with several
seeds, each option's members of every seed pooled into one ensemble (what the seeds say together, with
the seed-to-seed spread of one 3-member ensemble averaged out) and scored the same way. Training times
compare only within one call (one machine).

Usage: python benchmarks/fast_length_probe.py --work out/emulated_rig_6205_low [--seeds 0,3]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
OPTIONS = {True: "cut to fast lengths", False: "whole windows"}
FOLDERS = {True: "fast_length", False: "whole_windows"}  # run folder names inside --work


def main(argv=None) -> int:
    import rotorfault as rf

    sys.path.insert(0, str(HERE))  # pool_members, and the sim2real tables its score reads
    from pool_members import pool, score

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--work", required=True, help="an emulated_rig.py work folder (corpus, real, run, reading.json)")
    ap.add_argument("--seeds", default="0", help="training seeds, comma-separated (each an ensemble of S..S+2)")
    args = ap.parse_args(argv)
    try:
        seeds = [int(s) for s in args.seeds.split(",")]
    except ValueError:
        raise SystemExit(f"--seeds must be comma-separated integers, got {args.seeds!r}") from None
    if any(s < 0 for s in seeds):
        raise SystemExit(f"--seeds must be >= 0, got {args.seeds!r}")
    work = Path(args.work)
    for need in ("corpus", "real", "run/config.json", "reading.json"):
        if not (work / need).exists():
            raise SystemExit(f"{work / need} is missing: run benchmarks/emulated_rig.py --work {work} first")
    shipped = json.loads((work / "run" / "config.json").read_text())
    reading = json.loads((work / "reading.json").read_text())
    rows, votes, runs = [], {}, {True: [], False: []}
    for seed in seeds:
        for cut in (True, False):
            if seed == shipped["seed"] and cut == shipped["transform"].get("fast_length", False):
                run = work / "run"
            else:
                run = work / f"run_{FOLDERS[cut]}_seed{seed}"
            if not (run / "config.json").is_file():
                rf.train(work / "corpus", run, labels=shipped["labels"], seed=seed, members=shipped["members"],
                         overwrite=True, log=None, transform={"fast_length": cut})
            cfg = json.loads((run / "config.json").read_text())
            if cfg["transform"].get("fast_length", False) != cut or cfg["seed"] != seed:
                raise SystemExit(f"{run} holds another model (seed {cfg['seed']}, fast_length "
                                 f"{cfg['transform'].get('fast_length', False)}): remove it")
            runs[cut].append(run)
            rows.append((seed, OPTIONS[cut], cfg.get("train_s"),
                         score(run, work / "real", reading, work / f"report_{run.name}.json")))
            votes[seed, cut] = rows[-1][-1]["votes"]
    if len(seeds) > 1:
        for cut in (True, False):
            pooled = pool(runs[cut], work / f"run_pooled_{FOLDERS[cut]}")
            rows.append(("+".join(map(str, seeds)), OPTIONS[cut] + ", pooled", None,
                         score(pooled, work / "real", reading, work / f"report_{pooled.name}.json")))
    print(f"{work.name}: {shipped['members']} members, labels {shipped['labels']}")
    print("| seed | input | training (s) | balanced accuracy | on the seen recordings | healthy windows called "
          "faulty: worst / mean | alarm threshold |")
    print("|---|---|---|---|---|---|---|")
    for seed, how, t, r in rows:
        seen = "n/a" if r["seen"] is None else f"{r['seen']:.3f}"  # no recording whose fault the reading sees
        t = "" if t is None else f"{t:.0f}"  # a pooled ensemble: not trained
        print(f"| {seed} | {how} | {t} | {r['balanced_accuracy']:.3f} | {seen} | {r['healthy_worst']:.1%} / "
              f"{r['healthy_mean']:.1%} | {r['threshold']:.3f} |")
    for seed in seeds:
        for rec, called in votes[seed, True].items():
            if votes[seed, False].get(rec) != called:
                print(f"  seed {seed}, {rec}: whole windows {votes[seed, False].get(rec)}, cut {called}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
