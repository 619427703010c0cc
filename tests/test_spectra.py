"""Simulated spectra show each fault's characteristic lines, within one bin.

Truth: bearing kinematics (FTF, BPFO, BPFI, BSF from geometry and speed), not the
code's own output. Records are 1 s at 25.6 kHz (1 Hz bins) on the cwru_6205 rig.
"""

import pytest
from rotorfault.generator.config import parse_simulation, resolve_config
from rotorfault.generator.signal import amplitude_spectrum, envelope_spectrum, peak_prominence
from rotorfault.generator.simulate import simulate

BAND = (1000.0, 10000.0)  # demodulation band around the housing resonance
PROMINENT = 10.0  # a line must stand 10x over its neighbourhood's median


@pytest.fixture(scope="module")
def records():
    out = {}
    for name in ("healthy", "outer", "inner", "ball", "inner_outer"):
        spec, seed = parse_simulation(resolve_config(f"configs/examples/{name}.toml"))
        out[name] = simulate(spec, seed)
    return out


def _assert_line(f, a, f0, what):
    df = f[1] - f[0]
    found, ratio = peak_prominence(f, a, f0)
    assert abs(found - f0) <= df, f"{what}: line at {found} Hz, expected {f0:.2f} Hz"
    assert ratio > PROMINENT, f"{what} at {f0:.2f} Hz only {ratio:.1f}x its neighbourhood"


def test_healthy_shows_shaft_and_varying_compliance(records):
    r = records["healthy"]
    m = r.meta
    f, a = amplitude_spectrum(r.channels["b1_shaft_y"], r.fs)
    _assert_line(f, a, m["shaft_hz"], "f_r")
    _assert_line(f, a, m["bpfo_hz"], "f_vc = Z * FTF")
    # and the healthy bearing is quiet compared with a defective one
    assert r.channels["b1_housing_y"].std() < 0.01 * records["outer"].channels["b1_housing_y"].std()


def test_outer_defect_shows_bpfo_and_harmonics_in_envelope(records):
    r = records["outer"]
    f, a = envelope_spectrum(r.channels["b1_housing_y"], r.fs, BAND)
    for k in (1, 2, 3):
        _assert_line(f, a, k * r.meta["bpfo_hz"], f"{k} x BPFO")


def test_inner_defect_shows_bpfi_with_shaft_sidebands(records):
    r = records["inner"]
    m = r.meta
    f, a = envelope_spectrum(r.channels["b1_housing_y"], r.fs, BAND)
    _assert_line(f, a, m["bpfi_hz"], "BPFI")
    _assert_line(f, a, m["bpfi_hz"] - m["shaft_hz"], "BPFI - f_r")
    _assert_line(f, a, m["bpfi_hz"] + m["shaft_hz"], "BPFI + f_r")


def test_ball_defect_shows_twice_bsf_with_cage_sidebands(records):
    r = records["ball"]
    m = r.meta
    f, a = envelope_spectrum(r.channels["b1_housing_y"], r.fs, BAND)
    _assert_line(f, a, 2 * m["bsf_hz"], "2 x BSF")
    _assert_line(f, a, 2 * m["bsf_hz"] - m["ftf_hz"], "2 BSF - FTF")
    _assert_line(f, a, 2 * m["bsf_hz"] + m["ftf_hz"], "2 BSF + FTF")


def test_inner_plus_outer_shows_both(records):
    r = records["inner_outer"]
    assert r.meta["label"] == "inner+outer"
    f, a = envelope_spectrum(r.channels["b1_housing_y"], r.fs, BAND)
    _assert_line(f, a, r.meta["bpfo_hz"], "BPFO")
    _assert_line(f, a, r.meta["bpfi_hz"], "BPFI")


def test_two_outer_spalls_half_a_ball_pitch_apart_strike_at_twice_bpfo():
    # distributed damage (severity.<kind>.spalls) is several defects summed in the kernel. Truth:
    # kinematics. Two equal spalls half a ball pitch apart (20 deg on the 9-ball 6205, symmetric
    # about the load zone's centre) are struck alternately, half a ball-pass period apart, so the
    # impact train runs at 2 x BPFO and its odd harmonics cancel; one pitch apart, both are struck
    # at once and the lines are one spall's.
    import copy

    base = resolve_config("configs/examples/outer.toml")

    def lines(angles):
        c = copy.deepcopy(base)
        c["defects"] = [{**c["defects"][0], "angle_deg": a} for a in angles]
        spec, seed = parse_simulation(c)
        r = simulate(spec, seed, channels=("b1_housing_y",))
        f, a = envelope_spectrum(r.channels["b1_housing_y"], r.fs, BAND)
        return [float(a[abs(f - k * r.meta["bpfo_hz"]) <= 1.5].max()) for k in (1, 2)]

    one, half, pitch = lines([-90]), lines([-100, -80]), lines([-110, -70])
    assert half[0] < 0.05 * half[1] and one[0] > 0.5 * one[1]
    assert pitch[0] / pitch[1] == pytest.approx(one[0] / one[1], rel=0.2)
