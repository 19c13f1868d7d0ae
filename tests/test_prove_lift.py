"""Trigonometric lifting (rctcert.prove.lift): the rewrite, the arc polytopes, the bounds.

References: the pinocchio-mirrored CRBA at random configurations (the rewrite), a linear
program over the vertex boxes at densely sampled points of each arc (the polytopes), and
pinocchio's eigenvalues at random points of random cells (the bounds, wide cells included).
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
from prove_support import loaded, pinocchio_eigs
from scipy.optimize import linprog

from rctcert.prove import lift
from rctcert.prove.cell import CellBounder

rng = np.random.default_rng(27)


@pytest.mark.parametrize("name", ["planar_2link", "ur5", "panda"])
def test_lift_reproduces_the_model(name: str) -> None:
    """A(u(q), q) = M(q) at 50 random q (float rounding only: 1e-13 of ‖M‖)."""
    _, mm, _, _ = loaded(name)
    fn = mm.function()
    lifted = lift.lift_function(fn)
    assert lifted is not None
    assert [j for j, x in enumerate(lifted.lifted) if x] == list(mm.active)
    assert not any(lifted.raw)  # revolute joints only: q enters through cos and sin
    qs = rng.uniform(-4.0, 4.0, (50, mm.n))
    for q in qs:
        ref = np.asarray(fn(q).full())
        got = np.asarray(lifted.function(lift.features(q), q).full())
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-13 * np.abs(ref).max())


def test_lift_refuses_what_is_not_affine_in_a_block() -> None:
    q = ca.SX.sym("q", 2)

    def lifted(expr: ca.SX) -> lift.Lift | None:
        return lift.lift_function(ca.Function("f", [q], [expr]))

    assert lifted(ca.cos(q[0]) ** 2 + ca.sin(q[1])) is not None  # joint 1 is lifted
    assert not lifted(ca.cos(q[0]) ** 2 + ca.sin(q[1])).lifted[0]  # c² is not affine
    assert lifted(ca.cos(q[0]) * ca.sin(q[0])) is None  # c·s: quadratic in the block
    assert lifted(q[0] * q[0]) is None  # no trig at all
    assert lifted(ca.sin(q[0] + q[1])) is None  # not a per-joint feature
    assert lifted(ca.sin(3 * q[0])) is None
    mixed = lifted(ca.cos(q[0]) * q[0] + ca.cos(2 * q[1]))
    assert mixed is not None and mixed.raw[0] and not mixed.lifted[0] and mixed.lifted[1]


def test_half_turns_are_read_from_the_graph() -> None:
    """π-periodic exactly where the graph reaches a joint through its double angle only.

    The claim is checked numerically too (f(q + π e_j) = f(q) in floating point); a
    function that is π-periodic only by an identity (sin² q) is not claimed (the test is
    structural, so it may miss one, never invent one).
    """
    q = ca.SX.sym("q", 4)
    expr = ca.vertcat(ca.cos(2 * q[0]) * ca.sin(q[1]) + ca.sin(q[2] + q[2]),
                      q[3] * ca.cos(2 * q[3]))
    fn = ca.Function("f", [q], [expr])
    assert lift.half_turns([fn], 4) == (True, False, True, False)  # q3 enters raw
    rng = np.random.default_rng(3)
    for x in rng.uniform(-3, 3, (20, 4)):
        for j, claimed in enumerate(lift.half_turns([fn], 4)):
            moved = x.copy()
            moved[j] += np.pi
            same = np.allclose(fn(moved).full(), fn(x).full(), rtol=0, atol=1e-12)
            assert same or not claimed
    square = ca.Function("g", [q], [ca.sin(q[0]) ** 2 + ca.cos(2 * q[1])])
    assert lift.half_turns([square], 4) == (False, True, True, True)  # q2, q3: not reached
    assert lift.half_turns([fn, square], 4) == (False, False, True, False)  # every function
    not_lifted = ca.Function("h", [q], [ca.sin(q[0] + q[1]) + q[2]])  # no per-joint feature
    assert lift.lift_function(not_lifted) is None
    assert lift.half_turns([not_lifted], 4) == (False, False, False, True)


def _in_hull_of_boxes(lo: np.ndarray, hi: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Largest margin s with ``Σλ_j lo_j + s ≤ x ≤ Σλ_j hi_j − s`` (λ in the simplex).

    ``x ∈ conv(∪ boxes)`` iff some convex combination of the boxes (a Minkowski sum)
    holds it, which is this linear program in the L weights; s ≥ 0 means contained.
    """
    ell = len(lo)
    out = []
    for x in points:
        # variables (λ_1..λ_L, s); maximise s
        a_ub = np.vstack([np.hstack([lo.T, np.ones((4, 1))]),
                          np.hstack([-hi.T, np.ones((4, 1))])])
        b_ub = np.concatenate([x, -x])
        res = linprog(np.append(np.zeros(ell), -1.0), A_ub=a_ub, b_ub=b_ub,
                      A_eq=np.append(np.ones(ell), 0.0)[None], b_eq=[1.0],
                      bounds=[(0, None)] * ell + [(None, None)], method="highs")
        assert res.status == 0
        out.append(res.x[-1])
    return np.array(out)


def _gamma(t: np.ndarray) -> np.ndarray:
    return np.stack([np.cos(t), np.sin(t), np.cos(2 * t), np.sin(2 * t)], -1)


@pytest.mark.parametrize("r,tangents", [(r, t) for r in (1e-6, 0.01, 0.1, 0.4, 0.8)
                                         for t in (2, 3)] + [(1.0, 3)])
def test_arc_polytope_contains_the_arc(r: float, tangents: int) -> None:
    """401 points of γ([−r, r]), ends included, inside the hull of the vertex boxes.

    Tolerance 1e-10: the linear program's own (HiGHS's feasibility tolerance is 1e-7 on
    the constraints, but the margins found here are ≥ 0 up to ~1e-15).
    """
    poly = lift.arc_polytope(r, tangents)
    assert poly is not None
    lo, hi = poly
    assert lo.shape == (tangents + 1, 4) and np.all(lo <= hi)
    taus = np.concatenate([np.linspace(-r, r, 399), [-r, r]])
    assert np.all(_in_hull_of_boxes(lo, hi, _gamma(taus)) >= -1e-10)
    # and not a trivially large box: the boxes' widths are of order r³ (the residual)
    assert np.max(hi - lo) <= 2.0 * r**3 + 1e-9


def test_arc_polytope_refuses_too_wide_an_arc() -> None:
    assert lift.arc_polytope(lift.R_MAX * 1.01) is None
    assert lift.arc_polytope(0.0) is None


def test_grid_radius_rounds_up() -> None:
    for r in np.concatenate([rng.uniform(1e-6, 1.0, 200), [lift.GRID**-5, 1.0]]):
        g = lift.grid_radius(float(r))
        assert r <= g <= r * lift.GRID * (1 + 1e-12)


def test_rotated_boxes_contain_the_features() -> None:
    """u(c + τ) for τ ∈ [−r, r], at 30 random centres, in the hull of R(c)·boxes."""
    for _ in range(30):
        c, r = rng.uniform(-math.pi, math.pi), rng.uniform(0.01, 0.8)
        rg = lift.grid_radius(r)
        lo, hi = lift.arc_polytope(rg)
        rot = lift._rotate(np.array([c]), (lo[None], hi[None]))
        taus = c + np.concatenate([np.linspace(-r, r, 41), [-r, r]])
        assert np.all(_in_hull_of_boxes(rot[0][0], rot[1][0], _gamma(taus)) >= -1e-10)


@pytest.mark.parametrize("name,radius", [("ur5", 0.3), ("ur5", 0.9), ("ur5", 1.5),
                                         ("panda", 0.15), ("planar_2link", 1.2)])
def test_lifted_bounds_contain_samples(name: str, radius: float) -> None:
    """Wide cells too (beyond R_MAX the arcs are taken as hulls): 40 cells x 500 points."""
    robot, mm, lo, hi = loaded(name)
    bounder = CellBounder(mm)
    assert bounder._lift is not None
    act = bounder.active
    centres = rng.uniform(-math.pi, math.pi, (40, len(act)))
    b = bounder(centres, np.full_like(centres, radius))
    for k in range(len(centres)):
        qs = np.zeros((500, robot.dof))
        qs[:, act] = centres[k] + rng.uniform(-radius, radius, (500, len(act)))
        ev = pinocchio_eigs(robot, qs)
        assert b.lam_min[k] <= ev[:, 0].min(), (name, k)
        assert ev[:, -1].max() <= b.lam_max[k], (name, k)
        assert np.isfinite(b.split[k]).all() and b.split[k].max() > 0


def test_lifted_bound_is_deterministic() -> None:
    _, mm, _, _ = loaded("ur5")
    bounder = CellBounder(mm)
    centres = rng.uniform(-math.pi, math.pi, (20, len(bounder.active)))
    radii = np.full_like(centres, 0.3)
    a, b = bounder(centres, radii), bounder(centres, radii)
    assert np.array_equal(a.lam_min, b.lam_min) and np.array_equal(a.lam_max, b.lam_max)
