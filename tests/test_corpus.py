"""Corpus generation: determinism, crash safety, storage contract, config validation."""

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from helpers import cli as _cli
from helpers import files as _files
from rotorfault.generator.config import ConfigError, load_toml
from rotorfault.generator.corpus import CorpusError, generate
from rotorfault.generator.sampling import apply_cli_overrides, plan_corpus

TINY = Path(__file__).parent / "data" / "tiny_corpus.toml"
CONTRACT = ["run_id", "window_index", "label", "origin", "fs_hz", "rpm", "shaft_hz", "ftf_hz", "bpfo_hz",
            "bpfi_hz", "bsf_hz", "load_n", "snr_db", "seed"]


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("ref") / "corpus"
    generate(plan_corpus(load_toml(TINY)), out, workers=1, progress=False)
    return out


def test_same_config_and_seed_is_bit_identical_for_any_worker_count(reference, tmp_path):
    out = tmp_path / "two"
    generate(plan_corpus(load_toml(TINY)), out, workers=2, progress=False)
    assert _files(out) == _files(reference)
    other = tmp_path / "other_seed"
    generate(plan_corpus(apply_cli_overrides(load_toml(TINY), seed=8)), other, workers=2, progress=False)
    assert _files(other)["part-00000.parquet"] != _files(reference)["part-00000.parquet"]


def test_shards_are_the_same_bytes_whatever_order_the_runs_finish_in(reference, tmp_path, monkeypatch):
    """The local pool yields runs as they finish (a long run must not idle the other workers,
    issue 15): a shard's rows are still in plan order, whichever run came back first."""
    from rotorfault.generator import corpus

    real = corpus._run_local

    def last_first(todo, *args, **kwargs):
        done = list(real(todo, *args, **kwargs))
        assert len(done) > 2
        yield from reversed(done)

    monkeypatch.setattr(corpus, "_run_local", last_first)
    generate(plan_corpus(load_toml(TINY)), tmp_path / "reversed", workers=2, progress=False)
    assert _files(tmp_path / "reversed") == _files(reference)


def test_a_pool_started_before_the_plan_gives_the_same_bytes_and_is_killed_when_unused(reference, tmp_path):
    """The command line starts its workers before it plans (their start overlaps the plan's,
    issue 15): the corpus is the same bytes, the pool serves one generate, and a pool that is never
    used (a bad config, a dry run) leaves no process behind."""
    import multiprocessing as mp

    from rotorfault.generator.processes import WorkerPool

    with WorkerPool(2) as pool:
        s = generate(plan_corpus(load_toml(TINY)), tmp_path / "pooled", pool=pool, progress=False)
        assert s.workers == 2 and _files(tmp_path / "pooled") == _files(reference)
        with pytest.raises(RuntimeError, match="already used"):
            generate(plan_corpus(load_toml(TINY)), tmp_path / "again", pool=pool, progress=False)
    with WorkerPool(2) as pool, pytest.raises(ValueError, match="started pool has 2"):
        generate(plan_corpus(load_toml(TINY)), tmp_path / "wrong", workers=1, pool=pool, progress=False)
    with pytest.raises(ConfigError), WorkerPool(2):
        plan_corpus(apply_cli_overrides(load_toml(TINY), classes="normal,cage"))
    deadline = time.monotonic() + 10  # killed at once; the pool's own thread may reap them a moment later
    while time.monotonic() < deadline and any(c.exitcode is None for c in mp.active_children()):
        time.sleep(0.05)
    assert not mp.active_children()
    with pytest.raises(ValueError, match="whole number"):
        WorkerPool(0)


def test_the_summary_says_where_the_time_went(tmp_path):
    s = generate(plan_corpus(load_toml(TINY)), tmp_path / "c", workers=2, progress=False)
    assert set(s.timings) == {"build_s", "setup_s", "kernel_s", "decimate_s", "measure_s", "write_s"}
    assert min(s.timings.values()) >= 0 and s.timings["kernel_s"] > 0
    worker_stages = sum(v for k, v in s.timings.items() if k != "write_s")
    assert worker_stages <= s.wall_s * s.workers  # parts of the workers' time (the client writes meanwhile)
    assert "kernel" in s.text() and "other" in s.text()
    again = generate(plan_corpus(load_toml(TINY)), tmp_path / "c", workers=2, progress=False, resume=True)
    assert again.timings == {} and "time of" not in again.text()  # nothing simulated: no stages


@pytest.mark.skipif(not hasattr(os, "sched_setaffinity"), reason="no CPU affinity on this platform")
def test_default_workers_are_the_cores_this_process_may_use(tmp_path):
    """A container, a Slurm allocation or taskset gives a process fewer cores than the host has
    (os.cpu_count()): generate's default pool must not oversubscribe them."""
    code = ("import os, sys; os.sched_setaffinity(0, {min(os.sched_getaffinity(0))}); "
            "from rotorfault.generator.config import load_toml; "
            "from rotorfault.generator.corpus import generate; "
            "from rotorfault.generator.sampling import plan_corpus; "
            "s = generate(plan_corpus(load_toml(sys.argv[1])), sys.argv[2], progress=False); print(s.workers); "
            "generate(plan_corpus(load_toml(sys.argv[1])), sys.argv[3], workers=2, progress=False)")
    r = subprocess.run([sys.executable, "-c", code, str(TINY), str(tmp_path / "c"), str(tmp_path / "d")], check=False,
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    out = r.stdout.splitlines()
    assert "1" in out  # the default pool: one worker, and no warning
    first = out.index("1")
    assert not any("usable cores" in line for line in out[:first])
    # more workers than that, asked for, are said to share the core (they are no faster)
    assert any(line.startswith("warning: 2 workers on 1 usable cores") for line in out[first:])


def test_schema_and_manifest(reference):
    man = json.loads((reference / "_manifest.json").read_text())
    assert man["schema_version"] == "1" and man["windows"] == 24 and man["origin"] == "synthetic"
    assert man["labels"] == {"inner+misalignment": 8, "normal": 8, "outer": 8}
    assert man["config"]["rig"]["bearing"]["n_balls"] == 9  # resolved, not just a preset name
    rows = 0
    for shard in man["shards"]:
        import hashlib
        p = reference / shard["file"]
        assert hashlib.sha256(p.read_bytes()).hexdigest() == shard["sha256"]
        t = pq.read_table(p)
        assert t.num_rows == shard["rows"]
        rows += t.num_rows
        for c in CONTRACT:
            assert c in t.column_names, c
        ftype = t.schema.field("b1_housing_y").type
        assert ftype.list_size == 1024 and str(ftype.value_type) == "float"
        assert str(ftype).startswith("fixed_size_list")
        assert str(t.schema.field("window_index").type) == "int32"
        assert set(t.column("origin").to_pylist()) == {"synthetic"}
        # a run's windows share run_id and never mix with another run's
        for run in set(t.column("run_id").to_pylist()):
            sel = [i for i, r in enumerate(t.column("run_id").to_pylist()) if r == run]
            assert sorted(t.column("window_index").to_numpy()[sel]) == [0, 1]
            assert len({t.column("label")[i].as_py() for i in sel}) == 1
        assert np.all(t.column("radial_clearance_m").to_numpy() < 2e-5)  # SI, not um
    assert rows == 24


def test_windows_of_a_run_overlap_by_the_hop(reference):
    t = pq.read_table(reference / "part-00000.parquet")
    w0 = np.asarray(t.column("b1_housing_y")[0].as_py())
    w1 = np.asarray(t.column("b1_housing_y")[1].as_py())
    np.testing.assert_array_equal(w0[512:], w1[:512])  # hop 512 of 1024


def test_resume_after_sigkill_gives_the_uninterrupted_corpus(reference, tmp_path):
    out = tmp_path / "killed"
    proc = subprocess.Popen([sys.executable, "-m", "rotorfault", "generate", str(TINY), "--out", str(out),
                             "--workers", "1", "--no-progress"], start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    while time.time() < deadline and not list(out.glob("part-*.parquet")):
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)  # the whole group: the CLI and its worker
    proc.wait()
    assert not (out / "_manifest.json").exists()
    shards = list(out.glob("part-*.parquet"))
    assert 1 <= len(shards) < 6
    r = _cli("generate", str(TINY), "--out", str(out), "--no-progress")
    assert r.returncode != 0 and "--resume" in r.stderr  # refuses to silently mix
    r = _cli("generate", str(TINY), "--out", str(out), "--resume", "--workers", "2", "--no-progress")
    assert r.returncode == 0, r.stderr
    assert "kept from an earlier run" in r.stdout
    assert _files(out) == _files(reference)


def test_existing_corpus_of_another_config_is_never_overwritten(reference, tmp_path):
    out = tmp_path / "c"
    generate(plan_corpus(load_toml(TINY)), out, workers=1, progress=False)
    before = _files(out)
    r = _cli("generate", str(TINY), "--out", str(out), "--seed", "9", "--no-progress")
    assert r.returncode != 0 and "not empty" in r.stderr
    r = _cli("generate", str(TINY), "--out", str(out), "--seed", "9", "--resume", "--no-progress")
    assert r.returncode != 0 and "another config" in r.stderr
    assert _files(out) == before
    (tmp_path / "foreign").mkdir()
    (tmp_path / "foreign" / "notes.txt").write_text("mine")
    with pytest.raises(CorpusError, match="not part of a rotorfault corpus"):
        generate(plan_corpus(load_toml(TINY)), tmp_path / "foreign", overwrite=True, progress=False)
    assert (tmp_path / "foreign" / "notes.txt").read_text() == "mine"


@pytest.mark.parametrize("mutate, message", [
    (lambda c: c.update(colour="red"), "unknown key colour"),
    (lambda c: c["operating"].update(rpm="fast"), "operating.rpm must be a number"),
    (lambda c: c["operating"].update(rpm=[1800, 1700]), "range min 1800.0 > max 1700.0"),
    (lambda c: (c["window"].update(length=4096), c["operating"].update(duration_s=0.2)),
     "longer than the run"),
    (lambda c: c.update(classes=["normal", "cage"]), "classes: unknown label 'cage'"),
    (lambda c: c.update(rig="no_such_rig"), "neither a preset"),
    (lambda c: c["measurement"].update(channels=["b3_housing_y"]), "measurement.channels"),
    (lambda c: c["randomise"].update(housing_mass_kg=[-1, 2]), "housing"),
    (lambda c: c.update(windows=2), "too few"),
    (lambda c: c["measurement"].update(other_source_order=[0.0, 5.0]), "measurement.other_source_order = [0.0, 5.0]"),
    (lambda c: c["measurement"].update(other_source_modulation=[0.0, 1.5]), "other_source_modulation must be in [0, 1]"),
    (lambda c: c["measurement"].update(quiet_share=1.5), "measurement.quiet_share = 1.5"),
    (lambda c: c["measurement"].update(quiet_share=[0.1, 0.2]), "measurement.quiet_share = [0.1, 0.2]"),
    (lambda c: c["measurement"].update(quiet_share=True), "measurement.quiet_share = True"),
])
def test_bad_config_stops_before_any_output(tmp_path, mutate, message):
    import tomllib
    cfg = tomllib.loads(TINY.read_text())
    mutate(cfg)
    with pytest.raises(ConfigError, match=message.replace("[", r"\[").replace("(", r"\(")):
        plan_corpus(cfg)


def test_cli_bad_config_exits_nonzero_and_writes_nothing(tmp_path):
    out = tmp_path / "never"
    r = _cli("generate", str(TINY), "--out", str(out), "--rpm", "1800:1700")
    assert r.returncode == 2 and "--rpm" in r.stderr
    r = _cli("generate", str(TINY), "--out", str(out), "--classes", "normal,cage")
    assert r.returncode == 2 and "cage" in r.stderr
    r = _cli("generate", str(TINY), "--out", str(out), "--window-length", "0")
    assert r.returncode == 2
    assert not out.exists()


def test_info_and_plot(reference, tmp_path):
    r = _cli("info", str(reference))
    assert r.returncode == 0, r.stderr
    assert "24 windows" in r.stdout and "outer" in r.stdout and "rpm" in r.stdout
    r = _cli("plot", str(reference), "--out", str(tmp_path / "png"))
    assert r.returncode == 0, r.stderr
    pngs = sorted(p.name for p in (tmp_path / "png").glob("*.png"))
    assert pngs == ["inner_misalignment.png", "normal.png", "outer.png"]
    assert (tmp_path / "png" / "outer.png").read_bytes()[:4] == b"\x89PNG"


def test_a_diverging_run_is_retried_then_reported_with_its_configuration(tmp_path):
    from dataclasses import replace

    import tomllib
    from rotorfault.generator.corpus import simulate_run

    plan = plan_corpus(tomllib.loads(TINY.read_text()))
    run = plan.runs[1]
    # an unreachable Newton tolerance makes every integration fail, at both steps
    bad = replace(run, spec=replace(run.spec, solver=replace(run.spec.solver, newton_tol=1e-40)))
    res = simulate_run(bad)
    assert "error" in res and run.run_id in res["error"] and "diverged twice" in res["error"]
    bad_plan = replace(plan, runs=(bad,) + plan.runs[1:])
    with pytest.raises(CorpusError, match=r"diverged twice.*configuration: rig=cwru_6205.*seed"):
        generate(bad_plan, tmp_path / "c", workers=1, progress=False)
    assert not (tmp_path / "c" / "_manifest.json").exists()


def test_a_corpus_folder_opens_as_one_parquet_dataset_and_old_corpora_still_read(reference, tmp_path):
    """The manifest and card carry names Parquet readers skip; a corpus written before the rename
    (``manifest.json``) still reads, and rewriting it leaves only the new names."""
    import shutil

    import pandas as pd
    import pyarrow.dataset as pads
    from rotorfault.datasets.corpus import CorpusDataset

    assert len(pd.read_parquet(reference)) == 24
    assert pq.read_table(reference).num_rows == 24
    assert pads.dataset(reference, format="parquet").count_rows() == 24
    old = tmp_path / "old"
    shutil.copytree(reference, old)
    (old / "_manifest.json").rename(old / "manifest.json")
    (old / "_README.md").unlink()
    assert len(CorpusDataset(old)) == 24
    r = _cli("info", str(old))
    assert r.returncode == 0 and "24 windows" in r.stdout, r.stderr
    r = _cli("generate", str(TINY), "--out", str(old), "--no-progress")
    assert r.returncode != 0 and "--overwrite" in r.stderr  # recognised as a complete corpus of this config
    r = _cli("generate", str(TINY), "--out", str(old), "--overwrite", "--no-progress")
    assert r.returncode == 0, r.stderr
    assert not (old / "manifest.json").exists() and (old / "_manifest.json").exists()
    assert _files(old) == _files(reference)


def test_dataset_card_has_a_front_matter_in_the_hub_format(reference):
    import yaml

    card = (reference / "_README.md").read_text()
    assert card.startswith("---\n")
    meta = yaml.safe_load(card.split("---\n")[1])
    names = [f["name"] for f in meta["dataset_info"]["features"]]
    assert names == pq.read_schema(next(reference.glob("part-*.parquet"))).names  # every column, in order
    assert meta["dataset_info"]["splits"][0]["num_examples"] == 24 and meta["size_categories"] == ["n<1K"]
    assert meta["configs"][0]["data_files"][0]["path"] == "part-*.parquet"
    assert "| outer | 8 |" in card and "rf.load_corpus" in card


def test_resume_records_a_shard_that_was_renamed_into_place_just_before_the_kill(reference, tmp_path):
    """The kill can land between a shard's rename and the plan's update: resume must keep the shard,
    record its checksum and end with the plan (and corpus) of an uninterrupted run. This race made
    the SIGKILL test above fail now and then (the plan lacked one checksum)."""
    import shutil

    cut = tmp_path / "cut"
    shutil.copytree(reference, cut)
    (cut / "_manifest.json").unlink()
    (cut / "_README.md").unlink()
    plan = json.loads((cut / ".rotorfault-plan.json").read_text())
    names = sorted(plan["shards"])
    plan["shards"].pop(names[2])  # on disk, whole, but its checksum never recorded
    for n in names[3:]:  # not written yet
        plan["shards"].pop(n)
        (cut / n).unlink()
    (cut / ".rotorfault-plan.json").write_text(json.dumps(plan))
    generate(plan_corpus(load_toml(TINY)), cut, workers=1, resume=True, progress=False)
    assert _files(cut) == _files(reference)


def test_export_hub_lays_out_a_card_beside_the_data_and_stays_a_corpus(reference, tmp_path):
    """Issue 14: the Hub wants README.md beside the data, with a header naming the data files and
    every column (a partial feature list makes its loader refuse the files); folder-level Parquet
    readers must not meet the card. The export gives both, and refuses a corrupt shard or a
    folder in use."""
    import pandas as pd
    import yaml
    from rotorfault.datasets.corpus import CorpusDataset

    dest = tmp_path / "hub"
    r = _cli("export-hub", str(reference), str(dest))
    assert r.returncode == 0, r.stderr
    meta = yaml.safe_load((dest / "README.md").read_text().split("---\n")[1])
    assert meta["configs"][0]["data_files"][0]["path"] == "data/part-*.parquet"
    assert sorted(p.name for p in dest.iterdir()) == ["README.md", "_manifest.json", "data"]
    shards = sorted(p.name for p in reference.glob("part-*.parquet"))
    assert sorted(p.name for p in (dest / "data").iterdir()) == shards  # nothing but Parquet there
    schema = pq.read_schema(dest / "data" / shards[0])
    assert [f["name"] for f in meta["dataset_info"]["features"]] == schema.names
    assert len(pd.read_parquet(dest / "data")) == 24
    assert len(CorpusDataset(dest, verify=True)) == 24
    assert all((dest / "data" / n).read_bytes() == (reference / n).read_bytes() for n in shards)
    again = tmp_path / "again"  # a hub layout exported again (its manifest lists data/part-*): the same layout
    r = _cli("export-hub", str(dest), str(again))
    assert r.returncode == 0, r.stderr
    assert sorted(p.name for p in (again / "data").iterdir()) == shards
    assert json.loads((again / "_manifest.json").read_text())["shards"] == json.loads(
        (dest / "_manifest.json").read_text())["shards"]

    busy = tmp_path / "busy"
    busy.mkdir()
    (busy / "notes.txt").write_text("mine")
    r = _cli("export-hub", str(reference), str(busy))
    assert r.returncode != 0 and "not an empty folder" in r.stderr
    assert [p.name for p in busy.iterdir()] == ["notes.txt"]

    bad = tmp_path / "bad"
    bad.mkdir()
    for p in reference.iterdir():
        (bad / p.name).write_bytes(p.read_bytes())
    raw = bytearray((bad / shards[0]).read_bytes())
    raw[len(raw) // 2] ^= 0xFF
    (bad / shards[0]).write_bytes(bytes(raw))
    r = _cli("export-hub", str(bad), str(tmp_path / "out"))
    assert r.returncode != 0 and shards[0] in r.stderr and "checksum" in r.stderr
    assert not (tmp_path / "out").exists()


def test_the_hub_loader_reads_an_exported_corpus(reference, tmp_path):
    """Where Hugging Face ``datasets`` is installed: ``load_dataset(folder)`` on an export and
    ``load_dataset("parquet", data_files=...)`` on a corpus read every window."""
    import importlib

    repo = Path(__file__).resolve().parent.parent  # its datasets/ folder would shadow the package here
    saved = list(sys.path)
    found = sys.modules.pop("datasets", None)
    try:
        sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != repo]
        hf = importlib.import_module("datasets")
    except ImportError:
        pytest.skip("Hugging Face datasets is not installed (optional)")
    finally:
        sys.path[:] = saved
        if found is not None:
            sys.modules["datasets"] = found
    dest = tmp_path / "hub"
    assert _cli("export-hub", str(reference), str(dest)).returncode == 0
    a = hf.load_dataset(str(dest), cache_dir=str(tmp_path / "cache"))["train"]
    b = hf.load_dataset("parquet", data_files=str(reference / "part-*.parquet"), cache_dir=str(tmp_path / "c2"))["train"]
    assert a.num_rows == b.num_rows == 24 and a[3]["run_id"] == b[3]["run_id"]


def test_extra_spalls_come_from_their_own_stream_on_the_first_spalls_bearing():
    import tomllib
    from rotorfault.generator.spec import parameter_columns

    base = tomllib.loads(TINY.read_text())
    base.update(windows=80, classes=["normal", "outer", "inner+outer"])
    spalled = {**base, "severity": {"outer": {"spalls": [2, 3]}, "inner": {"spalls": 3}}}
    one = {**base, "severity": {"outer": {"spalls": 1}}}
    plain, more = plan_corpus(base), plan_corpus(spalled)
    # a fixed single spall draws nothing: the plan is the one without the key
    assert [r.spec for r in plan_corpus(one).runs] == [r.spec for r in plain.runs]
    counts = set()
    for a, b in zip(plain.runs, more.runs):
        # every other draw of every run is as it was: speeds, loads, rig, measurement chain, seeds
        # (repr: a NaN, e.g. an SNR cap that is off, equals itself there)
        assert repr((a.measurement, a.params, a.seed, a.noise_seed)) == repr((b.measurement, b.params, b.seed,
                                                                               b.noise_seed))
        assert (a.spec.rig, a.spec.operating, a.spec.solver) == (b.spec.rig, b.spec.operating, b.spec.solver)
        assert (a.spec.faults.tilts, a.spec.faults.misalignment) == (b.spec.faults.tilts, b.spec.faults.misalignment)
        for kind in ("outer", "inner"):
            first = [d for d in a.spec.faults.defects if d.kind == kind]
            spalls = [d for d in b.spec.faults.defects if d.kind == kind]
            assert spalls[:1] == first  # the first spall of each kind is the one drawn before
            if first:
                assert {d.bearing for d in spalls} == {first[0].bearing}
                assert all(0.2e-3 <= d.length <= 2.5e-3 for d in spalls)  # the kind's severity range
                n = len(spalls)
                assert n == 3 if kind == "inner" else n in (2, 3)
                assert parameter_columns(b.spec)[f"{kind}_defect_count"] == n
                counts.add((kind, n))
        assert b.spec.faults.label == a.spec.faults.label
    assert {("outer", 2), ("outer", 3), ("inner", 3)} <= counts
    for bad in (0, 9, 2.5, "3", [3, 2]):
        with pytest.raises(ConfigError, match="severity.outer.spalls must be a whole number of spalls in 1-8"):
            plan_corpus({**base, "severity": {"outer": {"spalls": bad}}})


def test_a_corpus_client_imports_no_numba_and_a_worker_no_pyarrow():
    """generate's client imports the corpus writer and plans while its workers start, and every
    worker imports the simulation afresh (spawn): both on the critical path of a corpus (issue 15).
    torch (the learning side), scipy.signal / scipy.linalg (a second of import, for one filter
    design and one eigh), scipy.fft (0.2 s, for one FFT length) and numba (0.4 s: the compiled
    kernels are the workers', apart from the parameters the plan holds) stay out of the client;
    torch and pyarrow (the client's Parquet writing) out of the workers."""
    import subprocess
    import sys

    code = ("import sys, rotorfault as rf, rotorfault.generator.corpus\n"
            "rf.plan('rig_25k6', windows=16)\n"
            "print(sorted(m for m in ('torch', 'scipy.signal', 'scipy.linalg', 'scipy.fft', 'pandas', 'numba') "
            "if m in sys.modules))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert r.stdout.strip() == "[]", r.stdout + r.stderr
    # nor while it writes the shards: pyarrow's pa.array imports pandas on its first call (0.3-0.6 s of
    # the client's CPU taken from the workers), so the writer builds its columns on their buffers
    code = ("import sys, tempfile, rotorfault as rf\n"
            f"plan = rf.plan({str(TINY)!r})\n"
            "with tempfile.TemporaryDirectory() as d:\n"
            "    rf.generate(plan, d + '/c', workers=1, progress=False)\n"
            "print(sorted(m for m in ('torch', 'scipy.signal', 'scipy.linalg', 'pandas', 'numba') if m in sys.modules))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert r.stdout.strip() == "[]", r.stdout + r.stderr
    # and a worker (what it imports at its start and for a run) needs neither torch nor the client's
    # Parquet writing: pyarrow's import (0.2 s) stays out of every worker's start, and scipy.fft's
    # (0.2 s: the noise floor's inverse FFT is numpy's, the same pocketfft)
    code = ("import sys, rotorfault as rf\n"
            "from rotorfault.generator.run import simulate_run, worker_init\n"
            "worker_init()\n"
            "res = simulate_run(rf.plan('rig_25k6', windows=16, window_length=1024).runs[0])\n"
            "assert 'channels' in res, res\n"
            "print(sorted(m for m in ('torch', 'pyarrow', 'pandas', 'scipy.signal', 'scipy.fft') if m in sys.modules))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert r.stdout.strip() == "[]", r.stdout + r.stderr


def test_each_run_records_its_defect_angle_and_load_direction():
    """Where an outer-race defect sits against the static load (in, beside or opposite the load zone)
    decides how hard the balls strike it: both angles are columns, in SI, as drawn."""
    import math

    from rotorfault.generator.config import load_toml
    from rotorfault.generator.sampling import plan_corpus
    from rotorfault.generator.spec import parameter_columns

    plan = plan_corpus(load_toml(Path(__file__).parent / "data" / "tiny_corpus.toml"))
    for r in plan.runs:
        cols = parameter_columns(r.spec)
        assert cols["load_angle_rad"] == r.spec.operating.radial_load_angle
        outer = [d for d in r.spec.faults.defects if d.kind == "outer"]
        assert cols["outer_defect_angle_rad"] == (outer[0].angle if outer else 0.0)
        assert -math.pi <= cols["outer_defect_angle_rad"] <= math.pi
    assert any(r.label == "outer" for r in plan.runs)


def test_another_parts_line_is_drawn_last_and_leaves_every_other_draw_as_it_was():
    """The lone envelope line of another rotating part (measurement.other_source_modulation) is
    drawn after everything else of a run, so a config that turns it on keeps every other draw, and
    one that leaves it off plans exactly as before; its order lies in the range asked for."""
    import tomllib
    cfg = tomllib.loads(TINY.read_text())
    base = plan_corpus(cfg)
    cfg["measurement"]["other_source_modulation"] = [0.05, 0.2]
    cfg["measurement"]["other_source_order"] = [2.0, 3.0]
    on = plan_corpus(cfg)
    for a, b in zip(base.runs, on.runs):
        assert a.measurement.other_source_modulation == 0 and a.measurement.other_source_hz == 0
        assert 0.05 <= b.measurement.other_source_modulation <= 0.2
        order = b.measurement.other_source_hz / b.measurement.shaft_hz
        assert 2.0 <= order <= 3.0 and b.params["other_source_order"] == pytest.approx(order)
        kept = {k: v for k, v in b.params.items() if not k.startswith("other_source")}
        assert json.dumps(kept, sort_keys=True) == json.dumps(a.params, sort_keys=True)  # NaN == NaN here
        assert b.spec == a.spec and (b.seed, b.noise_seed) == (a.seed, a.noise_seed)
    cfg["measurement"]["other_source_modulation"] = 0.0
    off = plan_corpus(cfg)
    assert json.dumps([r.params for r in off.runs]) == json.dumps([r.params for r in base.runs])
    assert [r.measurement for r in off.runs] == [r.measurement for r in base.runs]


def test_a_quiet_machine_has_no_envelope_line_of_its_own_and_every_other_draw_as_it_was():
    """measurement.quiet_share: that share of the runs (binomially) draws every envelope line of the
    machine's own (shaft-rate modulation, shaft harmonics, rub absolute and relative, a sound bearing's ball-pass line,
    2x-4x, another part's line) as 0 and keeps every other value the run draws without it; the
    others are the runs without it, and a config without it plans exactly as before."""
    import tomllib
    from rotorfault.generator.sampling import QUIET
    cfg = tomllib.loads(TINY.read_text())
    cfg["windows"] = 2400
    cfg["measurement"].update(noise_modulation=[0.1, 0.6], shaft_harmonics_ms2=[0.01, 0.1],
                              rub_impacts_ms2=[0.01, 0.1], ball_pass_modulation=[0.05, 0.2],
                              modulation_harmonics=[0.05, 0.2], other_source_modulation=[0.05, 0.2],
                              rub_relative=[0.1, 1.0])
    base = plan_corpus(cfg)
    cfg["measurement"]["quiet_share"] = 0.25
    on = plan_corpus(cfg)
    quiet = np.array([r.params["quiet"] for r in on.runs])
    n = len(quiet)
    assert n >= 300 and abs(quiet.mean() - 0.25) < 4 * math.sqrt(0.25 * 0.75 / n)  # binomial, 4 sigma
    for a, b, q in zip(base.runs, on.runs, quiet):
        for field in QUIET:
            assert (getattr(b.measurement, field) == 0) == bool(q), field
            if not q:
                assert getattr(b.measurement, field) == getattr(a.measurement, field)
        if not q:
            kept = {k: v for k, v in b.params.items() if k != "quiet"}
            assert json.dumps(kept, sort_keys=True) == json.dumps(a.params, sort_keys=True)
        assert b.measurement.noise_rms == a.measurement.noise_rms and b.measurement.snr_db == a.measurement.snr_db
        assert b.spec == a.spec and (b.seed, b.noise_seed) == (a.seed, a.noise_seed)
    cfg["measurement"]["quiet_share"] = 0.0
    off = plan_corpus(cfg)
    assert json.dumps([r.params for r in off.runs]) == json.dumps([r.params for r in base.runs])
    assert [r.measurement for r in off.runs] == [r.measurement for r in base.runs]


def test_the_writers_columns_are_what_pyarrow_would_infer():
    """The shard writer builds its columns on their buffers (no pandas import); every kind of value a
    corpus holds comes out as ``pa.array`` makes it (type and values), and the rest goes to ``pa.array``."""
    import pyarrow as pa
    from rotorfault.generator.storage import _arrow

    cases = [["run-0", "run-1", "ünï"], [1, 2, 3], [1, 2.5, float("nan")], [0.1, -3.0],
             [True, False], ["a", None], [1, None], [], [2 ** 40, -1], [np.float32(1.5)],
             np.arange(4, dtype=np.int32), np.linspace(0, 1, 5, dtype=np.float32), np.arange(3, dtype=np.int16),
             np.array([True, False])]
    def plain(a):  # NaN as a marker (NaN != NaN), nulls as None
        return [("nan" if isinstance(v, float) and math.isnan(v) else v) for v in a.to_pylist()]

    for values in cases:
        got, want = _arrow(values), pa.array(values)
        assert got.type == want.type and got.null_count == want.null_count, (values, got.type, want.type)
        assert plain(got) == plain(want), values
