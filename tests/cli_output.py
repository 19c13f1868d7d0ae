"""Shared by the CLI tests: what a CliRunner run printed, for assertion messages."""

from __future__ import annotations

import traceback

from typer.testing import Result


def explain(result: Result) -> str:
    """The output of a run, and the traceback of an exception that escaped, if any."""
    text = f"exit code {result.exit_code}\n--- output ---\n{result.output}"
    exc = result.exception
    if exc is not None and not isinstance(exc, SystemExit):
        text += "\n--- exception ---\n" + "".join(
            traceback.format_exception(type(exc), exc, exc.__traceback__))
    return text
