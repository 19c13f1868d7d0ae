"""Shared helpers of the tests of :mod:`rctcert.prove`: robots loaded once, references."""

from __future__ import annotations

import functools
import math
from pathlib import Path

import closed_form as cf
import numpy as np
import pinocchio as pin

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


def planar_exact(q2_lo: float, q2_hi: float) -> tuple[float, float]:
    """inf λ_min and sup λ_max of M over q2 ∈ [q2_lo, q2_hi], from the closed form.

    M is affine in x = cos q2, so λ_min (concave) and λ_max (convex) take their extremes
    at the ends of the range of x, reached at q2_lo, q2_hi or a multiple of π inside.
    """
    cands = [q2_lo, q2_hi] + [k * math.pi for k in range(-4, 5) if q2_lo <= k * math.pi <= q2_hi]
    ev = np.linalg.eigvalsh(cf.robot(np.array([[0.0, q] for q in cands])).M)
    return float(ev[:, 0].min()), float(ev[:, -1].max())


def pinocchio_m(robot, qs: np.ndarray) -> np.ndarray:
    """pinocchio's M (CRBA, its upper triangle mirrored) at each configuration (N, n, n)."""
    data = robot.model.createData()
    ms = np.empty((len(qs), robot.dof, robot.dof))
    for i, q in enumerate(qs):
        m = pin.crba(robot.model, data, q)
        ms[i] = np.triu(m) + np.triu(m, 1).T
    return ms


def pinocchio_eigs(robot, qs: np.ndarray) -> np.ndarray:
    return np.linalg.eigvalsh(pinocchio_m(robot, qs))


def rewrite_proof(cert_path: Path, npz: Path, arrays: dict[str, np.ndarray]) -> None:
    """Write ``arrays`` (without its ``sha256``) as the proof artefact, re-hashed
    consistently in the artefact and the certificate, so that ``verify --proof`` has to
    re-check the leaves themselves to find what was changed."""
    import json

    from rctcert.prove.proofset import content_sha256

    arrays = {k: v for k, v in arrays.items() if k != "sha256"}
    sha = content_sha256(arrays)
    np.savez_compressed(npz, **arrays, sha256=np.array(sha))
    cert = json.loads(cert_path.read_text())
    cert["proof"]["sha256"] = sha
    cert_path.write_text(json.dumps(cert))
