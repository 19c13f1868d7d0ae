"""JUnit XML from a certificate, for CI dashboards: one test case per threshold and check.

- A threshold that gates passes when k_v exceeds it and fails otherwise, with both numbers
  in the message. A threshold that does not gate (another theorem's, Lemma 1's,
  Corollary 2's closed forms) is informational: it passes when k_v exceeds it and is
  otherwise *skipped* with the numbers, so that the report's failure count matches the
  certificate's verdict and exit code (``strict=True`` makes those failures too). An
  as-printed threshold is always skipped: it is kept for the audit, never for a verdict.
  Without a gain every threshold is skipped ("no k_v given").
- A check (Corollary 2 SDP, Riccati frozen and along trajectories, simulation) passes,
  fails or errors by its status, is skipped when its status says so, and is skipped as
  "not run" when the certificate does not have it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any
from xml.etree import ElementTree as ET

from rctcert.report.numbers import as_float
from rctcert.status import CheckStatus, check_status

CHECKS = {
    "corollary2_sdp": "Corollary 2 SDP",
    "riccati_frozen": "Riccati (frozen configurations)",
    "riccati_trajectories": "Riccati (along trajectories)",
    "simulation": "closed-loop simulation",
}
"""The checks a certificate may carry, in report order, with their titles."""

OUTCOMES = {CheckStatus.PASS: "pass", CheckStatus.FAIL: "fail",
            CheckStatus.INCONCLUSIVE: "skip", CheckStatus.SOLVER_ERROR: "error"}
"""JUnit outcome of each check status: exactly the closed set, nothing else is a pass."""


def status_class(status: Any) -> str:
    """``pass``, ``fail``, ``skip`` or ``error`` for a :class:`CheckStatus`.

    A value outside the set (a solver's own "optimal", a typo, a hand edit) is an error,
    never a pass.
    """
    try:
        return OUTCOMES[check_status(status)]
    except ValueError:
        return "error"


def _g(v: Any) -> str:
    x = as_float(v)
    return "?" if x is None else f"{x:.6g}"


def _summary(check: Mapping[str, Any]) -> str:
    """The numbers of a check, ``key = value`` (six digits), then its reason and problems."""
    parts = [f"{k} = {_g(v)}" for k, v in check.items()
             if k not in ("status", "seconds") and as_float(v) is not None]
    text = ", ".join(parts)
    if check.get("reason"):
        text += f"; {check['reason']}"
    problems = check.get("problems")
    if isinstance(problems, list) and problems:
        text += "; problems: " + "; ".join(str(p) for p in problems)
    return text


def _details(check: Mapping[str, Any]) -> str:
    """Every scalar field of a check, one per line (the failure's body)."""
    return "\n".join(f"{k}: {v}" for k, v in check.items()
                     if k not in ("status", "traces") and not isinstance(v, (Mapping, list)))


def render_junit(cert: Mapping[str, Any], *, strict: bool = False) -> str:
    """The JUnit XML document (UTF-8 text) of ``cert``.

    Args:
        cert: A certificate.
        strict: Report non-gating thresholds that k_v does not exceed as failures.

    """
    kv = as_float(cert.get("gains", {}).get("kv"))
    gate = cert.get("gating_theorem")
    cases: list[tuple[str, str, str, str, str]] = []  # (classname, name, outcome, msg, text)
    for name, t in cert.get("thresholds", {}).items():
        value = as_float(t.get("value"))
        label = f"{name} ({t.get('title', '')})" if t.get("title") else name
        detail = f"formula: {t.get('formula', '')}\ndominant term: {t.get('dominant', '')}"
        if t.get("printed"):
            cases.append(("rctcert.thresholds", label, "skip",
                          f"as printed in the paper, kept for the audit only "
                          f"({name} = {_g(value)} 1/s)", detail))
        elif kv is None:
            cases.append(("rctcert.thresholds", label, "skip",
                          f"no k_v given: {name} = {_g(value)} 1/s is the gain needed", detail))
        elif value is None or not math.isfinite(value):
            cases.append(("rctcert.thresholds", label, "error",
                          f"{name} is not a finite number ({t.get('value')!r})", detail))
        elif kv > value:
            cases.append(("rctcert.thresholds", label, "pass", "", detail))
        else:
            msg = (f"k_v = {_g(kv)} 1/s does not exceed {name} = {_g(value)} 1/s "
                   f"(k_v/{name} = {kv / value:.4g})")
            if name == gate or strict:
                cases.append(("rctcert.thresholds", label, "fail",
                              msg + (" — this threshold gates" if name == gate else ""), detail))
            else:
                cases.append(("rctcert.thresholds", label, "skip",
                              f"{msg}; informational, {gate} gates", detail))
    checks = cert.get("checks", {}) or {}
    for key in [*CHECKS, *(k for k in checks if k not in CHECKS)]:
        title = CHECKS.get(key, key)
        c = checks.get(key)
        if not isinstance(c, Mapping):
            cases.append(("rctcert.checks", f"{key} ({title})", "skip", "not run", ""))
            continue
        outcome = status_class(c.get("status"))
        msg = f"status {c.get('status')!r}" + (f": {_summary(c)}" if _summary(c) else "")
        cases.append(("rctcert.checks", f"{key} ({title})", outcome,
                      "" if outcome == "pass" else msg, _details(c)))

    counts = {k: sum(1 for c in cases if c[2] == k) for k in ("fail", "error", "skip")}
    suites = ET.Element("testsuites", name="rctcert", tests=str(len(cases)),
                        failures=str(counts["fail"]), errors=str(counts["error"]),
                        skipped=str(counts["skip"]))
    robot = cert.get("robot", {}).get("name", "?")
    suite = ET.SubElement(suites, "testsuite", name=f"rctcert {robot}", tests=str(len(cases)),
                          failures=str(counts["fail"]), errors=str(counts["error"]),
                          skipped=str(counts["skip"]), timestamp=str(cert.get("created", "")))
    props = ET.SubElement(suite, "properties")
    for k, v in (("verdict", cert.get("verdict")), ("gating_theorem", gate), ("kv", kv),
                 ("margin", cert.get("margin")), ("spec", cert.get("spec", {}).get("path")),
                 ("spec_sha256", cert.get("spec", {}).get("sha256")),
                 ("urdf_sha256", cert.get("robot", {}).get("urdf_sha256")),
                 ("schema", cert.get("schema")), ("command", cert.get("command"))):
        ET.SubElement(props, "property", name=k, value="" if v is None else str(v))
    for classname, name, outcome, msg, text in cases:
        case = ET.SubElement(suite, "testcase", classname=classname, name=name, time="0")
        tag = {"fail": "failure", "error": "error", "skip": "skipped"}.get(outcome)
        if tag:
            el = ET.SubElement(case, tag, message=msg)
            if outcome != "skip":
                el.set("type", "rctcert." + tag)
                el.text = msg + ("\n" + text if text else "")
    ET.indent(suites)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(suites, encoding="unicode") \
        + "\n"


__all__ = ["CHECKS", "render_junit", "status_class"]
