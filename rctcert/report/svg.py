"""Small dependency-free SVG plots for the report: line plots (linear or log axes), bars.

Every function returns one ``<svg>`` element as text, well-formed XML, meant to be inlined
in HTML. Nothing is fetched: no fonts, no scripts, no ``xmlns`` link. The drawing scales
with its container (``viewBox`` with ``width="100%"``) and prints as vectors.

Values that cannot be drawn (NaN, infinities, or ≤ 0 on a log axis) are dropped, and a
series that loses every point is left out of the plot but kept in its legend, marked.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from xml.sax.saxutils import escape, quoteattr

from rctcert.report.axes import Axis
from rctcert.report.numbers import fmt_number

PALETTE = ("#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#8C6D31",
           "#000000")
"""Okabe–Ito colours (distinguishable with the common colour-vision deficiencies)."""

@dataclass(frozen=True)
class Series:
    """One line of a :func:`line_plot`.

    Attributes:
        label: Legend text.
        xs: Abscissae.
        ys: Ordinates, same length.
        color: CSS colour; default: the palette, in order.
        dash: SVG ``stroke-dasharray`` (e.g. ``"6 3"``), or ``""`` for a solid line.
        step: Draw as a staircase (running worst cases change only at samples).

    """

    label: str
    xs: Sequence[float]
    ys: Sequence[float]
    color: str = ""
    dash: str = ""
    step: bool = False


@dataclass(frozen=True)
class Marker:
    """A marked point, e.g. the configured (μ, k_v)."""

    x: float
    y: float
    label: str
    color: str = "#000000"
    shape: str = "diamond"  # diamond | circle


@dataclass(frozen=True)
class Rule:
    """A horizontal (``axis="y"``) or vertical (``axis="x"``) reference line."""

    value: float
    label: str
    axis: str = "y"
    color: str = "#555555"
    dash: str = "4 3"


def _finite(x: float, log: bool) -> bool:
    return isinstance(x, (int, float)) and math.isfinite(x) and (x > 0 or not log)


def _text(x: float, y: float, s: str, *, anchor: str = "middle", size: int = 12,
          cls: str = "", extra: str = "") -> str:
    c = f' class="{cls}"' if cls else ""
    return (f'<text x="{x:.1f}" y="{y:.1f}" text-anchor="{anchor}" font-size="{size}"'
            f'{c}{extra}>{escape(s)}</text>')


def line_plot(series: Sequence[Series], *, title: str = "", xlabel: str = "",
              ylabel: str = "", xlog: bool = False, ylog: bool = False,
              markers: Sequence[Marker] = (), rules: Sequence[Rule] = (),
              width: int = 640, height: int = 360, aria: str = "") -> str:
    """A line plot with axes, ticks, grid, legend, marked points and reference lines.

    Args:
        series: The lines.
        title: Drawn above the plot.
        xlabel: Axis label, with its unit.
        ylabel: Axis label, with its unit.
        xlog: Log10 abscissa (decade ticks).
        ylog: Log10 ordinate.
        markers: Points drawn over the lines, labelled.
        rules: Reference lines (e.g. the ultimate bound).
        width: Width of the drawing (px at 100 %; it scales with its container).
        height: Height of the drawing (px at 100 %).
        aria: Accessible description; default: the title.

    """
    left, right, top = 78, 16, 30 if title else 12

    def drawable(x: float, y: float) -> bool:
        return _finite(x, xlog) and _finite(y, ylog)

    def rule_ok(r: Rule) -> bool:
        return _finite(r.value, xlog if r.axis == "x" else ylog)

    colours = [s.color or PALETTE[i % len(PALETTE)] for i, s in enumerate(series)]
    legend: list[tuple[str, str, str, str]] = []  # (kind, colour, dash or shape, text)
    for s, color in zip(series, colours, strict=True):
        has = any(drawable(x, y) for x, y in zip(s.xs, s.ys, strict=False))
        legend.append(("line", color, s.dash, s.label if has else f"{s.label} (no finite values)"))
    legend += [("line", r.color, r.dash, r.label) for r in rules if rule_ok(r)]
    legend += [("mark", m.color, m.shape,
                m.label if drawable(m.x, m.y) else f"{m.label} (off the axes)") for m in markers]
    places = _flow([e[3] for e in legend], width - left - right)
    bottom = 46 + 18 * (max((row for _, row in places), default=-1) + 1)

    pts_x: list[float] = []
    pts_y: list[float] = []
    for s in series:
        for x, y in zip(s.xs, s.ys, strict=False):
            if drawable(x, y):
                pts_x.append(float(x))
                pts_y.append(float(y))
    for m in markers:
        if drawable(m.x, m.y):
            pts_x.append(m.x)
            pts_y.append(m.y)
    for r in rules:
        if rule_ok(r):
            (pts_x if r.axis == "x" else pts_y).append(r.value)
    if not pts_x or not pts_y:
        return _empty(width, 80, title or "no data", "nothing to plot (no finite values)")
    ax = Axis(min(pts_x), max(pts_x), xlog, left, width - right)
    ay = Axis(min(pts_y), max(pts_y), ylog, height - bottom, top)
    # a little headroom so that a curve does not run along the frame
    pad = 0.05 * (ay.hi - ay.lo)
    lo_y, hi_y = ay.lo - pad, ay.hi + pad
    if ylog:
        lo_y, hi_y = 10.0**lo_y, 10.0**hi_y
    ay = Axis(lo_y, hi_y, ylog, height - bottom, top)
    label = aria or title or "plot"
    out = [f'<svg viewBox="0 0 {width} {height}" width="100%" role="img" '
           f'aria-label={quoteattr(label)} class="plot" preserveAspectRatio="xMidYMid meet">',
           f"<title>{escape(label)}</title>"]
    if title:
        out.append(_text(width / 2, 18, title, size=14, cls="ptitle"))
    x0, x1, y0, y1 = left, width - right, height - bottom, top
    out.append(f'<rect x="{x0}" y="{y1}" width="{x1 - x0}" height="{y0 - y1}" '
               'fill="#ffffff" stroke="#888888" stroke-width="1"/>')
    for v, major, text in ax.labels():
        px = ax(v)
        out.append(f'<line x1="{px:.1f}" y1="{y1}" x2="{px:.1f}" y2="{y0}" stroke="#e4e4e4" '
                   f'stroke-width="{1 if major else 0.5}"/>')
        out.append(_text(px, y0 + 15, text, size=11))
    for v, major, text in ay.labels():
        py = ay(v)
        out.append(f'<line x1="{x0}" y1="{py:.1f}" x2="{x1}" y2="{py:.1f}" stroke="#e4e4e4" '
                   f'stroke-width="{1 if major else 0.5}"/>')
        out.append(_text(x0 - 5, py + 4, text, anchor="end", size=11))
    if xlabel:
        out.append(_text((x0 + x1) / 2, y0 + 32, xlabel, size=12))
    if ylabel:
        out.append(f'<text x="14" y="{(y0 + y1) / 2:.1f}" text-anchor="middle" font-size="12" '
                   f'transform="rotate(-90 14 {(y0 + y1) / 2:.1f})">{escape(ylabel)}</text>')
    for s, color in zip(series, colours, strict=True):
        pts = [(ax(x), ay(y)) for x, y in zip(s.xs, s.ys, strict=False) if drawable(x, y)]
        if not pts:
            continue
        if s.step and len(pts) > 1:
            stepped = [pts[0]]
            for (_, yp), (xn, yn) in zip(pts, pts[1:], strict=False):
                stepped += [(xn, yp), (xn, yn)]
            pts = stepped
        path = " ".join(f"{x:.1f},{y:.1f}" for x, y in pts)
        dash = f' stroke-dasharray="{s.dash}"' if s.dash else ""
        out.append(f'<polyline points="{path}" fill="none" stroke="{color}" '
                   f'stroke-width="2"{dash}/>')
        if len(pts) == 1:
            out.append(f'<circle cx="{pts[0][0]:.1f}" cy="{pts[0][1]:.1f}" r="3" '
                       f'fill="{color}"/>')
    for r in rules:
        if not rule_ok(r):
            continue
        if r.axis == "x":
            px = ax(r.value)
            coords = f'x1="{px:.1f}" y1="{y1}" x2="{px:.1f}" y2="{y0}"'
        else:
            py = ay(r.value)
            coords = f'x1="{x0}" y1="{py:.1f}" x2="{x1}" y2="{py:.1f}"'
        out.append(f'<line {coords} stroke="{r.color}" stroke-width="1.5" '
                   f'stroke-dasharray="{r.dash}"/>')
    for m in markers:
        if drawable(m.x, m.y):
            out.append(_marker(ax(m.x), ay(m.y), m.color, m.shape, m.label))
    for (kind, color, style, text), (dx, row) in zip(legend, places, strict=True):
        lx, ly = left + dx, y0 + 50 + 18 * row
        if kind == "line":
            dash = f' stroke-dasharray="{style}"' if style else ""
            out.append(f'<line x1="{lx:.1f}" y1="{ly - 4}" x2="{lx + 22:.1f}" y2="{ly - 4}" '
                       f'stroke="{color}" stroke-width="2"{dash}/>')
        else:
            out.append(_marker(lx + 11, ly - 4, color, style, ""))
        out.append(_text(lx + 28, ly, text, anchor="start", size=11))
    out.append("</svg>")
    return "".join(out)


_CHAR_PX = 6.4
"""Estimated width of one character of 11 px sans-serif text (no font metrics offline)."""


def _flow(texts: Sequence[str], avail: float) -> list[tuple[float, int]]:
    """(x offset, row) of each legend entry, filled left to right and wrapped."""
    places, x, row = [], 0.0, 0
    for t in texts:
        w = 28 + _CHAR_PX * len(t) + 18
        if x > 0 and x + w > avail:
            x, row = 0.0, row + 1
        places.append((x, row))
        x += w
    return places


def _marker(x: float, y: float, color: str, shape: str, label: str) -> str:
    tip = f"<title>{escape(label)}</title>" if label else ""
    if shape == "circle":
        return (f'<circle cx="{x:.1f}" cy="{y:.1f}" r="5" fill="{color}" stroke="#ffffff" '
                f'stroke-width="1.5">{tip}</circle>')
    d = 7
    pts = f"{x:.1f},{y - d:.1f} {x + d:.1f},{y:.1f} {x:.1f},{y + d:.1f} {x - d:.1f},{y:.1f}"
    return (f'<polygon points="{pts}" fill="{color}" stroke="#ffffff" '
            f'stroke-width="1.5">{tip}</polygon>')


def _empty(width: int, height: int, title: str, message: str) -> str:
    return (f'<svg viewBox="0 0 {width} {height}" width="100%" role="img" '
            f'aria-label={quoteattr(title)} class="plot"><title>{escape(title)}</title>'
            + _text(width / 2, height / 2, message, size=13) + "</svg>")


def stacked_bar(parts: Sequence[tuple[str, float]], *, title: str = "", width: int = 640,
                height: int = 26, colors: Sequence[str] = PALETTE) -> str:
    """One horizontal bar split into its (label, value) parts, in proportion.

    The share of each part is written inside its segment when there is room, and always
    in the segment's tooltip. Negative or non-finite parts are drawn as zero width.

    Args:
        parts: (label, value) pairs; the bar's length is their sum.
        title: Accessible description.
        width: Width of the drawing (px at 100 %).
        height: Height of the bar (px).
        colors: Segment colours, in order (they repeat).

    """
    vals = [(lbl, v if isinstance(v, (int, float)) and math.isfinite(v) and v > 0 else 0.0)
            for lbl, v in parts]
    total = sum(v for _, v in vals)
    label = title or "stacked bar"
    out = [f'<svg viewBox="0 0 {width} {height}" width="100%" role="img" '
           f'aria-label={quoteattr(label)} class="bar">',
           f"<title>{escape(label)}</title>"]
    if total <= 0:
        out.append(f'<rect x="0" y="0" width="{width}" height="{height}" fill="#eeeeee"/>')
        out.append(_text(width / 2, height / 2 + 4, "no positive part", size=11))
    else:
        x = 0.0
        for i, (lbl, v) in enumerate(vals):
            w = v / total * width
            share = v / total
            color = colors[i % len(colors)]
            out.append(f'<rect x="{x:.2f}" y="0" width="{w:.2f}" height="{height}" '
                       f'fill="{color}"><title>{escape(lbl)}: {fmt_number(v, 4)} '
                       f'({share:.1%})</title></rect>')
            if w > 44:
                out.append(_text(x + w / 2, height / 2 + 4, f"{share:.0%}", size=11,
                                 extra=' fill="#ffffff" font-weight="bold"'))
            x += w
    out.append("</svg>")
    return "".join(out)


__all__ = ["PALETTE", "Marker", "Rule", "Series", "line_plot", "stacked_bar"]
