"""Ball defect: a spot on one ball, spinning at the ball-spin frequency relative to the cage
and striking both raceways; its contact may come and go as the spin axis wanders."""

from . import BALL_SPOT, FaultKind, Packed


def pack(defect, bearing, omega: float) -> Packed:
    rb = bearing.ball_radius
    if defect.length >= 2 * rb:
        raise ValueError(f"ball defect length {defect.length} m exceeds the ball diameter")
    if defect.ball_index >= bearing.n_balls:
        raise ValueError(f"ball defect on ball {defect.ball_index}, bearing has {bearing.n_balls}")
    spin = bearing.characteristic_orders()["bsf"] * omega  # rad/s
    return Packed(rb, spin, 0.5 * defect.length)  # half arc length on the ball (m)


KIND = FaultKind("ball", "ball", BALL_SPOT, pack,
                 severity={"length_mm": [0.2, 1.5], "depth_mm": [0.05, 0.3], "edge_radius_mm": [0.0, 0.05],
                           "roughness_um": [0.0, 1.0], "angle_deg": [0.0, 360.0], "bearing": 1,
                           "track_fraction": 1.0},
                 intermittent=True, on_ball=True)
