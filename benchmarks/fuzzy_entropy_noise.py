"""The paper's noise-reduction experiment with fuzzy entropy (Lu et al. 2025, Sec. 3.5).

The paper reports FuzzyEn 1.3887 for the noise-contaminated inner-race fault signal and
0.0213 for the noise-free one: noise hides the periodic impacts that a low entropy
reveals. Here: an inner-race fault on the paper rig at 1500 rpm; FuzzyEn (m = 2,
r = 0.2 x std, EntropyHub's default membership) of the clean housing acceleration, of the
same signal with white noise at 0 dB SNR, and of that noisy signal after a band-pass
around the housing resonance (a simple denoising filter). Prints one table.
"""

from __future__ import annotations

import numpy as np
import scipy.signal
from rotorfault.generator.config import parse_simulation, resolve_config
from rotorfault.generator.simulate import simulate
from rotorfault.models.features import fuzzy_entropy


def fuzzen(x: np.ndarray, n: int = 2000) -> float:
    seg = np.asarray(x[:n], dtype=float)
    seg = (seg - seg.mean()) / seg.std()
    return float(fuzzy_entropy(seg, 2, 0.2, 2.0, 1))


def main() -> None:
    spec, seed = parse_simulation(resolve_config("configs/examples/inner.toml", [
        "rig='paper'", "operating.rpm=1500", "operating.radial_load_n=500", "measurement.duration_s=0.5"]))
    rec = simulate(spec, seed)
    clean = rec.channels["b1_housing_y"]
    rng = np.random.default_rng(0)
    noisy = clean + clean.std() * rng.standard_normal(len(clean))  # 0 dB
    f0 = spec.rig.rotor.housings[0].natural_frequency_hz
    sos = scipy.signal.butter(4, [0.6 * f0, 1.6 * f0], btype="bandpass", fs=rec.fs, output="sos")
    filtered = scipy.signal.sosfiltfilt(sos, noisy)
    print("| signal | fuzzy entropy (ours) | paper |")
    print("|---|---|---|")
    print(f"| inner-race fault, noise-free | {fuzzen(clean):.4f} | 0.0213 |")
    print(f"| same + white noise (0 dB SNR) | {fuzzen(noisy):.4f} | 1.3887 |")
    print(f"| noisy, band-passed around the {f0:.0f} Hz housing resonance | {fuzzen(filtered):.4f} | - |")


if __name__ == "__main__":
    main()
