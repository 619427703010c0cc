"""The paper's figures beside ours, on the paper rig (docs/MODEL.md table).

1. max ball load vs inner/outer ring tilt 0-0.4 deg (static interference and in a run)
2. outer- vs inner-ring tilt contact force
3. vibration amplitude (housing RMS) vs tilt
4. 1x-4x harmonic amplitudes vs shaft misalignment 0.1-0.5 deg
Prints Markdown tables. Runs in about a minute.
"""

from __future__ import annotations

import math
import os

import numpy as np
from rotorfault.generator.config import parse_simulation, resolve_config
from rotorfault.generator.physics.bearing import RingTilt, tilt_contact_geometry
from rotorfault.generator.signal import amplitude_spectrum
from rotorfault.generator.simulate import simulate

HERE = os.path.dirname(os.path.abspath(__file__))
BASE = os.path.join(HERE, "..", "configs", "examples", "healthy.toml")
PAPER = ["rig='paper'", "operating.rpm=1500", "operating.radial_load_n=0", "measurement.duration_s=0.5",
         "operating.torque_nm=8.0"]


def _run(extra):
    spec, seed = parse_simulation(resolve_config(BASE, PAPER + extra))
    return spec, simulate(spec, seed)


def main() -> None:
    spec, healthy = _run([])
    geom = spec.rig.bearings[0]
    print("## Max ball load vs ring tilt (paper rig, 1500 rpm, gravity only)\n")
    print("| tilt (deg) | inner: static interference (N) | inner: in run (N) | outer: static (N) | outer: in run (N) | housing RMS inner / outer (m/s^2) |")
    print("|---|---|---|---|---|---|")
    print(f"| 0 | 0 | {healthy.meta['b1_ball_load_peak_n']:.2f} | 0 | {healthy.meta['b1_ball_load_peak_n']:.2f} | "
          f"{healthy.channels['b1_housing_y'].std():.3g} |")
    grid = np.linspace(0, 2 * math.pi, 3601)
    for deg in (0.1, 0.2, 0.3, 0.4):
        row = [f"{deg}"]
        rms = []
        for side in ("inner", "outer"):
            _, c = tilt_contact_geometry(geom, RingTilt(**{f"{side}_x": math.radians(deg)}), grid)
            row.append(f"{geom.hertz_constant * np.clip(-c, 0, None).max() ** 1.5:.1f}")
            _, rec = _run([f"tilts=[{{bearing=1, {side}_x_deg={deg}}}]"])
            row.append(f"{rec.meta['b1_ball_load_peak_n']:.1f}")
            rms.append(rec.channels["b1_housing_y"].std())
        print("| " + " | ".join(row) + f" | {rms[0]:.3g} / {rms[1]:.3g} |")
    alpha, _ = tilt_contact_geometry(geom, RingTilt(outer_x=math.radians(0.2)), grid)
    print(f"\ncontact-angle swing at 0.2 deg outer tilt: +-{math.degrees(np.abs(alpha).max()):.1f} deg")

    print("\n## Harmonics of the journal displacement vs shaft misalignment (8 N m)\n")
    print("| alpha (deg) | 1x (um) | 2x (um) | 3x (um) | 4x (um) |")
    print("|---|---|---|---|---|")
    for deg in (0.0, 0.1, 0.2, 0.3, 0.4, 0.5):
        _, rec = _run([f"misalignment={{bearing=1, angle_deg={deg}}}"])
        f, a = amplitude_spectrum(rec.channels["b1_shaft_y"], rec.fs)
        fr = rec.meta["shaft_hz"]
        amps = [a[np.argmin(abs(f - k * fr))] * 1e6 for k in (1, 2, 3, 4)]
        print(f"| {deg} | " + " | ".join(f"{v:.4f}" for v in amps) + " |")


if __name__ == "__main__":
    main()
