"""Defect drop geometry and roughness against closed-form geometry and the model notes."""

import math

import numpy as np
import pytest
import scipy.signal
from rotorfault.generator.physics.drops import flat_defect_drop, ring_defect_drop
from rotorfault.generator.physics.faults import LocalDefect, roughness_profile
from rotorfault.generator.rig import BearingGeometry

PAPER = BearingGeometry.from_raceway_radii(8, 14.55e-3, 19.98e-3, 2e-6)
RB = PAPER.ball_radius
RO, RI = PAPER.outer_raceway_radius, PAPER.inner_raceway_radius
NONE = np.zeros(0)


def _peak(ring, outer, length, depth=1e-3, edge=0.0):
    half = math.asin(length / (2 * ring))
    return max(ring_defect_drop(p, half, ring, RB, edge, depth, outer, NONE, 0, 0)
               for p in np.linspace(-half, half, 2001))


def test_sharp_edge_drop_matches_closed_form_chord_geometry():
    # A ball resting on the two sharp ends of a chord L of a circle of radius R:
    # outer race  l = R cos(ts) - sqrt(rb^2 - R^2 sin^2 ts), drop = l - (R - rb)
    # inner race  l = R cos(ts) + sqrt(rb^2 - R^2 sin^2 ts), drop = (R + rb) - l
    for L in (0.15e-3, 0.3e-3, 1.0e-3):
        ts = math.asin(L / (2 * RO))
        exact_o = RO * math.cos(ts) - math.sqrt(RB**2 - (RO * math.sin(ts)) ** 2) - (RO - RB)
        ts = math.asin(L / (2 * RI))
        exact_i = (RI + RB) - RI * math.cos(ts) - math.sqrt(RB**2 - (RI * math.sin(ts)) ** 2)
        assert _peak(RO, True, L) == pytest.approx(exact_o, rel=1e-6)
        assert _peak(RI, False, L) == pytest.approx(exact_i, rel=1e-6)


def test_table3_defects_give_the_micrometre_drops_of_the_notes():
    # MODEL_NOTES: 0.9 / 3.5 um (outer) and 1.2 / 4.8 um (inner) for 0.15 / 0.3 mm.
    # Sharp edges give 4.92 um for the 0.3 mm inner case (closed form above); the notes'
    # 4.8 um is matched within 3 %, as docs/MODEL.md records.
    assert _peak(RO, True, 0.15e-3) == pytest.approx(0.9e-6, abs=0.06e-6)
    assert _peak(RO, True, 0.30e-3) == pytest.approx(3.5e-6, abs=0.1e-6)
    assert _peak(RI, False, 0.15e-3) == pytest.approx(1.2e-6, abs=0.06e-6)
    assert _peak(RI, False, 0.30e-3) == pytest.approx(4.8e-6, rel=0.03)


def test_drop_is_capped_by_depth_and_zero_outside():
    L, H = 3e-3, 20e-6  # long and shallow: the ball reaches the bottom
    half = math.asin(L / (2 * RO))
    assert _peak(RO, True, L, depth=H) == pytest.approx(H)
    assert ring_defect_drop(1.01 * half, half, RO, RB, 0.0, H, True, NONE, 0, 0) == 0.0
    assert ring_defect_drop(-1.01 * half, half, RO, RB, 0.0, H, True, NONE, 0, 0) == 0.0


def test_rounded_edges_soften_entry():
    L = 1e-3
    half = math.asin(L / (2 * RO))
    near_edge = -half + 0.05 * half
    sharp = ring_defect_drop(near_edge, half, RO, RB, 0.0, 1e-3, True, NONE, 0, 0)
    round_ = ring_defect_drop(near_edge, half, RO, RB, 0.2e-3, 1e-3, True, NONE, 0, 0)
    assert 0 <= round_ < sharp


def test_flat_equivalent_agrees_with_exact_ring_geometry():
    # The ball-defect model uses the relative-curvature (flat-equivalent) form; on a
    # raceway defect it must agree with the exact ring geometry to second order.
    L = 0.5e-3
    r_eq_out = 1 / (1 / RB - 1 / RO)
    r_eq_in = 1 / (1 / RB + 1 / RI)
    flat_o = flat_defect_drop(0.0, L / 2, r_eq_out, 0.0, 1e-3, NONE, 0, 0)
    flat_i = flat_defect_drop(0.0, L / 2, r_eq_in, 0.0, 1e-3, NONE, 0, 0)
    assert flat_o == pytest.approx(_peak(RO, True, L), rel=0.01)
    assert flat_i == pytest.approx(_peak(RI, False, L), rel=0.01)


def test_roughness_is_seeded_zero_mean_and_has_the_requested_rms():
    d = LocalDefect("outer", 0, 2e-3, 50e-6, roughness_rms=2e-6, roughness_correlation=0.1e-3)
    a = roughness_profile(d, np.random.default_rng(7))
    b = roughness_profile(d, np.random.default_rng(7))
    c = roughness_profile(d, np.random.default_rng(8))
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)
    assert a.std() == pytest.approx(2e-6, rel=1e-6)
    assert abs(a.mean()) < 1e-12
    # Gaussian filtering correlates neighbours: lag-1 autocorrelation close to 1
    assert np.corrcoef(a[:-1], a[1:])[0, 1] > 0.9


def test_roughness_is_one_slice_of_the_papers_two_dimensional_filtered_surface():
    """Eqs. 40-43 as written: a random matrix convolved with a 2-D Gaussian, one row kept. The
    profile (computed through the Gaussian's separability) is that row, for the same draws."""
    d = LocalDefect("inner", 0, 1.5e-3, 50e-6, roughness_rms=1e-6, roughness_correlation=0.2e-3)
    got = roughness_profile(d, np.random.default_rng(11))
    sigma = 0.2e-3 / (1.5e-3 / 255)
    half = math.ceil(3 * sigma)
    gx, gy = np.meshgrid(np.arange(-half, half + 1), np.arange(-half, half + 1))
    g = np.exp(-(gx**2 + gy**2) / (2 * sigma**2))
    raw = np.random.default_rng(11).standard_normal((2 * half + 8, 256 + 2 * half))
    surface = scipy.signal.convolve2d(raw, g, mode="valid")
    row = surface[surface.shape[0] // 2] - surface[surface.shape[0] // 2].mean()
    np.testing.assert_allclose(got, row * (1e-6 / row.std()), rtol=0, atol=1e-6 * 1e-12)


def test_track_gate_is_on_the_requested_share_of_the_time_and_smooth():
    from rotorfault.generator.physics.bearing import track_gate

    dt = 2.5e-4
    for fraction in (0.2, 0.5, 0.8):
        g = track_gate(400_000, dt, fraction, 5.0, np.random.default_rng(3))
        assert g.min() >= 0.0 and g.max() <= 1.0
        assert np.mean(g > 0.5) == pytest.approx(fraction, abs=0.05)
        # band-limited to 5 Hz and smoothstepped: no jump, a switch takes several samples
        assert np.abs(np.diff(g)).max() < 0.25


def test_ball_spot_out_of_the_track_leaves_a_healthy_bearing():
    import dataclasses

    from rotorfault.generator.physics.bearing import (
        D_GSTART,
        D_RATE,
        RingTilt,
        allocate_ball_states,
        build_bearing_arrays,
        with_track_gates,
    )
    from rotorfault.generator.physics.contact import ball_states

    geoms = [PAPER, PAPER]
    ball = LocalDefect("ball", 0, length=1e-3, depth=1e-4, track_fraction=0.5)
    arrays = build_bearing_arrays(geoms, [RingTilt(), RingTilt()], [ball], 157.0, np.random.default_rng(0))
    gated = with_track_gates(arrays, [ball], 1.0, np.random.default_rng(1))
    healthy = build_bearing_arrays(geoms, [RingTilt(), RingTilt()], [], 157.0, np.random.default_rng(0))
    off = gated.rough.copy()
    off[int(gated.defect[0, D_GSTART]):] = 0.0  # gate closed: the spot never reaches the track
    closed = dataclasses.replace(gated, rough=off)
    spot_rate = arrays.defect[0, D_RATE]
    hits = 0
    for t in np.linspace(0.0, 0.9, 4000):
        out = {}
        for name, a in (("closed", closed), ("healthy", healthy), ("always", arrays)):
            st = allocate_ball_states(a)
            ball_states(t, 157.0, a.bearing, a.tilt_clearance, a.tilt_cos, a.defect, a.rough, *st)
            out[name] = st[2]
        np.testing.assert_array_equal(out["closed"], out["healthy"])
        hits += np.any(out["always"] != out["healthy"])
    assert hits > 0 and spot_rate > 0  # the ungated spot does strike in the same times


def test_track_fraction_is_a_ball_defect_property():
    with pytest.raises(ValueError, match="intermittent kinds only \\(ball\\); outer defects are always in the track"):
        LocalDefect("outer", 0, length=1e-3, depth=1e-4, track_fraction=0.5)
    with pytest.raises(ValueError, match="track_fraction"):
        LocalDefect("ball", 0, length=1e-3, depth=1e-4, track_fraction=0.0)


@pytest.mark.parametrize("kind, say", [("outer", "outer raceway"), ("inner", "inner raceway"), ("ball", "ball diameter")])
def test_a_defect_longer_than_its_surface_allows_is_refused_when_the_spec_is_built(kind, say):
    """A race defect's length is its chord (eq. 26: half angle asin(L / 2R)), so it must be shorter than
    the raceway's diameter (it had been clamped to a half-ring without a word); a ball spot shorter than
    the ball. Refused where the spec is built, not in a worker minutes into a corpus."""
    from rotorfault.api import config_path
    from rotorfault.generator.config import ConfigError, parse_simulation, resolve_config

    cfg = resolve_config(config_path("examples/outer"), [])
    d = cfg["defects"][0]
    g = parse_simulation(cfg)[0].rig.bearings[d["bearing"] - 1]
    ring = {"outer": g.outer_raceway_radius, "inner": g.inner_raceway_radius, "ball": g.ball_radius}[kind]
    d.update(kind=kind, length_mm=0.99 * 2 * ring * 1e3)
    parse_simulation(cfg)
    d["length_mm"] = 1.01 * 2 * ring * 1e3
    with pytest.raises(ConfigError, match=f"defects\\[0\\]: {kind} defect length .*{say}"):
        parse_simulation(cfg)


def test_a_fault_kind_is_one_registry_entry_and_the_kernel_does_not_change(monkeypatch):
    """Issue 12: a new kind of defect is a module of physics/kinds (a FaultKind: label, contact
    geometry, packing); neither the kernel nor the packing loop names a kind. A kind that packs
    like an outer-race dent under another name gives exactly the outer-race record."""
    import dataclasses

    from rotorfault.generator.config import parse_simulation, resolve_config
    from rotorfault.generator.physics import kinds
    from rotorfault.generator.schema import LABEL_PARTS
    from rotorfault.generator.simulate import simulate

    assert list(kinds.KINDS) == ["outer", "inner", "ball"]  # by contact geometry: packing order is stable
    assert all(k.label in LABEL_PARTS for k in kinds.KINDS.values())
    spec, seed = parse_simulation(resolve_config(
        "configs/examples/outer.toml", ["measurement.duration_s=0.02", "measurement.transient_s=0.01"]))
    twin = dataclasses.replace(kinds.KINDS["outer"], name="outer_twin")
    monkeypatch.setitem(kinds.KINDS, "outer_twin", twin)
    d = dataclasses.replace(spec.faults.defects[0], kind="outer_twin")
    spec2 = dataclasses.replace(spec, faults=dataclasses.replace(spec.faults, defects=(d,)))
    assert spec2.faults.label == "outer"
    a, b = simulate(spec, seed), simulate(spec2, seed)
    assert np.array_equal(a.channels["b1_housing_y"], b.channels["b1_housing_y"])
    with pytest.raises(ValueError, match="defect kind must be one of outer, inner, ball, outer_twin"):
        dataclasses.replace(d, kind="cage")
