"""The simulate command: storage contract, overrides, and refusal of bad input."""

import json
import subprocess
import sys

import numpy as np
import pyarrow.parquet as pq
import pytest

CONTRACT = ["fs_hz", "rpm", "shaft_hz", "ftf_hz", "bpfo_hz", "bpfi_hz", "bsf_hz", "label", "seed"]


def _run(*args):
    return subprocess.run([sys.executable, "-m", "rotorfault", *args], capture_output=True, text=True, check=False)


def test_simulate_writes_one_row_with_the_contract(tmp_path):
    out = tmp_path / "rec.parquet"
    r = _run("simulate", "configs/examples/inner_outer.toml", "--out", str(out), "--duration", "0.2",
             "--seed", "3", "--set", "operating.rpm=1500")
    assert r.returncode == 0, r.stderr
    t = pq.read_table(out)
    assert t.num_rows == 1
    for ch in ("b1_housing_x", "b1_housing_y", "b2_housing_x", "b2_housing_y"):
        assert str(t.schema.field(ch).type) == "list<element: float>"
        assert len(t.column(ch)[0]) == int(0.2 * 25600)
    for c in CONTRACT:
        assert c in t.column_names
    row = t.to_pylist()[0]
    assert row["label"] == "inner+outer" and row["seed"] == 3 and row["rpm"] == 1500
    assert row["bpfo_hz"] == pytest.approx(3.5848 * 25.0, rel=1e-4)  # 6205 BPFO order x 25 Hz
    assert row["inner_defect_length_m"] == pytest.approx(1e-3)
    config = json.loads(t.schema.metadata[b"rotorfault.config"])
    assert config["operating"]["rpm"] == 1500
    assert config["rig"]["bearing"]["n_balls"] == 9  # preset resolved inline


def test_any_output_rate_works(tmp_path):
    out = tmp_path / "r12k.parquet"
    r = _run("simulate", "configs/examples/outer.toml", "--out", str(out), "--duration", "0.1",
             "--set", "measurement.fs_hz=12000")
    assert r.returncode == 0, r.stderr
    t = pq.read_table(out)
    assert t.column("fs_hz")[0].as_py() == 12000
    assert len(t.column("b1_housing_y")[0]) == 1200
    assert np.isfinite(np.asarray(t.column("b1_housing_y")[0].as_py())).all()


@pytest.mark.parametrize("override, message", [
    ("operating.rpmm=100", "unknown key operating.rpmm"),
    ("operating.rpm='fast'", "operating.rpm must be a number"),
    ("operating.radial_load_n=20000", "operating.radial_load_n"),
    ("defects.0.kind='cage'", "defects[0].kind"),
    ("rig.bearing.inner_conformity=0.45", "rig.bearing.inner_conformity"),
    ("rig.shaft.bearing_nodes=[1, 40]", "bearing_nodes"),
    ("rig='no_such_rig'", "neither a preset"),
])
def test_bad_config_is_refused_naming_the_key_and_writes_nothing(tmp_path, override, message):
    out = tmp_path / "bad.parquet"
    r = _run("simulate", "configs/examples/outer.toml", "--out", str(out), "--set", override)
    assert r.returncode == 2
    assert message in r.stderr
    assert list(tmp_path.iterdir()) == []


def test_bad_output_path_is_refused(tmp_path):
    r = _run("simulate", "configs/examples/outer.toml", "--out", str(tmp_path / "x.csv"))
    assert r.returncode == 2 and ".parquet" in r.stderr
    r = _run("simulate", "configs/examples/missing.toml", "--out", str(tmp_path / "x.parquet"))
    assert r.returncode == 2 and "not found" in r.stderr


@pytest.mark.parametrize("flag, value, expected", [
    *(("--snapshot-fraction", v, "expected a number in [0, 1]") for v in ("1.5", "-0.1", "nan", "half")),
    *(("--speed-jitter", v, "expected a fraction in [0, 0.5)") for v in ("0.5", "-0.01", "nan", "fast"))])
def test_a_training_fraction_out_of_its_range_is_refused_before_any_work(tmp_path, flag, value, expected):
    r = _run("train", str(tmp_path / "no_corpus"), "--out", str(tmp_path / "run"), flag, value)
    assert r.returncode == 2
    assert flag in r.stderr and expected in r.stderr
    assert list(tmp_path.iterdir()) == []


def test_train_passes_its_speed_jitter_on_and_leaves_the_default_to_train(monkeypatch):
    """--speed-jitter reaches train as speed_jitter; without it train's own default (SPEED_JITTER) holds."""
    import rotorfault.api
    from rotorfault.main import main

    calls = []
    monkeypatch.setattr(rotorfault.api, "train", lambda corpus, out, **kw: calls.append(kw) or {})
    assert main(["train", "c", "--out", "r", "--speed-jitter", "0.1"]) == 0
    assert main(["train", "c", "--out", "r"]) == 0
    assert calls[0]["speed_jitter"] == 0.1 and "speed_jitter" not in calls[1]


@pytest.mark.parametrize("option", ["--fault-threshold", "--recording-alarm-rate"])
@pytest.mark.parametrize("value", ["1", "0", "nan", "high"])
def test_a_fault_threshold_that_is_no_probability_is_refused_before_any_work(tmp_path, value, option):
    r = _run("evaluate", str(tmp_path / "no_run"), str(tmp_path / "no_data"), option, value)
    assert r.returncode == 2
    assert option in r.stderr and "expected a probability in (0, 1)" in r.stderr
    assert list(tmp_path.iterdir()) == []


def test_a_recording_alarm_rate_reaches_evaluate(monkeypatch):
    """--recording-alarm-rate reaches evaluate as recording_alarm_rate; without it the default, 0.05;
    --window-alarm-only turns it off; --no-recording-gate turns the recording gate off (on by default)."""
    import rotorfault.api
    import rotorfault.main
    from rotorfault.main import main

    calls = []
    monkeypatch.setattr(rotorfault.api, "evaluate", lambda run, data, out, **kw: calls.append(kw) or {})
    monkeypatch.setattr(rotorfault.main, "_report_text", lambda r: "")
    assert main(["evaluate", "r", "d", "--recording-alarm-rate", "0.05"]) == 0
    assert main(["evaluate", "r", "d", "--recording-alarm-rate", "0.1"]) == 0
    assert main(["evaluate", "r", "d"]) == 0
    assert main(["evaluate", "r", "d", "--window-alarm-only"]) == 0
    assert main(["evaluate", "r", "d", "--no-recording-gate"]) == 0
    assert [c["recording_alarm_rate"] for c in calls] == [0.05, 0.1, 0.05, None, 0.05]
    assert [c["recording_gate"] for c in calls] == [True, True, True, True, False]


def test_evaluate_text_names_the_per_recording_thresholds():
    """The report text gives the per-recording window rates and thresholds, and says none is needed where the
    model calls under every rate of featureless windows faulty (each threshold 0)."""
    from rotorfault.main import _report_text

    def report(thresholds):
        rows = {f"r{i}": {"windows": 12, "window_rate": 0.0043 + i * 1e-4, "threshold": t}
                for i, t in enumerate(thresholds)}
        return {"data": "d", "origin": "synthetic", "windows": 24, "channel": "c", "input": "order_envelope",
                "balanced_accuracy": 1.0, "macro_f1": 1.0, "per_recording": {"accuracy": 1.0, "recordings": 2},
                "per_class_recall": {}, "windows_per_class": {}, "classes": ["inner", "normal", "outer"],
                "false_alarm_rate": 0.02, "fault_threshold": max(thresholds) / 2, "recording_alarm_rate": 0.05,
                "recording_thresholds": rows, "warnings": [], "unpredictable_labels": {}}

    text = _report_text(report([0.61, 0.655]))
    assert "per recording (at most 0.05 of featureless recordings over 5 % faulty): window rates 0.0043-0.0044, " \
           "thresholds 0.610-0.655" in text
    assert "window rates 0.0043-0.0044, none needed at any of them" in _report_text(report([0.0, 0.0]))
    r = report([0.61, 0.655])
    r["recording_gate"] = True
    r["recording_thresholds"]["r1"].update(gate=0.2, mean_statistic=0.1, gated=True, stands_out=False)
    r["recording_thresholds"]["r0"].update(gate=0.2, mean_statistic=0.5, gated=False, stands_out=True)
    assert ("recording gate: 1 of 2 recordings stand no higher as a whole than featureless ones, all their windows "
            "called normal (r1); 1 stand far out, their windows called at the window-level threshold") in _report_text(r)
    r["healthy_recordings"] = {"recordings": 6, "share_limit": 0.05, "over_limit": ["n_3.npy"], "worst_share": 1 / 12,
                               "mean_share": 1 / 72}
    assert ("healthy recordings: 6, 1 with over 5% of their windows called faulty (worst 8.3%, mean 1.4%): "
            "n_3.npy") in _report_text(r)


def test_evaluate_lists_real_recordings_with_their_votes():
    """A real corpus's report text names each recording's vote (a miss marked), the share of its windows
    behind the vote and its mean probability; past ``most`` recordings only the misses."""
    from rotorfault.main import _recording_lines

    def vote(name, label, called, n, p):
        return {"recording": name, "label": label, "vote": called, "predicted": {called: n, "normal": 10 - n},
                "mean_probability": {called: p}}

    per = {"votes": [vote("a.mat", "inner", "inner", 9, 0.91), vote("b.mat", "outer", "normal", 7, 0.55)],
           "unscored": [vote("c.mat", "misalignment", "outer", 6, 0.5)]}
    lines = _recording_lines(per)
    assert len(lines) == 4 and "per recording" in lines[0]
    assert lines[1].startswith("      a.mat") and "inner -> inner" in lines[1] and "9/10" in lines[1]
    assert lines[2].startswith("    x b.mat") and "outer -> normal" in lines[2] and "p 0.55" in lines[2]
    assert "misalignment -> outer" in lines[3]  # a label the model lacks is listed too
    few = _recording_lines(per, most=2)
    assert few[0] == "  the 2 of 3 recordings whose vote is not their label:" and len(few) == 3
