"""Tacholess speed estimation against independent truths: a known harmonic comb under noise,
line interference and a stronger fault comb, combs that are not the shaft's, and CWRU's
tachometer readings."""

import numpy as np
import pytest
from rotorfault.datasets.speed import estimate_shaft_hz


def _machine(true_hz, fs=25600, seconds=8, fault_hz=None, seed=0, shaft=(0.02, 0.2), mains=1):
    rng = np.random.default_rng(seed)
    t = np.arange(int(seconds * fs)) / fs
    x = sum(rng.uniform(*shaft) * np.sin(2 * np.pi * k * true_hz * t + rng.uniform(0, 6)) for k in range(1, 9))
    x = x + rng.normal(0, 1, len(t))  # broadband floor
    # mains: 50 Hz and its next harmonics (falling as 1 / sqrt(k))
    x = x + sum(0.3 / k**0.5 * np.sin(2 * np.pi * 50 * k * t + rng.uniform(0, 6)) for k in range(1, mains + 1))
    if fault_hz:  # a strong fault comb of impacts ringing a 4 kHz resonance
        ring = np.exp(-t[:200] * 3000) * np.sin(2 * np.pi * 4000 * t[:200])
        pulses = np.zeros(len(t))
        pulses[(np.arange(0, seconds, 1 / fault_hz) * fs).astype(int)] = 30.0
        x = x + np.convolve(pulses, ring)[:len(t)]
    return x, fs


@pytest.mark.parametrize("true_hz, nominal_hz", [(29.3, 30.0), (10.7, 10.0), (5.2, 5.0), (95.0, 100.0), (27.0, 24.0)])
def test_finds_the_shaft_within_tolerance_of_a_wrong_nominal(true_hz, nominal_hz):
    x, fs = _machine(true_hz, seconds=20 if true_hz < 8 else 8)
    e = estimate_shaft_hz(x, fs, nominal_hz)
    assert not e.unsure
    assert abs(e.shaft_hz / true_hz - 1) < 0.003  # 0.3 %: a tenth of the +-2 % slip band


def test_a_strong_fault_comb_does_not_capture_the_estimate():
    # BPFO at 3.0 x a candidate inside the +-15 % window: 3 x 26.7 = 80.1 Hz, true shaft 24.8 Hz
    x, fs = _machine(24.8, fault_hz=80.1)
    e = estimate_shaft_hz(x, fs, 25.0)
    assert abs(e.shaft_hz / 24.8 - 1) < 0.003


@pytest.mark.parametrize("what", ["mains", "fault"])
def test_a_comb_at_every_second_or_third_harmonic_is_not_taken_for_the_shaft(what):
    """No shaft line at all, the shaft at 24.4 Hz (2.4 % slip under a nominal 25 Hz): six mains
    harmonics at 50 Hz k are every second harmonic of 25 Hz, and an outer-race comb at 3.08 x every
    third harmonic of 25.05 Hz. Each stands out within +-15 %; taken for the shaft it is 2.5 % off, and
    the fault's BPFO is read at exactly 3x, a shaft harmonic. The estimate must say it is unsure and
    keep the nominal. The same machines with their shaft lines are found within 0.3 %."""
    kw = {"mains": 6} if what == "mains" else {"fault_hz": 3.08 * 24.4}
    for seed in range(3):
        e = estimate_shaft_hz(_machine(24.4, seed=seed, shaft=(0.0, 0.001), **kw)[0], 25600, 25.0)
        assert e.unsure and e.shaft_hz == 25.0, (seed, e)
        e = estimate_shaft_hz(_machine(24.4, seed=seed, **kw)[0], 25600, 25.0)
        assert not e.unsure and abs(e.shaft_hz / 24.4 - 1) < 0.003, (seed, e)


def test_a_comb_at_six_fifths_whose_first_line_is_weak_does_not_outvote_the_shaft():
    """A line-dense spectrum (CWRU's): a comb at 1.195 x the shaft (multiples of three cage orders of
    a 6205, its third line on BPFO) whose lines from the second on stand higher than the shaft's own
    2x-10x, but whose first line is lost in the floor, beside a shaft with a strong 1x (unbalance).
    Both combs saturate the capped score; the shaft is the one whose 1x line stands out."""
    fs, f, seconds = 25600, 25.0, 8
    t = np.arange(seconds * fs) / fs
    for seed in range(6):
        rng = np.random.default_rng(seed)
        x = rng.normal(0, 1, len(t)) + 0.16 * np.sin(2 * np.pi * f * t + rng.uniform(0, 6))  # 1x ~30 x floor
        x += sum(0.02 * np.sin(2 * np.pi * k * f * t + rng.uniform(0, 6)) for k in range(2, 11))  # ~3 x
        x += sum(0.045 * np.sin(2 * np.pi * k * 1.195 * f * t + rng.uniform(0, 6)) for k in range(2, 11))  # ~9 x
        e = estimate_shaft_hz(x, fs, 1.1 * f)  # the nominal between the two
        assert not e.unsure and abs(e.shaft_hz / f - 1) < 0.003, (seed, e)


def test_a_cage_family_comb_gives_way_to_the_shaft_when_the_bearing_is_known():
    """A faulty 6205's short record: a comb at 3 cage orders (1.195 x the shaft), its first line
    included, standing higher than the shaft's weak 2x-10x, beside a shaft with a strong 1x. On 2 s
    the comb outscores the shaft (read 1.19-1.20 x, and sure); told the bearing's cage order, the
    estimate reads the comb as the cage's and finds the shaft within 0.3 %, from a nominal on
    either side of it."""
    ftf, fs, f = 0.3983, 25600, 25.0
    t = np.arange(2 * fs) / fs
    for seed in range(4):
        rng = np.random.default_rng(seed)
        x = rng.normal(0, 1, len(t)) + 0.25 * np.sin(2 * np.pi * f * t + rng.uniform(0, 6))  # 1x ~20 x floor
        x += sum(0.03 * np.sin(2 * np.pi * k * f * t + rng.uniform(0, 6)) for k in range(2, 11))
        x += sum(0.08 * np.sin(2 * np.pi * k * 3 * ftf * f * t + rng.uniform(0, 6)) for k in range(1, 11))
        blind = estimate_shaft_hz(x, fs, 1.1 * f)
        assert not blind.unsure and abs(blind.shaft_hz / (3 * ftf * f) - 1) < 0.01, (seed, blind)  # the trap
        for nominal in (1.1 * f, 0.95 * f):
            e = estimate_shaft_hz(x, fs, nominal, cage_order=ftf)
            assert not e.unsure and abs(e.shaft_hz / f - 1) < 0.003, (seed, nominal, e)
    with pytest.raises(ValueError, match="cage order"):
        estimate_shaft_hz(x, fs, f, cage_order=1.2)


def test_a_two_pole_motors_shaft_is_not_taken_for_the_mains_line_beside_it():
    """A shaft at 49.3 Hz (1.4 % slip of a two-pole motor on 50 Hz mains) under mains lines (50 Hz and
    five harmonics) stronger than any of its own: the 1x line's extra weight must not go to a line at
    the mains frequency, or the estimate reads the mains comb and puts every order 1.4 % off."""
    for seed in range(10):
        e = estimate_shaft_hz(_machine(49.3, seed=seed, mains=6)[0], 25600, 50.0)
        assert not e.unsure and abs(e.shaft_hz / 49.3 - 1) < 0.003, (seed, e)


def test_no_comb_or_too_short_a_record_is_unsure_and_keeps_the_nominal():
    rng = np.random.default_rng(1)
    e = estimate_shaft_hz(rng.normal(size=25600 * 4), 25600, 30.0)
    assert e.unsure and e.shaft_hz == 30.0
    x, fs = _machine(29.0, seconds=0.1)
    e = estimate_shaft_hz(x, fs, 30.0)
    assert e.unsure and e.shaft_hz == 30.0
    with pytest.raises(ValueError, match="finite number"):
        estimate_shaft_hz(x, fs, float("nan"))


def test_cwru_estimates_agree_with_its_tachometer(rigdata, tmp_path):
    """CWRU's rpm comes from a tachometer (an independent measurement): the estimate started
    from a nominal 5 % off must land within 0.5 % of it on every recording."""
    from rotorfault.datasets.importers import read_rig_manifest, read_signal
    from rotorfault.datasets.recipes import make_manifest

    (tmp_path / "m.toml").write_text(make_manifest("cwru", rigdata / "CWRU"))
    recs, _ = read_rig_manifest(tmp_path / "m.toml")
    errors = []
    for i, r in enumerate(recs):
        nominal = r.rpm / 60 * (1.05 if i % 2 else 0.95)
        e = estimate_shaft_hz(read_signal(r), r.fs_hz, nominal)
        errors.append(abs(e.shaft_hz / (r.rpm / 60) - 1))
    assert max(errors) < 0.005, sorted(errors)[-3:]


def test_stitched_snapshots_are_averaged_not_read_as_one_record():
    """Run-to-failure sets record snapshots (XJTU-SY: 1.28 s every minute) that an import stitches.
    Each snapshot starts at a random phase, so the joined record's lines are smeared; averaging
    the snapshots' spectra finds the shaft, and snapshots too short to resolve the tolerance band
    (FEMTO's 0.1 s) leave the estimate unsure rather than wrong."""
    fs, true_hz, seg = 25600, 13.1, 32768
    snaps = [_machine(true_hz, fs=fs, seconds=seg / fs, seed=s)[0] for s in range(12)]
    e = estimate_shaft_hz(np.concatenate(snaps), fs, 13.1 * 1.06, segment=seg)
    assert not e.unsure and abs(e.shaft_hz / true_hz - 1) < 0.002
    short = [_machine(29.0, fs=fs, seconds=0.1, seed=s)[0] for s in range(20)]
    e = estimate_shaft_hz(np.concatenate(short), fs, 30.0, segment=len(short[0]))
    assert e.unsure and e.shaft_hz == 30.0


def test_a_long_comb_places_the_shaft_in_snapshots_too_short_for_its_first_line():
    """Harmonic k of the shaft spans k times the tolerance band: 0.1 s snapshots (10 Hz cells) cannot
    place a 29 Hz 1x line within +-15 %, but a comb of 40 clear harmonics can, when it is asked to
    resolve the band at its last one (``resolve_harmonic``); by default the estimate stays unsure."""
    fs, true_hz = 25600, 29.0
    rng = np.random.default_rng(3)
    t = np.arange(2560) / fs
    snaps = [sum(0.3 * np.sin(2 * np.pi * k * true_hz * t + rng.uniform(0, 6)) for k in range(1, 41))
             + rng.normal(0, 1, len(t)) for _ in range(20)]
    x = np.concatenate(snaps)
    assert estimate_shaft_hz(x, fs, 30.0, segment=2560).unsure
    e = estimate_shaft_hz(x, fs, 30.0, harmonics=40, segment=2560, resolve_harmonic=40)
    assert not e.unsure and abs(e.shaft_hz / true_hz - 1) < 0.005
    for bad in (0, 41, 2.5, True):
        with pytest.raises(ValueError, match="resolve_harmonic"):
            estimate_shaft_hz(x, fs, 30.0, harmonics=40, segment=2560, resolve_harmonic=bad)


def _drifting_machine(mean_hz, change, fs=25600, seconds=10, seed=0):
    """``_machine``'s comb on a shaft whose rate ramps linearly by ``change`` of ``mean_hz`` from start
    to end: each harmonic's phase is the integral of its rate (the independent truth of the drift)."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(seconds * fs)) / fs
    turned = mean_hz * (t + change * (t * t / (2 * seconds) - t / 2))  # revolutions
    x = sum(rng.uniform(0.02, 0.2) * np.sin(2 * np.pi * k * turned + rng.uniform(0, 6)) for k in range(1, 9))
    return x + rng.normal(0, 1, len(t)), fs


@pytest.mark.parametrize(("mean_hz", "change"), [(15.0, 0.04), (20.0, -0.03), (25.0, 0.05)])
def test_a_drifting_shaft_is_tracked_to_its_ramp(mean_hz, change):
    from rotorfault.datasets.speed import shaft_trend

    x, fs = _drifting_machine(mean_hz, change)
    steady = estimate_shaft_hz(x, fs, mean_hz * 1.05)
    trend = shaft_trend(x, fs, mean_hz * 1.05, steady)
    assert trend is not None
    assert abs(trend.change - change) <= 0.01  # the ramp within 1 % of the speed, start to end
    assert abs(trend.mean_hz / mean_hz - 1) < 0.003
    assert (trend.rate_at(10.0) - trend.rate_at(0.0)) / trend.mean_hz == pytest.approx(trend.change)


def test_a_steady_shaft_is_not_given_a_ramp():
    from rotorfault.datasets.speed import shaft_trend

    for seed in range(3):
        x, fs = _machine(24.4, seconds=10, seed=seed)
        assert shaft_trend(x, fs, 25.0, estimate_shaft_hz(x, fs, 25.0)) is None
    x, fs = _drifting_machine(15.0, 0.04, seconds=25)  # longer than MAX_SECONDS: no straight ramp is assumed
    assert shaft_trend(x, fs, 15.0, estimate_shaft_hz(x, fs, 15.0)) is None
