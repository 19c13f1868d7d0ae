"""``rctcert report`` and ``rctcert verify``: work from a certificate.json alone."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from rctcert.cli.console import fail_input, note, say, write_error
from rctcert.errors import InputError
from rctcert.files import write_atomic


def report(
    certificate: Annotated[Path, typer.Argument(help="A certificate.json.")],
    out: Annotated[Path | None, typer.Option(
        help="Folder for report.html (default: beside the certificate).")] = None,
    junit: Annotated[Path | None, typer.Option(help="Also write JUnit XML here.")] = None,
) -> None:
    """Render report.html again from a certificate alone."""
    from rctcert.certificate.verify import read_certificate
    from rctcert.report import render_junit, write_report

    folder = out if out is not None else certificate.parent
    try:
        data = read_certificate(certificate)
        path = write_report(data, folder)
        if junit is not None:
            write_atomic(junit, render_junit(data))
    except InputError as err:
        raise fail_input(err) from None
    except OSError as err:
        raise fail_input(write_error(folder, err)) from None
    say(f"report: {path}")


def verify(
    certificate: Annotated[Path, typer.Argument(help="A certificate.json written by check.")],
    base_dir: Annotated[Path | None, typer.Option(
        help="Resolve relative paths in the certificate against this folder "
        "(default: the working directory).")] = None,
    proof: Annotated[bool, typer.Option(
        "--proof", help="Also re-evaluate every leaf of the proof artefact (proof.npz) that "
        "`check --prove` wrote beside the certificate.")] = False,
) -> None:
    """Re-check a certificate: file hashes, thresholds from its bounds, verdict, digest."""
    from rctcert.certificate.verify import verify as run_verify

    try:
        rep = run_verify(certificate, base_dir=base_dir, proof=proof)
    except InputError as err:
        raise fail_input(err) from None
    (say if rep.ok else note)(rep.render())
    raise typer.Exit(rep.exit_code)


__all__ = ["report", "verify"]
