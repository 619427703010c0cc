"""Cost of shard verification (sha256 against the manifest) for `info` and `train`, on a corpus
of 10 000 windows of 4096 samples: with and without verification.

The corpus is written directly in the corpus format (random float32 signals, the synthetic
schema's scalar columns) because only the bytes matter for the cost being measured; pass
``--corpus DIR`` to time an existing corpus instead.

Usage: python benchmarks/bench_verify.py [--corpus DIR] [--windows 10000] [--length 4096]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def write_corpus(out: Path, windows: int, length: int, per_shard: int = 2048) -> None:
    import hashlib

    from rotorfault.generator.storage import (
        MANIFEST,
        WINDOW_ROW_GROUP,
        corpus_manifest,
        json_bytes,
        replace_atomic,
        shard_name,
        table_bytes,
        window_table,
    )

    out.mkdir(parents=True)
    rng = np.random.default_rng(0)
    labels = ["normal", "inner", "outer", "ball"]
    shards, counts = [], {}
    for j, start in enumerate(range(0, windows, per_shard)):
        n = min(per_shard, windows - start)
        lab = [labels[(start + i) // 8 % 4] for i in range(n)]
        for x in lab:
            counts[x] = counts.get(x, 0) + 1
        scalars = {"run_id": [f"run-0-{(start + i) // 8:06d}" for i in range(n)],
                   "window_index": [(start + i) % 8 for i in range(n)], "label": lab, "origin": ["synthetic"] * n,
                   "fs_hz": [25600.0] * n, "rpm": [1800.0] * n, "shaft_hz": [30.0] * n, "ftf_hz": [11.9] * n,
                   "bpfo_hz": [107.4] * n, "bpfi_hz": [162.2] * n, "bsf_hz": [70.6] * n, "load_n": [1000.0] * n,
                   "snr_db": [10.0] * n, "seed": list(range(n)), "units": ["m/s2"] * n}
        data = table_bytes(window_table(scalars, {"b1_housing_y": rng.normal(size=(n, length)).astype(np.float32)}),
                           WINDOW_ROW_GROUP)
        replace_atomic(out / shard_name(j), data)
        shards.append({"file": shard_name(j), "rows": n, "runs": n // 8, "sha256": hashlib.sha256(data).hexdigest()})
    man = corpus_manifest("synthetic", {"note": "bench_verify"}, windows, windows // 8, length, length, 25600.0,
                          ["b1_housing_y"], "m/s2", counts, shards)
    replace_atomic(out / MANIFEST, json_bytes(man))


def timed(cmd: list[str], repeats: int = 3) -> float:
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        r = subprocess.run(cmd, capture_output=True, text=True, check=False)
        if r.returncode:
            raise SystemExit(r.stderr)
        best = min(best, time.perf_counter() - t0)
    return best


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--corpus")
    ap.add_argument("--windows", type=int, default=10000)
    ap.add_argument("--length", type=int, default=4096)
    args = ap.parse_args(argv)
    from rotorfault.datasets.corpus import CorpusDataset
    from rotorfault.generator.storage import read_manifest, verify_shards

    with tempfile.TemporaryDirectory() as d:
        corpus = Path(args.corpus) if args.corpus else Path(d) / "corpus"
        if not args.corpus:
            write_corpus(corpus, args.windows, args.length)
        size = sum(p.stat().st_size for p in corpus.glob("part-*.parquet")) / 1e6
        man = read_manifest(corpus)
        t0 = time.perf_counter()
        verify_shards(corpus, man)
        t_verify = time.perf_counter() - t0
        t0 = time.perf_counter()
        CorpusDataset(corpus, in_memory=True, verify=False)
        t_load = time.perf_counter() - t0
        rf = [sys.executable, "-m", "rotorfault"]
        info_v, info_n = timed(rf + ["info", str(corpus)]), timed(rf + ["info", str(corpus), "--no-verify"])
        tr = [*rf, "train", str(corpus), "--epochs", "1"]
        train_v = timed(tr + ["--out", str(Path(d) / "run_v")], 1)
        train_n = timed(tr + ["--out", str(Path(d) / "run_n"), "--no-verify"], 1)
    print(f"corpus: {man['windows']} windows x {man['window_length']} samples, {size:.0f} MB of shards")
    print(f"verify_shards alone: {t_verify:.2f} s ({size / t_verify:.0f} MB/s); in-memory decode: {t_load:.2f} s")
    print(f"info:  {info_v:.2f} s verified, {info_n:.2f} s with --no-verify (+{info_v - info_n:.2f} s)")
    print(f"train (1 epoch): {train_v:.1f} s verified, {train_n:.1f} s with --no-verify (+{train_v - train_n:.1f} s)")
    print(f"verify_s={t_verify:.3f} info_overhead_s={info_v - info_n:.3f} train_overhead_s={train_v - train_n:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
