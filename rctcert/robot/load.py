"""Load a robot: from a name or path to a pinocchio model of the certified region, checked.

:func:`open_robot` finds and validates the URDF (:func:`rctcert.robot.urdf.read.read_urdf`)
and the joints to lock, without pinocchio; :func:`load_robot` writes the region's joint
ranges into a normalised URDF (continuous joints become revolute, so that every joint has
one coordinate, and locked joints fixed), has :func:`rctcert.robot.sandbox.probe_load` load
it in a child process that may crash without taking us down, only then loads it here, and
checks the result again (:class:`Robot`).
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from rctcert.errors import InputError
from rctcert.robot import catalog
from rctcert.robot.notes import robot_notes
from rctcert.robot.queries import inertia_gap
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
            certificate (see :func:`~rctcert.robot.notes.robot_notes`); written to
            ``certificate.warnings``.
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
        warnings: See :func:`~rctcert.robot.notes.robot_notes`.
        assumptions: See :func:`~rctcert.robot.notes.robot_notes`.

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
    armature: np.ndarray | None = None,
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
        armature: Each unlocked joint's reflected rotor inertia (kg·m², kg for a prismatic
            joint), written into pinocchio's ``model.armature``, which its CRBA, RNEA and
            ABA add to M's diagonal; default none.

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
    if armature is not None:
        model.armature = np.asarray(armature, dtype=float).reshape(model.nv)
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
