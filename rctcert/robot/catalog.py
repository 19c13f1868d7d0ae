"""The robots rctcert knows by name.

Most come from the ``example-robot-data`` package (a dependency), which on PyPI ships
only data files under ``<site-packages>/cmeel.prefix/share/example-robot-data/robots``;
``planar_2link`` ships with rctcert itself. Every entry passes
:func:`rctcert.robot.urdf.read.read_urdf` and :func:`rctcert.robot.sandbox.probe_load` (the
tests check the first; continuous joints need a range from the spec before the second).
"""

from __future__ import annotations

import functools
import importlib.metadata
import importlib.resources
import os
import sys
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType

from rctcert.errors import InputError

_ERD_SUBDIR = Path("cmeel.prefix", "share", "example-robot-data", "robots")
_ERD = "example-robot-data"
_RCTCERT = "rctcert"


@dataclass(frozen=True)
class BundledRobot:
    """A robot known by name.

    Attributes:
        name: The name to give instead of a URDF path, e.g. ``"ur5"``.
        description: One line for listings.
        lock_joints: Joints locked by default (grippers and fingers), by URDF name.
        payload_frame: The default frame the payload is attached to (a link name of the
            URDF), or ``None`` when there is no natural tool frame.

    """

    name: str
    description: str
    lock_joints: tuple[str, ...]
    payload_frame: str | None
    _origin: str = field(default=_ERD, repr=False)
    _relpath: str = field(default="", repr=False)

    def urdf_path(self) -> Path:
        """Return the path of the robot's URDF file.

        Raises:
            InputError: ``example-robot-data`` is needed and not installed.

        """
        if self._origin == _RCTCERT:
            return Path(str(importlib.resources.files("rctcert").joinpath(self._relpath)))
        return _erd_robots_dir() / self._relpath


def _robots() -> dict[str, BundledRobot]:
    def erd(name: str, description: str, relpath: str, *, lock: tuple[str, ...] = (),
            payload: str | None) -> BundledRobot:
        return BundledRobot(name, description, lock, payload, _ERD, relpath)

    entries = [
        erd("ur3", "Universal Robots UR3, 6-DoF arm (example-robot-data)",
            "ur_description/urdf/ur3_robot.urdf", payload="tool0"),
        erd("ur5", "Universal Robots UR5, 6-DoF arm (example-robot-data)",
            "ur_description/urdf/ur5_robot.urdf", payload="tool0"),
        erd("ur10", "Universal Robots UR10, 6-DoF arm (example-robot-data)",
            "ur_description/urdf/ur10_robot.urdf", payload="tool0"),
        erd("panda", "Franka Emika Panda, 7-DoF arm; fingers locked (example-robot-data)",
            "panda_description/urdf/panda.urdf",
            lock=("panda_finger_joint1", "panda_finger_joint2"), payload="panda_hand_tcp"),
        erd("double_pendulum",
            "2-DoF double pendulum; its URDF limits are zero placeholders, so the spec "
            "must give the region (example-robot-data)",
            "double_pendulum_description/urdf/double_pendulum.urdf", payload="link2"),
        erd("z1", "Unitree Z1, 6-DoF arm; gripper locked (example-robot-data)",
            "z1_description/urdf/z1.urdf", lock=("jointGripper",), payload="gripperStator"),
        erd("xarm7", "UFACTORY xArm 7, 7-DoF arm (example-robot-data)",
            "xarm_description/urdf/xarm7.urdf", payload="link_eef"),
        erd("kinova",
            "Kinova Jaco 2 (j2s6s200), 6-DoF arm; joints 1, 4 and 6 are continuous, so the "
            "spec must give their range (example-robot-data)",
            "kinova_description/robots/kinova.urdf", payload="j2s6s200_end_effector"),
        erd("so100", "TheRobotStudio SO-100, 5-DoF arm; gripper locked (example-robot-data)",
            "so_arm_description/urdf/so100.urdf", lock=("gripper",), payload="jaw"),
        BundledRobot("planar_2link",
                     "vertical planar 2-link arm with closed-form dynamics (ships with "
                     "rctcert)",
                     (), "tool0", _RCTCERT, "robots/planar_2link.urdf"),
    ]
    return {robot.name: robot for robot in entries}


BUNDLED: Mapping[str, BundledRobot] = MappingProxyType(_robots())
"""Every bundled robot, by name."""


def bundled(name: str) -> BundledRobot:
    """Return the bundled robot called ``name``.

    Args:
        name: A key of :data:`BUNDLED`.

    Raises:
        InputError: No bundled robot has that name.

    """
    try:
        return BUNDLED[name]
    except KeyError:
        raise InputError(
            f"'{name}' is not a bundled robot; the bundled robots are "
            f"{', '.join(BUNDLED)}. A path ending in .urdf is also accepted",
            where="robot",
        ) from None


URDF_SUFFIXES = (".urdf", ".xml")
"""File endings that make a robot a path (any case), beside a path separator."""


def is_path(robot: str) -> bool:
    """True when ``robot`` names a URDF file, False when it is a bundled robot's name.

    The one rule, used by the spec, the cache and the command line: a name ending in
    ``.urdf`` or ``.xml`` (any case), or containing a path separator, is a path.
    """
    seps = {"/", "\\", os.sep} | ({os.altsep} if os.altsep else set())
    return robot.lower().endswith(URDF_SUFFIXES) or any(s in robot for s in seps)


def locate(robot: str, base_dir: str | os.PathLike[str] = ".") -> Path:
    """The URDF file of ``robot``: a path (resolved against ``base_dir``) or a bundled name.

    Raises:
        InputError: ``robot`` is neither a path nor a bundled robot's name.

    """
    if is_path(robot):
        return (Path(base_dir) / Path(robot).expanduser()).resolve()
    return bundled(robot).urdf_path()


@functools.cache
def _erd_robots_dir() -> Path:
    """Find example-robot-data's ``robots`` folder."""
    try:
        dist = importlib.metadata.distribution(_ERD)
    except importlib.metadata.PackageNotFoundError:
        pass
    else:
        candidate = Path(str(dist.locate_file(_ERD_SUBDIR)))
        if candidate.is_dir():
            return candidate
    for entry in sys.path:
        candidate = Path(entry or ".") / _ERD_SUBDIR
        if candidate.is_dir():
            return candidate
    raise InputError(
        "the robot files of example-robot-data were not found (looked for "
        f"{_ERD_SUBDIR} in the installed distribution and on sys.path); install them "
        "with `pip install example-robot-data`, or give the path of a .urdf file",
        where="robot",
    )
