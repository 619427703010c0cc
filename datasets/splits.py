"""Leakage-free splits: whole groups (a synthetic run, a real recording) on one side only."""

from __future__ import annotations

from collections import defaultdict

import numpy as np


def group_split(labels, groups, fractions=(0.8, 0.2), seed: int = 0) -> list[np.ndarray]:
    """Window indices per split; every group falls in exactly one split.

    Stratified by label: the groups of each label are shuffled (seeded) and dealt to the
    splits so that each split gets about its fraction of every label's windows.
    """
    labels, groups = np.asarray(labels), np.asarray(groups)
    if len(labels) != len(groups):
        raise ValueError("labels and groups need the same length")
    fr = np.asarray(fractions, dtype=float)
    if np.any(fr < 0) or not np.isclose(fr.sum(), 1.0):
        raise ValueError(f"fractions must be >= 0 and sum to 1, got {fractions}")
    rng = np.random.default_rng(seed)
    by_label = defaultdict(list)
    group_label, group_size = {}, defaultdict(int)
    for lab, g in zip(labels, groups):
        group_size[g] += 1
        if g in group_label and group_label[g] != lab:
            lab = group_label[g]  # a group with mixed labels stays with its first label
        group_label.setdefault(g, lab)
    for g, lab in group_label.items():
        by_label[lab].append(g)
    assign = {}
    for lab in sorted(by_label):
        gs = sorted(by_label[lab])
        rng.shuffle(gs)
        total = sum(group_size[g] for g in gs)
        filled = np.zeros(len(fr))
        for g in gs:
            # give the group to the split furthest below its target share
            deficit = fr * total - filled
            k = int(np.argmax(deficit))
            assign[g] = k
            filled[k] += group_size[g]
    split_of = np.array([assign[g] for g in groups])
    return [np.flatnonzero(split_of == k) for k in range(len(fr))]
