"""Decimation of the internal-rate record against scipy's polyphase resampler (an independent
implementation of the same filter) and against the sampling theorem."""

import numpy as np
import pytest
import scipy.signal
from rotorfault.generator.decimation import decimate


@pytest.mark.parametrize("m", [2, 5, 6, 16])
def test_decimate_is_resample_poly_on_the_kept_samples(m):
    rng = np.random.default_rng(m)
    x = rng.standard_normal((3000 * m + 7, 4))[:, 2]  # a strided record column, length not a multiple of m
    ref = scipy.signal.resample_poly(x, 1, m, window=("kaiser", 8.0))
    for start, n in ((0, len(ref)), (0, 3), (11, 500), (len(ref) - 40, 40), (7, 0)):
        np.testing.assert_allclose(decimate(x, m, start, n), ref[start:start + n], rtol=0,
                                   atol=1e-13 * np.abs(ref).max())


def test_decimate_passes_the_band_and_stops_what_would_alias():
    fs_out, m = 25600.0, 6
    t = np.arange(200_000) / (fs_out * m)
    inband = decimate(np.sin(2 * np.pi * 5000.0 * t), m, 100, 4096)
    assert np.sqrt(2) * inband.std() == pytest.approx(1.0, abs=1e-3)  # 5 kHz: passed
    alias = decimate(np.sin(2 * np.pi * (fs_out - 5000.0) * t), m, 100, 4096)
    assert np.abs(alias).max() < 1e-3  # 20.6 kHz would fold onto 5 kHz: stopped (> 60 dB)


def test_decimate_refuses_what_it_cannot_do():
    with pytest.raises(ValueError, match="integer >= 2"):
        decimate(np.zeros(100), 1, 0, 10)
    with pytest.raises(ValueError, match="1-D"):
        decimate(np.zeros((100, 2)), 4, 0, 10)


def test_an_output_rate_above_the_internal_rate_is_integrated_at_that_rate():
    """fs above the converged internal rate (153.6 kHz) runs the solver at fs itself (a finer step,
    nothing to decimate); it had been refused for every fs above 153.6 kHz although fs_hz accepts
    1 MHz. The record, low-passed to 25.6 kHz, is the 25.6 kHz record of the same run."""
    import rotorfault as rf

    fast = rf.simulate("examples/outer", duration_s=0.05, set=["measurement.fs_hz=204800"])
    slow = rf.simulate("examples/outer", duration_s=0.05)
    assert fast.meta["internal_rate_hz"] == 204800.0 and fast.fs == 204800.0
    a = scipy.signal.resample_poly(fast.channels["b1_housing_y"], 1, 8, window=("kaiser", 8.0))
    b = slow.channels["b1_housing_y"]
    assert a.std() == pytest.approx(b.std(), rel=0.01)
    assert np.std(a - b) < 0.05 * b.std()  # the two steps' error, not another model
