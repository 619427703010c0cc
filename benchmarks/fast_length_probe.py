"""What cutting each window to a fast FFT length costs and saves: the route retrained with the
order-envelope option ``fast_length`` the other way from the model already in ``--work``.

Windows in revolutions have any length, and a length with a large prime factor costs 3-4 x a smooth
one's FFTs, so without the cut most of the order-envelope input's time goes to FFTs of awkward lengths
(training at 300 rpm spent 830 of 1300 s preparing inputs). Since round 27 new models cut each window to
the largest 11-smooth length at or below it (``transforms.fast_length_below``: above 500 samples at most
2.2 % of it dropped); models saved before are fed whole windows. This trains the shipped route on a
corpus that ``emulated_rig.py`` left in ``--work`` with the option flipped against ``<work>/run``'s
(whole windows against a new run, cut ones against an old run), scores it on the same rig's
recordings, and prints both training times, both scores and the recordings whose votes differ.

Usage: python benchmarks/fast_length_probe.py --work out/emulated_rig_6205_low [--run NAME]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from rotorfault.datasets import transforms

HERE = Path(__file__).resolve().parent


def main(argv=None) -> int:
    import rotorfault as rf

    sys.path.insert(0, str(HERE))
    from sim2real import _window_tables

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--work", required=True, help="an emulated_rig.py work folder (corpus, real, run, report.json)")
    ap.add_argument("--run", default=None,
                    help="the probe's model folder, inside --work (default run_whole_windows or run_fast_length)")
    args = ap.parse_args(argv)
    work = Path(args.work)
    for need in ("corpus", "real", "run/config.json", "report.json", "reading.json"):
        if not (work / need).exists():
            print(f"{work / need} is missing: run benchmarks/emulated_rig.py --work {work} first")
            return 1
    shipped_cfg = json.loads((work / "run" / "config.json").read_text())
    cut = not shipped_cfg["transform"].get("fast_length", False)  # the other way from the shipped run
    name = args.run or ("run_fast_length" if cut else "run_whole_windows")
    run = work / name
    # train records its input transform as these defaults (config.json) and hands the pool's workers
    # the transform object itself: flipping the default in this process flips the model's input
    transforms.TRANSFORM_DEFAULTS["order_envelope"] = {**transforms.TRANSFORM_DEFAULTS["order_envelope"],
                                                       "fast_length": cut}
    t0 = time.perf_counter()
    if not (run / "model.pt").exists():
        # the shipped run's label scheme (the emulated run-to-failure platform trains --labels binary)
        rf.train(work / "corpus", run, labels=shipped_cfg["labels"], overwrite=True, log=None)
    cfg = json.loads((run / "config.json").read_text())
    if cfg["transform"].get("fast_length", False) != cut:
        print(f"{run} was trained with fast_length={not cut}, not the probe's {cut}: remove it or pick --run")
        return 1
    rep = rf.evaluate(run, work / "real", work / f"report_{name}.json")
    shipped = json.loads((work / "report.json").read_text())
    tab = _window_tables(rep, json.loads((work / "reading.json").read_text()), work / "real")
    how, other = ("cut to fast lengths", "whole windows") if cut else ("whole windows", "cut to fast lengths")
    print(f"{how}: trained in {cfg.get('train_s', 0):.0f} s ({other}, the shipped run: "
          f"{shipped_cfg.get('train_s', 0):.0f} s; this call {time.perf_counter() - t0:.0f} s); balanced accuracy "
          f"{rep['balanced_accuracy']:.3f} (shipped {shipped['balanced_accuracy']:.3f}); on the recordings the "
          f"reading sees {tab['balanced_accuracy_where_reading_sees']:.3f} ({tab['seen_recordings']}); alarm threshold "
          f"{rep['fault_threshold']:.3f} (shipped {shipped['fault_threshold']:.3f})")
    for rpm, v in tab["per_speed"].items():
        print(f"  {rpm} rpm: {v['balanced_accuracy']:.3f}, seen {v['balanced_accuracy_where_reading_sees']:.3f}")
    print("  healthy windows called faulty: " + ", ".join(f"{h['called_faulty']:.1%}" for h in tab["false_alarms"]))
    before = {v["recording"]: v["predicted"] for v in shipped["per_recording"]["votes"]}
    for v in rep["per_recording"]["votes"]:
        if before.get(v["recording"]) != v["predicted"]:
            print(f"  {v['recording']}: shipped {before.get(v['recording'])} -> probe {v['predicted']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
