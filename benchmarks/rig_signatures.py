"""What the real recordings show: the envelope-analysis reading of every recording of
the development rigs, beside the CNN trained on synthetic data only.

For each target (the same imports as ``sim2real.py``), ``rotorfault.models.signatures``
reads each recording's envelope spectrum (1 s segments, averaged) and names the fault
whose line series stands out, or ``normal``. Where the reading and the label disagree,
the label's signature is not in the data: no diagnoser that reads bearing-fault
signatures can get those recordings right, however realistic its training data. The
table gives, per class, the recordings whose reading agrees with their label, and the
balanced accuracy of the reading itself (a training-free classical baseline) at two
thresholds, beside the CNN's (from ``results/sim2real.json`` when present).

With ``--sim2real DIR`` (the ``--work`` of a sim2real run), the CNN's balanced accuracy is
also given on the recordings whose reading agrees with their label: what the diagnoser
trained on synthetic data achieves where the data carries the signature it is meant to read.

Run: python benchmarks/rig_signatures.py [--targets cwru12k,cwru48k,femto,mfpt] [--work DIR]
     [--sim2real DIR]
Writes benchmarks/results/rig_signatures.md (summary and per-recording tables).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from sim2real import REPO, TARGETS

HERE = Path(__file__).resolve().parent
THRESHOLDS = (3.0, 2.0)


def main() -> None:
    from rotorfault.datasets.importers import import_rig
    from rotorfault.datasets.recipes import make_manifest
    from rotorfault.datasets.rigdata import rigdata_root
    from rotorfault.models.signatures import audit, class_counts, markdown

    ap = argparse.ArgumentParser()
    ap.add_argument("--targets", default="cwru12k,cwru48k,femto,mfpt")
    ap.add_argument("--work", default=str(REPO / "out" / "rig_signatures"))
    ap.add_argument("--sim2real", help="work folder of a sim2real run (its report_*.json files)")
    args = ap.parse_args()
    root = rigdata_root()
    if not (root / "MANIFEST.json").is_file():
        raise SystemExit(f"real rig data not found at {root}; set ROTORFAULT_RIGDATA")
    cnn = _cnn_scores(HERE / "results" / "sim2real.json")
    summary = [("| rig | labels | recordings | recordings whose reading agrees with the label | "
               "reading bal. acc. (threshold 3 / 2) | CNN, synthetic only (order envelope / time) "
               "| CNN on the recordings that agree (order envelope / time) |"),
               "|---|---|---|---|---|---|---|"]
    details = []
    for name in args.targets.split(","):
        if name not in TARGETS:
            raise SystemExit(f"unknown target {name!r} (known: {', '.join(TARGETS)})")
        _, _, recipe, rkw, ikw, labels, folder = TARGETS[name]
        d = Path(args.work) / name
        d.mkdir(parents=True, exist_ok=True)
        (d / "rig.toml").write_text(make_manifest(recipe, root / folder, **rkw))
        import_rig(d / "rig.toml", d / "real", overwrite=True, **ikw)
        reports = [audit(d / "real", labels=labels, threshold=t) for t in THRESHOLDS]
        counts = class_counts(reports[0])
        agree = ", ".join(f"{c} {v['agree']}/{v['recordings']}" for c, v in sorted(counts.items()))
        acc = " / ".join(f"{r['window_balanced_accuracy']:.3f}" for r in reports)
        c = cnn.get(name, {})
        cnn_txt = " / ".join(f"{c[k]:.3f}" if k in c else "-" for k in ("order_envelope", "time"))
        on_agree = _cnn_where_reading_agrees(Path(args.sim2real) / name, reports[0]) if args.sim2real else {}
        agree_txt = " / ".join(f"{on_agree[k]:.3f}" if k in on_agree else "-" for k in ("order_envelope", "time"))
        summary.append(f"| {name} | {labels} | {reports[0]['recordings']} | {agree} | {acc} | {cnn_txt} "
                       f"| {agree_txt} |")
        details += ["", f"### {name}", "", markdown(reports[0]).replace(str(REPO) + "/", "")]
        print(summary[-1], flush=True)
    text = "\n".join(["Balanced accuracies over windows (each window counted with its recording's reading).",
                      "", *summary, *details]) + "\n"
    out = HERE / "results"
    out.mkdir(exist_ok=True)
    (out / "rig_signatures.md").write_text(text)
    print("\n".join(summary))


def _cnn_where_reading_agrees(folder: Path, reading: dict) -> dict:
    """Mean over seeds of the CNN's window balanced accuracy on the recordings whose
    reading agrees with their label, from the evaluate reports in ``folder``."""
    agree = {r["recording"] for r in reading["per_recording"] if r["verdict"] == r["label"]}
    out: dict = {}
    for f in sorted(folder.glob("report_*.json")):
        rep = json.loads(f.read_text())
        hits: dict = {}
        for v in rep["per_recording"].get("votes", []):
            if v["recording"] in agree:
                h = hits.setdefault(v["label"], [0, 0])
                h[0] += v["predicted"].get(v["label"], 0)
                h[1] += sum(v["predicted"].values())
        if hits:
            out.setdefault(rep["input"], []).append(sum(a / n for a, n in hits.values()) / len(hits))
    return {k: sum(v) / len(v) for k, v in out.items()}


def _cnn_scores(path: Path) -> dict:
    """Mean balanced accuracy per (target, input) from a sim2real results file, if any."""
    if not path.is_file():
        return {}
    acc: dict = {}
    for r in json.loads(path.read_text()):
        acc.setdefault(r["target"], {}).setdefault(r["input"], []).append(r["balanced_accuracy"])
    return {t: {k: sum(v) / len(v) for k, v in d.items()} for t, d in acc.items()}


if __name__ == "__main__":
    main()
