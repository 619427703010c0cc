"""Localized raceway and ball defects with rounded edges, and their roughness: the
parameters (``LocalDefect``) and the bottom profile (eqs. 40-43). The drop a defect makes
under a ball, compiled for the kernels, is in ``drops.py``.

The defect adds a *drop*: how far the ball centre falls (m) below its healthy path,
which the contact law subtracts from the ball's approach. One formula covers both of
the paper's cases (ball reaches / does not reach the defect bottom): the ball rides on
the two rounded edges (radius ``edge_radius``, centred beyond the ends of the defect)
and is capped by the bottom at ``depth`` plus roughness,
``drop = min(entry edge, exit edge, bottom)`` (MODEL_NOTES; eqs. 23-38 of the paper,
with the sign error of the outer-race ``l_phi`` corrected to ``B - A``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..limits import check_ranges, within
from .kinds import KINDS

DEFECT_KINDS = tuple(KINDS)  # the registry's (physics/kinds: one module per kind)


@dataclass(frozen=True)
class LocalDefect:
    """A localized defect (spall, slot, pit) on one bearing (SI units).

    ``angle`` is the defect centre's angular position: fixed in space for the outer
    race, the initial position on the rotating inner ring (eq. 31), the initial spot
    phase on the ball. Roughness (eqs. 40-43) is an RMS height and a correlation
    length of the Gaussian-filtered random bottom. ``track_fraction`` < 1 makes a ball
    defect's strikes intermittent (the ball's spin axis wanders; ``bearing.with_track_gates``).
    """

    kind: str
    bearing: int  # 0-based bearing index
    length: float = field(metadata=within(0.0, None, lo_open=True, unit="m"))  # along the rolling direction
    depth: float = field(metadata=within(0.0, None, lo_open=True, unit="m"))
    edge_radius: float = field(default=0.0, metadata=within(0.0, unit="m"))
    angle: float = -math.pi / 2  # rad; default: bottom of the load zone (outer race)
    roughness_rms: float = field(default=0.0, metadata=within(0.0, unit="m"))
    # m; 0 picks length / 20
    roughness_correlation: float = field(default=0.0, metadata=within(0.0, unit="m"))
    ball_index: int = field(default=0, metadata=within(0))  # which ball carries a ball defect
    # ball defect: share of the time the spot is in the contact track
    track_fraction: float = field(default=1.0, metadata=within(0.0, 1.0, lo_open=True))

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"defect kind must be one of {', '.join(KINDS)}, got {self.kind!r}")
        check_ranges(self, "defect")
        if not KINDS[self.kind].intermittent and self.track_fraction != 1.0:
            raise ValueError(f"track_fraction applies to intermittent kinds only "
                             f"({', '.join(k for k, v in KINDS.items() if v.intermittent)}); "
                             f"{self.kind} defects are always in the track")


def roughness_profile(defect: LocalDefect, rng: np.random.Generator, n_points: int = 256) -> np.ndarray:
    """Bottom-height profile (m) across the defect length, eqs. 40-43.

    A random matrix R is convolved with a Gaussian filter G (sigma = correlation
    length in grid cells), D' = R * G; one slice along the rolling direction is
    scaled to the requested RMS. Positive values raise the bottom (shallower).
    """
    if defect.roughness_rms == 0.0:
        return np.zeros(n_points)
    corr = defect.roughness_correlation or defect.length / 20.0
    cell = defect.length / (n_points - 1)
    sigma = max(corr / cell, 0.5)
    half = math.ceil(3 * sigma)
    grid = np.arange(-half, half + 1)
    g1 = np.exp(-grid**2 / (2 * sigma**2)) / (math.sqrt(2 * math.pi) * sigma)  # eq. 42 = g1(x) g1(y)
    raw = rng.standard_normal((2 * half + 8, n_points + 2 * half))  # eq. 41
    # eq. 43, D' = R * G, for the one slice used (row 4 of the 8 'valid' rows): the Gaussian is
    # separable, so the slice is the rows under the kernel weighted by g1, then convolved with g1
    # along the rolling direction; the whole 2-D convolution gave the same row at 10x the cost
    line = np.convolve(g1 @ raw[4:4 + len(grid)], g1, mode="valid")[:n_points]
    line = line - line.mean()
    return line * (defect.roughness_rms / max(line.std(), 1e-300))
