"""Corollary 2 by SDP against brute force, the re-check, and the solver-error path.

The brute force is theory.md's own cross-check: the worst case over ‖L − μI‖ ≤ μ of
λmax(sym(ML − k_v M_c + C_c)) is ``max_{‖x‖=1} xᵀAx + μ‖Mx‖``, so the smallest gain is
``max_x (xᵀBx + μ‖Mx‖‖x‖)/(xᵀM_c x)`` (B = sym(C_c) + μM). It is evaluated on a dense set of
unit vectors (a 2·10⁵-point circle in 2-D; a 2·10⁵-point Fibonacci sphere in 3-D, then
polished by a local optimiser from the best 20 points), with no Petersen multiplier, no
golden section and no solver.
"""

from __future__ import annotations

from pathlib import Path

import cvxpy as cp
import numpy as np
import pytest
from scipy.optimize import minimize

from rctcert.check import check
from rctcert.checks import lmi, sdp
from rctcert.checks.state_model import StateModel
from rctcert.checks.worst_states import select_states
from rctcert.spec import load_spec

# Tolerances.
# The circle grid has spacing Δθ = π/10⁵ ≈ 3e-5 (x and −x give the same value); at a
# smooth maximum the grid falls short by at most ½|f''|Δθ² ≈ 1e-9·|f''|/|f| relative, and
# |f''/f| < 10³ for these matrices, so 1e-6 leaves three orders for roundoff. The SDP is
# solved to Clarabel's 1e-8 gap and certified at +1e-6 (sdp.RECHECK_INFLATE), hence the
# same 1e-6 plus that inflation.
GRID_RTOL = 1e-6
SDP_RTOL = GRID_RTOL + 2 * sdp.RECHECK_INFLATE
MU = 2.0


def random_case(rng: np.random.Generator, n: int, size: int) -> lmi.Cor2:
    """SPD M and M_c with condition numbers up to ~10², an arbitrary C_c."""
    def spd() -> np.ndarray:
        a = rng.normal(size=(n, n))
        return a @ a.T + 0.05 * np.eye(n)
    m = np.stack([spd() for _ in range(size)])
    mc = m * rng.uniform(0.7, 1.3, size=(size, 1, 1)) + np.stack([0.3 * spd()
                                                                   for _ in range(size)])
    cc = rng.normal(size=(size, n, n))
    return lmi.Cor2(m, mc, cc, MU)


def unit_vectors(n: int) -> np.ndarray:
    if n == 2:
        th = np.linspace(0, np.pi, 200_001)
        return np.stack([np.cos(th), np.sin(th)], axis=1)
    k = np.arange(200_000) + 0.5
    phi = np.arccos(1 - 2 * k / len(k))
    theta = np.pi * (1 + 5**0.5) * k
    return np.stack([np.cos(theta) * np.sin(phi), np.sin(theta) * np.sin(phi), np.cos(phi)], 1)


def brute_gain(b: np.ndarray, m: np.ndarray, mc: np.ndarray, mu: float) -> float:
    """max over unit x of (xᵀBx + μ‖Mx‖)/(xᵀM_c x), dense search then local polish."""
    x = unit_vectors(len(b))

    def f(xs: np.ndarray) -> np.ndarray:
        xs = np.atleast_2d(xs)
        num = np.einsum("ni,ij,nj->n", xs, b, xs) + mu * np.linalg.norm(xs @ m.T, axis=1) \
            * np.linalg.norm(xs, axis=1)
        return num / np.einsum("ni,ij,nj->n", xs, mc, xs)

    vals = f(x)
    best = float(vals.max())
    if len(b) > 2:
        for i in np.argsort(vals)[::-1][:20]:
            res = minimize(lambda z: -f(z)[0], x[i], method="Nelder-Mead",
                           options={"xatol": 1e-12, "fatol": 1e-14, "maxiter": 4000})
            best = max(best, -float(res.fun))
    return best


def brute_margin(a: np.ndarray, m: np.ndarray, mu: float) -> float:
    """max over unit x of xᵀAx + μ‖Mx‖ (2-D only: the circle)."""
    x = unit_vectors(2)
    return float(np.max(np.einsum("ni,ij,nj->n", x, a, x)
                        + mu * np.linalg.norm(x @ m.T, axis=1)))


def batch_sdp(c: lmi.Cor2, reference: float) -> float:
    """The batch SDP itself: ``min k s.t. ∃ ε_i: X_i(k, ε_i) ≼ 0`` at every state at once.

    The reference for :func:`rctcert.checks.sdp.gain_common`, which takes the largest
    per-state gain instead (the problem decouples); same congruent scaling as the package.
    """
    n, size = c.M.shape[-1], len(c.M)
    b, g, _, w = c.whitened()
    eps0 = c.eps_unit()
    s = max(abs(reference), 1e-12)
    z, e = cp.Variable(), cp.Variable(size)
    eye = np.eye(n)
    cons = []
    for i in range(size):
        off = c.mu * np.sqrt(s / eps0[i]) / s * w[i]
        x = cp.bmat([[lmi.sym(b[i]) / s - z * eye + e[i] * (eps0[i] / s) * lmi.sym(g[i]), off],
                     [off.T, -e[i] * eye]])
        cons.append(0.5 * (x + x.T) << 0)
    problem = cp.Problem(cp.Minimize(z), cons)
    sdp._solve(problem)
    assert problem.status == cp.OPTIMAL
    return float(z.value) * s


@pytest.mark.parametrize("n", [2, 3])
def test_sdp_gain_matches_dense_search_on_random_cases(n: int) -> None:
    rng = np.random.default_rng(10 + n)
    c = random_case(rng, n, 6)
    golden = c.gain()
    each = sdp.gain_per_state(c, golden.upper)
    assert each.all_ok, each.solver_status
    batch = sdp.gain_common(c, each, float(golden.upper.max()))
    assert batch.all_ok
    ref = np.array([brute_gain(c.B[i], c.M[i], c.Mc[i], MU) for i in range(len(c.M))])
    np.testing.assert_allclose(each.certified, ref, rtol=SDP_RTOL)
    np.testing.assert_allclose(golden.upper, ref, rtol=GRID_RTOL)
    # The witness bound is a lower bound, the certified value an upper bound.
    assert np.all(golden.lower <= ref * (1 + GRID_RTOL))
    assert np.all(each.certified >= ref * (1 - GRID_RTOL))
    assert batch.certified[0] == pytest.approx(ref.max(), rel=SDP_RTOL)
    # ... which is the batch SDP's optimum: its constraints share only k.
    assert batch.certified[0] == pytest.approx(batch_sdp(c, float(golden.upper.max())),
                                               rel=SDP_RTOL)


def test_sdp_margin_matches_dense_search() -> None:
    rng = np.random.default_rng(3)
    c = random_case(rng, 2, 6)
    k = c.gain().upper
    for kv in (0.5 * k.min(), 2.0 * k.max()):
        sol = sdp.margin_per_state(c, kv)
        assert sol.all_ok
        a = c.A(kv)
        ref = np.array([brute_margin(a[i], c.M[i], MU) for i in range(len(a))])
        scale = np.abs(np.linalg.eigvalsh(a)).max(axis=1)
        assert np.all(np.abs(sol.value - ref) <= SDP_RTOL * np.maximum(np.abs(ref), scale))
        assert np.all(sol.certified >= ref)  # the certified margin is an upper bound


def test_margin_sign_agrees_with_gain() -> None:
    """Corollary 2 holds at k_v exactly when k_v exceeds the state's smallest gain."""
    c = random_case(np.random.default_rng(4), 3, 8)
    k = c.gain().upper
    kv = float(np.median(k))
    m = c.margin(kv)
    assert np.array_equal(m.upper < 0, k < kv)


@pytest.fixture(scope="module")
def planar_states(specs_dir: Path):
    result = check(load_spec(specs_dir / "planar_2link.toml"))
    model = StateModel(result.problem)
    states, _ = select_states(model, result.bounds, result.samples, count=16)
    return result, states


def test_sdp_gain_matches_dense_search_on_planar_arm(planar_states) -> None:
    result, st = planar_states
    c = st.cor2(float(result.problem.spec.controller.mu))
    each = sdp.gain_per_state(c, c.gain().upper)
    assert each.all_ok
    ref = np.array([brute_gain(c.B[i], c.M[i], c.Mc[i], c.mu) for i in range(len(st))])
    np.testing.assert_allclose(each.certified, ref, rtol=SDP_RTOL)
    common = sdp.gain_common(c, each, float(each.value.max()))
    assert common.all_ok
    assert common.certified[0] == pytest.approx(batch_sdp(c, float(each.value.max())),
                                                rel=SDP_RTOL)
    # ... and is far below the closed form it refines.
    assert ref.max() < result.thresholds["k_cor2"].value


def test_recheck_rejects_tampered_solutions() -> None:
    c = random_case(np.random.default_rng(5), 3, 4)
    good = sdp.gain_per_state(c, c.gain().upper)
    assert good.all_ok
    scale = np.abs(good.value)
    lowered = sdp.recheck_gain(c, good.value * 0.99, good.eps, good.solver_status, scale)
    assert not lowered.ok.any()
    wrong_eps = sdp.recheck_gain(c, good.value, good.eps * 30, good.solver_status, scale)
    assert not wrong_eps.ok.any()
    inaccurate = sdp.recheck_gain(c, good.value, good.eps,
                                  [cp.OPTIMAL_INACCURATE] * len(good.value), scale)
    assert not inaccurate.ok.any()
    same = sdp.recheck_gain(c, good.value, good.eps, good.solver_status, scale)
    assert same.ok.all()

    kv = 2 * float(good.value.max())
    m = sdp.margin_per_state(c, kv)
    assert m.all_ok
    s = np.abs(m.value)
    tampered = sdp.recheck_margin(c, kv, m.value * 1.05, m.eps, m.solver_status, s)
    assert not tampered.ok.any()  # claims more margin (more negative) than exists


def test_petersen_bound_is_an_upper_bound_for_every_eps() -> None:
    """(2) of lmi.py at arbitrary ε is above the dense-search worst case; equal at the best ε."""
    c = random_case(np.random.default_rng(6), 2, 3)
    kv = float(c.gain().upper.max())
    ref = np.array([brute_margin(c.A(kv)[i], c.M[i], MU) for i in range(3)])
    for eps in np.geomspace(1e-3, 1e3, 13):
        assert np.all(c.margin_upper(kv, np.full(3, eps)) >= ref - 1e-12)
    best = c.margin(kv)
    np.testing.assert_allclose(best.upper, ref, rtol=GRID_RTOL, atol=1e-9)


@pytest.mark.filterwarnings("ignore:Solution may be inaccurate")
@pytest.mark.parametrize("failure", ["raise", "inaccurate"])
def test_solver_failure_is_reported_never_a_pass(monkeypatch, failure: str) -> None:
    def broken(problem: cp.Problem) -> None:
        if failure == "raise":
            raise cp.error.SolverError("Clarabel failed (test)")
        problem.solve(solver=sdp.SOLVER, max_iter=2)  # stops early: not optimal

    c = random_case(np.random.default_rng(7), 3, 3)
    monkeypatch.setattr(sdp, "_solve", broken)
    each = sdp.gain_per_state(c, c.gain().upper)
    batch = sdp.gain_common(c, each, 1.0)
    assert not each.ok.any() and not batch.ok.any()
    assert all(s != cp.OPTIMAL for s in each.solver_status)


def test_worst_case_over_L_is_the_x_formula() -> None:
    """φ = max_x xᵀAx + μ‖Mx‖ is the worst case of λmax(sym(ML − k_v M_c + C_c)) over the
    ball ‖L − μI‖ ≤ μ: no L in the ball exceeds it, and L = μI + μ(Mx)xᵀ/‖Mx‖ reaches it."""
    rng = np.random.default_rng(8)
    c = random_case(rng, 2, 3)
    kv = float(c.gain().upper.mean())
    bracket = c.margin(kv)
    for i in range(3):
        m = c.M[i]

        def lam(L: np.ndarray, i: int = i) -> float:
            a = c.M[i] @ L - kv * c.Mc[i] + c.Cc[i]
            return float(np.linalg.eigvalsh(0.5 * (a + a.T))[-1])

        worst = -np.inf
        for _ in range(2000):
            q = rng.normal(size=(2, 2))
            q *= MU / np.linalg.norm(q, 2) * rng.uniform(0.5, 1.0) ** 0.1
            worst = max(worst, lam(MU * np.eye(2) + q))
        assert worst <= bracket.upper[i] + 1e-12
        x = bracket.x[i] / np.linalg.norm(bracket.x[i])
        mx = m @ x
        q_star = MU * np.outer(mx, x) / np.linalg.norm(mx)
        assert np.linalg.norm(q_star, 2) == pytest.approx(MU)
        assert lam(MU * np.eye(2) + q_star) == pytest.approx(bracket.upper[i], rel=1e-9)


def test_per_state_sdps_in_workers_are_those_of_one_process(monkeypatch) -> None:
    """Spread over two forked workers (each its own _StateProblem), the per-state gains, ε
    and statuses are those of one process bit for bit, gain and margin alike."""
    monkeypatch.setattr(sdp, "PARALLEL_FROM", 1)
    rng = np.random.default_rng(21)
    c = random_case(rng, 3, 5)
    ref = c.gain().upper
    one = sdp.gain_per_state(c, ref, workers=1)
    two = sdp.gain_per_state(c, ref, workers=2)
    for a, b in ((one, two), (sdp.margin_per_state(c, float(ref.max()), workers=1),
                              sdp.margin_per_state(c, float(ref.max()), workers=2))):
        np.testing.assert_array_equal(a.value, b.value)
        np.testing.assert_array_equal(a.eps, b.eps)
        assert list(a.solver_status) == list(b.solver_status)
    assert one.all_ok
