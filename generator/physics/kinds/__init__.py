"""Fault kinds: a registry of the defects a bearing can carry.

Each module of this package defines one kind (``KIND``, a :class:`FaultKind`): its name in
configs, its label part, and how a defect of that kind is packed into the contact kernel's
row (``pack``). The kernel (``contact.ball_states_rotated``) knows two contact geometries
only, a dent in a raceway whose centre turns at a given rate and a spot on a ball, so a new
kind of defect is one module here and changes neither the kernel nor the packing loop.
Pure Python: importing the registry loads no compiled code.
"""

from __future__ import annotations

import importlib
import pkgutil
from collections.abc import Callable
from dataclasses import dataclass

# contact geometries of the kernel (defect column D_KIND)
RACE_OUTER_EDGE = 0  # a dent in a raceway, outer-ring edge geometry (eqs. 22-27)
RACE_INNER_EDGE = 1  # a dent in a raceway, inner-ring edge geometry (eqs. 28-36)
BALL_SPOT = 2  # a spot on one ball, striking both races (flat-defect drop on each)


@dataclass(frozen=True)
class Packed:
    """The kind-specific part of a defect's kernel row (SI)."""

    ring_radius: float  # m: the raceway's radius, or the ball's for a ball spot
    rate: float  # rad/s at which the defect centre (or spot) turns
    half: float  # half-angle (rad) of a race dent, half arc length (m) of a ball spot


@dataclass(frozen=True)
class FaultKind:
    name: str  # the config's ``kind``
    label: str  # its part of a corpus label (``schema.LABEL_PARTS``: a new part is added there)
    geometry: int  # the kernel's contact geometry (RACE_OUTER_EDGE, RACE_INNER_EDGE, BALL_SPOT)
    pack: Callable  # (defect: LocalDefect, bearing: BearingGeometry, omega rad/s) -> Packed
    severity: dict  # corpus sampling defaults (user units, as ``[severity.<name>]`` in a corpus config)
    intermittent: bool = False  # may its contact come and go (``track_fraction`` < 1)?
    on_ball: bool = False  # does it sit on one ball (``ball_index``)?


def _discover() -> dict[str, FaultKind]:
    """Every module's ``KIND``, ordered by contact geometry, then name: the order in which a
    compound fault's defects are packed (and their roughness drawn), so it never depends on
    which modules happen to exist."""
    found = [importlib.import_module(f"{__name__}.{m.name}").KIND for m in pkgutil.iter_modules(__path__)]
    kinds = {}
    for kind in sorted(found, key=lambda k: (k.geometry, k.name)):
        if kind.name in kinds:
            raise RuntimeError(f"fault kind {kind.name!r} is defined twice")
        kinds[kind.name] = kind
    return kinds


KINDS: dict[str, FaultKind] = _discover()
