"""How a report reads and writes a stored number: one rule for every number it shows.

A certificate is JSON: a number may be missing (``None``), text, a boolean or a list.
:func:`as_float` reads one as a float only when it is a number; :func:`fmt_number` writes
a float compactly (``1.2×10⁶``; plot ticks and labels use it too); :func:`num` writes any
of them for a cell (``—`` for missing); :func:`percent` and :func:`share` write fractions.
"""

from __future__ import annotations

import math
from typing import Any

_SUPERSCRIPT = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")


def as_float(v: Any) -> float | None:
    """A stored number as float, or None (None, text, bool)."""
    if isinstance(v, bool) or v is None:
        return None
    try:
        x = float(v)
    except (TypeError, ValueError):
        return None
    return x


def fmt_number(v: float, digits: int = 3) -> str:
    """Compact text for a tick or a label: ``1.2e+06`` → ``1.2×10⁶``; plain when short."""
    if not math.isfinite(v):
        return str(v)
    if v == 0:
        return "0"
    exp = math.floor(math.log10(abs(v)))
    if -3 <= exp <= 4:
        text = f"{v:.{digits}g}"
        return f"{v:.0f}" if "e" in text else text
    mant, _, power = f"{v:.{digits - 1}e}".partition("e")
    mant = mant.rstrip("0").rstrip(".") if "." in mant else mant
    sup = str(int(power)).translate(_SUPERSCRIPT)
    return f"{mant[:-1]}10{sup}" if mant.lstrip("-") == "1" else f"{mant}×10{sup}"


def num(v: Any, digits: int = 4) -> str:
    """A number for a table cell: ``—`` for None, text as it is, floats to ``digits``."""
    if v is None:
        return "—"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return fmt_number(v, digits)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(num(x, digits) for x in v) + "]"
    return str(v)


def percent(v: Any) -> str:
    """A fraction as a percentage to one decimal: 0.1234 -> ``12.3%``."""
    x = as_float(v)
    return "—" if x is None else f"{x:.1%}"


def share(v: Any) -> str:
    """A small fraction as a percentage to two digits: 0.00021 -> ``0.021 %``."""
    x = as_float(v)
    return "—" if x is None else f"{100 * x:.2g} %"


__all__ = ["as_float", "fmt_number", "num", "percent", "share"]
