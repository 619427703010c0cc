"""Classification metrics from a confusion matrix (rows: true class, columns: predicted)."""

from __future__ import annotations

import numpy as np

# evaluate's default alarm threshold: the one at which this share of featureless windows (white noise
# shaped as the data's) is called faulty (``rotorfault.models.evaluate.null_threshold``)
FALSE_ALARM_RATE = 0.02

# a healthy recording is flagged where more than this share of its windows is called faulty (issue 13's
# false-alarm criterion; ``recording_window_rate``)
RECORDING_SHARE = 0.05
# evaluate's default chance that a featureless recording has more than RECORDING_SHARE of its windows called
# faulty: each recording's windows are called at the per-window rate its window count allows (round 33)
RECORDING_ALARM_RATE = 0.05


def recording_window_rate(n_windows: int, recording_rate: float, cap: float = FALSE_ALARM_RATE,
                          share: float = RECORDING_SHARE) -> float:
    """The largest per-window false-alarm rate (<= ``cap``) at which a featureless recording of
    ``n_windows`` windows, each called faulty independently at that rate, has more than ``share`` of
    them called faulty with probability <= ``recording_rate``: the binomial tail
    P(X > floor(share n)) <= recording_rate, X ~ B(n, p), solved for p. A recording too short for any
    false window within ``share`` needs p = 1 - (1 - recording_rate)^(1/n); at 2 % a window, one of
    12 windows is called faulty in 21 % of featureless 12-window recordings."""
    if not (isinstance(n_windows, (int, np.integer)) and n_windows >= 1):
        raise ValueError(f"n_windows must be a whole number >= 1, got {n_windows!r}")
    for name, v in (("recording_rate", recording_rate), ("cap", cap), ("share", share)):
        if not 0 < v < 1:
            raise ValueError(f"{name} must be a fraction in (0, 1), got {v!r}")
    from scipy.stats import binom

    allowed = int(np.floor(share * n_windows + 1e-9))
    if binom.sf(allowed, n_windows, cap) <= recording_rate:
        return float(cap)
    lo, hi = 0.0, float(cap)  # the tail rises with p: bisect to 1e-12 of the cap
    for _ in range(45):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if binom.sf(allowed, n_windows, mid) <= recording_rate else (lo, mid)
    return lo


def confusion_matrix(y_true, y_pred, n_classes: int) -> np.ndarray:
    cm = np.zeros((n_classes, n_classes), dtype=np.int64)
    np.add.at(cm, (np.asarray(y_true), np.asarray(y_pred)), 1)
    return cm


def summary(cm: np.ndarray, classes: list[str]) -> dict:
    """Balanced accuracy and macro-F1 over the classes present in the data (support > 0)."""
    support = cm.sum(axis=1)
    predicted = cm.sum(axis=0)
    tp = np.diag(cm).astype(float)
    recall = np.divide(tp, support, out=np.zeros_like(tp), where=support > 0)
    precision = np.divide(tp, predicted, out=np.zeros_like(tp), where=predicted > 0)
    f1 = np.divide(2 * precision * recall, precision + recall, out=np.zeros_like(tp),
                   where=(precision + recall) > 0)
    present = support > 0
    return {
        "balanced_accuracy": float(recall[present].mean()) if present.any() else float("nan"),
        "macro_f1": float(f1[present].mean()) if present.any() else float("nan"),
        "accuracy": float(tp.sum() / max(cm.sum(), 1)),
        "per_class_recall": {c: float(recall[i]) for i, c in enumerate(classes) if present[i]},
        "windows_per_class": {c: int(support[i]) for i, c in enumerate(classes)},
        "confusion_matrix": cm.tolist(),
        "classes": list(classes),
    }
