"""Helpers shared by the tests that drive the CLI and compare corpus folders byte for byte."""

import subprocess
import sys
from pathlib import Path


def cli(*args, **kw):
    """``python -m rotorfault ARGS`` in a subprocess, output captured as text."""
    return subprocess.run([sys.executable, "-m", "rotorfault", *args], capture_output=True, text=True,
                          check=False, **kw)


def files(d: Path) -> dict:
    """Every file of folder ``d`` by name, with its bytes."""
    return {p.name: p.read_bytes() for p in sorted(d.iterdir())}
