"""Speed robustness: balanced accuracy of a trained diagnoser when the real recordings' speed
is known only nominally, with and without the tacholess speed estimate.

For each target, the rig manifest's rpm of every recording is moved by +-E % (alternating
sign: a motor set-point or a belt ratio away from the shaft), the recordings are imported
with ``--speed exact`` (the wrong speed believed) and with the estimate (default), and the
model trained by ``benchmarks/sim2real.py`` on synthetic data only is evaluated on both.
Also per speed: the accuracy at each distinct nominal speed of the recordings.

Usage: python benchmarks/speed_robustness.py [--work out/sim2real] [--targets cwru12k,mfpt]
       [--errors 0,3,6,10] [--seed 0 | --run FOLDER] [--results NAME]   (needs the sim2real runs of those targets;
       the user route: --work <sim2real --work> --targets user_cwru12k,user_cwru48k,user_mfpt,user_femto)
"""

from __future__ import annotations

import argparse
import re
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
REPO = HERE.parent


def shifted_manifest(text: str, error: float) -> str:
    """The manifest with every recording's rpm scaled by 1 +- error, the sign alternating from one
    recording to the next; recordings stitched into one group (``group = ...``) share theirs."""
    signs: dict[str, int] = {}
    blocks = re.split(r"(?m)^(?=\[\[recording\]\])", text)
    for n, block in enumerate(blocks):
        g = re.search(r'^group = "([^"]*)"', block, flags=re.MULTILINE)
        key = g.group(1) if g else f"#{n}"
        sign = signs.setdefault(key, 1 if len(signs) % 2 == 0 else -1)
        blocks[n] = re.sub(r"^rpm = ([0-9.eE+-]+)", lambda m, sign=sign: f"rpm = {float(m.group(1)) * (1 + sign * error):.3f}",
                           block, flags=re.MULTILINE)
    return "".join(blocks)


def main(argv=None) -> int:
    from rotorfault.datasets.corpus import CorpusDataset
    from rotorfault.datasets.importers import import_rig
    from rotorfault.models.evaluate import evaluate

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--work", default=str(REPO / "out" / "sim2real"))
    ap.add_argument("--targets", default="cwru12k,cwru48k,mfpt,femto")
    ap.add_argument("--errors", default="0,3,6,10", help="injected speed errors in %%")
    ap.add_argument("--input", default="order_envelope")
    ap.add_argument("--seed", type=int, default=0, help="which sim2real training seed's run")
    ap.add_argument("--results", default="speed_robustness", help="name of the table in benchmarks/results (.md)")
    ap.add_argument("--run", default=None,
                    help="the model's folder in each target's folder (sim2real's run_<input>_seed<S>_corpus<C>"
                         "[_members<N>]); default: run_<input>, or run_<input>_seed<S> with --seed")
    args = ap.parse_args(argv)
    work = Path(args.work)
    errors = [float(e) / 100 for e in args.errors.split(",")]
    rows = []
    for target in args.targets.split(","):
        manifest = work / target / "rig.toml"
        name = args.run or (f"run_{args.input}" if args.seed == 0 else f"run_{args.input}_seed{args.seed}")
        run = work / target / name
        if not manifest.is_file() or not run.is_dir():
            print(f"{target}: no {manifest} or {run}: run benchmarks/sim2real.py first; skipped")
            continue
        real = CorpusDataset(work / target / "real", verify=False)
        window = int(real.manifest["window_length"])
        text = manifest.read_text()
        line = {"target": target}
        with tempfile.TemporaryDirectory() as d:
            for e in errors:
                m = Path(d) / f"m{e}.toml"
                m.write_text(shifted_manifest(text, e))
                for mode in ("exact", "estimate"):
                    out = Path(d) / f"r_{e}_{mode}"
                    import_rig(m, out, window=window, speed=mode)
                    rep = evaluate(run, out)
                    line[(e, mode)] = rep["balanced_accuracy"]
                    if e == 0 and mode == "estimate":
                        ds = CorpusDataset(out, verify=False)
                        line["per_speed"] = _per_speed(rep, ds)
                print(target, {k: round(v, 3) for k, v in line.items() if isinstance(k, tuple)}, flush=True)
        rows.append(line)
    head = "| rig | speed used | " + " | ".join(f"{e * 100:g} % error" for e in errors) + " | drop at the largest |"
    lines = ["# Speed robustness (synthetic-only diagnoser, order-envelope input)", "", head,
             "|---|---|" + "---|" * len(errors) + "---|"]
    for r in rows:
        for mode, name in (("exact", "nominal believed"), ("estimate", "tacholess estimate")):
            vals = [r[(e, mode)] for e in errors]
            lines.append(f"| {r['target']} | {name} | " + " | ".join(f"{v:.3f}" for v in vals)
                         + f" | {vals[0] - vals[-1]:+.3f} |")
    lines += ["", "Per nominal speed (0 % error, estimate on):", ""]
    for r in rows:
        lines.append(f"- {r['target']}: " + ", ".join(f"{k:g} rpm: {v:.3f}" for k, v in r["per_speed"].items()))
    text = "\n".join(lines) + "\n"
    print(text)
    (HERE / "results").mkdir(exist_ok=True)
    (HERE / "results" / f"{args.results}.md").write_text(text)
    return 0


def _per_speed(report: dict, ds) -> dict:
    """Per-recording vote accuracy grouped by the recordings' nominal rpm (rounded to 10 rpm)."""
    votes = report["per_recording"].get("votes") or []
    speed = {}
    for run, rpm in zip(ds.meta["run_id"], ds.meta.get("rpm_nominal", ds.meta["rpm"])):
        speed.setdefault(str(run), round(float(rpm), -1))
    by = {}
    for v in votes:
        by.setdefault(speed.get(v["recording"]), []).append(v["vote"] == v["label"])
    return {k: float(np.mean(v)) for k, v in sorted(by.items()) if k is not None}


if __name__ == "__main__":
    raise SystemExit(main())
