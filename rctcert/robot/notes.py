"""What a certificate must say about how its robot is modelled: warnings and assumptions.

:func:`robot_notes` collects, for a validated URDF and its unlocked joints, the sentences
that go into ``certificate.warnings`` (mimic joints driven independently, placeholder
inertias, a robot that looks mobile or legged, and the file's own warnings) and into
``basis.assumptions`` (the fixed base, the mimic joints as independent joints).
"""

from __future__ import annotations

from collections.abc import Sequence

from rctcert.robot.urdf.info import JointInfo, UrdfInfo
from rctcert.robot.urdf.values import quoted

_WHEEL_WORDS = ("wheel", "caster", "castor")
_LIMBS_FOR_LEGGED = 3
"""Branches of two or more joints leaving the fixed part that make a tree look legged."""


def robot_notes(info: UrdfInfo, kept: Sequence[JointInfo]
                ) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """Warnings and assumptions a certificate of this robot must carry.

    Args:
        info: The validated URDF (its own warnings come first).
        kept: The unlocked movable joints.

    Returns:
        ``(warnings, assumptions)``, each a tuple of sentences. The assumptions always
        include the fixed base; the warnings add placeholder inertias (every moving link
        with the same mass and inertia), a robot that looks mobile (wheels) or legged, and
        what :attr:`rctcert.robot.urdf.info.UrdfInfo.warnings` holds.

    """
    warnings = list(info.warnings)
    kept_names = {j.name for j in kept}
    root = info.root_link
    assumptions = [
        f"The base is fixed to the world: the URDF's root link '{root}' is held in place, so "
        "a mobile, legged or floating robot is certified as if its base could not move."
    ]
    mimics = [j for j in kept if j.mimic is not None]
    if mimics:
        shown = ", ".join(f"'{j.name}' follows '{j.mimic[0]}'" for j in mimics
                          if j.mimic is not None)
        warnings.append(
            f"The URDF has mimic joints ({shown}); rctcert models every mimic joint as an "
            "independent joint with its own range and velocity, so the certificate is for a "
            "robot whose every joint is driven, not for the coupled mechanism: lock a mimic "
            "joint (lock_joints) if it should not count as driven.")
        assumptions.append(
            "Mimic joints are modelled as independent, driven joints: "
            + ", ".join(f"'{j.name}' (q = {j.mimic[1]:g} q_{j.mimic[0]} + {j.mimic[2]:g} in the "
                        "URDF)" for j in mimics if j.mimic is not None)
            + " has its own range and velocity, and the coupling is not used.")

    static = set(info.static_links())
    moving = [i for i in info.inertials if i.link not in static and i.mass > 0]
    if len(moving) >= 2 and len({(i.mass, i.inertia) for i in moving}) == 1:
        first = moving[0]
        shown = " ".join(f"{k}={v:g}" for k, v in zip(
            ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"), first.inertia, strict=True))
        warnings.append(
            f"All {len(moving)} moving links have the same mass ({first.mass:g} kg) and "
            f"inertia ({shown} kg m^2): such values are placeholders, not a robot's (real "
            "links differ), and the certificate is only as good as them: use the vendor's "
            "inertial data.")

    children: dict[str, list[JointInfo]] = {}
    for joint in info.joints:
        children.setdefault(joint.parent, []).append(joint)
    movable_below: dict[str, int] = {}

    def count_below(link: str) -> int:
        # iterative post-order count of movable joints below a link
        order: list[str] = []
        stack = [link]
        while stack:
            node = stack.pop()
            order.append(node)
            stack.extend(j.child for j in children.get(node, ()))
        for node in reversed(order):
            movable_below[node] = sum(
                movable_below[j.child] + (j.type != "fixed") for j in children.get(node, ()))
        return movable_below[link]

    count_below(root)
    wheels = [
        j.name for j in info.joints
        if j.type == "continuous" and j.name in kept_names and (
            any(w in j.child.lower() for w in _WHEEL_WORDS)
            or (j.child in info.round_links and movable_below[j.child] == 0))
    ]
    if wheels:
        warnings.append(
            f"{'Joint' if len(wheels) == 1 else 'Joints'} {quoted(wheels)} look like wheels "
            "(continuous joints of links named or shaped as wheels): the robot is probably "
            f"mobile, but it is certified as fixed-base, with '{root}' welded to the world. "
            "Lock the wheels (lock_joints, or `rctcert init FILE --lock JOINT`) to certify "
            "the rest on a standing base.")
    limbs = [j.name for link in static for j in children.get(link, ())
             if j.type != "fixed" and j.name in kept_names
             and 1 + movable_below[j.child] >= 2]
    if len(limbs) >= _LIMBS_FOR_LEGGED:
        warnings.append(
            f"The robot looks legged or free-floating: {len(limbs)} branches of several "
            f"joints start at its base ({quoted(limbs)}), but it is certified as "
            f"fixed-base, with '{root}' welded to the world. Certify one limb at a time: "
            "lock the other joints (lock_joints, or `rctcert init FILE --tip LINK` for the "
            "chain to LINK).")
    return tuple(warnings), tuple(assumptions)
