"""The ``rctcert`` command line: parses, calls the library, renders. Nothing else.

Exit codes: 0 pass (or thresholds computed when no gain is given), 1 fail, 2 bad input.
Precedence of values: flag > spec file > URDF > default; the certificate records which.

Each command is a function in the module of its family, registered on :data:`app` here in
the order ``--help`` lists them: :mod:`.check`; :mod:`.certificates` (report, verify);
:mod:`.tune`; :mod:`.simulate`; :mod:`.start` (robots, init). :mod:`.runs` turns arguments
into a run, :mod:`.console` prints what :mod:`rctcert.report.terminal` renders.
"""

from __future__ import annotations

import sys
from typing import Annotated

import typer

from rctcert import __version__
from rctcert.cli import certificates, check, simulate, start, tune
from rctcert.cli.console import err_console, note, show
from rctcert.errors import InputError

app = typer.Typer(
    name="rctcert",
    help="Certify the gains of a robust computed-torque controller from a URDF and "
    "uncertainty bounds.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


def _version(value: bool) -> None:
    if value:
        show(f"rctcert {__version__}")
        raise typer.Exit(0)


@app.callback()
def _main(
    version: Annotated[bool, typer.Option("--version", callback=_version, is_eager=True,
                                          help="Print the version and exit.")] = False,
) -> None:
    """Certify robust computed-torque gains (k_life, k_relax, Samson's original)."""


for _command in (check.check, certificates.report, certificates.verify, tune.tune,
                 simulate.simulate, start.robots, start.init):
    app.command()(_command)


def main() -> None:
    """Console-script entry point: no traceback reaches a user for bad input."""
    from rctcert.threads import one_blas_thread  # loads numpy: not for `import rctcert.cli`

    try:
        with one_blas_thread():
            app()
    except InputError as err:  # pragma: no cover - commands catch their own
        note(f"error: {err}")
        sys.exit(2)
    except KeyboardInterrupt:  # pragma: no cover
        err_console.print("interrupted")
        sys.exit(130)


__all__ = ["app", "main"]
