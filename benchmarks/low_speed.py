"""Low speed, measured: does a diagnoser trained over 300-1800 rpm hold at 300 rpm?

Two training corpora of the shipped general config (``configs/rig_25k6.toml``, its rig,
classes normal/inner/outer/ball) over 300-1800 rpm, differing only in how windows are cut:

- ``samples``: a fixed sample count (``window.length`` 16384, hop 8192: 0.64 s, 3.2
  revolutions at 300 rpm, 19 at 1800);
- ``revolutions``: a fixed number of shaft revolutions (``window.revolutions`` 16, hop 8:
  3.2 s at 300 rpm, 0.53 s at 1800).

Each trains the order-envelope CNN (synthetic only, as a user would), and is scored on
held-out synthetic corpora of another seed at fixed speeds (300, 600, 900, 1800 rpm), cut
the way the model's windows are. Prints one table (balanced accuracy per speed, the drop
from the fastest speed to the slowest) and the training time; writes
``benchmarks/results/low_speed.md``.

Run: python benchmarks/low_speed.py [--windows 3000] [--test-windows 1200] [--epochs 15]
     [--speeds 300,600,900,1800] [--work out/low_speed] [--keep]
"""

from __future__ import annotations

import argparse
import json
import shutil
import time
from pathlib import Path

from rotorfault.generator.storage import manifest_path

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
CLASSES = "normal,inner,outer,ball"
VARIANTS = {"samples": {"length": 16384, "hop": 8192, "per_run": 8},
            "revolutions": {"revolutions": 16.0, "hop_revolutions": 8.0, "per_run": 8}}


def _corpus(out: Path, window: dict, rpm: str, windows: int, seed: int, keep: bool) -> float:
    import rotorfault as rf

    if keep and manifest_path(out).exists():
        if json.loads(manifest_path(out).read_text()).get("windows") == windows:
            return 0.0
        print(f"{out}: kept corpus has another window count than {windows}; regenerating", flush=True)
    if out.exists():
        shutil.rmtree(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    cfg, _ = rf.load_config("rig_25k6")
    cfg["window"] = dict(window)  # the variant's window form replaces the config's
    t0 = time.perf_counter()
    rf.generate(cfg, out, rpm=rpm, classes=CLASSES, windows=windows, seed=seed)
    return time.perf_counter() - t0


def main(argv=None) -> None:
    from rotorfault import evaluate, train
    from rotorfault.models.train import MEMBERS

    ap = argparse.ArgumentParser()
    ap.add_argument("--windows", type=int, default=3000)
    ap.add_argument("--test-windows", type=int, default=1200)  # 400 (50 runs, ~12 per class) wobbles by 0.1
    ap.add_argument("--epochs", type=int, default=15)
    ap.add_argument("--speeds", default="300,600,900,1800")
    ap.add_argument("--work", default=str(REPO / "out" / "low_speed"))
    ap.add_argument("--keep", action="store_true", help="reuse corpora already in --work")
    args = ap.parse_args(argv)
    speeds = [float(s) for s in args.speeds.split(",")]
    work = Path(args.work)
    work.mkdir(parents=True, exist_ok=True)
    rows = []
    for name, window in VARIANTS.items():
        d = work / name
        gen_s = _corpus(d / "train", window, "300:1800", args.windows, 0, args.keep)
        t0 = time.perf_counter()
        cfg = train(d / "train", d / "run", labels="location", epochs=args.epochs, seed=0, log=None, overwrite=True)
        train_s = time.perf_counter() - t0
        row = {"variant": name, "window": window, "generate_s": gen_s, "train_s": train_s,
               "heldout_synthetic": cfg["heldout_balanced_accuracy"], "per_speed": {}}
        for rpm in speeds:
            test = d / f"test_{rpm:.0f}"
            _corpus(test, window, f"{rpm:g}:{rpm:g}", args.test_windows, 1000 + int(rpm), args.keep)
            r = evaluate(d / "run", test)
            row["per_speed"][f"{rpm:.0f}"] = {"balanced_accuracy": r["balanced_accuracy"],
                                              "per_class_recall": r["per_class_recall"]}
        rows.append(row)
        print(json.dumps(row))
    lines = ["| windows | " + " | ".join(f"{s:.0f} rpm" for s in speeds) + " | slowest - fastest | "
             "held-out synthetic (300-1800 rpm) | train time (s, 2 cores) |",
             "|---|" + "---|" * len(speeds) + "---|---|---|"]
    for r in rows:
        acc = [r["per_speed"][f"{s:.0f}"]["balanced_accuracy"] for s in speeds]
        w = r["window"]
        what = (f"{w['revolutions']:g} revolutions (hop {w['hop_revolutions']:g})" if "revolutions" in w
                else f"{w['length']} samples (hop {w['hop']})")
        lines.append(f"| {what} | " + " | ".join(f"{a:.3f}" for a in acc)
                     + f" | {acc[0] - acc[-1]:+.3f} | {r['heldout_synthetic']:.3f} | {r['train_s']:.0f} |")
    table = "\n".join(lines)
    (HERE / "results").mkdir(exist_ok=True)
    (HERE / "results" / "low_speed.md").write_text(
        f"Trained on {args.windows} windows over 300-1800 rpm (configs/rig_25k6.toml, classes {CLASSES}, "
        f"{args.epochs} epochs, train's default ensemble of {MEMBERS}), scored on {args.test_windows} held-out "
        f"windows per speed (another seed).\n\n"
        + table + "\n")
    (HERE / "results" / "low_speed.json").write_text(json.dumps(rows, indent=2) + "\n")
    print(table)


if __name__ == "__main__":
    main()
