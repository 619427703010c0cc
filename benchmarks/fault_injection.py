"""Fault injection on tiny corpora: kills, corruption, bad input, foreign folders, concurrent
writers, dead workers and Ctrl-C. Every case is counted; the last line is

    kills_survived=K/K corruptions_detected=C/C bad_inputs_refused=B/B foreign_files_deleted=0 hangs=0

Usage: python benchmarks/fault_injection.py [--kills 10] [--worker-kills 20] [--ctrl-c 50]
       [--flips 20] [--seed 0]   (about 10-15 min on 2 cores with the defaults)
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from rotorfault.generator.storage import manifest_path

REPO = Path(__file__).resolve().parent.parent
TINY = REPO / "tests" / "data" / "tiny_corpus.toml"
CONFIGS = sorted((REPO / "configs").glob("*.toml")) + sorted((REPO / "configs" / "examples").glob("*.toml"))
HANG_S = 60  # a command that has not ended this long after its fault is a hang


def cli(*args, timeout=HANG_S * 3, **kw):
    return subprocess.run([sys.executable, "-m", "rotorfault", *args], capture_output=True, text=True, check=False,
                          timeout=timeout, **kw)


def popen_generate(out: Path, *extra):
    return subprocess.Popen([sys.executable, "-m", "rotorfault", "generate", str(TINY), "--out", str(out),
                             "--workers", "2", "--no-progress", *extra], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)


def files(d: Path) -> dict:
    return {p.name: p.read_bytes() for p in sorted(d.iterdir()) if not p.name.startswith(".rotorfault-plan")}


def workers_of(proc) -> list[int]:
    kids = subprocess.run(["pgrep", "-P", str(proc.pid)], capture_output=True, text=True,
                          check=False).stdout.split()
    out = []
    for k in kids:
        try:
            if "spawn_main" in Path(f"/proc/{k}/cmdline").read_text(errors="ignore"):
                out.append(int(k))
        except OSError:
            pass
    return out


class Tally:
    def __init__(self):
        self.counts = {}
        self.hangs = 0
        self.foreign_deleted = 0
        self.failures = []

    def add(self, kind: str, ok: bool, what: str):
        good, total = self.counts.get(kind, (0, 0))
        self.counts[kind] = (good + int(ok), total + 1)
        if not ok:
            self.failures.append(f"{kind}: {what}")
            print(f"  FAILED {kind}: {what}", flush=True)

    def wait(self, proc, what: str) -> tuple[str, str] | None:
        try:
            return proc.communicate(timeout=HANG_S)
        except subprocess.TimeoutExpired:
            self.hangs += 1
            self.failures.append(f"hang: {what}")
            os.killpg(proc.pid, signal.SIGKILL)
            proc.communicate()
            return None


def sigkill_points(t: Tally, rng: random.Random, ref: Path, work: Path, n: int):
    """SIGKILL the whole generate at a random moment; --resume must give the reference corpus."""
    for i in range(n):
        out = work / f"kill{i}"
        proc = popen_generate(out)
        time.sleep(rng.uniform(0.5, 6.0))
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        r = cli("generate", str(TINY), "--out", str(out), "--resume", "--workers", "2", "--no-progress") \
            if out.exists() and any(out.iterdir()) else cli("generate", str(TINY), "--out", str(out), "--workers",
                                                            "2", "--no-progress")
        t.add("kills", r.returncode == 0 and files(out) == files(ref), f"SIGKILL point {i}: {r.stderr[-300:]}")
        shutil.rmtree(out, ignore_errors=True)


def worker_kills(t: Tally, rng: random.Random, ref: Path, work: Path, n: int):
    """SIGKILL one pool worker; generate must end within seconds naming --resume, and resume complete."""
    for i in range(n):
        out = work / f"wkill{i}"
        proc = popen_generate(out)
        t0, killed = time.monotonic(), False
        delay = rng.uniform(0.0, 3.0)
        while time.monotonic() - t0 < HANG_S and proc.poll() is None:
            ws = workers_of(proc)
            if ws and time.monotonic() - t0 > delay:
                os.kill(rng.choice(ws), signal.SIGKILL)
                killed = True
                break
            time.sleep(0.05)
        t1 = time.monotonic()
        res = t.wait(proc, f"worker kill {i}")
        if res is None:
            continue
        quick = time.monotonic() - t1 < 15
        said = proc.returncode == 0 or "--resume" in res[1]
        r = cli("generate", str(TINY), "--out", str(out), "--resume", "--workers", "2", "--no-progress")
        t.add("kills", quick and said and r.returncode == 0 and files(out) == files(ref),
              f"worker kill {i} (killed={killed}, rc={proc.returncode}): {res[1][-300:]} / {r.stderr[-200:]}")
        shutil.rmtree(out, ignore_errors=True)


def ctrl_c(t: Tally, rng: random.Random, ref: Path, work: Path, n: int):
    """SIGINT to the process group (a terminal's Ctrl-C): stop within 2 s, one line naming --resume,
    only complete shards left."""
    for i in range(n):
        out = work / f"int{i}"
        proc = popen_generate(out)
        time.sleep(rng.uniform(0.2, 5.0))
        os.killpg(proc.pid, signal.SIGINT)
        t0 = time.monotonic()
        res = t.wait(proc, f"ctrl-c {i}")
        if res is None:
            continue
        dt = time.monotonic() - t0
        tmp_left = [p.name for p in out.iterdir() if ".tmp-" in p.name] if out.exists() else []
        # rc -2: the signal came while the interpreter was still starting, before any of our
        # code ran: nothing was written and there is nothing to continue
        # or it came after generate had finished, while the interpreter was shutting down (the corpus
        # is complete: the resume check below must still find the reference)
        unborn = proc.returncode == -signal.SIGINT and (not out.exists() or manifest_path(out).exists())
        ok = dt < 2.0 and not tmp_left and "Traceback" not in res[1] and (
            proc.returncode == 0 or unborn or (proc.returncode == 130 and "--resume" in res[1]))
        r = cli("generate", str(TINY), "--out", str(out), "--resume", "--workers", "2", "--no-progress") \
            if out.exists() and any(out.iterdir()) else None
        ok = ok and (r is None or (r.returncode == 0 and files(out) == files(ref)))
        t.add("kills", ok, f"ctrl-c {i}: {dt:.2f} s rc={proc.returncode} tmp={tmp_left} {res[1][-300:]}")
        shutil.rmtree(out, ignore_errors=True)


def corruptions(t: Tally, rng: random.Random, ref: Path, work: Path, n: int):
    """Random bit flips and truncations of shards, a wrong manifest checksum: every reader refuses,
    --resume repairs to the reference."""
    from rotorfault.datasets.corpus import CorpusDataset
    from rotorfault.generator.storage import CorpusIntegrityError

    shards = sorted(p.name for p in ref.glob("part-*.parquet"))
    for i in range(n):
        out = work / f"flip{i}"
        shutil.copytree(ref, out)
        f = out / rng.choice(shards)
        data = bytearray(f.read_bytes())
        kind = ["flip", "truncate", "manifest"][i % 3]
        if kind == "flip":
            pos = rng.randrange(len(data))
            data[pos] ^= 1 << rng.randrange(8)
            f.write_bytes(bytes(data))
        elif kind == "truncate":
            f.write_bytes(bytes(data[:rng.randrange(len(data))]))
        else:
            man = json.loads(manifest_path(out).read_text())
            man["shards"][rng.randrange(len(man["shards"]))]["sha256"] = "0" * 64
            manifest_path(out).write_text(json.dumps(man))
        try:
            CorpusDataset(out)
            detected = False
        except CorpusIntegrityError:
            detected = True
        r = cli("info", str(out))
        detected = detected and r.returncode != 0 and "Traceback" not in r.stderr
        if kind != "manifest":
            r = cli("generate", str(TINY), "--out", str(out), "--resume", "--workers", "2", "--no-progress")
            detected = detected and r.returncode == 0 and files(out) == files(ref)
        t.add("corruptions", detected, f"{kind} of {f.name}")
        shutil.rmtree(out, ignore_errors=True)


def numeric_paths(obj, path=()):
    if isinstance(obj, bool):
        return
    if isinstance(obj, (int, float)):
        yield path
    elif isinstance(obj, dict):
        for k, v in obj.items():
            yield from numeric_paths(v, path + (k,))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield from numeric_paths(v, path + (i,))


def bad_inputs(t: Tally, work: Path):
    """NaN and inf in every numeric key of every shipped config: refused, naming the key."""
    from rotorfault.generator.config import ConfigError, load_toml, parse_simulation, resolve_config
    from rotorfault.generator.sampling import plan_corpus

    for cfg in CONFIGS:
        base = load_toml(cfg)
        is_corpus = "classes" in base
        data = base if is_corpus else resolve_config(cfg)
        for p in numeric_paths(data):
            for bad in (float("nan"), float("inf"), float("-inf")):
                c = copy.deepcopy(data)
                node = c
                for k in p[:-1]:
                    node = node[k]
                node[p[-1]] = bad
                key = ".".join(str(k) for k in p)
                try:
                    plan_corpus(c, cfg.parent) if is_corpus else parse_simulation(c)
                    ok = False
                except ConfigError as exc:
                    ok = "NaN and infinity" in str(exc) and str(p[-1]) in str(exc)
                t.add("bad_inputs", ok, f"{cfg.name}: {key} = {bad}")
    cases = [("generate", str(TINY), "--out", str(work / "b1"), "--rpm", "1700:inf"),
             ("generate", str(TINY), "--out", str(work / "b2"), "--fs", "nan"),
             ("generate", str(TINY), "--out", str(work / "b3"), "--windows", "100000000"),
             ("simulate", "configs/examples/outer.toml", "--out", str(work / "b4.parquet"), "--set", "operating.rpm=inf"),
             ("simulate", "configs/examples/outer.toml", "--out", str(work / "b5.parquet"), "--set", "defects.9.depth_mm=1")]
    for args in cases:
        r = cli(*args, cwd=REPO)
        t.add("bad_inputs", r.returncode == 2 and "Traceback" not in r.stderr, " ".join(args[:1] + args[-2:]))
    import numpy as np

    np.save(work / "a.npy", np.random.default_rng(0).normal(size=5000))
    for field in ("rpm = inf", "fs_hz = inf", "rpm = nan", "load_n = nan"):
        base = {"rpm": "rpm = 1797", "fs_hz": "fs_hz = 12000", "load_n": "load_n = 0"}
        base[field.split()[0]] = field
        (work / "m.toml").write_text("[defaults]\n" + "\n".join(base.values()) + '\nbearing = "cwru_6205"\n'
                                     '[[recording]]\npath = "a.npy"\nlabel = "normal"\n')
        r = cli("import-rig", str(work / "m.toml"), "--out", str(work / "bi"), "--window", "1024")
        t.add("bad_inputs", r.returncode == 2 and not (work / "bi").exists(), f"import-rig {field}")


def foreign(t: Tally, ref: Path, work: Path):
    """Every writer pointed (with --overwrite where it has one) at folders that are not ours."""
    def user_folder(name, extra=()):
        d = work / name
        d.mkdir()
        for n in ("thesis.txt", "part-00099.parquet", ".x.tmp-notes", "config.json", *extra):
            (d / n).write_bytes(b"users own bytes")
        return d

    run = work / "run"
    cli("train", str(ref), "--out", str(run), "--epochs", "1")
    cases = {
        "generate": lambda d: ("generate", str(TINY), "--out", str(d), "--overwrite", "--no-progress"),
        "generate-resume": lambda d: ("generate", str(TINY), "--out", str(d), "--resume", "--no-progress"),
        "import-rig": lambda d: ("import-rig", str(work / "m_ok.toml"), "--out", str(d), "--overwrite"),
        "train": lambda d: ("train", str(ref), "--out", str(d), "--epochs", "1"),
        "plot": lambda d: ("plot", str(ref), "--out", str(d)),
        "evaluate": lambda d: ("evaluate", str(run), str(ref), "--out", str(d / "config.json")),
        "simulate": lambda d: ("simulate", "configs/examples/outer.toml", "--out", str(d / "part-00099.parquet"),
                               "--duration", "0.1"),
    }
    import numpy as np

    np.save(work / "ok.npy", np.random.default_rng(0).normal(size=5000))
    (work / "m_ok.toml").write_text('[defaults]\nfs_hz = 12000\nrpm = 1797\nbearing = "cwru_6205"\n'
                                    '[[recording]]\npath = "ok.npy"\nlabel = "normal"\n')
    for name, make in cases.items():
        d = user_folder(f"user_{name}")
        before = {p.name: p.read_bytes() for p in d.iterdir()}
        r = cli(*make(d), cwd=REPO)
        after = {p.name: p.read_bytes() for p in d.iterdir()}
        lost = [n for n in before if after.get(n) != before[n]]
        t.foreign_deleted += len(lost)
        t.add("bad_inputs", r.returncode != 0 and not lost, f"{name} onto a user's folder")
    # the folder that holds the raw recordings and the rig manifest itself
    raw = work / "rawrec"
    raw.mkdir()
    shutil.copy(work / "ok.npy", raw / "ok.npy")
    (raw / "m.toml").write_text((work / "m_ok.toml").read_text())
    before = {p.name: p.read_bytes() for p in raw.iterdir()}
    r = cli("import-rig", str(raw / "m.toml"), "--out", str(raw), "--overwrite")
    lost = [n for n, b in before.items() if not (raw / n).exists() or (raw / n).read_bytes() != b]
    t.foreign_deleted += len(lost)
    t.add("bad_inputs", r.returncode != 0 and not lost, "import-rig onto its own recordings folder")


def concurrent(t: Tally, rng: random.Random, ref: Path, work: Path, n: int = 5):
    """A second generate (plain, --overwrite, --resume) while one writes the same folder: refused at once,
    the first finishes with the reference corpus."""
    for i in range(n):
        out = work / f"conc{i}"
        first = popen_generate(out)
        t0 = time.monotonic()
        while not (out / ".rotorfault-plan.json").exists() and time.monotonic() - t0 < HANG_S:
            time.sleep(0.05)
        flag = ["--overwrite", "--resume", "--overwrite"][i % 3]
        r = cli("generate", str(TINY), "--out", str(out), flag, "--seed", str(100 + i), "--no-progress")
        res = t.wait(first, f"concurrent {i}")
        ok = res is not None and first.returncode == 0 and r.returncode != 0 and \
            "another rotorfault process" in r.stderr and files(out) == files(ref)
        t.add("bad_inputs", ok, f"concurrent writer {i} ({flag}): {r.stderr[-200:]}")
        shutil.rmtree(out, ignore_errors=True)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--kills", type=int, default=10, help="random SIGKILL points of a whole generate (default 10)")
    ap.add_argument("--worker-kills", type=int, default=20, help="one worker killed, this many times (default 20)")
    ap.add_argument("--ctrl-c", type=int, default=50, help="Ctrl-C at random moments (default 50)")
    ap.add_argument("--flips", type=int, default=21, help="bit flips, truncations, wrong checksums (default 21)")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    rng = random.Random(args.seed)
    t = Tally()
    t_start = time.monotonic()
    with tempfile.TemporaryDirectory() as d:
        work = Path(d)
        ref = work / "reference"
        r = cli("generate", str(TINY), "--out", str(ref), "--workers", "2", "--no-progress")
        if r.returncode:
            print(r.stderr)
            return 1
        steps = [("bad inputs", lambda: bad_inputs(t, work)), ("foreign folders", lambda: foreign(t, ref, work)),
                 ("corruptions", lambda: corruptions(t, rng, ref, work, args.flips)),
                 ("concurrent writers", lambda: concurrent(t, rng, ref, work)),
                 ("SIGKILL points", lambda: sigkill_points(t, rng, ref, work, args.kills)),
                 ("worker kills", lambda: worker_kills(t, rng, ref, work, args.worker_kills)),
                 ("Ctrl-C", lambda: ctrl_c(t, rng, ref, work, args.ctrl_c))]
        for name, step in steps:
            t0 = time.monotonic()
            step()
            print(f"{name}: done in {time.monotonic() - t0:.0f} s; so far {t.counts}", flush=True)
    print(f"total {time.monotonic() - t_start:.0f} s; failures: {len(t.failures)}")
    for f in t.failures:
        print("  " + f)
    k, c, b = (t.counts.get(x, (0, 0)) for x in ("kills", "corruptions", "bad_inputs"))
    print(f"kills_survived={k[0]}/{k[1]} corruptions_detected={c[0]}/{c[1]} bad_inputs_refused={b[0]}/{b[1]} "
          f"foreign_files_deleted={t.foreign_deleted} hangs={t.hangs}")
    return 0 if not t.failures and not t.hangs else 1


if __name__ == "__main__":
    raise SystemExit(main())
