"""Rewrite a validated URDF for pinocchio: the certified joint ranges written in.

:func:`normalized_urdf` turns continuous joints into revolute ones with the range of the
spec (so that the model has ``nq == nv``), overwrites the ranges of the other joints the
spec names, writes locked joints as fixed and drops ``<mimic>`` elements, so that the
pinocchio model is exactly the certified one. Ranges are in rad (revolute) or m (prismatic).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Collection, Mapping

from rctcert.errors import InputError
from rctcert.robot.urdf.info import JointInfo, UrdfInfo


def normalized_urdf(info: UrdfInfo, ranges: Mapping[str, tuple[float, float]],
                    fixed: Collection[str] = ()) -> str:
    """URDF text for pinocchio with the certified joint ranges written in.

    Joints named in ``fixed`` (the locked joints) become ``type="fixed"`` at their zero
    position, which is pinocchio's neutral configuration for revolute and prismatic joints:
    the same model as ``pin.buildReducedModel`` at neutral, without its frame look-ups,
    which fail when a link and a joint share a name (so100's "gripper").

    ``<mimic>`` elements are dropped: every mimic joint is an independent joint of the model,
    as the certificate states (see :func:`rctcert.robot.notes.robot_notes`).

    Every continuous joint becomes a revolute joint whose ``<limit>`` holds the range
    from ``ranges`` (and the velocity and effort limits from the file, 0 when absent), so
    that pinocchio models it with one coordinate (``nq == nv``) instead of (cos, sin).
    The ``lower``/``upper`` of every other joint named in ``ranges`` are overwritten.

    Args:
        info: A file validated by :func:`rctcert.robot.urdf.read.read_urdf`.
        ranges: Joint name to ``(lower, upper)`` in rad or m. Must cover every continuous
            joint that is not in ``fixed``; may name only movable joints.
        fixed: Movable joints to lock (write as fixed).

    Returns:
        The rewritten URDF text (comments dropped).

    Raises:
        InputError: A continuous joint has no range, a range names an unknown or fixed
            joint, or a range is not finite with ``lower < upper``.

    """
    by_name = {j.name: j for j in info.joints}
    for name, rng in ranges.items():
        where = f"[region].q_min / q_max for joint '{name}'"
        joint = by_name.get(name)
        if joint is None:
            raise InputError(
                f"{info.path} has no joint '{name}'; the movable joints are "
                f"{_names(info.movable())}: fix the joint name",
                source=info.path,
                where=where,
            )
        if joint.type == "fixed":
            raise InputError(
                f"joint '{name}' is fixed and has no range; remove it from the region",
                source=info.path,
                where=where,
            )
        try:
            lo, hi = (float(v) for v in rng)
        except (TypeError, ValueError):
            raise InputError(
                f"range {rng!r} is not a pair of numbers; give [lower, upper] in rad or m",
                source=info.path,
                where=where,
            ) from None
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise InputError(
                f"range ({lo!r}, {hi!r}) must be finite with lower < upper; give "
                "q_min < q_max in rad or m",
                source=info.path,
                where=where,
            )
    for joint in info.joints:
        if joint.type == "continuous" and joint.name not in ranges and joint.name not in fixed:
            raise InputError(
                f"joint '{joint.name}' is continuous and has no position range in the "
                "URDF; give its range in the spec with [region].q_min / q_max",
                source=info.path,
                where="[region].q_min / q_max",
            )

    root = ET.fromstring(info.text.lstrip("\ufeff \t\r\n").encode("utf-8"))
    for elem in root.findall("joint"):
        name = elem.get("name", "")
        for child in elem.findall("mimic"):  # mimic joints are modelled as independent
            elem.remove(child)
        if name in fixed:
            elem.set("type", "fixed")
            continue
        if name not in ranges:
            continue
        lo, hi = (float(v) for v in ranges[name])
        joint = by_name[name]
        if joint.type == "continuous":
            elem.set("type", "revolute")
        limit = elem.find("limit")
        if limit is None:
            limit = ET.SubElement(elem, "limit")
        limit.set("lower", repr(lo))
        limit.set("upper", repr(hi))
        limit.set("velocity", repr(joint.velocity if joint.velocity is not None else 0.0))
        limit.set("effort", repr(joint.effort if joint.effort is not None else 0.0))
    return '<?xml version="1.0"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def _names(joints: tuple[JointInfo, ...]) -> str:
    return ", ".join(repr(j.name) for j in joints) or "(none)"
