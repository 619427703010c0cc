"""Low speed (issue 13): a defect at 300 rpm still shows its kinematic line, and its impacts
weaken with speed as physics says (a ball meets the defect edge more slowly, and less often).

Truths: bearing kinematics for the line position; for the level, the impact velocity at the
trailing edge grows with the rolling speed, so the housing response must grow monotonically
with speed, and faster than the impact rate alone (which is proportional to speed) would
make an RMS grow (sqrt of the rate)."""

import numpy as np
import pytest
from rotorfault.generator.config import parse_simulation, resolve_config
from rotorfault.generator.signal import envelope_spectrum, peak_prominence
from rotorfault.generator.simulate import simulate

SPEEDS = (300.0, 900.0, 1800.0)


@pytest.fixture(scope="module")
def outer_by_speed():
    out = {}
    for rpm in SPEEDS:
        cfg = resolve_config("configs/examples/outer.toml")
        cfg["operating"]["rpm"] = rpm
        cfg["measurement"]["duration_s"] = 2.0  # 0.5 Hz bins; 36 BPFO periods at 300 rpm
        spec, seed = parse_simulation(cfg)
        out[rpm] = simulate(spec, seed)
    return out


def test_bpfo_line_stands_out_at_300_rpm(outer_by_speed):
    r = outer_by_speed[300.0]
    f, a = envelope_spectrum(r.channels["b1_housing_y"], r.fs, (1000.0, 10000.0))
    found, ratio = peak_prominence(f, a, r.meta["bpfo_hz"], tol_bins=1)
    assert abs(found - r.meta["bpfo_hz"]) <= f[1] - f[0]
    assert ratio > 10


def test_impacts_grow_with_speed_faster_than_their_rate(outer_by_speed):
    rms = {rpm: float(np.std(r.channels["b1_housing_y"])) for rpm, r in outer_by_speed.items()}
    assert rms[300.0] < rms[900.0] < rms[1800.0]
    # rate alone (same impulse, 6x as often) would give sqrt(6) = 2.4x the RMS at 1800 rpm
    ratio = rms[1800.0] / rms[300.0]
    assert ratio > 2 * np.sqrt(1800.0 / 300.0)
    # impulse ~ impact velocity^(6/5) (Hertz), times sqrt(rate): about speed^1.7; never speed^2.5
    assert ratio < (1800.0 / 300.0) ** 2.5
