"""Dynamics of every bundled robot: pinocchio, finite differences and the CasADi mirror.

pinocchio is the one source of the model (``rctcert.dynamics.symbolic``); the engine evaluates a
CasADi mirror of it. Here pinocchio's Coriolis matrix is checked against the Christoffel
symbols of its own mass matrix (by finite differences), the mirror against pinocchio, the
passivity property the theorems rely on, and the compiled path against CasADi's VM.
"""

from __future__ import annotations

import functools
import math
import zlib
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from rctcert.dynamics.symbolic import Basis, christoffel
from rctcert.robot import Robot, joint_limits, load_robot, open_robot
from rctcert.robot.catalog import BUNDLED

# --------------------------------------------------------------------------------------
# Tolerances, all in one place (norm-wise: Frobenius norm of the difference over that of
# the reference, or over the stated scale).
# --------------------------------------------------------------------------------------
FD_STEP = 1e-5
"""Central-difference step (rad). The error of a central difference of M is truncation
h²/6·|M'''| plus roundoff ~eps·|M|/h; M is a trigonometric polynomial whose third
derivatives are at most a few times |M|, so both are balanced near h = eps^(1/3) ≈ 6e-6.
At h = 1e-5: truncation ≈ 1.7e-11·|M'''|, roundoff ≈ 2.2e-11·|M|, i.e. ~1e-10·‖M‖ per
entry of ∂M/∂q."""

TOL = {
    # pinocchio's C vs the Christoffel matrix of central differences of its M, relative to
    # ‖M‖·‖q̇‖ (the scale of C). Each entry of C sums 3n difference quotients of ~1e-10
    # ‖M‖ error (above) weighted by |q̇_k|, so ~n·1e-10 at most; 1e-8 is that with a 15x
    # margin for n = 7, and a wrong convention (C vs Cᵀ, a dropped Christoffel term) is
    # O(1) on this scale.
    "fd_coriolis": 1e-8,
    # Ṁ − 2C skew-symmetric, with Ṁ a central difference along q̇: the same error budget
    # as above, on the symmetric part of Ṁ − 2C, relative to ‖M‖·‖q̇‖.
    "passivity": 1e-8,
    # The mirror vs pinocchio (M, C, g, and with a payload): two exact evaluations of the
    # same rigid-body model in double precision. They differ by roundoff (~1e-15) plus one
    # deliberate change: the mirror snaps joint-placement rotation entries within 1e-10 of
    # 0 or ±1 (URDF rpy written as 1.570796327), which moves M and g by up to ~1e-10
    # relative (observed 8e-11 on so100; 1e-15 with the snap disabled). 1e-9 is ten times
    # that, and any modelling difference (an axis, a placement, a lever, a sign) is far
    # larger.
    "mirror": 1e-9,
    # Generated C vs CasADi's virtual machine: the same expression graph evaluated in the
    # same order; only compiler reassociation could differ (-O1, no -ffast-math), so the
    # results agree to a few ulps.
    "compiled_vs_vm": 1e-12,
}

ROBOTS = list(BUNDLED)
N_FD = 3  # random (q, q̇) per robot for the finite-difference tests
N_MIRROR = 8  # random q per robot for the mirror
PAYLOAD_MASS = 1.7  # kg


def region(robot_joints) -> tuple[np.ndarray, np.ndarray]:
    """URDF limits, or (-π, π) where there are none (continuous joints) or they are empty."""
    lim = joint_limits(robot_joints)
    lo, hi = lim["lower"], lim["upper"]
    missing = ~(np.isfinite(lo) & np.isfinite(hi) & (lo < hi))
    return np.where(missing, -math.pi, lo), np.where(missing, math.pi, hi)


def _load(name: str, *, payload_frame: str | None = None, default_lock: bool = True
          ) -> tuple[Robot, np.ndarray, np.ndarray]:
    """As :func:`rctcert.problem.resolve` loads a bundled robot."""
    src = open_robot(name, base_dir=Path("."), lock_joints=(), source="<test>",
                     default_lock=default_lock)
    q_min, q_max = region(src.movable)
    robot = load_robot(src, q_min, q_max, payload_frame=payload_frame, source="<test>")
    return robot, q_min, q_max


@functools.cache
def loaded(name: str) -> tuple[Robot, Basis, np.ndarray, np.ndarray]:
    robot, q_min, q_max = _load(name)
    basis = Basis(robot.model, robot.payload_joint, robot.payload_placement)
    return robot, basis, q_min, q_max


def rng_for(name: str, salt: int) -> np.random.Generator:
    return np.random.default_rng([zlib.crc32(name.encode()), salt])


# --------------------------------------------------------------------------------------
# pinocchio references
# --------------------------------------------------------------------------------------
def crba(model: pin.Model, data: pin.Data, q: np.ndarray) -> np.ndarray:
    m = pin.crba(model, data, q)
    return np.triu(m) + np.triu(m, 1).T


def dmass_fd(model: pin.Model, data: pin.Data, q: np.ndarray) -> np.ndarray:
    """``d[i, j, k] = ∂M_ij/∂q_k`` by central differences of crba."""
    n = model.nv
    out = np.empty((n, n, n))
    for k in range(n):
        e = np.zeros(n)
        e[k] = FD_STEP
        out[:, :, k] = (crba(model, data, q + e) - crba(model, data, q - e)) / (2 * FD_STEP)
    return out


def christoffel_matrix(dm: np.ndarray, v: np.ndarray) -> np.ndarray:
    """C_ij = Σ_k ½(∂_k M_ij + ∂_j M_ik − ∂_i M_jk) q̇_k, written out (not rctcert's)."""
    return 0.5 * (np.einsum("ijk,k->ij", dm, v) + np.einsum("ikj,k->ij", dm, v)
                  - np.einsum("jki,k->ij", dm, v))


def rel(a: np.ndarray, b: np.ndarray, scale: float | None = None) -> float:
    return float(np.linalg.norm(a - b) / (np.linalg.norm(b) if scale is None else scale))


def with_point_mass(robot: Robot, mass: float, offset: np.ndarray) -> pin.Model:
    """A copy of the model with a point mass at ``offset`` (payload frame) from the frame."""
    model = pin.Model(robot.model)
    placement = robot.payload_placement
    lever = np.asarray(placement.translation) + np.asarray(placement.rotation) @ offset
    j = robot.payload_joint
    model.inertias[j] = model.inertias[j] + pin.Inertia(mass, lever, np.zeros((3, 3)))
    return model


# --------------------------------------------------------------------------------------
# Tests
# --------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ROBOTS)
def test_bundled_robot_loads_as_shipped(name):
    """Default lock list and default payload frame, as ``rctcert check ROBOT`` uses them."""
    robot, _, _ = _load(name)
    assert robot.dof >= 1
    assert robot.model.existFrame(robot.payload_frame)


@pytest.mark.parametrize("name", ROBOTS)
def test_pinocchio_coriolis_is_christoffel_of_crba(name):
    robot, _, q_min, q_max = loaded(name)
    model = robot.model
    data = model.createData()
    rng = rng_for(name, 1)
    for _ in range(N_FD):
        q = rng.uniform(q_min, q_max)
        v = rng.normal(size=model.nv)
        c_pin = pin.computeCoriolisMatrix(model, data, q, v).copy()
        c_fd = christoffel_matrix(dmass_fd(model, data, q), v)
        scale = np.linalg.norm(crba(model, data, q)) * np.linalg.norm(v)
        assert rel(c_pin, c_fd, scale) <= TOL["fd_coriolis"], (q, v)


@pytest.mark.parametrize("name", ROBOTS)
def test_passivity(name):
    """Ṁ − 2C is skew-symmetric, for pinocchio's C and for the mirror's."""
    robot, basis, q_min, q_max = loaded(name)
    model = robot.model
    data = model.createData()
    rng = rng_for(name, 2)
    for _ in range(N_FD):
        q = rng.uniform(q_min, q_max)
        v = rng.normal(size=model.nv)
        mdot = (crba(model, data, q + FD_STEP * v) - crba(model, data, q - FD_STEP * v)) \
            / (2 * FD_STEP)
        scale = np.linalg.norm(crba(model, data, q)) * np.linalg.norm(v)
        c_pin = pin.computeCoriolisMatrix(model, data, q, v).copy()
        c_mirror = christoffel(basis.bodies(q[None, :]).dM.sum(axis=1))[0] @ v
        for c in (c_pin, c_mirror):
            n = mdot - 2 * c
            assert np.linalg.norm(n + n.T) / scale <= TOL["passivity"], (q, v)


@pytest.mark.parametrize("name", ROBOTS)
def test_mirror_matches_pinocchio(name):
    robot, basis, q_min, q_max = loaded(name)
    model = robot.model
    data = model.createData()
    rng = rng_for(name, 3)
    qs = rng.uniform(q_min, q_max, size=(N_MIRROR, model.nv))
    vs = rng.normal(size=(N_MIRROR, model.nv))
    bt = basis.bodies(qs)
    m, dm, g = bt.M.sum(axis=1), bt.dM.sum(axis=1), bt.g.sum(axis=1)
    c = christoffel(dm)
    for i, (q, v) in enumerate(zip(qs, vs, strict=True)):
        assert rel(m[i], crba(model, data, q)) <= TOL["mirror"]
        assert rel(c[i] @ v, pin.computeCoriolisMatrix(model, data, q, v)) <= TOL["mirror"]
        assert rel(g[i], pin.computeGeneralizedGravity(model, data, q)) <= TOL["mirror"]


@pytest.mark.parametrize("name", ROBOTS)
def test_mirror_payload_matches_pinocchio_point_mass(name):
    robot, basis, q_min, q_max = loaded(name)
    rng = rng_for(name, 4)
    qs = rng.uniform(q_min, q_max, size=(N_MIRROR, robot.dof))
    vs = rng.normal(size=(N_MIRROR, robot.dof))
    bt = basis.bodies(qs)
    for offset in (np.zeros(3), rng.uniform(-0.1, 0.1, size=3)):
        model = with_point_mass(robot, PAYLOAD_MASS, offset)
        data = model.createData()
        pt = basis.payload(qs, offset)
        m = bt.M.sum(axis=1) + PAYLOAD_MASS * pt.M[:, 0]
        c = christoffel(bt.dM.sum(axis=1) + PAYLOAD_MASS * pt.dM[:, 0])
        g = bt.g.sum(axis=1) + PAYLOAD_MASS * pt.g[:, 0]
        for i, (q, v) in enumerate(zip(qs, vs, strict=True)):
            assert rel(m[i], crba(model, data, q)) <= TOL["mirror"], offset
            assert rel(c[i] @ v, pin.computeCoriolisMatrix(model, data, q, v)) \
                <= TOL["mirror"], offset
            assert rel(g[i], pin.computeGeneralizedGravity(model, data, q)) \
                <= TOL["mirror"], offset
        # The payload is visible at this scale (the comparison is not vacuous).
        assert rel(m[0], bt.M.sum(axis=1)[0]) > 1e3 * TOL["mirror"]


def test_compiled_and_virtual_machine_agree(monkeypatch):
    robot, compiled, q_min, q_max = loaded("ur5")
    assert compiled.compiled
    monkeypatch.setenv("RCTCERT_NO_COMPILE", "1")
    vm = Basis(robot.model, robot.payload_joint, robot.payload_placement)
    assert not vm.compiled
    rng = rng_for("ur5", 5)
    qs = rng.uniform(q_min, q_max, size=(16, robot.dof))
    offset = rng.uniform(-0.1, 0.1, size=3)
    for a, b in ((compiled.bodies(qs), vm.bodies(qs)),
                 (compiled.payload(qs, offset), vm.payload(qs, offset))):
        for x, y in ((a.M, b.M), (a.dM, b.dM), (a.g, b.g)):
            assert rel(x, y) <= TOL["compiled_vs_vm"]


@pytest.mark.parametrize("name", ROBOTS)
def test_masses_alone_are_the_bodies_inertias(name):
    """``Basis.masses`` (M alone, in the virtual machine) is ``bodies().M``, bit for bit:
    the same expressions, and the compiled model is built without contraction of
    multiply-adds (rctcert.native.build), as the machine evaluates them."""
    robot, basis, q_min, q_max = loaded(name)
    qs = rng_for(name, 6).uniform(q_min, q_max, size=(N_MIRROR, robot.dof))
    assert np.array_equal(basis.masses(qs), basis.bodies(qs).M)
