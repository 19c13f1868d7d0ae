"""Questions about a validated URDF's joints, asked before (or instead of) loading it.

The certified region and ``rctcert init`` need the URDF's own joint limits
(:func:`joint_limits`), the joints whose angle is periodic (:func:`periodic_joints`),
whether some joint moves no mass, which would make M(q) singular (:func:`inertia_gap`),
and the joints to lock to certify the chain to one link (:func:`tip_locks`). Positions
are in rad or m, velocities in rad/s or m/s.
"""

from __future__ import annotations

import difflib
from collections.abc import Mapping, Sequence

import numpy as np

from rctcert.errors import InputError
from rctcert.robot.urdf.info import JointInfo, UrdfInfo
from rctcert.robot.urdf.values import quoted


def periodic_joints(joints: Sequence[JointInfo]) -> list[int]:
    """Indices of the revolute joints without a usable URDF range.

    That is a continuous joint, Bullet's "unlimited" lower > upper, or the
    lower = upper = 0 placeholder. M, C and g are 2π-periodic in such an angle, so
    [-π, π] covers every configuration: it is their default range.
    """
    return [i for i, j in enumerate(joints)
            if j.type in ("continuous", "revolute") and j.lower is None]


def joint_limits(joints: Sequence[JointInfo]) -> Mapping[str, np.ndarray]:
    """URDF lower, upper and velocity limits of ``joints`` (NaN where the URDF has none)."""

    def arr(values: Sequence[float | None]) -> np.ndarray:
        return np.array([np.nan if v is None else v for v in values], dtype=float)

    return {
        "lower": arr([j.lower for j in joints]),
        "upper": arr([j.upper for j in joints]),
        "velocity": arr([j.velocity for j in joints]),
    }


def inertia_gap(info: UrdfInfo, kept: Sequence[JointInfo]) -> str | None:
    """Why M(q) must be singular for lack of inertial data, or ``None``.

    Args:
        info: The validated URDF.
        kept: The unlocked movable joints.

    Returns:
        A message naming the links without mass and the fix, when no link has mass (a
        kinematic-only file) or some unlocked joint moves no link with mass.

    """
    massive = {i.link for i in info.inertials if i.mass > 0}
    lacking = [name for name in info.links if name not in massive]
    if not massive:
        shown = quoted(lacking[:12]) + (" ..." if len(lacking) > 12 else "")
        return (
            f"the URDF has no inertial data: none of its {len(info.links)} links has an "
            f"<inertial> with a positive mass ({shown}), so it describes the kinematics "
            "only and M(q) is zero. Use a URDF with inertias, e.g. the vendor's or a "
            "simulator's description of the robot (Gazebo, pybullet, MuJoCo), and give "
            "that file to rctcert")
    children: dict[str, list[str]] = {}
    for joint in info.joints:
        children.setdefault(joint.parent, []).append(joint.child)
    by_child = {j.name: j.child for j in info.joints}
    for joint in kept:
        below: list[str] = []
        stack = [by_child[joint.name]]
        while stack:
            link = stack.pop()
            below.append(link)
            stack.extend(children.get(link, ()))
        if not massive.intersection(below):
            return (
                f"the mass matrix M(q) is not positive definite: joint '{joint.name}' moves "
                f"no mass (the links it moves, {quoted(below)}, have no <inertial> with a "
                "positive mass). Give those links an <inertial> with positive mass and "
                f"inertia (the vendor's values), or lock '{joint.name}' (lock_joints)")
    return None


def tip_locks(info: UrdfInfo, tip: str) -> tuple[str, ...]:
    """The movable joints off the chain from the root link to ``tip``: what to lock.

    Args:
        info: The validated URDF.
        tip: A link name.

    Returns:
        Movable joints not between the root link and ``tip``, in model order.

    Raises:
        InputError: ``tip`` is not a link of the file.

    """
    if tip not in info.links:
        close = difflib.get_close_matches(tip, info.links, n=3)
        hint = f" Did you mean {quoted(close)}?" if close else ""
        raise InputError(
            f"--tip {tip!r} is not a link of the URDF.{hint} Its links are "
            f"{quoted(info.links[:40])}{' ...' if len(info.links) > 40 else ''}.",
            source=info.path, where="--tip")
    parent = {j.child: j for j in info.joints}
    chain: set[str] = set()
    link = tip
    while link in parent:
        chain.add(parent[link].name)
        link = parent[link].parent
    return tuple(j.name for j in info.movable() if j.name not in chain)
