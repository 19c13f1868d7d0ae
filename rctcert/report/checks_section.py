"""The checks section of the HTML report: each check of a certificate as fields and plots.

A check is a mapping with ``status`` and fields of any shape; every field is shown, by
its shape: a list of strings (``problems``) as a bullet list, a list of mappings
(``runs``) as a table, long text as a paragraph, nested values on one line, scalars as
numbers. ``traces`` become plots (:func:`rctcert.report.figures.trace_plots`). The known
checks come first, in :data:`rctcert.report.junit.CHECKS` order, "not run" when absent.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from rctcert.report.figures import trace_plots
from rctcert.report.junit import CHECKS, status_class
from rctcert.report.numbers import num

MAX_ROWS = 64
"""Rows of a per-run table shown in a check (the certificate keeps all of them)."""


def compact(v: Any, depth: int = 0) -> str:
    """One line for a nested value: ``{a = 1; b = [1, 2]}``."""
    if isinstance(v, Mapping):
        inner = "; ".join(f"{k} = {compact(x, depth + 1)}" for k, x in v.items())
        return f"{{{inner}}}" if depth else inner
    if isinstance(v, (list, tuple)):
        shown = ", ".join(compact(x, depth + 1) for x in v[:12])
        return f"[{shown}{', …' if len(v) > 12 else ''}]" + (
            f" ({len(v)})" if len(v) > 12 else "")
    return num(v, 5)


def field(key: str, v: Any) -> dict[str, Any]:
    """How the template shows one field of a check."""
    if isinstance(v, list) and v and all(isinstance(x, str) for x in v):
        return {"key": key, "kind": "list", "items": v}
    if isinstance(v, list) and v and all(isinstance(x, Mapping) for x in v):
        cols = list(dict.fromkeys(k for row in v for k in row))
        rows = [[compact(row.get(c), 1) for c in cols] for row in v[:MAX_ROWS]]
        return {"key": key, "kind": "table", "columns": cols, "rows": rows,
                "more": max(0, len(v) - MAX_ROWS)}
    if isinstance(v, str) and len(v) > 40:
        return {"key": key, "kind": "text", "text": v}
    if isinstance(v, (Mapping, list, tuple)):
        return {"key": key, "kind": "text", "text": compact(v)}
    return {"key": key, "kind": "scalar", "text": num(v, 5)}


def checks(cert: Mapping[str, Any]) -> list[dict[str, Any]]:
    """Every check of ``cert`` (the known ones always), as the template shows it."""
    stored = cert.get("checks") or {}
    out: list[dict[str, Any]] = []
    for key in [*CHECKS, *(k for k in stored if k not in CHECKS)]:
        c = stored.get(key)
        if not isinstance(c, Mapping):
            out.append({"key": key, "title": CHECKS.get(key, key), "run": False,
                        "status": "not run", "css": "skip", "fields": [], "plots": []})
            continue
        fields = [field(k, v) for k, v in c.items() if k not in ("status", "traces")]
        out.append({"key": key, "title": CHECKS.get(key, key), "run": True,
                    "status": str(c.get("status", "?")), "css": status_class(c.get("status")),
                    "fields": fields, "plots": trace_plots(c, cert)})
    return out


__all__ = ["MAX_ROWS", "checks", "compact", "field"]
