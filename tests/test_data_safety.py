"""Data safety, each class of case in small form: foreign folders are never touched, replacing
swaps only a complete result, one writer at a time, corruption is detected and repaired,
non-finite or absurd input is refused naming the key, workers that die or Ctrl-C never hang."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from helpers import cli as _cli
from helpers import files as _files
from rotorfault.generator.config import ConfigError, load_toml
from rotorfault.generator.corpus import CorpusError, generate
from rotorfault.generator.output import output_lock
from rotorfault.generator.sampling import apply_cli_overrides, plan_corpus
from rotorfault.generator.storage import CorpusIntegrityError

TINY = Path(__file__).parent / "data" / "tiny_corpus.toml"


@pytest.fixture(scope="module")
def corpus(tmp_path_factory):
    out = tmp_path_factory.mktemp("safe") / "corpus"
    generate(plan_corpus(load_toml(TINY)), out, workers=2, progress=False)
    return out


def _copy(src: Path, dst: Path) -> Path:
    dst.mkdir()
    for p in src.iterdir():
        (dst / p.name).write_bytes(p.read_bytes())
    return dst


def test_overwrite_never_deletes_foreign_files(tmp_path):
    docs = tmp_path / "docs"
    docs.mkdir()
    (docs / "thesis.txt").write_text("mine")
    (docs / "part-00099.parquet").write_bytes(b"not ours")
    (docs / ".x.tmp-notes").write_text("mine too")
    before = _files(docs)
    with pytest.raises(CorpusError, match="not part of a rotorfault corpus"):
        generate(plan_corpus(load_toml(TINY)), docs, overwrite=True, progress=False)
    r = _cli("import-rig", str(TINY), "--out", str(docs), "--overwrite")
    assert r.returncode != 0
    assert _files(docs) == before


def test_import_rig_overwrite_refuses_the_folder_holding_the_recordings(tmp_path):
    raw = tmp_path / "raw"
    raw.mkdir()
    np.save(raw / "a.npy", np.random.default_rng(0).normal(size=20000))
    (raw / "m.toml").write_text('[defaults]\nfs_hz = 12000\nrpm = 1797\nbearing = "cwru_6205"\n'
                                '[[recording]]\npath = "a.npy"\nlabel = "normal"\n')
    before = _files(raw)
    r = _cli("import-rig", str(raw / "m.toml"), "--out", str(raw), "--overwrite", "--window", "1024")
    assert r.returncode == 2 and "not part of a rotorfault corpus" in r.stderr
    assert _files(raw) == before
    # a relative manifest path from outside its folder
    r = _cli("import-rig", os.path.relpath(raw / "m.toml"), "--out", str(tmp_path / "real"), "--window", "1024")
    assert r.returncode == 0, r.stderr
    first = _files(tmp_path / "real")
    r = _cli("import-rig", str(raw / "m.toml"), "--out", str(tmp_path / "real"), "--window", "2048", "--overwrite")
    assert r.returncode == 0, r.stderr
    assert _files(tmp_path / "real") != first and not list(tmp_path.glob(".real.*-*"))


def test_overwrite_replaces_only_when_the_new_corpus_is_complete(corpus, tmp_path):
    out = _copy(corpus, tmp_path / "c")
    before = _files(out)
    # the new corpus fails part-way (a worker is killed): the old one is still there, whole
    proc = subprocess.Popen([sys.executable, "-m", "rotorfault", "generate", str(TINY), "--out", str(out),
                             "--overwrite", "--seed", "9", "--workers", "2", "--no-progress"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _kill_a_worker(proc)
    t0 = time.monotonic()
    _, err = proc.communicate(timeout=60)
    assert time.monotonic() - t0 < 30
    assert proc.returncode != 0 and "--resume" in err
    assert _files(out) == before
    generate(plan_corpus(apply_cli_overrides(load_toml(TINY), seed=9)), out, overwrite=True, progress=False)
    man = json.loads((out / "_manifest.json").read_text())
    assert man["config"]["seed"] == 9 and set(os.listdir(out)) <= {s["file"] for s in man["shards"]} | {
        "_manifest.json", ".rotorfault-plan.json", "_README.md"}


def _kill_a_worker(proc, timeout=60):
    """SIGKILL one pool worker of ``proc`` once it has started (the workers are its children)."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        kids = subprocess.run(["pgrep", "-P", str(proc.pid)], capture_output=True, text=True,
                              check=False).stdout.split()
        workers = [k for k in kids if "spawn_main" in Path(f"/proc/{k}/cmdline").read_text(errors="ignore")] \
            if kids else []
        if len(workers) >= 1:
            time.sleep(0.5)
            os.kill(int(workers[-1]), signal.SIGKILL)
            return
        time.sleep(0.1)
    raise AssertionError("no worker appeared")


def test_a_second_writer_refuses_at_once(tmp_path):
    out = tmp_path / "c"
    with output_lock(out), pytest.raises(CorpusError, match="being written by another rotorfault process"):
        generate(plan_corpus(load_toml(TINY)), out, progress=False)
    assert not out.exists()


def test_train_and_evaluate_never_replace_a_users_files(corpus, tmp_path):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "config.json").write_text('{"my": "settings"}')
    r = _cli("train", str(corpus), "--out", str(mine), "--epochs", "1")
    assert r.returncode == 2 and "not part of a rotorfault training run" in r.stderr
    assert (mine / "config.json").read_text() == '{"my": "settings"}'
    run = tmp_path / "run"
    assert _cli("train", str(corpus), "--out", str(run), "--epochs", "1").returncode == 0
    model = (run / "model.pt").read_bytes()
    r = _cli("evaluate", str(run), str(corpus), "--out", str(run / "model.pt"))
    assert r.returncode == 2 and (run / "model.pt").read_bytes() == model
    (tmp_path / "notes.json").write_text('{"a": 1}')
    r = _cli("evaluate", str(run), str(corpus), "--out", str(tmp_path / "notes.json"))
    assert r.returncode == 2 and "not an evaluation report of ours" in r.stderr
    assert _cli("evaluate", str(run), str(corpus), "--out", str(tmp_path / "rep.json")).returncode == 0
    assert _cli("evaluate", str(run), str(corpus), "--out", str(tmp_path / "rep.json")).returncode == 0
    # a second training run into the same folder is refused (a trained model is not lost to a repeated
    # command, as generate keeps a corpus), and replaces the first as a whole with --overwrite
    r = _cli("train", str(corpus), "--out", str(run), "--epochs", "1", "--seed", "3")
    assert r.returncode == 2 and "holds a training run already" in r.stderr and "--overwrite" in r.stderr
    assert (run / "model.pt").read_bytes() == model
    assert _cli("train", str(corpus), "--out", str(run), "--epochs", "1", "--seed", "3", "--overwrite").returncode == 0
    assert json.loads((run / "config.json").read_text())["seed"] == 3


def test_signatures_and_make_manifest_never_replace_a_users_files(rigdata, tmp_path):
    (tmp_path / "notes.json").write_text('{"a": 1}')
    (tmp_path / "notes.toml").write_text("my = 'manifest'\n")
    r = _cli("make-manifest", "mfpt", str(rigdata / "MFPT"), "--out", str(tmp_path / "notes.toml"))
    assert r.returncode == 2 and "not a manifest written by make-manifest" in r.stderr
    assert (tmp_path / "notes.toml").read_text() == "my = 'manifest'\n"
    man = tmp_path / "mfpt.toml"
    assert _cli("make-manifest", "mfpt", str(rigdata / "MFPT"), "--out", str(man)).returncode == 0
    assert _cli("make-manifest", "mfpt", str(rigdata / "MFPT"), "--out", str(man)).returncode == 0  # its own: replaced
    assert _cli("import-rig", str(man), "--out", str(tmp_path / "real"), "--window", "16384").returncode == 0
    r = _cli("signatures", str(tmp_path / "real"), "--out", str(tmp_path / "notes.json"))
    assert r.returncode == 2 and "not a signatures report of ours" in r.stderr
    assert (tmp_path / "notes.json").read_text() == '{"a": 1}'
    for extra in ([], ["--per-window"]):  # a report of ours, of either kind, is replaced
        assert _cli("signatures", str(tmp_path / "real"), "--out", str(tmp_path / "sig.json"), *extra).returncode == 0


def test_no_corpus_is_written_inside_another(corpus, tmp_path):
    """A corpus opens as one Parquet data set, which reads every Parquet file below its folder: a
    corpus (or an export) written inside another would be read as its rows."""
    outer = _copy(corpus, tmp_path / "outer")
    before = _files(outer)
    r = _cli("generate", str(TINY), "--out", str(outer / "inner"), "--no-progress")
    assert r.returncode != 0 and f"lies inside the corpus {outer}" in r.stderr
    r = _cli("export-hub", str(outer), str(outer / "hub"))
    assert r.returncode != 0 and "lies inside the corpus" in r.stderr
    np.save(tmp_path / "x.npy", np.random.default_rng(0).standard_normal(8192))
    (tmp_path / "m.toml").write_text('[defaults]\nfs_hz = 12000\nbearing = "cwru_6205"\nrpm = 1750\n'
                                     '[[recording]]\npath = "x.npy"\nlabel = "normal"\n')
    r = _cli("import-rig", str(tmp_path / "m.toml"), "--out", str(outer / "real"), "--window", "2048")
    assert r.returncode != 0 and "lies inside the corpus" in r.stderr
    for target in (outer / "part-00000.parquet", outer / "record.parquet"):  # a shard had been replaced
        r = _cli("simulate", "configs/examples/outer.toml", "--out", str(target), "--duration", "0.05")
        assert r.returncode == 2 and "would count the record as its own rows" in r.stderr, r.stderr
    assert _files(outer) == before  # not a file added, not even a lock
    shard = tmp_path / "shard.parquet"  # a corpus shard outside its corpus is not a record either
    shard.write_bytes((outer / "part-00000.parquet").read_bytes())
    r = _cli("simulate", "configs/examples/outer.toml", "--out", str(shard), "--duration", "0.05")
    assert r.returncode == 2 and "not a rotorfault record" in r.stderr
    assert shard.read_bytes() == (outer / "part-00000.parquet").read_bytes()
    assert _cli("import-rig", str(tmp_path / "m.toml"), "--out", str(tmp_path / "real"), "--window", "2048",
                "--speed", "exact").returncode == 0  # beside it is fine


def test_bit_flip_is_detected_by_every_reader_and_repaired_by_resume(corpus, tmp_path):
    out = _copy(corpus, tmp_path / "c")
    shard = out / "part-00001.parquet"
    data = bytearray(shard.read_bytes())
    data[len(data) // 3] ^= 0x10
    shard.write_bytes(bytes(data))
    from rotorfault.datasets.corpus import CorpusDataset

    with pytest.raises(CorpusIntegrityError, match="part-00001.parquet: checksum differs"):
        CorpusDataset(out)
    r = _cli("info", str(out))
    assert r.returncode == 2 and "part-00001.parquet" in r.stderr and "--resume" in r.stderr
    r = _cli("train", str(out), "--out", str(tmp_path / "run"), "--epochs", "1")
    assert r.returncode == 2 and "checksum" in r.stderr and not (tmp_path / "run").exists()
    r = _cli("generate", str(TINY), "--out", str(out), "--resume", "--no-progress")
    assert r.returncode == 0, r.stderr
    assert _files(out) == _files(corpus)  # the corrupt shard was simulated again, identically


def test_undecodable_parquet_is_one_clear_error(corpus, tmp_path):
    out = _copy(corpus, tmp_path / "c")
    man = json.loads((out / "_manifest.json").read_text())
    shard = out / "part-00000.parquet"
    data = shard.read_bytes()
    shard.write_bytes(data[:4] + b"\xff" * 60 + data[64:])  # the first page header damaged
    for s in man["shards"]:
        s.pop("sha256")  # even without checksums
    (out / "_manifest.json").write_text(json.dumps(man))
    for cmd in (["info", str(out)], ["train", str(out), "--out", str(tmp_path / "r"), "--epochs", "1"]):
        r = _cli(*cmd)
        assert r.returncode == 2 and "part-00000.parquet" in r.stderr and "Traceback" not in r.stderr, r.stderr


@pytest.mark.parametrize("name", ["../victim.parquet", "/etc/passwd", "data/../../victim.parquet", "", None])
def test_a_manifest_naming_files_outside_its_corpus_is_refused(corpus, tmp_path, name):
    out = _copy(corpus, tmp_path / "c")
    (tmp_path / "victim.parquet").write_bytes((out / "part-00000.parquet").read_bytes())
    man = json.loads((out / "_manifest.json").read_text())
    man["shards"][0]["file"] = name
    (out / "_manifest.json").write_text(json.dumps(man))
    r = _cli("info", str(out))
    assert r.returncode == 2 and "not a file inside the corpus folder" in r.stderr, r.stderr


@pytest.mark.parametrize("section, key, value", [
    ("measurement", "sensor_gain", float("nan")), ("measurement", "sensor_gain", float("inf")),
    ("measurement", "noise_rms_ms2", float("nan")), ("measurement", "line_amplitude_ms2", [float("nan")] * 2),
    ("operating", "rpm", [1700, float("inf")]), ("randomise", "radial_clearance_um", {"min": 0, "max": float("nan")}),
])
def test_non_finite_config_values_are_refused_naming_the_key(section, key, value):
    c = load_toml(TINY)
    c[section][key] = value
    with pytest.raises(ConfigError, match=f"{section}.{key}.*NaN and infinity"):
        plan_corpus(c)


@pytest.mark.parametrize("args, key", [([], "operating.torque_nm"), (["--rpm", "1700:inf"], "--rpm"),
                                       (["--fs", "inf"], "measurement.fs_hz")])
def test_non_finite_cli_and_toml_input_is_refused(tmp_path, args, key):
    cfg = tmp_path / "c.toml"
    cfg.write_text(TINY.read_text().replace("[operating]\n", "[operating]\ntorque_nm = nan\n" if not args
                                            else "[operating]\n"))
    r = _cli("generate", str(cfg), "--out", str(tmp_path / "o"), *args, "--no-progress")
    assert r.returncode == 2 and key in r.stderr and "Traceback" not in r.stderr, r.stderr
    assert not (tmp_path / "o").exists()


def test_simulate_set_and_import_rig_refuse_non_finite(tmp_path):
    r = _cli("simulate", "configs/examples/outer.toml", "--out", str(tmp_path / "r.parquet"),
             "--set", "operating.rpm=inf")
    assert r.returncode == 2 and "operating.rpm" in r.stderr
    r = _cli("simulate", "configs/examples/outer.toml", "--out", str(tmp_path / "r.parquet"),
             "--set", "defects.7.depth_mm=0.1")
    assert r.returncode == 2 and "index 7 is out of range" in r.stderr and "Traceback" not in r.stderr
    np.save(tmp_path / "a.npy", np.random.default_rng(0).normal(size=5000))
    for field in ("rpm = inf", "fs_hz = inf", "load_n = nan"):
        base = {"rpm": "rpm = 1797", "fs_hz": "fs_hz = 12000", "load_n": "load_n = 0"}
        base[field.split()[0]] = field
        (tmp_path / "m.toml").write_text("[defaults]\n" + "\n".join(base.values()) + '\nbearing = "cwru_6205"\n'
                                         '[[recording]]\npath = "a.npy"\nlabel = "normal"\n')
        r = _cli("import-rig", str(tmp_path / "m.toml"), "--out", str(tmp_path / "o"), "--window", "1024")
        assert r.returncode == 2 and field.split()[0] in r.stderr and not (tmp_path / "o").exists(), r.stderr


def test_absurd_plans_are_refused_with_the_estimate_and_nyquist_is_warned(tmp_path):
    c = load_toml(TINY)
    with pytest.raises(ConfigError, match="at most"):
        plan_corpus(apply_cli_overrides(c, windows=100_000_000))
    big = apply_cli_overrides(c, window_length=2**20)
    big["window"].update(per_run=100, hop=2**20)
    with pytest.raises(ConfigError, match="GiB in a worker"):
        plan_corpus(big)
    plan = plan_corpus(apply_cli_overrides(c, rpm="30000", fs=1000))
    assert plan.warnings and "BPFI" in plan.warnings[0]
    assert not plan_corpus(c).warnings
    # one record too long for this machine: the estimate, not a MemoryError traceback
    r = _cli("simulate", "configs/examples/outer.toml", "--out", str(tmp_path / "r.parquet"), "--duration", "1e6")
    assert r.returncode == 2 and "GiB available: a shorter measurement.duration_s" in r.stderr
    assert "Traceback" not in r.stderr and not (tmp_path / "r.parquet").exists()


@pytest.mark.parametrize("overrides, said", [
    ({"load_n": "-5:10"}, r"operating.load_n = \[-5.0, 10.0\] reaches outside what a run accepts \(0-15000 N\)"),
    ({"rpm": "0:600"}, r"operating.rpm = \[0.0, 600.0\] reaches outside .*1-100000 rpm"),
    ({"classes": "normal,inner,normal"}, "'normal' is listed twice"),
    ({"classes": "inner+outer,outer+inner"}, r"'outer\+inner' is 'inner\+outer' again"),
])
def test_ranges_a_run_cannot_take_and_repeated_classes_are_refused_before_any_draw(overrides, said):
    # a negative load range had surfaced as a negative unbalance drawn from it; a repeated class was merged
    with pytest.raises(ConfigError, match=said):
        plan_corpus(apply_cli_overrides(load_toml(TINY), **overrides))


def test_train_stops_on_non_finite_inputs(corpus, tmp_path):
    out = _copy(corpus, tmp_path / "c")
    man = json.loads((out / "_manifest.json").read_text())
    f = out / man["shards"][0]["file"]
    t = pq.read_table(f)
    ch = man["channels"][0]
    x = np.stack(t.column(ch).to_numpy(zero_copy_only=False)).astype(np.float32)
    x[0, 10] = np.nan
    col = pa.FixedSizeListArray.from_arrays(pa.array(x.reshape(-1)), x.shape[1])
    t = t.set_column(t.schema.get_field_index(ch), ch, col).replace_schema_metadata(t.schema.metadata)
    pq.write_table(t, f, compression="zstd", row_group_size=64)
    man["shards"][0].pop("sha256")
    (out / "_manifest.json").write_text(json.dumps(man))
    r = _cli("train", str(out), "--out", str(tmp_path / "run"), "--epochs", "1")
    assert r.returncode == 2 and "non-finite" in r.stderr and not (tmp_path / "run").exists()


def test_worker_death_ends_generate_within_seconds_and_resume_continues(corpus, tmp_path):
    out = tmp_path / "c"
    proc = subprocess.Popen([sys.executable, "-m", "rotorfault", "generate", str(TINY), "--out", str(out),
                             "--workers", "2", "--no-progress"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    _kill_a_worker(proc)
    t0 = time.monotonic()
    _, err = proc.communicate(timeout=60)
    assert time.monotonic() - t0 < 20
    assert proc.returncode == 1 and "worker process died" in err and "--resume" in err
    r = _cli("generate", str(TINY), "--out", str(out), "--resume", "--no-progress", "--workers", "2")
    assert r.returncode == 0, r.stderr
    assert _files(out) == _files(corpus)


def test_ctrl_c_stops_within_two_seconds_and_says_how_to_continue(tmp_path):
    out = tmp_path / "c"
    proc = subprocess.Popen([sys.executable, "-m", "rotorfault", "generate", str(TINY), "--out", str(out),
                             "--workers", "2", "--no-progress"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    t0 = time.monotonic()
    while not (out / ".rotorfault-plan.json").exists() and time.monotonic() - t0 < 60:
        time.sleep(0.05)
    time.sleep(1.5)
    os.killpg(proc.pid, signal.SIGINT)  # what a terminal sends: the whole process group
    t0 = time.monotonic()
    _, err = proc.communicate(timeout=30)
    assert time.monotonic() - t0 < 2.5
    if proc.returncode == 0 or (proc.returncode == -signal.SIGINT and (out / "_manifest.json").exists()):
        return  # finished before the signal (or it came during the interpreter's exit): nothing to check
    assert proc.returncode == 130 and "--resume" in err and "Traceback" not in err, err
    leftovers = [p.name for p in out.iterdir() if ".tmp-" in p.name]
    assert not leftovers
    r = _cli("generate", str(TINY), "--out", str(out), "--resume", "--no-progress")
    assert r.returncode == 0, r.stderr


SCRIPT = """
from rotorfault.generator.config import load_toml
from rotorfault.generator.corpus import generate
from rotorfault.generator.sampling import plan_corpus
s = generate(plan_corpus(load_toml({tiny!r})), {out!r}, workers=2, progress=False)
print("windows", s.windows)
"""


def test_generate_from_a_script_without_main_guard_and_from_stdin(tmp_path):
    script = tmp_path / "noguard.py"
    script.write_text(SCRIPT.format(tiny=str(TINY), out=str(tmp_path / "a")))
    r = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=120, check=False)
    assert r.returncode == 0 and r.stdout.count("windows 24") == 1, r.stderr[-2000:]
    r = subprocess.run([sys.executable, "-"], input=SCRIPT.format(tiny=str(TINY), out=str(tmp_path / "b")),
                       capture_output=True, text=True, timeout=120, check=False)
    assert r.returncode == 0 and "windows 24" in r.stdout, r.stderr[-2000:]
    assert _files(tmp_path / "a") == _files(tmp_path / "b")


def test_operating_system_errors_are_one_line_naming_the_path(tmp_path):
    f = tmp_path / "afile"
    f.write_text("x")
    r = _cli("generate", str(TINY), "--out", str(f), "--no-progress")
    assert r.returncode != 0 and str(f) in r.stderr and "Traceback" not in r.stderr
    r = _cli("generate", str(TINY), "--out", str(f / "sub"), "--no-progress")
    assert r.returncode != 0 and "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    r = _cli("--debug", "generate", str(TINY), "--out", str(f / "sub"), "--no-progress")
    assert "Traceback" in r.stderr


def test_true_is_not_a_number_wherever_a_number_is_read():
    """One rule for every number read from a config, a manifest or an API argument: an int, a
    float or a numpy scalar of either, never a bool (Python counts True as 1). A shaft's element
    diameters given as a list had taken `true` for a 1 mm element; a numpy integer from a dict
    config leaves the parser as a plain int (JSON and the plan file take it)."""
    from rotorfault.generator.config import (
        ConfigError,
        parse_simulation,
        resolve_config,
        resolve_rig,
        rig_from,
    )
    from rotorfault.generator.limits import is_number, is_whole

    assert [is_number(v) for v in (1, 2.5, np.float32(1.5), np.int64(3), float("nan"))] == [True] * 5
    assert not any(is_number(v) for v in (True, np.bool_(True), "1", None, 1 + 2j, [1]))
    assert [is_whole(v) for v in (1, np.int64(3), np.uint8(2))] == [True] * 3
    assert not any(is_whole(v) for v in (2.0, True, "2", np.float64(2)))
    rig = resolve_rig("cwru_6205")
    n = rig["shaft"]["n_elements"]
    rig["shaft"]["diameter_mm"] = [25.0] * (n - 1) + [True]
    with pytest.raises(ConfigError, match="diameter_mm"):
        rig_from(rig)
    rig["shaft"]["diameter_mm"] = [25.0] * n
    rig["shaft"]["n_elements"] = np.int64(n)
    rig["shaft"]["bearing_nodes"] = [np.int64(b) for b in rig["shaft"]["bearing_nodes"]]
    assert all(type(b) is int for b in rig_from(rig).rotor.bearing_nodes)
    assert len(rig_from(rig).rotor.elements) == n
    cfg = resolve_config(Path(__file__).parent.parent / "configs" / "examples" / "outer.toml")
    cfg["seed"] = np.int64(4)
    assert type(parse_simulation(cfg)[1]) is int and json.dumps(parse_simulation(cfg)[1]) == "4"
