"""Shipped configs: rig presets (rigs/), ready simulations (examples/), corpora."""

from __future__ import annotations

from importlib import resources
from pathlib import Path


def bundled(name: str) -> Path | None:
    """The shipped config of this name (``rig_25k6``, ``rig_25k6.toml``, ``examples/outer``), or None.
    The path a clone of the repository gives it (``configs/rig_25k6.toml``, as the README writes it)
    names it too, so that the README's commands also run outside a clone."""
    parts = Path(name).parts
    if len(parts) > 1 and parts[0] == "configs":
        name = "/".join(parts[1:])
    path = Path(str(resources.files(__name__).joinpath(name if name.endswith(".toml") else name + ".toml")))
    return path if path.is_file() else None
