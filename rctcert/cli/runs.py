"""From a command's arguments to a library run: the spec, the recorded command, certify.

``rctcert check TARGET`` takes a spec file, or a robot with ``--spec``; :func:`target`
says which. :func:`command_line` is the command that reproduces a run (recorded in the
certificate). :func:`certify` is :func:`rctcert.certify` with a progress bar.
"""

from __future__ import annotations

import shlex
from pathlib import Path
from typing import TYPE_CHECKING

from rctcert.cli.console import progress
from rctcert.errors import InputError
from rctcert.robot.catalog import is_path, locate

if TYPE_CHECKING:
    from rctcert.options import CheckOptions, Resources
    from rctcert.pipeline import Run
    from rctcert.spec import Spec


def target(name: str, spec: Path | None) -> tuple[Path, str | None]:
    """(spec file, robot override) from ``check TARGET [--spec FILE]``."""
    if spec is None:
        if not name.endswith(".toml"):
            raise InputError(
                f"{name!r} is not a spec file. Give a spec (`rctcert check specs/ur5.toml`) "
                f"or a robot with a spec (`rctcert check {name} --spec spec.toml`); "
                f"`rctcert init {name}` writes a starter spec.", where="check TARGET")
        return Path(name), None
    robot = name
    if is_path(robot):
        robot = str(locate(robot))  # relative to the working directory, not the spec
    return spec, robot


def command_line(name: str, spec: Path | None, flags: dict[str, object], *,
                 verb: str = "check") -> str:
    """The command that reproduces a run (recorded in the certificate).

    Args:
        name: The command's TARGET.
        spec: Its ``--spec``, if any.
        flags: Option -> value; ``""`` for a switch that is on, None for one left out.
        verb: The command.

    """
    words = ["rctcert", verb, name]
    if spec is not None:
        words += ["--spec", str(spec)]
    for flag, value in flags.items():
        if value == "":
            words.append(flag)  # a switch
        elif value is not None:
            words += [flag, str(value)]
    return " ".join(shlex.quote(w) for w in words)


def certify(loaded: Spec, command: str, *, no_cache: bool, quiet: bool,
            options: CheckOptions | None = None, resources: Resources | None = None) -> Run:
    """:func:`rctcert.certify` with a progress bar unless ``quiet``.

    Returns the run: the sealed certificate and, when it was computed now, the full result
    (for the table).
    """
    from rctcert.pipeline import certify as run_certify

    if quiet:
        return run_certify(loaded, options=options, command=command, use_cache=not no_cache,
                           resources=resources)
    with progress() as bar:
        task = bar.add_task("bounds", total=loaded.sampling.samples)

        def step(stage: str, done: int, total: int) -> None:
            bar.update(task, description=stage, completed=done, total=total)

        return run_certify(loaded, options=options, command=command, use_cache=not no_cache,
                           progress=step, resources=resources)


__all__ = ["certify", "command_line", "target"]
