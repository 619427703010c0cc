"""Label mappings: from the stored vocabulary to the classes a diagnoser predicts.

Stored labels: ``normal``, ``inner``, ``outer``, ``ball``, ``misalignment`` and their
``+``-joined compounds, plus ``fault`` (a fault of unknown kind, real data only).
"""

from __future__ import annotations

from collections.abc import Callable

from rotorfault.generator.schema import FAULT_PARTS


def full(label: str) -> str:
    """The stored label itself."""
    return label


def location(label: str) -> str:
    """Fault location only: misalignment is ignored (``outer+misalignment`` -> ``outer``,
    ``misalignment`` -> ``normal``)."""
    if label == "fault":
        return "fault"
    parts = [p for p in label.split("+") if p in FAULT_PARTS]
    return "+".join(parts) or "normal"


def binary(label: str) -> str:
    """``normal`` or ``fault``."""
    return "normal" if label == "normal" else "fault"


MAPPINGS: dict[str, Callable[[str], str]] = {"full": full, "location": location, "binary": binary}


def get_mapping(spec: str) -> Callable[[str], str]:
    """A mapping by name (full, location, binary) or as ``from=to,from=to`` pairs
    (labels not listed map to themselves)."""
    if spec in MAPPINGS:
        return MAPPINGS[spec]
    pairs = mapping_pairs(spec)
    return lambda label: pairs.get(label, label)


def mapping_pairs(spec: str) -> dict[str, str]:
    """The ``from -> to`` pairs of a mapping written as ``from=to,from=to`` ({} for a named one);
    an empty side or a label sent to two classes is refused."""
    if not isinstance(spec, str):  # bad input, as the CLI reports it (ValueError)
        raise ValueError(  # noqa: TRY004
            f"label mapping must be one of {', '.join(MAPPINGS)} or from=to pairs (a string), got {spec!r}")
    if spec in MAPPINGS:
        return {}
    pairs: dict[str, str] = {}
    for item in spec.split(","):
        if "=" not in item:
            raise ValueError(f"label mapping {spec!r}: use one of {', '.join(MAPPINGS)} or from=to pairs")
        a, b = (s.strip() for s in item.split("=", 1))
        if not a or not b:
            raise ValueError(f"label mapping {spec!r}: {item.strip()!r} needs a label on both sides of '='")
        if pairs.get(a, b) != b:
            raise ValueError(f"label mapping {spec!r}: {a!r} is mapped to both {pairs[a]!r} and {b!r}")
        pairs[a] = b
    return pairs
