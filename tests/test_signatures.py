"""The per-recording envelope-analysis audit, on recordings whose content is known by
construction: impact trains at a 6205's kinematic fault frequencies through a resonance."""

import json

import numpy as np
import pytest
from rotorfault.datasets.corpus import CorpusDataset
from rotorfault.datasets.importers import import_rig
from rotorfault.main import main as cli
from rotorfault.models.signatures import audit, recording_spectra

FS, RPM, SECONDS = 12000.0, 1797.0, 6.0
SHAFT = RPM / 60
# SKF 6205 orders (Harris): BPFO 3.585, BPFI 5.415, BSF 2.357; a ball spot strikes both
# races, i.e. at 2 x BSF, and passes the load zone once per cage turn (FTF 0.398)
ORDERS = {"outer": 3.585, "inner": 5.415, "ball": 2 * 2.357}


def _impacts(rate_hz, rng, amp=1.0, mod_hz=0.0):
    """Decaying 3 kHz bursts at ``rate_hz`` (1 % jitter, slip), optionally amplitude-
    modulated at ``mod_hz``, in unit-variance noise."""
    n = int(SECONDS * FS)
    t = np.arange(n) / FS
    x = rng.standard_normal(n)
    burst_t = np.arange(int(0.004 * FS)) / FS
    burst = np.exp(-burst_t / 0.0008) * np.sin(2 * np.pi * 3000 * burst_t)
    times = np.cumsum(rng.normal(1.0, 0.01, int(SECONDS * rate_hz) + 2)) / rate_hz
    for t0 in times[times < SECONDS - 0.005]:
        i = int(t0 * FS)
        gain = 1.0 + (0.8 * np.cos(2 * np.pi * mod_hz * t0) if mod_hz else 0.0)
        x[i:i + len(burst)] += amp * gain * burst
    return x + 0.5 * np.sin(2 * np.pi * SHAFT * t)  # a shaft line, whatever the condition


@pytest.fixture(scope="module")
def rig(tmp_path_factory):
    d = tmp_path_factory.mktemp("sig")
    rng = np.random.default_rng(7)
    recs = {"outer": _impacts(ORDERS["outer"] * SHAFT, rng, amp=6.0),
            "inner": _impacts(ORDERS["inner"] * SHAFT, rng, amp=6.0, mod_hz=SHAFT),
            "ball": _impacts(ORDERS["ball"] * SHAFT, rng, amp=6.0, mod_hz=0.398 * SHAFT),
            "normal": _impacts(1.0, rng, amp=0.0),
            "weak_outer": _impacts(ORDERS["outer"] * SHAFT, rng, amp=0.15)}
    body = [f'[defaults]\nroot = "{d}"\nformat = "npy"\nfs_hz = {FS}\nunits = "m/s2"\nbearing = "cwru_6205"\n']
    for name, x in recs.items():
        np.save(d / f"{name}.npy", x)
        label = "outer" if name == "weak_outer" else name
        body.append(f'[[recording]]\npath = "{name}.npy"\nlabel = "{label}"\nrpm = {RPM}\n')
    (d / "m.toml").write_text("\n".join(body))
    import_rig(d / "m.toml", d / "corpus", window=4096)
    import_rig(d / "m.toml", d / "overlap", window=4096, hop=1024)
    return d


def test_each_fault_is_read_from_its_line_series_and_a_buried_one_is_not(rig):
    r = audit(rig / "corpus")
    verdict = {p["recording"]: p["verdict"] for p in r["per_recording"]}
    assert verdict == {"outer.npy": "outer", "inner.npy": "inner", "ball.npy": "ball", "normal.npy": "normal",
                       "weak_outer.npy": "normal"}
    scores = {p["recording"]: p["scores"] for p in r["per_recording"]}
    assert scores["outer.npy"]["outer"] > 10 and max(scores["normal.npy"].values()) < 2
    # 5 recordings, 4 classes; only the buried outer fault is missed: outer recall 1/2
    assert r["recording_balanced_accuracy"] == pytest.approx((1 + 1 + 1 + 0.5) / 4)


def test_windows_are_joined_back_into_one_second_segments_whatever_the_hop(rig):
    for corpus in ("corpus", "overlap"):
        ds = CorpusDataset(rig / corpus, in_memory=True)
        spectra = recording_spectra(ds)
        f, a, _meta, windows = spectra["outer.npy"]
        assert f[1] - f[0] == pytest.approx(1.0)  # 1 s segments, not 4096-sample windows (2.9 Hz)
        assert windows == int(np.sum(np.asarray(ds.meta["run_id"]) == "outer.npy"))
        band = (f > 50) & (f < 150)
        assert f[band][np.argmax(a[band])] == pytest.approx(ORDERS["outer"] * SHAFT, abs=1.5)


def test_binary_mapping_and_cli_report(rig, tmp_path, capsys):
    out = tmp_path / "sig.json"
    assert cli(["signatures", str(rig / "corpus"), "--labels", "binary", "--out", str(out)]) == 0
    report = json.loads(out.read_text())
    assert {p["verdict"] for p in report["per_recording"]} == {"fault", "normal"}
    assert "weak_outer.npy | fault | normal (differs)" in capsys.readouterr().out
    for bad in ("0.5", "nan"):
        assert cli(["signatures", str(rig / "corpus"), "--threshold", bad]) == 2
        assert "threshold must be > 1" in capsys.readouterr().err
    with pytest.raises(ValueError, match="threshold must be > 1 .*got '3'"):  # the Python API: not a TypeError
        audit(rig / "corpus", threshold="3")
    assert cli(["signatures", str(rig / "corpus"), "--out", str(tmp_path / "no" / "r.json")]) == 2
    assert not (tmp_path / "no").exists()


def test_fault_orders_next_to_shaft_harmonics_are_read_not_skipped(tmp_path):
    """An insert bearing whose BPFO (3.08) and BPFI (4.92) lie within slip of 3x and 5x, on a
    machine that also rubs once per revolution (envelope lines at every shaft harmonic): the
    outer-race recording reads outer, the rubbing healthy one reads normal."""
    from rotorfault.generator.config import bearing_from, resolve_rig
    from rotorfault.generator.rig import characteristic_columns

    rpm = 2100.0
    geom = bearing_from(resolve_rig("xjtu_uer204")["bearing"])
    bpfo = characteristic_columns(geom, rpm)["bpfo_hz"]
    assert abs(bpfo / (rpm / 60) - 3) < 0.1  # the case this test is about
    rng = np.random.default_rng(3)
    rub = _impacts(rpm / 60, rng, amp=3.0)
    recs = {"outer": rub + _impacts(bpfo, rng, amp=4.0),
            "normal": _impacts(rpm / 60, rng, amp=3.0)}
    body = [(f'[defaults]\nroot = "{tmp_path}"\nformat = "npy"\nfs_hz = {FS}\nunits = "m/s2"\n'
             f'bearing = "xjtu_uer204"\nrpm = {rpm}\nspeed_exact = true\n')]
    for name, x in recs.items():
        np.save(tmp_path / f"{name}.npy", x)
        body.append(f'[[recording]]\npath = "{name}.npy"\nlabel = "{name}"\n')
    (tmp_path / "m.toml").write_text("\n".join(body))
    import_rig(tmp_path / "m.toml", tmp_path / "corpus", window=4096)
    verdict = {p["recording"]: p["verdict"] for p in audit(tmp_path / "corpus")["per_recording"]}
    assert verdict == {"outer.npy": "outer", "normal.npy": "normal"}


def test_the_reading_per_window_sees_strong_faults_in_every_window_and_not_a_buried_one(rig, tmp_path, capsys):
    """Per window (16 revolutions, 0.53 s at 1797 rpm; re-cut from the joined signal), the strong
    line series are read in nearly every window, the healthy and the buried outer fault in nearly none.
    (Per window, 3 x BPFO lies within slip of 2 x BPFI, so a few inner windows read outer, and a
    window's noise puts some line past 3 x its neighbourhood more often than a 6 s average's.)"""
    from rotorfault.models.signatures import window_audit, window_balanced

    r = window_audit(rig / "corpus", revolutions=16)
    per = {p["recording"]: p for p in r["per_recording"]}
    n = int(SECONDS * FS) // 4096 * 4096 // round(16 * FS / SHAFT)  # whole 16-revolution windows in the imported span
    assert r["revolutions"] == 16 and all(p["windows"] == n for p in per.values())
    for name in ("outer", "inner", "ball"):
        assert per[f"{name}.npy"]["predicted"].get(name, 0) >= 0.8 * n
    for name in ("normal", "weak_outer"):
        assert per[f"{name}.npy"]["predicted"].get("normal", 0) >= 0.8 * n
    assert 0.65 < r["window_balanced_accuracy"] < 0.9  # outer recall little above 1/2 (the buried one)
    assert window_balanced(r["per_recording"], {"ball.npy"}) == per["ball.npy"]["predicted"]["ball"] / n
    # stored windows (4096 samples, 2.3 revolutions: lines 0.43 orders wide) when not re-cut
    assert window_audit(rig / "corpus")["windows"] == len(CorpusDataset(rig / "corpus"))
    assert cli(["signatures", str(rig / "corpus"), "--per-window", "--window-revolutions", "16"]) == 0
    assert f"| outer.npy | outer | {n} | outer {n} | 100% |" in capsys.readouterr().out
    assert cli(["signatures", str(rig / "corpus"), "--window-revolutions", "16"]) == 2
    assert "--window-revolutions needs --per-window" in capsys.readouterr().err
    # windows longer than every recording: the stored ones are read, and the headline says so
    assert r["kept_stored_windows"] == []
    long = window_audit(rig / "corpus", revolutions=1e6)
    assert long["windows"] == len(CorpusDataset(rig / "corpus")) and len(long["kept_stored_windows"]) == len(per)
    assert cli(["signatures", str(rig / "corpus"), "--per-window", "--window-revolutions", "1e6"]) == 0
    assert "every recording is shorter than one: their stored windows" in capsys.readouterr().out
