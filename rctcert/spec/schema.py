"""The spec's schema: every key once, with its check, default, unit, example and doc.

The tables and keys here are the format: the parser accepts exactly these, the frozen
:class:`~rctcert.spec.model.Spec` has one field per key, and ``rctcert init`` writes its
starter spec from them (:mod:`rctcert.spec.template`), so a key added here is checked,
stored and documented in one place.
"""

from __future__ import annotations

from dataclasses import dataclass

from rctcert.spec import validators as v
from rctcert.spec.messages import Check, Ctx, bracketed
from rctcert.spec.model import (
    COUPLING_MODELS,
    DEFAULT_METHOD,
    DEFAULT_MU,
    DEFAULT_PROOF_GAP,
    DEFAULT_PROOF_SECONDS,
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
        default: The value when the key is absent; ``None`` means absent (``rctcert init``
            then writes the key commented out, with ``starter``).
        unit: The unit or kind of value, quoted in error messages.
        example: A valid value (or assignment) quoted in error messages.
        doc: One line for the ``rctcert init`` template: unit, meaning, range.
        required: The spec must give the key.
        starter: TOML text ``rctcert init`` writes (commented out) for a key whose default
            is absent; ``None`` for keys with a default or filled in from the robot.

    """

    check: Check
    default: object
    unit: str
    example: str
    doc: str
    required: bool = False
    starter: str | None = None

    def validate(self, value: object, where: str, ctx: Ctx) -> object:
        """Check a raw value of this key, given at ``where`` (e.g. ``[region].q_min``)."""
        return self.check(value, where, ctx, self)


def _choices(choices: tuple[str, ...]) -> str:
    return " | ".join(f'"{c}"' for c in choices)


_NONNEG = v.Range(ge=0.0)
_POS = v.Range(gt=0.0)
_ANY = v.Range()
_RAD = "rad, or m for prismatic joints"

TOP_KEYS: dict[str, Key] = {
    "robot": Key(v.robot, None, "bundled robot name or URDF path", '"ur5"',
                 "bundled robot name, or a URDF path relative to this file", required=True),
    "lock_joints": Key(v.lock_joints, (), "list of joint names", '["wrist_3_joint"]',
                       "joint names held at their neutral value"),
    "strict_inertia": Key(v.boolean, False, "true or false", "true",
                          "true: refuse inertias that break the triangle inequality "
                          "(default: warn)"),
    "description": Key(v.string(optional=False), "", "free text", '"UR5 with gripper"',
                       "free text for the report"),
    "armature": Key(v.per_joint(_NONNEG, "it is a rotor inertia, added to M's diagonal"), 0.0,
                    "kg m^2 (kg for prismatic joints)", "armature = 0.1 or [0.1, 0.1, 0.05]",
                    "kg m^2 (kg for prismatic joints): each drive's reflected rotor inertia "
                    "(gear ratio^2 x rotor inertia), added to M's diagonal; URDFs do not carry "
                    "it; scaled with the links by [uncertainty].mass_scale"),
}
"""The keys above the first table header."""

TABLE_DOCS: dict[str, str] = {
    "region": "where the certificate holds; defaults: the URDF limits",
    "trajectory": "the desired trajectories the controller may be asked to track",
    "uncertainty": "the real robot, relative to the URDF (edit: all zero = exact URDF)",
    "controller": "the controller's model (M_c, C_c, g_c) and gains",
    "sampling": "how the uncertainty and the region are sampled",
    "proof": "rctcert check --prove: the proof over q of the M-family and velocity constants",
}
"""One line per table, written after its header by ``rctcert init``."""

SCHEMA: dict[str, dict[str, Key]] = {
    "region": {
        "q_min": Key(v.per_joint(_ANY), None, _RAD, "q_min = -3.14 or q_min = [-3.14, -2.5]",
                     "rad (m for prismatic joints): lowest position of each joint"),
        "q_max": Key(v.per_joint(_ANY), None, _RAD, "q_max = 3.14 or q_max = [3.14, 2.5]",
                     "rad (m for prismatic joints): highest position of each joint"),
        "qdot_max": Key(v.per_joint(_NONNEG, "it bounds |q̇_i|"), None, "rad/s",
                        "qdot_max = 2.0 or qdot_max = [2.0, 3.0]",
                        "rad/s: bound on each joint's speed |q̇_i|"),
    },
    "trajectory": {
        "qdot_max": Key(v.per_joint(_NONNEG, "it bounds |q̇_d,i|"), None, "rad/s",
                        "qdot_max = 1.0 or qdot_max = [1.0, 1.5]",
                        "rad/s: bound on |q̇_d,i|; default: 0.8 x [region].qdot_max, leaving "
                        "headroom for the error rate (H4)", starter="1.0"),
        "qddot_max": Key(v.per_joint(_NONNEG, "it bounds |q̈_d,i|"), None, "rad/s^2",
                         "qddot_max = 5.0 or qddot_max = [5.0, 8.0]",
                         "rad/s^2: bound on |q̈_d,i|", required=True),
    },
    "uncertainty": {
        "mass_scale": Key(
            v.number(v.Range(ge=0.0, lt=1.0),
                     "each link's mass and inertia lies in [1-x, 1+x] times the URDF value, "
                     "so x must be in [0, 1)"),
            0.0, "dimensionless fraction", "mass_scale = 0.1 (for +-10%)",
            "fraction in [0, 1): each link's mass and inertia scaled by a factor in "
            "[1-x, 1+x]"),
        "payload_mass": Key(v.payload_mass, (0.0, 0.0), "kg", "payload_mass = [0.0, 2.0]",
                            "kg: point payload mass range [lo, hi] (a number m means [0, m])"),
        "payload_frame": Key(v.string(optional=True), None, "a frame name from the URDF",
                             'payload_frame = "tool0"',
                             "frame the payload is attached to; default: the last link",
                             starter='"tool0"'),
        "payload_offset": Key(
            v.number(_NONNEG, "it is the half-width of the cube where the payload sits"),
            0.0, "m", "payload_offset = 0.05",
            "m: half-width of the cube around payload_frame where the payload sits"),
        "viscous_friction": Key(v.per_joint(_NONNEG, "it is a bound on a magnitude"), 0.0,
                                "N m s/rad", "viscous_friction = 0.5 or [0.5, 0.3]",
                                "N m s/rad: per-joint bound on viscous friction (number or "
                                "list)"),
        "coulomb_friction": Key(v.per_joint(_NONNEG, "it is a bound on a magnitude"), 0.0,
                                "N m", "coulomb_friction = 1.0 or [1.0, 0.5]",
                                "N m: per-joint bound on Coulomb friction (number or list)"),
        "disturbance": Key(
            v.number(_NONNEG, "it bounds the norm of an external joint torque"),
            0.0, "N m", "disturbance = 0.5",
            "N m: bound on the norm of an external joint torque"),
    },
    "controller": {
        "inertia": Key(v.enum(INERTIA_MODELS), "nominal", "model of M", '"nominal"',
                       f"model of M: {_choices(INERTIA_MODELS)}"),
        "coriolis": Key(v.enum(COUPLING_MODELS), "nominal", "model of C", '"nominal"',
                        f"model of C: {_choices(COUPLING_MODELS)}"),
        "gravity": Key(v.enum(COUPLING_MODELS), "nominal", "model of g", '"nominal"',
                       f"model of g: {_choices(COUPLING_MODELS)}"),
        "kv": Key(v.number(_POS, alternative="remove the key to compute the thresholds only"),
                  None, "1/s", "kv = 50.0",
                  "1/s, > 0: velocity gain to certify; absent: compute the thresholds only",
                  starter="50.0"),
        "mu": Key(v.number(_POS), DEFAULT_MU, "1/s", "mu = 1.0",
                  "1/s, > 0: sliding-variable gain"),
        "ultimate_bound": Key(v.number(_POS), DEFAULT_ULTIMATE_BOUND, "rad/s",
                              "ultimate_bound = 0.2",
                              "rad/s, > 0: ultimate bound on the tracking error"),
        "alpha": Key(v.number(_POS), None, "s/sqrt(kg m^2)", "alpha = 1.5",
                     "s/sqrt(kg m^2), > 0: robust gain; give alpha OR ultimate_bound, not both",
                     starter="1.5"),
        "theorem": Key(v.enum(THEOREMS), "best", "which theorem", '"best"',
                       f"which theorem: {_choices(THEOREMS)}"),
    },
    "sampling": {
        "samples": Key(v.integer(2, "at least two samples are needed"), DEFAULT_SAMPLES,
                       "number of samples", "samples = 4096",
                       "integer >= 2: number of samples"),
        "seed": Key(v.integer(0), DEFAULT_SEED, "random seed", "seed = 0",
                    "integer >= 0: random seed"),
        "method": Key(v.enum(SAMPLING_METHODS), DEFAULT_METHOD, "sampling method", '"sobol"',
                      f"sampling method: {_choices(SAMPLING_METHODS)}"),
    },
    "proof": {
        "gap": Key(v.number(v.Range(gt=0.0, lt=1.0),
                            "it is a relative gap between a proven bound and an attained value"),
                   DEFAULT_PROOF_GAP, "fraction in (0, 1)", "gap = 0.05",
                   "fraction in (0, 1): a constant's search stops when its proven bound is "
                   "within this of a value attained at a real point"),
        "seconds": Key(v.number(_POS), DEFAULT_PROOF_SECONDS, "s", "seconds = 120.0",
                       "s, > 0: wall-time budget of the proof (a proof out of budget still "
                       "proves its looser bound)"),
        "cells": Key(v.integer(1), None, "number of cells", "cells = 200000",
                     "integer >= 1: budget in q-cells evaluated; absent: none",
                     starter="200000"),
    },
}
"""Each table's keys, in the order of the format."""

assert tuple(SCHEMA) == TABLES == tuple(TABLE_DOCS), TABLES  # the model's order is the schema's

KEYS_BY_WHERE: dict[str, Key] = {
    **TOP_KEYS,
    **{bracketed(f"{t}.{k}"): key for t, keys in SCHEMA.items() for k, key in keys.items()},
}
"""Every key by its path as messages write it: ``"robot"``, ``"[region].q_min"``."""

ALL_KEYS: tuple[str, ...] = tuple(TOP_KEYS) + tuple(
    f"{t}.{k}" for t, keys in SCHEMA.items() for k in keys
)
"""Every key path of the format, in order; each appears in :attr:`Spec.sources`."""
