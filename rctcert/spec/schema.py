"""The spec's schema: every key, its type, unit, example and validator, in one table."""

from __future__ import annotations

import difflib
import json
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass

from rctcert.errors import InputError
from rctcert.spec.model import (
    COUPLING_MODELS,
    DEFAULT_METHOD,
    DEFAULT_MU,
    DEFAULT_SAMPLES,
    DEFAULT_SEED,
    DEFAULT_ULTIMATE_BOUND,
    INERTIA_MODELS,
    SAMPLING_METHODS,
    TABLES,
    THEOREMS,
)

# --------------------------------------------------------------------------------------
# The schema
# --------------------------------------------------------------------------------------


class _Ctx:
    """Where values come from, for error messages."""

    def __init__(self, source: str, *, flags: bool = False):
        self.source = source
        self.flags = flags

    def error(self, where: str, message: str) -> InputError:
        if self.flags:
            message = f"(given on the command line) {message}"
        return InputError(message, source=self.source, where=where)


_Validator = Callable[[object, str, _Ctx], object]


@dataclass(frozen=True)
class _Key:
    """One key of the format: its validator, default, unit, and an example to quote."""

    validate: _Validator
    default: object
    unit: str
    example: str
    required: bool = False


def _kind(value: object) -> str:
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, int):
        return "an integer"
    if isinstance(value, float):
        return "a float"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, (list, tuple)):
        return "a list"
    if isinstance(value, Mapping):
        return "a table"
    return f"a {type(value).__name__}"


def _show(value: object, limit: int = 60) -> str:
    """Render a value the way it would be written in TOML, shortened."""
    if isinstance(value, bool):
        text = "true" if value else "false"
    elif isinstance(value, str):
        text = json.dumps(value, ensure_ascii=False)
    elif isinstance(value, float):
        text = repr(value)
    elif isinstance(value, (list, tuple)):
        text = "[" + ", ".join(_show(v, limit) for v in value) + "]"
    elif isinstance(value, Mapping):
        text = "{" + ", ".join(f"{k} = {_show(v, limit)}" for k, v in value.items()) + "}"
    else:
        text = str(value)
    if len(text) > limit:
        text = text[: limit - 3] + "..."
    return text


def _is_number(value: object) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _fmt(x: float) -> str:
    return f"{x:g}"


@dataclass(frozen=True)
class _Range:
    """A numeric range check: ``ge``/``gt`` lower, ``lt`` upper, with a hint."""

    ge: float | None = None
    gt: float | None = None
    lt: float | None = None

    def ok(self, x: float) -> bool:
        if self.ge is not None and not x >= self.ge:
            return False
        if self.gt is not None and not x > self.gt:
            return False
        return not (self.lt is not None and not x < self.lt)

    def describe(self) -> str:
        lo = (
            f">= {_fmt(self.ge)}"
            if self.ge is not None
            else f"> {_fmt(self.gt)}"
            if self.gt is not None
            else None
        )
        hi = f"< {_fmt(self.lt)}" if self.lt is not None else None
        return " and ".join(p for p in (lo, hi) if p) or "any finite number"


def _finite_number(value: object, where: str, ctx: _Ctx, unit: str, example: str,
                   what: str = "a number") -> float:
    if not _is_number(value):
        extra = ""
        if isinstance(value, str):
            try:
                float(value)
                extra = " (a number in quotes is a string in TOML: remove the quotes)"
            except ValueError:
                pass
        raise ctx.error(
            where,
            f"{where} must be {what} ({unit}), got {_show(value)} ({_kind(value)}){extra}; "
            f"write it as e.g. {example}.",
        )
    x = float(value)  # type: ignore[arg-type]
    if not math.isfinite(x):
        raise ctx.error(
            where,
            f"{where} must be a finite number ({unit}), got {_show(value)}; replace it with "
            f"a finite value, e.g. {example}.",
        )
    return x


def _number(rng: _Range, hint: str = "", alternative: str = "") -> _Validator:
    def validate(value: object, where: str, ctx: _Ctx) -> object:
        key = _KEYS_BY_WHERE[where]
        unit, example = key.unit, key.example
        x = _finite_number(value, where, ctx, unit, example)
        if not rng.ok(x):
            raise ctx.error(
                where,
                f"{where} must be {rng.describe()} ({unit}), got {_show(value)}"
                f"{'; ' + hint if hint else ''}; set it to e.g. {example}"
                f"{', or ' + alternative if alternative else ''}.",
            )
        return x

    return validate


def _per_joint(rng: _Range, hint: str = "") -> _Validator:
    """Accept a scalar (for every joint) or a non-empty list of numbers (one per joint)."""

    def validate(value: object, where: str, ctx: _Ctx) -> object:
        key = _KEYS_BY_WHERE[where]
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
                if not _is_number(item):
                    raise ctx.error(
                        where,
                        f"{where} must be {what} ({key.unit}), but entry {i + 1} of "
                        f"{_show(value)} is {_show(item)} ({_kind(item)}); write it as e.g. "
                        f"{key.example}.",
                    )
                x = float(item)  # type: ignore[arg-type]
                if not math.isfinite(x):
                    raise ctx.error(
                        where,
                        f"every entry of {where} must be a finite number ({key.unit}), but "
                        f"entry {i + 1} is {_show(item)}; replace it with the value for that "
                        "joint (nan marks a placeholder that `rctcert init` could not fill "
                        "from the URDF).",
                    )
                if not rng.ok(x):
                    raise ctx.error(
                        where,
                        f"every entry of {where} must be {rng.describe()} ({key.unit}), but "
                        f"entry {i + 1} is {_show(item)}{'; ' + hint if hint else ''}; fix "
                        f"that entry.",
                    )
                out.append(x)
            return tuple(out)
        x = _finite_number(value, where, ctx, key.unit, key.example, what)
        if not rng.ok(x):
            raise ctx.error(
                where,
                f"{where} must be {rng.describe()} ({key.unit}), got {_show(value)}"
                f"{'; ' + hint if hint else ''}; set it to e.g. {key.example}.",
            )
        return x

    return validate


def _integer(minimum: int, hint: str = "") -> _Validator:
    def validate(value: object, where: str, ctx: _Ctx) -> object:
        key = _KEYS_BY_WHERE[where]
        if isinstance(value, bool) or not isinstance(value, int):
            extra = ""
            if isinstance(value, float) and math.isfinite(value) and value.is_integer():
                extra = f" (write {int(value)} without the decimal point)"
            raise ctx.error(
                where,
                f"{where} must be an integer ({key.unit}), got {_show(value)} "
                f"({_kind(value)}){extra}; write it as e.g. {key.example}.",
            )
        if value < minimum:
            raise ctx.error(
                where,
                f"{where} must be an integer >= {minimum} ({key.unit}), got {value}"
                f"{'; ' + hint if hint else ''}; set it to e.g. {key.example}.",
            )
        return int(value)

    return validate


def _enum(choices: tuple[str, ...]) -> _Validator:
    def validate(value: object, where: str, ctx: _Ctx) -> object:
        allowed = ", ".join(f'"{c}"' for c in choices)
        if not isinstance(value, str):
            raise ctx.error(
                where,
                f"{where} must be one of the strings {allowed}, got {_show(value)} "
                f"({_kind(value)}); write it in quotes, e.g. {where.split('.')[-1]} = "
                f'"{choices[0]}".',
            )
        if value not in choices:
            close = difflib.get_close_matches(value.lower(), choices, n=1, cutoff=0.5)
            suggestion = f'; did you mean "{close[0]}"?' if close else "."
            raise ctx.error(
                where,
                f"{where} = {_show(value)} is not allowed: it must be one of {allowed}"
                f"{suggestion}",
            )
        return value

    return validate


def _string(*, optional: bool) -> _Validator:
    def validate(value: object, where: str, ctx: _Ctx) -> object:
        key = _KEYS_BY_WHERE[where]
        if not isinstance(value, str):
            raise ctx.error(
                where,
                f"{where} must be a string ({key.unit}), got {_show(value)} ({_kind(value)}); "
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


def _robot(value: object, where: str, ctx: _Ctx) -> object:
    if not isinstance(value, str) or not value.strip():
        raise ctx.error(
            where,
            f"robot must be a non-empty string, got {_show(value)} ({_kind(value)}); write "
            f'robot = "ur5" (a bundled robot name) or robot = "path/to/robot.urdf" (relative '
            f"to the spec file).",
        )
    return value


def _lock_joints(value: object, where: str, ctx: _Ctx) -> object:
    if not isinstance(value, (list, tuple)):
        raise ctx.error(
            where,
            f"lock_joints must be a list of joint names, got {_show(value)} ({_kind(value)}); "
            f'write e.g. lock_joints = ["wrist_3_joint"], or lock_joints = [] to lock none.',
        )
    seen: set[str] = set()
    for i, name in enumerate(value):
        if not isinstance(name, str) or not name.strip():
            raise ctx.error(
                where,
                f"lock_joints must be a list of joint names (strings), but entry {i + 1} is "
                f"{_show(name)} ({_kind(name)}); write the names in quotes, e.g. "
                f'lock_joints = ["wrist_3_joint"].',
            )
        if name in seen:
            raise ctx.error(
                where,
                f"lock_joints names joint {_show(name)} twice; list each joint at most once.",
            )
        seen.add(name)
    return tuple(value)


def _boolean(value: object, where: str, ctx: _Ctx) -> object:
    if not isinstance(value, bool):
        raise ctx.error(
            where,
            f"{where} must be true or false, got {_show(value)} ({_kind(value)}); write e.g. "
            f"{where} = true (TOML booleans are lower case, without quotes).",
        )
    return value


def _payload_mass(value: object, where: str, ctx: _Ctx) -> object:
    unit = "kg"
    fix = "write payload_mass = [0.0, 2.0] for a payload between 0 and 2 kg, or a single " \
          "number m for [0, m]"
    if isinstance(value, (list, tuple)):
        if len(value) != 2:
            raise ctx.error(
                where,
                f"{where} must be a range [lo, hi] of two numbers (kg) or a single number, "
                f"got {_show(value)} ({len(value)} entries); {fix}.",
            )
        lo = _finite_number(value[0], where, ctx, unit, "[0.0, 2.0]", "a range [lo, hi]")
        hi = _finite_number(value[1], where, ctx, unit, "[0.0, 2.0]", "a range [lo, hi]")
    else:
        lo = 0.0
        hi = _finite_number(value, where, ctx, unit, "2.0 or [0.0, 2.0]",
                            "a number or a range [lo, hi]")
    if lo < 0 or hi < 0:
        raise ctx.error(
            where,
            f"{where} must not be negative (kg), got {_show(value)}; {fix}.",
        )
    if lo > hi:
        raise ctx.error(
            where,
            f"{where} = {_show(value)} has lo > hi; write the range as [lo, hi] with "
            f"lo <= hi, e.g. payload_mass = [{_fmt(hi)}, {_fmt(lo)}].",
        )
    return (lo, hi)


_NONNEG = _Range(ge=0.0)
_POS = _Range(gt=0.0)
_ANY = _Range()

_TOP_KEYS: dict[str, _Key] = {
    "robot": _Key(_robot, None, "bundled robot name or URDF path", '"ur5"', required=True),
    "lock_joints": _Key(_lock_joints, (), "list of joint names", '["wrist_3_joint"]'),
    "strict_inertia": _Key(_boolean, False, "true or false", "true"),
    "description": _Key(_string(optional=False), "", "free text", '"UR5 with gripper"'),
}

_SCHEMA: dict[str, dict[str, _Key]] = {
    "region": {
        "q_min": _Key(_per_joint(_ANY), None, "rad, or m for prismatic joints",
                      "q_min = -3.14 or q_min = [-3.14, -2.5]"),
        "q_max": _Key(_per_joint(_ANY), None, "rad, or m for prismatic joints",
                      "q_max = 3.14 or q_max = [3.14, 2.5]"),
        "qdot_max": _Key(_per_joint(_NONNEG, "it bounds |q̇_i|"), None, "rad/s",
                         "qdot_max = 2.0 or qdot_max = [2.0, 3.0]"),
    },
    "trajectory": {
        "qdot_max": _Key(_per_joint(_NONNEG, "it bounds |q̇_d,i|"), None, "rad/s",
                         "qdot_max = 1.0 or qdot_max = [1.0, 1.5]"),
        "qddot_max": _Key(_per_joint(_NONNEG, "it bounds |q̈_d,i|"), None, "rad/s^2",
                          "qddot_max = 5.0 or qddot_max = [5.0, 8.0]", required=True),
    },
    "uncertainty": {
        "mass_scale": _Key(
            _number(_Range(ge=0.0, lt=1.0),
                    "each link's mass and inertia lies in [1-x, 1+x] times the URDF value, "
                    "so x must be in [0, 1)"),
            0.0, "dimensionless fraction", "mass_scale = 0.1 (for +-10%)"),
        "payload_mass": _Key(_payload_mass, (0.0, 0.0), "kg", "payload_mass = [0.0, 2.0]"),
        "payload_frame": _Key(_string(optional=True), None, "a frame name from the URDF",
                              'payload_frame = "tool0"'),
        "payload_offset": _Key(
            _number(_NONNEG, "it is the half-width of the cube where the payload sits"),
            0.0, "m", "payload_offset = 0.05"),
        "viscous_friction": _Key(_per_joint(_NONNEG, "it is a bound on a magnitude"), 0.0,
                                 "N m s/rad", "viscous_friction = 0.5 or [0.5, 0.3]"),
        "coulomb_friction": _Key(_per_joint(_NONNEG, "it is a bound on a magnitude"), 0.0,
                                 "N m", "coulomb_friction = 1.0 or [1.0, 0.5]"),
        "disturbance": _Key(
            _number(_NONNEG, "it bounds the norm of an external joint torque"),
            0.0, "N m", "disturbance = 0.5"),
    },
    "controller": {
        "inertia": _Key(_enum(INERTIA_MODELS), "nominal", "model of M", '"nominal"'),
        "coriolis": _Key(_enum(COUPLING_MODELS), "nominal", "model of C", '"nominal"'),
        "gravity": _Key(_enum(COUPLING_MODELS), "nominal", "model of g", '"nominal"'),
        "kv": _Key(_number(_POS, alternative="remove the key to compute the thresholds only"), None,
                   "1/s", "kv = 50.0"),
        "mu": _Key(_number(_POS), DEFAULT_MU, "1/s", "mu = 1.0"),
        "ultimate_bound": _Key(_number(_POS), DEFAULT_ULTIMATE_BOUND, "rad/s",
                               "ultimate_bound = 0.2"),
        "alpha": _Key(_number(_POS), None, "s/sqrt(kg m^2)", "alpha = 1.5"),
        "theorem": _Key(_enum(THEOREMS), "best", "which theorem", '"best"'),
    },
    "sampling": {
        "samples": _Key(_integer(2, "at least two samples are needed"), DEFAULT_SAMPLES,
                        "number of samples", "samples = 4096"),
        "seed": _Key(_integer(0), DEFAULT_SEED, "random seed", "seed = 0"),
        "method": _Key(_enum(SAMPLING_METHODS), DEFAULT_METHOD, "sampling method",
                       '"sobol"'),
    },
}

_TABLES: tuple[str, ...] = tuple(_SCHEMA)
assert _TABLES == TABLES, (_TABLES, TABLES)  # the model's order is the schema's


def _where(path: str) -> str:
    """``"region.q_min"`` -> ``"[region].q_min"``; top-level keys stay bare."""
    if path.startswith("["):
        return path
    table, dot, key = path.partition(".")
    return f"[{table}].{key}" if dot else path


_KEYS_BY_WHERE: dict[str, _Key] = {
    **{k: v for k, v in _TOP_KEYS.items()},
    **{_where(f"{t}.{k}"): v for t, keys in _SCHEMA.items() for k, v in keys.items()},
}

ALL_KEYS: tuple[str, ...] = tuple(_TOP_KEYS) + tuple(
    f"{t}.{k}" for t, keys in _SCHEMA.items() for k in keys
)
"""Every key path of the format, in order; each appears in :attr:`Spec.sources`."""
