"""The body-frame CRBA model: pinocchio, the closed form, and enclosure widths.

Tolerances: the CRBA and pinocchio evaluate the same rigid-body model in double
precision, up to the mirror's snapping of placement rotations within 1e-10 of 0/±1
(tests/test_dynamics.py: ~1e-10 relative on some URDFs); 1e-10 relative to ‖M‖ is the
brief's bar, and a modelling error (axis, sign, lever, parallel-axis term) is O(1).
"""

from __future__ import annotations

import casadi as ca
import closed_form as cf
import numpy as np
import pinocchio as pin
import pytest
from prove_support import loaded

from rctcert.dynamics.symbolic import Basis
from rctcert.prove.interpreter import IntervalFunction
from rctcert.prove.model import mass_model, unpack_upper

TOL_CRBA = 1e-10
N_Q = 25


def evaluate(fn: ca.Function, qs: np.ndarray) -> np.ndarray:
    out = fn.map(len(qs))(qs.T)
    return np.asarray(out.full()).T


@pytest.mark.parametrize("name", ["ur5", "panda", "planar_2link", "z1", "kinova"])
def test_crba_matches_pinocchio(name: str) -> None:
    robot, mm, lo, hi = loaded(name)
    fn = mm.function()
    rng = np.random.default_rng(3)
    for q in rng.uniform(lo, hi, (N_Q, mm.n)):
        ref = robot.mass_matrix(q)
        got = np.asarray(fn(q).full())
        assert np.abs(got - ref).max() <= TOL_CRBA * np.abs(ref).max(), name


def test_planar_2link_matches_closed_form() -> None:
    _, mm, lo, hi = loaded("planar_2link")
    qs = np.random.default_rng(4).uniform(lo, hi, (200, 2))
    got = evaluate(ca.Function("u", [mm.q], [mm.upper()]), qs)
    ref = cf.robot(qs).M
    assert np.abs(unpack_upper(got, 2) - ref).max() <= 1e-14 * np.abs(ref).max()
    assert mm.depends == (False, True)  # M(q2) only, read from the graph


def random_model(seed: int, n: int = 6) -> pin.Model:
    """A random chain of revolute/prismatic joints, aligned and unaligned axes."""
    rng = np.random.default_rng(seed)
    pin.seed(seed)
    model = pin.Model()
    kinds = [pin.JointModelRX, pin.JointModelRY, pin.JointModelRZ, pin.JointModelPX,
             pin.JointModelPY, pin.JointModelPZ]
    parent = 0
    for i in range(n):
        k = rng.integers(0, len(kinds) + 2)
        if k < len(kinds):
            joint = kinds[k]()
        else:
            axis = rng.normal(size=3)
            axis /= np.linalg.norm(axis)
            joint = (pin.JointModelRevoluteUnaligned(axis) if k == len(kinds)
                     else pin.JointModelPrismaticUnaligned(axis))
        placement = pin.SE3.Random()
        parent = model.addJoint(parent, joint, placement, f"j{i}")
        model.appendBodyToJoint(parent, pin.Inertia.Random(), pin.SE3.Identity())
    return model


@pytest.mark.parametrize("seed", range(6))
def test_crba_matches_pinocchio_on_random_chains(seed: int) -> None:
    model = random_model(seed)
    data = model.createData()
    fn = mass_model(model).function()
    rng = np.random.default_rng(seed)
    for q in rng.uniform(-3, 3, (10, model.nv)):
        ref = pin.crba(model, data, q)
        ref = np.triu(ref) + np.triu(ref, 1).T
        got = np.asarray(fn(q).full())
        assert np.abs(got - ref).max() <= TOL_CRBA * np.abs(ref).max()


def test_scales_multiply_bodies() -> None:
    robot, mm, lo, hi = loaded("ur5")
    scales = np.array([1.2, 0.8, 1.1, 0.9, 1.3, 0.7])
    scaled = mass_model(robot.model, scales=scales).function()
    basis = Basis(robot.model, robot.payload_joint, robot.payload_placement)
    q = np.random.default_rng(5).uniform(lo, hi)
    terms = basis.bodies(q[None]).M[0]
    ref = np.einsum("k,kij->ij", scales[: len(terms)], terms)
    assert np.abs(np.asarray(scaled(q).full()) - ref).max() <= TOL_CRBA * np.abs(ref).max()


def width_ratios(name: str, radius: float, n_cells: int = 12, n_samples: int = 3000):
    """Per cell: ‖enclosure width‖_F / ‖sampled range‖_F of M's upper triangle, for the
    CRBA and for the world-frame mirror; all samples must be inside the enclosure."""
    robot, mm, lo, hi = loaded(name)
    n = mm.n
    upper = ca.Function("u", [mm.q], [mm.upper()])
    basis = Basis(robot.model, robot.payload_joint, robot.payload_placement)
    q = ca.SX.sym("q", n)
    flat = basis.bodies_function(q)[0]
    world = sum(ca.reshape(flat[k * n * n:(k + 1) * n * n], n, n)
                for k in range(len(basis.body_joints)))
    iu = np.triu_indices(n)
    world_fn = ca.Function("w", [q], [ca.vertcat(*[world[i, j] for i, j in zip(*iu, strict=True)])])
    rng = np.random.default_rng(6)
    centres = rng.uniform(lo + radius, hi - radius, (n_cells, n))
    [(c_lo, c_hi)] = IntervalFunction(upper)((centres - radius, centres + radius))
    [(w_lo, w_hi)] = IntervalFunction(world_fn)((centres - radius, centres + radius))
    corners = np.array(np.meshgrid(*[[-1.0, 1.0]] * n)).reshape(n, -1).T
    crba_r, world_r = [], []
    for c in range(n_cells):
        qs = np.vstack([centres[c] + radius * corners,
                        centres[c] + rng.uniform(-radius, radius, (n_samples, n))])
        vals = evaluate(upper, qs)
        assert np.all((c_lo[c] <= vals.min(0)) & (vals.max(0) <= c_hi[c]))
        spread = np.linalg.norm(vals.max(0) - vals.min(0))
        crba_r.append(np.linalg.norm(c_hi[c] - c_lo[c]) / spread)
        world_r.append(np.linalg.norm(w_hi[c] - w_lo[c]) / spread)
    return np.array(crba_r), np.array(world_r)


@pytest.mark.parametrize("name,radius,limit", [("ur5", 0.05, 3.0), ("ur5", 0.01, 3.0),
                                               ("panda", 0.05, 3.5)])
def test_enclosure_width_regression(name: str, radius: float, limit: float) -> None:
    """Frobenius width / sampled range, 12 cells (seed 6). Measured: CRBA max 2.6-2.8 on
    ur5, 3.0 on panda (median 2.1-2.2); the world-frame mirror 7-13 (median), and 10²-10³
    on the small entries one by one."""
    crba_r, world_r = width_ratios(name, radius)
    assert crba_r.max() <= limit, crba_r
    assert np.median(world_r) >= 3 * np.median(crba_r)  # why the model is written so
