"""What trimming each window to a fast FFT length would cost and save, before it is made a default.

Windows in revolutions have any length, and a prime length's FFT is about 10 x slower than a smooth
one's, so the order-envelope input spends most of its time in FFTs of awkward lengths (training at 300
rpm spends 830 of 1300 s preparing inputs). This trains the shipped route on a corpus that
``emulated_rig.py`` left in ``--work`` with the order-envelope input fed each window cut to the largest
fast real-FFT length at or below it (``scipy.fft.next_fast_len``: at most 3 % and typically under 1 %
of its samples dropped), scores it on the same rig's recordings, and prints the training time, the
scores and the windows whose calls differ from the shipped route's report (``<work>/report.json``).
The trimmed transform is a subclass put in place of the shipped one for this process and the pool's
workers (this module is importable from them); nothing of the library changes.

Usage: python benchmarks/fast_length_probe.py --work out/emulated_rig_6205_low [--run run_fast_length]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import scipy.fft
from rotorfault.datasets import transforms

HERE = Path(__file__).resolve().parent


def fast_length_below(n: int) -> int:
    """The largest length <= ``n`` whose real FFT is fast (2, 3, 5 smooth), within 3 % of ``n``
    (``n`` itself where none is)."""
    m = scipy.fft.next_fast_len(max(16, int(n * 0.97)), real=True)
    while (nxt := scipy.fft.next_fast_len(m + 1, real=True)) <= n:
        m = nxt
    return min(m, n)


class FastLengthOrderEnvelope(transforms.OrderEnvelope):
    """The order-envelope input of each window cut to ``fast_length_below`` its length."""

    def __call__(self, x, meta):
        return super().__call__(x[..., :fast_length_below(x.shape[-1])], meta)



def main(argv=None) -> int:
    import rotorfault as rf

    sys.path.insert(0, str(HERE))
    # this file as a module: the pool's workers unpickle the transform's class by that name (not __main__)
    import fast_length_probe as probe
    from sim2real import _window_tables

    transforms._CLASSES["order_envelope"] = probe.FastLengthOrderEnvelope  # for this process only

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--work", required=True, help="an emulated_rig.py work folder (corpus, real, report.json)")
    ap.add_argument("--run", default="run_fast_length", help="the probe's model folder, inside --work")
    args = ap.parse_args(argv)
    work = Path(args.work)
    for need in ("corpus", "real", "report.json", "reading.json"):
        if not (work / need).exists():
            print(f"{work / need} is missing: run benchmarks/emulated_rig.py --work {work} first")
            return 1
    run = work / args.run
    t0 = time.perf_counter()
    if not (run / "model.pt").exists():
        rf.train(work / "corpus", run, overwrite=True, log=None)
    train_s = time.perf_counter() - t0
    rep = rf.evaluate(run, work / "real", work / f"report_{args.run}.json")
    shipped = json.loads((work / "report.json").read_text())
    tab = _window_tables(rep, json.loads((work / "reading.json").read_text()), work / "real")
    print(f"trimmed to fast FFT lengths: trained in {train_s:.0f} s (0 if reused); balanced accuracy "
          f"{rep['balanced_accuracy']:.3f} (shipped {shipped['balanced_accuracy']:.3f}); on the recordings the "
          f"reading sees {tab['balanced_accuracy_where_reading_sees']:.3f} ({tab['seen_recordings']}); alarm threshold "
          f"{rep['fault_threshold']:.3f} (shipped {shipped['fault_threshold']:.3f})")
    for rpm, v in tab["per_speed"].items():
        print(f"  {rpm} rpm: {v['balanced_accuracy']:.3f}, seen {v['balanced_accuracy_where_reading_sees']:.3f}")
    print("  healthy windows called faulty: " + ", ".join(f"{h['called_faulty']:.1%}" for h in tab["false_alarms"]))
    before = {v["recording"]: v["predicted"] for v in shipped["per_recording"]["votes"]}
    for v in rep["per_recording"]["votes"]:
        if before.get(v["recording"]) != v["predicted"]:
            print(f"  {v['recording']}: shipped {before.get(v['recording'])} -> trimmed {v['predicted']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
