"""``rctcert init``: a commented starter spec for a robot."""

from __future__ import annotations

import json
import math
from collections.abc import Collection, Sequence

from rctcert.spec.model import (
    DEFAULT_METHOD,
    DEFAULT_MU,
    DEFAULT_SAMPLES,
    DEFAULT_SEED,
    DEFAULT_ULTIMATE_BOUND,
)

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
