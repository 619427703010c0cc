"""Windows defined in shaft revolutions (issue 13): every window spans the same number of
revolutions whatever the speed, so a fault line falls on the same order bin at 300 rpm as
at 1800; the rest of the pipeline (resume, import, training, evaluation) carries them."""

import json
from pathlib import Path

import numpy as np
import pytest
from helpers import cli as _cli
from helpers import files as _files
from rotorfault.datasets.corpus import CorpusDataset
from rotorfault.datasets.importers import import_rig
from rotorfault.datasets.transforms import OrderEnvelope
from rotorfault.generator.config import ConfigError, load_toml
from rotorfault.generator.corpus import generate
from rotorfault.generator.sampling import apply_cli_overrides, plan_corpus

TINY = Path(__file__).parent / "data" / "tiny_corpus.toml"
REVS, HOP_REVS = 8.0, 4.0


def _rev_config(**over):
    c = load_toml(TINY)
    c["window"] = {"revolutions": REVS, "hop_revolutions": HOP_REVS, "per_run": 2}
    c["operating"]["rpm"] = [300, 1800]
    c.update(over)
    return c


@pytest.fixture(scope="module")
def rev_corpus(tmp_path_factory):
    out = tmp_path_factory.mktemp("rev") / "corpus"
    generate(plan_corpus(_rev_config()), out, workers=1, progress=False)
    return out


def test_each_window_spans_the_same_revolutions_at_its_runs_speed(rev_corpus):
    ds = CorpusDataset(rev_corpus)
    man = ds.manifest
    assert man["window_length"] is None and man["window_revolutions"] == REVS
    rpms = ds.meta["rpm"]
    assert rpms.min() < 700 and rpms.max() > 1300  # the speed range is really spanned
    lengths = []
    for k in range(len(ds)):
        per_rev = 12000 * 60 / rpms[k]  # samples per revolution from the run's speed alone
        n = ds.window(k).shape[1]
        lengths.append(n)
        assert abs(n - REVS * per_rev) <= 0.5
        assert abs(ds.meta["hop_samples"][k] - HOP_REVS * per_rev) <= 0.5
    assert man["window_length_range"] == [min(lengths), max(lengths)]
    # consecutive windows of a run overlap by exactly length - hop samples (one continuous signal)
    for k in range(len(ds) - 1):
        if ds.meta["run_id"][k] == ds.meta["run_id"][k + 1]:
            h = int(ds.meta["hop_samples"][k])
            np.testing.assert_array_equal(ds.window(k)[:, h:], ds.window(k + 1)[:, :-h])


def test_a_line_falls_on_the_same_order_bin_at_any_speed():
    """An impact train at 3.58 x shaft, at 300 and at 1800 rpm: with windows of R revolutions
    the envelope-spectrum bin spacing is 1/R order at both speeds, so the line peaks at the
    same order; with a fixed sample count the slow window cannot resolve it as well."""
    fs, order = 25600.0, 3.58
    tr = OrderEnvelope(max_order=12, n_orders=512)
    peaks, widths = [], []
    for rpm in (300.0, 1800.0):
        shaft = rpm / 60
        n = round(16 * fs / shaft)  # 16 revolutions
        t = np.arange(n) / fs
        ring = np.exp(-np.arange(256) / fs * 2000) * np.sin(2 * np.pi * 4000 * np.arange(256) / fs)
        pulses = np.zeros(n)
        pulses[(np.arange(0, t[-1], 1 / (order * shaft)) * fs).astype(int)] = 1.0
        x = np.convolve(pulses, ring)[:n] + np.random.default_rng(0).normal(0, 0.02, n)
        spec = tr(x[None, :], {"fs_hz": fs, "shaft_hz": shaft})[0]
        peaks.append(tr.orders[np.argmax(spec)])
        widths.append(np.sum(spec > 0.5 * spec.max()))
    assert abs(peaks[0] - order) < 1 / 16 and abs(peaks[1] - order) < 1 / 16
    assert abs(peaks[0] - peaks[1]) < 1e-9  # the same bin
    assert abs(widths[0] - widths[1]) <= 2  # the same line width in orders


def test_resume_and_worker_count_give_the_same_bytes(rev_corpus, tmp_path):
    out = tmp_path / "two"
    generate(plan_corpus(_rev_config()), out, workers=2, progress=False)
    assert _files(out) == _files(rev_corpus)


def test_conflicting_or_bad_window_keys_are_refused():
    c = _rev_config()
    c["window"]["length"] = 1024
    with pytest.raises(ConfigError, match="window.length and window.revolutions exclude each other"):
        plan_corpus(c)
    c = _rev_config()
    c["window"]["revolutions"] = 0.5
    with pytest.raises(ConfigError, match="window.revolutions"):
        plan_corpus(c)
    c = _rev_config()
    c["operating"]["rpm"] = [2, 3]  # 8 revolutions at 3 rpm: far over 2^20 samples
    with pytest.raises(ConfigError, match="revolutions = 8 at"):
        plan_corpus(c)
    # --window-length on a revolutions config replaces it (and the reverse)
    plan = plan_corpus(apply_cli_overrides(_rev_config(), window_length=1024))
    assert {r.window_length for r in plan.runs} == {1024}
    plan = plan_corpus(apply_cli_overrides(load_toml(TINY), window_revolutions=6))
    for run in plan.runs:
        rpm = run.spec.operating.speed * 30 / np.pi  # rad/s -> rpm
        assert run.window_length == round(6 * 12000 * 60 / rpm) and run.hop == run.window_length
    assert len({r.window_length for r in plan.runs}) > 1


def test_train_evaluate_and_the_time_input_on_revolution_windows(rev_corpus, tmp_path):
    r = _cli("train", str(rev_corpus), "--out", str(tmp_path / "t"), "--epochs", "1", "--input", "time")
    assert r.returncode == 2 and "sample count varies with speed" in r.stderr and not (tmp_path / "t").exists()
    r = _cli("train", str(rev_corpus), "--out", str(tmp_path / "run"), "--epochs", "2")
    assert r.returncode == 0, r.stderr
    cfg = json.loads((tmp_path / "run" / "config.json").read_text())
    assert cfg["window_revolutions"] == REVS and cfg["window_length"] is None
    # a corpus of contiguous 1024-sample windows (2-3 revolutions) is re-cut per recording to
    # the model's 8 revolutions at that recording's speed
    short = tmp_path / "short"
    c = apply_cli_overrides(_rev_config(seed=11, windows=24), window_length=1024, rpm="1200:1800")
    c["window"]["per_run"] = 8
    generate(plan_corpus(c), short, workers=1, progress=False)
    r = _cli("evaluate", str(tmp_path / "run"), str(short), "--out", str(tmp_path / "rep.json"))
    assert r.returncode == 0, r.stderr
    rep = json.loads((tmp_path / "rep.json").read_text())
    ds = CorpusDataset(short)
    want = [round(REVS * 12000 / f) for f in ds.meta["shaft_hz"]]
    assert rep["warnings"] == [] and rep["reframed_to_samples"] == [min(want), max(want)]
    assert "re-cut to" in r.stdout


def test_import_rig_in_revolutions_follows_each_recordings_speed(tmp_path):
    """Two recordings of one machine at 600 and 1500 rpm (a shaft comb the estimator finds):
    windows of 10 revolutions are 2.5 x longer in time at the slow one."""
    fs = 12000
    rng = np.random.default_rng(3)
    raw = tmp_path / "raw"
    raw.mkdir()
    for name, rpm in (("slow", 600.0), ("fast", 1500.0)):
        t = np.arange(int(12 * fs)) / fs
        f = rpm / 60
        x = sum(0.1 * np.sin(2 * np.pi * k * f * t + rng.uniform(0, 6)) for k in range(1, 9))
        np.save(raw / f"{name}.npy", x + rng.normal(0, 0.3, len(t)))
    (raw / "m.toml").write_text(
        '[defaults]\nfs_hz = 12000\nbearing = "cwru_6205"\n'
        '[[recording]]\npath = "slow.npy"\nlabel = "normal"\nrpm = 630\n'
        '[[recording]]\npath = "fast.npy"\nlabel = "normal"\nrpm = 1450\n')
    r = _cli("import-rig", str(raw / "m.toml"), "--out", str(tmp_path / "real"), "--window-revolutions", "10")
    assert r.returncode == 0, r.stderr
    ds = CorpusDataset(tmp_path / "real")
    for k in range(len(ds)):
        true_rpm = 600.0 if "slow" in ds.meta["run_id"][k] else 1500.0
        assert abs(ds.window(k).shape[1] / (10 * fs * 60 / true_rpm) - 1) < 0.005  # the estimate, not the nominal
    assert ds.manifest["window_revolutions"] == 10 and "10 shaft revolutions" in _cli("info", str(tmp_path / "real")).stdout
    r = _cli("import-rig", str(raw / "m.toml"), "--out", str(tmp_path / "x"), "--hop-revolutions", "5")
    assert r.returncode == 2 and "hop_revolutions (--hop-revolutions) needs window_revolutions (--window-revolutions)" in r.stderr
    for extra in (["--window", "2048"], ["--hop", "1024"]):  # one way of cutting windows at a time
        r = _cli("import-rig", str(raw / "m.toml"), "--out", str(tmp_path / "x"), "--window-revolutions", "10", *extra)
        assert r.returncode == 2 and "exclude each other" in r.stderr and not (tmp_path / "x").exists()
    with pytest.raises(ValueError, match=r"units \(--units\) must be g or m/s2, got 'furlongs'"):
        import_rig(raw / "m.toml", tmp_path / "x", units="furlongs")
    assert not (tmp_path / "x").exists()
    # a hop of a sample (0.0005 revolutions): 132 000 windows of the slow 12 s record, 5.9 GiB in
    # memory before anything is written: refused, naming the hop, and the corpus already there is kept
    before = sorted(p.name for p in (tmp_path / "real").iterdir())
    with pytest.raises(ValueError, match=r"slow.npy: \d+ windows of \d+ samples with --hop-revolutions 0.0005 "
                                         r"\(1 sample\) are \d+.\d GiB"):
        import_rig(raw / "m.toml", tmp_path / "real", window_revolutions=10, hop_revolutions=0.0005, overwrite=True)
    assert sorted(p.name for p in (tmp_path / "real").iterdir()) == before
    # a slow machine's short record: 8.5 revolutions of 10 at 600 rpm is one window of all of it
    # (as evaluate cuts); 5 of 10 (under 1 / 1.5 of a window) still stops the import, naming the file
    np.save(raw / "short.npy", np.load(raw / "slow.npy")[:int(0.85 * fs)])
    np.save(raw / "shorter.npy", np.load(raw / "slow.npy")[:int(0.5 * fs)])
    base = (raw / "m.toml").read_text()
    (raw / "m2.toml").write_text(base + '[[recording]]\npath = "short.npy"\nlabel = "normal"\nrpm = 600\nspeed_exact = true\n')
    r = _cli("import-rig", str(raw / "m2.toml"), "--out", str(tmp_path / "real2"), "--window-revolutions", "10")
    assert r.returncode == 0, r.stderr
    ds = CorpusDataset(tmp_path / "real2")
    short = [k for k in range(len(ds)) if "short" in ds.meta["run_id"][k]]
    assert len(short) == 1 and ds.window(short[0]).shape[1] == int(0.85 * fs)
    (raw / "m3.toml").write_text(base + '[[recording]]\npath = "shorter.npy"\nlabel = "normal"\nrpm = 600\nspeed_exact = true\n')
    r = _cli("import-rig", str(raw / "m3.toml"), "--out", str(tmp_path / "real3"), "--window-revolutions", "10")
    assert r.returncode == 2 and "shorter.npy" in r.stderr and "shorter than the window" in r.stderr
    assert not (tmp_path / "real3").exists()
