"""The robot: a validated URDF, loaded by pinocchio as a fixed-base model.

Loading goes in four steps, because pinocchio can crash, hang or accept nonsense on a bad
file: :func:`rctcert.robot.urdf.read.read_urdf` validates the XML first; the joint ranges of the
certified region are written into a normalised URDF (continuous joints become revolute, so
that every joint has one coordinate); :func:`rctcert.robot.sandbox.probe_load` loads it in a
child process that may crash without taking us down; only then is it loaded here, the
locked joints removed (a reduced model), and the result checked again.
"""

from __future__ import annotations

import difflib
import os
import sys
from collections.abc import Callable, Collection, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from rctcert.errors import InputError
from rctcert.robot import catalog
from rctcert.robot.sandbox import probe_load
from rctcert.robot.urdf.info import JointInfo, UrdfInfo
from rctcert.robot.urdf.normalize import normalized_urdf
from rctcert.robot.urdf.read import read_urdf


@dataclass(frozen=True, eq=False)
class Robot:
    """A loaded robot and what the certificate needs to know about it.

    Attributes:
        name: Bundled name, or the URDF file's stem.
        urdf: The validated URDF (path, text, sha256, joints).
        model: pinocchio model of the unlocked joints (locked ones merged into their parents),
            with the certified region's joint ranges.
        joint_names: The unlocked joints, in the model's order (depth-first from the root).
        locked: Joints held at their neutral value.
        payload_frame: Frame the payload is attached to.
        payload_joint: pinocchio index of the joint that frame moves with.
        payload_placement: Placement of the payload frame in that joint's frame.
        warnings: Sentences about the file that deserve attention but do not stop the
            certificate (see :func:`robot_notes`); written to ``certificate.warnings``.
        assumptions: Sentences the certificate rests on because of how the robot is
            modelled (the fixed base, mimic joints as independent joints, the default range
            of continuous joints); written to ``basis.assumptions``.

    """

    name: str
    urdf: UrdfInfo
    model: pin.Model
    joint_names: tuple[str, ...]
    locked: tuple[str, ...]
    payload_frame: str
    payload_joint: int
    payload_placement: pin.SE3
    warnings: tuple[str, ...] = ()
    assumptions: tuple[str, ...] = ()

    @property
    def dof(self) -> int:
        """Number of unlocked joints."""
        return int(self.model.nv)

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """M(q) from pinocchio, kg·m² (reference for tests; the engine uses the mirror)."""
        data = self.model.createData()
        m = pin.crba(self.model, data, np.asarray(q, dtype=float))
        return np.triu(m) + np.triu(m, 1).T


@dataclass(frozen=True)
class RobotSource:
    """Where a robot comes from, before it is loaded.

    Attributes:
        name: Bundled name or file stem.
        urdf: The validated URDF.
        movable: Non-fixed joints of the URDF in model order, locked ones removed.
        locked: Joint names to lock.
        default_payload_frame: The catalogue's payload frame for a bundled robot.
        warnings: See :func:`robot_notes`.
        assumptions: See :func:`robot_notes`.

    """

    name: str
    urdf: UrdfInfo
    movable: tuple[JointInfo, ...]
    locked: tuple[str, ...]
    default_payload_frame: str | None
    warnings: tuple[str, ...] = ()
    assumptions: tuple[str, ...] = ()


def open_robot(robot: str, *, base_dir: Path, lock_joints: Sequence[str], source: str,
               default_lock: bool = True, strict_inertia: bool = False) -> RobotSource:
    """Find and validate a robot's URDF; nothing is loaded into pinocchio yet.

    Args:
        robot: A bundled name (see ``rctcert robots``) or a URDF path.
        base_dir: Directory a relative URDF path is resolved against.
        lock_joints: Joints to hold at their neutral value. Empty means the catalogue's
            default for a bundled robot when ``default_lock`` is true.
        source: The spec file (for messages).
        default_lock: Apply the catalogue's default lock list when ``lock_joints`` is empty.
        strict_inertia: Refuse inertias that break the triangle inequality (see
            :func:`rctcert.robot.urdf.read.read_urdf`).

    """
    default_frame: str | None = None
    if catalog.is_path(robot):
        path = catalog.locate(robot, base_dir)
        name = Path(robot).stem
    else:
        try:
            entry = catalog.bundled(robot)
        except InputError as err:
            raise InputError(str(err.args[0]), source=source, where="robot") from None
        path, name, default_frame = entry.urdf_path(), entry.name, entry.payload_frame
        if not lock_joints and default_lock:
            lock_joints = entry.lock_joints
    info = read_urdf(path, strict_inertia=strict_inertia)
    movable = info.movable()
    names = [j.name for j in movable]
    for joint in lock_joints:
        if joint not in names:
            raise InputError(
                f"lock_joints names {joint!r}, which is not a movable joint of {info.path}. "
                f"The movable joints are: {', '.join(names)}.",
                source=source, where="lock_joints",
            )
    kept = tuple(j for j in movable if j.name not in set(lock_joints))
    if not kept:
        raise InputError(
            f"lock_joints locks every movable joint of {info.path}: nothing is left to control. "
            "Unlock at least one joint.", source=source, where="lock_joints",
        )
    warnings, assumptions = robot_notes(info, kept)
    return RobotSource(name, info, kept, tuple(lock_joints), default_frame, warnings,
                       assumptions)


def load_robot(
    src: RobotSource,
    q_min: np.ndarray,
    q_max: np.ndarray,
    *,
    payload_frame: str | None,
    source: str,
    sample_q: Callable[[int], np.ndarray] | None = None,
) -> Robot:
    """Load the validated URDF into pinocchio, with the region's joint ranges written in.

    Args:
        src: From :func:`open_robot`.
        q_min: Lower end of the certified region, one entry per unlocked joint (rad or m).
        q_max: Upper end of the certified region.
        payload_frame: Frame name for the payload, or None for the default (the catalogue's,
            else the last link of the model).
        source: The spec file (for messages).
        sample_q: Draws configurations in the region for the post-load check; default a
            fixed-seed uniform draw.

    """
    ranges: dict[str, tuple[float, float]] = {
        j.name: (float(lo), float(hi)) for j, lo, hi in zip(src.movable, q_min, q_max, strict=True)
    }
    gap = inertia_gap(src.urdf, src.movable)
    if gap is not None:
        raise InputError(gap, source=src.urdf.path, where="<inertial>")
    text = normalized_urdf(src.urdf, ranges, fixed=src.locked)
    probe = probe_load(text, source=src.urdf.path)
    expected = [j.name for j in src.movable]
    if list(probe.joint_names) != expected:  # pragma: no cover - guards our own tree walk
        raise InputError(
            f"pinocchio orders the joints as {list(probe.joint_names)} but rctcert read "
            f"{expected}; please report this URDF.", source=src.urdf.path,
        )
    model = _build_quietly(text)  # locked joints are fixed in the text already
    frame = _payload_frame(model, payload_frame or src.default_payload_frame, source)
    robot = Robot(
        name=src.name,
        urdf=src.urdf,
        model=model,
        joint_names=tuple(model.names[1:]),
        locked=src.locked,
        payload_frame=model.frames[frame].name,
        payload_joint=int(model.frames[frame].parentJoint),
        payload_placement=model.frames[frame].placement,
        warnings=src.warnings,
        assumptions=src.assumptions,
    )
    _check_loaded(robot, q_min, q_max, sample_q)
    return robot


def _payload_frame(model: pin.Model, name: str | None, source: str) -> int:
    bodies = [i for i, f in enumerate(model.frames) if f.type == pin.FrameType.BODY]
    if name is None:
        return bodies[-1]
    # A link and a joint may share a name (z1's "gripperStator"): prefer the link's frame.
    for kind in (pin.FrameType.BODY, None):
        matches = [i for i, f in enumerate(model.frames)
                   if f.name == name and (kind is None or f.type == kind)]
        if matches:
            return matches[0]
    links = ", ".join(model.frames[i].name for i in bodies)
    raise InputError(
        f"payload_frame {name!r} is not a frame of the model. Its links are: {links}.",
        source=source, where="[uncertainty].payload_frame",
    )


def _check_loaded(robot: Robot, q_min: np.ndarray, q_max: np.ndarray,
                  sample_q: Callable[[int], np.ndarray] | None) -> None:
    """After loading: M finite and positive definite at configurations of the region."""
    if sample_q is None:
        rng = np.random.default_rng(0)
        qs = rng.uniform(q_min, q_max, size=(16, len(q_min)))
    else:
        qs = sample_q(16)
    for q in qs:
        m = robot.mass_matrix(q)
        ok = bool(np.all(np.isfinite(m)))
        if ok:
            try:
                np.linalg.cholesky(m)
            except np.linalg.LinAlgError:
                ok = False
        if not ok:
            raise InputError(
                f"the inertia matrix of {robot.name} is not positive definite at "
                f"q = {np.round(q, 4).tolist()} (joints {', '.join(robot.joint_names)}). "
                "A joint whose subtree carries no mass or inertia makes M singular: give the "
                "links after it an <inertial> with positive mass and inertia, or lock it.",
                source=robot.urdf.path,
            )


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


def _build_quietly(text: str) -> pin.Model:
    """``pin.buildModelFromXML`` with urdfdom's own stderr lines discarded.

    urdfdom prints on the C-level stderr what it skips (a visual without a mesh file name,
    say); the child process of :func:`rctcert.robot.sandbox.probe_load` has already loaded the
    same text and reported every failure, so here those lines are only noise in rctcert's
    output.
    """
    sys.stderr.flush()
    try:
        saved = os.dup(2)
    except OSError:  # pragma: no cover - no usable fd 2
        return pin.buildModelFromXML(text)
    try:
        with open(os.devnull, "wb") as null:
            os.dup2(null.fileno(), 2)
            return pin.buildModelFromXML(text)
    finally:
        os.dup2(saved, 2)
        os.close(saved)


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
            f"{'Joint' if len(wheels) == 1 else 'Joints'} {_quoted(wheels)} look like wheels "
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
            f"joints start at its base ({_quoted(limbs)}), but it is certified as "
            f"fixed-base, with '{root}' welded to the world. Certify one limb at a time: "
            "lock the other joints (lock_joints, or `rctcert init FILE --tip LINK` for the "
            "chain to LINK).")
    return tuple(warnings), tuple(assumptions)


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
        shown = _quoted(lacking[:12]) + (" ..." if len(lacking) > 12 else "")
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
                f"no mass (the links it moves, {_quoted(below)}, have no <inertial> with a "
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
        hint = f" Did you mean {_quoted(close)}?" if close else ""
        raise InputError(
            f"--tip {tip!r} is not a link of the URDF.{hint} Its links are "
            f"{_quoted(info.links[:40])}{' ...' if len(info.links) > 40 else ''}.",
            source=info.path, where="--tip")
    parent = {j.child: j for j in info.joints}
    chain: set[str] = set()
    link = tip
    while link in parent:
        chain.add(parent[link].name)
        link = parent[link].parent
    return tuple(j.name for j in info.movable() if j.name not in chain)


def _quoted(names: Collection[str]) -> str:
    return ", ".join(f"'{n}'" for n in names) or "(none)"
