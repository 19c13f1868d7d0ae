"""Shared helpers of the tests of :mod:`rctcert.prove`: bundled robots, loaded once."""

from __future__ import annotations

import functools
import math
from pathlib import Path

import numpy as np

from rctcert.prove.model import MassModel, mass_model
from rctcert.robot import Robot, joint_limits, load_robot, open_robot


@functools.cache
def loaded(name: str) -> tuple[Robot, MassModel, np.ndarray, np.ndarray]:
    """A bundled robot as the engine loads it, its CRBA model, and its URDF q-box.

    Joints without limits (continuous) get (−π, π).
    """
    src = open_robot(name, base_dir=Path("."), lock_joints=(), source="<test>")
    lim = joint_limits(src.movable)
    lo, hi = lim["lower"], lim["upper"]
    missing = ~(np.isfinite(lo) & np.isfinite(hi) & (lo < hi))
    q_min, q_max = np.where(missing, -math.pi, lo), np.where(missing, math.pi, hi)
    robot = load_robot(src, q_min, q_max, payload_frame=None, source="<test>")
    return robot, mass_model(robot.model), q_min, q_max
