"""The label vocabulary that every corpus shares, synthetic and imported alike.

A label is ``normal``, or fault parts joined by ``+`` in the canonical order below
(``inner+outer``, never ``outer+inner``); real data may also say ``fault`` (a fault of
unknown kind). ``canonical_label`` is the one place a label is checked and ordered.
"""

from __future__ import annotations

from collections.abc import Iterable

LABEL_PARTS = ("inner", "outer", "ball", "misalignment")  # canonical order of the parts
FAULT_PARTS = ("inner", "outer", "ball")  # the bearing-fault locations among them
NORMAL = "normal"
UNKNOWN_FAULT = "fault"  # real recordings whose fault kind is not known
UNITS = ("m/s2", "g")  # of every stored signal: the sensor chain writes them, import-rig converts to them


def canonical_label(label: str | Iterable[str], allow_unknown: bool = False) -> str:
    """The canonical form of ``label`` (a string, or an iterable of parts; no parts is
    ``normal``); ``ValueError`` naming the problem for an unknown, repeated or mixed part.
    ``allow_unknown``: accept ``fault`` too (real data)."""
    if isinstance(label, str):
        if label == NORMAL or (allow_unknown and label == UNKNOWN_FAULT):
            return label
        parts = label.split("+")
    else:
        parts = list(label)
        if not parts:
            return NORMAL
    if any(p not in LABEL_PARTS for p in parts) or len(set(parts)) != len(parts):
        shown = label if isinstance(label, str) else "+".join(map(str, parts))
        extra = f", {UNKNOWN_FAULT}" if allow_unknown else ""
        raise ValueError(f"unknown label {shown!r} (accepted: {NORMAL}{extra}, or '+'-joined "
                         f"{', '.join(LABEL_PARTS)}, each once, e.g. inner+outer)")
    return "+".join(p for p in LABEL_PARTS if p in parts)
