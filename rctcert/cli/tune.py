"""``rctcert tune``: the smallest passing k_v and its μ, written as a gains file."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated

import typer

from rctcert.cli import runs
from rctcert.cli.console import fail_input, note, print_warnings, write_error
from rctcert.errors import InputError
from rctcert.files import write_atomic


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
        spec_path, _ = runs.target(target, None)
        overrides: dict[str, object] = {"sampling.samples": samples, "sampling.seed": seed}
        command = runs.command_line(target, None, {"--samples": samples, "--seed": seed},
                                    verb="tune")
        cert = runs.certify(load_spec(spec_path, overrides), command, no_cache=no_cache,
                            quiet=True).certificate
        result = run_tune(cert.data, theorem=theorem, ultimate_bound=ultimate_bound,
                          max_reaching_time=max_reaching_time, margin=margin,
                          mu_range=(mu_min, mu_max), kv_max=kv_max)
    except InputError as err:
        raise fail_input(err) from None
    text = result.to_toml(command=command)
    print_warnings(result.warnings)
    try:
        if out is None:
            sys.stdout.write(text)
        else:
            write_atomic(out, text)
            note(f"wrote {out}")
        if report_dir is not None:
            tuned = Certificate(seal({**cert.data, "tune": result.to_dict()}))
            tuned.write(report_dir)
            write_report(tuned.data, report_dir)
    except OSError as err:
        raise fail_input(write_error(out or Path("."), err)) from None
    raise typer.Exit(result.exit_code)


__all__ = ["tune"]
