"""Cage slip and distributed race roughness: statistics and linear-response properties."""

import numpy as np
import pytest
from rotorfault.generator.config import parse_simulation, resolve_config
from rotorfault.generator.physics.bearing import cage_slip_table, race_roughness_table
from rotorfault.generator.rig import BearingGeometry
from rotorfault.generator.simulate import simulate


def test_cage_slip_table_has_the_requested_speed_fluctuation():
    cage_hz, slip = 12.0, 0.015
    table, dt = cage_slip_table(2, 4.0, cage_hz, slip, 20.0, np.random.default_rng(0))
    speed_dev = np.diff(table, axis=1) / dt / (2 * np.pi * cage_hz)  # fraction of the cage speed
    assert speed_dev.std(axis=1) == pytest.approx([slip, slip], rel=0.02)
    spec = np.abs(np.fft.rfft(speed_dev[0]))
    f = np.fft.rfftfreq(speed_dev.shape[1], dt)
    assert spec[f > 25].max() < 1e-3 * spec.max()  # band-limited to 20 Hz (60 dB down)
    # and white within its band (a flat PSD from 0 to 20 Hz): the lower and upper halves hold equal power
    lo, hi = (np.mean(spec[(f > a) & (f <= b)] ** 2) for a, b in ((0.5, 10.0), (10.0, 19.5)))
    assert 0.6 < lo / hi < 1.6


def test_race_roughness_profiles_have_the_requested_rms_and_are_seeded():
    g = BearingGeometry(9, 7.94e-3, 39.04e-3, race_roughness=0.05e-6)
    a = race_roughness_table([g], np.random.default_rng(1))
    b = race_roughness_table([g], np.random.default_rng(1))
    np.testing.assert_array_equal(a, b)
    assert a[0].std(axis=1) == pytest.approx([0.05e-6, 0.05e-6], rel=1e-9)
    assert np.corrcoef(a[0, 0, :-1], a[0, 0, 1:])[0, 1] > 0.9  # correlated, not white


def _healthy(rr, slip=0.0):
    spec, seed = parse_simulation(resolve_config("configs/examples/healthy.toml", [
        f"rig.bearing.race_roughness_um={rr}", f"operating.cage_slip={slip}", "measurement.duration_s=0.25"]))
    return simulate(spec, seed).channels["b1_housing_y"]


def test_small_roughness_response_is_linear_and_gaussian():
    # sub-micrometre roughness perturbs loaded Hertz contacts linearly: doubling it
    # doubles the housing response, which is then close to Gaussian (kurtosis ~ 0)
    from scipy.stats import kurtosis

    x1, x2 = _healthy(0.01), _healthy(0.02)
    assert x2.std() / x1.std() == pytest.approx(2.0, rel=0.1)
    assert abs(kurtosis(x2)) < 1.0
    assert x1.std() > 10 * _healthy(0.0).std()


def test_zero_slip_and_zero_roughness_change_nothing():
    np.testing.assert_array_equal(_healthy(0.0, 0.0), _healthy(0.0, 0.0))
    assert not np.array_equal(_healthy(0.0, 0.0), _healthy(0.0, 0.01))


def test_healthy_machine_background_puts_its_lines_where_physics_says():
    """Shaft harmonics at k x f_r, rub impacts as envelope lines at shaft orders, a sound
    bearing's ball-pass line at BPFO in the envelope; everything off draws nothing."""
    import numpy as np
    from rotorfault.generator.sensors import Measurement, measure
    from rotorfault.generator.signal import amplitude_spectrum, envelope_spectrum, peak_prominence

    fs, shaft, bpfo, n = 25600.0, 23.0, 82.4, 25600 * 4
    quiet = np.zeros(n)
    base = Measurement(fs=fs, noise_rms=0.1, shaft_hz=shaft)
    y0, _ = measure(quiet, base, np.random.default_rng(1))
    y1, _ = measure(quiet, base, np.random.default_rng(1))
    assert np.array_equal(y0, y1)
    m = Measurement(fs=fs, noise_rms=0.1, shaft_hz=shaft, shaft_harmonics=0.05, bpfo_hz=bpfo)
    f, a = amplitude_spectrum(measure(quiet, m, np.random.default_rng(2))[0], fs)
    assert peak_prominence(f, a, shaft)[1] > 10 and peak_prominence(f, a, 2 * shaft)[1] > 3
    m = Measurement(fs=fs, noise_rms=0.1, shaft_hz=shaft, rub_impacts=2.0)
    fe, ae = envelope_spectrum(measure(quiet, m, np.random.default_rng(3))[0], fs, (500.0, 11000.0))
    assert peak_prominence(fe, ae, shaft)[1] > 5 and peak_prominence(fe, ae, bpfo)[1] < 3
    m = Measurement(fs=fs, noise_rms=0.1, shaft_hz=shaft, ball_pass_modulation=0.3, bpfo_hz=bpfo)
    fe, ae = envelope_spectrum(measure(quiet, m, np.random.default_rng(4))[0], fs, (500.0, 11000.0))
    assert peak_prominence(fe, ae, bpfo)[1] > 5
    # modulation of the floor at 2x-4x: envelope lines there (AM at k x -> a line at k x), none at
    # 1x or at the bearing's orders
    m = Measurement(fs=fs, noise_rms=0.1, shaft_hz=shaft, modulation_harmonics=0.6, bpfo_hz=bpfo)
    fe, ae = envelope_spectrum(measure(quiet, m, np.random.default_rng(5))[0], fs, (500.0, 11000.0))
    assert max(peak_prominence(fe, ae, k * shaft)[1] for k in (2, 3, 4)) > 10
    assert peak_prominence(fe, ae, shaft)[1] < 3 and peak_prominence(fe, ae, bpfo)[1] < 3
    # another part's lone line (a belt at 0.37 x here): a line there alone, not at 1x, 2x or BPFO
    m = Measurement(fs=fs, noise_rms=0.1, shaft_hz=shaft, other_source_modulation=0.3, other_source_hz=0.37 * shaft)
    fe, ae = envelope_spectrum(measure(quiet, m, np.random.default_rng(6))[0], fs, (500.0, 11000.0))
    assert peak_prominence(fe, ae, 0.37 * shaft)[1] > 20
    assert max(peak_prominence(fe, ae, f)[1] for f in (shaft, 2 * shaft, 0.74 * shaft, bpfo)) < 5  # chance lines: 3-4


def test_rub_impacts_are_locked_to_the_shaft_angle():
    """A loose part or a rub point strikes at one shaft angle every turn: each impact off it by its own
    jitter, not by the sum of all before (a random walk of the intervals smears the comb's high orders within a
    record). So the envelope comb stays sharp up the orders: the 5x line stands as clearly as a line does
    (a 1 % random walk, the generator until session 35, left it at 4-8 x its neighbourhood)."""
    import numpy as np
    from rotorfault.generator.sensors import Measurement, measure
    from rotorfault.generator.signal import envelope_spectrum, peak_prominence

    fs, shaft, n = 25600.0, 23.0, 25600 * 10
    m = Measurement(fs=fs, noise_rms=0.1, shaft_hz=shaft, rub_impacts=2.0)
    for seed in range(4):
        fe, ae = envelope_spectrum(measure(np.zeros(n), m, np.random.default_rng(seed))[0], fs, (500.0, 11000.0))
        assert peak_prominence(fe, ae, shaft)[1] > 15 and peak_prominence(fe, ae, 5 * shaft)[1] > 15, seed


def test_a_relative_rub_keeps_its_share_of_a_loud_machine():
    """``rub_relative`` sets the rub's peak as a multiple of the recording's RMS, so the chain is linear
    in the signal: ten times the vibration gives exactly ten times the output (same draws), and the
    comb stands as clearly above a loud fault-like signal as above a quiet one. An absolute rub of the
    quiet machine's share is lost under the loud one."""
    import numpy as np
    from rotorfault.generator.sensors import Measurement, measure
    from rotorfault.generator.signal import envelope_spectrum, peak_prominence

    fs, shaft, n = 25600.0, 23.0, 25600 * 4
    x = np.random.default_rng(0).standard_normal(n)  # broadband vibration, RMS 1 m/s^2
    rel = Measurement(fs=fs, shaft_hz=shaft, rub_relative=10.0)
    y1, _ = measure(x, rel, np.random.default_rng(1))
    y10, _ = measure(10 * x, rel, np.random.default_rng(1))
    np.testing.assert_allclose(y10, 10 * y1, rtol=1e-9, atol=1e-9)
    fe, ae = envelope_spectrum(y10, fs, (500.0, 11000.0))
    assert peak_prominence(fe, ae, shaft)[1] > 8 and peak_prominence(fe, ae, 5 * shaft)[1] > 8  # 12-23 at seeds 0-2
    absolute = Measurement(fs=fs, shaft_hz=shaft, rub_impacts=10.0)  # 10 x the quiet signal's RMS
    fe, ae = envelope_spectrum(measure(10 * x, absolute, np.random.default_rng(1))[0], fs, (500.0, 11000.0))
    assert peak_prominence(fe, ae, shaft)[1] < 3
    # a healthy machine whose floor is most of its recording: the rub scales with the floor too
    floor = Measurement(fs=fs, shaft_hz=shaft, noise_rms=5.0, rub_relative=10.0)
    fe, ae = envelope_spectrum(measure(0.01 * x, floor, np.random.default_rng(1))[0], fs, (500.0, 11000.0))
    assert peak_prominence(fe, ae, shaft)[1] > 8


def test_a_rotating_load_puts_shaft_rate_sidebands_around_a_stationary_defect():
    """Truth: amplitude modulation at the shaft rate makes lines at BPFO +- 1x. An outer-race defect
    in the load zone under a steady load has none; under a load that rotates (an unbalance force of
    0.8 x the radial load) the impacts swell and fade once per revolution."""
    import math

    from rotorfault.generator.signal import envelope_spectrum, peak_prominence

    side = {}
    for ratio in (0.0, 0.8):
        cfg = resolve_config("configs/examples/outer.toml")
        cfg["measurement"]["duration_s"] = 2.0  # 0.5 Hz bins
        omega = 2 * math.pi * cfg["operating"]["rpm"] / 60
        cfg["rig"]["unbalance"] = {"node": 1, "amount_kg_m": ratio * cfg["operating"]["radial_load_n"] / omega**2}
        r = simulate(*parse_simulation(cfg))
        f, a = envelope_spectrum(r.channels["b1_housing_y"], r.fs, (1000.0, 10000.0))
        fo, fr = r.meta["bpfo_hz"], r.meta["shaft_hz"]
        side[ratio] = min(peak_prominence(f, a, fo + s * fr, tol_bins=1)[1] for s in (-1, 1))
    assert side[0.0] < 3
    assert side[0.8] > 30


def test_rotating_load_ratio_draws_an_unbalance_force_in_proportion_to_the_load():
    import math

    import rotorfault as rf
    from rotorfault.generator.config import ConfigError

    cfg, _ = rf.load_config("rig_25k6")
    cfg["randomise"].pop("unbalance_kg_m", None)
    cfg["randomise"]["rotating_load_ratio"] = [0.2, 0.5]
    plan = rf.plan(cfg, windows=40, classes="normal,outer")
    for run in plan.runs:
        op = run.spec.operating
        force = run.spec.rig.unbalance.amount * (2 * math.pi * op.rpm / 60) ** 2
        assert 0.2 * op.radial_load <= force <= 0.5 * op.radial_load * (1 + 1e-12)
    cfg["randomise"]["unbalance_kg_m"] = [0.0, 1e-5]
    with pytest.raises(ConfigError, match="unbalance_kg_m or rotating_load_ratio"):
        rf.plan(cfg, windows=40)


def test_the_chain_sums_its_sinusoids_as_the_sines_themselves():
    """Lines, tones and shaft harmonics are summed by each sinusoid's three-term recurrence, sample by
    sample (restarted every 256 samples): against numpy's sines over 5000 samples, to round-off."""
    from rotorfault.generator.sensors import _sines
    fs, n = 25600.0, 5000
    lines = [(29.7, 0.3, 1.1), (50.0, 0.1, 4.0), (1234.5, 0.02, 0.3), (12700.0, 0.5, 5.9)]
    t = np.arange(n) / fs
    want = sum(a * np.sin(2 * np.pi * f * t + p) for f, a, p in lines)
    np.testing.assert_allclose(_sines(n, fs, lines), want, rtol=0, atol=1e-11)  # the phases themselves round at 1e-12
    assert not _sines(7, fs, []).any()


@pytest.mark.parametrize("count", [1, 2, 3, 5, 9])
def test_the_sinusoids_hold_for_any_count_of_lines_from_near_0_hz_to_near_nyquist(count):
    """The recurrence runs four lines side by side, and leftover lines in four stretches: every
    count of lines, at 0.5 Hz and within 0.1 % of the Nyquist frequency (where the recurrence
    amplifies any phase difference of its two start samples 300 x), over 2 s and a partial block,
    against sines in extended precision: to 3e-11 of each line's amplitude, where their arguments
    (up to 1.6e5 rad) round at 3e-11 rad."""
    from rotorfault.generator.sensors import _sines
    fs, n = 25600.0, 51203
    rng = np.random.default_rng(count)
    f = rng.uniform(0.5, 0.4995 * fs, count)
    f[0], f[-1] = 0.5, 0.4995 * fs
    lines = [(fi, rng.uniform(0.1, 1.0), rng.uniform(0, 2 * np.pi)) for fi in f]
    i = np.arange(n, dtype=np.longdouble)
    want = sum(np.longdouble(a) * np.sin(np.longdouble(2 * np.pi * fi / fs) * i + np.longdouble(p)) for fi, a, p in lines)
    assert np.max(np.abs(_sines(n, fs, lines) - want.astype(float))) < 3e-11 * sum(a for _, a, _ in lines)


def test_the_noise_floor_has_its_rms_and_the_spectral_shape_asked_for():
    """White floor flat, a pink one falling as 1/f (power slope -1 on log axes), a half-pink one
    at 1 - p of the white level far above its knee, a measured shape as its amplitude density,
    each at the RMS asked for: Welch's PSD against those analytic shapes."""
    from rotorfault.generator.sensors import Measurement, measure
    from scipy.signal import welch

    fs, n = 25600.0, 25600 * 8 + 37  # a length with a large prime factor, as a record of revolutions
    quiet = np.zeros(n)

    def psd(**kw):
        y, _ = measure(quiet, Measurement(fs=fs, noise_rms=0.2, **kw), np.random.default_rng(7))
        assert np.std(y) == pytest.approx(0.2, rel=1e-9)
        f, p = welch(y, fs, nperseg=4096)
        return f, p

    def band(f, p, lo, hi):
        return p[(f >= lo) & (f < hi)].mean()

    f, white = psd()
    assert band(f, white, 200, 400) / band(f, white, 8000, 10000) == pytest.approx(1.0, rel=0.1)
    f, pink = psd(pink_fraction=1.0)
    keep = (f > 100) & (f < 10000)
    slope = np.polyfit(np.log(f[keep]), np.log(pink[keep]), 1)[0]
    assert slope == pytest.approx(-1.0, abs=0.05)
    f, half = psd(pink_fraction=0.5)  # at 10 kHz the 1/f part is about 1/8 of the white part
    assert band(f, half, 9000, 11000) / band(f, white, 9000, 11000) == pytest.approx(0.5, rel=0.15)
    f, shaped = psd(floor_f_hz=(0.0, 4000.0, 4001.0, 12800.0), floor_amplitude=(1.0, 1.0, 3.0, 3.0))
    assert band(f, shaped, 6000, 10000) / band(f, shaped, 500, 3500) == pytest.approx(9.0, rel=0.1)


def test_fast_lengths_are_the_5_smooth_numbers_scipy_picks():
    """The tables and the noise floor are drawn at fast FFT lengths, computed without scipy.fft's
    import: the least 2^a 3^b 5^c >= n, as scipy.fft.next_fast_len(n, real=True) gives."""
    import scipy.fft
    from rotorfault.generator.physics.bearing import fast_length

    ns = list(range(1, 5000)) + [5602, 36037, 65537, 102437, 999983, 2 ** 20 + 1]
    assert [fast_length(n) for n in ns] == [scipy.fft.next_fast_len(n, real=True) for n in ns]
    with pytest.raises(ValueError):
        fast_length(0)
