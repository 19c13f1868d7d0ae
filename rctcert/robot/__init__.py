"""The robot: from a name or a URDF file to a validated, loaded pinocchio model.

Loading goes in four steps, because pinocchio can crash, hang or accept nonsense on a bad
file:

* :mod:`~rctcert.robot.catalog` turns a bundled name or a path into a URDF file (the one
  rule for "is it a path?");
* :mod:`~rctcert.robot.urdf` validates the XML before pinocchio sees it and writes the
  normalised text (the certified region's joint ranges, continuous joints as revolute);
* :mod:`~rctcert.robot.sandbox` loads that text in a child process
  (:mod:`~rctcert.robot.sandbox_child`) that may crash without taking us down;
* :mod:`~rctcert.robot.load` loads it here, removes the locked joints and checks the
  result again (:class:`Robot`).

Beside them, :mod:`~rctcert.robot.queries` answers questions about a validated file's
joints (limits, periodic joints, a joint that moves no mass, the joints off a chain) and
:mod:`~rctcert.robot.notes` words the warnings and assumptions a certificate carries.

The names below are imported on first use: ``rctcert.robot.catalog`` (used by the spec and
the cache) must not pull in pinocchio.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from rctcert.lazy import exports

_LOAD_NAMES = ("Robot", "RobotSource", "load_robot", "open_robot")
_QUERY_NAMES = ("inertia_gap", "joint_limits", "periodic_joints", "tip_locks")

if TYPE_CHECKING:  # pragma: no cover
    from rctcert.robot.load import Robot, RobotSource, load_robot, open_robot
    from rctcert.robot.queries import inertia_gap, joint_limits, periodic_joints, tip_locks


__getattr__ = exports(__name__, {**dict.fromkeys(_LOAD_NAMES, "rctcert.robot.load"),
                                 **dict.fromkeys(_QUERY_NAMES, "rctcert.robot.queries")})


__all__ = ["Robot", "RobotSource", "inertia_gap", "joint_limits", "load_robot", "open_robot",
           "periodic_joints", "tip_locks"]
