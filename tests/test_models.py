"""Diagnosers: learning works, checkpoints reload, evaluation is deterministic, metrics are right."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from rotorfault.datasets.corpus import CorpusDataset
from rotorfault.datasets.importers import import_rig
from rotorfault.generator.config import load_toml
from rotorfault.generator.corpus import generate
from rotorfault.generator.sampling import apply_cli_overrides, plan_corpus
from rotorfault.models.evaluate import evaluate
from rotorfault.models.features import bench_features, fuzzy_entropy
from rotorfault.models.metrics import confusion_matrix, summary
from rotorfault.models.train import prepare_inputs, train

SMALL = Path(__file__).parent / "data" / "small_3class.toml"


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    d = tmp_path_factory.mktemp("models")
    cfg = load_toml(SMALL)
    generate(plan_corpus(cfg), d / "train", workers=2, progress=False)
    generate(plan_corpus(apply_cli_overrides(cfg, seed=99, windows=60)), d / "test", workers=2, progress=False)
    # one model: the tests on it are of evaluation, checkpoints and reports (ensembles: their own test)
    train(d / "train", d / "run", input_kind="time", labels="full", epochs=10, seed=0, members=1, log=None)
    return d


def test_tiny_train_evaluate_beats_chance_clearly(trained):
    r = evaluate(trained / "run", trained / "test", trained / "report.json")
    assert r["classes"] == ["inner", "normal", "outer"]
    assert r["balanced_accuracy"] > 0.6  # chance is 1/3
    votes = r["per_recording"]["votes"]  # per recording: what its windows were called, and the vote
    assert sum(sum(v["predicted"].values()) for v in votes) == r["windows_scored"]
    assert all(v["predicted"][v["vote"]] == max(v["predicted"].values()) for v in votes)
    # how sure the model is per recording: its windows' mean class probabilities, one per class, summing to 1
    assert all(set(v["mean_probability"]) == set(r["classes"]) for v in votes)
    assert all(abs(sum(v["mean_probability"].values()) - 1) < 1e-3 for v in votes)
    assert r["per_recording"]["unscored"] == []  # every label of the data is one of the model's classes
    assert (trained / "report.json").is_file() and (trained / "report.png").is_file()
    assert (trained / "run" / "curves.png").is_file() and (trained / "run" / "train.log").is_file()


def test_recordings_of_a_label_the_model_lacks_get_their_vote_unscored(trained, tmp_path):
    import pyarrow as pa
    import pyarrow.parquet as pq

    data = tmp_path / "test"
    data.mkdir()
    for p in (trained / "test").iterdir():
        (data / p.name).write_bytes(p.read_bytes())
    shard = min(data.glob("part-*.parquet"))
    t = pq.read_table(shard)
    first = t.column("run_id")[0].as_py()
    labels = ["ball" if r == first else lab for r, lab in zip(t.column("run_id").to_pylist(),
                                                               t.column("label").to_pylist())]
    t = t.set_column(t.schema.get_field_index("label"), "label", pa.array(labels)).replace_schema_metadata(
        t.schema.metadata)
    pq.write_table(t, shard)
    r = evaluate(trained / "run", data, verify=False)
    (un,) = r["per_recording"]["unscored"]
    assert un["recording"] == first and un["label"] == "ball" and un["vote"] in r["classes"]
    assert sum(un["predicted"].values()) == r["unpredictable_labels"]["ball"]["windows"]
    assert first not in {v["recording"] for v in r["per_recording"]["votes"]}


def test_an_alarm_threshold_calls_a_fault_only_at_its_probability(trained):
    from rotorfault.models.evaluate import alarm_calls

    classes = ["inner", "normal", "outer"]
    p = np.array([[0.50, 0.40, 0.10],   # inner most probable at 0.5
                  [0.30, 0.45, 0.25],   # normal most probable
                  [0.05, 0.05, 0.90]])
    assert alarm_calls(p, classes).tolist() == [0, 1, 2]            # the most probable class
    assert alarm_calls(p, classes, 0.6).tolist() == [1, 1, 2]       # inner at 0.5 < 0.6: normal
    assert alarm_calls(p, classes, 0.3).tolist() == [0, 1, 2]       # with several faults it adds no fault call
    # a two-class model's fault is called at the threshold, also below 0.5, where normal is more probable
    two = np.array([[0.45, 0.55], [0.40, 0.60], [0.70, 0.30]])      # p(fault), p(normal)
    assert alarm_calls(two, ["fault", "normal"]).tolist() == [1, 1, 0]
    assert alarm_calls(two, ["fault", "normal"], 0.44).tolist() == [0, 1, 0]
    assert alarm_calls(two, ["fault", "normal"], 0.75).tolist() == [1, 1, 1]
    assert alarm_calls(two[:, ::-1], ["normal", "fault"], 0.44).tolist() == [1, 0, 1]  # whatever the order
    base = evaluate(trained / "run", trained / "test", false_alarm_rate=None)  # the most probable class
    strict = evaluate(trained / "run", trained / "test", fault_threshold=0.95)
    assert strict["fault_threshold"] == 0.95 and base["fault_threshold"] is None
    cm0, cm1 = np.array(base["confusion_matrix"]), np.array(strict["confusion_matrix"])
    k = base["classes"].index("normal")
    # a threshold only turns fault calls into normal ones: the normal column can only grow
    assert (cm1[:, k] >= cm0[:, k]).all() and cm1.sum() == cm0.sum()
    assert (np.delete(cm1, k, axis=1) <= np.delete(cm0, k, axis=1)).all()
    for bad in (0, 1, 1.5, float("nan"), "0.5"):
        with pytest.raises(ValueError, match="fault_threshold must be a probability"):
            evaluate(trained / "run", trained / "test", fault_threshold=bad)
        with pytest.raises(ValueError, match="false_alarm_rate must be a fraction"):
            evaluate(trained / "run", trained / "test", false_alarm_rate=bad)


def test_the_default_threshold_is_lowered_for_a_model_surer_of_noise_than_the_rate():
    """A two-class model's constant false-alarm rate holds both ways: a stub whose fault probability on noise is the
    logistic of 2 x - 3 (x the window's first standardised sample) calls about 7 % of white noise faulty by
    its most probable class; asked for 20 %, its threshold falls below 0.5 and fresh noise is called
    faulty at about 20 %, some of it where normal was the more probable."""
    import torch
    from rotorfault.models.evaluate import alarm_calls, null_threshold
    from rotorfault.models.train import predict_proba, transform_windows

    class Stub(torch.nn.Module):
        def forward(self, x):
            z = 2 * x[:, 0, 0] - 3
            return torch.log_softmax(torch.stack([z / 2, -z / 2], dim=1), dim=1)

    model, cfg = Stub(), {"classes": ["inner", "normal"], "input": "time", "transform": None}
    shapes = [(4096, {"fs_hz": 25600.0, "shaft_hz": 25.0})]
    rng = np.random.default_rng(54321)
    fresh = [(rng.standard_normal((1, 4096)).astype(np.float32), shapes[0][1]) for _ in range(4000)]
    p = predict_proba(model, transform_windows(fresh, len(fresh), "time", None, workers=1))
    assert 0.04 < np.mean(alarm_calls(p, cfg["classes"]) == 0) < 0.10  # most probable: about 7 %
    threshold = null_threshold(model, cfg, shapes, 0.2)
    assert threshold < 0.5
    called = np.mean(alarm_calls(p, cfg["classes"], threshold) == 0)
    assert abs(called - 0.2) < 3 * np.sqrt(0.2 * 0.8 / 400) + 0.005


def test_the_default_threshold_calls_its_false_alarm_rate_of_unseen_noise_faulty(trained):
    """A constant-false-alarm-rate threshold, checked on noise it was not set on. The model is a stub
    that calls noise faulty half the time (its fault probability the logistic of the window's first
    standardised sample), so the most probable class would call 50 % of noise faulty: white noise of
    another seed is called faulty at about the rate asked for, and at none of the threshold's own draws."""
    import torch
    from rotorfault.models.evaluate import alarm_calls, null_threshold
    from rotorfault.models.train import predict_proba, transform_windows

    class Stub(torch.nn.Module):
        def forward(self, x):
            z = 2 * x[:, 0, 0]
            return torch.log_softmax(torch.stack([z, -z], dim=1), dim=1)

    model, cfg = Stub(), {"classes": ["inner", "normal"], "input": "time", "transform": None}
    shapes = [(4096, {"fs_hz": 25600.0, "shaft_hz": 25.0})]
    rng = np.random.default_rng(12345)
    fresh = [(rng.standard_normal((1, 4096)).astype(np.float32), shapes[0][1]) for _ in range(4000)]
    p = predict_proba(model, transform_windows(fresh, len(fresh), "time", None, workers=1))
    assert abs(np.mean(alarm_calls(p, cfg["classes"]) == 0) - 0.5) < 0.05  # no threshold: half called faulty
    thresholds = [null_threshold(model, cfg, shapes, rate) for rate in (0.2, 0.05, 0.02)]
    assert 0.5 < thresholds[0] < thresholds[1] < thresholds[2] < 1
    for threshold, rate in zip(thresholds, (0.2, 0.05, 0.02)):
        called = np.mean(alarm_calls(p, cfg["classes"], threshold) == 0)
        # the threshold is a quantile of NULL_WINDOWS draws: within their binomial spread of the rate
        assert abs(called - rate) < 3 * np.sqrt(rate * (1 - rate) / 400) + 0.005
    r = evaluate(trained / "run", trained / "test")
    assert r["false_alarm_rate"] == 0.02 and r["fault_threshold"] is not None  # the default


def test_a_recordings_window_rate_holds_its_chance_of_more_than_five_percent_faulty():
    """recording_window_rate against the binomial law written out (math.comb) and against simulated
    featureless recordings: below 20 windows no false window fits in 5 %, so p = 1 - (1 - B)^(1/n);
    from 20 on one may, and the tail P(X > floor(0.05 n)) sits at B; where the cap already holds it, the cap."""
    import math

    from rotorfault.models.metrics import recording_window_rate

    def tail(n, p, k):  # P(X > k), X ~ B(n, p)
        return 1.0 - sum(math.comb(n, i) * p**i * (1 - p) ** (n - i) for i in range(k + 1))

    for n in (1, 3, 12, 19):
        assert recording_window_rate(n, 0.05, cap=0.5) == pytest.approx(1 - 0.95 ** (1 / n), rel=1e-9)
    for n, k in ((20, 1), (31, 1)):
        p = recording_window_rate(n, 0.05)
        assert p < 0.02 and tail(n, p, k) == pytest.approx(0.05, rel=1e-6) and tail(n, 1.01 * p, k) > 0.05
    assert recording_window_rate(1, 0.05) == 0.02  # one window: 2 % < 5 %, the cap holds
    assert recording_window_rate(60, 0.05) == 0.02  # 3 of 60 allowed: P(X > 3) = 0.032 at 2 %
    rng = np.random.default_rng(7)
    p = recording_window_rate(12, 0.05)
    flagged = np.mean((rng.random((40000, 12)) < p).sum(axis=1) > 0)  # one of 12 is over 5 %
    assert abs(flagged - 0.05) < 4 * math.sqrt(0.05 * 0.95 / 40000)
    for bad in ((0, 0.05), (2.5, 0.05), (12, 0.0), (12, 1.0)):
        with pytest.raises(ValueError):
            recording_window_rate(*bad)


def test_per_recording_thresholds_are_stricter_where_a_recording_is_short(trained):
    """evaluate's default (recording_alarm_rate 0.05): each recording's threshold at the rate its window count
    allows, from featureless windows; never below the window-level one, so calls only turn from faults to
    normal. None: the window-level threshold alone; a fixed threshold or the most probable class: not used."""
    from rotorfault.models.metrics import recording_window_rate

    r = evaluate(trained / "run", trained / "test")
    base = evaluate(trained / "run", trained / "test", fault_threshold=r["fault_threshold"])  # at 2 % a window
    assert r["recording_alarm_rate"] == 0.05 and base["recording_thresholds"] is None
    assert base["recording_alarm_rate"] is None
    flat = evaluate(trained / "run", trained / "test", recording_alarm_rate=None)
    assert flat["recording_thresholds"] is None and flat["false_alarm_rate"] == 0.02
    rows = r["recording_thresholds"]
    assert sum(row["windows"] for row in rows.values()) == r["windows"]
    assert {v["recording"] for v in r["per_recording"]["votes"]} == set(rows)
    for row in rows.values():
        assert row["window_rate"] == recording_window_rate(row["windows"], 0.05)
        assert row["threshold"] >= r["fault_threshold"]
    cm0, cm1 = np.array(base["confusion_matrix"]), np.array(r["confusion_matrix"])
    k = r["classes"].index("normal")
    assert (cm1[:, k] >= cm0[:, k]).all() and (np.delete(cm1, k, axis=1) <= np.delete(cm0, k, axis=1)).all()
    # the false-alarm criterion on the healthy recordings, from each one's window calls
    healthy = [v for v in r["per_recording"]["votes"] if v["label"] == "normal"]
    shares = [1 - v["predicted"].get("normal", 0) / sum(v["predicted"].values()) for v in healthy]
    h = r["healthy_recordings"]
    assert h["recordings"] == len(healthy) > 0 and h["worst_share"] == pytest.approx(max(shares))
    assert len(h["over_limit"]) == sum(x > 0.05 for x in shares)
    with pytest.raises(ValueError, match="recording_alarm_rate must be a fraction"):
        evaluate(trained / "run", trained / "test", recording_alarm_rate=0)
    assert evaluate(trained / "run", trained / "test", false_alarm_rate=None)["recording_thresholds"] is None


def test_a_recording_gate_holds_its_rate_on_fresh_featureless_recordings():
    """recording_gates bootstraps featureless recordings from one sample of window statistics; on
    recordings drawn afresh from the distribution behind that sample (zero-inflated, as a model's
    calls on noise are: mostly normal, a fault at 0.35-1 otherwise), the share whose mean reaches the
    gate is the rate asked for, within the binomial spread and the sample's own error; longer
    recordings get lower gates (their means scatter less)."""
    from rotorfault.models.evaluate import recording_gates

    def draw(rng, shape):
        return np.where(rng.random(shape) < 0.7, 0.0, rng.uniform(0.35, 1.0, shape))

    null = draw(np.random.default_rng(1), 4000)
    counts = {"one": 1, "short": 12, "long": 40}
    gates = recording_gates(null, counts, 0.05)
    assert gates["one"] > gates["short"] > gates["long"] > null.mean()
    rng = np.random.default_rng(2)
    for name, n in counts.items():
        passed = np.mean(draw(rng, (40000, n)).mean(axis=1) >= gates[name])
        assert abs(passed - 0.05) < 4 * np.sqrt(0.05 * 0.95 / 40000) + 0.01, (name, passed)
    assert recording_gates(null, counts, 0.05) == gates  # seeded: a call repeats
    assert recording_gates(null, {"alone": 12}, 0.05)["alone"] == gates["short"]  # whatever else is called with it
    assert recording_gates(null, counts, 0.2)["short"] < gates["short"]


def test_a_long_recording_stands_out_only_above_the_floor():
    """gate_levels' strict gate falls towards the featureless mean as recordings lengthen (their means
    scatter less), so a long healthy recording with a faint line of its own could pass it; the strict
    gate is held at STAND_OUT_FLOOR at least, while a short recording's stays its bootstrap level, and the
    ordinary gate is the bootstrap's at every length."""
    from rotorfault.models.evaluate import (
        STAND_OUT_FLOOR,
        STRICT_GATE_SHARE,
        gate_levels,
        recording_gates,
    )

    rng = np.random.default_rng(3)
    null = np.where(rng.random(4000) < 0.85, 0.0, rng.uniform(0.35, 1.0, 4000))  # mean ~0.10
    counts = {"one": 1, "long": 200}
    levels = gate_levels(null, counts, 0.05)
    strict = recording_gates(null, counts, STRICT_GATE_SHARE * 0.05)
    assert strict["long"] < STAND_OUT_FLOOR < strict["one"]  # the case the floor is for
    assert levels["long"]["strict_gate"] == STAND_OUT_FLOOR and levels["one"]["strict_gate"] == strict["one"]
    assert {r: v["gate"] for r, v in levels.items()} == recording_gates(null, counts, 0.05)
    assert levels["long"]["gate"] < STAND_OUT_FLOOR


def test_a_recording_gate_turns_a_lone_window_of_a_quiet_recording_normal():
    """recording_calls with gates: every window of a recording whose mean fault statistic is below its
    gate is called normal, a window over its threshold included; a recording at or above it is called
    window by window, as without gates."""
    from rotorfault.models.evaluate import fault_statistic, recording_calls

    classes = ["inner", "normal", "outer"]
    quiet = [[0.1, 0.8, 0.1]] * 11 + [[0.9, 0.05, 0.05]]  # one window of 12 at p(inner) 0.9
    faulty = [[0.7, 0.2, 0.1]] * 6 + [[0.1, 0.8, 0.1]] * 6
    p = np.array(quiet + faulty)
    runs = np.array(["q"] * 12 + ["f"] * 12)
    thresholds = {"q": 0.6, "f": 0.6}
    s = fault_statistic(p, classes)
    assert s[11] == 0.9 and s[0] == 0.0 and s[12] == 0.7
    gates = {"q": 0.2, "f": 0.2}  # means: q 0.075, f 0.35
    ungated = recording_calls(p, classes, runs, thresholds)
    assert ungated[11] == 0 and list(ungated[12:18]) == [0] * 6
    gated = recording_calls(p, classes, runs, thresholds, gates)
    assert list(gated[:12]) == [1] * 12 and list(gated[12:]) == list(ungated[12:])
    assert list(recording_calls(p, classes, runs, thresholds, {"q": 0.075, "f": 0.36})) == [0 if i == 11 else 1 for i in range(12)] + [1] * 12


def test_evaluates_recording_gate_calls_each_recording_by_where_it_stands(trained):
    """evaluate's default gates each recording (recording_gate); its rows give the gate, the stricter gate, the
    recording's mean statistic, whether it was gated and whether it stands out. A gated recording is called
    normal throughout; one that stands out is called at the window-level threshold (as a fixed threshold there
    calls it); any other as without the gate, at its own threshold."""
    r = evaluate(trained / "run", trained / "test")
    off = evaluate(trained / "run", trained / "test", recording_gate=False)
    flat = evaluate(trained / "run", trained / "test", fault_threshold=r["fault_threshold"])
    assert r["recording_gate"] is True and off["recording_gate"] is False
    assert all("gate" not in row for row in off["recording_thresholds"].values())
    votes, votes_off, votes_flat = ({v["recording"]: v["predicted"] for v in x["per_recording"]["votes"]}
                                    for x in (r, off, flat))
    kinds = set()
    for rec, row in r["recording_thresholds"].items():
        assert row["gated"] == (row["mean_statistic"] < row["gate"]) and 0 < row["gate"] <= row["strict_gate"] <= 1
        assert row["stands_out"] == (row["mean_statistic"] >= row["strict_gate"])
        if row["gated"]:
            assert set(votes[rec]) == {"normal"}
            kinds.add("gated")
        elif row["stands_out"]:
            assert row["threshold"] == r["fault_threshold"] and votes[rec] == votes_flat[rec]
            kinds.add("stands out")
        else:
            assert row["threshold"] == off["recording_thresholds"][rec]["threshold"] and votes[rec] == votes_off[rec]
    assert kinds == {"gated", "stands out"}  # the fixture's healthy and faulty recordings: both paths taken
    assert evaluate(trained / "run", trained / "test", recording_alarm_rate=None)["recording_gate"] is None
    with pytest.raises(TypeError, match="recording_gate must be True or False"):
        evaluate(trained / "run", trained / "test", recording_gate="yes")


def test_an_ensembles_calls_and_threshold_follow_from_its_members_probabilities():
    """What benchmarks/members_probe.py scores every subset of members from: an ensemble's class
    probabilities are its members' mean, and its null threshold is ``threshold_at_rate`` of their mean
    on the featureless windows (``null_inputs``), so the members' outputs, computed once, give both."""
    import torch
    from rotorfault.models.cnn import Ensemble
    from rotorfault.models.evaluate import null_inputs, null_threshold, threshold_at_rate
    from rotorfault.models.train import predict_proba

    class Stub(torch.nn.Module):  # fault probability: the logistic of a scaled first sample
        def __init__(self, gain, shift):
            super().__init__()
            self.gain, self.shift = gain, shift

        def forward(self, x):
            z = self.gain * x[:, 0, 0] + self.shift
            return torch.log_softmax(torch.stack([z, -z], dim=1), dim=1)

    members = [Stub(2.0, 0.0), Stub(0.7, 0.3), Stub(3.0, -0.2)]
    cfg = {"classes": ["inner", "normal"], "input": "time", "transform": None}
    shapes = [(4096, {"fs_hz": 25600.0, "shaft_hz": 25.0}), (4096, {"fs_hz": 25600.0, "shaft_hz": 30.0})]
    noise = null_inputs(cfg, shapes)
    each = np.stack([predict_proba(m, noise) for m in members])
    ens = Ensemble(members)
    np.testing.assert_allclose(predict_proba(ens, noise), each.mean(axis=0), rtol=1e-6, atol=1e-7)
    for rate in (0.2, 0.05, 0.02):
        t = null_threshold(ens, cfg, shapes, rate)
        assert 0.5 < t < 1
        assert abs(threshold_at_rate(each.mean(axis=0), cfg["classes"], rate) - t) < 1e-6
    # a subset's threshold is its own (the members differ), not the whole ensemble's
    sub = threshold_at_rate(each[[1]].mean(axis=0), cfg["classes"], 0.05)
    assert abs(sub - null_threshold(members[1], cfg, shapes, 0.05)) < 1e-6
    assert abs(sub - null_threshold(ens, cfg, shapes, 0.05)) > 1e-3


def test_checkpoint_loads_in_a_fresh_process_and_evaluation_is_deterministic(trained):
    here = evaluate(trained / "run", trained / "test")
    code = ("import json, sys; from rotorfault.models.evaluate import evaluate; "
            f"r = evaluate({str(trained / 'run')!r}, {str(trained / 'test')!r}); "
            "print(json.dumps(r['confusion_matrix']))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert json.loads(out.stdout.strip().splitlines()[-1]) == here["confusion_matrix"]
    again = evaluate(trained / "run", trained / "test")
    assert again == here


def test_labels_the_model_cannot_predict_are_reported_apart(trained, tmp_path):
    cfg = apply_cli_overrides(load_toml(SMALL), seed=5, windows=20, classes="ball,normal")
    generate(plan_corpus(cfg), tmp_path / "ball", workers=2, progress=False)
    r = evaluate(trained / "run", tmp_path / "ball")
    assert r["windows"] == 20 and r["windows_scored"] == 10
    assert r["unpredictable_labels"]["ball"]["windows"] == 10
    assert sum(r["unpredictable_labels"]["ball"]["predicted_as"].values()) == 10


def test_metrics_match_a_hand_computed_confusion_matrix():
    y_true = [0, 0, 0, 0, 1, 1, 2, 2, 2, 2]
    y_pred = [0, 0, 1, 2, 1, 1, 2, 2, 0, 2]
    cm = confusion_matrix(y_true, y_pred, 3)
    assert cm.tolist() == [[2, 1, 1], [0, 2, 0], [1, 0, 3]]
    s = summary(cm, ["a", "b", "c"])
    # recalls 2/4, 2/2, 3/4 -> balanced 0.75; precisions 2/3, 2/3, 3/4
    assert s["balanced_accuracy"] == pytest.approx((0.5 + 1.0 + 0.75) / 3)
    f1 = [2 * p * r / (p + r) for p, r in ((2 / 3, 0.5), (2 / 3, 1.0), (0.75, 0.75))]
    assert s["macro_f1"] == pytest.approx(np.mean(f1))
    assert s["accuracy"] == pytest.approx(0.7)


def test_fuzzy_entropy_agrees_with_entropyhub():
    EH = pytest.importorskip("EntropyHub", reason="EntropyHub (test extra) is the reference implementation")
    rng = np.random.default_rng(0)
    t = np.arange(400)
    signals = [rng.standard_normal(300), np.sin(0.07 * t) + 0.1 * rng.standard_normal(400),
               np.cumsum(rng.standard_normal(350)) / 10]
    for x in signals:
        for m, r in ((2, (0.2, 2.0)), (3, (0.15, 2.0))):
            ref = EH.FuzzEn(x, m=m, tau=1, r=r)[0][m - 1]
            assert fuzzy_entropy(x, m, r[0], r[1], 1) == pytest.approx(ref, abs=1e-6)


def test_bench_features_prints_one_table(trained):
    text = bench_features(trained / "train", trained / "test", labels="full", run=trained / "run")
    lines = [ln for ln in text.splitlines() if ln.startswith("|")]
    assert len(lines) == 2 + 4 + 1  # header, rule, 4 extractor sets, the CNN
    assert "fuzzy" not in lines[0]
    assert all(float(ln.split("|")[2]) >= 0 for ln in lines[2:])
    assert "trained on another corpus" not in lines[-1]  # the run was trained on trained / "train"
    other = bench_features(trained / "test", trained / "train", labels="full", run=trained / "run")
    assert "| CNN (time, trained on another corpus) |" in other
    # tested on its own training corpus every classifier would score its training windows: refused
    with pytest.raises(ValueError, match="is the training corpus.*another seed"):
        bench_features(trained / "test", trained / "test", labels="full")


def test_bench_features_refuses_to_train_on_real_data(trained, tmp_path):
    real = tmp_path / "real"
    real.mkdir()
    for p in (trained / "train").iterdir():
        (real / p.name).write_bytes(p.read_bytes())
    man = json.loads((real / "_manifest.json").read_text())
    (real / "_manifest.json").write_text(json.dumps({**man, "origin": "real"}))
    with pytest.raises(ValueError, match="trains on a synthetic corpus"):
        bench_features(real, trained / "test", labels="full")


def test_bench_features_out_writes_the_table_and_never_a_users_file(trained, tmp_path):
    from helpers import cli

    mine = tmp_path / "notes.md"
    mine.write_text("my notes")
    r = cli("bench-features", str(trained / "train"), str(trained / "test"), "--out", str(mine))
    assert r.returncode == 2 and "not a bench-features table of ours" in r.stderr and mine.read_text() == "my notes"
    r = cli("bench-features", str(trained / "train"), str(trained / "test"), "--out", str(tmp_path / "t.md"))
    assert r.returncode == 0, r.stderr
    table = (tmp_path / "t.md").read_text()
    assert "| extractor |" in table and table.count("\n|") >= 5 and "extracting features" in r.stderr


def test_a_run_of_another_architecture_is_refused_by_name(tmp_path):
    from rotorfault.models.train import load_model

    (tmp_path / "model.pt").write_bytes(b"")
    (tmp_path / "config.json").write_text(json.dumps({"input": "time", "classes": ["a", "b"], "in_channels": 1}))
    with pytest.raises(ValueError, match="another rotorfault version.*retrain"):
        load_model(tmp_path)


@pytest.mark.parametrize("text, said", [
    ("{bad", "config.json is not valid JSON"), ("[1]", "holds no JSON object"),
    (None, "no input"), ({"input": "spectrum"}, "input must be one of time, order_envelope"),
    ({"classes": ["a"]}, "classes must be a list of two or more distinct names"),
    ({"classes": ["a", "a"]}, "two or more distinct"), ({"in_channels": 0}, "in_channels must be an integer >= 1"),
])
def test_an_edited_run_config_is_refused_naming_the_file_and_key(tmp_path, text, said):
    from rotorfault.models.train import ARCHITECTURE, load_model

    good = {"architecture": ARCHITECTURE, "input": "order_envelope", "classes": ["a", "b"], "labels": "full",
            "channel": "b1_housing_y", "transform": {}, "window_length": None, "fs_hz": 25600.0, "in_channels": 1}
    (tmp_path / "model.pt").write_bytes(b"")
    if text is None:
        good.pop("input")
    body = text if isinstance(text, str) else json.dumps({**good, **(text or {})})
    (tmp_path / "config.json").write_text(body)
    with pytest.raises(ValueError, match=said) as err:
        load_model(tmp_path)
    assert "config.json" in str(err.value)


@pytest.mark.parametrize("damage", ["truncated", "text", "empty"])
def test_a_damaged_model_file_is_named_as_damaged(trained, tmp_path, damage):
    """A model.pt cut short, overwritten with text or emptied: one message naming the file (an empty or
    text file had raised torch's unpickling traceback; a truncated one read as a config mismatch)."""
    from rotorfault.models.train import load_model

    run = tmp_path / "run"
    run.mkdir()
    (run / "config.json").write_bytes((trained / "run" / "config.json").read_bytes())
    whole = (trained / "run" / "model.pt").read_bytes()
    (run / "model.pt").write_bytes({"truncated": whole[:1000], "text": b"garbage", "empty": b""}[damage])
    with pytest.raises(ValueError, match=r"run/model.pt cannot be read \(.*\): damaged, or not written by train"):
        load_model(run)


def test_order_envelope_training_warns_when_windows_cannot_resolve_fault_lines(trained, tmp_path):
    # 2048 samples at 12 kHz and ~29 Hz: about 5 revolutions, 0.2-order bins
    said = []
    train(trained / "train", tmp_path / "run", input_kind="order_envelope", labels="full", epochs=1, log=said.append)
    warning = [m for m in said if m.startswith("warning: windows span")]
    assert len(warning) == 1 and "use windows of >= 8 revolutions" in warning[0]
    # evaluated on windows 4 x shorter (lines 4 x broader): the report says so, and how to fix it
    short = apply_cli_overrides(load_toml(SMALL), seed=5, windows=30, window_length=512)
    generate(plan_corpus(short), tmp_path / "short", workers=1, progress=False)
    r = evaluate(tmp_path / "run", tmp_path / "short")
    assert len(r["warnings"]) == 1 and "0.25 x the training windows" in r["warnings"][0]
    assert "--window 2048" in r["warnings"][0] and r["reframed_to_samples"] is None
    assert evaluate(tmp_path / "run", trained / "test")["warnings"] == []
    # its own training corpus: scored, with a warning that the score is not of unseen data
    own = evaluate(tmp_path / "run", trained / "train")["warnings"]
    assert len(own) == 1 and "is the corpus the model was trained on" in own[0] and "--seed" in own[0]
    # contiguous short windows (a recording imported with --window 512) are joined back and
    # re-cut to the training duration instead: 12 s at 12 kHz -> 70 windows of 2048
    np.save(tmp_path / "rec.npy", np.random.default_rng(0).standard_normal(144000))
    (tmp_path / "m.toml").write_text(f'[defaults]\nroot = "{tmp_path}"\nformat = "npy"\nfs_hz = 12000\n'
                                     'bearing = "cwru_6205"\n[[recording]]\npath = "rec.npy"\n'
                                     'label = "normal"\nrpm = 1750\n')
    import_rig(tmp_path / "m.toml", tmp_path / "real", window=512)
    r = evaluate(tmp_path / "run", tmp_path / "real")
    assert r["reframed_to_samples"] == 2048 and r["windows"] == 144000 // 2048
    assert r["per_recording"]["recordings"] == 1
    # white noise has no shaft comb: its speed is the nominal one, and the report says so
    assert r["speed_sources"] == {"nominal (estimate unsure)": 1}
    assert len(r["warnings"]) == 1 and r["warnings"][0].startswith("1 of 1 recordings are scored at their nominal")
    assert "rec.npy" in r["warnings"][0] and "speed_exact" in r["warnings"][0]
    assert "--speed-jitter 0.1" in r["warnings"][0] and "+-2 %" in r["warnings"][0]  # the model's own jitter
    import_rig(tmp_path / "m.toml", tmp_path / "real_exact", window=512, speed="exact")
    r = evaluate(tmp_path / "run", tmp_path / "real_exact")
    assert r["speed_sources"] == {"exact": 1} and r["warnings"] == []
    # a recording shorter than a training window (a slow machine's short record) costs no other
    # recording its re-cut: 3/4 of a window is one window, all of it; 1/4 keeps its stored window, named
    rng = np.random.default_rng(1)
    np.save(tmp_path / "three_quarters.npy", rng.standard_normal(1536))
    np.save(tmp_path / "quarter.npy", rng.standard_normal(512))
    with open(tmp_path / "m.toml", "a") as fh:
        fh.writelines(f'[[recording]]\npath = "{name}.npy"\nlabel = "normal"\nrpm = 1750\n'
                      for name in ("three_quarters", "quarter"))
    import_rig(tmp_path / "m.toml", tmp_path / "real3", window=512, speed="exact")
    r = evaluate(tmp_path / "run", tmp_path / "real3")
    assert r["windows"] == 144000 // 2048 + 1 + 1 and r["reframed_to_samples"] == [512, 2048]
    assert len(r["warnings"]) == 1 and r["warnings"][0].startswith("1 of 3 recordings (")
    assert "quarter" in r["warnings"][0] and "three_quarters" not in r["warnings"][0]
    assert "--window 2048" in r["warnings"][0]


def test_training_joins_only_the_windows_it_is_told_and_records_the_share(trained, tmp_path):
    ds = CorpusDataset(trained / "train", labels="full", in_memory=True)
    joined = np.zeros(len(ds), dtype=bool)
    joined[::2] = True
    plain = prepare_inputs(ds, "order_envelope")
    mixed = prepare_inputs(ds, "order_envelope", joined=joined, join_rng=np.random.default_rng(0))
    np.testing.assert_array_equal(mixed[~joined], plain[~joined])
    # 2048-sample windows at 12 kHz: three pieces (MIN_PIECES) only for the 0.05 s snapshots
    assert any(not np.allclose(mixed[j], plain[j]) for j in np.flatnonzero(joined))
    cfg = train(trained / "train", tmp_path / "run", input_kind="order_envelope", labels="full", epochs=1,
                snapshot_fraction=0.3, log=None)
    assert cfg["snapshot_fraction"] == 0.3
    assert json.loads((tmp_path / "run" / "config.json").read_text())["snapshot_fraction"] == 0.3
    with pytest.raises(ValueError, match=r"snapshot_fraction \(--snapshot-fraction\) must be in \[0, 1\], got 1.5"):
        train(trained / "train", tmp_path / "run2", input_kind="order_envelope", snapshot_fraction=1.5, log=None)
    assert not (tmp_path / "run2").exists()


def test_a_mapping_that_names_no_label_of_the_corpus_is_said_and_bad_arguments_refused(trained, tmp_path):
    said = []
    train(trained / "train", tmp_path / "run", input_kind="time", labels="iner=fault", epochs=1, members=1,
          log=said.append)
    assert any("maps iner, which" in s and "its labels: inner, normal, outer" in s for s in said)
    for bad, why in (({"seed": -1}, r"seed \(--seed\) must be an integer >= 0"),
                     ({"epochs": 1.5}, r"epochs \(--epochs\) must be an integer >= 1, got 1.5"),
                     ({"labels": "inner=,outer=fault"}, "needs a label on both sides"),
                     ({"labels": 5}, "label mapping must be one of"),  # had been an AttributeError
                     ({"lr": -1}, r"lr \(the learning rate\) must be a number > 0"),  # torch's message, after reading
                     ({"batch_size": 0}, "batch_size must be an integer >= 1"),  # had been a ZeroDivisionError
                     ({"val_fraction": 1.5}, r"val_fraction .* must be in \(0, 1\), got 1.5")):
        with pytest.raises(ValueError, match=why):
            train(trained / "train", tmp_path / "run2", **{"input_kind": "time", "epochs": 1, "members": 1, "log": None,
                                                           **bad})
        assert not (tmp_path / "run2").exists()


def test_transform_options_are_trained_with_saved_and_fed_to_evaluate_and_bad_ones_refused(trained, tmp_path):
    from rotorfault.datasets.transforms import make_transform
    from rotorfault.models.evaluate import model_inputs
    from rotorfault.models.train import load_model

    ds = CorpusDataset(trained / "train", labels="full", in_memory=True)
    cfg = train(trained / "train", tmp_path / "run", input_kind="order_envelope", labels="full", epochs=1, members=1,
                transform={"fast_length": True}, log=None)
    saved = json.loads((tmp_path / "run" / "config.json").read_text())["transform"]
    assert saved["fast_length"] is True and cfg["transform"] == saved
    assert saved["tapers"] == 3 and saved["whiten"] is True  # the other defaults kept
    # evaluate feeds the model what it was trained on (the fixture's 2048-sample windows are already
    # of a fast length, so the cut itself is tested on prime lengths in test_datasets)
    _, loaded = load_model(tmp_path / "run")
    assert make_transform(loaded["input"], loaded["transform"]).fast_length
    fed, *_ = model_inputs(loaded, ds)
    np.testing.assert_array_equal(fed, prepare_inputs(ds, "order_envelope", saved))
    for bad, why in (({"fast_lenght": True}, (r"'fast_lenght' is not a parameter of the order_envelope input "
                                             r"\(accepted: max_order, .*fast_length\)")),
                     ({"fast_length": 1}, "fast_length must be true or false, got 1"),
                     ({"tapers": 12}, "tapers must be a whole number in 1-8")):
        with pytest.raises(ValueError, match=why):
            train(trained / "train", tmp_path / "run2", input_kind="order_envelope", epochs=1, members=1, log=None,
                  transform=bad)
        assert not (tmp_path / "run2").exists()


def test_a_validation_corpus_of_another_bearing_is_named_as_one(trained, tmp_path):
    # order-envelope models read lines at their bearing's fault orders: a validation corpus of
    # another bearing (UER204: BPFO 3.08, BPFI 4.92 orders against the 6205's 3.58, 5.42) cannot rank epochs
    other = apply_cli_overrides(load_toml(SMALL), rig="xjtu_uer204", seed=7, windows=30)
    generate(plan_corpus(other), tmp_path / "val", workers=1, progress=False)
    said = []
    train(trained / "train", tmp_path / "run", input_kind="order_envelope", labels="full", epochs=1,
          val_corpus=tmp_path / "val", log=said.append)
    warning = [m for m in said if "of another bearing" in m]
    assert len(warning) == 1
    assert "BPFO 3.08 orders against 3.58" in warning[0] and "BPFI 4.92 orders against 5.42" in warning[0]
    said.clear()
    train(trained / "train", tmp_path / "run2", input_kind="order_envelope", labels="full", epochs=1,
          val_corpus=trained / "test", log=said.append)
    assert not [m for m in said if "of another bearing" in m]
    # the training corpus as its own validation corpus would select epochs on the windows trained on
    with pytest.raises(ValueError, match="is the training corpus.*another seed"):
        train(trained / "train", tmp_path / "run3", input_kind="order_envelope", labels="full", epochs=1,
              val_corpus=trained / "train")
    assert not (tmp_path / "run3").exists()
    # evaluating on that bearing's data is said too (the model reads lines at its own bearing's orders)
    warned = [w for w in evaluate(tmp_path / "run", tmp_path / "val")["warnings"] if "of another bearing" in w]
    assert len(warned) == 1 and "BPFO 3.08 orders against 3.58" in warned[0]
    assert not [w for w in evaluate(tmp_path / "run", trained / "test")["warnings"] if "of another bearing" in w]


def test_an_ensemble_is_its_members_trained_alone_with_their_probabilities_averaged(trained, tmp_path):
    import torch
    from rotorfault.models.train import load_model

    kw = {"input_kind": "order_envelope", "labels": "full", "epochs": 2, "log": None}
    alone = [train(trained / "train", tmp_path / f"seed{s}", seed=s, members=1, **kw) for s in (3, 4)]
    cfg = train(trained / "train", tmp_path / "ens", seed=3, members=2, **kw)
    assert cfg["members"] == 2 and cfg["member_seeds"] == [3, 4]
    assert cfg["member_heldout_balanced_accuracy"] == [a["heldout_balanced_accuracy"] for a in alone]
    ens, _ = load_model(tmp_path / "ens")
    singles = [load_model(tmp_path / f"seed{s}")[0] for s in (3, 4)]
    for member, single in zip(ens.members, singles):  # member i is the run of seed 3 + i, weight for weight
        for (k, a), b in zip(member.state_dict().items(), single.state_dict().values()):
            assert torch.equal(a, b), k
    ds = CorpusDataset(trained / "test", labels="full", in_memory=True)
    x = torch.from_numpy(prepare_inputs(ds, "order_envelope"))
    with torch.no_grad():
        mean = torch.stack([torch.softmax(m(x), 1) for m in singles]).mean(0)
        torch.testing.assert_close(torch.softmax(ens(x), 1), mean)
    r = evaluate(tmp_path / "ens", trained / "test")
    assert r["windows_scored"] == 60 and r["confusion_matrix"] == \
        confusion_matrix(ds.targets, mean.argmax(1).numpy(), 3).tolist()
    # a member saved alone is the run of its seed: weights, seed, held-out figure and history
    from rotorfault.models.train import save_member

    one = save_member(tmp_path / "ens", 1, tmp_path / "member1")
    m1, c1 = load_model(tmp_path / "member1")
    assert c1 == one and not isinstance(m1, type(ens))
    for (k, a), b in zip(m1.state_dict().items(), singles[1].state_dict().values()):
        assert torch.equal(a, b), k
    assert {k: c1[k] for k in ("members", "seed", "heldout_balanced_accuracy", "history")} == \
        {k: alone[1][k] for k in ("members", "seed", "heldout_balanced_accuracy", "history")}
    with pytest.raises(ValueError, match="has 2 member"):
        save_member(tmp_path / "ens", 2, tmp_path / "member2")
    assert not (tmp_path / "member2").exists()
    # a model.pt that its config.json does not describe is refused by name
    c = json.loads((tmp_path / "ens" / "config.json").read_text())
    (tmp_path / "ens" / "config.json").write_text(json.dumps({**c, "members": 3}))
    with pytest.raises(ValueError, match="model.pt does not match its config.json \\(3 member"):
        load_model(tmp_path / "ens")
    with pytest.raises(ValueError, match=r"members \(--members\) must be an integer >= 1, got 0"):
        train(trained / "train", tmp_path / "none", members=0, **kw)
    assert not (tmp_path / "none").exists()
    assert train(trained / "train", tmp_path / "default", **kw)["members"] == 3  # the default: MEMBERS


def test_inputs_on_a_process_pool_are_those_of_one_process_in_order(trained, monkeypatch):
    import rotorfault.models.train as tr

    monkeypatch.setattr(tr, "INPUT_CHUNK", 32)  # several chunks, in flight out of order
    ds = CorpusDataset(trained / "train", labels="full", in_memory=True)
    joined = np.random.default_rng(1).random(len(ds)) < 0.5

    def inputs(workers):  # speed jitter and joins drawn in this process, in window order
        return prepare_inputs(ds, "order_envelope", speed_jitter=0.05, rng=np.random.default_rng(2), joined=joined,
                              join_rng=np.random.default_rng(3), workers=workers)

    one, pool = inputs(1), inputs(2)
    assert one.shape == (len(ds), 1, 512)
    np.testing.assert_array_equal(pool, one)


def test_inputs_on_a_pool_from_a_script_without_main_guard(trained, tmp_path):
    # spawned workers re-import the caller's __main__ unless it is hidden while they start
    script = tmp_path / "noguard.py"
    script.write_text("from rotorfault.datasets.corpus import CorpusDataset\n"
                      "from rotorfault.models.train import prepare_inputs\n"
                      f"ds = CorpusDataset({str(trained / 'train')!r}, in_memory=True)\n"
                      "print('inputs', prepare_inputs(ds, 'order_envelope', workers=2).shape)\n")
    r = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=300, check=False)
    assert r.returncode == 0 and r.stdout.count("inputs (150, 1, 512)") == 1, r.stderr[-2000:]


def test_a_corpus_is_the_training_corpus_only_when_synthetic_and_of_the_same_config_hash():
    """The one rule train --val and bench-features refuse by, and evaluate warns by."""
    from rotorfault.generator.storage import generated_from

    syn = {"origin": "synthetic", "config_hash": "abc"}
    assert generated_from(syn, "abc")
    assert not generated_from(syn, "abd") and not generated_from(syn, None) and not generated_from(syn, "")
    assert not generated_from({"origin": "real", "config_hash": "abc"}, "abc")  # imported recordings: never
    assert not generated_from({"origin": "synthetic"}, None)  # two manifests without a hash are not "the same"
