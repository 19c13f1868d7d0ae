"""A dependency-free SVG plot of a closed-loop run (stacked panels of polylines).

No plotting library is required: each panel is a polyline per series in its own box, with
its axis range, optional horizontal reference lines (a bound) and vertical markers (T_b).
Series take the report's colours (:data:`rctcert.report.svg.PALETTE`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from html import escape
from pathlib import Path

import numpy as np

from rctcert.checks.trace import Trace
from rctcert.report.svg import PALETTE

WIDTH, PANEL_HEIGHT, LEFT, RIGHT, TOP, GAP = 760, 170, 70, 20, 30, 40


@dataclass
class Panel:
    """One box: series sharing an x axis, reference lines and a title."""

    title: str
    series: list[tuple[str, np.ndarray, np.ndarray]]
    hlines: list[tuple[str, float]] = field(default_factory=list)
    vlines: list[tuple[str, float]] = field(default_factory=list)
    log: bool = False


def _fmt(v: float) -> str:
    return f"{v:.3g}"


def _panel_svg(p: Panel, y0: float, x_range: tuple[float, float]) -> list[str]:
    w = WIDTH - LEFT - RIGHT
    h = PANEL_HEIGHT
    ys = [y for _, _, y in p.series] + [np.array([v for _, v in p.hlines])]
    vals = np.concatenate([np.asarray(y, float).ravel() for y in ys])
    vals = vals[np.isfinite(vals)]
    if p.log:
        vals = vals[vals > 0]
    if not len(vals):
        vals = np.array([1.0 if p.log else 0.0])
    lo, hi = float(vals.min()), float(vals.max())
    if p.log:
        lo, hi = math.log10(lo), math.log10(hi)
    if hi - lo < 1e-12 * max(1.0, abs(hi)):
        lo, hi = lo - 0.5, hi + 0.5
    pad = 0.05 * (hi - lo)
    lo, hi = lo - pad, hi + pad
    x_lo, x_hi = x_range

    def sx(x: np.ndarray) -> np.ndarray:
        return LEFT + (np.asarray(x, float) - x_lo) / (x_hi - x_lo) * w

    def sy(y: np.ndarray) -> np.ndarray:
        y = np.asarray(y, float)
        if p.log:
            with np.errstate(divide="ignore", invalid="ignore"):
                y = np.where(y > 0, np.log10(y), np.nan)
        return y0 + h - (y - lo) / (hi - lo) * h

    out = [f'<rect x="{LEFT}" y="{y0}" width="{w}" height="{h}" fill="none" stroke="#999"/>',
           f'<text x="{LEFT}" y="{y0 - 8}" font-size="13">{escape(p.title)}</text>']
    for frac in (0.0, 0.5, 1.0):
        v = lo + frac * (hi - lo)
        label = _fmt(10**v) if p.log else _fmt(v)
        ypix = y0 + h - frac * h
        out.append(f'<text x="{LEFT - 6}" y="{ypix + 4:.1f}" font-size="10" '
                   f'text-anchor="end">{label}</text>')
    for label, v in p.hlines:
        ypix = float(sy(np.array([v]))[0])
        if np.isfinite(ypix):
            out.append(f'<line x1="{LEFT}" x2="{LEFT + w}" y1="{ypix:.1f}" y2="{ypix:.1f}" '
                       f'stroke="#444" stroke-dasharray="5,4"/>')
            out.append(f'<text x="{LEFT + w - 4}" y="{ypix - 4:.1f}" font-size="10" '
                       f'text-anchor="end">{escape(label)}</text>')
    for label, v in p.vlines:
        xpix = float(sx(np.array([v]))[0])
        out.append(f'<line x1="{xpix:.1f}" x2="{xpix:.1f}" y1="{y0}" y2="{y0 + h}" '
                   f'stroke="#888" stroke-dasharray="2,3"/>')
        out.append(f'<text x="{xpix + 3:.1f}" y="{y0 + 12}" font-size="10">{escape(label)}</text>')
    for k, (label, x, y) in enumerate(p.series):
        px, py = sx(x), sy(y)
        ok = np.isfinite(px) & np.isfinite(py)
        pts = " ".join(f"{a:.1f},{b:.1f}" for a, b in zip(px[ok], py[ok], strict=True))
        colour = PALETTE[k % len(PALETTE)]
        out.append(f'<polyline fill="none" stroke="{colour}" stroke-width="1.3" '
                   f'points="{pts}"><title>{escape(label)}</title></polyline>')
        out.append(f'<text x="{LEFT + 6 + 70 * k}" y="{y0 + h + 14}" font-size="10" '
                   f'fill="{colour}">{escape(label)}</text>')
    return out


def svg(panels: list[Panel], title: str, x_label: str = "t (s)") -> str:
    """The panels stacked in one SVG document."""
    xs = np.concatenate([np.asarray(x, float) for p in panels for _, x, _ in p.series])
    x_range = (float(np.nanmin(xs)), float(np.nanmax(xs)))
    if x_range[1] <= x_range[0]:
        x_range = (x_range[0], x_range[0] + 1.0)
    height = TOP + len(panels) * (PANEL_HEIGHT + GAP) + 20
    body = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{WIDTH}" height="{height}" '
            f'font-family="sans-serif">',
            f'<text x="{LEFT}" y="18" font-size="14" font-weight="bold">{escape(title)}</text>']
    for i, p in enumerate(panels):
        body.extend(_panel_svg(p, TOP + 20 + i * (PANEL_HEIGHT + GAP), x_range))
    body.append(f'<text x="{WIDTH - RIGHT}" y="{height - 4}" font-size="11" '
                f'text-anchor="end">{escape(x_label)} from {_fmt(x_range[0])} to '
                f'{_fmt(x_range[1])}</text>')
    body.append("</svg>")
    return "\n".join(body) + "\n"


def plot_trace(trace: Trace, path: str | Path, joint_names: tuple[str, ...] | None = None
               ) -> Path:
    """Write an SVG of a run: e(t), ‖s(t)‖ with its bound, ‖L − μI‖/μ, Corollary 2's λmax."""
    c = trace.checks
    n = trace.e.shape[1]
    names = joint_names or tuple(f"joint {j}" for j in range(n))
    t = trace.t
    t_b = float(c.get("T_b", 0.0))
    panels = [
        Panel("tracking error e (rad)", [(names[j], t, trace.e[:, j]) for j in range(n)],
              vlines=[("T_b", t_b)]),
        Panel("s = ė + L e (rad/s)",
              [("‖s‖", t, trace.s_norm),
               *([(str(c["s_measure"]), t, trace.s_measure)]
                 if c.get("s_measure", "‖s‖") != "‖s‖" else [])],
              hlines=[("ultimate bound", float(c.get("s_bound", np.nan)))],
              vlines=[("T_b", t_b)], log=True),
        Panel("‖L − μI‖/μ (Lemma 1: < 1)", [("ratio", t, trace.L_ratio)],
              hlines=[("1", 1.0)], log=True),
        Panel("λmax sym(M L − k_v M_c + C_c) (Corollary 2: < 0), kg·m²/s",
              [("λmax", t, trace.cor2_eig)], hlines=[("0", 0.0)]),
    ]
    seed = trace.scenario.get("seed")
    verdict = "passed" if trace.passed else "failed"
    title = f"scenario seed {seed}, k_v = {c.get('kv', float('nan')):.4g} 1/s: {verdict}"
    path = Path(path)
    path.write_text(svg(panels, title), encoding="utf-8")
    return path
