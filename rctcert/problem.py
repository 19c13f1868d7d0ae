"""A spec resolved against its robot: every per-joint value an array, every value sourced.

The spec (:mod:`rctcert.spec`) is validated on its own; here it meets the URDF. Scalars
broadcast, lists are checked against the joint count, missing values come from the URDF,
and each resolved value records where it came from (flag > spec file > URDF > default).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np

from rctcert.robot import Robot, joint_limits, load_robot, open_robot, periodic_joints
from rctcert.spec import Spec, check_region, resolve_joint_values
from rctcert.status import Source

TRAJECTORY_SPEED_SHARE = 0.8
"""Default ``trajectory.qdot_max`` as a share of ``region.qdot_max``. The real velocity is
q̇ = q̇_d − ė: a desired trajectory allowed the region's whole speed would leave the region
as soon as the tracking error has a rate, and every bound holds only inside the region
(H4). The default leaves 20 % of each joint's speed to ė."""


@dataclass(frozen=True, eq=False)
class Problem:
    """Everything one certification needs, in SI units, one entry per unlocked joint.

    Attributes:
        spec: The validated spec it was resolved from.
        robot: The loaded robot.
        q_min, q_max: Certified region of joint positions (rad or m).
        qdot_max: Bound on |q̇_i| in the region (rad/s).
        qd_dot_max: Bound on the desired velocity |q̇_d,i| (rad/s).
        qd_ddot_max: Bound on the desired acceleration |q̈_d,i| (rad/s²).
        viscous: Per-joint viscous friction bound (N·m·s/rad).
        coulomb: Per-joint Coulomb friction bound (N·m).
        sources: Where each resolved value came from: key path -> spec|flag|default|urdf.
        warnings: Sentences about the inputs a reader of the certificate should see
            (values that exceed the URDF's limits, a trajectory as fast as the region).

    """

    spec: Spec
    robot: Robot
    q_min: np.ndarray
    q_max: np.ndarray
    qdot_max: np.ndarray
    qd_dot_max: np.ndarray
    qd_ddot_max: np.ndarray
    viscous: np.ndarray
    coulomb: np.ndarray
    sources: MappingProxyType[str, str] = field(repr=False)
    warnings: tuple[str, ...] = ()

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Unlocked joints, in model order."""
        return self.robot.joint_names

    @property
    def q_centre(self) -> np.ndarray:
        """Centre of the region (the ``constant`` controller inertia is M there)."""
        return 0.5 * (self.q_min + self.q_max)

    def resolved(self) -> dict[str, Any]:
        """Every resolved value with its source, for the certificate."""
        u, c, s = self.spec.uncertainty, self.spec.controller, self.spec.sampling

        def entry(key: str, value: Any) -> dict[str, Any]:
            if isinstance(value, np.ndarray):
                value = value.tolist()
            return {"value": value, "source": self.sources.get(key, Source.DEFAULT)}

        return {
            "robot": entry("robot", self.spec.robot),
            "lock_joints": entry("lock_joints", list(self.robot.locked)),
            "strict_inertia": entry("strict_inertia", self.spec.strict_inertia),
            "armature": entry("armature", np.asarray(self.robot.model.armature, float)),
            "region.q_min": entry("region.q_min", self.q_min),
            "region.q_max": entry("region.q_max", self.q_max),
            "region.qdot_max": entry("region.qdot_max", self.qdot_max),
            "trajectory.qdot_max": entry("trajectory.qdot_max", self.qd_dot_max),
            "trajectory.qddot_max": entry("trajectory.qddot_max", self.qd_ddot_max),
            "uncertainty.mass_scale": entry("uncertainty.mass_scale", u.mass_scale),
            "uncertainty.payload_mass": entry("uncertainty.payload_mass", list(u.payload_mass)),
            "uncertainty.payload_frame": entry("uncertainty.payload_frame",
                                               self.robot.payload_frame),
            "uncertainty.payload_offset": entry("uncertainty.payload_offset", u.payload_offset),
            "uncertainty.viscous_friction": entry("uncertainty.viscous_friction", self.viscous),
            "uncertainty.coulomb_friction": entry("uncertainty.coulomb_friction", self.coulomb),
            "uncertainty.disturbance": entry("uncertainty.disturbance", u.disturbance),
            "controller.inertia": entry("controller.inertia", c.inertia),
            "controller.coriolis": entry("controller.coriolis", c.coriolis),
            "controller.gravity": entry("controller.gravity", c.gravity),
            "controller.kv": entry("controller.kv", c.kv),
            "controller.mu": entry("controller.mu", c.mu),
            "controller.ultimate_bound": entry("controller.ultimate_bound", c.ultimate_bound),
            "controller.alpha": entry("controller.alpha", c.alpha),
            "controller.theorem": entry("controller.theorem", c.theorem),
            "sampling.samples": entry("sampling.samples", s.samples),
            "sampling.seed": entry("sampling.seed", s.seed),
            "sampling.method": entry("sampling.method", s.method),
        }


def resolve(spec: Spec) -> Problem:
    """Open and load the spec's robot and resolve every per-joint value against it."""
    src = spec.source
    robot_src = open_robot(spec.robot, base_dir=spec.base_dir, lock_joints=spec.lock_joints,
                           source=src, strict_inertia=spec.strict_inertia)
    names = [j.name for j in robot_src.movable]
    limits = joint_limits(robot_src.movable)
    periodic = periodic_joints(robot_src.movable)
    for key, end, value in (("lower", -np.pi, spec.region.q_min),
                            ("upper", np.pi, spec.region.q_max)):
        if value is None:
            for i in periodic:
                limits[key][i] = end
    sources = dict(spec.sources)
    if not spec.lock_joints and robot_src.locked:
        sources["lock_joints"] = Source.DEFAULT

    def per_joint(key: str, value: Any, default: np.ndarray | None) -> np.ndarray:
        arr, origin = resolve_joint_values(value, key=key, joint_names=names,
                                           default=None if default is None else list(default),
                                           source=src)
        if origin == "urdf":
            sources[key] = Source.URDF
        return arr

    q_min = per_joint("region.q_min", spec.region.q_min, limits["lower"])
    q_max = per_joint("region.q_max", spec.region.q_max, limits["upper"])
    check_region(q_min, q_max, source=src, joint_names=names)  # one side may be the URDF's
    # Signs and finiteness are checked once, by the spec's schema and the URDF reader.
    qdot_max = per_joint("region.qdot_max", spec.region.qdot_max, limits["velocity"])
    if spec.trajectory.qdot_max is None:
        qd_dot_max = TRAJECTORY_SPEED_SHARE * qdot_max
        sources["trajectory.qdot_max"] = Source.DEFAULT
    else:
        qd_dot_max = per_joint("trajectory.qdot_max", spec.trajectory.qdot_max, None)
    qd_ddot_max = per_joint("trajectory.qddot_max", spec.trajectory.qddot_max, None)
    viscous = per_joint("uncertainty.viscous_friction", spec.uncertainty.viscous_friction, None)
    coulomb = per_joint("uncertainty.coulomb_friction", spec.uncertainty.coulomb_friction, None)
    armature = per_joint("armature", spec.armature, None)

    from rctcert.bounds.budget import check_vertex_budget, tree_blocks, use_blocks  # before loading

    blocks = tree_blocks(robot_src.urdf.joints, names) if use_blocks() else None
    check_vertex_budget(qdot_max, src, blocks, names)
    robot = load_robot(robot_src, q_min, q_max, payload_frame=spec.uncertainty.payload_frame,
                       source=src, armature=armature)
    spanned = [names[i] for i in periodic
               if q_min[i] <= -np.pi and q_max[i] >= np.pi]
    if spanned:
        robot = dataclasses.replace(robot, assumptions=(*robot.assumptions, (
            f"{'Joint' if len(spanned) == 1 else 'Joints'} "
            + ", ".join(f"'{n}'" for n in spanned)
            + " (continuous, or without position limits in the URDF) "
            + ("is" if len(spanned) == 1 else "are")
            + " certified over [-pi, pi]: M, C and g are 2 pi-periodic in a revolute angle, "
            "so that range covers every configuration, and the closed loop cannot leave the "
            "region through these joints.")))
    if spec.uncertainty.payload_frame is None:
        sources["uncertainty.payload_frame"] = Source.DEFAULT
    warnings = (*beyond_urdf_limits(names, limits, q_min, q_max, qdot_max),
                *trajectory_as_fast_as_region(names, qdot_max, qd_dot_max))
    return Problem(spec, robot, q_min, q_max, qdot_max, qd_dot_max, qd_ddot_max, viscous,
                   coulomb, MappingProxyType(sources), warnings)


def beyond_urdf_limits(names: list[str], limits: Any, q_min: np.ndarray, q_max: np.ndarray,
                       qdot_max: np.ndarray) -> list[str]:
    """A warning per joint and limit where the region exceeds the URDF's (the spec wins)."""
    out = []
    checks = (("q_min", q_min, limits["lower"], np.less, "below the URDF's lower limit", "rad"),
              ("q_max", q_max, limits["upper"], np.greater, "above the URDF's upper limit",
               "rad"),
              ("qdot_max", qdot_max, limits["velocity"], np.greater,
               "above the URDF's velocity limit", "rad/s"))
    for key, value, urdf, beyond, words, unit in checks:
        with np.errstate(invalid="ignore"):
            bad = np.flatnonzero(np.isfinite(urdf) & beyond(value, urdf))
        out += [f"Joint {names[j]!r}: the region's {key} = {value[j]:.6g} {unit} is {words} "
                f"({urdf[j]:.6g} {unit}); the spec's value is used, so the certificate covers "
                "motion the URDF declares impossible." for j in bad]
    return out


def trajectory_as_fast_as_region(names: list[str], qdot_max: np.ndarray,
                                 qd_dot_max: np.ndarray) -> list[str]:
    """A warning when the desired speed bound reaches the region's for some joint."""
    bad = [names[j] for j in np.flatnonzero(qd_dot_max >= qdot_max)]
    if not bad:
        return []
    return [f"[trajectory].qdot_max is not below [region].qdot_max for joint(s) "
            f"{', '.join(map(repr, bad))}: the real velocity q̇ = q̇_d − ė then leaves the "
            "region as soon as the tracking error has a rate, and every bound holds only in "
            f"the region (H4). Leave headroom, e.g. the default {TRAJECTORY_SPEED_SHARE:g} × "
            "[region].qdot_max."]

