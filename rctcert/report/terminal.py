"""What ``rctcert`` prints in a terminal: plain functions from result data to tables and text.

The command line only prints what these return. Tables are :class:`rich.table.Table`;
text is either plain (``*_line``: printed as it is) or rich console markup
(``*_markup``: colours and bold, every piece of user input escaped).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import TYPE_CHECKING, Any

from rich.markup import escape
from rich.table import Table

if TYPE_CHECKING:
    from rctcert.robot.catalog import BundledRobot

CHECK_FIELDS = ("k_min", "margin", "max_ratio", "scenarios", "worst_seed")
"""The fields of a check shown in its row of the checks table, when it has them."""


def short(value: object) -> str:
    """A float to four significant digits; anything else as it is."""
    return f"{value:.4g}" if isinstance(value, float) else str(value)


def error_markup(message: str) -> str:
    """An error (bad input) for stderr; the message may quote keys like ``[region]``."""
    return f"[bold red]error:[/] {escape(message)}"


def warning_markup(text: object) -> str:
    """One warning of a certificate (or of ``init``) as one paragraph."""
    return f"[bold yellow]warning:[/] {escape(str(text))}"


def bounds_table(cert: Mapping[str, Any]) -> Table:
    """The bound constants of a certificate: value, unit and how each was obtained."""
    table = Table(title=f"Bound constants ({cert['sampling']['samples']} sampled q, "
                        f"{cert['sampling']['method']})")
    for col in ("constant", "value", "unit", "method"):
        table.add_column(col, justify="right" if col == "value" else "left")
    for name, b in cert["bounds"].items():
        table.add_row(f"{b['symbol']} ({name})", f"{b['value']:.5g}", b["unit"], b["method"])
    return table


def thresholds_table(cert: Mapping[str, Any]) -> Table:
    """The thresholds of a certificate, the gating one marked, with their dominant terms."""
    table = Table(title="Thresholds (1/s)")
    for col in ("threshold", "value", "dominant term"):
        table.add_column(col, justify="right" if col == "value" else "left")
    for name, t in cert["thresholds"].items():
        label = name + (" [dim](as printed, not used)[/]" if t.get("printed") else "")
        mark = " ◀ gates" if name == cert["gating_theorem"] else ""
        value = "—" if t.get("value") is None else f"{t['value']:.5g}"
        table.add_row(label + mark, value, escape(str(t.get("dominant", ""))))
    return table


def checks_table(cert: Mapping[str, Any]) -> Table | None:
    """The independent checks of a certificate and their key numbers; None without any."""
    if not cert.get("checks"):
        return None
    table = Table(title="Independent checks")
    for col in ("check", "status", "result"):
        table.add_column(col)
    for name, c in cert["checks"].items():
        detail = ", ".join(f"{k} = {short(c[k])}" for k in CHECK_FIELDS if c.get(k) is not None)
        table.add_row(name, c.get("status", "?"), detail)
    return table


def check_tables(cert: Mapping[str, Any]) -> list[Table]:
    """The tables ``rctcert check`` prints after a run: bounds, thresholds, checks."""
    checks = checks_table(cert)
    return [bounds_table(cert), thresholds_table(cert), *([checks] if checks else [])]


def verdict_markup(cert: Mapping[str, Any]) -> str:
    """The verdict in its colour, then the certificate's summary."""
    colour = {"pass": "green", "fail": "red"}.get(cert["verdict"], "yellow")
    return f"[bold {colour}]{cert['verdict'].upper()}[/]: {escape(cert['summary'])}"


def comparison_markup(cert: Mapping[str, Any]) -> str:
    """The note comparing the theorems' thresholds (printed as markup, as it always was)."""
    return str(cert["comparison"]["note"])


def cached_line(cert: Mapping[str, Any]) -> str:
    """The verdict of a certificate taken from the cache, and how to recompute it."""
    return (f"{cert['verdict'].upper()}: {cert['summary']} (cached run of "
            f"{cert['created']}; --no-cache recomputes)")


def scenario_line(seed: int, passed: bool, checks: Mapping[str, Any]) -> str:
    """The outcome of one simulated scenario and its scalar checks."""
    word = "PASS" if passed else "FAIL"
    return f"{word}: scenario {seed} " + ", ".join(
        f"{k} = {short(v)}" for k, v in checks.items() if not isinstance(v, dict))


def robots_table(robots: Iterable[BundledRobot]) -> Table:
    """The bundled robots, with their default locks and payload frames."""
    table = Table(title="Bundled robots (rctcert check NAME --spec FILE, or robot = NAME)")
    for col in ("name", "locked by default", "payload frame", "description"):
        table.add_column(col)
    for entry in robots:
        table.add_row(entry.name, ", ".join(entry.lock_joints) or "-",
                      entry.payload_frame or "last link", entry.description)
    return table


def incomplete_markup(problems: list[str]) -> str:
    """``init``: the values the URDF lacks (written as nan in the starter spec)."""
    return (f"[bold red]incomplete:[/] the URDF lacks {len(problems)} "
            f"value{'s' if len(problems) > 1 else ''}, written as nan: "
            + escape("; ".join(problems)) + ". Replace each nan before `rctcert check`.")


def cannot_certify_markup(urdf: str, gap: str) -> str:
    """``init``: why the URDF cannot be certified as it is (e.g. no inertial data)."""
    return f"[bold red]cannot certify:[/] {escape(urdf)}: {escape(gap)}."


__all__ = ["CHECK_FIELDS", "bounds_table", "cached_line", "cannot_certify_markup",
           "check_tables", "checks_table", "comparison_markup", "error_markup",
           "incomplete_markup", "robots_table", "scenario_line", "short", "thresholds_table",
           "verdict_markup", "warning_markup"]
