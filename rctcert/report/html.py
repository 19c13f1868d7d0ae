"""The HTML report: one self-contained file rendered from a certificate alone.

``render_html(cert)`` fills ``templates/report.html.j2`` with the view model of
:func:`rctcert.report.view.build_context`: inline CSS, inline SVG plots, no script, no
font, no link to anything outside the file, so it opens offline, in a CI artefact viewer
and on paper. ``write_report`` writes it as ``report.html``.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import jinja2

from rctcert.files import write_atomic
from rctcert.report.numbers import num, percent, share
from rctcert.report.view import build_context

REPORT_NAME = "report.html"
"""The report's file name in its folder, beside ``certificate.json``."""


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
    env.filters["pct"] = percent
    env.filters["share"] = share
    return env


def render_html(cert: Mapping[str, Any]) -> str:
    """The report page of ``cert`` (deterministic: the same certificate gives the same bytes)."""
    return _environment().get_template("report.html.j2").render(**build_context(cert))


def write_report(cert: Mapping[str, Any], out_dir: str | Path) -> Path:
    """Write ``report.html`` into ``out_dir`` (created if needed); return its path."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / REPORT_NAME
    return write_atomic(path, render_html(cert))


__all__ = ["REPORT_NAME", "render_html", "write_report"]
