"""Classification metrics from a confusion matrix (rows: true class, columns: predicted)."""

from __future__ import annotations

import numpy as np

# evaluate's default alarm threshold: the one at which this share of featureless windows (white noise
# shaped as the data's) is called faulty (``rotorfault.models.evaluate.null_threshold``)
FALSE_ALARM_RATE = 0.02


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
