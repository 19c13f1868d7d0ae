"""Where the command line prints, and how a command ends on bad input.

Results go to stdout (:data:`out_console`); warnings, errors and the progress bar to
stderr (:data:`err_console`). What is printed is built by :mod:`rctcert.report.terminal`.
"""

from __future__ import annotations

from pathlib import Path

import typer
from rich.console import Console, RenderableType
from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

from rctcert.errors import InputError
from rctcert.report import terminal

out_console = Console()
err_console = Console(stderr=True)


def show(renderable: RenderableType) -> None:
    """Print a table (or any renderable) on stdout, with the console's defaults."""
    out_console.print(renderable)


def say(line: str) -> None:
    """Print a plain line (never read as markup) on stdout."""
    out_console.print(line, highlight=False, markup=False)


def say_markup(markup: str) -> None:
    """Print a line of rich markup on stdout."""
    out_console.print(markup, highlight=False)


def note(line: str) -> None:
    """Print a plain line (never read as markup) on stderr."""
    err_console.print(line, highlight=False, markup=False)


def note_markup(markup: str) -> None:
    """Print a paragraph of rich markup on stderr (soft-wrapped: the terminal wraps it)."""
    err_console.print(markup, highlight=False, soft_wrap=True)


def fail_input(err: InputError) -> typer.Exit:
    """Print ``err`` on stderr; the exit (code 2) for the command to raise."""
    note_markup(terminal.error_markup(str(err)))
    return typer.Exit(2)


def print_warnings(warnings: object) -> None:
    """Each warning of a certificate (or of ``init``) as one paragraph on stderr."""
    for text in warnings if isinstance(warnings, (list, tuple)) else ():
        note_markup(terminal.warning_markup(text))


def write_error(path: Path, err: OSError) -> InputError:
    """The bad-input error for a file or folder that cannot be written."""
    return InputError(f"cannot write {path}: {err.strerror or err}. Choose a folder you can "
                      "write to (--out).", source=str(path))


def progress() -> Progress:
    """A transient progress bar on stderr, counting sampled configurations."""
    return Progress(TextColumn("[progress.description]{task.description}"), BarColumn(),
                    TextColumn("{task.completed}/{task.total} configurations"),
                    TimeRemainingColumn(), console=err_console, transient=True)


__all__ = ["err_console", "fail_input", "note", "note_markup", "out_console", "print_warnings",
           "progress", "say", "say_markup", "show", "write_error"]
