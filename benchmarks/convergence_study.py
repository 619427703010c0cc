"""Convergence study that sets the internal step (docs/MODEL.md).

For healthy, outer, inner and ball cases on cwru_6205 at 25.6 kHz output, simulates
0.3 s (after 0.1 s transient) at internal rates 25.6 kHz x {2, 4, 5, 6, 8, 16} and compares
the decimated housing acceleration with x 32: relative error of RMS, of peak, and
the waveform RMS difference. Prints one table.
"""

from __future__ import annotations

import os

import numpy as np
from rotorfault.generator.config import parse_simulation, resolve_config
from rotorfault.generator.simulate import simulate

HERE = os.path.dirname(os.path.abspath(__file__))


def main() -> None:
    print("| case | x | RMS err | peak err | waveform err |")
    print("|---|---|---|---|---|")
    for case in ("healthy", "outer", "inner", "ball"):
        path = os.path.join(HERE, "..", "configs", "examples", f"{case}.toml")
        runs = {}
        for k in (2, 4, 5, 6, 8, 16, 32):
            spec, seed = parse_simulation(resolve_config(path, [
                "measurement.duration_s=0.3", f"solver.internal_rate_hz={25600 * k}"]))
            runs[k] = simulate(spec, seed).channels["b1_housing_y"]
        ref = runs[32]
        for k in (2, 4, 5, 6, 8, 16):
            x = runs[k]
            rms = abs(x.std() / ref.std() - 1)
            peak = abs(np.abs(x).max() / np.abs(ref).max() - 1)
            wave = np.sqrt(np.mean((x - ref) ** 2)) / ref.std()
            print(f"| {case} | {k} | {rms:.2%} | {peak:.2%} | {wave:.2%} |")


if __name__ == "__main__":
    main()
