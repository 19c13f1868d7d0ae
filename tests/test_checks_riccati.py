"""Lemma 1's Riccati equation: frozen solves and integration along a run.

References: the scalar equation ``l² − k l + μk = 0`` (the perfect-model case, D = kI,
F = μkI), whose small root and whose time solution are closed forms; the first-order
expansion of the branch for large gains, ``k(L − μI) → P⁻¹(μ²I − μR)``; and the two
independent frozen routes (Newton continuation in k_v, ordered Schur form) against each
other.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rctcert.check import check
from rctcert.checks import riccati
from rctcert.checks.state_model import StateModel
from rctcert.checks.worst_states import select_states
from rctcert.spec import load_spec

MU = 2.0


@pytest.fixture(scope="module")
def planar(specs_dir: Path):
    result = check(load_spec(specs_dir / "planar_2link.toml"))
    states, _ = select_states(StateModel(result.problem), result.bounds, result.samples,
                              count=16)
    data = riccati.FrozenData.from_matrices(states.M, states.Mc, states.C, states.Cc,
                                            float(result.problem.spec.controller.mu))
    return result, data


def small_root(k: float, mu: float = MU) -> float:
    return 0.5 * (k - np.sqrt(k * k - 4 * mu * k))


@pytest.mark.parametrize("kv", [50.0, 1e3, 3e4])
def test_frozen_solution_satisfies_the_equation(planar, kv: float) -> None:
    _, data = planar
    sol = riccati.solve_frozen(data, kv)
    assert sol.exists.all()
    d, f = data.coefficients(kv)
    for i in range(len(d)):
        assert riccati.residual(sol.L[i], d[i], f[i]) < riccati.RESIDUAL_TOL
        # independent residual: F + (L − D)L relative to ‖F‖
        g = f[i] + (sol.L[i] - d[i]) @ sol.L[i]
        assert np.linalg.norm(g) < 1e-9 * np.linalg.norm(f[i])
    schur = riccati.solve_frozen(data, kv, method="schur")
    np.testing.assert_allclose(schur.L, sol.L, rtol=0, atol=1e-9 * MU)


def test_branch_starts_at_mu_identity(planar) -> None:
    """As k_v → ∞ the solution tends to μI like P⁻¹(μ²I − μR)/k_v."""
    _, data = planar
    ratios = []
    for kv in (1e3, 1e4, 1e5, 1e6):
        sol = riccati.solve_frozen(data, kv)
        ratios.append(sol.ratio.max())
        first = np.linalg.solve(data.P, MU**2 * np.eye(2) - MU * data.R) / kv
        err = np.linalg.norm(sol.L - MU * np.eye(2) - first, axis=(1, 2))
        assert np.all(err <= 50 / kv * np.linalg.norm(first, axis=(1, 2)))  # O(1/k²)
    ratios = np.array(ratios)
    assert np.all(np.diff(ratios) < 0)
    np.testing.assert_allclose(ratios * np.array([1e3, 1e4, 1e5, 1e6]),
                               ratios[-1] * 1e6, rtol=0.05)


def test_ratio_below_one_above_k1_on_planar(planar) -> None:
    result, data = planar
    k1 = result.thresholds["k_1"].value
    for kv in (1.01 * k1, 3 * k1):
        sol = riccati.solve_frozen(data, kv)
        assert sol.exists.all() and np.all(sol.ratio < 1)


def test_scalar_branch_and_its_fold() -> None:
    """l² − k l + μk = 0: the branch is the small root; below k = 4μ it does not exist."""
    data = riccati.FrozenData(np.ones((1, 1, 1)), np.zeros((1, 1, 1)), MU)
    for k in (4.5 * MU, 10.0, 1e3):
        for method in ("continuation", "schur"):
            sol = riccati.solve_frozen(data, k, method=method)
            assert sol.exists[0]
            assert sol.L[0, 0, 0] == pytest.approx(small_root(k), rel=1e-12)
    for method in ("continuation", "schur"):
        sol = riccati.solve_frozen(data, 3 * MU, method=method)
        assert not sol.exists[0] and sol.ratio[0] == np.inf


def test_integration_matches_scalar_closed_form() -> None:
    """Perfect model: l̇ = μk + l² − k l, l(0) = μ; with roots λ1 < λ2,
    (l − λ1)/(l − λ2) = u0·exp((λ1 − λ2)t)."""
    n, k = 3, 400.0
    lam1, lam2 = small_root(k), k - small_root(k)
    t = np.linspace(0, 0.5, 201)
    run = riccati.integrate(lambda _t: (k * np.eye(n), MU * k * np.eye(n)), MU, n, t,
                            rtol=1e-10, atol=1e-12)
    assert run.status == "ok"
    u = (MU - lam1) / (MU - lam2) * np.exp((lam1 - lam2) * t)
    exact = (lam1 - lam2 * u) / (1 - u)
    np.testing.assert_allclose(run.L[:, 0, 0], exact, rtol=1e-7)
    np.testing.assert_allclose(run.L[:, 0, 1], 0, atol=1e-12)
    np.testing.assert_allclose(run.ratio, np.abs(exact - MU) / MU, rtol=1e-6, atol=1e-12)


def test_integration_stops_when_L_leaves_the_ball() -> None:
    """Below the fold there is no equilibrium: L escapes, the run reports it."""
    run = riccati.integrate(lambda _t: (np.eye(1) * 3 * MU, np.eye(1) * 3 * MU**2), MU, 1,
                            np.linspace(0, 50, 101))
    assert run.status == "left-ball"
    assert run.max_ratio >= riccati.RATIO_CAP
