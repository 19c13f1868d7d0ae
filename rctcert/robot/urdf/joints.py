"""Check the joints of a URDF: each ``<joint>`` alone, then the ``<mimic>`` references.

:func:`check_joint` reads one joint into a :class:`~rctcert.robot.urdf.info.JointInfo`
(accepted type, existing parent and child links, a nonzero axis, a limit with a non-negative
velocity and effort and a usable range, a well-formed mimic); :func:`check_mimics` then
checks each mimic follows another, movable joint, without a loop. Positions are in rad
(revolute) or m (prismatic), velocities in rad/s or m/s, efforts in N m or N.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

from rctcert.robot.urdf.info import JointInfo
from rctcert.robot.urdf.values import Context, quoted

AXIS_MIN_NORM = 1e-9
"""An ``<axis xyz>`` with a Euclidean norm below this is treated as zero."""

ACCEPTED_JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed")
"""URDF joint types rctcert accepts."""


def check_joint(ctx: Context, index: int, elem: ET.Element, links: set[str]) -> JointInfo:
    """Check one ``<joint>``: name, type, parent and child, origin, axis, limit and mimic.

    Args:
        ctx: The file.
        index: Its position among the ``<joint>`` elements, from 1 (for a nameless one).
        elem: The ``<joint>``.
        links: All link names.

    Returns:
        The joint as read; a zero velocity or effort limit is read as absent, and so is a
        ``lower == upper == 0`` range.

    Raises:
        InputError: A value is missing, unparseable or out of range.

    """
    name = elem.get("name")
    if name is None or not name.strip():
        raise ctx.fail(f"<joint> number {index} in the file has no name; add name=\"...\"",
                       where=f"<joint> #{index}")
    where = f"joint '{name}'"
    jtype = elem.get("type")
    if jtype is None:
        raise ctx.fail(
            "the joint has no type; add type=\"revolute\", \"continuous\", "
            "\"prismatic\" or \"fixed\"",
            where=where,
        )
    if jtype in ("floating", "planar"):
        raise ctx.fail(
            f"the joint has type=\"{jtype}\"; rctcert certifies fixed-base arms: remove "
            "that joint (and the world link it hangs from), or fix it with "
            "type=\"fixed\"",
            where=where,
        )
    if jtype not in ACCEPTED_JOINT_TYPES:
        raise ctx.fail(
            f"unknown joint type=\"{jtype}\"; use one of "
            f"{', '.join(ACCEPTED_JOINT_TYPES)}",
            where=where,
        )
    parent = _link_ref(ctx, elem, "parent", where, links)
    child = _link_ref(ctx, elem, "child", where, links)
    for origin in ctx.children(elem, "origin", where, at_most_one=True):
        ctx.origin(origin, f"{where} <origin>")

    axis: tuple[float, float, float] | None = None
    if jtype != "fixed":
        axis = (1.0, 0.0, 0.0)
        raw_axis = "1 0 0"
        for axis_elem in ctx.children(elem, "axis", where, at_most_one=True):
            if axis_elem.get("xyz") is not None:
                raw_axis = axis_elem.get("xyz", "")
                axis = ctx.vector(axis_elem, "xyz", f"{where} <axis>")
        if math.hypot(*axis) < AXIS_MIN_NORM:
            raise ctx.fail(
                f"the axis xyz=\"{raw_axis}\" is zero; give a nonzero "
                "direction, e.g. xyz=\"0 0 1\"",
                where=f"{where} <axis>",
            )

    lower = upper = velocity = effort = None
    unlimited = False
    limits = ctx.children(elem, "limit", where, at_most_one=True)
    if not limits and jtype in ("revolute", "prismatic"):
        unit = "rad" if jtype == "revolute" else "m"
        raise ctx.fail(
            f"the {jtype} joint has no <limit>, which the URDF specification requires; "
            f"add <limit lower=\"...\" upper=\"...\" velocity=\"...\" effort=\"...\"/> "
            f"(lower/upper in {unit})",
            where=where,
        )
    if limits and jtype != "fixed":
        lwhere = f"{where} <limit>"
        limit = limits[0]
        lo = ctx.number(limit, "lower", lwhere, default=0.0)
        hi = ctx.number(limit, "upper", lwhere, default=0.0)
        vel = ctx.number(limit, "velocity", lwhere)
        eff = ctx.number(limit, "effort", lwhere)
        if vel < 0:
            raise ctx.fail(
                f"velocity=\"{limit.get('velocity')}\" is negative; give the velocity "
                "limit as a positive number (rad/s or m/s)",
                where=lwhere,
            )
        if eff < 0:
            raise ctx.fail(
                f"effort=\"{limit.get('effort')}\" is negative; give the effort limit "
                "as a positive number (N m or N)",
                where=lwhere,
            )
        velocity = vel if vel > 0 else None
        effort = eff if eff > 0 else None
        if jtype != "continuous":
            if lo > hi:  # Bullet's "unlimited"; UrdfInfo.warnings says so
                unlimited = True
            elif lo == hi and lo != 0.0:
                raise ctx.fail(
                    f"lower = upper = {limit.get('lower')} is a zero-width range; if the "
                    "joint does not move, lock it (lock_joints in the spec, or "
                    "type=\"fixed\"), else give lower < upper",
                    where=lwhere,
                )
            if lo < hi:
                lower, upper = lo, hi
    mimic: tuple[str, float, float] | None = None
    for mimic_elem in ctx.children(elem, "mimic", where, at_most_one=True):
        mwhere = f"{where} <mimic>"
        target = mimic_elem.get("joint")
        if target is None or not target.strip():
            raise ctx.fail("the <mimic> has no joint attribute; add joint=\"...\" (the "
                           "joint this one follows) or remove the <mimic>", where=mwhere)
        if jtype != "fixed":
            mimic = (target,
                     ctx.number(mimic_elem, "multiplier", mwhere, default=1.0),
                     ctx.number(mimic_elem, "offset", mwhere, default=0.0))
    return JointInfo(name=name, type=jtype, parent=parent, child=child, axis=axis,
                     lower=lower, upper=upper, velocity=velocity, effort=effort,
                     unlimited=unlimited, mimic=mimic)


def check_mimics(ctx: Context, joints: list[JointInfo]) -> None:
    """Check every ``<mimic>`` follows another, existing, movable joint, and none loops.

    Args:
        ctx: The file.
        joints: All joints, as :func:`check_joint` read them.

    Raises:
        InputError: A mimic names the joint itself, a missing or a fixed joint, or the
            mimics form a loop.

    """
    by_name = {j.name: j for j in joints}
    movable = [j.name for j in joints if j.type != "fixed"]
    for joint in joints:
        if joint.mimic is None:
            continue
        target = joint.mimic[0]
        where = f"joint '{joint.name}' <mimic>"
        if target == joint.name:
            raise ctx.fail(
                f"<mimic joint=\"{target}\"> names the joint itself; a joint cannot "
                "follow itself: name the joint it follows, or remove the <mimic>",
                where=where)
        followed = by_name.get(target)
        if followed is None:
            raise ctx.fail(
                f"<mimic joint=\"{target}\"> names a joint that does not exist; the "
                f"movable joints are {quoted(movable)}: fix the name, or remove the "
                "<mimic>", where=where)
        if followed.type == "fixed":
            raise ctx.fail(
                f"<mimic joint=\"{target}\"> names a fixed joint, which does not move; "
                "name the movable joint this one follows, or remove the <mimic>",
                where=where)
        seen = [joint.name]
        while followed is not None and followed.mimic is not None:
            if followed.name in seen:
                loop = " -> ".join(repr(n) for n in [*seen, followed.name])
                raise ctx.fail(
                    f"the mimic joints follow each other in a loop ({loop}); at least "
                    "one of them must follow a joint that is not a mimic: remove one "
                    "<mimic>", where=where)
            seen.append(followed.name)
            followed = by_name.get(followed.mimic[0])


def _link_ref(ctx: Context, elem: ET.Element, tag: str, where: str, links: set[str]) -> str:
    """The link named by the joint's one ``<parent>`` or ``<child>`` (``tag``)."""
    found = ctx.children(elem, tag, where, at_most_one=True)
    if not found:
        raise ctx.fail(f"the joint has no <{tag} link=\"...\"/>; add it", where=where)
    name = found[0].get("link")
    if name is None or not name.strip():
        raise ctx.fail(f"<{tag}> has no link attribute; add link=\"...\"",
                       where=f"{where} <{tag}>")
    if name not in links:
        raise ctx.fail(
            f"<{tag} link=\"{name}\"> names a link that does not exist; add "
            f"<link name=\"{name}\"/> or fix the name",
            where=f"{where} <{tag}>",
        )
    return name
