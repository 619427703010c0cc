"""The tacholess speed estimate on a run-to-failure set's 0.1 s snapshots, with longer combs.

FEMTO's snapshots (2560 samples at 25.6 kHz: 10 Hz cells, three shaft revolutions) cannot place the
1x line within the +-15 % band, so ``estimate_shaft_hz`` leaves the estimate unsure and the nominal
speed kept (``segment=``; the speed-robustness must-show of issue 13 is not met there). The upper
harmonics of a long comb resolve the band where the 1x line cannot: harmonic k spans k times the
band. This asks whether they carry the speed: every FEMTO group (20 snapshots of one run, start or
end of life, their spectra averaged as ``import-rig`` does), started from nominals that put the true
shaft (the platform's regulated 1800 / 1650 / 1500 rpm) at 0.90-1.10 x of it, read with a comb of
``H`` harmonics that must resolve the band at harmonic ``H`` (``resolve_harmonic=H``). Right: within
2 % of the truth (the slip band); wrong: beyond, and sure.

Prints one row per comb length and, per group, each reading (error against the truth, or unsure);
last line ``wrong_and_sure=<count at the longest comb>``.

Usage: python benchmarks/snapshot_speed_probe.py [--harmonics 10,30,60] [--starts 0.9,0.97,1,1.03,1.1]
       [--results snapshot_speed_probe]
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from speed_estimate import starts_arg

HERE = Path(__file__).resolve().parent
STARTS = (0.9, 0.94, 0.97, 1.0, 1.03, 1.06, 1.1)


def groups(rigdata: Path) -> list:
    """(group name, joined snapshots, rate Hz, snapshot length, true shaft Hz, cage order) per FEMTO group."""
    from rotorfault.datasets.importers import _groups, _load_group, read_rig_manifest
    from rotorfault.datasets.recipes import make_manifest

    with tempfile.TemporaryDirectory() as tmp:
        manifest = Path(tmp) / "femto.toml"
        manifest.write_text(make_manifest("femto", rigdata / "FEMTO"))
        out = []
        for name, members in sorted(_groups(read_rig_manifest(manifest)[0]), key=lambda g: g[0]):  # as import-rig groups them
            x, rate, segment = _load_group(members, None)
            out.append((name, x, rate, segment, members[0].rpm / 60.0,
                        members[0].bearing.characteristic_orders()["ftf"]))
    return out


def _combs(text: str) -> tuple[int, ...]:
    """``--harmonics``: comma-separated comb lengths, whole numbers >= 1 (an argparse type)."""
    try:
        combs = tuple(int(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated whole numbers, got {text!r}") from None
    if any(h < 1 for h in combs):
        raise argparse.ArgumentTypeError(f"comb lengths must be >= 1, got {text!r}")
    return combs


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--harmonics", type=_combs, default=(10, 30, 60), help="comb lengths to read (comma-separated)")
    ap.add_argument("--starts", type=starts_arg, default=STARTS, help="true shaft / nominal ratios")
    ap.add_argument("--results", default="snapshot_speed_probe", help="name of the table in benchmarks/results (.md)")
    args = ap.parse_args(argv)
    starts, combs = args.starts, args.harmonics
    from rotorfault.datasets.rigdata import rigdata_root
    from rotorfault.datasets.speed import estimate_shaft_hz

    rigdata = Path(rigdata_root())
    if not (rigdata / "FEMTO").is_dir():
        raise SystemExit(f"no FEMTO recordings under {rigdata}: set ROTORFAULT_RIGDATA")
    data = groups(rigdata)
    lines = ["# The speed estimate on FEMTO's 0.1 s snapshots with longer combs", "",
             (f"{len(data)} groups of 20 snapshots x {len(starts)} starts (true shaft / nominal: "
              f"{', '.join(map(str, starts))}); right: within 2 % of the regulated speed."), "",
             "| harmonics (resolving the band at the last) | right | unsure | wrong and sure |", "|---|---|---|---|"]
    detail, wrong = [], 0
    for h in combs:
        counts = {"right": 0, "unsure": 0, "wrong": 0}
        for name, x, rate, segment, true_hz, cage in data:
            cells = []
            for s in starts:
                e = estimate_shaft_hz(x, rate, true_hz / s, harmonics=h, segment=segment, cage_order=cage,
                                      resolve_harmonic=h)
                if e.unsure:
                    counts["unsure"] += 1
                    cells.append("unsure")
                    continue
                err = e.shaft_hz / true_hz - 1
                counts["right" if abs(err) <= 0.02 else "wrong"] += 1
                cells.append(f"{err:+.1%}")
            detail.append(f"| {h} | {name} | " + " | ".join(cells) + " |")
        wrong = counts["wrong"]
        lines.append(f"| {h} | {counts['right']} | {counts['unsure']} | {counts['wrong']} |")
        print(lines[-1], flush=True)
    lines += ["", "Each reading (found / true - 1, or unsure), per start:", "",
              "| harmonics | group | " + " | ".join(f"{s:g}" for s in starts) + " |",
              "|---|---|" + "---|" * len(starts), *detail]
    out = HERE / "results" / f"{args.results}.md"
    out.parent.mkdir(exist_ok=True)
    out.write_text("\n".join(lines) + "\n")
    print(f"{out}: {len(detail)} rows of readings\nwrong_and_sure={wrong}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
