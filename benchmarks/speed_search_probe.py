"""Probe (not shipped): search the shaft speed with the model where the speed estimate is unsure.

FEMTO's 0.1 s snapshots cannot carry the speed, so an injected speed error reaches the model.
The detector's answer to an unknown nuisance parameter is to maximise over it (a generalised
likelihood-ratio test): per recording, tell the model every speed within +-T of the one it was
given, keep the one at which the recording's windows look most faulty (mean fault probability),
and call the windows there, a fault at probability >= the threshold. This prints, for the
binary (fault / normal) models ``sim2real.py`` left in ``--work``:

1. on the real recordings, per injected error (the speed told is the manifest's x (1 + error)):
   balanced accuracy per window with the speed told and with the search, and the false alarms
   per healthy recording (mean over models, and the worst recording of any model);
2. on the synthetic held-out windows of one model (its own split): the false alarms of the search
   at 0.5, and the threshold that brings them back to what the model has at the known speed
   (at least 1 %), with the fault recall there: the threshold a user could set without real data.

Run: python benchmarks/speed_search_probe.py --work out/sim2real [--target user_femto]
     [--tolerance 0.15] [--thresholds 0.5,0.65] [--errors 0,0.03,-0.03,0.06,-0.06,0.1,-0.1]
     [--results speed_search_probe]   (docs/SIM2REAL.md, round 11)
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch
from rotorfault.datasets.corpus import CorpusDataset
from rotorfault.datasets.labels import get_mapping
from rotorfault.datasets.splits import group_split
from rotorfault.models.evaluate import model_corpus, model_inputs
from rotorfault.models.train import load_model, transform_windows

HERE = Path(__file__).resolve().parent
STEP = 0.01  # speed grid, as a fraction of the speed told


def _fault_probability(model, cfg, X) -> np.ndarray:
    """1 - p(normal) per input row."""
    with torch.no_grad():
        p = torch.softmax(model(torch.from_numpy(np.ascontiguousarray(X))), 1).numpy()
    return 1.0 - p[:, cfg["classes"].index("normal")]


def real_windows(run: Path, real: Path, grid: np.ndarray) -> list[dict]:
    """Per speed factor 1 + e of ``grid``: the real windows cut and read as ``evaluate`` does with
    that speed told (fault probability, true label, recording)."""
    model, cfg = load_model(run)
    mapping = get_mapping(cfg["labels"])
    out = []
    for e in grid:
        ds = model_corpus(cfg, real, in_memory=True)
        ds.meta["shaft_hz"] = np.asarray(ds.meta["shaft_hz"], dtype=float) * (1 + e)
        X, stored, runs, _, _ = model_inputs(cfg, ds)
        out.append({"p": _fault_probability(model, cfg, X), "true": np.array([mapping(x) for x in stored]),
                    "runs": np.asarray(runs, dtype=str)})
    return out


def score(per_e: list[dict], grid: np.ndarray, error: float, tolerance: float | None, threshold: float):
    """(balanced accuracy, false alarms per healthy recording) with the speed told x (1 + error),
    searched within +-tolerance (None: not searched)."""
    told = int(np.argmin(abs(grid - error)))
    search = [told] if tolerance is None else [i for i, e in enumerate(grid) if abs(e - error) <= tolerance + 1e-9]
    hits: dict[str, list] = {}
    alarms = []
    for rec in np.unique(per_e[told]["runs"]):
        def mean_p(i, rec=rec):
            sel = per_e[i]["runs"] == rec
            return per_e[i]["p"][sel].mean() if sel.any() else -1.0
        best = max(search, key=mean_p)
        sel = per_e[best]["runs"] == rec
        calls = per_e[best]["p"][sel] >= threshold
        truth = per_e[best]["true"][sel][0]
        hits.setdefault(truth, []).extend(calls == (truth != "normal"))
        if truth == "normal":
            alarms.append(float(calls.mean()))
    return float(np.mean([np.mean(v) for v in hits.values()])), alarms


def synthetic_threshold(run: Path, tolerance: float, step: float = 0.02) -> dict:
    """The search on the model's own held-out synthetic runs: false alarms at 0.5, and the
    threshold that brings them back to the known-speed rate (at least 1 %), with fault recall."""
    model, cfg = load_model(run)
    model.eval()
    ds = CorpusDataset(cfg["corpus"], channels=[cfg["channel"]], labels=cfg["labels"], classes=cfg["classes"],
                       in_memory=True, verify=False)
    _, va = group_split(ds.mapped_labels, ds.groups(), (0.8, 0.2), cfg["seed"])
    grid = np.round(np.arange(-tolerance, tolerance + 1e-9, step), 4)
    P = np.empty((len(grid), len(va)))
    for g, e in enumerate(grid):
        def windows(e=e):
            for k in va:
                m = ds.row_meta(int(k))
                m["shaft_hz"] *= 1 + e
                yield ds.window(int(k)), m
        P[g] = _fault_probability(model, cfg, transform_windows(windows(), len(va), cfg["input"], cfg["transform"]))
    runs, normal = np.asarray(ds.meta["run_id"])[va], ds.mapped_labels[va] == "normal"
    searched = np.empty(len(va))
    for r in np.unique(runs):
        sel = runs == r
        searched[sel] = P[int(np.argmax(P[:, sel].mean(axis=1))), sel]
    known = P[int(np.argmin(abs(grid)))]
    alpha = max(float(np.mean(known[normal] >= 0.5)), 0.01)
    tau = float(np.quantile(searched[normal], 1 - alpha))
    return {"model": run.name, "healthy_windows": int(normal.sum()), "fa_known": float(np.mean(known[normal] >= 0.5)),
            "fa_searched": float(np.mean(searched[normal] >= 0.5)), "alpha": alpha, "threshold": tau,
            "recall_known": float(np.mean(known[~normal] >= 0.5)), "recall_searched": float(np.mean(searched[~normal] >= tau))}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", required=True, help="the --work folder of a sim2real.py run")
    ap.add_argument("--target", default="user_femto")
    ap.add_argument("--tolerance", type=float, default=0.15,
                    help="search range, a fraction of the speed told (import-rig's default speed tolerance)")
    ap.add_argument("--thresholds", default="0.5,0.65")
    ap.add_argument("--errors", default="0,0.03,-0.03,0.06,-0.06,0.1,-0.1")
    ap.add_argument("--results", default="speed_search_probe")
    ap.add_argument("--skip-synthetic", action="store_true",
                    help="only the real recordings (the synthetic threshold study reads the whole corpus 31 times)")
    ap.add_argument("--runs", default="run_order_envelope_seed*_corpus*",
                    help="the models in the target's folder (a glob; sim2real --members leaves ..._membersN and "
                         "its members alone, ..._membersN_memberI)")
    args = ap.parse_args()
    d = Path(args.work) / args.target
    runs = sorted(p for p in d.glob(args.runs) if (p / "model.pt").exists())
    if not runs:
        raise SystemExit(f"no models in {d} (run benchmarks/sim2real.py --targets {args.target} --corpus-seeds ... first)")
    errors = [float(x) for x in args.errors.split(",")]
    reach = max(abs(e) for e in errors) + args.tolerance
    grid = np.round(np.arange(-reach, reach + 1e-9, STEP), 4)
    per_model = [real_windows(r, d / "real", grid) for r in runs]
    syn = None if args.skip_synthetic else synthetic_threshold(runs[0], args.tolerance)
    thresholds = [float(x) for x in args.thresholds.split(",")] + ([] if syn is None else [syn["threshold"]])
    lines = [f"# Speed searched with the model ({args.target}, {len(runs)} models; not shipped)", "",
             (f"Per recording the speed told is searched within +-{args.tolerance:.0%} ({STEP:.0%} steps) for the "
             "largest mean fault probability; balanced accuracy per window (mean over models); false alarms: "
             "share of each healthy recording's windows called faulty, mean, and the worst recording of any model."), "",
             "| mode | " + " | ".join(f"{e:+.0%} error" for e in errors) + " | false alarms at 0 % (worst) |",
             "|---|" + "---|" * len(errors) + "---|"]
    modes = [("the speed told", None, 0.5)] + [
        (f"searched +-{args.tolerance:.0%}, fault at p >= {t:.2f}"
         + (" (set on synthetic data)" if syn is not None and t == syn["threshold"] else ""),
         args.tolerance, t) for t in thresholds]
    alarm_rows = []
    for name, tol, t in modes:
        cells, fa0, fa_cells = [], None, []
        for e in errors:
            res = [score(pm, grid, e, tol, t) for pm in per_model]
            cells.append(f"{np.mean([r[0] for r in res]):.3f}")
            fa = (np.mean([np.mean(r[1]) for r in res]), max(max(r[1]) for r in res))
            fa_cells.append(f"{fa[0]:.1%} ({fa[1]:.0%})")
            if e == 0:
                fa0 = fa
        lines.append(f"| {name} | " + " | ".join(cells) + f" | {fa0[0]:.1%} ({fa0[1]:.0%}) |")
        alarm_rows.append(f"| {name} | " + " | ".join(fa_cells) + " |")
    lines += ["", "False alarms at each injected error: mean over healthy recordings and models (worst recording).", "",
              "| mode | " + " | ".join(f"{e:+.0%} error" for e in errors) + " |", "|---|" + "---|" * len(errors),
              *alarm_rows]
    if syn is not None:
        lines += ["", (f"Synthetic held-out windows of {syn['model']} (search +-{args.tolerance:.0%}, "
              f"{syn['healthy_windows']} healthy windows): false alarms {syn['fa_known']:.1%} at the known speed, "
              f"{syn['fa_searched']:.1%} searched at 0.5; the threshold for {syn['alpha']:.1%} is "
              f"{syn['threshold']:.2f}, where fault recall is {syn['recall_searched']:.3f} "
              f"(known speed: {syn['recall_known']:.3f}).")]
    text = "\n".join(lines)
    (HERE / "results" / f"{args.results}.md").write_text(text + "\n")
    print(text)


if __name__ == "__main__":
    main()
