"""The ``rctcert`` command line: parses, calls the library, renders. Nothing else.

Exit codes: 0 pass (or thresholds computed when no gain is given), 1 fail, 2 bad input.
Precedence of values: flag > spec file > URDF > default; the certificate records which.
"""

from __future__ import annotations

import shlex
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer
from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn
from rich.table import Table

from rctcert import __version__
from rctcert.errors import InputError
from rctcert.files import write_atomic
from rctcert.robot.catalog import is_path, locate

if TYPE_CHECKING:
    from rctcert.certificate import Certificate
    from rctcert.check import Result
    from rctcert.options import CheckOptions
    from rctcert.spec import Spec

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


def _print_warnings(warnings: object) -> None:
    """Each warning of a certificate (or of ``init``) as one paragraph on stderr."""
    for text in warnings if isinstance(warnings, (list, tuple)) else ():
        err_console.print(f"[bold yellow]warning:[/] {escape(str(text))}", highlight=False,
                          soft_wrap=True)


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
    html: Annotated[bool, typer.Option(
        "--html/--no-html", help="Write report.html beside certificate.json.")] = True,
    junit: Annotated[Path | None, typer.Option(
        help="Also write JUnit XML here: one test case per threshold and check.")] = None,
    no_cache: Annotated[bool, typer.Option(
        "--no-cache", help="Recompute even when an unchanged run is cached.")] = False,
    sdp: Annotated[bool, typer.Option(
        "--sdp/--no-sdp", help="Check Corollary 2 by SDP at the worst states.")] = True,
    riccati: Annotated[bool, typer.Option(
        "--riccati/--no-riccati", help="Solve Lemma 1's Riccati equation at those states.")]
    = True,
    scenarios: Annotated[int, typer.Option(
        min=0, help="Closed-loop simulations of real robots from the uncertainty set.")] = 4,
    empirical: Annotated[bool, typer.Option(
        "--empirical", help="Bisect k_v for the smallest gain every scenario passes "
        "(k_empirical; needs --scenarios > 0).")] = False,
    refine: Annotated[bool, typer.Option(
        "--refine/--no-refine", help="Push each q-dependent worst case further by local "
        "NLPs (IPOPT) from the worst samples.")] = True,
    until_converged: Annotated[bool, typer.Option(
        "--until-converged", help="Double the samples until every constant's last doubling "
        "moved it by at most 1 % (or --max-samples is reached).")] = False,
    max_samples: Annotated[int, typer.Option(
        min=2, help="Cap of --until-converged (Sobol points; as many iid again).")] = 65536,
    strict_inertia: Annotated[bool, typer.Option(
        "--strict-inertia", help="Refuse a URDF whose inertias break the triangle inequality "
        "(default: certify it with a warning); overrides strict_inertia in the spec.")]
    = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No table, no progress.")] = False,
) -> None:
    """Compute the bound constants and thresholds, and gate k_v against them."""
    from rctcert.options import CheckOptions
    from rctcert.report import render_junit, write_report
    from rctcert.spec import load_spec

    try:
        spec_path, robot = _target(target, spec)
        overrides = {"controller.kv": kv, "controller.mu": mu, "sampling.samples": samples,
                     "sampling.seed": seed, "controller.theorem": theorem, "robot": robot,
                     "strict_inertia": True if strict_inertia else None}
        loaded = load_spec(spec_path, overrides)
        options = CheckOptions(sdp=sdp, riccati=riccati, scenarios=scenarios, empirical=empirical,
                               until_converged=until_converged, max_samples=max_samples,
                               refine=refine)
        command = _command_line(target, spec, {
            "--kv": kv, "--mu": mu, "--samples": samples, "--seed": seed, "--theorem": theorem,
            "--scenarios": scenarios, "--no-sdp": None if sdp else "",
            "--no-riccati": None if riccati else "", "--empirical": "" if empirical else None,
            "--until-converged": "" if until_converged else None,
            "--no-refine": None if refine else "",
            "--max-samples": max_samples if until_converged else None,
            "--strict-inertia": "" if strict_inertia else None})
        cert, result = _certificate(loaded, command, no_cache=no_cache, quiet=quiet,
                                    options=options)
    except InputError as err:
        raise _fail_input(err) from None
    _print_warnings(cert.data.get("warnings", ()))
    folder = out if out is not None else Path("reports") / spec_path.stem
    try:
        path = cert.write(folder)
        if html:
            write_report(cert.data, folder)
        if junit is not None:
            junit.parent.mkdir(parents=True, exist_ok=True)
            write_atomic(junit, render_junit(cert.data))
    except OSError as err:
        raise _fail_input(_write_error(folder, err)) from None
    if not quiet:
        if result is not None:
            _render(result)
        else:
            out_console.print(f"{cert.verdict.upper()}: {cert.data['summary']} (cached run of "
                              f"{cert.data['created']}; --no-cache recomputes)",
                              highlight=False, markup=False)
        out_console.print(f"certificate: {path}", highlight=False, markup=False)
    raise typer.Exit(cert.exit_code)


def _certificate(loaded: Spec, command: str, *, no_cache: bool, quiet: bool,
                 options: CheckOptions | None = None) -> tuple[Certificate, Result | None]:
    """:func:`rctcert.certify` with a progress bar unless ``quiet``.

    Returns the sealed certificate and, when it was computed now, the full result (for the
    table).
    """
    from rctcert.pipeline import certify

    if quiet:
        run = certify(loaded, options=options, command=command, use_cache=not no_cache)
    else:
        with _progress() as bar:
            task = bar.add_task("bounds", total=loaded.sampling.samples)
            run = certify(loaded, options=options, command=command, use_cache=not no_cache,
                          progress=lambda _s, done, total: bar.update(task, completed=done,
                                                                      total=total))
    return run.certificate, run.result


def _command_line(target: str, spec: Path | None, flags: dict[str, object], *,
                  verb: str = "check") -> str:
    """The command that reproduces a run (recorded in the certificate)."""
    words = ["rctcert", verb, target]
    if spec is not None:
        words += ["--spec", str(spec)]
    for flag, value in flags.items():
        if value == "":
            words.append(flag)  # a switch
        elif value is not None:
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
    if is_path(robot):
        robot = str(locate(robot))  # relative to the working directory, not the spec
    return spec, robot


def _progress() -> Progress:
    return Progress(TextColumn("[progress.description]{task.description}"), BarColumn(),
                    TextColumn("{task.completed}/{task.total} configurations"),
                    TimeRemainingColumn(), console=err_console, transient=True)


def _render(result: Result) -> None:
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
        label = name + (" [dim](as printed, not used)[/]" if t.get("printed") else "")
        mark = " ◀ gates" if name == d["gating_theorem"] else ""
        value = "—" if t.get("value") is None else f"{t['value']:.5g}"
        ths.add_row(label + mark, value, escape(str(t.get("dominant", ""))))
    out_console.print(ths)
    if d.get("checks"):
        checks = Table(title="Independent checks")
        for col in ("check", "status", "result"):
            checks.add_column(col)
        for name, c in d["checks"].items():
            detail = ", ".join(f"{k} = {_short(c[k])}" for k in
                               ("k_min", "margin", "max_ratio", "scenarios", "worst_seed")
                               if c.get(k) is not None)
            checks.add_row(name, c.get("status", "?"), detail)
        out_console.print(checks)
    colour = {"pass": "green", "fail": "red"}.get(d["verdict"], "yellow")
    out_console.print(f"[bold {colour}]{d['verdict'].upper()}[/]: {escape(d['summary'])}",
                      highlight=False)
    out_console.print(d["comparison"]["note"], highlight=False)


@app.command()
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
        raise _fail_input(err) from None
    except OSError as err:
        raise _fail_input(_write_error(folder, err)) from None
    out_console.print(f"report: {path}", highlight=False, markup=False)


@app.command()
def verify(
    certificate: Annotated[Path, typer.Argument(help="A certificate.json written by check.")],
    base_dir: Annotated[Path | None, typer.Option(
        help="Resolve relative paths in the certificate against this folder "
        "(default: the working directory).")] = None,
) -> None:
    """Re-check a certificate: file hashes, thresholds from its bounds, verdict, digest."""
    from rctcert.certificate.verify import verify as run_verify

    try:
        rep = run_verify(certificate, base_dir=base_dir)
    except InputError as err:
        raise _fail_input(err) from None
    (out_console if rep.ok else err_console).print(rep.render(), highlight=False, markup=False)
    raise typer.Exit(rep.exit_code)


@app.command()
def tune(
    target: Annotated[str, typer.Argument(help="A spec file (.toml).")],
    theorem: Annotated[str, typer.Option(
        help="living | relaxed | original | best (all three, the lowest gain).")] = "best",
    ultimate_bound: Annotated[float | None, typer.Option(
        help="s̄ (rad/s), the ultimate bound on ‖s‖ (default: the spec's).")] = None,
    max_reaching_time: Annotated[float | None, typer.Option(
        help="Largest reaching time T_b (s) from ‖s(0)‖ = 10 s̄; it puts a floor under μ, "
        "since every threshold grows with μ at a fixed ultimate bound.")] = 2.0,
    margin: Annotated[float, typer.Option(help="k_v = (1 + margin) × threshold.")] = 0.05,
    mu_min: Annotated[float, typer.Option(help="Lowest μ (1/s) considered.")] = 1e-3,
    mu_max: Annotated[float, typer.Option(help="Highest μ (1/s) considered.")] = 1e3,
    kv_max: Annotated[float | None, typer.Option(
        help="Largest acceptable k_v (1/s): exit 1 when the needed gain is above it.")] = None,
    samples: Annotated[int | None, typer.Option(help="Overrides [sampling].samples.")] = None,
    seed: Annotated[int | None, typer.Option(help="Overrides [sampling].seed.")] = None,
    out: Annotated[Path | None, typer.Option(
        help="Write the gains TOML here (default: print it).")] = None,
    report_dir: Annotated[Path | None, typer.Option(
        "--report", help="Also write a certificate and report.html with the trade-off here.")]
    = None,
    no_cache: Annotated[bool, typer.Option("--no-cache", help="Recompute the bounds.")] = False,
) -> None:
    """Find the smallest passing k_v and its μ, and write a gains file for the spec."""
    from rctcert.certificate import Certificate, seal
    from rctcert.report import write_report
    from rctcert.spec import load_spec
    from rctcert.tune import tune as run_tune

    try:
        spec_path, _ = _target(target, None)
        overrides: dict[str, object] = {"sampling.samples": samples, "sampling.seed": seed}
        command = _command_line(target, None, {"--samples": samples, "--seed": seed},
                                verb="tune")
        cert, _ = _certificate(load_spec(spec_path, overrides), command, no_cache=no_cache,
                               quiet=True)
        result = run_tune(cert.data, theorem=theorem, ultimate_bound=ultimate_bound,
                          max_reaching_time=max_reaching_time, margin=margin,
                          mu_range=(mu_min, mu_max), kv_max=kv_max)
    except InputError as err:
        raise _fail_input(err) from None
    text = result.to_toml(command=command)
    _print_warnings(result.warnings)
    try:
        if out is None:
            sys.stdout.write(text)
        else:
            write_atomic(out, text)
            err_console.print(f"wrote {out}", highlight=False, markup=False)
        if report_dir is not None:
            tuned = Certificate(seal({**cert.data, "tune": result.to_dict()}))
            tuned.write(report_dir)
            write_report(tuned.data, report_dir)
    except OSError as err:
        raise _fail_input(_write_error(out or Path("."), err)) from None
    raise typer.Exit(result.exit_code)


def _short(value: object) -> str:
    return f"{value:.4g}" if isinstance(value, float) else str(value)


@app.command()
def simulate(
    target: Annotated[str, typer.Argument(help="A spec file (.toml).")],
    seed: Annotated[int, typer.Option(help="Scenario seed (the certificate's worst_seed "
                                            "replays the worst run).")] = 0,
    kv: Annotated[float | None, typer.Option(
        help="k_v (1/s); default the spec's, else the lowest closed-form threshold.")] = None,
    duration: Annotated[float | None, typer.Option(
        help="Simulated time (s); default: the reaching time plus a settling time.")] = None,
    fmt: Annotated[str, typer.Option("--format", help="csv | npz")] = "csv",
    samples: Annotated[int | None, typer.Option(
        help="Samples for the bounds (σ, α); overrides [sampling].samples.")] = None,
    out: Annotated[Path | None, typer.Option(
        help="Output folder (default reports/<spec name>/simulate).")] = None,
) -> None:
    """Run one closed-loop scenario and write its traces (CSV or NPZ), checks and a plot."""
    from rctcert.check import check as run_check
    from rctcert.checks import simulate_result, write_trace
    from rctcert.options import CheckOptions
    from rctcert.spec import load_spec

    if fmt not in ("csv", "npz"):
        raise _fail_input(InputError(f"--format must be csv or npz, not {fmt!r}.",
                                     where="--format"))
    try:
        spec_path, _ = _target(target, None)
        loaded = load_spec(spec_path, {"sampling.samples": samples})
        result = run_check(loaded, options=CheckOptions(sdp=False, riccati=False, scenarios=0))
        trace = simulate_result(result.check_inputs, seed, kv=kv, duration=duration)
    except InputError as err:
        raise _fail_input(err) from None
    folder = out if out is not None else Path("reports") / spec_path.stem / "simulate"
    try:
        files = write_trace(trace, folder, fmt=fmt, joint_names=result.problem.joint_names)
    except OSError as err:
        raise _fail_input(_write_error(folder, err)) from None
    word = "PASS" if trace.passed else "FAIL"
    out_console.print(f"{word}: scenario {seed} " + ", ".join(
        f"{k} = {_short(v)}" for k, v in trace.checks.items() if not isinstance(v, dict)),
        highlight=False, markup=False)
    for path in files.values():
        out_console.print(f"wrote {path}", highlight=False, markup=False)
    raise typer.Exit(0 if trace.passed else 1)


@app.command()
def robots() -> None:
    """List the bundled robots."""
    from rctcert.robot.catalog import BUNDLED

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
    lock: Annotated[list[str] | None, typer.Option(
        "--lock", help="Joint to lock (held at its neutral value); repeat the option, or "
        "separate names by commas. Replaces a bundled robot's default list.")] = None,
    tip: Annotated[str | None, typer.Option(
        help="Certify the chain from the root link to this link only: lock every other "
        "movable joint, and attach the payload there.")] = None,
) -> None:
    """Write a commented starter spec with the URDF's joint limits filled in.

    Exit codes: 0 the spec is complete, 1 it was written but has values to fill in (listed
    on stderr) or the URDF cannot be certified as it is (no inertial data), 2 bad input.
    """
    from rctcert.robot import inertia_gap, open_robot, periodic_joints, tip_locks
    from rctcert.spec import init_spec_gaps, init_spec_text

    locks = [name.strip() for item in (lock or []) for name in item.split(",") if name.strip()]
    try:
        src = open_robot(robot, base_dir=Path.cwd(), lock_joints=(), source="rctcert init",
                         default_lock=not locks and tip is None)
        if tip is not None:
            locks = [*locks, *(j for j in tip_locks(src.urdf, tip) if j not in locks)]
        if locks:
            src = open_robot(robot, base_dir=Path.cwd(), lock_joints=locks,
                             source="rctcert init --lock/--tip")
    except InputError as err:
        raise _fail_input(err) from None
    movable = src.urdf.movable()
    joints = [(j.name, j.lower, j.upper, j.velocity) for j in movable]
    periodic = [movable[i].name for i in periodic_joints(movable)]
    written = robot if robot in _bundled_names() else str(Path(robot).resolve())
    frame = tip if tip is not None else src.default_payload_frame
    text = init_spec_text(written, joints, lock_joints=src.locked, payload_frame=frame,
                          periodic=periodic)
    _print_warnings(src.warnings)
    problems = init_spec_gaps(joints, lock_joints=src.locked, periodic=periodic)
    gap = inertia_gap(src.urdf, src.movable)
    if out is None:
        sys.stdout.write(text)
    else:
        try:
            write_atomic(out, text)
        except OSError as err:
            raise _fail_input(_write_error(out, err)) from None
        err_console.print(f"wrote {out}", highlight=False, markup=False)
    if problems:
        err_console.print(
            f"[bold red]incomplete:[/] the URDF lacks {len(problems)} "
            f"value{'s' if len(problems) > 1 else ''}, written as nan: "
            + escape("; ".join(problems)) + ". Replace each nan before `rctcert check`.",
            highlight=False, soft_wrap=True)
    if gap is not None:
        err_console.print(f"[bold red]cannot certify:[/] {escape(src.urdf.path)}: "
                          f"{escape(gap)}.", highlight=False, soft_wrap=True)
    if problems or gap is not None:
        raise typer.Exit(1)


def _bundled_names() -> set[str]:
    from rctcert.robot.catalog import BUNDLED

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
