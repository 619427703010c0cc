"""Corpus throughput: 4096-sample windows at 25.6 kHz on all cores, compile time included.

Generates ``configs/rig_25k6.toml`` (``--windows``, default 10 000) into a fresh
temporary directory, in a fresh process (so numba's cache load and the worker start-up
count), and prints as its last line ``windows_per_s=<x>``. Target: x >= 33.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
CONFIG = os.path.join(HERE, "..", "configs", "rig_25k6.toml")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--windows", type=int, default=10000)
    ap.add_argument("--workers", type=int, default=None)
    args = ap.parse_args()
    out = tempfile.mkdtemp(prefix="rotorfault-bench-")
    try:
        cmd = [sys.executable, "-m", "rotorfault", "generate", CONFIG, "--out", os.path.join(out, "c"),
               "--windows", str(args.windows), "--window-length", "4096", "--fs", "25600", "--no-progress"]
        if args.workers:
            cmd += ["--workers", str(args.workers)]
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True)
        wall = time.perf_counter() - t0
    finally:
        shutil.rmtree(out, ignore_errors=True)
    print(f"{args.windows} windows of 4096 samples at 25.6 kHz on {args.workers or os.cpu_count()} "
          f"workers: {wall:.1f} s")
    print(f"windows_per_s={args.windows / wall:.1f}")


if __name__ == "__main__":
    main()
