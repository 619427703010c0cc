"""Calibration from healthy recordings (issue 13): the estimates recover what a synthetic
"machine" was built with (independent truths: a resonance of known frequency and Q, a 1x line
and a mains line of known amplitude, a known RMS), and a calibrated corpus is drawn around them."""

import json

import numpy as np
import pytest
import scipy.signal
from helpers import cli as _cli
from rotorfault.datasets.calibration import CalibrationError, estimate
from rotorfault.datasets.importers import import_rig

FS = 12000
RES_HZ, RES_Q = 3000.0, 12.0
SHAFT_HZ, SHAFT_AMP = 29.5, 0.05
LINE_AMP = 0.03


def _machine(seconds, seed):
    """White noise through one resonance (second order at RES_HZ, quality RES_HZ / -3 dB width = RES_Q)
    over a weak white floor, plus 1x and 60 Hz lines."""
    rng = np.random.default_rng(seed)
    n = int(seconds * FS)
    t = np.arange(n) / FS
    b, a = scipy.signal.iirpeak(RES_HZ, RES_Q, fs=FS)  # digital peak at RES_HZ, -3 dB width RES_HZ / Q
    x = scipy.signal.lfilter(b, a, rng.normal(0, 1.0, n)) + 0.02 * rng.normal(0, 1.0, n)
    return x + SHAFT_AMP * np.sin(2 * np.pi * SHAFT_HZ * t + 1.0) + LINE_AMP * np.sin(2 * np.pi * 60 * t + 2.0)


@pytest.fixture(scope="module")
def healthy(tmp_path_factory):
    d = tmp_path_factory.mktemp("healthy")
    body = [(f'[defaults]\nroot = "{d}"\nformat = "npy"\nfs_hz = {FS}\nunits = "m/s2"\nbearing = "cwru_6205"\n'
            f'rpm = {SHAFT_HZ * 60}\nspeed_exact = true\n')]
    for i in range(2):
        np.save(d / f"h{i}.npy", _machine(10, i))
        body.append(f'[[recording]]\npath = "h{i}.npy"\nlabel = "normal"\n')
    np.save(d / "f.npy", 5 * _machine(10, 9))  # a faulty recording: never used by the calibration
    body.append('[[recording]]\npath = "f.npy"\nlabel = "outer"\n')
    (d / "m.toml").write_text("\n".join(body))
    import_rig(d / "m.toml", d / "corpus", window=4096)
    return d


def test_estimates_recover_the_machine(healthy):
    cal = estimate(healthy / "corpus")
    assert cal.recordings == 2 and cal.fs_hz == FS
    x = _machine(10, 0)
    assert abs(cal.rms_ms2 / np.std(x) - 1) < 0.05  # the outer recording (5x louder) is left out
    assert abs(cal.resonances_hz[0] / RES_HZ - 1) < 0.03
    assert abs(cal.resonance_q[0] / RES_Q - 1) < 0.35
    assert abs(cal.shaft_1x_ms2 / SHAFT_AMP - 1) < 0.15
    assert cal.line_hz == 60.0 and abs(cal.line_ms2 / LINE_AMP - 1) < 0.15
    # the floor shape peaks at the resonance
    f, a = np.asarray(cal.floor_f_hz), np.asarray(cal.floor_amplitude)
    assert abs(f[np.argmax(a)] / RES_HZ - 1) < 0.1


def test_calibrated_corpus_is_drawn_around_the_estimates(healthy, tmp_path):
    out = tmp_path / "c"
    r = _cli("generate", "tests/data/tiny_corpus.toml", "--calibrate", str(healthy / "corpus"), "--out", str(out),
             "--no-progress")
    assert r.returncode == 0, r.stderr
    assert "calibrated to 2 healthy recordings" in r.stdout and "60 Hz line" in r.stdout
    man = json.loads((out / "_manifest.json").read_text())
    cal = man["config"]["calibration"]
    assert cal["recordings"] == 2 and abs(cal["resonances_hz"][0] / RES_HZ - 1) < 0.03
    import pyarrow.parquet as pq

    t = pq.read_table(out / "part-00000.parquet").to_pandas()
    assert t["noise_rms_ms2"].between(0.6 * cal["rms_ms2"], 1.6 * cal["rms_ms2"]).all()
    assert t["housing_resonance_hz"].between(0.85 * RES_HZ * 0.97, 1.15 * RES_HZ * 1.03).all()
    # a synthetic healthy window's floor now has the machine's shape: most power near the resonance
    normal = t[t["label"] == "normal"].iloc[0]
    w = np.asarray(normal["b1_housing_y"], float)
    f, p = scipy.signal.welch(w, FS, nperseg=512)
    assert abs(f[np.argmax(p * (f > 500))] / RES_HZ - 1) < 0.25


def test_a_calibration_from_a_manifest_names_the_manifest(healthy):
    from rotorfault.api import calibrate

    cal = calibrate(healthy / "m.toml")  # imported to a temporary folder first, gone afterwards
    assert cal.source == str((healthy / "m.toml").resolve()) and cal.recordings == 2


def test_no_healthy_windows_or_another_rate_is_refused(healthy, tmp_path):
    (tmp_path / "m.toml").write_text(f'[defaults]\nroot = "{healthy}"\nformat = "npy"\nfs_hz = {FS}\n'
                                     'bearing = "cwru_6205"\nrpm = 1770\n[[recording]]\npath = "f.npy"\n'
                                     'label = "outer"\n')
    import_rig(tmp_path / "m.toml", tmp_path / "faulty", window=4096)
    with pytest.raises(CalibrationError, match="no window is labelled normal"):
        estimate(tmp_path / "faulty")
    from rotorfault.api import calibrate

    with pytest.raises(ValueError, match=r"m.toml: no recording is labelled normal"):  # nothing imported
        calibrate(tmp_path / "m.toml")
    r = _cli("generate", "tests/data/tiny_corpus.toml", "--calibrate", str(healthy / "corpus"), "--fs", "25600",
             "--out", str(tmp_path / "c"), "--no-progress")
    assert r.returncode == 2 and "12000 Hz and the corpus at 25600 Hz" in r.stderr and not (tmp_path / "c").exists()
    r = _cli("generate", "tests/data/tiny_corpus.toml", "--calibrate", str(tmp_path / "nothing"),
             "--out", str(tmp_path / "c"), "--no-progress")
    assert r.returncode == 2 and "neither a corpus folder nor a rig manifest" in r.stderr
    # a generated corpus (healthy windows and all) is not a machine's recordings
    r = _cli("generate", "tests/data/tiny_corpus.toml", "--out", str(tmp_path / "synthetic"), "--no-progress")
    assert r.returncode == 0, r.stderr
    r = _cli("generate", "tests/data/tiny_corpus.toml", "--calibrate", str(tmp_path / "synthetic"),
             "--out", str(tmp_path / "c"), "--no-progress")
    assert r.returncode == 2 and "origin = real); this one is 'synthetic'" in r.stderr
    assert not (tmp_path / "c").exists()


def test_plot_reads_imported_real_corpora_and_titles_say_what_the_window_is(healthy, tmp_path):
    r = _cli("plot", str(healthy / "corpus"), "--out", str(tmp_path / "png"))
    assert r.returncode == 0, r.stderr
    assert sorted(p.name for p in (tmp_path / "png").glob("*.png")) == ["normal.png", "outer.png"]
    from rotorfault.generator.plots import _title

    t = _title("outer", {"run_id": "run-1", "window_index": 3, "rpm": 1797.0, "fs_hz": 12000.0, "load_n": 500.0,
                         "outer_defect_length_m": 0.0012})
    assert t == "outer: run run-1, window 3, 1797 rpm, 500 N, 12000 Hz, outer defect 1.2 mm"


def test_plot_compare_puts_a_synthetic_and_a_real_corpus_side_by_side(healthy, tmp_path):
    import rotorfault as rf

    rf.generate("tests/data/tiny_corpus.toml", tmp_path / "syn", workers=1)
    r = _cli("plot", str(tmp_path / "syn"), "--compare", str(healthy / "corpus"), "--out", str(tmp_path / "png"))
    assert r.returncode == 0, r.stderr
    # tiny corpus: normal, outer, inner+misalignment; the imported one: normal, outer
    assert sorted(p.name for p in (tmp_path / "png").glob("*.png")) == ["normal_compare.png", "outer_compare.png"]
    r = _cli("plot", str(healthy / "corpus"), "--compare", str(tmp_path / "syn"), "--out", str(tmp_path / "x"),
             "--channel", "nosuch")
    assert r.returncode == 2 and "no channel 'nosuch'" in r.stderr
