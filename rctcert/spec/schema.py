"""The spec's schema: every key once, with its check, default, unit and example.

The tables and keys here are the format: the parser accepts exactly these, and the frozen
:class:`~rctcert.spec.model.Spec` has one field per key.
"""

from __future__ import annotations

from dataclasses import dataclass

from rctcert.spec import validators as v
from rctcert.spec.messages import Check, Ctx, bracketed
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


@dataclass(frozen=True)
class Key:
    """One key of the format.

    Attributes:
        check: Checks a raw value and returns it as the spec stores it
            (:mod:`rctcert.spec.validators`).
        default: The value when the key is absent; ``None`` means absent.
        unit: The unit or kind of value, quoted in error messages.
        example: A valid value (or assignment) quoted in error messages.
        required: The spec must give the key.

    """

    check: Check
    default: object
    unit: str
    example: str
    required: bool = False

    def validate(self, value: object, where: str, ctx: Ctx) -> object:
        """Check a raw value of this key, given at ``where`` (e.g. ``[region].q_min``)."""
        return self.check(value, where, ctx, self)


_NONNEG = v.Range(ge=0.0)
_POS = v.Range(gt=0.0)
_ANY = v.Range()
_RAD = "rad, or m for prismatic joints"

TOP_KEYS: dict[str, Key] = {
    "robot": Key(v.robot, None, "bundled robot name or URDF path", '"ur5"', required=True),
    "lock_joints": Key(v.lock_joints, (), "list of joint names", '["wrist_3_joint"]'),
    "strict_inertia": Key(v.boolean, False, "true or false", "true"),
    "description": Key(v.string(optional=False), "", "free text", '"UR5 with gripper"'),
}
"""The keys above the first table header."""

SCHEMA: dict[str, dict[str, Key]] = {
    "region": {
        "q_min": Key(v.per_joint(_ANY), None, _RAD, "q_min = -3.14 or q_min = [-3.14, -2.5]"),
        "q_max": Key(v.per_joint(_ANY), None, _RAD, "q_max = 3.14 or q_max = [3.14, 2.5]"),
        "qdot_max": Key(v.per_joint(_NONNEG, "it bounds |q̇_i|"), None, "rad/s",
                        "qdot_max = 2.0 or qdot_max = [2.0, 3.0]"),
    },
    "trajectory": {
        "qdot_max": Key(v.per_joint(_NONNEG, "it bounds |q̇_d,i|"), None, "rad/s",
                        "qdot_max = 1.0 or qdot_max = [1.0, 1.5]"),
        "qddot_max": Key(v.per_joint(_NONNEG, "it bounds |q̈_d,i|"), None, "rad/s^2",
                         "qddot_max = 5.0 or qddot_max = [5.0, 8.0]", required=True),
    },
    "uncertainty": {
        "mass_scale": Key(
            v.number(v.Range(ge=0.0, lt=1.0),
                     "each link's mass and inertia lies in [1-x, 1+x] times the URDF value, "
                     "so x must be in [0, 1)"),
            0.0, "dimensionless fraction", "mass_scale = 0.1 (for +-10%)"),
        "payload_mass": Key(v.payload_mass, (0.0, 0.0), "kg", "payload_mass = [0.0, 2.0]"),
        "payload_frame": Key(v.string(optional=True), None, "a frame name from the URDF",
                             'payload_frame = "tool0"'),
        "payload_offset": Key(
            v.number(_NONNEG, "it is the half-width of the cube where the payload sits"),
            0.0, "m", "payload_offset = 0.05"),
        "viscous_friction": Key(v.per_joint(_NONNEG, "it is a bound on a magnitude"), 0.0,
                                "N m s/rad", "viscous_friction = 0.5 or [0.5, 0.3]"),
        "coulomb_friction": Key(v.per_joint(_NONNEG, "it is a bound on a magnitude"), 0.0,
                                "N m", "coulomb_friction = 1.0 or [1.0, 0.5]"),
        "disturbance": Key(
            v.number(_NONNEG, "it bounds the norm of an external joint torque"),
            0.0, "N m", "disturbance = 0.5"),
    },
    "controller": {
        "inertia": Key(v.enum(INERTIA_MODELS), "nominal", "model of M", '"nominal"'),
        "coriolis": Key(v.enum(COUPLING_MODELS), "nominal", "model of C", '"nominal"'),
        "gravity": Key(v.enum(COUPLING_MODELS), "nominal", "model of g", '"nominal"'),
        "kv": Key(v.number(_POS, alternative="remove the key to compute the thresholds only"),
                  None, "1/s", "kv = 50.0"),
        "mu": Key(v.number(_POS), DEFAULT_MU, "1/s", "mu = 1.0"),
        "ultimate_bound": Key(v.number(_POS), DEFAULT_ULTIMATE_BOUND, "rad/s",
                              "ultimate_bound = 0.2"),
        "alpha": Key(v.number(_POS), None, "s/sqrt(kg m^2)", "alpha = 1.5"),
        "theorem": Key(v.enum(THEOREMS), "best", "which theorem", '"best"'),
    },
    "sampling": {
        "samples": Key(v.integer(2, "at least two samples are needed"), DEFAULT_SAMPLES,
                       "number of samples", "samples = 4096"),
        "seed": Key(v.integer(0), DEFAULT_SEED, "random seed", "seed = 0"),
        "method": Key(v.enum(SAMPLING_METHODS), DEFAULT_METHOD, "sampling method", '"sobol"'),
    },
}
"""Each table's keys, in the order of the format."""

assert tuple(SCHEMA) == TABLES, TABLES  # the model's order is the schema's

KEYS_BY_WHERE: dict[str, Key] = {
    **TOP_KEYS,
    **{bracketed(f"{t}.{k}"): key for t, keys in SCHEMA.items() for k, key in keys.items()},
}
"""Every key by its path as messages write it: ``"robot"``, ``"[region].q_min"``."""

ALL_KEYS: tuple[str, ...] = tuple(TOP_KEYS) + tuple(
    f"{t}.{k}" for t, keys in SCHEMA.items() for k in keys
)
"""Every key path of the format, in order; each appears in :attr:`Spec.sources`."""
