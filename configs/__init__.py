"""Shipped configs: rig presets (rigs/), ready simulations (examples/), corpora."""

from __future__ import annotations

from importlib import resources
from pathlib import Path


def bundled(name: str) -> Path | None:
    """The shipped config of this name (``rig_25k6``, ``rig_25k6.toml``, ``examples/outer``), or None."""
    path = Path(str(resources.files(__name__).joinpath(name if name.endswith(".toml") else name + ".toml")))
    return path if path.is_file() else None
