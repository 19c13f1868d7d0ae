"""Checks of one value of the spec: its type, its range, and the message that says how to fix it.

Each is a :data:`~rctcert.spec.messages.Check`: it returns the value as the frozen
:class:`~rctcert.spec.model.Spec` stores it (lists become tuples) or raises
:class:`~rctcert.errors.InputError`. Which key gets which check is :mod:`rctcert.spec.schema`.
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass

from rctcert.spec.messages import Check, Ctx, Described, fmt, kind, show


def is_number(value: object) -> bool:
    """True for an int or float that is not a bool (TOML's numbers)."""
    return isinstance(value, (int, float)) and not isinstance(value, bool)


@dataclass(frozen=True)
class Range:
    """A numeric range: ``ge`` or ``gt`` the lower end, ``lt`` the upper one (or none)."""

    ge: float | None = None
    gt: float | None = None
    lt: float | None = None

    def ok(self, x: float) -> bool:
        """True when ``x`` is in the range."""
        if self.ge is not None and not x >= self.ge:
            return False
        if self.gt is not None and not x > self.gt:
            return False
        return not (self.lt is not None and not x < self.lt)

    def describe(self) -> str:
        """The range as a message writes it, e.g. ``">= 0 and < 1"``."""
        lo = (
            f">= {fmt(self.ge)}"
            if self.ge is not None
            else f"> {fmt(self.gt)}"
            if self.gt is not None
            else None
        )
        hi = f"< {fmt(self.lt)}" if self.lt is not None else None
        return " and ".join(p for p in (lo, hi) if p) or "any finite number"


def finite_number(value: object, where: str, ctx: Ctx, unit: str, example: str,
                   what: str = "a number") -> float:
    """A finite number as a float, else an error quoting ``what``, ``unit``, ``example``."""
    if not is_number(value):
        extra = ""
        if isinstance(value, str):
            try:
                float(value)
                extra = " (a number in quotes is a string in TOML: remove the quotes)"
            except ValueError:
                pass
        raise ctx.error(
            where,
            f"{where} must be {what} ({unit}), got {show(value)} ({kind(value)}){extra}; "
            f"write it as e.g. {example}.",
        )
    x = float(value)  # type: ignore[arg-type]
    if not math.isfinite(x):
        raise ctx.error(
            where,
            f"{where} must be a finite number ({unit}), got {show(value)}; replace it with "
            f"a finite value, e.g. {example}.",
        )
    return x


def number(rng: Range, hint: str = "", alternative: str = "") -> Check:
    """A check for one finite number in ``rng``.

    Args:
        rng: The allowed range.
        hint: Why the range is what it is, added to the message.
        alternative: A second fix besides a valid value (e.g. removing the key).

    """
    def validate(value: object, where: str, ctx: Ctx, key: Described) -> object:
        return _scalar(value, where, ctx, key, rng, hint, alternative=alternative)

    return validate


def _scalar(value: object, where: str, ctx: Ctx, key: Described, rng: Range, hint: str, *,
            alternative: str = "", what: str = "a number") -> float:
    """One finite number in ``rng``, for :func:`number` and a scalar :func:`per_joint`."""
    x = finite_number(value, where, ctx, key.unit, key.example, what)
    if not rng.ok(x):
        raise ctx.error(
            where,
            f"{where} must be {rng.describe()} ({key.unit}), got {show(value)}"
            f"{'; ' + hint if hint else ''}; set it to e.g. {key.example}"
            f"{', or ' + alternative if alternative else ''}.",
        )
    return x


def per_joint(rng: Range, hint: str = "") -> Check:
    """A check for a per-joint value: one number for every joint, or one per joint.

    Args:
        rng: The range every number must lie in.
        hint: Why the range is what it is, added to the message.

    """

    def validate(value: object, where: str, ctx: Ctx, key: Described) -> object:
        what = "a number or a list of numbers, one per joint"
        if isinstance(value, (list, tuple)):
            if not value:
                raise ctx.error(
                    where,
                    f"{where} is an empty list; give one number per joint ({key.unit}) in "
                    f"the robot's joint order, or a single number for all joints, e.g. "
                    f"{key.example}.",
                )
            out = []
            for i, item in enumerate(value):
                if not is_number(item):
                    raise ctx.error(
                        where,
                        f"{where} must be {what} ({key.unit}), but entry {i + 1} of "
                        f"{show(value)} is {show(item)} ({kind(item)}); write it as e.g. "
                        f"{key.example}.",
                    )
                x = float(item)  # type: ignore[arg-type]
                if not math.isfinite(x):
                    raise ctx.error(
                        where,
                        f"every entry of {where} must be a finite number ({key.unit}), but "
                        f"entry {i + 1} is {show(item)}; replace it with the value for that "
                        "joint (nan marks a placeholder that `rctcert init` could not fill "
                        "from the URDF).",
                    )
                if not rng.ok(x):
                    raise ctx.error(
                        where,
                        f"every entry of {where} must be {rng.describe()} ({key.unit}), but "
                        f"entry {i + 1} is {show(item)}{'; ' + hint if hint else ''}; fix "
                        f"that entry.",
                    )
                out.append(x)
            return tuple(out)
        return _scalar(value, where, ctx, key, rng, hint, what=what)

    return validate


def integer(minimum: int, hint: str = "") -> Check:
    """A check for an integer ``>= minimum`` (not a bool, not a float like ``4096.0``)."""
    def validate(value: object, where: str, ctx: Ctx, key: Described) -> object:
        if isinstance(value, bool) or not isinstance(value, int):
            extra = ""
            if isinstance(value, float) and math.isfinite(value) and value.is_integer():
                extra = f" (write {int(value)} without the decimal point)"
            raise ctx.error(
                where,
                f"{where} must be an integer ({key.unit}), got {show(value)} "
                f"({kind(value)}){extra}; write it as e.g. {key.example}.",
            )
        if value < minimum:
            raise ctx.error(
                where,
                f"{where} must be an integer >= {minimum} ({key.unit}), got {value}"
                f"{'; ' + hint if hint else ''}; set it to e.g. {key.example}.",
            )
        return int(value)

    return validate


def enum(choices: tuple[str, ...]) -> Check:
    """A check for one of the strings ``choices`` (a close miss is suggested)."""
    def validate(value: object, where: str, ctx: Ctx, key: Described) -> object:
        allowed = ", ".join(f'"{c}"' for c in choices)
        if not isinstance(value, str):
            raise ctx.error(
                where,
                f"{where} must be one of the strings {allowed}, got {show(value)} "
                f"({kind(value)}); write it in quotes, e.g. {where.split('.')[-1]} = "
                f'"{choices[0]}".',
            )
        if value not in choices:
            close = difflib.get_close_matches(value.lower(), choices, n=1, cutoff=0.5)
            suggestion = f'; did you mean "{close[0]}"?' if close else "."
            raise ctx.error(
                where,
                f"{where} = {show(value)} is not allowed: it must be one of {allowed}"
                f"{suggestion}",
            )
        return value

    return validate


def string(*, optional: bool) -> Check:
    """A check for a string; ``optional``: a key whose default is absent, so not empty."""
    def validate(value: object, where: str, ctx: Ctx, key: Described) -> object:
        if not isinstance(value, str):
            raise ctx.error(
                where,
                f"{where} must be a string ({key.unit}), got {show(value)} ({kind(value)}); "
                f"write it in quotes, e.g. {key.example}.",
            )
        if optional and not value.strip():
            raise ctx.error(
                where,
                f"{where} is an empty string; give a name, e.g. {key.example}, or remove the "
                f"key to use the default.",
            )
        return value

    return validate


def robot(value: object, where: str, ctx: Ctx, key: Described) -> object:
    """Check ``robot``: a non-empty string (a bundled name or a URDF path)."""
    if not isinstance(value, str) or not value.strip():
        raise ctx.error(
            where,
            f"robot must be a non-empty string, got {show(value)} ({kind(value)}); write "
            f'robot = "ur5" (a bundled robot name) or robot = "path/to/robot.urdf" (relative '
            f"to the spec file).",
        )
    return value


def lock_joints(value: object, where: str, ctx: Ctx, key: Described) -> object:
    """Check ``lock_joints``: a list of distinct joint names, stored as a tuple."""
    if not isinstance(value, (list, tuple)):
        raise ctx.error(
            where,
            f"lock_joints must be a list of joint names, got {show(value)} ({kind(value)}); "
            f'write e.g. lock_joints = ["wrist_3_joint"], or lock_joints = [] to lock none.',
        )
    seen: set[str] = set()
    for i, name in enumerate(value):
        if not isinstance(name, str) or not name.strip():
            raise ctx.error(
                where,
                f"lock_joints must be a list of joint names (strings), but entry {i + 1} is "
                f"{show(name)} ({kind(name)}); write the names in quotes, e.g. "
                f'lock_joints = ["wrist_3_joint"].',
            )
        if name in seen:
            raise ctx.error(
                where,
                f"lock_joints names joint {show(name)} twice; list each joint at most once.",
            )
        seen.add(name)
    return tuple(value)


def boolean(value: object, where: str, ctx: Ctx, key: Described) -> object:
    """Check a TOML boolean."""
    if not isinstance(value, bool):
        raise ctx.error(
            where,
            f"{where} must be true or false, got {show(value)} ({kind(value)}); write e.g. "
            f"{where} = true (TOML booleans are lower case, without quotes).",
        )
    return value


def payload_mass(value: object, where: str, ctx: Ctx, key: Described) -> object:
    """Check ``payload_mass``: a range ``[lo, hi]`` or a number ``m`` for ``[0, m]``, kg."""
    unit = "kg"
    fix = "write payload_mass = [0.0, 2.0] for a payload between 0 and 2 kg, or a single " \
          "number m for [0, m]"
    if isinstance(value, (list, tuple)):
        if len(value) != 2:
            raise ctx.error(
                where,
                f"{where} must be a range [lo, hi] of two numbers (kg) or a single number, "
                f"got {show(value)} ({len(value)} entries); {fix}.",
            )
        lo = finite_number(value[0], where, ctx, unit, "[0.0, 2.0]", "a range [lo, hi]")
        hi = finite_number(value[1], where, ctx, unit, "[0.0, 2.0]", "a range [lo, hi]")
    else:
        lo = 0.0
        hi = finite_number(value, where, ctx, unit, "2.0 or [0.0, 2.0]",
                            "a number or a range [lo, hi]")
    if lo < 0 or hi < 0:
        raise ctx.error(
            where,
            f"{where} must not be negative (kg), got {show(value)}; {fix}.",
        )
    if lo > hi:
        raise ctx.error(
            where,
            f"{where} = {show(value)} has lo > hi; write the range as [lo, hi] with "
            f"lo <= hi, e.g. payload_mass = [{fmt(hi)}, {fmt(lo)}].",
        )
    return (lo, hi)


