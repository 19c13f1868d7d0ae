"""The spec file: what to certify, validated once at load into frozen objects.

A spec is a TOML file naming the robot, the region of state space the certificate must
hold in, the desired trajectories, the uncertainty of the real robot relative to its URDF,
the controller's model and gains, and how to sample. :func:`load_spec` reads and validates
it completely; every later stage works with the frozen :class:`Spec` and never sees raw
TOML. Every value records where it came from (``"spec"``, ``"flag"`` or ``"default"``) in
:attr:`Spec.sources`, so that a report can say which numbers the user actually chose.

Per-joint values (positions, velocity and acceleration bounds, friction) stay as written
(a scalar or a tuple) until the robot model is known; :func:`resolve_joint_values` then
broadcasts them, checks their length and fills in URDF defaults.

All errors are :class:`rctcert.errors.InputError` with ``source`` set to the spec file and
``where`` set to the key path, e.g. ``[region].q_min``.
"""

from __future__ import annotations

import dataclasses
import difflib
import hashlib
import json
import math
import os
import re
import tomllib
from collections.abc import Callable, Collection, Iterator, Mapping, Sequence
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from rctcert import catalog
from rctcert.errors import InputError

__all__ = [
    "OVERRIDABLE",
    "Controller",
    "PerJoint",
    "Region",
    "Sampling",
    "Spec",
    "Trajectory",
    "Uncertainty",
    "default_spec",
    "init_spec_gaps",
    "init_spec_text",
    "load_spec",
    "parse_spec",
    "resolve_joint_values",
]

PerJoint = float | tuple[float, ...] | None
"""A per-joint value as written: one number for every joint, one per joint, or absent."""

OVERRIDABLE: tuple[str, ...] = (
    "robot",
    "strict_inertia",
    "controller.kv",
    "controller.mu",
    "sampling.samples",
    "sampling.seed",
    "controller.theorem",
    "controller.ultimate_bound",
    "controller.alpha",
)
"""Key paths the command line may override; the flag value wins over the spec file."""

INERTIA_MODELS: tuple[str, ...] = ("nominal", "diagonal", "constant")
COUPLING_MODELS: tuple[str, ...] = ("nominal", "none")
THEOREMS: tuple[str, ...] = ("living", "relaxed", "original", "best")
SAMPLING_METHODS: tuple[str, ...] = ("sobol", "iid")

DEFAULT_MU = 1.0
DEFAULT_ULTIMATE_BOUND = 0.2
DEFAULT_SAMPLES = 4096
DEFAULT_SEED = 0
DEFAULT_METHOD = "sobol"


# --------------------------------------------------------------------------------------
# The frozen objects
# --------------------------------------------------------------------------------------


class _ReadOnlyMap(Mapping[str, str]):
    """A small immutable, hashable and picklable mapping (unlike ``MappingProxyType``)."""

    __slots__ = ("_data",)
    _data: dict[str, str]

    def __init__(self, data: Mapping[str, str]):
        object.__setattr__(self, "_data", dict(data))

    def __setattr__(self, name: str, value: object) -> None:
        raise AttributeError("the sources mapping is read-only")

    def __getstate__(self) -> dict[str, str]:
        return self._data

    def __setstate__(self, state: dict[str, str]) -> None:
        object.__setattr__(self, "_data", dict(state))

    def __getitem__(self, key: str) -> str:
        return self._data[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._data)

    def __len__(self) -> int:
        return len(self._data)

    def __hash__(self) -> int:
        return hash(tuple(self._data.items()))

    def __eq__(self, other: object) -> bool:
        if isinstance(other, Mapping):
            return dict(self.items()) == dict(other.items())
        return NotImplemented

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self._data!r})"


@dataclass(frozen=True)
class Region:
    """Where in state space the certificate holds.

    Attributes:
        q_min: Lower joint position bound, rad (m for prismatic joints); ``None`` means
            the URDF lower limits.
        q_max: Upper joint position bound, rad (m for prismatic joints); ``None`` means
            the URDF upper limits.
        qdot_max: Bound on ``|q̇_i|``, rad/s (m/s); ``None`` means the URDF velocity limits.

    """

    q_min: PerJoint
    q_max: PerJoint
    qdot_max: PerJoint


@dataclass(frozen=True)
class Trajectory:
    """The desired trajectories the controller may be asked to track.

    Attributes:
        qdot_max: Bound on ``|q̇_d,i|``, rad/s; ``None`` means 0.8 × ``region.qdot_max``
            (:data:`rctcert.problem.TRAJECTORY_SPEED_SHARE`).
        qddot_max: Bound on ``|q̈_d,i|``, rad/s².

    """

    qdot_max: PerJoint
    qddot_max: float | tuple[float, ...]


@dataclass(frozen=True)
class Uncertainty:
    """The real robot relative to its URDF.

    Attributes:
        mass_scale: Each link's mass and inertia is scaled by an independent factor in
            ``[1 - mass_scale, 1 + mass_scale]``; dimensionless, ``0 <= mass_scale < 1``.
        payload_mass: Range ``(lo, hi)`` of a point payload mass, kg, ``0 <= lo <= hi``.
        payload_frame: Frame the payload is attached to; ``None`` means the last link
            (resolved against the model later).
        payload_offset: Half-width of the cube around ``payload_frame`` in which the
            payload sits, m, ``>= 0``.
        viscous_friction: Per-joint bound on viscous friction, N·m·s/rad, ``>= 0``.
        coulomb_friction: Per-joint bound on Coulomb friction, N·m, ``>= 0``.
        disturbance: Bound on the norm of an external joint torque, N·m, ``>= 0``.

    """

    mass_scale: float
    payload_mass: tuple[float, float]
    payload_frame: str | None
    payload_offset: float
    viscous_friction: float | tuple[float, ...]
    coulomb_friction: float | tuple[float, ...]
    disturbance: float


@dataclass(frozen=True)
class Controller:
    """The controller's model ``(M_c, C_c, g_c)`` and its gains.

    Attributes:
        inertia: ``"nominal"`` (the URDF's M(q)), ``"diagonal"`` (its diagonal) or
            ``"constant"`` (a constant matrix).
        coriolis: ``"nominal"`` or ``"none"``.
        gravity: ``"nominal"`` or ``"none"``.
        kv: Velocity-error gain to certify, 1/s, ``> 0``; ``None`` means compute the
            thresholds only.
        mu: Sliding-variable gain, 1/s, ``> 0``.
        ultimate_bound: Ultimate bound on the tracking error, rad/s, ``> 0``; ``None``
            exactly when ``alpha`` is given.
        alpha: Robust-term gain, s/sqrt(kg·m²), ``> 0``; ``None`` unless given.
        theorem: ``"living"``, ``"relaxed"``, ``"original"`` or ``"best"``.

    """

    inertia: str
    coriolis: str
    gravity: str
    kv: float | None
    mu: float
    ultimate_bound: float | None
    alpha: float | None
    theorem: str


@dataclass(frozen=True)
class Sampling:
    """How the uncertainty and region are sampled.

    Attributes:
        samples: Number of samples, ``>= 2``.
        seed: Random seed, ``>= 0``.
        method: ``"sobol"`` (scrambled Sobol' points) or ``"iid"``.

    """

    samples: int
    seed: int
    method: str


@dataclass(frozen=True)
class Spec:
    """A validated spec with provenance.

    Attributes:
        source: The spec file path as given, or ``"<flags>"`` / ``"<dict>"``.
        sha256: Hex SHA-256 of the spec file bytes (``""`` when built from a dict).
        base_dir: Directory that relative paths (the robot URDF) are resolved against.
        robot: The robot as written: a bundled name or a URDF path.
        lock_joints: Joint names held at their neutral value.
        strict_inertia: Refuse a URDF whose inertias break the triangle inequality, instead
            of certifying it with a warning.
        description: Free text.
        region: See :class:`Region`.
        trajectory: See :class:`Trajectory`.
        uncertainty: See :class:`Uncertainty`.
        controller: See :class:`Controller`.
        sampling: See :class:`Sampling`.
        sources: For every key path (``"robot"``, ``"region.q_min"``,
            ``"controller.kv"``, ...) where its value came from: ``"spec"``, ``"flag"`` or
            ``"default"``. Read-only.

    """

    source: str
    sha256: str
    base_dir: Path
    robot: str
    lock_joints: tuple[str, ...]
    description: str
    region: Region
    trajectory: Trajectory
    uncertainty: Uncertainty
    controller: Controller
    sampling: Sampling
    sources: Mapping[str, str] = field(repr=False)
    includes: tuple[tuple[str, str], ...] = ()
    """Included files as ``(path as written, hex SHA-256)``, in order (see ``include``)."""
    strict_inertia: bool = False

    def robot_is_path(self) -> bool:
        """Return True when ``robot`` names a URDF file rather than a bundled robot."""
        return catalog.is_path(self.robot)

    def robot_path(self) -> Path:
        """Return the robot's URDF file (:func:`rctcert.catalog.locate`)."""
        return catalog.locate(self.robot, self.base_dir)

    def to_dict(self) -> dict[str, Any]:
        """Return all values as a plain JSON-serialisable dict (tuples become lists).

        The key order is stable: the order of the dataclass fields, tables in the order
        of the spec format, then ``sources``.
        """
        out: dict[str, Any] = {
            "source": self.source,
            "sha256": self.sha256,
            "base_dir": str(self.base_dir),
            "robot": self.robot,
            "lock_joints": list(self.lock_joints),
            "strict_inertia": self.strict_inertia,
            "description": self.description,
        }
        for table in _TABLES:
            obj = getattr(self, table)
            out[table] = {f.name: _plain(getattr(obj, f.name)) for f in fields(obj)}
        out["sources"] = dict(self.sources)
        return out


def _plain(value: object) -> object:
    if isinstance(value, tuple):
        return [_plain(v) for v in value]
    return value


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


# --------------------------------------------------------------------------------------
# Parsing
# --------------------------------------------------------------------------------------


def _unknown_key(key: str, table: str | None, ctx: _Ctx, value: object) -> InputError:
    if table is None:
        allowed_keys = list(_TOP_KEYS)
        allowed_tables = list(_TABLES)
        is_table = isinstance(value, Mapping)
        pool = allowed_tables if is_table else allowed_keys + allowed_tables
        close = difflib.get_close_matches(key, pool, n=1, cutoff=0.6)
        what = f"unknown table [{key}]" if is_table else f"unknown top-level key '{key}'"
        where = f"[{key}]" if is_table else key
        msg = f"{what}."
        if close:
            shown = f"[{close[0]}]" if close[0] in _SCHEMA else f"'{close[0]}'"
            msg += f" Did you mean {shown}?"
        else:
            homes = [t for t, keys in _SCHEMA.items() if key in keys]
            if homes:
                msg += (f" '{key}' belongs in " + " or ".join(f"[{t}]" for t in homes)
                        + ": move it below that table header.")
        msg += (
            " The allowed top-level keys are " + ", ".join(allowed_keys)
            + " and the allowed tables are " + ", ".join(f"[{t}]" for t in allowed_tables)
            + "."
        )
        return ctx.error(where, msg)
    allowed = list(_SCHEMA[table])
    where = f"[{table}].{key}"
    msg = f"unknown key '{key}' in [{table}]."
    close = difflib.get_close_matches(key, allowed, n=1, cutoff=0.6)
    if close:
        msg += f" Did you mean '{close[0]}'?"
    elif key in _TOP_KEYS:
        msg += (f" '{key}' is a top-level key: in TOML every key after a [table] header "
                f"belongs to that table, so move '{key}' above the first table header.")
    else:
        homes = [t for t, keys in _SCHEMA.items() if key in keys and t != table]
        if homes:
            msg += f" '{key}' belongs in " + " or ".join(f"[{t}]" for t in homes) + "."
    msg += f" The allowed keys in [{table}] are " + ", ".join(allowed) + "."
    return ctx.error(where, msg)


def _copy_default(value: object) -> object:
    return tuple(value) if isinstance(value, list) else value


def parse_spec(
    data: Mapping[str, object],
    *,
    source: str,
    base_dir: Path,
    sha256: str = "",
    overrides: Mapping[str, object] | None = None,
) -> Spec:
    """Validate spec data (as parsed from TOML) into a :class:`Spec`.

    Args:
        data: The parsed TOML document (top-level keys and tables).
        source: Where the data came from, for error messages and :attr:`Spec.source`:
            the spec file path, or ``"<dict>"`` / ``"<flags>"``.
        base_dir: Directory relative paths are resolved against.
        sha256: Hex SHA-256 of the spec file bytes, ``""`` when there is no file.
        overrides: Values from command-line flags, keyed by key paths from
            :data:`OVERRIDABLE`; ``None`` values are ignored.

    Returns:
        The validated, frozen spec.

    Raises:
        InputError: For any unknown key or table, wrong type, out-of-range value,
            missing required key, or invalid override.

    """
    ctx = _Ctx(source)
    if not isinstance(data, Mapping):
        raise ctx.error("", f"the spec must be a table of keys, got {_kind(data)}.")

    tables: dict[str, Mapping[str, object]] = {}
    for key, value in data.items():
        if key in _SCHEMA:
            if not isinstance(value, Mapping):
                raise ctx.error(
                    f"[{key}]",
                    f"'{key}' must be a table: write a [{key}] header followed by its keys "
                    f"(got {key} = {_show(value)}, {_kind(value)}). Its allowed keys are "
                    + ", ".join(_SCHEMA[key]) + ".",
                )
            tables[key] = value
        elif key in _TOP_KEYS:
            if isinstance(value, Mapping):
                raise ctx.error(
                    key,
                    f"'{key}' is a top-level key, not a table: write {key} = "
                    f"{_TOP_KEYS[key].example} above the first table header instead of "
                    f"[{key}].",
                )
        else:
            raise _unknown_key(str(key), None, ctx, value)
    for table, tdata in tables.items():
        for key, value in tdata.items():
            if key not in _SCHEMA[table]:
                raise _unknown_key(str(key), table, ctx, value)

    values: dict[str, object] = {}
    sources: dict[str, str] = {}
    given: set[str] = set()

    def take(path: str, meta: _Key, present: bool, raw: object) -> None:
        where = _where(path)
        if present:
            values[path] = meta.validate(raw, where, ctx)
            sources[path] = "spec"
            given.add(path)
        elif meta.required:
            raise ctx.error(where, _missing_message(path))
        else:
            values[path] = _copy_default(meta.default)
            sources[path] = "default"

    for key, meta in _TOP_KEYS.items():
        # The robot may come from the command line (`rctcert check ROBOT --spec FILE`).
        flagged = key == "robot" and (overrides or {}).get("robot") is not None
        take(key, meta, key in data or flagged, data.get(key, (overrides or {}).get(key)))
    for table, keys in _SCHEMA.items():
        tdata = tables.get(table, {})
        for key, meta in keys.items():
            take(f"{table}.{key}", meta, key in tdata, tdata.get(key))

    # Both alpha and ultimate_bound in the file: ambiguous, whatever the flags say.
    if "controller.alpha" in given and "controller.ultimate_bound" in given:
        raise ctx.error(
            "[controller].alpha",
            "[controller].alpha and [controller].ultimate_bound are both given, but they "
            "are two ways to set the same robust gain: keep one of them and delete the "
            "other (without either, ultimate_bound defaults to "
            f"{DEFAULT_ULTIMATE_BOUND} rad/s).",
        )
    if "controller.alpha" in given:
        values["controller.ultimate_bound"] = None

    _check_region(values, given, ctx)

    flags = _apply_overrides(overrides, values, sources)
    if "controller.alpha" in flags:
        values["controller.ultimate_bound"] = None
        sources["controller.ultimate_bound"] = "flag"
    elif "controller.ultimate_bound" in flags:
        values["controller.alpha"] = None
        sources["controller.alpha"] = "flag"

    v = values
    return Spec(
        source=source,
        sha256=sha256,
        base_dir=Path(base_dir),
        robot=v["robot"],  # type: ignore[arg-type]
        lock_joints=v["lock_joints"],  # type: ignore[arg-type]
        strict_inertia=v["strict_inertia"],  # type: ignore[arg-type]
        description=v["description"],  # type: ignore[arg-type]
        region=Region(
            q_min=v["region.q_min"],  # type: ignore[arg-type]
            q_max=v["region.q_max"],  # type: ignore[arg-type]
            qdot_max=v["region.qdot_max"],  # type: ignore[arg-type]
        ),
        trajectory=Trajectory(
            qdot_max=v["trajectory.qdot_max"],  # type: ignore[arg-type]
            qddot_max=v["trajectory.qddot_max"],  # type: ignore[arg-type]
        ),
        uncertainty=Uncertainty(
            mass_scale=v["uncertainty.mass_scale"],  # type: ignore[arg-type]
            payload_mass=v["uncertainty.payload_mass"],  # type: ignore[arg-type]
            payload_frame=v["uncertainty.payload_frame"],  # type: ignore[arg-type]
            payload_offset=v["uncertainty.payload_offset"],  # type: ignore[arg-type]
            viscous_friction=v["uncertainty.viscous_friction"],  # type: ignore[arg-type]
            coulomb_friction=v["uncertainty.coulomb_friction"],  # type: ignore[arg-type]
            disturbance=v["uncertainty.disturbance"],  # type: ignore[arg-type]
        ),
        controller=Controller(
            inertia=v["controller.inertia"],  # type: ignore[arg-type]
            coriolis=v["controller.coriolis"],  # type: ignore[arg-type]
            gravity=v["controller.gravity"],  # type: ignore[arg-type]
            kv=v["controller.kv"],  # type: ignore[arg-type]
            mu=v["controller.mu"],  # type: ignore[arg-type]
            ultimate_bound=v["controller.ultimate_bound"],  # type: ignore[arg-type]
            alpha=v["controller.alpha"],  # type: ignore[arg-type]
            theorem=v["controller.theorem"],  # type: ignore[arg-type]
        ),
        sampling=Sampling(
            samples=v["sampling.samples"],  # type: ignore[arg-type]
            seed=v["sampling.seed"],  # type: ignore[arg-type]
            method=v["sampling.method"],  # type: ignore[arg-type]
        ),
        sources=_ReadOnlyMap({k: sources[k] for k in ALL_KEYS}),
    )


def _missing_message(path: str) -> str:
    if path == "robot":
        return (
            'the spec has no robot: add robot = "ur5" (a bundled robot name) or '
            'robot = "path/to/robot.urdf" (relative to the spec file) at the top of the '
            "file, above the first [table] header."
        )
    if path == "trajectory.qddot_max":
        return (
            "[trajectory].qddot_max is required: it bounds the desired trajectories' joint "
            "accelerations |q̈_d,i| (rad/s^2), as one number for all joints or one per "
            "joint; add e.g. qddot_max = 5.0 under a [trajectory] header (`rctcert init "
            "ROBOT` writes a starter spec)."
        )
    return f"{_where(path)} is required."  # pragma: no cover - every required key is above


def _check_region(values: Mapping[str, object], given: set[str], ctx: _Ctx) -> None:
    if not {"region.q_min", "region.q_max"} <= given:
        return
    lo, hi = values["region.q_min"], values["region.q_max"]
    lo_t = lo if isinstance(lo, tuple) else None
    hi_t = hi if isinstance(hi, tuple) else None
    if lo_t is not None and hi_t is not None and len(lo_t) != len(hi_t):
        return  # the length check against the joints reports this later
    n = len(lo_t) if lo_t is not None else len(hi_t) if hi_t is not None else 1
    lows = lo_t if lo_t is not None else (lo,) * n
    highs = hi_t if hi_t is not None else (hi,) * n
    for i, (a, b) in enumerate(zip(lows, highs, strict=True)):
        if not a < b:  # type: ignore[operator]
            entry = f" at entry {i + 1}" if n > 1 or lo_t is not None else ""
            raise ctx.error(
                "[region].q_min",
                f"[region].q_min must be below [region].q_max for every joint, but{entry} "
                f"q_min = {_show(a)} is not below q_max = {_show(b)}; swap or correct the "
                "bounds so that each joint's range [q_min, q_max] is non-empty.",
            )


def _apply_overrides(
    overrides: Mapping[str, object] | None,
    values: dict[str, object],
    sources: dict[str, str],
) -> set[str]:
    """Validate and apply flag overrides in place; return the key paths that were set."""
    if not overrides:
        return set()
    ctx = _Ctx("<flags>", flags=True)
    applied: set[str] = set()
    for path, value in overrides.items():
        if path not in OVERRIDABLE:
            close = difflib.get_close_matches(str(path), OVERRIDABLE, n=1, cutoff=0.6)
            hint = f" Did you mean '{close[0]}'?" if close else ""
            raise InputError(
                f"'{path}' cannot be set from the command line.{hint} Only these keys can: "
                + ", ".join(OVERRIDABLE) + "; set anything else in the spec file.",
                source="<flags>",
                where=str(path),
            )
        if value is None:
            continue
        table, _, key = path.partition(".")
        meta = _TOP_KEYS[table] if not key else _SCHEMA[table][key]
        values[path] = meta.validate(value, _where(path), ctx)
        sources[path] = "flag"
        applied.add(path)
    if {"controller.alpha", "controller.ultimate_bound"} <= applied:
        raise ctx.error(
            "[controller].alpha",
            "[controller].alpha and [controller].ultimate_bound were both set, but they are "
            "two ways to set the same robust gain: give only one of the two flags.",
        )
    return applied


_TOML_POS = re.compile(r"\(at line (\d+), column (\d+)\)")


def _read_toml(source: str) -> tuple[bytes, dict[str, Any]]:
    """The bytes of a TOML file and its parsed content; every failure an InputError."""
    try:
        raw = Path(source).read_bytes()
    except OSError as exc:
        raise InputError(
            f"cannot read the spec file: {exc.strerror or exc}; check the path (it is "
            "taken relative to the current directory).",
            source=source,
        ) from exc
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(
            f"the spec file is not valid UTF-8 (byte {exc.start}); save it as UTF-8 text.",
            source=source,
        ) from exc
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        detail = str(exc)
        m = _TOML_POS.search(detail)
        where = None
        line_text = ""
        if "at end of document" in detail:
            where = f"line {max(len(text.splitlines()), 1)} (end of file)"
            line_text = " Something opened earlier (a list, string or table) is not closed."
        elif m:
            lineno, col = int(m.group(1)), int(m.group(2))
            where = f"line {lineno}, column {col}"
            lines = text.splitlines()
            if 1 <= lineno <= len(lines):
                line_text = f" The line reads: {lines[lineno - 1].strip()!r}."
        raise InputError(
            f"the spec file is not valid TOML: {detail}.{line_text} Fix the syntax there "
            '(strings need double quotes, lists are written [1.0, 2.0], tables start with a '
            "[name] header, and each key may appear only once per table).",
            source=source,
            where=where,
        ) from exc
    return raw, data


def load_spec(path: str | os.PathLike[str], overrides: Mapping[str, object] | None = None
              ) -> Spec:
    """Read a spec file, validate it completely, and apply command-line overrides.

    Args:
        path: The spec TOML file. Relative paths inside it (the robot URDF) are resolved
            against its directory.
        overrides: Values from command-line flags, keyed by key paths from
            :data:`OVERRIDABLE` (e.g. ``{"controller.kv": 40.0}``); ``None`` values are
            ignored. Flags win over the file, which wins over defaults.

    Returns:
        The validated, frozen spec, with :attr:`Spec.sha256` of the file bytes.

    Raises:
        InputError: If the file cannot be read, is not valid TOML (the message names the
            line and column), or fails validation.

    """
    source = os.fspath(path)
    raw, data = _read_toml(source)
    base_dir = Path(os.path.abspath(source)).parent
    data, included, includes = _merge_includes(data, base_dir, source)
    spec = parse_spec(
        data,
        source=source,
        base_dir=base_dir,
        sha256=hashlib.sha256(raw).hexdigest(),
        overrides=overrides,
    )
    if not includes:
        return spec
    sources = dict(spec.sources)
    for key, origin in included.items():
        if sources.get(key) == "spec":
            sources[key] = f"include:{origin}"
    return dataclasses.replace(spec, sources=_ReadOnlyMap(sources), includes=includes)


INCLUDABLE = ("kv", "mu", "ultimate_bound", "alpha", "theorem")
"""[controller] keys an included file may set: the gains that ``rctcert tune`` writes."""


def _merge_includes(data: dict[str, Any], base_dir: Path, source: str
                    ) -> tuple[dict[str, Any], dict[str, str], tuple[tuple[str, str], ...]]:
    """Merge the files named by the top-level ``include`` key into the spec's data.

    An included file (a gains file from ``rctcert tune``) may hold only a ``[controller]``
    table with the keys of :data:`INCLUDABLE`; a key set both in the spec and in an include
    is an error, so that no value silently shadows another.

    Returns:
        The merged data (without ``include``), key path -> included file for each merged
        key, and ``(path, sha256)`` of every included file.

    """
    if "include" not in data:
        return data, {}, ()
    data = {k: (dict(v) if isinstance(v, dict) else v) for k, v in data.items()}
    names = data.pop("include")
    if isinstance(names, str):
        names = [names]
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
        raise InputError(
            f"include must be a file name or a list of file names, not {_show(names)}; "
            'e.g. include = "gains.toml" (relative to this spec).', source=source,
            where="include")
    merged: dict[str, str] = {}
    hashes: list[tuple[str, str]] = []
    for name in names:
        inc_source = os.fspath(base_dir / name)
        raw, inc = _read_toml(inc_source)
        hashes.append((name, hashlib.sha256(raw).hexdigest()))
        for table, values in inc.items():
            if table != "controller" or not isinstance(values, dict):
                raise InputError(
                    f"an included file may only hold a [controller] table with gains "
                    f"({', '.join(INCLUDABLE)}), not {table!r}; move it into the spec.",
                    source=inc_source, where=str(table))
            for key, value in values.items():
                if key not in INCLUDABLE:
                    raise InputError(
                        f"[controller].{key} cannot come from an included file; only "
                        f"{', '.join(INCLUDABLE)} can. Set it in the spec.",
                        source=inc_source, where=f"[controller].{key}")
                path = f"controller.{key}"
                controller = data.setdefault("controller", {})
                if key in controller:
                    where = merged.get(path, source)
                    raise InputError(
                        f"[controller].{key} is set both in {where} and in {inc_source}; "
                        "keep it in one place.", source=inc_source, where=f"[controller].{key}")
                controller[key] = value
                merged[path] = name
    return data, merged, tuple(hashes)




def default_spec(
    robot: str,
    *,
    base_dir: Path,
    qddot_max: float | Sequence[float],
    overrides: Mapping[str, object] | None = None,
) -> Spec:
    """Build a spec from command-line values only (``rctcert check ROBOT`` without --spec).

    Every value is its default except ``robot`` and ``trajectory.qddot_max``, which are
    recorded with source ``"flag"``.

    Args:
        robot: Bundled robot name or URDF path (relative to ``base_dir``).
        base_dir: Directory a relative robot path is resolved against (usually the
            current directory).
        qddot_max: Bound on the desired joint accelerations, rad/s², one number or one
            per joint. Required: there is no sensible default.
        overrides: As for :func:`load_spec`.

    Returns:
        The validated spec, with :attr:`Spec.source` ``"<flags>"``.

    Raises:
        InputError: If a value is invalid.

    """
    qdd: object = list(qddot_max) if isinstance(qddot_max, (list, tuple, np.ndarray)) \
        else qddot_max
    if isinstance(qdd, list):
        qdd = [x.item() if isinstance(x, np.generic) else x for x in qdd]
    elif isinstance(qdd, np.generic):
        qdd = qdd.item()
    data = {"robot": robot, "trajectory": {"qddot_max": qdd}}
    spec = parse_spec(data, source="<flags>", base_dir=base_dir, overrides=overrides)
    sources = dict(spec.sources)
    sources["robot"] = "flag"
    sources["trajectory.qddot_max"] = "flag"
    return Spec(
        **{f.name: getattr(spec, f.name) for f in fields(spec) if f.name != "sources"},
        sources=_ReadOnlyMap(sources),
    )


# --------------------------------------------------------------------------------------
# Per-joint values
# --------------------------------------------------------------------------------------

_URDF_WHAT = {
    "region.q_min": "lower position limit",
    "region.q_max": "upper position limit",
    "region.qdot_max": "velocity limit",
}


def resolve_joint_values(
    value: PerJoint,
    *,
    key: str,
    joint_names: Sequence[str],
    default: Sequence[float | None] | None,
    source: str,
) -> tuple[np.ndarray, str]:
    """Turn a per-joint spec value into one number per joint.

    A scalar is broadcast to every joint, a list must have one entry per joint, and an
    absent value (``None``) takes ``default`` (usually the URDF limits).

    Args:
        value: The value as stored in the spec (scalar, tuple/list, or ``None``).
        key: Its key path, ``"region.q_min"`` or ``"[region].q_min"``.
        joint_names: The joints, in the order the values refer to.
        default: One default per joint, used when ``value`` is ``None``; an entry that is
            ``None`` or not finite means the URDF has no value for that joint. ``None``
            means there is no default at all.
        source: The spec file, for error messages.

    Returns:
        A float64 array with one value per joint, and ``"spec"`` if it came from
        ``value`` or ``"urdf"`` if it came from ``default``.

    Raises:
        InputError: If a list has the wrong length, or ``value`` is ``None`` and a joint
            has no default.
        ValueError: If ``default`` has the wrong length (a programming error).

    """
    where = _where(key)
    path = key if not key.startswith("[") else key[1:].replace("]", "", 1)
    n = len(joint_names)
    names = ", ".join(joint_names)
    s = "" if n == 1 else "s"
    if value is None:
        if default is None:
            arr = np.full(n, np.nan)
        else:
            if len(default) != n:
                raise ValueError(
                    f"default for {where} has {len(default)} entries for {n} joints"
                )
            arr = np.array([np.nan if d is None else float(d) for d in default],
                           dtype=np.float64)
        missing = [nm for nm, x in zip(joint_names, arr, strict=True) if not np.isfinite(x)]
        if missing:
            what = _URDF_WHAT.get(path)
            who = ("joint " if len(missing) == 1 else "joints ") + ", ".join(
                f"'{m}'" for m in missing)
            has = "has" if len(missing) == 1 else "have"
            unit = _KEYS_BY_WHERE[where].unit if where in _KEYS_BY_WHERE else ""
            if what:
                head = f"{who} {has} no {what} in the URDF"
            else:
                head = f"{who} {has} no default for {where}"
            extra = ""
            if path in ("region.q_min", "region.q_max"):
                extra = (" (a continuous joint has no position limits: give the range the "
                         "certificate should cover, e.g. q_min = -3.14, q_max = 3.14)")
            raise InputError(
                f"{head}: set {where}{f' ({unit})' if unit else ''}, one value per joint in "
                f"the order {names}, or a single number for all{extra}.",
                source=source,
                where=where,
            )
        return arr, "urdf"
    if isinstance(value, (tuple, list, np.ndarray)):
        if len(value) != n:
            m = len(value)
            raise InputError(
                f"{where} has {m} entr{'y' if m == 1 else 'ies'} but the robot has {n} "
                f"joint{s} ({names}): give one value per joint in that order, or a single "
                "number for all.",
                source=source,
                where=where,
            )
        return np.array(value, dtype=np.float64), "spec"
    return np.full(n, float(value), dtype=np.float64), "spec"


# --------------------------------------------------------------------------------------
# `rctcert init`
# --------------------------------------------------------------------------------------


def _toml_str(s: str) -> str:
    return json.dumps(s, ensure_ascii=False)


def _toml_num(x: float | None) -> str:
    if x is None or not math.isfinite(x):
        return "nan"
    return repr(float(x))


def init_spec_text(
    robot: str,
    joints: Sequence[tuple[str, float | None, float | None, float | None]],
    *,
    lock_joints: Sequence[str] = (),
    payload_frame: str | None = None,
    periodic: Collection[str] = (),
) -> str:
    """Write a commented starter spec (the output of ``rctcert init ROBOT``).

    Every key of the format appears with a comment giving its unit and meaning; keys
    whose default is "absent" (``kv``, ``alpha``, ``trajectory.qdot_max`` and, unless
    given, ``payload_frame``) are written commented out. The region is filled with the
    URDF limits and ``qddot_max`` with a starter value of twice each velocity limit.
    A value the URDF lacks is written as ``nan`` with a comment saying it must be
    edited; :func:`load_spec` rejects ``nan``, so such a file does not load until edited.

    Args:
        robot: Robot name or URDF path, written as ``robot``.
        joints: ``(name, lower, upper, velocity)`` for each joint in model order (rad or
            m, rad/s or m/s; ``None`` where the URDF has no value). Joints named in
            ``lock_joints`` are listed but left out of the per-joint lists.
        lock_joints: Joint names to write into ``lock_joints``.
        payload_frame: Frame to write as ``payload_frame``; ``None`` writes it commented
            out (the default is the last link).
        periodic: Revolute joints without a URDF range (continuous ones): their range is
            written as [-π, π], which covers every configuration since M, C and g are
            2π-periodic in a revolute angle.

    Returns:
        The TOML text. With complete URDF limits it loads with :func:`load_spec`.

    """
    locked = set(lock_joints)
    joints = [_with_periodic(j, periodic) for j in joints]
    active = [j for j in joints if j[0] not in locked]
    missing_any = bool(init_spec_gaps(joints, lock_joints=lock_joints))
    width = max([len(j[0]) for j in joints] + [4])

    out: list[str] = []
    w = out.append
    w(f"# rctcert spec for {_toml_str(robot)}, written by `rctcert init`.")
    w("# Every key is listed with its unit and meaning; delete a key to get its default.")
    w("# Per-joint keys take one number per joint, in the joint order below, or a single")
    w("# number for all joints. Lines marked \"edit\" need your attention.")
    if missing_any:
        w("#")
        w("# EDIT REQUIRED: the URDF lacks some limits. Those entries are written as nan,")
        w("# a placeholder that rctcert refuses: replace every nan before using this file.")
    w("#")
    w("# Joints (the order of every per-joint list):")
    idx = 0
    for name, lower, upper, vel in joints:
        if name in locked:
            w(f"#     - {name:<{width}}  locked (held at its neutral value; not in the lists)")
            continue
        idx += 1
        origin = "(URDF; no position limit there: [-pi, pi])" if name in periodic else "(URDF)"
        w(
            f"#   {idx:>2}. {name:<{width}}  lower {_short(lower)}, upper {_short(upper)}, "
            f"velocity {_short(vel)} {origin}"
        )
    w("")
    w(f"robot = {_toml_str(robot)}  # bundled robot name, or a URDF path relative to this file")
    locks = ", ".join(_toml_str(n) for n in lock_joints)
    w(f"lock_joints = [{locks}]  # joint names held at their neutral value")
    w("strict_inertia = false  # true: refuse inertias that break the triangle inequality "
      "(default: warn)")
    w(f"description = {_toml_str(f'Starter spec for {robot}')}  # free text for the report")
    w("")

    def per_joint(key: str, unit: str, meaning: str, idx_: int, scale: float,
                  missing_note: str) -> None:
        w(f"{key} = [  # {unit}: {meaning}")
        for j in active:
            name, raw = j[0], j[idx_]
            v = None if raw is None else float(raw)
            if v is None or not math.isfinite(v):
                w(f"  nan,  # {name} -- EDIT: {missing_note}")
            elif name in periodic and idx_ in (1, 2):
                w(f"  {_toml_num(scale * v)},  # {name}: no URDF limit; [-pi, pi] covers every "
                  "angle (M, C, g are 2 pi-periodic)")
            else:
                w(f"  {_toml_num(scale * v)},  # {name}")
        w("]")

    w("[region]  # where the certificate holds; defaults: the URDF limits")
    per_joint("q_min", "rad (m for prismatic joints)", "lowest position of each joint", 1,
              1.0, "the URDF has no lower limit (continuous joint?); give the lowest position "
              "to certify")
    per_joint("q_max", "rad (m for prismatic joints)", "highest position of each joint", 2,
              1.0, "the URDF has no upper limit (continuous joint?); give the highest "
              "position to certify")
    per_joint("qdot_max", "rad/s", "bound on each joint's speed |q̇_i|", 3, 1.0,
              "the URDF has no velocity limit; give the highest speed to certify")
    w("")
    w("[trajectory]  # the desired trajectories the controller may be asked to track")
    w("# qdot_max = [...]  # rad/s: bound on |q̇_d,i|; default: 0.8 x [region].qdot_max,")
    w("#                  # leaving 20 % of the speed to the tracking error rate (H4)")
    w("# edit: your trajectories' acceleration bound (the starter is 2 x velocity limit)")
    per_joint("qddot_max", "rad/s^2", "bound on |q̈_d,i| (required)", 3, 2.0,
              "no velocity limit to derive a starter from; give your acceleration bound")
    w("")
    w("[uncertainty]  # the real robot, relative to the URDF (edit: all zero = exact URDF)")
    w("mass_scale = 0.0  # fraction in [0, 1): each link's mass and inertia scaled by a "
      "factor in [1-x, 1+x]")
    w("payload_mass = [0.0, 0.0]  # kg: point payload mass range [lo, hi] (a number m means "
      "[0, m])")
    if payload_frame is None:
        w('# payload_frame = "tool0"  # frame the payload is attached to; default: the last '
          "link")
    else:
        w(f"payload_frame = {_toml_str(payload_frame)}  # frame the payload is attached to")
    w("payload_offset = 0.0  # m: half-width of the cube around payload_frame where the "
      "payload sits")
    w("viscous_friction = 0.0  # N m s/rad: per-joint bound on viscous friction (number or "
      "list)")
    w("coulomb_friction = 0.0  # N m: per-joint bound on Coulomb friction (number or list)")
    w("disturbance = 0.0  # N m: bound on the norm of an external joint torque")
    w("")
    w("[controller]  # the controller's model (M_c, C_c, g_c) and gains")
    w('inertia = "nominal"  # model of M: "nominal" | "diagonal" | "constant"')
    w('coriolis = "nominal"  # model of C: "nominal" | "none"')
    w('gravity = "nominal"  # model of g: "nominal" | "none"')
    w("# kv = 50.0  # 1/s, > 0: velocity gain to certify; absent: compute the thresholds only")
    w(f"mu = {_toml_num(DEFAULT_MU)}  # 1/s, > 0")
    w(f"ultimate_bound = {_toml_num(DEFAULT_ULTIMATE_BOUND)}  # rad/s, > 0: ultimate bound "
      "on the tracking error")
    w("# alpha = 1.5  # s/sqrt(kg m^2), > 0: robust gain; give alpha OR ultimate_bound, not "
      "both")
    w('theorem = "best"  # "living" | "relaxed" | "original" | "best"')
    w("")
    w("[sampling]")
    w(f"samples = {DEFAULT_SAMPLES}  # integer >= 2: number of samples")
    w(f"seed = {DEFAULT_SEED}  # integer >= 0: random seed")
    w(f'method = "{DEFAULT_METHOD}"  # "sobol" | "iid"')
    return "\n".join(out) + "\n"


def _with_periodic(joint: tuple[str, float | None, float | None, float | None],
                   periodic: Collection[str]
                   ) -> tuple[str, float | None, float | None, float | None]:
    name, lower, upper, vel = joint
    if name in periodic and (lower is None or upper is None):
        return (name, -math.pi, math.pi, vel)
    return joint


def init_spec_gaps(
    joints: Sequence[tuple[str, float | None, float | None, float | None]],
    *,
    lock_joints: Sequence[str] = (),
    periodic: Collection[str] = (),
) -> list[str]:
    """The values :func:`init_spec_text` cannot fill from the URDF (written as ``nan``).

    Args:
        joints: As for :func:`init_spec_text`.
        lock_joints: Joints left out of the per-joint lists.
        periodic: As for :func:`init_spec_text` (their range is filled).

    Returns:
        One phrase per missing value, e.g. ``"[region].qdot_max of joint 'j2' (no
        velocity limit)"``; empty when the spec is complete.

    """
    gaps: list[str] = []
    for joint in joints:
        name, lower, upper, vel = _with_periodic(joint, periodic)
        if name in lock_joints:
            continue
        for key, value, why in (("[region].q_min", lower, "no lower limit"),
                                ("[region].q_max", upper, "no upper limit"),
                                ("[region].qdot_max", vel, "no velocity limit"),
                                ("[trajectory].qddot_max", vel, "no velocity limit")):
            if value is None or not math.isfinite(value):
                gaps.append(f"{key} of joint '{name}' ({why} in the URDF)")
    return gaps


def _short(x: float | None) -> str:
    if x is None or not math.isfinite(x):
        return "none"
    return f"{x:.6g}"
