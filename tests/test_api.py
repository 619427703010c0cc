"""The Python API (``import rotorfault as rf``): every workflow as a function, light to import,
errors in Python terms, bundled configs by name; the module's examples run as doctests."""

import doctest
import math
import subprocess
import sys
from importlib import resources
from pathlib import Path

import pytest
import rotorfault as rf
from rotorfault.generator.config import ConfigError

TINY = Path(__file__).parent / "data" / "tiny_corpus.toml"


def test_import_is_light_and_lists_the_api():
    code = ("import sys, rotorfault as rf; names = dir(rf); "
            "heavy = [m for m in ('numba', 'torch', 'scipy', 'rotorfault.generator') if m in sys.modules]; "
            "print(heavy, 'generate' in names and 'load_corpus' in names)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert r.stdout.strip() == "[] True"
    with pytest.raises(AttributeError, match="no attribute 'nosuch'"):
        rf.nosuch  # noqa: B018


def test_module_examples_run():
    import rotorfault.api

    failed, tried = doctest.testmod(rotorfault.api)
    assert tried >= 2 and failed == 0


def test_generate_train_evaluate_from_python(tmp_path):
    cfg, _ = rf.load_config(TINY)
    summary = rf.generate(cfg, tmp_path / "c", seed=5, windows=24, workers=1)
    assert summary.windows == 24
    ds = rf.load_corpus(tmp_path / "c", labels="location")
    x, y = ds[0]
    assert x.shape[0] == 2 and 0 <= y < len(ds.classes)
    run = rf.train(tmp_path / "c", tmp_path / "run", epochs=1, log=None)
    assert run["classes"] == ds.classes
    rep = rf.evaluate(tmp_path / "run", tmp_path / "c")
    assert rep["windows"] == 24 and 0 <= rep["balanced_accuracy"] <= 1
    reading = rf.signatures(tmp_path / "c")
    assert reading["recordings"] == summary.runs


def test_errors_speak_python_and_configs_come_by_name(tmp_path, monkeypatch):
    with pytest.raises(ConfigError, match="windows = 0 is out of range"):
        rf.plan(TINY, windows=0)
    with pytest.raises(FileNotFoundError, match="nor a bundled config"):
        rf.plan("no_such_config")
    assert rf.config_path("rig_25k6").name == "rig_25k6.toml"
    # the README's clone-relative path works outside a clone too (a user's own folder)
    monkeypatch.chdir(tmp_path)
    assert rf.config_path("configs/rig_25k6.toml") == rf.config_path("rig_25k6")
    assert rf.config_path("configs/examples/outer.toml").parent.name == "examples"
    with pytest.raises(FileNotFoundError, match="nor a bundled config"):
        rf.config_path("configs/no_such_config.toml")
    (tmp_path / "configs").mkdir()
    (tmp_path / "configs" / "rig_25k6.toml").write_text('windows = 7\n')  # a file there is the user's
    assert rf.load_config("configs/rig_25k6.toml")[0] == {"windows": 7}
    assert {"quickstart", "rig_25k6", "cwru_6205_12k"} <= set(rf.bundled_configs())
    plan = rf.plan("quickstart", windows=12)
    assert plan.n_windows == 12
    rec = rf.simulate("examples/outer", duration_s=0.1, out=tmp_path / "r.parquet")
    assert rec.meta["label"] == "outer" and (tmp_path / "r.parquet").is_file()
    (tmp_path / "mine.parquet").write_bytes(b"PAR1 not a record")
    with pytest.raises(ValueError):
        rf.simulate("examples/outer", duration_s=0.1, out=tmp_path / "mine.parquet")
    assert (tmp_path / "mine.parquet").read_bytes() == b"PAR1 not a record"
    # one override as a bare string is one override (it had been read character by character)
    one = rf.simulate("examples/outer", duration_s=0.1, set="operating.rpm=900")
    assert one.meta["rpm"] == 900
    for kwargs, said in [({"duration_s": "1"}, "duration_s must be a number of seconds, got '1'"),
                         ({"duration_s": 0.1, "seed": "3"}, "seed must be a whole number, got '3'")]:
        with pytest.raises(ConfigError, match=said):
            rf.simulate("examples/outer", **kwargs)
    # workers: a whole number >= 1 or None (-1 had run one worker, 1.5 a TypeError from the pool)
    for bad in (0, -1, 1.5, True):
        with pytest.raises(ValueError, match=f"workers must be a whole number >= 1.*got {bad!r}"):
            rf.generate(plan, tmp_path / f"w{bad}", workers=bad)
        assert not (tmp_path / f"w{bad}").exists()


def test_overrides_take_python_forms_and_unknown_names_are_refused():
    p = rf.plan("rig_25k6", windows=40, rpm=(1700, 1800), load_n=500, classes=["normal", "inner"])
    assert {r.label for r in p.runs} == {"normal", "inner"}
    assert all(1700 <= r.spec.operating.rpm <= 1800 for r in p.runs)
    assert p.runs == rf.plan("rig_25k6", windows=40, rpm="1700:1800", load_n=500, classes="normal,inner").runs
    with pytest.raises(TypeError, match=r"unknown override 'rpm_range' \(accepted: rig, bearing, rpm, "):
        rf.plan("rig_25k6", rpm_range=(1700, 1800))
    with pytest.raises(ValueError, match=r"rpm takes 'MIN:MAX', one number or \(min, max\), got \(1, 2, 3\)"):
        rf.plan("rig_25k6", rpm=(1, 2, 3))
    with pytest.raises(ValueError, match="classes takes a list of labels"):
        rf.plan("rig_25k6", classes=5)


def test_generate_dry_run_prints_the_plan_and_writes_nothing(tmp_path):
    from helpers import cli

    r = cli("generate", "quickstart", "--out", str(tmp_path / "c"), "--windows", "60", "--dry-run")
    assert r.returncode == 0, r.stderr
    assert "plan: 60 windows" in r.stdout and "nothing written" in r.stdout and "MB on disk" in r.stdout
    assert not (tmp_path / "c").exists() and list(tmp_path.iterdir()) == []


def test_reading_a_corpus_needs_neither_numba_nor_the_physics(tmp_path):
    rf.generate(TINY, tmp_path / "c", workers=1)
    code = ("import sys, rotorfault as rf; ds = rf.load_corpus(sys.argv[1], labels='location'); x, y = ds[3]; "
            "m = ds.metadata; "
            "bad = [n for n in sys.modules if n == 'numba' or n.startswith('numba.') or "
            "n.startswith('rotorfault.generator.physics') or n in ('rotorfault.generator.simulate', "
            "'rotorfault.generator.sampling', 'rotorfault.generator.config')]; "
            "print(bad, len(ds), len(m), list(m.columns[:3]), int(m['label_index'].iloc[3]) == y)")
    r = subprocess.run([sys.executable, "-c", code, str(tmp_path / "c")], capture_output=True, text=True, check=False)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "[] 24 24 ['run_id', 'window_index', 'label'] True"


def test_a_config_can_start_from_another_and_say_only_where_it_differs(tmp_path):
    """``base``: the shipped FEMTO config is the general one aimed at its bearing, speeds and
    classes; it must plan the very runs that the same three settings give on the command line."""
    femto = rf.plan("femto_25k6")
    general = rf.plan("rig_25k6", rig="femto", rpm="1400:1900", classes="normal,inner,outer,ball")
    assert femto.runs == general.runs
    # tables merge key by key, a [window] is one form and replaces the base's whole
    (tmp_path / "rigs").mkdir()
    (tmp_path / "rigs" / "mine.toml").write_text(
        resources.files("rotorfault.configs.rigs").joinpath("cwru_6205.toml").read_text())
    (tmp_path / "a.toml").write_text('base = "rig_25k6"\nrig = "rigs/mine.toml"\nwindows = 40\n'
                                     "[window]\nlength = 2048\n[measurement]\nfs_hz = 12000\n")
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "b.toml").write_text('base = "../a.toml"\n[operating]\nrpm = [900, 1000]\n')
    cfg, _ = rf.load_config(tmp_path / "sub" / "b.toml")
    assert cfg["window"] == {"length": 2048} and cfg["measurement"]["fs_hz"] == 12000
    assert cfg["measurement"]["snr_db"] == [-15.0, 15.0]  # the general config's, kept
    assert cfg["operating"]["rpm"] == [900, 1000] and cfg["operating"]["load_n"]["max"] == 12000
    p = rf.plan(tmp_path / "sub" / "b.toml")  # the rig file is read from a.toml's folder
    assert p.n_windows == 40 and all(900 <= r.spec.operating.speed * 30 / math.pi <= 1000 for r in p.runs)
    assert {r.spec.rig.bearings[0].n_balls for r in p.runs} == {9}  # the 6205 of mine.toml, not the base's UER204
    (tmp_path / "loop.toml").write_text('base = "loop.toml"\n')
    with pytest.raises(ConfigError, match="leads back"):
        rf.plan(tmp_path / "loop.toml")
    (tmp_path / "none.toml").write_text('base = "no_such_config"\n')
    with pytest.raises(ConfigError, match="no_such_config.*neither a file beside it nor a bundled config"):
        rf.plan(tmp_path / "none.toml")


def _textbook_orders(n_balls: int, ball_mm: float, pitch_mm: float) -> dict:
    """BPFO, BPFI, FTF per shaft revolution of a radial ball bearing (contact angle 0, outer ring fixed)."""
    g = ball_mm / pitch_mm
    return {"bpfo": n_balls / 2 * (1 - g), "bpfi": n_balls / 2 * (1 + g), "ftf": (1 - g) / 2}


def test_a_bearing_of_no_preset_is_given_by_its_geometry_and_sets_the_stored_fault_lines(tmp_path):
    import pandas as pd

    rig_clearance = rf.plan(TINY).runs[0].spec.rig.bearings[0].radial_clearance  # randomised per run
    p = rf.plan(TINY, bearing="n_balls=8,ball_diameter_mm=6.747,pitch_diameter_mm=28.5")
    truth = _textbook_orders(8, 6.747, 28.5)
    for run in p.runs:
        assert all(b.n_balls == 8 and b.ball_diameter == pytest.approx(6.747e-3) for b in run.spec.rig.bearings)
        orders = run.spec.rig.bearings[0].characteristic_orders()
        assert all(orders[k] == pytest.approx(v, rel=1e-12) for k, v in truth.items())
    assert p.runs[0].spec.rig.bearings[0].radial_clearance == pytest.approx(rig_clearance)  # the rig's own draw
    rf.generate(TINY, tmp_path / "c", bearing={"n_balls": 8, "ball_diameter_mm": 6.747, "pitch_diameter_mm": 28.5},
                windows=4, workers=1)
    meta = pd.DataFrame(rf.load_corpus(tmp_path / "c").meta)
    assert (meta["bpfo_hz"] / meta["shaft_hz"]).to_numpy() == pytest.approx(truth["bpfo"], rel=1e-9)
    assert (meta["bpfi_hz"] / meta["shaft_hz"]).to_numpy() == pytest.approx(truth["bpfi"], rel=1e-9)


def test_a_bearing_replaces_the_rigs_geometry_whole_and_keeps_the_rest():
    from rotorfault.generator.config import resolve_rig, rig_from

    cfg, _ = rf.load_config(TINY)
    rig = rig_from("cwru_6205")
    # another preset's bearing, whole: the UER204's ball set on the 6205 rig's structure
    p = rf.plan(cfg, bearing="xjtu_uer204")
    assert p.runs[0].spec.rig.bearings[0].characteristic_orders() == pytest.approx(
        rig_from("xjtu_uer204").bearings[0].characteristic_orders())
    rotor = p.runs[0].spec.rig.rotor  # the structure is the rig's (its housings are randomised per run)
    assert (rotor.elements, rotor.disks, rotor.bearing_nodes) == (rig.rotor.elements, rig.rotor.disks,
                                                                  rig.rotor.bearing_nodes)
    # a rig whose own bearing names a Hertz constant and a contact angle: another geometry drops both
    own = resolve_rig("cwru_6205")
    own["bearing"] |= {"hertz_constant": 1e9, "contact_angle_deg": 15.0, "width_mm": 21.0}
    b = rf.plan(cfg | {"rig": own}, bearing="n_balls=8,ball_diameter_mm=6.747,pitch_diameter_mm=28.5").runs[0].spec.rig.bearings[0]
    assert b.hertz_constant_override is None and b.contact_angle == 0.0 and b.width == pytest.approx(21e-3)
    # the same as a corpus config's own key
    assert [r.spec for r in rf.plan(cfg | {"bearing": "xjtu_uer204"}).runs] == [r.spec for r in p.runs]
    # a table of no geometry key changes only what it names
    b = rf.plan(cfg, bearing={"width_mm": 30.0}).runs[0].spec.rig.bearings[0]
    assert b.width == pytest.approx(30e-3) and b.n_balls == rig.bearings[0].n_balls


@pytest.mark.parametrize(("bearing", "message"), [
    ("6203", "bearing '6203' is not a rig preset"),
    ("n_balls=8,pitch", "expected KEY=VALUE pairs"),
    ("n_balls=8,n_balls=9", "n_balls given twice"),
    ("n_ball=8,ball_diameter_mm=6.7,pitch_diameter_mm=28.5", "missing key bearing.n_balls"),
    ("n_balls=8,ball_diameter_mm=6.7,pitch_diameter_mm=28.5,widht_mm=9", "unknown key bearing.widht_mm"),
    ("n_balls=2,ball_diameter_mm=6.7,pitch_diameter_mm=28.5", "bearing.n_balls = 2 is out of range"),
    ("n_balls=20,ball_diameter_mm=6.7,pitch_diameter_mm=28.5", "do not fit"),
    ({}, "empty table"),
    (8, "a rig preset's name or a table"),
])
def test_a_bad_bearing_is_refused_naming_it(bearing, message):
    with pytest.raises(ConfigError, match=message):
        rf.plan(TINY, bearing=bearing)


def test_generate_dry_run_prints_the_bearings_fault_orders(tmp_path, capsys):
    from rotorfault.main import main

    out = tmp_path / "never"
    assert main(["generate", str(TINY), "--out", str(out), "--dry-run",
                 "--bearing", "n_balls=8,ball_diameter_mm=6.747,pitch_diameter_mm=28.5"]) == 0
    t = _textbook_orders(8, 6.747, 28.5)
    assert f"BPFO {t['bpfo']:.3f}, BPFI {t['bpfi']:.3f}" in capsys.readouterr().out
    # a failed generate leaves through os._exit (its worker pool): a process of its own
    r = subprocess.run([sys.executable, "-m", "rotorfault", "generate", str(TINY), "--out", str(out),
                        "--bearing", "n_balls=2"], check=False, capture_output=True, text=True)
    assert r.returncode == 2 and "bearing.n_balls = 2 is out of range" in r.stderr and not out.exists()
