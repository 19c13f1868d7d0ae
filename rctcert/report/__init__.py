"""Reports rendered from a certificate alone: HTML (:mod:`.html`), JUnit XML (:mod:`.junit`).

The certificate is the single source of truth; a report is a view of it and can be
rendered again at any time (``rctcert report certificate.json``).
"""

from __future__ import annotations

from rctcert.report.html import REPORT_NAME, render_html, write_report
from rctcert.report.junit import render_junit

__all__ = ["REPORT_NAME", "render_html", "render_junit", "write_report"]
