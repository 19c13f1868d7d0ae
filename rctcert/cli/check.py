"""``rctcert check``: compute the bounds and thresholds, gate k_v, write the certificate."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from rctcert.cli import runs
from rctcert.cli.console import fail_input, print_warnings, say, say_markup, show, write_error
from rctcert.errors import InputError
from rctcert.files import write_atomic
from rctcert.report import terminal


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
    prove: Annotated[bool, typer.Option(
        "--prove", help="Prove the M-family constants (‖M‖, σ, ‖M_c‖, σ_c, κ) and the "
        "velocity ones (‖C_c‖, ‖Ṁ_c‖, ‖ΔC‖) over the whole region by branch and bound; "
        "[proof] of the spec sets the gap and the budget. Writes proof.npz beside the "
        "certificate.")] = False,
    proof_gap: Annotated[float | None, typer.Option(
        help="Target gap of each proof (fraction); overrides [proof].gap.")] = None,
    proof_seconds: Annotated[float | None, typer.Option(
        help="Time budget of the proof (s); overrides [proof].seconds.")] = None,
    workers: Annotated[int | None, typer.Option(
        min=1, help="Local processes for the proof's cells and the scenario runs (default: "
        "the usable cores).")]
    = None,
    scheduler: Annotated[str | None, typer.Option(
        help="Dask scheduler address (tcp://host:8786) to evaluate the proof's cells on "
        "(needs pip install 'rctcert[cluster]').")] = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No table, no progress.")] = False,
) -> None:
    """Compute the bound constants and thresholds, and gate k_v against them."""
    from rctcert.options import CheckOptions, Resources
    from rctcert.report import render_junit, write_report
    from rctcert.spec import load_spec

    try:
        spec_path, robot = runs.target(target, spec)
        overrides = {"controller.kv": kv, "controller.mu": mu, "sampling.samples": samples,
                     "sampling.seed": seed, "controller.theorem": theorem, "robot": robot,
                     "strict_inertia": True if strict_inertia else None,
                     "proof.gap": proof_gap, "proof.seconds": proof_seconds}
        loaded = load_spec(spec_path, overrides)
        options = CheckOptions(sdp=sdp, riccati=riccati, scenarios=scenarios, empirical=empirical,
                               until_converged=until_converged, max_samples=max_samples,
                               refine=refine, prove=prove)
        command = runs.command_line(target, spec, {
            "--kv": kv, "--mu": mu, "--samples": samples, "--seed": seed, "--theorem": theorem,
            "--scenarios": scenarios, "--no-sdp": None if sdp else "",
            "--no-riccati": None if riccati else "", "--empirical": "" if empirical else None,
            "--until-converged": "" if until_converged else None,
            "--no-refine": None if refine else "",
            "--max-samples": max_samples if until_converged else None,
            "--strict-inertia": "" if strict_inertia else None,
            "--prove": "" if prove else None, "--proof-gap": proof_gap,
            "--proof-seconds": proof_seconds})
        run = runs.certify(loaded, command, no_cache=no_cache, quiet=quiet, options=options,
                           resources=Resources(workers=workers, scheduler=scheduler))
        cert, result = run.certificate, run.result
    except InputError as err:
        raise fail_input(err) from None
    print_warnings(cert.data.get("warnings", ()))
    folder = out if out is not None else Path("reports") / spec_path.stem
    try:
        path = run.write(folder)
        if html:
            write_report(cert.data, folder)
        if junit is not None:
            junit.parent.mkdir(parents=True, exist_ok=True)
            write_atomic(junit, render_junit(cert.data))
    except OSError as err:
        raise fail_input(write_error(folder, err)) from None
    if not quiet:
        if result is not None:
            data = result.certificate.data
            for table in terminal.check_tables(data):
                show(table)
            say_markup(terminal.verdict_markup(data))
            say_markup(terminal.comparison_markup(data))
        else:
            say(terminal.cached_line(cert.data))
        say(f"certificate: {path}")
    raise typer.Exit(cert.exit_code)


__all__ = ["check"]
