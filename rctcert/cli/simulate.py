"""``rctcert simulate``: one closed-loop scenario, its traces, checks and plot."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from rctcert.cli import runs
from rctcert.cli.console import fail_input, say, write_error
from rctcert.errors import InputError
from rctcert.report import terminal


def simulate(
    target: Annotated[str, typer.Argument(help="A spec file (.toml).")],
    seed: Annotated[int, typer.Option(help="Scenario seed (the certificate's worst_seed "
                                            "replays the worst run; -1, -2 the adversarial "
                                            "runs).")] = 0,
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
    from rctcert.checks.adversarial import ADVERSARIAL
    from rctcert.options import CheckOptions
    from rctcert.spec import load_spec

    if seed < 0 and seed not in ADVERSARIAL:
        raise fail_input(InputError(f"--seed {seed}: the negative seeds are the adversarial "
                                    f"scenarios {sorted(ADVERSARIAL)}.", where="--seed"))
    if fmt not in ("csv", "npz"):
        raise fail_input(InputError(f"--format must be csv or npz, not {fmt!r}.",
                                    where="--format"))
    try:
        spec_path, _ = runs.target(target, None)
        loaded = load_spec(spec_path, {"sampling.samples": samples})
        result = run_check(loaded, options=CheckOptions(sdp=False, riccati=False, scenarios=0))
        trace = simulate_result(result.check_inputs, seed, kv=kv, duration=duration)
    except InputError as err:
        raise fail_input(err) from None
    folder = out if out is not None else Path("reports") / spec_path.stem / "simulate"
    try:
        files = write_trace(trace, folder, fmt=fmt, joint_names=result.problem.joint_names)
    except OSError as err:
        raise fail_input(write_error(folder, err)) from None
    say(terminal.scenario_line(seed, trace.passed, trace.checks))
    for path in files.values():
        say(f"wrote {path}")
    raise typer.Exit(0 if trace.passed else 1)


__all__ = ["simulate"]
