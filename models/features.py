"""Classic condition-monitoring features, fuzzy entropy, and the feature-extractor benchmark.

Feature sets (per window):
- ``time``: RMS, peak, crest factor, kurtosis, skewness, shape factor, impulse factor;
- ``envelope``: envelope-spectrum amplitude (over its median) at 1-3 x the shaft, FTF,
  BPFO, BPFI and 2 x BSF orders, plus the spectral-kurtosis band (max SK and its centre
  frequency over the sampling rate, a light kurtogram over three window lengths);
- ``entropy``: fuzzy entropy (Chen et al. 2007, the paper's complexity measure) of the
  standardised window's first 1024 samples, m = 2, r = (0.2, 2), as EntropyHub ``FuzzEn``.
A multinomial logistic regression (standardised features, L2) is trained on the synthetic
corpus and tested on the evaluation corpus.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np
import scipy.signal
import scipy.stats
import torch
from numba import njit
from rotorfault.datasets.corpus import CorpusDataset
from rotorfault.generator.signal import envelope_spectrum
from rotorfault.generator.storage import generated_from

from .metrics import confusion_matrix, summary

FEATURE_SETS = ("time", "envelope", "entropy", "all")
ENTROPY_SAMPLES = 1024


@njit(cache=True)
def fuzzy_entropy(x, m=2, r1=0.2, r2=2.0, tau=1):
    """Fuzzy entropy FuzzyEn(m, r) with the membership exp(-d^r2 / r1) (EntropyHub default).

    Templates of dimension m and m + 1 over the same N - m tau starting points, each minus
    its own mean; d = Chebyshev distance; FuzzyEn = ln(phi_m) - ln(phi_m+1).
    """
    n_all = x.shape[0]
    n = n_all - m * tau
    if n < 2:
        return math.nan
    tm = np.empty((n, m))
    tm1 = np.empty((n, m + 1))
    for i in range(n):
        s = 0.0
        for k in range(m):
            s += x[i + k * tau]
        mu = s / m
        s1 = s + x[i + m * tau]
        mu1 = s1 / (m + 1)
        for k in range(m):
            tm[i, k] = x[i + k * tau] - mu
            tm1[i, k] = x[i + k * tau] - mu1
        tm1[i, m] = x[i + m * tau] - mu1
    phi_m = 0.0
    phi_m1 = 0.0
    for i in range(n - 1):
        for j in range(i + 1, n):
            d = 0.0
            for k in range(m):
                v = abs(tm[i, k] - tm[j, k])
                d = max(d, v)
            phi_m += math.exp(-(d ** r2) / r1)
            d1 = 0.0
            for k in range(m + 1):
                v = abs(tm1[i, k] - tm1[j, k])
                d1 = max(d1, v)
            phi_m1 += math.exp(-(d1 ** r2) / r1)
    return math.log(phi_m) - math.log(phi_m1)


def time_features(x: np.ndarray) -> np.ndarray:
    x = x - x.mean()
    rms = math.sqrt(float(np.mean(x**2))) + 1e-30
    peak = float(np.max(np.abs(x)))
    mean_abs = float(np.mean(np.abs(x))) + 1e-30
    return np.array([math.log(rms), math.log(peak + 1e-30), peak / rms, scipy.stats.kurtosis(x),
                     scipy.stats.skew(x), rms / mean_abs, peak / mean_abs])


def envelope_features(x: np.ndarray, meta: dict) -> np.ndarray:
    fs = float(meta["fs_hz"])
    f, a = envelope_spectrum(x, fs, (min(500.0, 0.05 * fs), 0.45 * fs))
    a = a / (np.median(a[1:]) + 1e-30)
    out = []
    for key in ("shaft_hz", "ftf_hz", "bpfo_hz", "bpfi_hz", "bsf_hz"):
        base = float(meta[key]) * (2 if key == "bsf_hz" else 1)
        for k in (1, 2, 3):
            f0 = k * base
            sel = (f > f0 * 0.98 - (f[1] - f[0])) & (f < f0 * 1.02 + (f[1] - f[0]))
            out.append(math.log1p(float(a[sel].max())) if sel.any() else 0.0)
    sk_best, f_best = -np.inf, 0.0
    for nper in (64, 128, 256):
        if len(x) < 4 * nper:
            continue
        _, _, z = scipy.signal.stft(x, fs=fs, nperseg=nper, noverlap=nper // 2)
        p = np.abs(z) ** 2
        sk = np.mean(p**2, axis=1) / (np.mean(p, axis=1) ** 2 + 1e-30) - 2
        i = int(np.argmax(sk[1:])) + 1
        if sk[i] > sk_best:
            sk_best, f_best = float(sk[i]), i * fs / nper
    out += [math.log1p(max(sk_best, 0.0)), f_best / fs]
    return np.array(out)


def entropy_features(x: np.ndarray) -> np.ndarray:
    seg = x[:ENTROPY_SAMPLES]
    seg = (seg - seg.mean()) / (seg.std() + 1e-30)
    return np.array([fuzzy_entropy(np.ascontiguousarray(seg, dtype=np.float64))])


def extract(ds: CorpusDataset, which: str) -> tuple[np.ndarray, float]:
    """Feature matrix of ``ds`` for set ``which`` and the time per window (s)."""
    t0 = time.perf_counter()
    rows = []
    for k in ds.indices:
        x = ds.window(k)[0].astype(np.float64)
        meta = ds.row_meta(int(k))
        parts = []
        if which in ("time", "all"):
            parts.append(time_features(x))
        if which in ("envelope", "all"):
            parts.append(envelope_features(x, meta))
        if which in ("entropy", "all"):
            parts.append(entropy_features(x))
        rows.append(np.concatenate(parts))
    return np.nan_to_num(np.array(rows)), (time.perf_counter() - t0) / max(len(ds), 1)


def fit_logistic(X: np.ndarray, y: np.ndarray, n_classes: int, l2: float = 1e-2, seed: int = 0):
    """Multinomial logistic regression on z-scored features (LBFGS); returns a predictor."""
    mu, sd = X.mean(0), X.std(0) + 1e-9
    Xt = torch.tensor((X - mu) / sd, dtype=torch.float64)
    yt = torch.tensor(y)
    W = torch.zeros(X.shape[1], n_classes, dtype=torch.float64, requires_grad=True)
    b = torch.zeros(n_classes, dtype=torch.float64, requires_grad=True)
    counts = np.bincount(y, minlength=n_classes).astype(float)
    weight = torch.tensor(counts.sum() / np.maximum(counts, 1) / n_classes)
    opt = torch.optim.LBFGS([W, b], max_iter=500, line_search_fn="strong_wolfe")

    def closure():
        opt.zero_grad()
        loss = torch.nn.functional.cross_entropy(Xt @ W + b, yt, weight=weight) + l2 * (W**2).sum()
        loss.backward()
        return loss

    opt.step(closure)
    Wn, bn = W.detach().numpy(), b.detach().numpy()
    return lambda Z: np.argmax(((Z - mu) / sd) @ Wn + bn, axis=1)


def bench_features(corpus: str | Path, data: str | Path, labels: str = "location", run: str | None = None) -> str:
    """Train on ``corpus``, test on ``data``; one Markdown table, the CNN beside when given."""
    train_ds = CorpusDataset(corpus, channels=[CorpusDataset(corpus, verify=False).channels[0]], labels=labels, in_memory=True)
    if train_ds.manifest.get("origin") != "synthetic":  # as train: the classifiers learn from synthetic data only
        raise ValueError(f"{corpus}: bench-features trains on a synthetic corpus (origin = synthetic); real data "
                         "is for evaluation (the second argument)")
    test_ds = CorpusDataset(data, channels=[CorpusDataset(data, verify=False).channels[0]], labels=labels,
                            classes=train_ds.classes, in_memory=True)
    if generated_from(test_ds.manifest, train_ds.manifest.get("config_hash")):  # each scored on its training windows
        raise ValueError(f"{data} is the training corpus {corpus} (the same config and seed): test on a corpus "
                         "of another seed (generate --seed N) or on real recordings")
    known = test_ds.targets >= 0
    if not known.any():
        raise ValueError(f"{data}: none of its labels ({sorted(set(test_ds.mapped_labels))}) is among the "
                         f"training classes {train_ds.classes}")
    lines = [(f"train {corpus} ({len(train_ds)} windows) -> test {data} ({int(known.sum())} scored windows), "
             f"labels {labels}: {', '.join(train_ds.classes)}"), "",
             "| extractor | balanced accuracy | macro-F1 | time per window (ms) |", "|---|---|---|---|"]
    for which in FEATURE_SETS:
        Xtr, _ = extract(train_ds, which)
        Xte, per = extract(test_ds, which)
        clf = fit_logistic(Xtr, train_ds.targets, len(train_ds.classes))
        pred = clf(Xte)
        s = summary(confusion_matrix(test_ds.targets[known], pred[known], len(train_ds.classes)), train_ds.classes)
        lines.append(f"| {which} + logistic regression | {s['balanced_accuracy']:.3f} | {s['macro_f1']:.3f} | {1e3 * per:.2f} |")
    if run is not None:
        from .evaluate import evaluate

        t0 = time.perf_counter()
        r = evaluate(run, data)
        per = (time.perf_counter() - t0) / max(r["windows"], 1)
        trained_on = json.loads((Path(run) / "config.json").read_text()).get("corpus_config_hash")
        other = "" if trained_on == train_ds.manifest.get("config_hash") else ", trained on another corpus"
        lines.append(f"| CNN ({r['input']}{other}) | {r['balanced_accuracy']:.3f} | {r['macro_f1']:.3f} | "
                     f"{1e3 * per:.2f} |")
    return "\n".join(lines)
