"""The HTML report: one self-contained file rendered from a certificate alone.

``render_html(cert)`` turns a certificate (the JSON document, loaded) into one HTML page:
inline CSS, inline SVG plots (:mod:`rctcert.report.svg`), no script, no font, no link to
anything outside the file, so it opens offline, in a CI artefact viewer and on paper.

The page shows, in order: the verdict, with the certificate's ``warnings`` (sentences about
the robot file, when there are any); the inputs and where each value came from; the
bound constants and where they were attained; the thresholds with their terms and the
derivation audit; the thresholds against μ and against the ultimate bound; the running
worst case of each sampled constant (convergence); the checks; versions and the command.

Fields that later rctcert versions add are shown when present and said to be absent
otherwise, so one renderer serves old and new certificates:

- per bound: ``sampled``, ``refined``, ``epsilon``, ``confidence``, ``converged``;
- ``checks``: ``corollary2_sdp``, ``riccati_frozen``, ``riccati_trajectories``,
  ``simulation`` (and any other), each a mapping with ``status`` and scalar fields. A check
  may carry ``traces``: a list of runs (or a mapping label → run), a run being
  ``{"t": [s], "s_norm": [rad/s], "L_ratio": [‖L(t)−μI‖/μ], "cor2_eig": [kg·m²/s],
  "seed" or "label", "T_b": s}`` (the array names of :class:`rctcert.checks.simulate.Trace`);
  ``s_norm`` is drawn against the ultimate bound, ``L_ratio`` against Lemma 1's bound 1,
  ``cor2_eig`` against 0. Lists of strings (``problems``) become bullet lists, lists of
  mappings (``runs``) tables, nested mappings one line each;
- thresholds such as ``k_sdp`` and ``k_empirical`` appear with the others;
- ``tune``: the :meth:`rctcert.tune.TuneResult.to_dict` of a tuning run.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import jinja2
from markupsafe import Markup

from rctcert import __version__
from rctcert.certificate.verify import bound_values
from rctcert.files import write_atomic
from rctcert.report import svg
from rctcert.report.junit import CHECKS, status_class
from rctcert.rounding import exceeds
from rctcert.theorems import THEOREM_KEYS, thresholds
from rctcert.tune import threshold_vs_ultimate_bound, tune

REPORT_NAME = "report.html"

THEOREM_COLOURS = {"k_life": svg.PALETTE[0], "k_relax": svg.PALETTE[1],
                   "k_original": svg.PALETTE[2]}

PER_JOINT = (
    ("region.q_min", "q min", "rad"),
    ("region.q_max", "q max", "rad"),
    ("region.qdot_max", "|q̇| max", "rad/s"),
    ("trajectory.qdot_max", "|q̇_d| max", "rad/s"),
    ("trajectory.qddot_max", "|q̈_d| max", "rad/s²"),
    ("uncertainty.viscous_friction", "viscous friction", "N·m·s/rad"),
    ("uncertainty.coulomb_friction", "Coulomb friction", "N·m"),
)
"""Spec keys shown as one column per key, one row per joint."""

UNITS = {
    "uncertainty.mass_scale": "fraction", "uncertainty.payload_mass": "kg",
    "uncertainty.payload_offset": "m", "uncertainty.disturbance": "N·m",
    "controller.kv": "1/s", "controller.mu": "1/s", "controller.ultimate_bound": "rad/s",
    "controller.alpha": "s/√(kg·m²)",
}

FUTURE_BOUND_FIELDS = ("sampled", "refined", "epsilon", "confidence", "converged")


def num(v: Any, digits: int = 4) -> str:
    """A number for a table cell: ``—`` for None, text as it is, floats to ``digits``."""
    if v is None:
        return "—"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return svg.fmt_number(v, digits)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(num(x, digits) for x in v) + "]"
    return str(v)


def _f(v: Any) -> float | None:
    """A stored number as float, or None (None, text, bool)."""
    if isinstance(v, bool) or v is None:
        return None
    try:
        x = float(v)
    except (TypeError, ValueError):
        return None
    return x


@functools.cache
def _environment() -> jinja2.Environment:
    env = jinja2.Environment(
        loader=jinja2.PackageLoader("rctcert.report", "templates"),
        autoescape=jinja2.select_autoescape(["html", "j2"], default=True),
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
        keep_trailing_newline=True,
    )
    env.filters["num"] = num
    env.filters["pct"] = _percent
    env.filters["share"] = _share
    return env


def _percent(v: Any) -> str:
    x = _f(v)
    return "—" if x is None else f"{x:.1%}"


def _share(v: Any) -> str:
    """A small fraction as a percentage to two digits: 0.00021 -> ``0.021 %``."""
    x = _f(v)
    return "—" if x is None else f"{100 * x:.2g} %"


def render_html(cert: Mapping[str, Any]) -> str:
    """The report page of ``cert`` (deterministic: the same certificate gives the same bytes)."""
    return _environment().get_template("report.html.j2").render(**build_context(cert))


def write_report(cert: Mapping[str, Any], out_dir: str | Path) -> Path:
    """Write ``report.html`` into ``out_dir`` (created if needed); return its path."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / REPORT_NAME
    return write_atomic(path, render_html(cert))


# ------------------------------------------------------------------------------------------
# The view model: every number the template shows, already chosen and formatted.
# ------------------------------------------------------------------------------------------


def build_context(cert: Mapping[str, Any]) -> dict[str, Any]:
    """What the template needs, from ``cert`` alone (missing fields become "not run")."""
    gains = {"kv": None, "mu": None, "kp": None, "alpha": None, "ultimate_bound": None,
             **cert.get("gains", {})}
    reaching = {"formula": "", "table": [], **cert.get("reaching_time", {})}
    comparison = {"values": {}, "lowest": None, "ratio_to_lowest": {},
                  **cert.get("comparison", {})}
    return {
        "title": _title(cert),
        "verdict": _verdict(cert),
        "warnings": [str(w) for w in cert.get("warnings") or ()],
        "inputs": _inputs(cert),
        "gains": gains,
        "reaching": reaching,
        "basis": cert.get("basis", {}),
        "bounds": _bounds(cert),
        "w_terms": _w_terms(cert),
        "thresholds": _thresholds(cert),
        "comparison": comparison,
        "audit": _audit(cert),
        "mu_plot": _mu_plot(cert),
        "tradeoff": _tradeoff(cert),
        "convergence": _convergence(cert),
        "checks": _checks(cert),
        "provenance": _provenance(cert),
        "renderer": __version__,
    }


def _title(cert: Mapping[str, Any]) -> str:
    robot = cert.get("robot", {}).get("name", "?")
    spec = cert.get("spec", {}).get("path", "?")
    return f"rctcert certificate: {robot} ({spec})"


def _verdict(cert: Mapping[str, Any]) -> dict[str, Any]:
    ths = cert.get("thresholds", {})
    gate = cert.get("gating_theorem")
    g = cert.get("gains", {})
    resolved = cert.get("spec", {}).get("resolved", {})
    theorem = resolved.get("controller.theorem", {}).get("value", "best")
    verdict = str(cert.get("verdict", "unknown"))
    word = {"pass": "PASS", "fail": "FAIL", "no-gains": "NO GAIN GIVEN"}.get(verdict,
                                                                              verdict.upper())
    return {
        "verdict": verdict,
        "word": word,
        "css": verdict if verdict in ("pass", "fail", "no-gains") else "unknown",
        "gate": gate,
        "gate_title": ths.get(gate, {}).get("title", ""),
        "gate_value": ths.get(gate, {}).get("value"),
        "kv": g.get("kv"),
        "margin": cert.get("margin"),
        "theorem": theorem,
        "summary": cert.get("summary", ""),
        "comparison_note": cert.get("comparison", {}).get("note", ""),
        "statement": cert.get("basis", {}).get("statement", ""),
        "joint_statement": cert.get("basis", {}).get("scenario", {}).get("joint_statement", ""),
        "assumptions": list(cert.get("basis", {}).get("assumptions", [])),
    }


def _source_css(src: str) -> str:
    return src if src in ("flag", "spec", "urdf", "default") else "derived"


def _inputs(cert: Mapping[str, Any]) -> dict[str, Any]:
    robot = {"name": "?", "dof": "?", "urdf": "?", "urdf_sha256": "?", "locked": [],
             "payload_frame": None, "inertial_bodies": [], "joints": [],
             **cert.get("robot", {})}
    spec = {"path": "?", "sha256": "?", **cert.get("spec", {})}
    sampling = {"samples": None, "seed": None, "method": None, "over": None,
                **cert.get("sampling", {})}
    resolved: Mapping[str, Any] = spec.get("resolved", {})
    joints = list(robot["joints"])
    columns = []
    for key, label, unit in PER_JOINT:
        if key not in resolved:
            continue
        entry = resolved[key]
        value = entry.get("value")
        cells = value if isinstance(value, list) and len(value) == len(joints) \
            else [value] * len(joints)
        src = str(entry.get("source", "?"))
        columns.append({"key": key, "label": label, "unit": unit, "cells": cells,
                        "source": src, "css": _source_css(src)})
    rows = [{"joint": j, "cells": [c["cells"][i] for c in columns]} for i, j in enumerate(joints)]
    settings: dict[str, list[dict[str, Any]]] = {}
    shown = {c["key"] for c in columns}
    for key, entry in resolved.items():
        if key in shown:
            continue
        table = key.split(".", 1)[0] if "." in key else "robot"
        src = str(entry.get("source", "?"))
        settings.setdefault(table, []).append({
            "key": key, "value": entry.get("value"), "unit": UNITS.get(key, ""),
            "source": src, "css": _source_css(src)})
    return {"robot": robot, "spec": spec, "joints": joints, "columns": columns, "rows": rows,
            "settings": settings, "sampling": sampling}


def _bounds(cert: Mapping[str, Any]) -> list[dict[str, Any]]:
    joints = list(cert.get("robot", {}).get("joints", []))
    out = []
    for name, b in cert.get("bounds", {}).items():
        at = dict(b.get("at", {}))
        q = at.pop("q", {}) or {}
        sample = at.pop("sample", None)
        extra = {k: v for k, v in b.items() if k in FUTURE_BOUND_FIELDS}
        out.append({
            "name": name,
            "symbol": b.get("symbol", name),
            "value": b.get("value"),
            "unit": b.get("unit", ""),
            "kind": b.get("kind", ""),
            "method": b.get("method", "?"),
            "over_q": b.get("over_q", ""),
            "attained": b.get("attained"),
            "statement": b.get("statement"),
            "basis": b.get("basis", ""),
            "sample": sample,
            "q": [q.get(j) for j in joints] if joints else list(q.values()),
            "witness": {k: _by_joint(v, joints) for k, v in at.items()},
            "extra": extra,
        })
    return out


def _by_joint(v: Any, joints: Sequence[str]) -> Any:
    """A joint-keyed mapping as a list in model order; anything else as it is."""
    if isinstance(v, Mapping) and joints and set(v) <= set(joints):
        return [v.get(j) for j in joints]
    return v


def _legend(parts: Sequence[tuple[str, float]]) -> list[dict[str, Any]]:
    total = sum(v for _, v in parts if _f(v) is not None and v > 0) or 1.0
    return [{"label": lbl, "value": v, "share": (v / total) if _f(v) is not None else None,
             "colour": svg.PALETTE[i % len(svg.PALETTE)]} for i, (lbl, v) in enumerate(parts)]


def _w_terms(cert: Mapping[str, Any]) -> dict[str, Any] | None:
    w = cert.get("w_terms")
    if not w:
        return None
    parts = [(k, _f(v) or 0.0) for k, v in w.items()]
    return {"bar": Markup(svg.stacked_bar(parts, title="parts of the ‖w‖ bound")),
            "legend": _legend(parts)}


def _thresholds(cert: Mapping[str, Any]) -> list[dict[str, Any]]:
    kv = _f(cert.get("gains", {}).get("kv"))
    gate = cert.get("gating_theorem")
    out = []
    for name, t in cert.get("thresholds", {}).items():
        parts = [(k, _f(v) or 0.0) for k, v in t.get("terms", {}).items()]
        value = _f(t.get("value"))
        if kv is None or value is None:
            status = "none"
        else:
            status = "pass" if exceeds(kv, value) else "fail"
        out.append({
            "name": name, "title": t.get("title", ""), "formula": t.get("formula", ""),
            "value": t.get("value"), "unit": t.get("unit", "1/s"),
            "dominant": t.get("dominant", ""), "printed": bool(t.get("printed")),
            "gating": name == gate, "status": status,
            "bar": Markup(svg.stacked_bar(parts, title=f"terms of {name}")) if parts else None,
            "legend": _legend(parts),
        })
    return out


def _audit(cert: Mapping[str, Any]) -> list[dict[str, Any]]:
    rows = []
    for row in cert.get("audit", []):
        c, p = _f(row.get("consistent")), _f(row.get("printed"))
        rows.append({**row, "ratio": (p / c) if c and p is not None else None})
    return rows


def _bound_inputs(cert: Mapping[str, Any]
                  ) -> tuple[dict[str, float], float, dict[str, float], int]:
    """Bound values, μ, each theorem's α (as its threshold entry records it) and n."""
    alphas = {k: float(cert["thresholds"][k]["alpha"]) for k in THEOREM_KEYS.values()}
    return (bound_values(cert), float(cert["gains"]["mu"]), alphas, int(cert["robot"]["dof"]))


def _mu_plot(cert: Mapping[str, Any]) -> dict[str, Any]:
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
    kv = _f(cert.get("gains", {}).get("kv"))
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


def _tradeoff(cert: Mapping[str, Any]) -> dict[str, Any]:
    try:
        ubar = float(cert["gains"]["ultimate_bound"])
        grid = [ubar * 10 ** (k / 10) for k in range(-10, 11)]
        curves = threshold_vs_ultimate_bound(cert, grid)
        tuned = tune(cert, tradeoff_points=0)
    except (KeyError, TypeError, ValueError, ZeroDivisionError) as err:
        return {"svg": None, "reason": f"cannot recompute the thresholds ({err!r})"}
    kv = _f(cert.get("gains", {}).get("kv"))
    mu = _f(cert["gains"].get("mu"))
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
    here = _f(cert.get("thresholds", {}).get(gate, {}).get("value"))
    best = tuned.best
    return {"svg": Markup(plot), "reason": "", "tuned": best,
            "saving": (1 - best.threshold / here) if best and here else None,
            "mu_range": tuned.mu_range, "stored": stored if isinstance(stored, Mapping) else None}


def _convergence(cert: Mapping[str, Any]) -> list[dict[str, Any]]:
    out = []
    for name, b in cert.get("bounds", {}).items():
        hist = [(h[0], v) for h in b.get("history", []) if len(h) == 2
                for v in [_f(h[1])] if v is not None and math.isfinite(v)]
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


def _trace_plots(check: Mapping[str, Any], cert: Mapping[str, Any]) -> list[Markup]:
    runs = [r for r in _runs(check.get("traces")) if "t" in r][:MAX_TRACES]
    ubar = _f(cert.get("gains", {}).get("ultimate_bound"))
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
                  for i, r in enumerate(runs) if _f(r.get("T_b")) is not None][:2]
        plots.append(Markup(svg.line_plot(series, title=title, xlabel="t (s)", ylabel=ylabel,
                                          rules=rules, ylog=ylog, width=560, height=300)))
    return plots


MAX_ROWS = 64
"""Rows of a per-run table shown in a check (the certificate keeps all of them)."""


def _compact(v: Any, depth: int = 0) -> str:
    """One line for a nested value: ``{a = 1; b = [1, 2]}``."""
    if isinstance(v, Mapping):
        inner = "; ".join(f"{k} = {_compact(x, depth + 1)}" for k, x in v.items())
        return f"{{{inner}}}" if depth else inner
    if isinstance(v, (list, tuple)):
        shown = ", ".join(_compact(x, depth + 1) for x in v[:12])
        return f"[{shown}{', …' if len(v) > 12 else ''}]" + (
            f" ({len(v)})" if len(v) > 12 else "")
    return num(v, 5)


def _field(key: str, v: Any) -> dict[str, Any]:
    """How the template shows one field of a check."""
    if isinstance(v, list) and v and all(isinstance(x, str) for x in v):
        return {"key": key, "kind": "list", "items": v}
    if isinstance(v, list) and v and all(isinstance(x, Mapping) for x in v):
        cols = list(dict.fromkeys(k for row in v for k in row))
        rows = [[_compact(row.get(c), 1) for c in cols] for row in v[:MAX_ROWS]]
        return {"key": key, "kind": "table", "columns": cols, "rows": rows,
                "more": max(0, len(v) - MAX_ROWS)}
    if isinstance(v, str) and len(v) > 40:
        return {"key": key, "kind": "text", "text": v}
    if isinstance(v, (Mapping, list, tuple)):
        return {"key": key, "kind": "text", "text": _compact(v)}
    return {"key": key, "kind": "scalar", "text": num(v, 5)}


def _checks(cert: Mapping[str, Any]) -> list[dict[str, Any]]:
    checks = cert.get("checks") or {}
    out = []
    for key in [*CHECKS, *(k for k in checks if k not in CHECKS)]:
        c = checks.get(key)
        if not isinstance(c, Mapping):
            out.append({"key": key, "title": CHECKS.get(key, key), "run": False,
                        "status": "not run", "css": "skip", "fields": [], "plots": []})
            continue
        fields = [_field(k, v) for k, v in c.items() if k not in ("status", "traces")]
        out.append({"key": key, "title": CHECKS.get(key, key), "run": True,
                    "status": str(c.get("status", "?")), "css": status_class(c.get("status")),
                    "fields": fields, "plots": _trace_plots(c, cert)})
    return out


def _provenance(cert: Mapping[str, Any]) -> dict[str, Any]:
    command = cert.get("command")
    if not command:
        resolved = cert.get("spec", {}).get("resolved", {})
        flags = {"controller.kv": "--kv", "controller.mu": "--mu",
                 "sampling.samples": "--samples", "sampling.seed": "--seed",
                 "controller.theorem": "--theorem"}
        parts = ["rctcert", "check", str(cert.get("spec", {}).get("path", "SPEC"))]
        for key, flag in flags.items():
            e = resolved.get(key, {})
            if e.get("source") == "flag":
                parts += [flag, str(e.get("value"))]
        command = " ".join(parts)
        synthesised = True
    else:
        synthesised = False
    return {"versions": cert.get("versions", {}), "command": command,
            "synthesised": synthesised, "schema": cert.get("schema"),
            "created": cert.get("created"), "digest": cert.get("digest")}


__all__ = ["REPORT_NAME", "build_context", "num", "render_html", "write_report"]
