"""Outer-race defect: a dent in the stationary outer raceway (paper eqs. 22-27)."""

import math

from . import RACE_OUTER_EDGE, FaultKind, Packed


def pack(defect, bearing, omega: float) -> Packed:
    ring = bearing.outer_raceway_radius
    return Packed(ring, 0.0, math.asin(min(defect.length / (2 * ring), 1.0)))  # fixed in space; eq. 26


KIND = FaultKind("outer", "outer", RACE_OUTER_EDGE, pack,
                 severity={"length_mm": [0.2, 2.5], "depth_mm": [0.05, 0.5], "edge_radius_mm": [0.0, 0.1],
                           "roughness_um": [0.0, 2.0], "angle_deg": [-110.0, -70.0], "bearing": 1})
