"""Outer-race defect: a dent in the stationary outer raceway (paper eqs. 22-27)."""

import math

from . import RACE_OUTER_EDGE, FaultKind, Packed


def pack(defect, bearing, omega: float) -> Packed:
    ring = bearing.outer_raceway_radius
    if defect.length >= 2 * ring:  # the length is the defect's chord: it cannot span the ring
        raise ValueError(f"outer defect length {defect.length:g} m is not shorter than the outer raceway's "
                         f"{2 * ring:g} m diameter")
    return Packed(ring, 0.0, math.asin(defect.length / (2 * ring)))  # fixed in space; eq. 26


KIND = FaultKind("outer", "outer", RACE_OUTER_EDGE, pack,
                 severity={"length_mm": [0.2, 2.5], "depth_mm": [0.05, 0.5], "edge_radius_mm": [0.0, 0.1],
                           "roughness_um": [0.0, 2.0], "angle_deg": [-110.0, -70.0], "bearing": 1})
