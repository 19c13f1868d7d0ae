"""Axes of the SVG plots: data to pixels, linear or log10, and where the ticks go.

:class:`Axis` maps values along one axis to pixels and chooses its ticks (decades, with
2 and 5 between them when few decades are shown; round steps on a linear axis) and their
labels, with as many digits as the spacing needs (:func:`rctcert.report.numbers.fmt_number`).
"""

from __future__ import annotations

import math

from rctcert.report.numbers import fmt_number


class Axis:
    """Maps data to pixels along one axis, linear or log10."""

    def __init__(self, lo: float, hi: float, log: bool, p0: float, p1: float) -> None:
        """The axis from data ``lo`` to ``hi`` drawn from pixel ``p0`` to ``p1``.

        Args:
            lo: Lowest value (> 0 on a log axis).
            hi: Highest value; a range of zero width is widened around it.
            log: Log10 scale.
            p0: Pixel of ``lo``.
            p1: Pixel of ``hi`` (smaller than ``p0`` for a y axis, drawn upwards).

        """
        self.log = log
        if log:
            lo, hi = math.log10(lo), math.log10(hi)
        if hi - lo < 1e-12 * max(1.0, abs(lo), abs(hi)):
            pad = 0.5 if log else max(abs(lo) * 0.05, 1e-12)
            lo, hi = lo - pad, hi + pad
        self.lo, self.hi, self.p0, self.p1 = lo, hi, p0, p1

    def __call__(self, v: float) -> float:
        """The pixel of value ``v``."""
        t = math.log10(v) if self.log else v
        return self.p0 + (t - self.lo) / (self.hi - self.lo) * (self.p1 - self.p0)

    def ticks(self) -> list[tuple[float, bool]]:
        """(value, major) pairs inside the axis range."""
        if self.log:
            first, last = math.floor(self.lo), math.ceil(self.hi)
            decades = last - first
            out: list[tuple[float, bool]] = []
            for e in range(first, last + 1):
                if decades > 8 and e % 2:
                    continue
                for m in ((1,) if decades > 3 else (1, 2, 5)):
                    t = math.log10(m * 10.0**e)
                    if self.lo - 1e-9 <= t <= self.hi + 1e-9:
                        out.append((m * 10.0**e, m == 1))
            if len(out) >= 3:
                return out
            return [(v, True) for v in nice_ticks(10.0**self.lo, 10.0**self.hi) if v > 0]
        return [(v, True) for v in nice_ticks(self.lo, self.hi)]

    def labels(self) -> list[tuple[float, bool, str]]:
        """(value, major, text) for each tick, with as many digits as the spacing needs."""
        ticks = self.ticks()
        values = [v for v, _ in ticks]
        digits = 3
        if len(values) > 1:
            step = min(abs(b - a) for a, b in zip(values, values[1:], strict=False)) or 1.0
            top = max(abs(v) for v in values)
            digits = max(2, math.ceil(math.log10(top / step)) + 1) if top > 0 else 3
        return [(v, major, fmt_number(v, min(digits, 7))) for v, major in ticks]


def nice_ticks(lo: float, hi: float, target: int = 5) -> list[float]:
    """About ``target`` round values (steps of 1, 2, 2.5 or 5 × 10ᵏ) from ``lo`` to ``hi``."""
    span = hi - lo
    raw = span / target
    mag = 10 ** math.floor(math.log10(raw))
    step = next(m * mag for m in (1, 2, 2.5, 5, 10) if m * mag >= raw)
    start = math.ceil(lo / step - 1e-9) * step
    out = []
    v = start
    while v <= hi + 1e-9 * span:
        out.append(0.0 if abs(v) < 1e-12 * span else v)
        v += step
    return out


__all__ = ["Axis", "nice_ticks"]
