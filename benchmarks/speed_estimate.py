"""The tacholess speed estimate against measured shaft speeds, started from nominals that are off.

Every CWRU (12 and 48 kHz drive end) and MFPT recording of the development rigs: the estimate
(``rotorfault.datasets.speed``) is started from a nominal speed that puts the true shaft at
0.87-1.13 x of it (a motor set-point, a nameplate or a belt ratio away), on the whole record and
on its first 4 s and 2 s (short records: fewer, broader lines). The truth is CWRU's tachometer
rpm, and 0.99 x MFPT's documented 25 Hz (its BPFI line agrees with 24.7-24.8 Hz, README). An
estimate is right within 2 % of the truth (the slip band), wrong beyond, or unsure (the nominal
kept). Prints the counts per record length and the median and 90th-percentile error of the right
ones; the last line is ``wrong_and_sure=<count over all lengths>``.

Usage: python benchmarks/speed_estimate.py [--seconds 0,4,2] [--starts 0.87,0.9,...] [--results speed_estimate]
"""

from __future__ import annotations

import argparse
import tempfile
from collections import Counter
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
STARTS = (0.87, 0.9, 0.93, 0.95, 0.97, 1.0, 1.03, 1.05, 1.07, 1.1, 1.13)
RIGS = (("cwru", {"rate_khz": 12}, "CWRU"), ("cwru", {"rate_khz": 48}, "CWRU"), ("mfpt", {}, "MFPT"))
MFPT_SHAFT = 0.99  # MFPT's shaft against its documented 25 Hz


def recordings(rigdata: Path) -> list:
    """(recording, signal, true shaft Hz) for every recording of the development rigs above."""
    from rotorfault.datasets.importers import read_rig_manifest, read_signal
    from rotorfault.datasets.recipes import make_manifest

    out = []
    with tempfile.TemporaryDirectory() as tmp:
        for name, kw, folder in RIGS:
            manifest = Path(tmp) / f"{name}{kw.get('rate_khz', '')}.toml"
            manifest.write_text(make_manifest(name, rigdata / folder, **kw))
            for r in read_rig_manifest(manifest)[0]:
                true_hz = r.rpm / 60 * (MFPT_SHAFT if name == "mfpt" else 1.0)
                out.append((r, read_signal(r), true_hz))
    return out


def probe(recs: list, seconds: float, starts: tuple[float, ...]) -> tuple[Counter, np.ndarray]:
    """Counts of right / unsure / wrong estimates over recordings x starts on the first ``seconds``
    of each record (0: all of it), and the relative errors of the right ones."""
    from rotorfault.datasets.speed import estimate_shaft_hz

    counts, errors = Counter(), []
    for r, x, true_hz in recs:
        part = x if seconds <= 0 else x[:int(seconds * r.fs_hz)]
        cage = r.bearing.characteristic_orders()["ftf"]  # the recording's bearing, as import-rig passes it
        for s in starts:
            e = estimate_shaft_hz(part, r.fs_hz, true_hz / s, cage_order=cage)  # the shaft at s x the nominal
            if e.unsure:
                counts["unsure"] += 1
            elif abs(e.shaft_hz / true_hz - 1) > 0.02:
                counts["wrong"] += 1
            else:
                counts["right"] += 1
                errors.append(e.shaft_hz / true_hz - 1)
    return counts, np.abs(np.asarray(errors))


def starts_arg(text: str) -> tuple[float, ...]:
    """``--starts``: comma-separated true shaft / nominal ratios, each in (0.5, 2) (an argparse type)."""
    try:
        starts = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from None
    if any(not 0.5 < s < 2 for s in starts):
        raise argparse.ArgumentTypeError(f"ratios must lie in (0.5, 2), got {text!r}")
    return starts


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", default="0,4,2", help="record lengths to read (s; 0: the whole record)")
    ap.add_argument("--starts", type=starts_arg, default=STARTS, help="true shaft / nominal ratios")
    ap.add_argument("--results", default="speed_estimate", help="name of the table in benchmarks/results (.md)")
    args = ap.parse_args(argv)
    starts = args.starts
    try:
        lengths = [float(v) for v in args.seconds.split(",")]
    except ValueError:
        ap.error("--seconds takes comma-separated numbers")
    if any(v < 0 for v in lengths):
        ap.error("--seconds must be >= 0")
    from rotorfault.datasets.rigdata import rigdata_root

    rigdata = Path(rigdata_root())
    if not (rigdata / "CWRU").is_dir() or not (rigdata / "MFPT").is_dir():
        raise SystemExit(f"no CWRU and MFPT recordings under {rigdata}: set ROTORFAULT_RIGDATA")
    recs = recordings(rigdata)
    lines = ["# Tacholess speed estimate, started off the shaft speed (CWRU 12 and 48 kHz, MFPT)", "",
             (f"{len(recs)} recordings x {len(starts)} starts (true shaft / nominal: {', '.join(map(str, starts))}); "
              "right: within 2 % of the measured speed."), "",
             "| record read | estimates | right | unsure | wrong and sure | right: median / 90th pct error |",
             "|---|---|---|---|---|---|"]
    wrong = 0
    for secs in lengths:
        c, err = probe(recs, secs, starts)
        wrong += c["wrong"]
        spread = f"{np.median(err):.3%} / {np.percentile(err, 90):.3%}" if len(err) else "-"
        lines.append(f"| {'whole' if secs <= 0 else f'first {secs:g} s'} | {sum(c.values())} | {c['right']} | "
                     f"{c['unsure']} | {c['wrong']} | {spread} |")
        print(lines[-1], flush=True)
    text = "\n".join(lines) + "\n"
    (HERE / "results").mkdir(exist_ok=True)
    (HERE / "results" / f"{args.results}.md").write_text(text)
    print(text + f"wrong_and_sure={wrong}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
