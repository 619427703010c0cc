"""Data layer: importers on the real recordings, resampling, splits, the torch Dataset."""

import json
import math

import numpy as np
import pyarrow.parquet as pq
import pytest
import scipy.signal
import torch
from rotorfault.datasets.corpus import CorpusDataset
from rotorfault.datasets.importers import import_rig, read_rig_manifest, resample
from rotorfault.datasets.labels import binary, get_mapping, location
from rotorfault.datasets.recipes import make_manifest
from rotorfault.datasets.splits import group_split
from rotorfault.datasets.transforms import OrderEnvelope, Standardize, prewhiten
from rotorfault.generator.config import ConfigError
from rotorfault.generator.signal import envelope_spectrum
from torch.utils.data import DataLoader


@pytest.fixture(scope="module")
def cwru12k(rigdata, tmp_path_factory):
    d = tmp_path_factory.mktemp("cwru")
    (d / "m.toml").write_text(make_manifest("cwru", rigdata / "CWRU"))
    import_rig(d / "m.toml", d / "corpus")
    return d / "corpus"


def test_cwru_import_shapes_rates_labels_and_defect_orders(cwru12k):
    man = json.loads((cwru12k / "_manifest.json").read_text())
    assert man["origin"] == "real" and man["fs_hz"] == 12000 and man["channels"] == ["de"]
    assert set(man["labels"]) == {"normal", "inner", "outer", "ball"}
    t = pq.read_table(cwru12k / man["shards"][0]["file"])
    assert t.schema.field("de").type.list_size == 4096
    row = t.slice(0, 1).to_pylist()[0]
    assert row["origin"] == "real" and row["source_file"].endswith(".mat")
    assert row["bpfo_hz"] / row["shaft_hz"] == pytest.approx(3.585, abs=1e-3)  # CWRU DE 6205
    assert row["bpfi_hz"] / row["shaft_hz"] == pytest.approx(5.415, abs=1e-3)
    assert row["units"] == "m/s2"
    # 97_Normal_0: 243 938 samples -> 59 non-overlapping windows of 4096
    ds = CorpusDataset(cwru12k)
    assert int(np.sum(ds.stored_labels == "normal")) == 243938 // 4096


def test_cwru_outer_race_record_shows_bpfo_in_its_envelope(cwru12k):
    # independent physics check on real data: 130@6_0 (0.007 in, load zone)
    ds = CorpusDataset(cwru12k, with_meta=True)
    k = next(i for i in range(len(ds)) if "130@6_0" in ds.meta["source_file"][i])
    x, _, meta = ds[k]
    f, a = envelope_spectrum(x.numpy()[0], meta["fs_hz"], (2000, 5500))
    peak = f[(f > 20) & (f < 200)][np.argmax(a[(f > 20) & (f < 200)])]
    assert abs(peak - meta["bpfo_hz"]) < 2 * (f[1] - f[0])


def test_mfpt_and_femto_recipes(rigdata, tmp_path):
    (tmp_path / "mfpt.toml").write_text(make_manifest("mfpt", rigdata / "MFPT"))
    man = import_rig(tmp_path / "mfpt.toml", tmp_path / "mfpt", fs=25600)
    assert man["labels"] == {"inner": 126, "outer": 126} or set(man["labels"]) == {"inner", "outer"}
    t = pq.read_table(tmp_path / "mfpt" / "part-00000.parquet",
                      columns=["fs_hz", "rpm", "rpm_nominal", "speed_source", "load_n"])
    assert set(t.column("fs_hz").to_pylist()) == {25600.0}
    assert set(t.column("rpm_nominal").to_pylist()) == {1500.0}  # the manifest's value, kept
    # the speed found in the vibration: the documented 25 Hz less 0.5-1.5 % (BPFI agrees)
    assert all(0.985 < r / 1500.0 < 0.995 for r in t.column("rpm").to_pylist())
    assert set(t.column("speed_source").to_pylist()) == {"estimated"}
    (tmp_path / "femto.toml").write_text(make_manifest("femto", rigdata / "FEMTO"))
    man = import_rig(tmp_path / "femto.toml", tmp_path / "femto", window=2560)
    assert man["labels"] == {"fault": 120, "normal": 120}  # 20 + 20 snapshots of 6 runs, stitched
    assert man["runs"] == 12
    with pytest.raises(ValueError, match="shorter than the window"):
        import_rig(tmp_path / "femto.toml", tmp_path / "femto2", window=1 << 20)
    assert not (tmp_path / "femto2").exists()


def test_xjtu_layout_on_synthetic_files(tmp_path):
    root = tmp_path / "XJTU-SY"
    rng = np.random.default_rng(0)
    for run in ("Bearing1_1", "Bearing1_4"):
        d = root / "35Hz12kN" / run
        d.mkdir(parents=True)
        for n in range(1, 31):
            x = rng.standard_normal((2048, 2))
            body = "\n".join(f"{a:.6f},{b:.6f}" for a, b in x)
            (d / f"{n}.csv").write_text("Horizontal_vibration_signals,Vertical_vibration_signals\n" + body)
    (tmp_path / "x.toml").write_text(make_manifest("xjtu", root))
    man = import_rig(tmp_path / "x.toml", tmp_path / "xc", window=2048)
    assert man["labels"] == {"normal": 20, "outer": 10, "fault": 10}  # 1_1 outer race, 1_4 cage
    t = pq.read_table(tmp_path / "xc" / "part-00000.parquet", columns=["rpm", "bpfo_hz", "shaft_hz"])
    assert set(t.column("rpm").to_pylist()) == {2100.0}
    assert t.column("bpfo_hz")[0].as_py() / t.column("shaft_hz")[0].as_py() == pytest.approx(3.0831, abs=1e-3)


def test_resampling_preserves_tone_frequency_and_amplitude():
    fs_in, f0, amp = 48828.0, 1234.5, 0.7
    t = np.arange(int(2 * fs_in)) / fs_in
    x = amp * np.sin(2 * np.pi * f0 * t)
    y, fs_out = resample(x, fs_in, 25600.0)
    assert fs_out == 25600.0
    mid = y[len(y) // 4: 3 * len(y) // 4]
    spec = np.abs(np.fft.rfft(mid * np.hanning(len(mid))))
    f = np.fft.rfftfreq(len(mid), 1 / fs_out)
    assert abs(f[np.argmax(spec)] - f0) <= f[1] - f[0]
    assert np.sqrt(2) * mid.std() == pytest.approx(amp, rel=0.01)
    # a tone above the new Nyquist is removed, not aliased
    z, _ = resample(np.sin(2 * np.pi * 20000 * t), fs_in, 25600.0)
    assert z[len(z) // 4: 3 * len(z) // 4].std() < 0.01


def _write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return p


@pytest.mark.parametrize("body, message", [
    ('path = "missing.csv"\nlabel = "normal"', "file not found"),
    ('path = "nan.csv"\nlabel = "normal"', "NaN"),
    ('path = "const.csv"\nlabel = "normal"', "constant"),
    ('path = "text.csv"\nlabel = "normal"', "non-numeric"),
    ('path = "ok.csv"\nlabel = "cage"', "unknown label 'cage'"),
    ('path = "ok.csv"\nlabel = "normal"\nbearing = "no_such"', "neither a preset"),
    ('path = "two.mat"\nlabel = "normal"', "ambiguous"),
    ('path = "ok.csv"\nlabel = "normal"\ncolour = 1', "unknown key colour"),
    # a file with several channels must say which: raveling a matrix interleaved them into one signal
    ('path = "matrix.mat"\nlabel = "normal"\nvariable = "data"', "2 channels.*set column"),
    ('path = "matrix.mat"\nlabel = "normal"\nvariable = "data"\ncolumn = 2', "column must be an integer in 0..1"),
    ('path = "cube.npy"\nlabel = "normal"', "3 dimensions"),
    ('path = "wide.npy"\nlabel = "normal"', "3 channels.*set column"),
    ('path = "timed.csv"\nlabel = "normal"', "2 columns.*set column"),
    # an instrument's preamble before the table: the lines counted, skip_rows named
    ('path = "pre.csv"\nlabel = "normal"', "4 lines before its first row of numbers.*set skip_rows = 3"),
    ('path = "pre.csv"\nlabel = "normal"\nskip_rows = 1', "4 lines before its first row of numbers"),
    ('path = "ok.csv"\nlabel = "normal"\nskip_rows = -1', "skip_rows must be a whole number >= 0"),
    ('path = "ok.csv"\nlabel = "normal"\nskip_rows = 2.0', "skip_rows must be a whole number >= 0"),
    ('path = "ok.csv"\nlabel = "normal"\nskip_rows = 500', "skip_rows = 500 skips all of its 500 lines"),
    ('path = "wide.npy"\nlabel = "normal"\nskip_rows = 2', "skip_rows is for csv files.*npy"),
    ('path = "stereo.wav"\nlabel = "normal"', "2 channels.*set column"),
    # a WAV header's rate is the file's: one unlike the manifest's put every line at a wrong frequency
    ('path = "fast.wav"\nlabel = "normal"', "WAV header's rate is 2000 Hz, the manifest's fs_hz 1000 Hz"),
    ('path = "timed.csv"\nlabel = "normal"\ncolumn = "t"', "like a time or index column"),
    ('path = "s.mat"\nlabel = "normal"\nvariable = "rec.Y(3).Data"', r"rec.Y\(3\): rec.Y has 2 element"),
    ('path = "s.mat"\nlabel = "normal"\nvariable = "rec.Z"', "rec has no field 'Z'"),
    ('path = "ok.csv"\nlabel = "normal"\nstitch = "false"', "stitch must be true or false"),  # was read as true
    ('path = "ok.csv"\nlabel = "normal"\nload_n = -3', "load_n must be a number >= 0"),  # had been stored
    ('path = "ok.csv"\nlabel = "normal"\nrpm = 60000', "cannot hold the shaft's own 1000 Hz"),  # fs 1000: Nyquist 500
    # one signal listed twice (here under another spelling and group) had been imported twice: counted
    # twice in every score, and able to land on both sides of calibrate's halves
    ('path = "ok.csv"\nlabel = "normal"\n[[recording]]\npath = "./ok.csv"\nlabel = "normal"\ngroup = "b"',
     r"recording\[1\] reads the same signal as recording\[0\] \(./ok.csv\)"),
])
def test_bad_input_is_refused_naming_file_and_field(tmp_path, body, message):
    import scipy.io
    import scipy.io.wavfile
    _write(tmp_path, "nan.csv", "1\n2\nnan\n4\n" * 100)
    _write(tmp_path, "const.csv", "3\n" * 500)
    _write(tmp_path, "text.csv", "1\n2\nabc\n" * 100)
    _write(tmp_path, "ok.csv", "\n".join(str(v) for v in np.random.default_rng(0).standard_normal(500)))
    scipy.io.savemat(tmp_path / "two.mat", {"a": np.arange(100.0), "b": np.arange(100.0) * 2})
    noise = np.random.default_rng(1).standard_normal((600, 3))
    scipy.io.savemat(tmp_path / "matrix.mat", {"data": noise[:, :2]})
    np.save(tmp_path / "cube.npy", noise.reshape(100, 6, 3))
    np.save(tmp_path / "wide.npy", noise.T)
    _write(tmp_path, "timed.csv", "t,acc\n" + "\n".join(f"{i / 1000},{v}" for i, v in enumerate(noise[:, 0])))
    _write(tmp_path, "pre.csv", "Data sheet\nrate\t1000 Hz\n\nt\tacc\n" + "\n".join(f"{i}\t{v}" for i, v in enumerate(noise[:, 0])))
    scipy.io.wavfile.write(tmp_path / "stereo.wav", 1000, noise[:, :2].astype(np.float32))
    scipy.io.wavfile.write(tmp_path / "fast.wav", 2000, noise[:, 0].astype(np.float32))
    scipy.io.savemat(tmp_path / "s.mat", {"rec": {"Y": np.array([{"Data": noise[:, 0]}, {"Data": noise[:, 1]}],
                                                               dtype=object)}})
    m = _write(tmp_path, "m.toml", '[defaults]\nfs_hz = 1000\nrpm = 600\nbearing = "cwru_6205"\n'
               f'[[recording]]\n{body}\n')
    with pytest.raises((ValueError, ConfigError), match=message):
        import_rig(m, tmp_path / "out", window=64)
    assert not (tmp_path / "out").exists()


def test_two_columns_of_one_file_are_two_recordings(tmp_path):
    """The duplicate check is on the signal (file, variable, column), not the file: a file holding two
    accelerometers may be listed once per column."""
    x = np.random.default_rng(3).standard_normal((640, 2))
    np.save(tmp_path / "two.npy", x)
    m = _write(tmp_path, "m.toml", '[defaults]\nfs_hz = 1000\nrpm = 600\nbearing = "cwru_6205"\n'
               '[[recording]]\npath = "two.npy"\nlabel = "normal"\ncolumn = 0\n'
               '[[recording]]\npath = "two.npy"\nlabel = "normal"\ncolumn = 1\ngroup = "b"\n')
    recs, _ = read_rig_manifest(m)
    assert [r.column for r in recs] == [0, 1]


def test_a_rate_too_high_for_memory_is_refused_before_resampling(tmp_path):
    _write(tmp_path, "ok.csv", "\n".join(str(v) for v in np.random.default_rng(0).standard_normal(5000)))
    m = _write(tmp_path, "m.toml", '[defaults]\nfs_hz = 1000\nrpm = 600\nbearing = "cwru_6205"\n'
               '[[recording]]\npath = "ok.csv"\nlabel = "normal"\n')
    with pytest.raises(ValueError, match=r"ok.csv: resampling 5000 samples from 1000 Hz to 1e\+12 Hz needs about"):
        import_rig(m, tmp_path / "out", fs=1e12, window=64)
    assert not (tmp_path / "out").exists()


def test_the_channel_named_is_the_one_imported(tmp_path):
    """A matrix's column, a struct array's element (MATLAB's 1-based index), a header name, a csv table
    after its preamble (skip_rows), space-aligned text, a WAV file's channel (float, and 16-bit PCM times its scale): each import holds
    exactly the samples of the channel the manifest names."""
    import scipy.io
    import scipy.io.wavfile
    rng = np.random.default_rng(2)
    x = rng.standard_normal((3000, 3)) * [1.0, 10.0, 100.0]  # the channels told apart by their level
    scipy.io.savemat(tmp_path / "m.mat", {"data": x, "rec": {"Y": np.array([{"Data": x[:, 0]}, {"Data": x[:, 2]}],
                                                                            dtype=object)}})
    np.save(tmp_path / "rows.npy", x.T)  # channels along the rows: samples are the longer side
    (tmp_path / "h.csv").write_text("t,a,b\n" + "\n".join(f"{i / 1000},{float(a)!r},{float(b)!r}" for i, (a, b, _) in enumerate(x)))
    (tmp_path / "s.txt").write_text("\n".join(f"  {float(a)!r}    {float(b)!r}  " for a, b, _ in x))
    (tmp_path / "p.csv").write_text("Logger 7; channels 3\n\nsensitivity; 100 mV/g\nt;a;b\n"  # a preamble, then the table
                                    + "\n".join(f"{i};{float(a)!r};{float(b)!r}" for i, (a, b, _) in enumerate(x)))
    scipy.io.wavfile.write(tmp_path / "f.wav", 1000, x.astype(np.float32))
    pcm = np.round(x / 400 * 32767).astype(np.int16)  # counts of a +-400 m/s2 full scale
    scipy.io.wavfile.write(tmp_path / "p.wav", 1000, pcm)
    u8 = np.round(x[:, 0] / 4 * 127 + 128).clip(0, 255).astype(np.uint8)  # 8-bit PCM: unsigned, 128 is zero
    scipy.io.wavfile.write(tmp_path / "u.wav", 1000, u8)
    cases = [("f.wav", "column = 2", x[:, 2]), ("p.wav", f"column = 1\nscale = {400 / 32767!r}", pcm[:, 1] * (400 / 32767)),
             ("u.wav", "", u8.astype(float) - 128),
             ("m.mat", 'variable = "data"\ncolumn = 1', x[:, 1]), ("m.mat", 'variable = "rec.Y(2).Data"', x[:, 2]),
             ("rows.npy", "column = 2", x[:, 2]), ("h.csv", 'column = "b"', x[:, 1]), ("s.txt", "column = 1", x[:, 1]),
             ("p.csv", 'skip_rows = 3\ncolumn = "b"', x[:, 1])]
    for i, (path, keys, want) in enumerate(cases):
        (tmp_path / f"{i}.toml").write_text('[defaults]\nfs_hz = 1000\nrpm = 600\nbearing = "cwru_6205"\n'
                                            'units = "m/s2"\n'
                                            f'[[recording]]\npath = "{path}"\nlabel = "normal"\n{keys}\n')
        import_rig(tmp_path / f"{i}.toml", tmp_path / f"out{i}", window=3000, speed="exact")
        t = pq.read_table(tmp_path / f"out{i}" / "part-00000.parquet")
        got = np.asarray(t.column("acc")[0].as_py())
        assert got == pytest.approx(want.astype(np.float32), rel=1e-6), (path, keys)


def test_group_split_keeps_groups_apart_and_stratifies():
    rng = np.random.default_rng(1)
    groups = np.repeat(np.arange(60), 10)
    labels = np.repeat(rng.choice(["normal", "inner", "outer"], 60), 10)
    a, b = group_split(labels, groups, (0.75, 0.25), seed=3)
    assert set(groups[a]).isdisjoint(groups[b])
    assert len(a) + len(b) == 600
    for lab in ("normal", "inner", "outer"):
        n = np.sum(labels == lab)
        assert abs(np.sum(labels[b] == lab) - 0.25 * n) <= 10  # within one group of the target
    a2, _ = group_split(labels, groups, (0.75, 0.25), seed=3)
    np.testing.assert_array_equal(a, a2)


def test_label_mappings():
    assert location("inner+outer+misalignment") == "inner+outer"
    assert location("misalignment") == "normal"
    assert binary("ball") == "fault" and binary("normal") == "normal"
    m = get_mapping("inner=fault, outer=fault")
    assert [m(x) for x in ("inner", "outer", "normal", "ball")] == ["fault", "fault", "normal", "ball"]
    for bad, why in (("inner=", "both sides"), ("=fault", "both sides"), ("inner", "from=to pairs"),
                     ("inner=a,inner=b", "mapped to both 'a' and 'b'")):
        with pytest.raises(ValueError, match=why):
            get_mapping(bad)


def test_dataset_on_synthetic_corpus_with_dataloader_workers(tmp_path):
    from pathlib import Path

    from rotorfault.generator.config import load_toml
    from rotorfault.generator.corpus import generate
    from rotorfault.generator.sampling import plan_corpus

    tiny = Path(__file__).parent / "data" / "tiny_corpus.toml"
    out = tmp_path / "c"
    generate(plan_corpus(load_toml(tiny)), out, workers=2, progress=False)
    ds = CorpusDataset(out, channels=["b1_housing_y"], labels="location", transform=Standardize())
    assert ds.classes == ["inner", "normal", "outer"]
    x, _y = ds[0]
    assert x.shape == (1, 1024) and x.dtype == torch.float32
    assert abs(float(x.mean())) < 1e-5 and float(x.std()) == pytest.approx(1.0, rel=1e-2)
    loader = DataLoader(ds, batch_size=5, num_workers=2, shuffle=True,
                        generator=torch.Generator().manual_seed(0))
    seen = sum(len(b[0]) for b in loader)
    assert seen == len(ds) == 24
    mem = CorpusDataset(out, channels=["b1_housing_y"], in_memory=True)
    lazy = CorpusDataset(out, channels=["b1_housing_y"])
    for k in (0, 7, 23):
        np.testing.assert_array_equal(mem[k][0].numpy(), lazy[k][0].numpy())
    tr, te = group_split(ds.stored_labels, ds.groups(), (0.5, 0.5), seed=0)
    assert set(ds.groups()[tr]).isdisjoint(ds.groups()[te])
    sub = ds.subset(te)
    assert len(sub) == len(te)
    withmeta = CorpusDataset(out, with_meta=True, transform=OrderEnvelope(n_orders=256))
    x, _, meta = withmeta[0]
    assert x.shape == (2, 256) and meta["origin"] == "synthetic"
    # pieces: the overlapping windows of each run (hop 512 of 1024) joined back into the
    # run's signal, which contains every window at its offset
    pieces = mem.pieces()
    assert len(pieces) == len(set(mem.meta["run_id"])) and sum(len(ks) for ks, _ in pieces) == 24
    for ks, sig in pieces:
        assert sig.shape == (1, 512 * (len(ks) - 1) + 1024)
        for j, k in enumerate(ks):
            np.testing.assert_array_equal(sig[:, 512 * j:512 * j + 1024], mem.window(k))
    # re-cut at a phase: 768-sample windows, the first a quarter window (192 samples) in
    windows, labels, runs, length = mem.recut(lambda meta: 768, offset=0.25)
    expect = [sig[:, 192 + 768 * i:192 + 768 * (i + 1)] for _, sig in pieces
              for i in range((sig.shape[1] - 192) // 768)]
    assert length == 768 and len(windows) == len(expect) == len(labels) == len(runs)
    for (w, _), e in zip(windows, expect):
        np.testing.assert_array_equal(w, e)
    with pytest.raises(ValueError, match=r"offset must be a fraction of a window in \[0, 1\), got 1"):
        mem.recut(lambda meta: 768, offset=1)
    # no windows at all (a rig without healthy recordings, its healthy subset): nothing to cut
    windows, labels, runs, length = mem.subset([]).recut(lambda meta: 768)
    assert windows == [] and len(labels) == len(runs) == 0 and length is None
    # windows of one run that are not consecutive stay apart
    gap = mem.subset([k for k in range(24) if mem.meta["window_index"][k] != 1])
    assert all(len(ks) == 1 for ks, _ in gap.pieces())
    # one recording shorter than a window must not cost the others their re-cut: with keep_short a
    # signal down to `shortest` of a window is one window (all of it), one shorter keeps its
    # stored windows, and every other recording is re-cut as before
    first = mem.meta["run_id"][0]
    mixed = mem.subset([k for k in range(24) if mem.meta["run_id"][k] != first or mem.meta["window_index"][k] == 0])
    lone = [ks[0] for ks, sig in mixed.pieces() if sig.shape[1] == 1024]  # the first run: 1024 samples
    assert len(lone) == 1 and {sig.shape[1] for _, sig in mixed.pieces()} == {1024, 1536}
    assert mixed.recut(lambda meta: 1200) is None  # the strict cut refuses, as it always did
    windows, _, runs, length = mixed.recut(lambda meta: 1200, shortest=0.8, keep_short=True)
    assert mixed.short_pieces(lambda meta: 1200, 0.8) == [] and length == [1024, 1200]
    assert len(windows) == len(mixed.pieces()) and sum(w.shape[1] == 1200 for w, _ in windows) == len(windows) - 1
    np.testing.assert_array_equal(windows[list(runs).index(first)][0], mixed.window(lone[0]))  # taken whole
    windows, labels, runs, length = mixed.recut(lambda meta: 1600, shortest=0.8, keep_short=True)
    assert mixed.short_pieces(lambda meta: 1600, 0.8) == [first] and length == [1024, 1536]
    i = list(runs).index(first)  # kept as stored, once, with its own label
    assert list(runs).count(first) == 1 and labels[i] == mixed.stored_labels[lone[0]]
    np.testing.assert_array_equal(windows[i][0], mixed.window(lone[0]))
    assert mixed.recut(lambda meta: 1600, shortest=0.8) is None
    with pytest.raises(ValueError, match=r"shortest must be a fraction of a window in \(0, 1\], got 0"):
        mixed.recut(lambda meta: 768, shortest=0)


def test_order_envelope_puts_a_defect_line_at_its_order():
    # amplitude-modulated carrier: impacts at 3.585 x shaft on a 3 kHz resonance
    fs, shaft = 25600.0, 29.95
    t = np.arange(8192) / fs
    x = (1 + np.cos(2 * np.pi * 3.585 * shaft * t)) * np.sin(2 * np.pi * 3000 * t)
    tr = OrderEnvelope(max_order=12, n_orders=1200, band_hz=(1000, 10000))
    out = tr(x[None, :], {"fs_hz": fs, "shaft_hz": shaft})[0]
    assert tr.orders[np.argmax(out)] == pytest.approx(3.585, abs=0.1)
    assert not math.isnan(out.sum())


def test_fast_length_below_is_the_largest_11_smooth_length_and_keeps_a_line_at_its_order():
    """Against a count down from n with trial division: the largest length <= n with no prime
    factor above 11; within 2.2 % of n above 500 samples. A prime-length window (8191) cut to it
    keeps a defect line at its order; new models and those saved without the option are fed whole
    windows, a model saved with it cut ones."""
    from rotorfault.datasets.transforms import fast_length_below, make_transform

    def smooth(m):
        for p in (2, 3, 5, 7, 11):
            while m % p == 0:
                m //= p
        return m == 1

    rng = np.random.default_rng(3)
    for n in [1, 2, 13, 97, 501, 8191, 43199, 65537] + list(rng.integers(500, 120_000, 60)):
        m = fast_length_below(int(n), within=1.0)
        assert m <= n and smooth(m) and not any(smooth(k) for k in range(m + 1, n + 1))
        assert n <= 500 or m >= 0.978 * n
    assert fast_length_below(13) == 13 and fast_length_below(13, within=0.1) == 12  # 12 is 7.7 % below
    fs, shaft = 25600.0, 29.95
    t = np.arange(8191) / fs
    x = (1 + np.cos(2 * np.pi * 3.585 * shaft * t)) * np.sin(2 * np.pi * 3000 * t)
    tr = OrderEnvelope(max_order=12, n_orders=1200, band_hz=(1000, 10000), fast_length=True)
    assert tr.orders[np.argmax(tr(x[None, :], {"fs_hz": fs, "shaft_hz": shaft})[0])] == pytest.approx(3.585, abs=0.1)
    assert not make_transform("order_envelope").fast_length
    assert not make_transform("order_envelope", {"whiten": True, "smooth_hz": 500.0, "tapers": 3}).fast_length
    saved = {"whiten": True, "smooth_hz": 500.0, "tapers": 3, "fast_length": True}
    assert make_transform("order_envelope", saved).fast_length
    with pytest.raises(TypeError, match="fast_length must be true or false"):
        OrderEnvelope(fast_length="yes")


def test_sine_multitaper_scatters_noise_bins_k_times_less_and_keeps_a_line_at_its_order():
    """White noise: a Hann periodogram's bins scatter as chi-square with 2 degrees of freedom (power
    CV 1), the mean of K orthogonal tapers as chi-square with 2K (CV 1 / sqrt K); a defect line stays
    at its order."""
    from rotorfault.datasets.transforms import sine_tapers

    w = sine_tapers(4096, 3)
    assert np.allclose(w @ w.T, np.eye(3), atol=1e-12)  # unit energy, orthogonal
    rng = np.random.default_rng(4)
    x = rng.standard_normal((200, 4096))
    hann = np.abs(np.fft.rfft(x * np.hanning(4096), axis=-1))[:, 20:-20] ** 2
    multi = np.mean(np.abs(np.fft.rfft(x[:, None, :] * w, axis=-1)) ** 2, axis=1)[:, 20:-20]
    def cv(power):  # each window's bin-to-bin coefficient of variation, averaged
        return float(np.mean(power.std(axis=1) / power.mean(axis=1)))

    assert cv(hann) == pytest.approx(1.0, rel=0.05)
    assert cv(multi) == pytest.approx(1 / math.sqrt(3), rel=0.05)
    fs, shaft = 25600.0, 29.95
    t = np.arange(8192) / fs
    line = (1 + np.cos(2 * np.pi * 3.585 * shaft * t)) * np.sin(2 * np.pi * 3000 * t)
    tr = OrderEnvelope(max_order=12, n_orders=1200, band_hz=(1000, 10000), tapers=3)
    assert tr.orders[np.argmax(tr(line[None, :], {"fs_hz": fs, "shaft_hz": shaft})[0])] == pytest.approx(3.585, abs=0.1)
    with pytest.raises(ValueError, match="tapers must be a whole number in 1-8"):
        OrderEnvelope(tapers=0)


def test_input_transforms_refuse_bad_parameters_naming_them():
    """train --transform hands a user's values to these constructors: each bad one is refused by name
    (a list band of one frequency had been an IndexError mid-training, n_orders 0 a ZeroDivisionError,
    whiten "yes" silently on)."""
    from rotorfault.datasets.transforms import MagnitudeSpectrum, Standardize, make_transform

    for kwargs, why in (({"max_order": -1}, "max_order must be a number of shaft orders > 0"),
                        ({"n_orders": 0}, "n_orders must be a whole number >= 2"),
                        ({"band_hz": [1000]}, "band_hz must be two frequencies"),
                        ({"band_hz": (8000, 1000)}, r"0 <= low < high, got \(8000, 1000\)"),
                        ({"smooth_hz": "abc"}, "smooth_hz must be a number of Hz >= 0"),
                        ({"whiten": "yes"}, "whiten must be true or false")):
        with pytest.raises((ValueError, TypeError), match=why):
            OrderEnvelope(**kwargs)
    with pytest.raises(ValueError, match="smooth_hz must be a number of Hz >= 0, got -5"):
        Standardize(whiten=True, smooth_hz=-5)
    with pytest.raises(TypeError, match="whiten must be true or false, got 0"):
        Standardize(whiten=0)
    with pytest.raises(TypeError, match="log must be true or false"):
        MagnitudeSpectrum(log=1)
    # what models saved before these checks hold (a JSON list for the band) still builds
    saved = make_transform("order_envelope", {"whiten": True, "smooth_hz": 500.0, "tapers": 3, "band_hz": [500, 10000]})
    assert list(saved.band_hz) == [500, 10000]


def test_prewhitening_recovers_impacts_behind_a_resonance():
    # impacts every 1/107 s through a 3 kHz resonance, under a strong 50 Hz tone and noise:
    # after full pre-whitening the magnitude spectrum is flat, the RMS kept and the tone no
    # longer dominates; after the smoothed whitening of the order-envelope input (transfer
    # path flattened, line structure kept) the impact rate is still the top envelope line
    fs = 25600.0
    n = 8192
    imp = np.zeros(n)
    times = np.arange(0.004, n / fs, 1 / 107.0)
    imp[(times * fs).astype(int)] = 1.0
    b, a = scipy.signal.iirpeak(3000.0, 5.0, fs)
    rng = np.random.default_rng(0)
    tone = 5.0 * np.sin(2 * np.pi * 50 * np.arange(n) / fs)
    x = scipy.signal.lfilter(b, a, imp) + tone + 1e-3 * rng.standard_normal(n)
    w = prewhiten(x)
    mag = np.abs(np.fft.rfft(w))[1:-1]
    assert mag.std() / mag.mean() < 1e-6  # flat magnitude: exactly what whitening promises
    assert w.std() == pytest.approx(x.std(), rel=1e-9)
    assert abs(np.dot(w, tone)) / (np.linalg.norm(w) * np.linalg.norm(tone)) < 0.1  # was ~1 before
    # and through the whitened order envelope the impact rate is still the top line
    shaft = 107.0 / 3.585
    tr = OrderEnvelope(max_order=12, n_orders=1200, whiten=True, smooth_hz=500.0)
    out = tr(x[None, :], {"fs_hz": fs, "shaft_hz": shaft})[0]
    assert tr.orders[np.argmax(out)] == pytest.approx(3.585, abs=0.1)


def test_spectral_cnn_sees_where_a_line_is_time_cnn_does_not_care():
    import torch
    from rotorfault.models.cnn import WDCNN

    torch.manual_seed(0)
    x = torch.zeros(1, 1, 512)
    x[0, 0, 100] = 1.0
    moved = torch.roll(x, 200, dims=-1)
    spec = WDCNN(1, 3, "order_envelope").eval()
    assert not torch.allclose(spec(x), spec(moved), atol=1e-4)  # BPFO and BPFI orders differ
    timem = WDCNN(1, 3, "time").eval()
    xt = torch.zeros(1, 1, 4096)
    xt[0, 0, 1024] = 1.0
    # a circular shift by a multiple of the total stride moves features without changing their mean
    assert torch.allclose(timem(xt), timem(torch.roll(xt, 512, dims=-1)), atol=1e-5)


def test_a_path_that_is_no_corpus_is_told_apart(tmp_path):
    """What a path is, named, instead of 'not a complete corpus (finish it with --resume)' for all:
    a missing folder, a file (a shard of a corpus, or a manifest TOML), a foreign folder, and the
    unfinished corpus that --resume does finish."""
    from rotorfault.generator.storage import PLAN_FILE, read_manifest

    (tmp_path / "c").mkdir()
    (tmp_path / "c" / "_manifest.json").write_text("{}")
    (tmp_path / "c" / "part-00000.parquet").write_bytes(b"")
    (tmp_path / "rig.toml").write_text("")
    (tmp_path / "raw").mkdir()
    (tmp_path / "unfinished").mkdir()
    (tmp_path / "unfinished" / PLAN_FILE).write_text("{}")
    for path, said in [("nope", "no such folder"),
                       ("c/part-00000.parquet", r"a file, not a corpus folder \(the corpus is the folder that holds it"),
                       ("rig.toml", "a file, not a corpus folder$"),
                       ("raw", "not a rotorfault corpus"), ("unfinished", "an unfinished corpus.*--resume")]:
        with pytest.raises(ValueError, match=said):
            read_manifest(tmp_path / path)


def test_a_drifting_shaft_is_imported_window_by_window_and_recut_in_revolutions(tmp_path):
    """A machine whose shaft ramps from 0.98 to 1.02 x 15 Hz over 10 s, beside the same machine at a steady
    15 Hz: the drifting recording's windows carry the ramp's speed at their middles (the independent
    truth: the rate that built the signal), the steady one's all one speed; re-cut in revolutions, every
    window spans 16 revolutions of the true shaft and says so in its meta."""
    from rotorfault.datasets.corpus import CorpusDataset

    fs, seconds, mean, change = 25600, 10.0, 15.0, 0.04
    t = np.arange(int(seconds * fs)) / fs
    rng = np.random.default_rng(4)

    def turned(c):  # revolutions of a shaft ramping by the fraction c of its mean over the recording
        return mean * (t + c * (t * t / (2 * seconds) - t / 2))

    for name, c in (("drift", change), ("steady", 0.0)):
        x = sum(rng.uniform(0.05, 0.2) * np.sin(2 * np.pi * k * turned(c) + rng.uniform(0, 6)) for k in range(1, 9))
        np.save(tmp_path / f"{name}.npy", (x + rng.normal(0, 1, len(t))).astype(np.float32))
    (tmp_path / "rig.toml").write_text('[defaults]\nfs_hz = 25600\nrpm = 930\nbearing = "cwru_6205"\nunits = "m/s2"\n'
                                       + "".join(f'[[recording]]\npath = "{n}.npy"\nlabel = "normal"\n'
                                                 for n in ("drift", "steady")))
    man = import_rig(tmp_path / "rig.toml", tmp_path / "real")
    assert list(man["speed"]["tracked"]) == ["drift.npy"]
    assert abs(man["speed"]["tracked"]["drift.npy"] - change) <= 0.01
    ds = CorpusDataset(tmp_path / "real", in_memory=True)
    runs, shaft = np.asarray(ds.meta["run_id"]), np.asarray(ds.meta["shaft_hz"], dtype=float)
    mids = (np.asarray(ds.meta["window_index"])[runs == "drift.npy"] * 4096 + 2048) / fs
    true_rate = mean * (1 + change * (mids / seconds - 0.5))
    assert np.max(np.abs(shaft[runs == "drift.npy"] / true_rate - 1)) < 0.005
    assert len(set(shaft[runs == "steady.npy"])) == 1 and abs(shaft[runs == "steady.npy"][0] / mean - 1) < 0.003
    assert set(np.asarray(ds.meta["speed_change"])[runs == "steady.npy"]) == {0.0}
    bpfo = np.asarray(ds.meta["bpfo_hz"], dtype=float)
    assert bpfo / shaft == pytest.approx(np.full(len(shaft), bpfo[0] / shaft[0]))  # the fault lines follow
    windows, _, cut_runs, _ = ds.recut(lambda m: round(16 * fs / float(m["shaft_hz"])), revolutions=16)
    drift = [(w, meta) for (w, meta), run in zip(windows, cut_runs) if run == "drift.npy"]
    assert len(drift) == 9  # 150 revolutions
    s0 = 0  # the windows tile the recording from its first sample, one after another
    for w, meta in drift:
        n = w.shape[1]
        # 16 revolutions of the true shaft (to 0.75 %, the ramp's estimate; cut at the mean speed the first
        # and last windows would be 0.3 revolutions off)
        assert turned(change)[s0 + n] - turned(change)[s0] == pytest.approx(16, abs=0.12)
        assert meta["shaft_hz"] * n / fs == pytest.approx(16, abs=0.01)  # and the meta says its own speed
        s0 += n
    # cut in samples (a model trained on windows of so many samples), each window says its own mean speed
    windows, _, cut_runs, length = ds.recut(lambda m: 20000)
    drift = [meta for (w, meta), run in zip(windows, cut_runs) if run == "drift.npy"]
    assert length == 20000 and len(drift) == 12
    truth = [(turned(change)[(i + 1) * 20000] - turned(change)[i * 20000]) * fs / 20000 for i in range(12)]
    assert [m["shaft_hz"] for m in drift] == pytest.approx(truth, rel=0.004)


def test_a_sensors_sensitivity_scales_a_file_of_volts_to_its_units(tmp_path):
    """A 100 mV/g accelerometer recorded in volts: with ``scale = 10`` and ``units = "g"`` the corpus
    holds the acceleration in m/s^2 (9.80665 m/s^2 per g), as a file already in g would give."""
    from rotorfault.generator.config import ConfigError

    rng = np.random.default_rng(6)
    accel_g = rng.standard_normal(4096)
    np.save(tmp_path / "volts.npy", 0.1 * accel_g)  # 100 mV per g
    head = '[defaults]\nfs_hz = 12000\nrpm = 1800\nbearing = "cwru_6205"\nunits = "g"\n'
    (tmp_path / "rig.toml").write_text(head + '[[recording]]\npath = "volts.npy"\nlabel = "normal"\nscale = 10\n')
    import_rig(tmp_path / "rig.toml", tmp_path / "out", window=4096, speed="exact")
    got = np.asarray(pq.read_table(tmp_path / "out" / "part-00000.parquet").column("acc")[0].as_py())
    assert got == pytest.approx((accel_g * 9.80665).astype(np.float32), rel=1e-6)
    for bad in ("0", "-2", '"10"'):
        (tmp_path / "bad.toml").write_text(head + f'[[recording]]\npath = "volts.npy"\nlabel = "normal"\nscale = {bad}\n')
        with pytest.raises(ConfigError, match="scale must be a number > 0"):
            read_rig_manifest(tmp_path / "bad.toml")


def test_info_says_an_unknown_load_is_not_known(tmp_path):
    """An imported rig whose manifest gives no load_n: the corpus summary says so, not 'all at nan'."""
    from rotorfault.generator.inspect import corpus_info

    np.save(tmp_path / "r.npy", np.random.default_rng(3).standard_normal(8192))
    (tmp_path / "rig.toml").write_text('[defaults]\nfs_hz = 12000\nrpm = 1800\nbearing = "cwru_6205"\nunits = "g"\n'
                                       '[[recording]]\npath = "r.npy"\nlabel = "normal"\n')
    import_rig(tmp_path / "rig.toml", tmp_path / "out", speed="exact")
    text = corpus_info(tmp_path / "out")
    assert "windows per load_n: not known" in text and "nan" not in text.split("parameter ranges")[0]
