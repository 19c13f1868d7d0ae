"""``rctcert init``: the commented starter spec for a robot, written from the schema.

Every table and key of :mod:`rctcert.spec.schema` is written in the schema's order, with
its doc line as the comment: its default where it has one, commented out with its starter
value where it has none. The robot fills in what it knows: its name, the locked joints, the
payload frame, and per-joint lists for the region (the URDF limits) and for ``qddot_max``
(twice each velocity limit).
"""

from __future__ import annotations

import math
from collections.abc import Collection, Sequence

from rctcert.spec.messages import show
from rctcert.spec.schema import SCHEMA, TABLE_DOCS, TOP_KEYS, Key

Joint = tuple[str, float | None, float | None, float | None]
"""``(name, lower, upper, velocity)`` from the URDF: rad or m, rad/s or m/s, or ``None``."""

_PER_JOINT: dict[str, tuple[int, float, str]] = {
    "region.q_min": (1, 1.0, "the URDF has no lower limit (continuous joint?); give the "
                     "lowest position to certify"),
    "region.q_max": (2, 1.0, "the URDF has no upper limit (continuous joint?); give the "
                     "highest position to certify"),
    "region.qdot_max": (3, 1.0, "the URDF has no velocity limit; give the highest speed to "
                        "certify"),
    "trajectory.qddot_max": (3, 2.0, "no velocity limit to derive a starter from; give your "
                             "acceleration bound"),
}
"""Key paths filled per joint: the joint field they come from, its factor, and the note
written beside a ``nan`` when the URDF lacks the value."""

_NOTES: dict[str, str] = {
    "trajectory.qddot_max": "# edit: your trajectories' acceleration bound (the starter is "
                            "2 x velocity limit)",
}
"""A comment line written above a key."""


def init_spec_text(
    robot: str,
    joints: Sequence[Joint],
    *,
    lock_joints: Sequence[str] = (),
    payload_frame: str | None = None,
    periodic: Collection[str] = (),
) -> str:
    """Write a commented starter spec (the output of ``rctcert init ROBOT``).

    Every key of the schema appears with its doc line (unit and meaning); keys whose
    default is absent (``kv``, ``alpha``, ``trajectory.qdot_max`` and, unless given,
    ``payload_frame``) are written commented out. The region is filled with the URDF
    limits and ``qddot_max`` with a starter value of twice each velocity limit. A value the
    URDF lacks is written as ``nan`` with a comment saying it must be edited;
    :func:`~rctcert.spec.load_spec` rejects ``nan``, so such a file does not load until
    edited.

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
        The TOML text. With complete URDF limits it loads with
        :func:`~rctcert.spec.load_spec`.

    """
    joints = [_with_periodic(j, periodic) for j in joints]
    out = _preamble(robot, joints, lock_joints, periodic)
    active = [j for j in joints if j[0] not in set(lock_joints)]
    filled = {
        "robot": [f"robot = {show(robot, None)}"],
        "lock_joints": [f"lock_joints = {show(tuple(lock_joints), None)}"],
        "description": [f"description = {show(f'Starter spec for {robot}', None)}"],
        **({} if payload_frame is None
           else {"uncertainty.payload_frame": [f"payload_frame = {show(payload_frame, None)}"]}),
        **{path: _per_joint(path, active, periodic) for path in _PER_JOINT},
    }
    for table, keys in (("", TOP_KEYS), *SCHEMA.items()):
        if table:
            out += ["", f"[{table}]  # {TABLE_DOCS[table]}"]
        for key, meta in keys.items():
            path = f"{table}.{key}" if table else key
            out += [_NOTES[path]] if path in _NOTES else []
            lines = filled.get(path) or [_unfilled(key, meta)]
            out += [f"{lines[0]}  # {_doc(meta)}", *lines[1:]]
    return "\n".join(out) + "\n"


def _preamble(robot: str, joints: Sequence[Joint], lock_joints: Sequence[str],
              periodic: Collection[str]) -> list[str]:
    """The header comment: how to read the file, and the joints in list order."""
    out = [
        f"# rctcert spec for {show(robot, None)}, written by `rctcert init`.",
        "# Every key is listed with its unit and meaning; delete a key to get its default.",
        "# A key written commented out has no default: remove its \"#\" to set it.",
        "# Per-joint keys take one number per joint, in the joint order below, or a single",
        "# number for all joints. Lines marked \"edit\" need your attention.",
    ]
    if init_spec_gaps(joints, lock_joints=lock_joints):
        out += ["#",
                "# EDIT REQUIRED: the URDF lacks some limits. Those entries are written as nan,",
                "# a placeholder that rctcert refuses: replace every nan before using this file."]
    out += ["#", "# Joints (the order of every per-joint list):"]
    width = max([len(j[0]) for j in joints] + [4])
    idx = 0
    for name, lower, upper, vel in joints:
        if name in lock_joints:
            out.append(f"#     - {name:<{width}}  locked (held at its neutral value; not in the "
                       "lists)")
            continue
        idx += 1
        origin = "(URDF; no position limit there: [-pi, pi])" if name in periodic else "(URDF)"
        out.append(f"#   {idx:>2}. {name:<{width}}  lower {_short(lower)}, upper {_short(upper)}, "
                   f"velocity {_short(vel)} {origin}")
    out.append("")
    return out


def _per_joint(path: str, active: Sequence[Joint], periodic: Collection[str]) -> list[str]:
    """A per-joint list, one line per joint, from the URDF field named in ``_PER_JOINT``."""
    field, scale, missing_note = _PER_JOINT[path]
    out = [f"{path.rpartition('.')[2]} = ["]
    for joint in active:
        name, raw = joint[0], joint[field]
        value = None if raw is None else float(raw)
        if value is None or not math.isfinite(value):
            out.append(f"  nan,  # {name} -- EDIT: {missing_note}")
        elif name in periodic and field in (1, 2):
            out.append(f"  {_toml_num(scale * value)},  # {name}: no URDF limit; [-pi, pi] "
                       "covers every angle (M, C, g are 2 pi-periodic)")
        else:
            out.append(f"  {_toml_num(scale * value)},  # {name}")
    out.append("]")
    return out


def _unfilled(key: str, meta: Key) -> str:
    """A key the robot does not fill: its default, or its starter commented out."""
    if meta.default is None:
        return f"# {key} = {meta.starter}"
    return f"{key} = {show(meta.default, None)}"


def _doc(meta: Key) -> str:
    return meta.doc + (" (required)" if meta.required else "")


def _toml_num(x: float | None) -> str:
    if x is None or not math.isfinite(x):
        return "nan"
    return repr(float(x))


def _with_periodic(joint: Joint, periodic: Collection[str]) -> Joint:
    name, lower, upper, vel = joint
    if name in periodic and (lower is None or upper is None):
        return (name, -math.pi, math.pi, vel)
    return joint


def init_spec_gaps(
    joints: Sequence[Joint],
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
