"""The project's own lint configuration (``[tool.ruff]`` in pyproject.toml) holds on the whole tree.

ruff is pinned in the ``test`` extra so that its rule set cannot move under the suite."""

import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent


def test_ruff_is_clean_on_the_whole_tree():
    try:
        import ruff  # noqa: F401 - only whether it is installed
    except ImportError:
        pytest.skip("ruff is not installed (pip install '.[test]' installs it)")
    folders = [str(REPO / d) for d in ("generator", "datasets", "models", "cli", "configs", "tests", "benchmarks")]
    r = subprocess.run([sys.executable, "-m", "ruff", "check", "--output-format", "concise", *folders],
                       capture_output=True, text=True, check=False, cwd=REPO)
    assert r.returncode == 0, r.stdout[-4000:] + r.stderr[-2000:]
