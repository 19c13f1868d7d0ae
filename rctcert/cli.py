"""The ``rctcert`` command line: parses, calls the library, renders. Nothing else.

Exit codes: 0 pass (or thresholds computed when no gain is given), 1 fail, 2 bad input.
Precedence of values: flag > spec file > URDF > default; the certificate records which.
"""

from __future__ import annotations

import os
import shlex
import sys
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn
from rich.table import Table

from rctcert import __version__
from rctcert.errors import InputError

app = typer.Typer(
    name="rctcert",
    help="Certify the gains of a robust computed-torque controller from a URDF and "
    "uncertainty bounds.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
out_console = Console()
err_console = Console(stderr=True)


def _fail_input(err: InputError) -> typer.Exit:
    # The message quotes user input (file names, keys like [region]): never read it as markup.
    err_console.print(f"[bold red]error:[/] {escape(str(err))}", highlight=False, soft_wrap=True)
    return typer.Exit(2)


def _write_error(path: Path, err: OSError) -> InputError:
    return InputError(f"cannot write {path}: {err.strerror or err}. Choose a folder you can "
                      "write to (--out).", source=str(path))


def _version(value: bool) -> None:
    if value:
        out_console.print(f"rctcert {__version__}")
        raise typer.Exit(0)


@app.callback()
def _main(
    version: Annotated[bool, typer.Option("--version", callback=_version, is_eager=True,
                                          help="Print the version and exit.")] = False,
) -> None:
    """Certify robust computed-torque gains (k_life, k_relax, Samson's original)."""


@app.command()
def check(
    target: Annotated[str, typer.Argument(
        help="A spec file (.toml), or a robot (bundled name or URDF path) with --spec.")],
    spec: Annotated[Path | None, typer.Option(
        "--spec", help="Spec file, when TARGET is a robot.")] = None,
    kv: Annotated[float | None, typer.Option(help="k_v (1/s); overrides [controller].kv.")] = None,
    mu: Annotated[float | None, typer.Option(help="μ (1/s); overrides [controller].mu.")] = None,
    samples: Annotated[int | None, typer.Option(
        help="Configurations to sample; overrides [sampling].samples.")] = None,
    seed: Annotated[int | None, typer.Option(help="Sampling seed; overrides [sampling].seed.")]
    = None,
    theorem: Annotated[str | None, typer.Option(
        help="living | relaxed | original | best; overrides [controller].theorem.")] = None,
    out: Annotated[Path | None, typer.Option(
        help="Output folder for certificate.json (default reports/<spec name>).")] = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No table, no progress.")] = False,
) -> None:
    """Compute the bound constants and thresholds, and gate k_v against them."""
    from rctcert.check import check as run_check
    from rctcert.spec import load_spec

    try:
        spec_path, robot = _target(target, spec)
        overrides = {"controller.kv": kv, "controller.mu": mu, "sampling.samples": samples,
                     "sampling.seed": seed, "controller.theorem": theorem, "robot": robot}
        loaded = load_spec(spec_path, overrides)
        command = _command_line(target, spec, {"--kv": kv, "--mu": mu, "--samples": samples,
                                               "--seed": seed, "--theorem": theorem})
        if quiet:
            result = run_check(loaded, command=command)
        else:
            with _progress() as bar:
                task = bar.add_task("bounds", total=loaded.sampling.samples)
                result = run_check(loaded, command=command,
                                   progress=lambda _s, done, _t: bar.update(task, completed=done))
    except InputError as err:
        raise _fail_input(err) from None
    cert = result.certificate
    folder = out if out is not None else Path("reports") / spec_path.stem
    try:
        path = cert.write(folder)
    except OSError as err:
        raise _fail_input(_write_error(folder, err)) from None
    if not quiet:
        _render(result)
        out_console.print(f"certificate: {path}", highlight=False, markup=False)
    raise typer.Exit(cert.exit_code)


def _command_line(target: str, spec: Path | None, flags: dict[str, object]) -> str:
    """The command that reproduces a run (recorded in the certificate)."""
    words = ["rctcert", "check", target]
    if spec is not None:
        words += ["--spec", str(spec)]
    for flag, value in flags.items():
        if value is not None:
            words += [flag, str(value)]
    return " ".join(shlex.quote(w) for w in words)


def _target(target: str, spec: Path | None) -> tuple[Path, str | None]:
    """(spec file, robot override) from ``check TARGET [--spec FILE]``."""
    if spec is None:
        if not target.endswith(".toml"):
            raise InputError(
                f"{target!r} is not a spec file. Give a spec (`rctcert check specs/ur5.toml`) "
                f"or a robot with a spec (`rctcert check {target} --spec spec.toml`); "
                f"`rctcert init {target}` writes a starter spec.", where="check TARGET")
        return Path(target), None
    robot = target
    if robot.endswith((".urdf", ".xml")) or os.sep in robot:
        robot = str(Path(robot).resolve())  # relative to the working directory, not the spec
    return spec, robot


def _progress() -> Progress:
    return Progress(TextColumn("[progress.description]{task.description}"), BarColumn(),
                    TextColumn("{task.completed}/{task.total} configurations"),
                    TimeRemainingColumn(), console=err_console, transient=True)


def _render(result: object) -> None:
    from rctcert.check import Result

    assert isinstance(result, Result)
    d = result.certificate.data
    bounds = Table(title=f"Bound constants ({d['sampling']['samples']} sampled q, "
                         f"{d['sampling']['method']})")
    for col in ("constant", "value", "unit", "method"):
        bounds.add_column(col, justify="right" if col == "value" else "left")
    for name, b in d["bounds"].items():
        bounds.add_row(f"{b['symbol']} ({name})", f"{b['value']:.5g}", b["unit"], b["method"])
    out_console.print(bounds)
    ths = Table(title="Thresholds (1/s)")
    for col in ("threshold", "value", "dominant term"):
        ths.add_column(col, justify="right" if col == "value" else "left")
    for name, t in d["thresholds"].items():
        label = name + (" [dim](as printed, not used)[/]" if t["printed"] else "")
        mark = " ◀ gates" if name == d["gating_theorem"] else ""
        ths.add_row(label + mark, f"{t['value']:.5g}", t["dominant"])
    out_console.print(ths)
    colour = {"pass": "green", "fail": "red"}.get(d["verdict"], "yellow")
    out_console.print(f"[bold {colour}]{d['verdict'].upper()}[/]: {escape(d['summary'])}",
                      highlight=False)
    out_console.print(d["comparison"]["note"], highlight=False)


@app.command()
def robots() -> None:
    """List the bundled robots."""
    from rctcert.catalog import BUNDLED

    table = Table(title="Bundled robots (rctcert check NAME --spec FILE, or robot = NAME)")
    for col in ("name", "locked by default", "payload frame", "description"):
        table.add_column(col)
    for entry in BUNDLED.values():
        table.add_row(entry.name, ", ".join(entry.lock_joints) or "-",
                      entry.payload_frame or "last link", entry.description)
    out_console.print(table)


@app.command()
def init(
    robot: Annotated[str, typer.Argument(help="Bundled robot name or URDF path.")],
    out: Annotated[Path | None, typer.Option(
        help="Write the spec here instead of printing it.")] = None,
) -> None:
    """Write a commented starter spec with the URDF's joint limits filled in."""
    from rctcert.robot import open_robot
    from rctcert.spec import init_spec_text

    try:
        src = open_robot(robot, base_dir=Path.cwd(), lock_joints=(), source="rctcert init")
    except InputError as err:
        raise _fail_input(err) from None
    joints = [(j.name, j.lower, j.upper, j.velocity) for j in src.urdf.movable()]
    written = robot if robot in _bundled_names() else str(Path(robot).resolve())
    text = init_spec_text(written, joints, lock_joints=src.locked,
                          payload_frame=src.default_payload_frame)
    if out is None:
        sys.stdout.write(text)
        return
    try:
        out.write_text(text, encoding="utf-8")
    except OSError as err:
        raise _fail_input(_write_error(out, err)) from None
    err_console.print(f"wrote {out}", highlight=False, markup=False)


def _bundled_names() -> set[str]:
    from rctcert.catalog import BUNDLED

    return set(BUNDLED)


def main() -> None:
    """Console-script entry point: no traceback reaches a user for bad input."""
    try:
        app()
    except InputError as err:  # pragma: no cover - commands catch their own
        err_console.print(f"error: {err}", highlight=False, markup=False)
        sys.exit(2)
    except KeyboardInterrupt:  # pragma: no cover
        err_console.print("interrupted")
        sys.exit(130)
