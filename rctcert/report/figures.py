"""The report's figures, assembled from a certificate: which curves, rules and marks to draw.

:mod:`rctcert.report.svg` draws; this module decides what: the parts of a bound as a
stacked bar, the thresholds against μ and against the ultimate bound (recomputed from the
certificate's bounds), the running worst case of each sampled constant, and the time
series a check's runs carry. Each figure is inline SVG (:class:`markupsafe.Markup`), or
``None`` with the reason when the certificate lacks what it needs.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from markupsafe import Markup

from rctcert.certificate.recompute import bound_values
from rctcert.report import svg
from rctcert.report.numbers import as_float, num
from rctcert.theorems import THEOREM_KEYS, thresholds
from rctcert.tune import threshold_vs_ultimate_bound, tune

THEOREM_COLOURS = {"k_life": svg.PALETTE[0], "k_relax": svg.PALETTE[1],
                   "k_original": svg.PALETTE[2]}
"""One colour per theorem, the same in every figure."""

TRACE_PANELS = (
    (("s_measure", "s_norm"), "‖s(t)‖ against the ultimate bound (as the gating theorem "
     "measures it: ‖s‖, or ‖M_c^½ s‖/√σ_c)", "rad/s", "ultimate", True),
    (("L_ratio", "L_dev"), "‖L(t) − μI‖/μ (Lemma 1 keeps it below 1)", "‖L − μI‖/μ", 1.0,
     True),
    (("cor2_eig",), "λmax sym(M L − k_v M_c + C_c) (Corollary 2 asks < 0)", "kg·m²/s", 0.0,
     False),
)
"""Time series a run may carry: (accepted keys, title, y label, reference line, log y)."""

MAX_TRACES = 8
"""Runs drawn in one trace panel (the certificate keeps all of them)."""


def legend(parts: Sequence[tuple[str, float]]) -> list[dict[str, Any]]:
    """The legend of a stacked bar: each part's label, value, share and colour."""
    total = sum(v for _, v in parts if as_float(v) is not None and v > 0) or 1.0
    return [{"label": lbl, "value": v, "share": (v / total) if as_float(v) is not None else None,
             "colour": svg.PALETTE[i % len(svg.PALETTE)]} for i, (lbl, v) in enumerate(parts)]


def terms_bar(parts: Sequence[tuple[str, float]], title: str) -> Markup:
    """The (label, value) parts of a sum as one stacked bar."""
    return Markup(svg.stacked_bar(parts, title=title))


def w_terms(cert: Mapping[str, Any]) -> dict[str, Any] | None:
    """The parts of the ‖w‖ bound as a bar and its legend; None when not recorded."""
    w = cert.get("w_terms")
    if not w:
        return None
    parts = [(k, as_float(v) or 0.0) for k, v in w.items()]
    return {"bar": terms_bar(parts, "parts of the ‖w‖ bound"), "legend": legend(parts)}


def _bound_inputs(cert: Mapping[str, Any]
                  ) -> tuple[dict[str, float], float, dict[str, float], int]:
    """Bound values, μ, each theorem's α (as its threshold entry records it) and n."""
    alphas = {k: float(cert["thresholds"][k]["alpha"]) for k in THEOREM_KEYS.values()}
    return (bound_values(cert), float(cert["gains"]["mu"]), alphas, int(cert["robot"]["dof"]))


def mu_plot(cert: Mapping[str, Any]) -> dict[str, Any]:
    """Each theorem's threshold against μ (α fixed), recomputed from the bounds."""
    try:
        values, mu0, alpha, n = _bound_inputs(cert)
        mus = [mu0 * 10 ** (k / 20) for k in range(-40, 41)]
        curves: dict[str, list[float]] = {k: [] for k in THEOREM_KEYS.values()}
        for m in mus:
            ths = thresholds(values, mu=m, alpha=alpha, n=n)
            for k in curves:
                curves[k].append(ths[k].value)
    except (KeyError, TypeError, ValueError, ZeroDivisionError) as err:
        return {"svg": None, "reason": f"cannot recompute the thresholds ({err!r})"}
    kv = as_float(cert.get("gains", {}).get("kv"))
    series = [svg.Series(k, mus, curves[k], color=THEOREM_COLOURS[k]) for k in curves]
    markers = [svg.Marker(mu0, kv, f"configured (μ, k_v) = ({num(mu0)}, {num(kv)})")] \
        if kv is not None else []
    rules = [svg.Rule(mu0, f"configured μ = {num(mu0)} 1/s", axis="x")]
    plot = svg.line_plot(series, title="Thresholds against μ (α fixed by the ultimate bound)",
                         xlabel="μ (1/s)", ylabel="threshold (1/s)", xlog=True, ylog=True,
                         markers=markers, rules=rules)
    slopes = {k: (curves[k][-1] - curves[k][0]) / (mus[-1] - mus[0]) for k in curves}
    return {"svg": Markup(plot), "reason": "", "slopes": slopes, "mu": mu0,
            "range": (mus[0], mus[-1])}


def tradeoff(cert: Mapping[str, Any]) -> dict[str, Any]:
    """Each theorem's threshold against the ultimate bound, and the tuned gain (if any)."""
    try:
        ubar = float(cert["gains"]["ultimate_bound"])
        if not math.isfinite(ubar):
            return {"svg": None, "reason": "no finite ultimate bound: σ or σ_c has no positive "
                                           "lower bound (basis.proof)"}
        grid = [ubar * 10 ** (k / 10) for k in range(-10, 11)]
        curves = threshold_vs_ultimate_bound(cert, grid)
        tuned = tune(cert, tradeoff_points=0)
    except (KeyError, TypeError, ValueError, ZeroDivisionError) as err:
        return {"svg": None, "reason": f"cannot recompute the thresholds ({err!r})"}
    kv = as_float(cert.get("gains", {}).get("kv"))
    mu = as_float(cert["gains"].get("mu"))
    series = [svg.Series(k, grid, v, color=THEOREM_COLOURS[k]) for k, v in curves.items()]
    stored = cert.get("tune")
    if isinstance(stored, Mapping):
        for k, rows in stored.get("tradeoff", {}).items():
            if rows:
                series.append(svg.Series(f"{k}, μ tuned", [r[0] for r in rows],
                                         [r[1] for r in rows], dash="6 3",
                                         color=THEOREM_COLOURS.get(k, "#555555")))
    markers = [svg.Marker(ubar, kv, f"configured (s̄, k_v) = ({num(ubar)}, {num(kv)})")] \
        if kv is not None else []
    plot = svg.line_plot(series, title=f"Thresholds against the ultimate bound (μ = {num(mu)})",
                         xlabel="ultimate bound s̄ on ‖s‖ (rad/s)", ylabel="threshold (1/s)",
                         xlog=True, ylog=True, markers=markers)
    gate = cert.get("gating_theorem")
    here = as_float(cert.get("thresholds", {}).get(gate, {}).get("value"))
    best = tuned.best
    return {"svg": Markup(plot), "reason": "", "tuned": best,
            "saving": (1 - best.threshold / here) if best and here else None,
            "mu_range": tuned.mu_range, "stored": stored if isinstance(stored, Mapping) else None}


def convergence(cert: Mapping[str, Any]) -> list[dict[str, Any]]:
    """The running worst case of each sampled constant, and its change over the last half."""
    out = []
    for name, b in cert.get("bounds", {}).items():
        hist = [(h[0], v) for h in b.get("history", []) if len(h) == 2
                for v in [as_float(h[1])] if v is not None and math.isfinite(v)]
        if not hist:
            out.append({"name": name, "symbol": b.get("symbol", name), "svg": None,
                        "change": None, "converged": b.get("converged")})
            continue
        ns, vs = [h[0] for h in hist], [h[1] for h in hist]
        final = vs[-1]
        half = next((v for n, v in reversed(hist) if n <= ns[-1] / 2), None)
        change = abs(final - half) / abs(final) if half is not None and final else None
        kind = "min" if b.get("kind") == "inf" else "max"
        plot = svg.line_plot(
            [svg.Series(f"running {kind}", ns, vs, step=True)],
            title=f"{b.get('symbol', name)} ({name})", xlabel="samples", xlog=True,
            ylabel=b.get("unit", ""), width=420, height=250,
            rules=[svg.Rule(final, f"final {num(final)}")])
        out.append({"name": name, "symbol": b.get("symbol", name), "svg": Markup(plot),
                    "change": change, "converged": b.get("converged")})
    return out


def proof(cert: Mapping[str, Any]) -> dict[str, Any] | None:
    """The proof over q: per proven constant sampled against proven, and the gap over time.

    None when the certificate holds no proof (``check`` without ``--prove``).
    """
    entry = cert.get("proof")
    if not isinstance(entry, Mapping):
        return None
    rows, series = [], []
    for name, b in cert.get("bounds", {}).items():
        p = b.get("proof")
        if not isinstance(p, Mapping):
            continue
        refined = b.get("refined")
        rows.append({"name": name, "symbol": b.get("symbol", name), "unit": b.get("unit", ""),
                     "kind": b.get("kind", ""), "sampled": b.get("sampled"),
                     "refined": refined, "bound": p.get("bound"), "attained": p.get("attained"),
                     "gap": p.get("gap"), "status": p.get("status"), "cells": p.get("cells"),
                     "seconds": p.get("seconds"), "basis": p.get("basis", "")})
        pts = [(as_float(t), abs(bv - av) / abs(av)) for t, b_, a_, _ in p.get("history", [])
               for bv, av in [(as_float(b_), as_float(a_))]
               if bv is not None and av and math.isfinite(bv) and abs(bv - av) > 0]
        timed = [(t, g) for t, g in pts if t is not None and t > 0]
        if len(timed) >= 2:
            series.append(svg.Series(str(b.get("symbol", name)), [t for t, _ in timed],
                                     [g for _, g in timed], step=True))
    target = as_float(entry.get("gap_target"))
    plot = None
    if series:
        plot = Markup(svg.line_plot(
            series, title="Gap of each proof over time", xlabel="seconds spent in its search",
            ylabel="gap",
            ylog=True, rules=[svg.Rule(target, f"target {num(target)}")] if target else [],
            width=640, height=320))
    return {"rows": rows, "svg": plot, "entry": entry}


def _runs(traces: Any) -> list[dict[str, Any]]:
    if isinstance(traces, Mapping):
        if "t" in traces:
            return [dict(traces)]
        return [{"label": str(k), **v} for k, v in traces.items() if isinstance(v, Mapping)]
    if isinstance(traces, list):
        return [dict(r) for r in traces if isinstance(r, Mapping)]
    return []


def _run_label(run: Mapping[str, Any], i: int) -> str:
    if "label" in run:
        return str(run["label"])
    return f"seed {run['seed']}" if "seed" in run else f"run {i + 1}"


def trace_plots(check: Mapping[str, Any], cert: Mapping[str, Any]) -> list[Markup]:
    """One panel per :data:`TRACE_PANELS` entry that a run of ``check`` carries."""
    runs = [r for r in _runs(check.get("traces")) if "t" in r][:MAX_TRACES]
    ubar = as_float(cert.get("gains", {}).get("ultimate_bound"))
    plots = []
    for keys, title, ylabel, ref, ylog in TRACE_PANELS:
        series = [svg.Series(_run_label(r, i), r["t"], r[k]) for i, r in enumerate(runs)
                  for k in [next((k for k in keys if k in r), None)] if k is not None]
        if not series:
            continue
        if ref == "ultimate":
            rules = [svg.Rule(ubar, f"ultimate bound {num(ubar)} rad/s")] if ubar else []
        else:
            rules = [svg.Rule(float(ref), "Lemma 1 bound" if ref == 1.0 else "zero")]
        rules += [svg.Rule(float(r["T_b"]), f"T_b {_run_label(r, i)}", axis="x", dash="2 3")
                  for i, r in enumerate(runs) if as_float(r.get("T_b")) is not None][:2]
        plots.append(Markup(svg.line_plot(series, title=title, xlabel="t (s)", ylabel=ylabel,
                                          rules=rules, ylog=ylog, width=560, height=300)))
    return plots


__all__ = ["THEOREM_COLOURS", "TRACE_PANELS", "convergence", "legend", "mu_plot", "terms_bar",
           "trace_plots", "tradeoff", "w_terms"]
