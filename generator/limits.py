"""Defaults and valid ranges of the parameter dataclasses, said once.

A parameter's range lives in its field's metadata (``field(default=..., metadata=within(...))``);
the dataclass checks it in ``__post_init__`` (``check_ranges``), and the config parser takes
the default and the range from the same field (``config_spec``), in the user's units, so
that a config error names the key and a limit is never written twice.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import numbers
from dataclasses import dataclass


@dataclass(frozen=True)
class Range:
    """An interval in SI units; ``None`` is unbounded, ``*_open`` excludes the end."""

    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False

    def contains(self, v: float) -> bool:
        if not math.isfinite(v):
            return False
        if self.lo is not None and (v <= self.lo if self.lo_open else v < self.lo):
            return False
        return not (self.hi is not None and (v >= self.hi if self.hi_open else v > self.hi))

    def text(self, scale: float = 1.0, unit: str = "") -> str:
        """The range in units of ``scale`` SI (1e-3 for mm), e.g. ``0-15000 N``, ``> 0 mm``."""
        u = f" {unit}" if unit else ""
        lo = None if self.lo is None else _g(self.lo / scale)
        hi = None if self.hi is None else _g(self.hi / scale)
        if lo is not None and hi is not None:
            if not self.lo_open and not self.hi_open:
                return f"{lo}-{hi}{u}"
            return f"{'(' if self.lo_open else '['}{lo}, {hi}{')' if self.hi_open else ']'}{u}"
        if lo is not None:
            return f"{'>' if self.lo_open else '>='} {lo}{u}"
        if hi is not None:
            return f"{'<' if self.hi_open else '<='} {hi}{u}"
        return "any number"


def is_number(v) -> bool:
    """A real number given as one: an int, a float or a numpy scalar of either, but not a bool
    (which Python counts as an int: ``true`` in a config is not 1) nor a string. NaN and inf
    count; the range checks that follow refuse them where they must."""
    t = type(v)
    if t is float or t is int:  # the common cases without the ABC's slower check (a plan asks ~80 000 times)
        return True
    return isinstance(v, numbers.Real) and not isinstance(v, bool)


def is_whole(v) -> bool:
    """A whole number given as one: an int or a numpy integer, but not a bool, and not ``2.0``."""
    return type(v) is int or (isinstance(v, numbers.Integral) and not isinstance(v, bool))


def _g(x: float) -> str:
    return f"{round(x, 12):.10g}".replace("e+0", "e").replace("e+", "e")


def within(lo=None, hi=None, lo_open=False, hi_open=False, unit: str = "") -> dict:
    """Field metadata for a range (SI); ``unit`` is the SI unit, for messages."""
    return {"range": Range(lo, hi, lo_open, hi_open), "unit": unit}


def check_ranges(obj, prefix: str) -> None:
    """``ValueError`` naming the first field of dataclass ``obj`` outside its range."""
    for name, r, unit in _ranged_fields(type(obj)):
        v = getattr(obj, name)
        if v is not None and not r.contains(v):
            raise ValueError(f"{prefix}.{name} must be {r.text(1.0, unit)}, got {v!r}")


@functools.cache  # a class's fields never change; a corpus plan builds ~9 000 ranged dataclasses
def _ranged_fields(cls) -> tuple[tuple[str, Range, str], ...]:
    """(name, range, SI unit) of each field of ``cls`` that has a range, in field order."""
    return tuple((f.name, f.metadata["range"], f.metadata.get("unit", "")) for f in dataclasses.fields(cls)
                 if f.metadata.get("range") is not None)


@functools.cache  # a class's fields never change; a corpus plan asks for them ~40 000 times
def _field(cls, name: str) -> dataclasses.Field:
    return next(f for f in dataclasses.fields(cls) if f.name == name)


def field_default(cls, name: str):
    """The default of field ``name`` of dataclass ``cls``."""
    f = _field(cls, name)
    if f.default is dataclasses.MISSING:
        raise KeyError(f"{cls.__name__}.{name} has no default")
    return f.default


@functools.cache  # per (class, field, units): once per plan, not once per run; callers unpack it (**)
def config_spec(cls, name: str, scale: float = 1.0, unit: str = "", required: bool = False) -> dict:
    """Keyword arguments for a config getter (``default``, ``check``, ``accepted``) for a
    key that sets field ``name`` of ``cls`` in units of ``scale`` SI (``unit`` names them):
    the default and the range are the field's own. Shared between calls: do not modify it."""
    f = _field(cls, name)
    r = f.metadata.get("range", Range())
    out = {"check": lambda v: r.contains(v * scale), "accepted": r.text(scale, unit or f.metadata.get("unit", ""))}
    if not required and f.default is not dataclasses.MISSING:
        out["default"] = f.default if f.default is None or scale == 1.0 else f.default / scale
    return out
