"""Snapshot joins for training: the same samples, new joins, and fault lines broken as real
stitched snapshots break them."""

import numpy as np
import pytest
from rotorfault.datasets.augment import join_snapshots
from rotorfault.generator.signal import envelope_spectrum, peak_prominence

FS = 25600.0


def _impact_train(f0: float, seconds: float, seed: int = 0) -> np.ndarray:
    """Impacts at f0 Hz ringing a 3 kHz resonance (damping 5 %), with a little noise."""
    n = int(seconds * FS)
    x = np.zeros(n)
    x[(np.arange(0, seconds, 1 / f0) * FS).astype(int)] = 1.0
    t = np.arange(256) / FS
    ring = np.exp(-0.05 * 2 * np.pi * 3000 * t) * np.sin(2 * np.pi * 3000 * t)
    return np.convolve(x, ring)[:n] + 0.01 * np.random.default_rng(seed).standard_normal(n)


def test_joins_keep_every_sample_and_never_the_original_order():
    x = np.random.default_rng(1).standard_normal((2, 4 * 2560 + 100))
    for seed in range(20):
        y = join_snapshots(x, FS, 0.1, np.random.default_rng(seed))
        assert y.shape == x.shape and not np.array_equal(y, x)
        np.testing.assert_array_equal(y[:, -100:], x[:, -100:])  # the remainder stays at the end
        pieces = lambda a: sorted(map(tuple, a[0, :4 * 2560].reshape(4, 2560)))
        assert pieces(y) == pieces(x)
        # both channels are cut at the same places (a sensor's axes stay in step)
        k = [int(np.flatnonzero((x[0, :4 * 2560].reshape(4, 2560) == p).all(axis=1))[0])
             for p in y[0, :4 * 2560].reshape(4, 2560)]
        np.testing.assert_array_equal(y[1, :4 * 2560].reshape(4, 2560), x[1, :4 * 2560].reshape(4, 2560)[k])
    short = x[:, :3 * 2560 - 1]  # not three pieces of 0.1 s: left whole (a window about one snapshot long)
    assert join_snapshots(short, FS, 0.1, np.random.default_rng(0)) is short
    with pytest.raises(ValueError, match="snapshot_s"):
        join_snapshots(x, FS, 0.0, np.random.default_rng(0))


def test_joined_snapshots_break_a_fault_line_into_a_lobe_one_snapshot_wide():
    # an impact train at 107.3 Hz, 0.64 s (16 revolutions at 1500 rpm): continuous, its envelope
    # line stands far above its neighbourhood; joined from 0.1 s pieces at random phases, the
    # line's power spreads over about +-10 Hz (1 / 0.1 s), as in a stitched run-to-failure record
    x = _impact_train(107.3, 0.64)
    f, a = envelope_spectrum(x, FS, (1000.0, 8000.0))
    _, whole = peak_prominence(f, a, 107.3, tol_bins=2, guard_bins=3, span_bins=30)
    broken = []
    for seed in range(5):
        f, a = envelope_spectrum(join_snapshots(x, FS, 0.1, np.random.default_rng(seed)), FS, (1000.0, 8000.0))
        broken.append(peak_prominence(f, a, 107.3, tol_bins=2, guard_bins=3, span_bins=30)[1])
    assert whole > 20
    assert np.median(broken) < 0.5 * whole
