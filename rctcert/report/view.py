"""The HTML report's view model: what the page shows, chosen and formatted from a certificate.

:func:`build_context` turns a certificate (the JSON document, loaded) into the mapping
the template (``templates/report.html.j2``) renders; figures come from
:mod:`rctcert.report.figures`, the checks section from :mod:`rctcert.report.checks_section`.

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
  "seed" or "label", "T_b": s}`` (the array names of :class:`rctcert.checks.trace.Trace`);
  ``s_norm`` is drawn against the ultimate bound, ``L_ratio`` against Lemma 1's bound 1,
  ``cor2_eig`` against 0. Lists of strings (``problems``) become bullet lists, lists of
  mappings (``runs``) tables, nested mappings one line each;
- thresholds such as ``k_sdp`` and ``k_empirical`` appear with the others;
- ``tune``: the :meth:`rctcert.tune_result.TuneResult.to_dict` of a tuning run.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from rctcert import __version__
from rctcert.report import figures
from rctcert.report.checks_section import checks
from rctcert.report.numbers import as_float
from rctcert.rounding import exceeds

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
"""Fields of a bound that later schemas add, shown with the bound when present."""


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
        "w_terms": figures.w_terms(cert),
        "pointwise": _pointwise(cert),
        "thresholds": _thresholds(cert),
        "comparison": comparison,
        "audit": _audit(cert),
        "mu_plot": figures.mu_plot(cert),
        "tradeoff": figures.tradeoff(cert),
        "convergence": figures.convergence(cert),
        "proof": figures.proof(cert),
        "checks": checks(cert),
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


def _pointwise(cert: Mapping[str, Any]) -> dict[str, Any] | None:
    """The pointwise products beside the product of their factors' sups (issue 12)."""
    note = cert.get("pointwise")
    if not isinstance(note, Mapping):
        return None
    bounds = cert.get("bounds", {})
    rows = []
    for name in note.get("constants", []):
        b = bounds.get(name, {})
        value, sups = as_float(b.get("value")), as_float(b.get("product_of_sups"))
        rows.append({"name": name, "symbol": b.get("symbol", name), "value": value,
                     "product_of_sups": sups, "unit": b.get("unit", ""),
                     "ratio": value / sups if value is not None and sups else None,
                     "used_in": b.get("used_in", []),
                     "used": b.get("used", True)})
    return {"statement": note.get("statement", ""), "rows": rows}


def _by_joint(v: Any, joints: Sequence[str]) -> Any:
    """A joint-keyed mapping as a list in model order; anything else as it is."""
    if isinstance(v, Mapping) and joints and set(v) <= set(joints):
        return [v.get(j) for j in joints]
    return v


def _thresholds(cert: Mapping[str, Any]) -> list[dict[str, Any]]:
    kv = as_float(cert.get("gains", {}).get("kv"))
    gate = cert.get("gating_theorem")
    out = []
    for name, t in cert.get("thresholds", {}).items():
        parts = [(k, as_float(v) or 0.0) for k, v in t.get("terms", {}).items()]
        value = as_float(t.get("value"))
        if kv is None or value is None:
            status = "none"
        else:
            status = "pass" if exceeds(kv, value) else "fail"
        out.append({
            "name": name, "title": t.get("title", ""), "formula": t.get("formula", ""),
            "value": t.get("value"), "unit": t.get("unit", "1/s"),
            "dominant": t.get("dominant", ""), "printed": bool(t.get("printed")),
            "gating": name == gate, "status": status,
            "bar": figures.terms_bar(parts, f"terms of {name}") if parts else None,
            "legend": figures.legend(parts),
        })
    return out


def _audit(cert: Mapping[str, Any]) -> list[dict[str, Any]]:
    rows = []
    for row in cert.get("audit", []):
        c, p = as_float(row.get("consistent")), as_float(row.get("printed"))
        rows.append({**row, "ratio": (p / c) if c and p is not None else None})
    return rows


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


__all__ = ["FUTURE_BOUND_FIELDS", "PER_JOINT", "UNITS", "build_context"]
