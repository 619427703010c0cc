"""Dask backend: the same bytes as the local backend, even when a worker dies mid-run."""

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pyarrow.dataset as pads
import pytest
from helpers import files as _files
from rotorfault.generator.config import load_toml
from rotorfault.generator.corpus import generate
from rotorfault.generator.sampling import apply_cli_overrides, plan_corpus

distributed = pytest.importorskip("distributed", reason="the dask extra (pip install 'rotorfault[dask]')")
TINY = Path(__file__).parent / "data" / "tiny_corpus.toml"


def _plan(windows=24):
    return plan_corpus(apply_cli_overrides(load_toml(TINY), windows=windows))


@pytest.fixture(scope="module")
def cluster():
    env = {v: "1" for v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")}
    old = {k: os.environ.get(k) for k in env}
    os.environ.update(env)
    c = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None)
    yield c
    c.close()
    for k, v in old.items():
        os.environ.pop(k) if v is None else os.environ.__setitem__(k, v)


def test_local_cluster_gives_the_local_corpus(cluster, tmp_path):
    generate(_plan(), tmp_path / "local", workers=2, progress=False)
    generate(_plan(), tmp_path / "dask", backend="dask", scheduler=cluster.scheduler_address, progress=False)
    assert _files(tmp_path / "dask") == _files(tmp_path / "local")
    # readable as a Parquet dataset without rotorfault
    data = pads.dataset(sorted(str(p) for p in (tmp_path / "dask").glob("part-*.parquet")), format="parquet")
    t = data.to_table(columns=["run_id", "label", "rpm"])
    assert t.num_rows == 24 and set(t.column("label").to_pylist()) == {"normal", "outer", "inner+misalignment"}


def test_a_worker_killed_mid_run_still_yields_the_identical_corpus(cluster, tmp_path):
    plan = _plan(windows=48)
    generate(plan, tmp_path / "local", workers=2, progress=False)
    client = distributed.Client(cluster.scheduler_address)
    pids = list(client.run(os.getpid).values())
    client.close()
    out = tmp_path / "dask"

    def kill_one():
        deadline = time.time() + 60
        while time.time() < deadline and not list(out.glob("part-*.parquet")):
            time.sleep(0.02)
        os.kill(pids[0], signal.SIGKILL)  # the nanny restarts it; Dask reschedules its run

    killer = threading.Thread(target=kill_one)
    killer.start()
    generate(plan, out, backend="dask", scheduler=cluster.scheduler_address, progress=False)
    killer.join()
    assert _files(out) == _files(tmp_path / "local")


def test_fsspec_url_output(tmp_path):
    import fsspec

    generate(_plan(), "memory://rotorfault-test/corpus", workers=2, progress=False)
    fs = fsspec.filesystem("memory")
    names = sorted(p.rsplit("/", 1)[-1] for p in fs.ls("/rotorfault-test/corpus", detail=False))
    assert "_manifest.json" in names and "part-00000.parquet" in names
    generate(_plan(), tmp_path / "local", workers=2, progress=False)
    assert fs.cat_file("/rotorfault-test/corpus/part-00000.parquet") == (tmp_path / "local" / "part-00000.parquet").read_bytes()


def test_cli_dask_backend_prints_summary(tmp_path):
    r = subprocess.run([sys.executable, "-m", "rotorfault", "generate", str(TINY), "--out", str(tmp_path / "c"),
                        "--backend", "dask", "--workers", "2", "--no-progress"], capture_output=True, text=True,
                       check=False)
    assert r.returncode == 0, r.stderr
    assert "24 windows" in r.stdout


def test_local_backend_does_not_import_dask(tmp_path):
    code = ("import sys; from rotorfault.generator.config import load_toml; "
            "from rotorfault.generator.corpus import generate; from rotorfault.generator.sampling import plan_corpus\n"
            "if __name__ == '__main__':\n"
            f"    generate(plan_corpus(load_toml({str(TINY)!r})), {str(tmp_path / 'c')!r}, workers=1, progress=False)\n"
            "    print('dask' in sys.modules, 'distributed' in sys.modules)")
    script = tmp_path / "s.py"
    script.write_text(code)
    r = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, check=True)
    assert r.stdout.strip().splitlines()[-1] == "False False"


def test_an_unreachable_scheduler_leaves_nothing_a_rerun_must_resume(tmp_path):
    """A failure before the first shard (here, no scheduler) had left the plan file behind, so the
    folder read as an unfinished corpus and a plain rerun was refused."""
    import dask

    out = tmp_path / "c"
    with dask.config.set({"distributed.comm.timeouts.connect": "1s"}), pytest.raises(OSError, match="connect"):
        generate(_plan(), out, backend="dask", scheduler="tcp://127.0.0.1:1", progress=False)
    assert not out.exists() or not any(out.iterdir())
    generate(_plan(), out, workers=2, progress=False)  # neither resume nor overwrite needed
    assert (out / "_manifest.json").is_file()
