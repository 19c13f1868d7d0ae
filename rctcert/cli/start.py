"""Getting started: ``rctcert robots`` lists the bundled robots, ``rctcert init`` writes a spec."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated

import typer

from rctcert.cli.console import fail_input, note, note_markup, print_warnings, show, write_error
from rctcert.errors import InputError
from rctcert.files import write_atomic
from rctcert.report import terminal
from rctcert.robot.catalog import BUNDLED


def robots() -> None:
    """List the bundled robots."""
    show(terminal.robots_table(BUNDLED.values()))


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
        raise fail_input(err) from None
    movable = src.urdf.movable()
    joints = [(j.name, j.lower, j.upper, j.velocity) for j in movable]
    periodic = [movable[i].name for i in periodic_joints(movable)]
    written = robot if robot in BUNDLED else str(Path(robot).resolve())
    frame = tip if tip is not None else src.default_payload_frame
    text = init_spec_text(written, joints, lock_joints=src.locked, payload_frame=frame,
                          periodic=periodic)
    print_warnings(src.warnings)
    problems = init_spec_gaps(joints, lock_joints=src.locked, periodic=periodic)
    gap = inertia_gap(src.urdf, src.movable)
    if out is None:
        sys.stdout.write(text)
    else:
        try:
            write_atomic(out, text)
        except OSError as err:
            raise fail_input(write_error(out, err)) from None
        note(f"wrote {out}")
    if problems:
        note_markup(terminal.incomplete_markup(problems))
    if gap is not None:
        note_markup(terminal.cannot_certify_markup(src.urdf.path, gap))
    if problems or gap is not None:
        raise typer.Exit(1)


__all__ = ["init", "robots"]
