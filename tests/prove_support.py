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


def planar_truth(problem, armature: float = 0.0) -> dict[str, float]:
    """The M-family constants of a planar_2link problem from the closed form, on a dense q2
    grid (with the multiples of π inside it): a drive armature a on both joints adds aI to
    M, scaled like a link (the all-upper vertex (1 + x)aI, the all-lower (1 − x)aI)."""
    x = problem.spec.uncertainty.mass_scale
    m_hi = problem.spec.uncertainty.payload_mass[1]
    lo, hi = problem.q_min[1], problem.q_max[1]
    q2 = np.concatenate([np.linspace(lo, hi, 20001),
                         [k * np.pi for k in range(-3, 4) if lo <= k * np.pi <= hi]])
    q = np.stack([np.zeros_like(q2), q2], axis=1)
    eye = armature * np.eye(2)
    up = cf.robot(q, (1 + x, 1 + x), m_hi).M + (1 + x) * eye
    low = cf.robot(q, (1 - x, 1 - x)).M + (1 - x) * eye
    nom = cf.robot(q).M + eye
    ev_up, ev_low, ev_nom = (np.linalg.eigvalsh(m) for m in (up, low, nom))
    chol = np.linalg.cholesky(nom)
    rel = np.linalg.solve(chol, np.swapaxes(np.linalg.solve(chol, up), -1, -2))
    return {"M_max": ev_up[:, -1].max(), "sigma": ev_low[:, 0].min(),
            "Minv_max": 1 / ev_low[:, 0].min(), "Mc_max": ev_nom[:, -1].max(),
            "sigma_c": ev_nom[:, 0].min(), "Mcinv_max": 1 / ev_nom[:, 0].min(),
            "kappa_life": (ev_up[:, -1] / ev_nom[:, 0]).max(),
            "kappa_relax": np.linalg.eigvalsh(0.5 * (rel + np.swapaxes(rel, -1, -2)))[:, -1].max()}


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
