"""Peer check against ROSS where it is installed (an optional dev dependency, ``pip install
'.[peer]'``): natural frequencies free-free and on linear bearings, at rest and spinning, and the
unbalance response of every rig preset's rotor agree within 1 % (benchmarks/peer_ross.py)."""

import importlib.util
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parent.parent / "benchmarks"


@pytest.mark.skipif(importlib.util.find_spec("ross") is None,
                    reason="ROSS (ross-rotordynamics) is not installed: pip install '.[peer]'")
def test_every_rig_rotor_agrees_with_ross_within_1_percent(capsys):
    sys.path.insert(0, str(BENCH))
    try:
        import peer_ross
    finally:
        sys.path.remove(str(BENCH))
    assert peer_ross.main(["--tolerance", "0.01"]) == 0, capsys.readouterr().out[-3000:]
