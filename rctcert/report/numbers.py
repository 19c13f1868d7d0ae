"""How a report reads and writes a stored number: one rule for every table cell.

A certificate is JSON: a number may be missing (``None``), text, a boolean or a list.
:func:`as_float` reads one as a float only when it is a number; :func:`num` writes any of
them for a cell (``—`` for missing); :func:`percent` and :func:`share` write fractions.
"""

from __future__ import annotations

from typing import Any

from rctcert.report.svg import fmt_number


def as_float(v: Any) -> float | None:
    """A stored number as float, or None (None, text, bool)."""
    if isinstance(v, bool) or v is None:
        return None
    try:
        x = float(v)
    except (TypeError, ValueError):
        return None
    return x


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


__all__ = ["as_float", "num", "percent", "share"]
