"""Shared fixtures. Rig data: found through ROTORFAULT_RIGDATA (default ../shared/rigdata);
tests that need it skip with a reason when it is absent, and fail instead under CI
(ROTORFAULT_REQUIRE_RIGDATA=1, set by .ci/run)."""

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent


@pytest.fixture(autouse=True)
def _repo_cwd(monkeypatch):
    monkeypatch.chdir(REPO)  # configs/... paths in the tests are relative to the repo


@pytest.fixture(scope="session")
def rigdata():
    from rotorfault.datasets.rigdata import ENV, rigdata_root

    old = os.getcwd()
    os.chdir(REPO)
    try:
        root = rigdata_root()
    finally:
        os.chdir(old)
    if not (root / "MANIFEST.json").is_file():
        msg = f"real rig data not found at {root} (set {ENV} to the rigdata folder)"
        if os.environ.get("ROTORFAULT_REQUIRE_RIGDATA") == "1":
            pytest.fail(msg + "; CI requires it")
        pytest.skip(msg)
    return root


def pytest_assertrepr_compare(op, left, right):
    """Folder comparisons (``helpers.files``) report the differing files and shard columns, not
    megabytes of bytes."""
    from helpers import Files, explain_difference

    if op == "==" and isinstance(left, Files) and isinstance(right, Files):
        return explain_difference(left, right)
    return None
