"""The alarm threshold (``evaluate --fault-threshold``, ``--false-alarm-rate``), measured: what it costs and what it saves.

For each trained run and the real (or emulated) corpus it was scored on: balanced accuracy per window,
the same on the recordings whose fault the envelope reading sees, the share of windows of the worst
healthy recording called faulty, and the share called faulty on featureless healthy machines (pure
white, pink and modal noise at the corpus's rate, speed, level and length: ``false_alarm_probe``'s),
at each threshold, at the thresholds each false-alarm rate sets (a constant-false-alarm-rate detector:
``null_threshold``), and with the most probable class. Probabilities are computed once
per run and corpus; each threshold is a different call on them.

Usage: python benchmarks/alarm_threshold.py --pair NAME=RUN_DIR:CORPUS_DIR:BEARING [--pair ...]
       [--thresholds 0.5,0.6,0.7,0.8,0.9] [--rates 0.01,0.02,0.05] [--recording-rates 0.05] [--noise 4]
       [--results alarm_threshold]
  e.g. --pair cwru12k=out/sim2real/user_cwru12k/run_order_envelope_seed0_corpus0_members3:out/sim2real/user_cwru12k/real:cwru_6205
  (BEARING: the rig preset of the noise recordings' manifest)
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent


def in_memory(cfg: dict, data: Path):
    """``data`` in memory on the channel the model of ``cfg`` reads."""
    from rotorfault.models.evaluate import model_corpus

    return model_corpus(cfg, data, in_memory=True)


def probabilities(model, cfg: dict, ds):
    """(probabilities per window, stored label mapped, recording per window) of ``model`` on ``ds``."""
    from rotorfault.datasets.labels import get_mapping
    from rotorfault.models.evaluate import model_inputs
    from rotorfault.models.train import predict_proba

    X, stored, runs, _, _ = model_inputs(cfg, ds)
    mapping = get_mapping(cfg["labels"])
    return predict_proba(model, X), np.array([mapping(s) for s in stored]), np.asarray(runs)


def scores(classes, calls, true, runs, seen) -> dict:
    """Balanced accuracy over windows (all, and on the ``seen`` recordings) and the worst healthy
    recording's share of windows called faulty."""
    def balanced(mask):
        rec = [np.mean(calls[mask & (true == c)] == i) for i, c in enumerate(classes) if np.any(mask & (true == c))]
        return float(np.mean(rec)) if rec else float("nan")

    k = classes.index("normal") if "normal" in classes else None
    healthy = [float(np.mean(calls[runs == r] != k)) for r in dict.fromkeys(runs[true == "normal"])] if k is not None else []
    return {"all": balanced(np.ones(len(true), bool)), "seen": balanced(np.isin(runs, list(seen))),
            "worst_healthy": max(healthy) if healthy else float("nan")}


def _calls(p, classes, t, runs, gates=None):
    """``alarm_calls`` at one threshold, or at each recording's (``t`` a dict by run id: ``recording_calls``,
    with evaluate's recording ``gates`` where given)."""
    from rotorfault.models.evaluate import alarm_calls, recording_calls

    return recording_calls(p, classes, runs, t, gates) if isinstance(t, dict) else alarm_calls(p, classes, t)


def noise_corpus(ds, bearing: str, tmp: Path, count: int) -> Path:
    """Featureless healthy recordings at the first recording of ``ds``'s rate, speed, RMS level and length."""
    import rotorfault as rf
    from false_alarm_probe import featureless

    first = ds.meta["run_id"][0]
    rows = [k for k in ds.indices if ds.meta["run_id"][k] == first]
    x = np.concatenate([ds.window(k)[0] for k in rows])
    fs, rpm = float(ds.meta["fs_hz"][rows[0]]), float(ds.meta["rpm"][rows[0]])
    lines = ["[defaults]", 'format = "npy"', f"fs_hz = {fs:g}", 'units = "m/s2"', f"rpm = {rpm:.4f}",
             'label = "normal"', "speed_exact = true", f'bearing = "{bearing}"', ""]
    for name, y in featureless(max(len(x), int(20 * fs)), fs, float(np.std(x)), count).items():
        np.save(tmp / f"{name}.npy", y.astype(np.float32))
        lines += ["[[recording]]", f'path = "{name}.npy"', f'group = "{name}"', ""]
    (tmp / "rig.toml").write_text("\n".join(lines))
    rf.import_rig(tmp / "rig.toml", tmp / "noise", overwrite=True)
    return tmp / "noise"


def main(argv=None) -> int:
    from rotorfault.models.evaluate import (
        _recording_thresholds,
        _window_shapes,
        alarm_calls,
        gate_rows,
        null_threshold,
    )
    from rotorfault.models.metrics import FALSE_ALARM_RATE
    from rotorfault.models.train import load_model
    from sim2real import _reading, _seen

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--pair", action="append", required=True, help="NAME=RUN_DIR:CORPUS_DIR:BEARING")
    ap.add_argument("--thresholds", default="0.5,0.6,0.7,0.8,0.9")
    ap.add_argument("--rates", default="0.01,0.02,0.05", help="false-alarm rates (evaluate --false-alarm-rate)")
    ap.add_argument("--recording-rates", default="",
                    help="evaluate --recording-alarm-rate values, each with the default --false-alarm-rate")
    ap.add_argument("--noise", type=int, default=4, help="recordings of each kind of pure noise")
    ap.add_argument("--results", default="alarm_threshold")
    args = ap.parse_args(argv)
    thresholds = [float(t) for t in args.thresholds.split(",")]
    rates = [float(v) for v in args.rates.split(",")]
    recording_rates = [float(v) for v in args.recording_rates.split(",") if v]
    out = [("| run | fault threshold | balanced accuracy | on the seen recordings | worst healthy recording "
            "called faulty | pure noise called faulty (mean / worst recording) |"), "|---|---|---|---|---|---|"]
    for pair in args.pair:
        name, paths = pair.split("=", 1)
        run, data, bearing = paths.split(":")
        run, data = Path(run), Path(data)
        model, cfg = load_model(run)
        ds = in_memory(cfg, data)
        p, true, runs = probabilities(model, cfg, ds)
        classes = cfg["classes"]
        healthy = "normal" in classes
        with tempfile.TemporaryDirectory() as tmp:
            seen = _seen(_reading(data, cfg["labels"], Path(tmp)))
            if healthy:
                noise = in_memory(cfg, noise_corpus(ds, bearing, Path(tmp), args.noise))
                pn, _, nruns = probabilities(model, cfg, noise)
        rows = [(None, "most probable")]
        if healthy:  # without a normal class there is nothing to call instead of a fault
            shapes = _window_shapes(cfg, ds)
            rows += [(t, f"{t:g}") for t in thresholds]
            for r in rates:
                t = null_threshold(model, cfg, shapes, r)
                rows.append((t, f"false-alarm rate {r:g} (threshold {t:.3f})"))
            for b in recording_rates:  # per recording: ({run id: threshold}, label), then with the recording gate
                t2, per = _recording_thresholds(model, cfg, shapes, runs, FALSE_ALARM_RATE, b, gate=True)
                w = [row["window_rate"] for row in per.values()]
                at = {r: row["threshold"] for r, row in per.items()}
                label = f"recording alarm rate {b:g} (window rates {min(w):.4f}-{max(w):.4f})"
                gates = gate_rows(per, p, classes, runs, t2)  # evaluate's default: the gate, stand-out recordings
                rows += [(at, label), ({r: row["threshold"] for r, row in per.items()}, label + " and gate", gates)]
        for t, label, *gates in rows:
            s = scores(classes, _calls(p, classes, t, runs, *gates), true, runs, seen)
            cell = "-"
            if healthy:
                # per-recording thresholds: the noise at the most lenient of them (the worst case for false alarms)
                tn = min(t.values()) if isinstance(t, dict) else t
                faulty = alarm_calls(pn, classes, tn) != classes.index("normal")
                per = [float(np.mean(faulty[nruns == r])) for r in dict.fromkeys(nruns)]
                cell = f"{np.mean(per):.1%} / {max(per):.1%}"
            out.append(f"| {name} | {label} | {s['all']:.3f} | {s['seen']:.3f} | "
                       f"{s['worst_healthy']:.1%} | {cell} |")
        print(out[-1], flush=True)
    text = "\n".join(out) + "\n"
    print(text)
    (HERE / "results").mkdir(exist_ok=True)
    (HERE / "results" / f"{args.results}.md").write_text(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
