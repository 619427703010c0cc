"""Inner-race defect: a dent in the inner raceway, turning with the shaft (paper eqs. 28-36)."""

import math

from . import RACE_INNER_EDGE, FaultKind, Packed


def pack(defect, bearing, omega: float) -> Packed:
    ring = bearing.inner_raceway_radius
    if defect.length >= 2 * ring:  # the length is the defect's chord: it cannot span the ring
        raise ValueError(f"inner defect length {defect.length:g} m is not shorter than the inner raceway's "
                         f"{2 * ring:g} m diameter")
    return Packed(ring, omega, math.asin(defect.length / (2 * ring)))  # eqs. 31, 36


KIND = FaultKind("inner", "inner", RACE_INNER_EDGE, pack,
                 severity={"length_mm": [0.2, 2.5], "depth_mm": [0.05, 0.5], "edge_radius_mm": [0.0, 0.1],
                           "roughness_um": [0.0, 2.0], "angle_deg": [0.0, 360.0], "bearing": 1})
