"""Training a diagnoser on a synthetic corpus; model selection on held-out synthetic runs only.

The corpus is split by ``run_id`` (no run on both sides), stratified by label. Inputs are
computed once (``time``: pre-whitened, standardised windows; ``order_envelope``: envelope
spectrum of the pre-whitened signal on a fixed order grid); the time input is augmented on
the fly (noise at a random SNR, circular shift, polarity). The state with the best balanced
accuracy on the held-out runs is kept (early stopping); real data is never seen.
"""

from __future__ import annotations

import itertools
import json
import logging
import math
import multiprocessing as mp
import time
from collections import deque
from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import torch
from rotorfault.datasets.augment import SNAPSHOT_S, join_snapshots
from rotorfault.datasets.corpus import CorpusDataset
from rotorfault.datasets.labels import mapping_pairs
from rotorfault.datasets.splits import group_split
from rotorfault.datasets.transforms import apply_to_chunk, make_transform, transform_params
from rotorfault.generator.limits import is_number, is_whole
from rotorfault.generator.output import replaced_folder
from rotorfault.generator.processes import main_hidden, usable_cores, workers_born_ignoring_sigint
from rotorfault.generator.progress import progress as bar
from rotorfault.generator.storage import generated_from
from torch import nn

from .cnn import WDCNN, Ensemble
from .metrics import confusion_matrix, summary

INPUTS = ("time", "order_envelope")


# below this many shaft revolutions per window, envelope lines (FTF sidebands 0.4 order
# apart, BPFO / 2 x BSF about 1 order apart on a 6205) are no longer resolved
MIN_REVOLUTIONS = 8
# the order-envelope model is told a shaft speed off by up to this fraction (uniform, per
# window): the residual error of a tacholess estimate or of a tachometer-less nameplate
SPEED_JITTER = 0.02
# share of the training windows (order-envelope input) cut into snapshots of SNAPSHOT_S and joined
# in a random order, as run-to-failure recordings are imported (datasets/augment.py). At the
# general config's 10 000 windows it lifted every one of six models (two corpora, three seeds) on
# stitched snapshots (FEMTO 0.833 -> 0.894) and on continuous recordings (CWRU 0.688 -> 0.724), with
# no false alarm on any healthy recording (docs/SIM2REAL.md, round 10). At 3000 windows one corpus
# of two had raised CWRU's healthy record to 13-32 % (round 8). 0: continuous windows only.
SNAPSHOT_FRACTION = 0.5
ARCHITECTURE = 2  # 2: position-aware spectral head, pre-whitened inputs (saved in config.json)
# models trained (seeds seed..seed+MEMBERS-1) and saved as one ensemble. Its accuracy is the members'
# mean, but a single seed's false alarms depend on where a healthy recording's windows happen to start:
# over four cut phases single models called up to 8 % of CWRU's healthy windows and one of FEMTO's
# Bearing3_1-start's two faulty, two ensembles of three per rig at most 2.8 % and none; what every
# member calls (another FEMTO corpus), the ensemble still calls (docs/SIM2REAL.md, round 12)
MEMBERS = 3
# the input transform (half of a 10 000-window training run on one core) runs on a process pool
# from this many windows (below, starting the pool costs more than it saves), in chunks of
# INPUT_CHUNK, on at most INPUT_POOL_MAX processes
INPUT_POOL_MIN = 1000
INPUT_CHUNK = 200
INPUT_POOL_MAX = 8


def prepare_inputs(ds: CorpusDataset, input_kind: str, transform: dict | None = None,
                   speed_jitter: float = 0.0, rng: np.random.Generator | None = None,
                   progress: bool = False, joined: np.ndarray | None = None,
                   join_rng: np.random.Generator | None = None, workers: int | None = None) -> np.ndarray:
    """All windows of ``ds`` through the input transform (the kind's defaults, or the
    parameters saved with a model): (n, channels, length) float32. ``speed_jitter`` (a
    fraction) tells the transform a shaft speed off by up to that much, uniformly drawn per
    window from ``rng``: training for speeds that are known only nominally. ``joined``: a
    boolean per window of ``ds``; those are cut into snapshots (a length drawn from
    ``SNAPSHOT_S`` with ``join_rng``) joined in a random order first (``join_snapshots``).
    ``workers``: processes for the transform (``transform_windows``)."""
    def meta(k):
        m = ds.row_meta(int(k))
        if speed_jitter > 0:
            m["shaft_hz"] = m["shaft_hz"] * (1 + rng.uniform(-speed_jitter, speed_jitter))
        return m

    def window(j, k):
        x = ds.window(k)
        if joined is not None and joined[j]:
            x = join_snapshots(x, float(ds.meta["fs_hz"][k]), float(join_rng.choice(SNAPSHOT_S)), join_rng)
        return x

    return transform_windows(((window(j, k), meta(k)) for j, k in enumerate(ds.indices)), len(ds.indices),
                             input_kind, transform, progress, workers)


def window_revolutions(ds: CorpusDataset) -> float:
    """Shaft revolutions per window: as defined (windows in revolutions), else the median over
    the windows of length / fs x shaft speed."""
    if ds.manifest.get("window_revolutions") is not None:
        return float(ds.manifest["window_revolutions"])
    return float(ds.manifest["window_length"]) / float(ds.manifest["fs_hz"]) * float(np.median(ds.meta["shaft_hz"]))


def transform_windows(windows, n: int, input_kind: str, transform: dict | None = None,
                      progress: bool = False, workers: int | None = None) -> np.ndarray:
    """``n`` pairs ``(signal[channels, length], meta)`` through the input transform. ``windows`` is
    consumed in order here (any random draws behind it stay in this process); the transforms run
    on ``workers`` processes (default: the usable cores, one below INPUT_POOL_MIN windows), chunk
    by chunk, with the same result as on one."""
    tr = make_transform(input_kind, transform)
    if workers is None:
        workers = 1 if n < INPUT_POOL_MIN else min(usable_cores(), INPUT_POOL_MAX)
    if mp.current_process().daemon:  # a daemonic worker (a pool's) may not start processes of its own
        workers = 1
    items = bar(windows, n, "inputs", "window", progress)
    out = None

    def put(j, x):
        nonlocal out
        if out is None:
            out = np.empty((n,) + x.shape[1:], dtype=np.float32)
        out[j:j + len(x)] = x

    if workers <= 1:
        for j, (w, meta) in enumerate(items):
            put(j, tr(w, meta)[None])
        return out
    # spawn, as generate's pool: no fork of a process that holds torch's threads; processes start
    # inside submit, there as generate starts its own (any caller's __main__, Ctrl-C while they boot)
    with ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn")) as ex:
        pending, j, it = deque(), 0, iter(items)
        while chunk := list(itertools.islice(it, INPUT_CHUNK)):
            with main_hidden(), workers_born_ignoring_sigint():
                pending.append((j, ex.submit(apply_to_chunk, tr, chunk)))
            j += len(chunk)
            while len(pending) > 2 * workers:  # a bounded number of chunks in flight (memory)
                k, fut = pending.popleft()
                put(k, fut.result())
        for k, fut in pending:
            put(k, fut.result())
    return out


def train(corpus: str | Path, out: str | Path, input_kind: str = "order_envelope", labels: str = "location",
          channel: str | None = None, epochs: int = 15, seed: int = 0, batch_size: int = 64,
          lr: float = 2e-3, val_fraction: float = 0.2, val_corpus: str | Path | None = None,
          log=print, verify: bool = True, speed_jitter: float = SPEED_JITTER,
          snapshot_fraction: float = SNAPSHOT_FRACTION, members: int = MEMBERS, overwrite: bool = False,
          transform: dict | None = None) -> dict:
    """Train and write ``out/model.pt``, ``config.json``, ``curves.png``, ``train.log``.

    Model selection uses the held-out runs of ``corpus``, or, when given, the whole of
    ``val_corpus``: a synthetic corpus built with a *different* randomisation (another rig
    structure, other ranges) of the same bearing, which rewards models that generalise beyond one
    simulator setting; an order-envelope model cannot be ranked on another bearing's fault
    orders, and training warns where they differ.
    ``out`` must be new or empty, or an earlier run of ours with ``overwrite`` (replaced only when
    the new one is complete: a trained model is not lost to a repeated command); training stops
    with an error on a non-finite loss, saving nothing.
    ``speed_jitter``: the shaft speed the order-envelope input is told is off by up to this
    fraction; ``snapshot_fraction``: this share of the training windows (not the held-out ones)
    is cut into short snapshots joined in a random order, as run-to-failure recordings are.
    Both for the order-envelope input only.
    ``members`` (default MEMBERS): train that many models, member ``i`` exactly as a run of seed
    ``seed + i`` (its own split, draws and initialisation), saved as one ensemble that averages
    their class probabilities: steadier calls on healthy recordings than any one seed
    (docs/SIM2REAL.md, round 12), for ``members`` times the training time; 1: one model.
    ``transform``: options of the input transform over its defaults (``transform_params``, e.g.
    ``{"fast_length": True}``), saved with the model, which is then always fed that input.
    """
    if input_kind not in INPUTS:
        raise ValueError(f"input_kind (--input) must be one of {', '.join(INPUTS)}, got {input_kind!r}")
    if not is_whole(epochs) or epochs < 1:
        raise ValueError(f"epochs (--epochs) must be an integer >= 1, got {epochs!r}")
    if not is_whole(seed) or seed < 0:
        raise ValueError(f"seed (--seed) must be an integer >= 0, got {seed!r}")
    if not 0 <= speed_jitter < 0.5:
        raise ValueError(f"speed_jitter must be in [0, 0.5), got {speed_jitter}")
    if not 0 <= snapshot_fraction <= 1:
        raise ValueError(f"snapshot_fraction (--snapshot-fraction) must be in [0, 1], got {snapshot_fraction}")
    _check_members(members, "members (--members)")
    params = transform_params(input_kind, transform)
    if not is_whole(batch_size) or batch_size < 1:
        raise ValueError(f"batch_size must be an integer >= 1, got {batch_size!r}")
    if not is_number(lr) or not 0 < lr < math.inf:
        raise ValueError(f"lr (the learning rate) must be a number > 0, got {lr!r}")
    if val_corpus is None and (not is_number(val_fraction)
                               or not 0 < val_fraction < 1):  # with a validation corpus it is not used
        raise ValueError(f"val_fraction (the held-out share of the runs) must be in (0, 1), got {val_fraction!r}")
    mapping_pairs(labels)  # a malformed mapping is refused before anything is read or written
    out = Path(out)
    # the caller's global torch RNG is left as it was
    with replaced_folder(out, _run_owned, "training run", overwrite=overwrite) as tmp, \
            torch.random.fork_rng(devices=[]), \
            _file_logger(tmp / "train.log") as logger:
        return _train_into(corpus, tmp, out, input_kind, labels, channel, epochs, seed, batch_size, lr,
                           val_fraction, val_corpus, log, verify, logger, speed_jitter, snapshot_fraction, members,
                           params)


RUN_FILES = ("model.pt", "config.json", "curves.png", "train.log")


def _run_owned(folder: Path, names: list[str]) -> set[str] | None:
    """A training run's files, when ``config.json`` is ours (it names the architecture)."""
    try:
        ours = "architecture" in json.loads((folder / "config.json").read_text())
    except (OSError, ValueError, TypeError):
        return None
    return set(RUN_FILES) if ours else None


def _train_into(corpus, out: Path, final: Path, input_kind, labels, channel, epochs, seed, batch_size, lr,
                val_fraction, val_corpus, log, verify, logger, speed_jitter, snapshot_fraction, members,
                transform: dict) -> dict:

    def say(msg):
        logger.info(msg)
        if log:
            log(msg)

    t_start = time.perf_counter()
    probe = CorpusDataset(corpus, verify=False)
    ch = channel or probe.channels[0]
    ds = CorpusDataset(corpus, channels=[ch], labels=labels, in_memory=True, verify=verify)
    if ds.manifest.get("origin") != "synthetic":
        raise ValueError(f"{corpus}: training takes a synthetic corpus (origin = synthetic); real data is for evaluation")
    classes = ds.classes
    if len(classes) < 2:
        raise ValueError(f"{corpus}: need at least two classes after mapping {labels!r}, got {classes}")
    if input_kind != "order_envelope" and ds.manifest.get("window_revolutions") is not None:
        raise ValueError(f"{corpus}: its windows are {ds.manifest['window_revolutions']:g} shaft revolutions, so "
                         f"their sample count varies with speed; the {input_kind} input needs windows of one "
                         "sample count (window.length): use --input order_envelope or regenerate with window.length")
    if input_kind != "order_envelope":
        speed_jitter = snapshot_fraction = 0.0
    val = None
    if val_corpus is not None:
        vds = CorpusDataset(val_corpus, channels=[CorpusDataset(val_corpus, verify=False).channels[0]], labels=labels,
                            classes=classes, in_memory=True, verify=verify)
        if vds.manifest.get("origin") != "synthetic":
            raise ValueError(f"{val_corpus}: the validation corpus must be synthetic (real data is never used)")
        if generated_from(vds.manifest, ds.manifest.get("config_hash")):  # selection on the training windows
            raise ValueError(f"{val_corpus} is the training corpus (the same config and seed): its windows are the "
                             "ones trained on; give a corpus of another seed (generate --seed N), or leave --val "
                             "out to select on held-out runs")
        keep = vds.targets >= 0
        val = (prepare_inputs(vds, input_kind, transform)[keep], vds.targets[keep])
        other = _other_bearing(ds, vds) if input_kind == "order_envelope" else None
        if other:
            say(f"warning: {val_corpus} is of another bearing ({other}): an order-envelope model reads lines "
                "at its own bearing's fault orders, so that corpus cannot rank its epochs (held-out scores of "
                "0.36-0.46 on 4 classes, docs/SIM2REAL.md round 11); validate on a corpus of the same bearing")
    folded = sorted({(str(a), str(b)) for a, b in zip(ds.stored_labels, ds.mapped_labels) if a != b})
    if folded:
        say(f"labels {labels!r}: " + ", ".join(f"{a} -> {b}" for a, b in folded))
    held = {str(a) for a in ds.stored_labels}
    unused = sorted(set(mapping_pairs(labels)) - held)
    if unused:  # a typo in a from=to pair would otherwise train on the classes unmapped, without a word
        say(f"warning: label mapping {labels!r} maps {', '.join(unused)}, which {corpus} has no window of "
            f"(its labels: {', '.join(sorted(held))})")
    if input_kind == "order_envelope":
        revs = window_revolutions(ds)
        if revs < MIN_REVOLUTIONS:
            say(f"warning: windows span {revs:.1f} shaft revolutions (order resolution {1 / revs:.2f}); fault "
                f"lines 0.4-1 order apart blur together: use windows of >= {MIN_REVOLUTIONS} revolutions")
    fits = []
    for i in range(members):
        tag = f"member {i + 1}/{members} (seed {seed + i}): " if members > 1 else ""
        fits.append(_fit(ds, corpus, input_kind, transform, classes, ch, epochs, seed + i, batch_size, lr,
                         val_fraction, val, speed_jitter, snapshot_fraction, lambda msg, tag=tag: say(tag + msg)))
    nets = [f["model"] for f in fits]
    model = nets[0] if members == 1 else Ensemble(nets)
    torch.save(model.state_dict(), out / "model.pt")
    bests = [f["best"] for f in fits]
    X_shape = fits[0]["input_shape"]
    config = {"architecture": ARCHITECTURE, "input": input_kind, "transform": transform,
              "labels": labels, "classes": classes, "channel": ch,
              "in_channels": int(X_shape[0]), "input_shape": list(X_shape),
              "window_length": ds.manifest["window_length"], "fs_hz": ds.manifest["fs_hz"],
              "window_revolutions": ds.manifest.get("window_revolutions"),
              "seed": seed, "members": members, "epochs": epochs, "corpus": str(Path(corpus).resolve()),
              "speed_jitter": speed_jitter, "snapshot_fraction": snapshot_fraction,
              "corpus_config_hash": ds.manifest.get("config_hash"),
              # the orders an order-envelope model reads its faults at: evaluate names data of another bearing
              "fault_orders": fault_orders(ds),
              "validation": str(Path(val_corpus).resolve()) if val_corpus else "held-out runs of the corpus",
              # an ensemble's members each hold out their own runs, so no split is held out from all
              # of them: the figure is the members' mean, each on its own held-out runs
              "heldout_balanced_accuracy": float(np.mean(bests)), "history": fits[0]["history"],
              "train_s": round(time.perf_counter() - t_start, 1),  # wall time: reading, inputs and epochs
              "torch_threads": torch.get_num_threads()}
    if members > 1:
        config.update(member_seeds=[seed + i for i in range(members)], member_heldout_balanced_accuracy=bests,
                      member_history=[f["history"] for f in fits])
    (out / "config.json").write_text(json.dumps(config, indent=2) + "\n")
    _plot_curves([f["history"] for f in fits], out / "curves.png")
    what = (f"held-out synthetic balanced accuracy {bests[0]:.3f}" if members == 1 else
            f"{members} members, held-out synthetic balanced accuracy {', '.join(f'{b:.3f}' for b in bests)}")
    say(f"saved {final / 'model.pt'} ({what})")
    return config


def _fit(ds: CorpusDataset, corpus, input_kind, transform, classes, ch, epochs, seed, batch_size, lr, val_fraction,
         val, speed_jitter, snapshot_fraction, say) -> dict:
    """One model trained with ``seed`` (split, input draws, initialisation, batches), the state with
    the best held-out balanced accuracy kept: ``{"model", "best", "history", "input_shape"}``.
    ``val``: ``(inputs, targets)`` of a validation corpus, else the held-out runs of ``ds``."""
    t0 = time.perf_counter()
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    if val is None:
        tr_idx, va_idx = group_split(ds.mapped_labels, ds.groups(), (1 - val_fraction, val_fraction), seed)
    else:
        tr_idx = np.arange(len(ds))
    X = _training_inputs(ds, input_kind, transform, tr_idx, seed, speed_jitter, snapshot_fraction)
    bad = ~np.isfinite(X).reshape(len(X), -1).all(axis=1)
    if bad.any():
        raise ValueError(f"{corpus}: {int(bad.sum())} windows hold non-finite values (first: window "
                         f"{int(np.flatnonzero(bad)[0])}); regenerate the corpus")
    y = ds.targets
    Xv, yv = (X[va_idx], y[va_idx]) if val is None else val
    if len(yv) == 0:
        raise ValueError(f"{corpus}: {len(set(ds.groups()))} runs are too few to hold any out for model selection "
                         "(a run is never split); generate more windows (several runs per class) or give a validation corpus (val_corpus, --val)")
    small = np.bincount(yv[yv >= 0], minlength=len(classes))
    if small.min() < 10:  # below this the held-out balanced accuracy moves by 0.1 with one window
        say(f"warning: the held-out split has {int(small.min())} windows of its smallest class "
            f"({', '.join(f'{c} {n}' for c, n in zip(classes, small))}): its balanced accuracy is noisy; "
            "generate more windows or give a validation corpus (val_corpus, --val)")
    say(f"corpus {corpus}: {len(ds)} windows, {len(set(ds.groups()))} runs, classes {[str(c) for c in classes]}, "
        f"channel {ch}, input {input_kind} {X.shape[1:]}, train {len(tr_idx)} / held-out {len(yv)} "
        f"windows ({time.perf_counter() - t0:.1f} s to prepare)")
    model = WDCNN(X.shape[1], len(classes), input_kind)
    opt = torch.optim.AdamW(model.parameters(), lr=lr, weight_decay=1e-3)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=lr, total_steps=epochs * max(1, -(-len(tr_idx) // batch_size)))
    counts = np.bincount(y[tr_idx], minlength=len(classes)).astype(float)
    weight = torch.tensor(counts.sum() / np.maximum(counts, 1) / len(classes), dtype=torch.float32)
    loss_fn = nn.CrossEntropyLoss(weight=weight, label_smoothing=0.1)
    Xt, yt = torch.from_numpy(X), torch.from_numpy(y)
    shaft_lines = _shaft_line_profiles(input_kind, X.shape[-1])
    history, best, best_state = [], -1.0, None
    for epoch in range(epochs):
        model.train()
        order = rng.permutation(tr_idx)
        total, n = 0.0, 0
        for b in range(0, len(order), batch_size):
            idx = order[b:b + batch_size]
            xb = _augment(Xt[idx], input_kind, rng, shaft_lines)
            opt.zero_grad()
            loss = loss_fn(model(xb), yt[idx])
            if not torch.isfinite(loss):
                raise TrainingError(f"non-finite training loss at epoch {epoch + 1}: the inputs hold "
                                    "non-finite values or the learning rate is too high; nothing was saved")
            loss.backward()
            opt.step()
            sched.step()
            total += float(loss.detach()) * len(idx)
            n += len(idx)
        pred = predict(model, Xv)
        m = summary(confusion_matrix(yv, pred, len(classes)), classes)
        history.append({"epoch": epoch + 1, "train_loss": total / max(n, 1),
                        "heldout_balanced_accuracy": m["balanced_accuracy"]})
        say(f"epoch {epoch + 1:3d}  train loss {total / max(n, 1):.4f}  held-out synthetic balanced accuracy "
            f"{m['balanced_accuracy']:.3f}")
        if m["balanced_accuracy"] > best:
            best, best_state = m["balanced_accuracy"], {k: v.clone() for k, v in model.state_dict().items()}
    model.load_state_dict(best_state)
    model.eval()
    return {"model": model, "best": best, "history": history, "input_shape": tuple(X.shape[1:])}


def fault_orders(ds: CorpusDataset) -> dict[str, float] | None:
    """The corpus's fault orders (BPFO, BPFI: the median over windows of line frequency over shaft
    speed), or None where its bearing is unknown (no finite line frequencies)."""
    shaft = np.asarray(ds.meta["shaft_hz"], float)
    out = {}
    for k in ("bpfo", "bpfi"):
        if f"{k}_hz" not in ds.meta:
            return None
        r = np.asarray(ds.meta[f"{k}_hz"], float) / shaft
        r = r[np.isfinite(r)]
        if not len(r):
            return None
        out[k] = float(np.median(r))
    return out


def other_orders(model: dict, data: dict, tolerance: float = 0.02) -> str | None:
    """Where the fault orders ``data`` differ from ``model``'s by more than ``tolerance``, both
    orders of each (data's first), else None."""
    if all(abs(data[k] / model[k] - 1) <= tolerance for k in model):
        return None
    return ", ".join(f"{k.upper()} {data[k]:.2f} orders against {model[k]:.2f}" for k in model)


def _other_bearing(ds: CorpusDataset, vds: CorpusDataset, tolerance: float = 0.02) -> str | None:
    """``other_orders`` of the two corpora (the validation corpus ``vds`` against ``ds``)."""
    a, b = fault_orders(ds), fault_orders(vds)
    return None if a is None or b is None else other_orders(a, b, tolerance)


def _training_inputs(ds: CorpusDataset, input_kind: str, transform: dict, tr_idx: np.ndarray, seed: int,
                     speed_jitter: float, snapshot_fraction: float) -> np.ndarray:
    """The corpus's inputs: the speed told off by up to ``speed_jitter``, and a share
    ``snapshot_fraction`` of the training windows ``tr_idx`` joined from snapshots (the held-out
    windows stay as simulated, so model selection sees what the simulator made)."""
    join_rng = np.random.default_rng([seed, 0x5A95])
    joined = np.zeros(len(ds), dtype=bool)
    joined[tr_idx] = join_rng.random(len(tr_idx)) < snapshot_fraction
    return prepare_inputs(ds, input_kind, transform, speed_jitter=speed_jitter, rng=np.random.default_rng([seed, 0x5EED]),
                          joined=joined, join_rng=join_rng)


class TrainingError(RuntimeError):
    """Training cannot produce a usable model (non-finite loss)."""


def load_model(run: str | Path) -> tuple[nn.Module, dict]:
    """The trained model of ``run`` (state_dict loaded with weights_only=True) and its config: one
    ``WDCNN``, or an ``Ensemble`` of ``config["members"]`` of them."""
    run = Path(run)
    for f in ("model.pt", "config.json"):
        if not (run / f).is_file():
            raise ValueError(f"{run}: no {f} (not a training run directory)")
    try:
        config = json.loads((run / "config.json").read_text())
    except (ValueError, UnicodeDecodeError) as e:
        raise ValueError(f"{run}/config.json is not valid JSON ({e}): not a run train wrote, or edited") from None
    if not isinstance(config, dict):
        raise ValueError(f"{run}/config.json holds no JSON object: not a run train wrote")  # noqa: TRY004 - bad input, as the CLI reports it
    if config.get("architecture") != ARCHITECTURE:
        raise ValueError(f"{run}: trained by another rotorfault version (network architecture "
                         f"{config.get('architecture', 1)}, this one reads {ARCHITECTURE}); retrain it")
    n = config.get("members", 1)
    _check_members(n, f"{run}/config.json: members")
    _check_run_config(config, f"{run}/config.json")
    nets = [WDCNN(config["in_channels"], len(config["classes"]), config["input"]) for _ in range(n)]
    model = nets[0] if n == 1 else Ensemble(nets)
    try:
        state = torch.load(run / "model.pt", weights_only=True)
    except Exception as e:  # truncated, overwritten, not a state dict (zip, pickle or EOF errors alike)  # noqa: BLE001
        first = str(e).split(". ")[0].splitlines()[0][:100] if str(e) else type(e).__name__
        raise ValueError(f"{run}/model.pt cannot be read ({first}): damaged, or not written by train; "
                         "train again into a new folder") from None
    try:
        model.load_state_dict(state)
    except RuntimeError as e:  # keys or shapes that config.json does not describe
        raise ValueError(f"{run}/model.pt does not match its config.json ({n} member(s) of "
                         f"{config['in_channels']} channel(s), {len(config['classes'])} classes): {e}") from None
    model.eval()
    return model, config


def save_member(run: str | Path, i: int, out: str | Path) -> dict:
    """Member ``i`` of the trained ``run`` written to ``out`` as the run of its own seed
    (``model.pt``, ``config.json``: what ``train`` with ``members=1`` and that seed writes, less
    its log and curves), to score or ship one member alone; returns its config. ``out`` must be
    new, empty or an earlier run of ours."""
    model, cfg = load_model(run)
    n = cfg.get("members", 1)
    if not is_whole(i) or not 0 <= i < n:
        raise ValueError(f"{run} has {n} member(s) (0 to {n - 1}), not {i!r}")
    single = {k: v for k, v in cfg.items() if not k.startswith("member")}
    single["members"] = 1
    if n > 1:
        single.update(seed=cfg["member_seeds"][i], heldout_balanced_accuracy=cfg["member_heldout_balanced_accuracy"][i],
                      history=cfg["member_history"][i])
    net = model if n == 1 else model.members[i]
    with replaced_folder(out, _run_owned, "training run") as tmp:
        torch.save(net.state_dict(), tmp / "model.pt")
        (tmp / "config.json").write_text(json.dumps(single, indent=2) + "\n")
    return single


RUN_CONFIG_KEYS = ("input", "classes", "labels", "channel", "transform", "window_length", "fs_hz", "in_channels")


def _check_run_config(config: dict, where: str) -> None:
    """The keys of a run's config.json that loading and evaluating read, present and of their kind,
    so that an edited or truncated file is named rather than failing later with a KeyError."""
    missing = [k for k in RUN_CONFIG_KEYS if k not in config]
    if missing:
        raise ValueError(f"{where}: no {', '.join(missing)} (train writes them all; edited, or from another tool?)")
    if config["input"] not in INPUTS:
        raise ValueError(f"{where}: input must be one of {', '.join(INPUTS)}, got {config['input']!r}")
    classes = config["classes"]
    if (not isinstance(classes, list) or len(classes) < 2 or len(set(map(str, classes))) != len(classes)
            or not all(isinstance(c, str) and c for c in classes)):
        raise ValueError(f"{where}: classes must be a list of two or more distinct names, got {classes!r}")
    ch = config["in_channels"]
    if not is_whole(ch) or ch < 1:
        raise ValueError(f"{where}: in_channels must be an integer >= 1, got {ch!r}")


def _check_members(n, what: str) -> None:
    """``n`` must be a member count: an integer >= 1 (not a bool)."""
    if not is_whole(n) or n < 1:
        raise ValueError(f"{what} must be an integer >= 1, got {n!r}")


@torch.no_grad()
def predict_proba(model: nn.Module, X: np.ndarray, batch_size: int = 256) -> np.ndarray:
    """Class probabilities (n, classes) for inputs ``X`` (n, channels, length): the softmax of the
    model's output (an ensemble's is the log of its members' mean probability, so this is that mean)."""
    model.eval()
    out = [torch.softmax(model(torch.from_numpy(np.ascontiguousarray(X[b:b + batch_size]))), dim=1).numpy()
           for b in range(0, len(X), batch_size)]
    return np.concatenate(out) if out else np.zeros((0, 0), dtype=np.float32)


def predict(model: nn.Module, X: np.ndarray, batch_size: int = 256) -> np.ndarray:
    """Class indices for inputs ``X`` (n, channels, length): the most probable class of each."""
    return most_probable(predict_proba(model, X, batch_size))


def most_probable(proba: np.ndarray) -> np.ndarray:
    """The class index of each row of ``proba`` (``predict_proba``'s); none for no rows."""
    return proba.argmax(axis=1) if len(proba) else np.zeros(0, dtype=np.int64)


def _shaft_line_profiles(input_kind: str, length: int):
    """(3, length) unit bumps at orders 1, 2, 3 on the order-envelope grid, else None."""
    if input_kind != "order_envelope":
        return None
    from rotorfault.datasets.transforms import OrderEnvelope

    grid = OrderEnvelope(n_orders=length).orders
    width = 2 * (grid[1] - grid[0])
    return torch.from_numpy(np.stack([np.exp(-0.5 * ((grid - k) / width) ** 2) for k in (1, 2, 3)]).astype(np.float32))


def _augment(x: torch.Tensor, kind: str, rng: np.random.Generator, orders=None) -> torch.Tensor:
    n = x.shape[0]
    if kind == "time":
        shift = int(rng.integers(0, x.shape[-1]))
        x = torch.roll(x, shift, dims=-1)
        sign = torch.from_numpy(rng.choice([-1.0, 1.0], size=(n, 1, 1)).astype(np.float32))
        snr_db = rng.uniform(-5, 30, size=(n, 1, 1)).astype(np.float32)
        noise = torch.randn_like(x) * torch.from_numpy(10 ** (-snr_db / 20))
        x = sign * x + noise
        return (x - x.mean(-1, keepdim=True)) / (x.std(-1, keepdim=True) + 1e-6)
    # spectra: make the line *positions* the cue, not their heights (which differ between
    # rigs and sensors): random gain on the log-envelope, a shift of up to one order bin
    gain = torch.from_numpy(rng.uniform(0.5, 1.5, size=(n, 1, 1)).astype(np.float32))
    x = torch.roll(x * gain, int(rng.integers(-1, 2)), dims=-1)
    # nuisance shaft lines: real machines show 1x-3x (unbalance, misalignment, looseness)
    # whatever the bearing's condition, so they must not decide the class
    if orders is not None:
        heights = torch.from_numpy(rng.uniform(0, 2.0, size=(n, 1, 3)).astype(np.float32))
        heights = heights * torch.from_numpy((rng.random((n, 1, 3)) < 0.7).astype(np.float32))
        x = x + heights @ orders
    return x + 0.05 * torch.randn_like(x)


@contextmanager
def _file_logger(path: Path) -> Iterator[logging.Logger]:
    """A logger writing to ``path`` for the duration of the block (its file closed after)."""
    logger = logging.getLogger(f"rotorfault.train.{path}")
    logger.setLevel(logging.INFO)
    logger.handlers.clear()
    h = logging.FileHandler(path, mode="w")
    h.setFormatter(logging.Formatter("%(asctime)s %(message)s"))
    logger.addHandler(h)
    logger.propagate = False
    try:
        yield logger
    finally:
        h.close()
        logger.removeHandler(h)


def _plot_curves(histories, path: Path) -> None:
    """Training loss and held-out accuracy per epoch, one line per member (integer ticks); no
    backend switching."""
    from matplotlib.figure import Figure
    from matplotlib.ticker import MaxNLocator

    fig = Figure(figsize=(10, 3.5))
    ax = fig.subplots(1, 2)
    for i, history in enumerate(histories):
        ep = [h["epoch"] for h in history]
        label = f"member {i + 1}" if len(histories) > 1 else None
        ax[0].plot(ep, [h["train_loss"] for h in history], "o-", label=label)
        ax[1].plot(ep, [h["heldout_balanced_accuracy"] for h in history], "o-", label=label)
    ax[0].set(xlabel="epoch", ylabel="training loss (cross-entropy)")
    ax[1].set(xlabel="epoch", ylabel="held-out synthetic balanced accuracy", ylim=(0, 1))
    if len(histories) > 1:
        ax[1].legend(loc="lower right")
    for a in ax:
        a.xaxis.set_major_locator(MaxNLocator(integer=True))
    fig.tight_layout()
    fig.savefig(path, dpi=100)
