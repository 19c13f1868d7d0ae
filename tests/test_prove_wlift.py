"""‖w‖'s lifted torque sums, ΔC norms and energy metric (rctcert.prove.wlift) against references.

References are independent of the bound: exact rational arithmetic (``fractions``) for the
float-times-interval products, python-flint's ball arithmetic for spectral norms, and the
spec's own graphs evaluated in floating point at random configurations inside the cells
(S, S_T, μ, D, D_T of rctcert.prove.wlift's docstring, computed here from scratch with
numpy's SVD and eigenvalues). A bound must be on the safe side of each; floating-point
references carry a relative slack of 1e-9 (their own rounding is ~1e-15, far below the
bounds' margins, so a real violation still shows).
"""

from __future__ import annotations

import dataclasses
import functools
from fractions import Fraction

import casadi as ca
import flint
import numpy as np
import pytest

from rctcert.problem import resolve
from rctcert.prove import coriolis as co
from rctcert.prove.proofset import plan, with_floor
from rctcert.prove.targets import Models
from rctcert.prove.wbound import WFamily, _congruence
from rctcert.prove.wlift import float_times, norm_up, times_float
from rctcert.prove.wtargets import W_KEY
from rctcert.spec import load_spec

SLACK = 1e-9
TIGHT_LIMIT = 1.6
"""Largest median of the W bound over the best of 24 random points per cell on ur5's
0.2 rad cells with the lifted terms (measured 1.27; the mean-value forms alone: 8.4)."""


@functools.cache
def problem(name: str):
    return resolve(load_spec(f"specs/{name}.toml"))


@functools.cache
def family(name: str, floor: float = 0.0) -> WFamily:
    search = plan(Models(problem(name)))[W_KEY]
    return WFamily((with_floor(search, floor) if floor > 0 else search).specs[0])  # type: ignore[arg-type]


def _exact_matmul(a: np.ndarray, b: np.ndarray) -> list[list[Fraction]]:
    fa = [[Fraction(float(x)) for x in row] for row in a]
    fb = [[Fraction(float(x)) for x in row] for row in b]
    return [[sum((fa[i][k] * fb[k][j] for k in range(len(fb))), Fraction(0))
             for j in range(len(fb[0]))] for i in range(len(fa))]


@pytest.mark.parametrize("scale", [1.0, 1e-300, 1e150])
def test_float_interval_products_contain_the_exact_products(scale: float) -> None:
    """A·X and X·A for X at the corners of ``mid ± rad``, in exact rationals, inside the result.

    Entries of mixed sign and magnitude (and near-underflow or near-overflow scales), so
    the products' roundings point both ways; half the trials are points (rad = 0).
    """
    rng = np.random.default_rng(0)
    for trial in range(8):
        a = rng.standard_normal((4, 5)) * 10.0 ** rng.integers(-3, 4, (4, 5)) * scale ** 0.5
        mid = rng.standard_normal((5, 3)) * scale ** 0.5
        # point matrices (rad = 0) too: then only the rounding allowance covers the error
        rad = np.abs(rng.standard_normal((5, 3))) * 1e-9 * scale ** 0.5 * (trial % 2)
        out_mid, out_rad = float_times(a, mid, rad)
        for sign in (-1.0, 1.0):
            x = mid + sign * rad * np.sign(rng.standard_normal(mid.shape))
            exact = _exact_matmul(a, x)
            for i in range(4):
                for j in range(3):
                    err = abs(exact[i][j] - Fraction(float(out_mid[i, j])))
                    assert err <= Fraction(float(out_rad[i, j]))
        out_mid, out_rad = times_float(mid.T.copy(), rad.T.copy(), a.T.copy())
        x = mid.T + rad.T
        exact = _exact_matmul(x, a.T)
        for i in range(3):
            for j in range(4):
                assert abs(exact[i][j] - Fraction(float(out_mid[i, j]))) <= Fraction(
                    float(out_rad[i, j]))


def test_norm_up_is_above_the_exact_norm_of_every_corner() -> None:
    rng = np.random.default_rng(1)
    mid = rng.standard_normal((50, 6))
    rad = np.abs(rng.standard_normal((50, 6))) * 1e-3
    bound = norm_up(mid, rad, axis=-1)
    for k in range(50):
        corner = np.abs(mid[k]) + rad[k]  # the farthest point of the box from 0
        exact = sum((Fraction(float(x)) ** 2 for x in corner), Fraction(0))
        assert Fraction(float(bound[k])) ** 2 >= exact


def _arb_norm_upper(a: np.ndarray) -> float:
    """An upper end of ‖A‖₂ from python-flint: the ball of λmax(AᵀA) (all eigenvalues)."""
    old, flint.ctx.prec = flint.ctx.prec, 200
    try:
        m = flint.arb_mat([[flint.arb(float(x)) for x in row] for row in a])
        g = m.transpose() * m
        eigs = flint.acb_mat(g).eig(multiple=True)  # rank-deficient: clusters at 0
        top = max(float(e.real.upper()) for e in eigs)  # an upper end of each real ball
    finally:
        flint.ctx.prec = old
    return float(np.sqrt(top))


def test_gram_norm_upper_is_certified_against_ball_arithmetic() -> None:
    """Random, ill-conditioned, rank-deficient, near-equal top singular values, tiny, huge."""
    rng = np.random.default_rng(2)
    a = rng.standard_normal((60, 5, 5))
    a[10:20, :, 2:] *= 1e-6
    a[20:30] = a[20:30] @ np.diag([1.0, 1.0 - 1e-12, 0.3, 0.0, 0.0])
    a[30:40] *= 1e-150
    a[40:50] *= 1e150
    a[50] = 0.0
    bound = co.gram_norm_upper(a)
    ref = np.linalg.svd(a, compute_uv=False)[:, 0]
    assert np.all(bound >= ref)
    assert np.median(bound / np.maximum(ref, 1e-300)) < 1.001  # margins 1e-3 on λmax first
    for k in list(range(0, 60, 7)) + [21, 25]:
        scale = float(np.abs(a[k]).max()) or 1.0
        assert bound[k] / scale >= _arb_norm_upper(a[k] / scale) * (1 - 1e-15), k
    assert bound[50] >= 0.0
    bad = a[:2].copy()
    bad[1, 0, 0] = np.inf
    assert np.isinf(co.gram_norm_upper(bad)[1])


def _pointwise(fam: WFamily, q: np.ndarray, tm: np.ndarray) -> dict[str, float]:
    """S, S_T, D, D_T and μ at q (floating point), from the spec's graphs directly."""
    spec = fam.spec
    a = fam.vertices
    s = np.zeros(a.shape[1])
    st = np.zeros(a.shape[1])
    for f, w in zip(spec.accel, spec.accel_weights, strict=True):
        m = np.asarray(f(q).full())
        s += w * np.linalg.norm(m @ a, axis=0)
        st += w * np.linalg.norm(tm @ m @ a, axis=0)
    g = sum((w * np.linalg.norm(np.asarray(f(q).full()).ravel())
             for f, w in zip(spec.gravity, spec.gravity_weights, strict=True)), 0.0)
    gt = sum((w * np.linalg.norm(tm @ np.asarray(f(q).full()).ravel())
              for f, w in zip(spec.gravity, spec.gravity_weights, strict=True)), 0.0)
    d = np.zeros(len(fam.dc.vertices)) if fam.dc is not None else np.zeros(1)
    dt = d.copy()
    if fam.dc is not None:
        for term, w in zip(fam.dc.terms, fam.dc.weights, strict=True):
            dk = term.derivs_at(q)
            c_mid, _ = co.apply(dk, np.zeros_like(dk), fam.dc.vertices, fam.dc.kind)
            d += w * np.linalg.svd(c_mid[0], compute_uv=False)[:, 0]
            dt += w * np.linalg.svd(tm @ c_mid[0], compute_uv=False)[:, 0]
    p = np.asarray(spec.sigma[0].function(q).full())
    mu = float(np.linalg.eigvalsh(tm @ p @ tm.T)[0])
    qn = spec.qd_dot_norm
    return {"torque": float(s.max() + g), "torque_t": float(st.max() + gt),
            "coriolis": float(d.max()), "coriolis_t": float(dt.max()),
            "total": float(s.max() + g + qn * d.max()),
            "total_t": float(st.max() + gt + qn * dt.max()), "mu": mu}


@pytest.mark.parametrize("name,radius", [("planar_2link", 0.3), ("ur5", 0.2), ("ur5", 0.05)])
def test_lifted_bounds_hold_at_random_points_of_their_cells(name: str, radius: float) -> None:
    """Every lifted sup ≥ its value, and μ's inf ≤ its value, at random q in each cell."""
    p = problem(name)
    fam = family(name)
    assert fam.lifted is not None
    act = list(fam.active)
    rng = np.random.default_rng(5)
    lo, hi = p.q_min[act] + radius, p.q_max[act] - radius
    centres = rng.uniform(np.maximum(lo, -3.0), np.minimum(hi, 3.0), (5, len(act)))
    radii = np.full_like(centres, radius)
    tm = _congruence(fam.lifted.energy.bounder.at(centres[:, fam.lifted.energy.cols]))
    got = fam.lifted(centres, radii, tm)
    for k, c in enumerate(centres):
        for _ in range(12):
            q = np.zeros(p.robot.dof)
            q[act] = c + rng.uniform(-radius, radius, len(act))
            ref = _pointwise(fam, q, tm[k])
            for field in ("torque", "torque_t", "coriolis", "coriolis_t", "total", "total_t"):
                bound = getattr(got, field)[k]
                assert ref[field] <= bound * (1 + SLACK), (field, c, ref[field], bound)
            assert got.mu[k] <= ref["mu"] * (1 + SLACK) + SLACK, (c, got.mu[k], ref["mu"])
        assert np.isfinite(got.total[k]) and got.mu[k] > 0  # on cells this small


def test_lifting_only_tightens_and_is_tight_on_ur5() -> None:
    """With the lifted terms the W bound is never looser, and within TIGHT_LIMIT at 0.2 rad.

    The norm and energy forms only (no split form, ``mass=()``): the lifting bounds their
    sums, and W is then their min, a function of q the cells bound.
    """
    p = problem("ur5")
    # a floor below ur5's proven σ (0.0127 in a 600 s proof)
    fam = WFamily(dataclasses.replace(family("ur5", 0.0125).spec, mass=()))
    plain = WFamily(fam.spec)
    plain.lifted = None
    act = list(fam.active)
    rng = np.random.default_rng(6)
    centres = rng.uniform(p.q_min[act] + 0.2, p.q_max[act] - 0.2, (12, len(act)))
    radii = np.full_like(centres, 0.2)
    lifted, old = fam(centres, radii).lam_max, plain(centres, radii).lam_max
    assert np.all(lifted <= old)
    best = np.full(len(centres), -np.inf)
    for _ in range(24):
        pts = centres + rng.uniform(-0.2, 0.2, centres.shape)
        for k, pt in enumerate(pts):
            q = np.zeros(p.robot.dof)
            q[act] = pt
            best[k] = max(best[k], fam.value(q))
    assert np.all(best <= lifted)
    assert np.median(lifted / best) < TIGHT_LIMIT
    assert np.median(old / best) > 2 * TIGHT_LIMIT  # what the lifting is for


def test_a_graph_that_does_not_lift_keeps_the_mean_value_forms() -> None:
    """An accel term not affine in its features (cos² q) leaves no lifted terms; W bounded."""
    fam = family("planar_2link")
    q = ca.SX.sym("q", fam.n)
    square = ca.Function("rct_dm_square", [q], [ca.diag(ca.cos(q) ** 2)])
    other = WFamily(dataclasses.replace(fam.spec, accel=(square,) * len(fam.spec.accel)))
    assert other.lifted is None
    c, r = np.zeros((1, len(other.active))), np.full((1, len(other.active)), 0.1)
    assert np.isfinite(other(c, r).lam_max[0])


def test_a_members_any_of_is_the_reduction_through_its_index() -> None:
    """_Member.any_of (axes reduced on the combinations' grid) against the definition:
    a member's combination is flagged where any combination ``index`` maps to it is."""
    terms = family("ur5").lifted
    assert terms is not None
    rng = np.random.default_rng(5)
    for m in [*terms.accel, *terms.gravity, *terms.dc]:
        flags = rng.random((3, terms.combinations, 4)) < 0.02
        want = np.zeros((3, int(m.index.max()) + 1, 4), dtype=bool)
        for c, k in enumerate(m.index):
            want[:, k] |= flags[:, c]
        assert np.array_equal(m.any_of(flags), want)
    assert any(len(m.cols) < len(terms.active) for m in terms.dc)  # a reduction happens
