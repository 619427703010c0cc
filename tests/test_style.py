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


def test_every_package_folder_is_installed():
    """A package folder missing from pyproject's ``packages`` works from the source tree (editable
    install) and fails on a user's ``pip install .``: every folder with an ``__init__.py`` under
    the mapped folders must be listed."""
    import tomllib

    repo = Path(__file__).resolve().parent.parent
    tool = tomllib.loads((repo / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed = set(tool["packages"])
    for name, folder in tool["package-dir"].items():
        for init in (repo / folder).rglob("__init__.py"):
            rel = init.parent.relative_to(repo / folder)
            pkg = ".".join([name, *rel.parts]) if rel.parts else name
            assert pkg in listed, f"{init.parent} ({pkg}) is not in pyproject's packages: pip install . would drop it"
