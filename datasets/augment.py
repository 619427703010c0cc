"""Training augmentation on raw windows, before the input transform: snapshots joined end to end.

Run-to-failure platforms record short snapshots (PRONOSTIA/FEMTO: 0.1 s every 10 s; XJTU-SY:
1.28 s a minute), and a window of 16 shaft revolutions is then several snapshots joined
(``import-rig`` with ``stitch``). Each join restarts the impact train at a random phase, so a
fault line that is sharp in a continuous window is broken into a speckled lobe about 1 / snapshot
wide. A diagnoser trained on continuous simulations only has never seen that and calls such
windows healthy. Cutting a share of the training windows into pieces and joining them in a
random order gives the same joins, from the run's own signal.
"""

from __future__ import annotations

import numpy as np

# snapshot lengths (s) drawn per joined window: the short records of run-to-failure sets and
# monitoring systems
SNAPSHOT_S = (0.05, 0.1, 0.2, 0.5)
# a window is joined only from this many pieces or more: a stitched record is several snapshots,
# and a window about one snapshot long (FEMTO's rig config: 0.1 s) is never stitched, so joins in
# two halves would teach a pattern its recordings cannot show (false alarms 5 % -> 13 % there)
MIN_PIECES = 3


def join_snapshots(x: np.ndarray, fs: float, snapshot_s: float, rng: np.random.Generator) -> np.ndarray:
    """``x[..., L]`` (sampled at ``fs`` Hz) cut into pieces of ``snapshot_s`` seconds and joined
    in a random order (never the original one); the remainder shorter than a piece stays at the
    end. Same shape, same samples: only the joins are new. Fewer than ``MIN_PIECES`` pieces: ``x``."""
    if not (fs > 0 and snapshot_s > 0):
        raise ValueError(f"join_snapshots needs fs > 0 and snapshot_s > 0, got fs={fs}, snapshot_s={snapshot_s}")
    piece = round(snapshot_s * fs)
    n = x.shape[-1] // max(piece, 1)
    if piece < 1 or n < MIN_PIECES:
        return x
    order = rng.permutation(n)
    while np.array_equal(order, np.arange(n)):  # the original order would add no join
        order = rng.permutation(n)
    pieces = x[..., :n * piece].reshape(*x.shape[:-1], n, piece)[..., order, :]
    return np.concatenate([pieces.reshape(*x.shape[:-1], n * piece), x[..., n * piece:]], axis=-1)


__all__ = ["MIN_PIECES", "SNAPSHOT_S", "join_snapshots"]
