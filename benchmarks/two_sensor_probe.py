"""FEMTO's second accelerometer: the user-route ensemble scored on the horizontal channel (the
one sim2real imports), on the vertical one, and on both fused (class probabilities averaged per
window, the two sensors' windows being the same stretch of time).

A per-window probe of whether a second sensor settles the weak end-of-life windows that one
sensor leaves near the decision boundary. Needs the user_femto run of ``benchmarks/sim2real.py``
(``--keep``): it reads ``<work>/user_femto/real`` and imports the vertical channel beside it.

Usage: python benchmarks/two_sensor_probe.py --work W [--run run_order_envelope_seed0_corpus0_members3]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch


def probabilities(cfg: dict, model, data: Path):
    """Each window's class probabilities, its stored label and recording, as evaluate cuts them."""
    from rotorfault.datasets.corpus import CorpusDataset
    from rotorfault.models.evaluate import model_inputs

    ds = CorpusDataset(data, in_memory=True, verify=False)
    X, stored, runs, _, _ = model_inputs(cfg, ds)
    with torch.no_grad():
        p = torch.softmax(model(torch.from_numpy(np.ascontiguousarray(X))), 1).numpy()
    return p, np.asarray(stored), np.asarray(runs)


def main() -> None:
    import rotorfault as rf
    from rotorfault.datasets.labels import get_mapping
    from rotorfault.datasets.recipes import make_manifest
    from rotorfault.datasets.rigdata import rigdata_root
    from rotorfault.models.train import load_model

    ap = argparse.ArgumentParser()
    ap.add_argument("--work", required=True, help="sim2real --work folder holding user_femto")
    ap.add_argument("--run", default="run_order_envelope_seed0_corpus0_members3")
    args = ap.parse_args()
    d = Path(args.work) / "user_femto"
    if not (d / args.run).is_dir() or not (d / "real").is_dir():
        raise SystemExit(f"{d}: no {args.run} or real/: run sim2real.py --targets user_femto --keep first")
    vertical = d / "real_vertical"
    if not vertical.is_dir():
        (d / "rig_vertical.toml").write_text(make_manifest("femto", rigdata_root() / "FEMTO", column=5))
        rf.import_rig(d / "rig_vertical.toml", vertical, window=2560)  # as sim2real imports the horizontal
    model, cfg = load_model(d / args.run)
    ph, sh, rh = probabilities(cfg, model, d / "real")
    pv, sv, rv = probabilities(cfg, model, vertical)
    if list(rh) != list(rv) or list(sh) != list(sv):
        raise SystemExit("the two channels' windows do not line up")
    classes, mapping = cfg["classes"], get_mapping(cfg["labels"])
    y = np.array([classes.index(mapping(s)) for s in sh])
    normal = classes.index("normal")
    print(f"{len(y)} windows, {len(set(rh))} recordings; classes {classes}")
    print("| sensor | balanced accuracy | windows wrong, per recording |")
    print("|---|---|---|")
    for name, p in (("horizontal", ph), ("vertical", pv), ("both, probabilities averaged", (ph + pv) / 2)):
        pred = p.argmax(1)
        ba = np.mean([np.mean(pred[y == c] == c) for c in range(len(classes)) if np.any(y == c)])
        wrong = {r: np.mean(pred[rh == r] != y[rh == r]) for r in sorted(set(rh))}
        print(f"| {name} | {ba:.3f} | " + (", ".join(f"{r} {w:.0%}" for r, w in wrong.items() if w) or "none") + " |")
    print("\np(normal) per window, horizontal / vertical:")
    for r in sorted(set(rh)):
        k = rh == r
        print(f"  {r:28s} {classes[y[k][0]]:7s} " + " ".join(f"{a:.2f}/{b:.2f}" for a, b in zip(ph[k, normal], pv[k, normal])))


if __name__ == "__main__":
    main()
