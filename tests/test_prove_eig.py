"""Certified eigenvalue bounds against exact references (python-flint arb, Hertz vertices)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from rctcert.prove.eig import (
    certified_psd,
    lambda_max_upper,
    lambda_min_lower,
    lambda_min_point,
    perron_upper,
)

flint = pytest.importorskip("flint")
flint.ctx.prec = 200
rng = np.random.default_rng(13)


def arb_eigs(a: np.ndarray) -> list[tuple[float, float]]:
    """(lower, upper) of each eigenvalue of a float symmetric matrix, sorted, rigorous."""
    mat = flint.acb_mat([[float(v) for v in row] for row in a])
    eigs = [(float(e.real.lower()), float(e.real.upper())) for e in mat.eig(multiple=True)]
    return sorted(eigs)


def random_symmetric(count: int, n: int, cond: float) -> np.ndarray:
    q = np.linalg.qr(rng.normal(size=(count, n, n)))[0]
    d = 10.0 ** rng.uniform(-np.log10(cond), 0, (count, n)) * rng.choice([1.0, 3.0], (count, 1))
    a = q @ (d[..., None] * np.swapaxes(q, -1, -2))
    return 0.5 * (a + np.swapaxes(a, -1, -2))


@pytest.mark.parametrize("n,cond", [(2, 10), (6, 1e4), (7, 1e10), (5, 1e15)])
def test_point_bound_is_below_the_truth_and_tight(n: int, cond: float) -> None:
    a = random_symmetric(60, n, cond)
    a[:10] -= 0.5 * np.eye(n)  # some indefinite ones
    lower = lambda_min_point(a)
    for k in range(len(a)):
        truth_lo, _ = arb_eigs(a[k])[0]
        assert lower[k] <= truth_lo
        assert truth_lo - lower[k] <= 1e-12 * np.abs(a[k]).max()


@pytest.mark.parametrize("n", [2, 6, 9])
def test_psd_certificate_against_arb(n: int) -> None:
    """Shifted to λ_min ∈ ±{1e-8, 1e-12, 1e-15, 0}·scale: never certifies a negative one,
    and certifies every one well above the rounding level."""
    base = random_symmetric(40, n, 1e6)
    shifts = np.array([1e-8, 1e-12, 1e-15, 0.0, -1e-15, -1e-12, -1e-8])
    for a in base:
        lam = np.linalg.eigvalsh(a)[0]
        for s in shifts:
            m = a + (s * np.abs(a).max() - lam) * np.eye(n)
            said = bool(certified_psd(m))
            lo, hi = arb_eigs(m)[0]
            if said:
                assert lo >= 0, (s, lo)
            if lo > 1e-12 * np.abs(m).max():
                assert said, (s, lo)
    assert not certified_psd(np.full((3, 3), np.nan)) and not certified_psd(-np.eye(4))
    assert certified_psd(np.zeros((0, 3, 3))).shape == (0,)


def test_point_bound_on_structured_matrices() -> None:
    """Singular, diagonal, tiny and huge scales, a repeated eigenvalue."""
    cases = [np.ones((4, 4)), np.diag([1e-300, 1.0, 2.0]), 1e-200 * np.eye(3),
             1e200 * np.diag([1.0, 3.0]), np.eye(6), np.zeros((2, 2))]
    for a in cases:
        assert lambda_min_point(a[None])[0] <= arb_eigs(a)[0][0]


def hertz(lo: np.ndarray, hi: np.ndarray) -> tuple[float, float]:
    """Exact extreme eigenvalues of the symmetric interval matrix (Hertz 1992), in arb.

    λ_min is attained at A_c − D_z A_Δ D_z and λ_max at A_c + D_z A_Δ D_z, z ∈ {±1}ⁿ:
    matrices whose entries are exactly lo_ij or hi_ij.
    """
    n = lo.shape[0]
    lmin, lmax = np.inf, -np.inf
    for z in itertools.product((1.0, -1.0), repeat=n):
        zz = np.outer(z, z)
        low = np.where(zz > 0, lo, hi)
        high = np.where(zz > 0, hi, lo)
        lmin = min(lmin, arb_eigs(low)[0][0])
        lmax = max(lmax, arb_eigs(high)[-1][1])
    return lmin, lmax


@pytest.mark.parametrize("n", [2, 3, 5])
def test_interval_bounds_against_hertz_and_sampling(n: int) -> None:
    mid = random_symmetric(20, n, 100.0)
    rad = 10.0 ** rng.uniform(-12, -1, (20, 1, 1)) * rng.random((20, n, n))
    rad = 0.5 * (rad + np.swapaxes(rad, -1, -2))
    lo, hi = mid - rad, mid + rad
    lower, upper = lambda_min_lower(lo, hi), lambda_max_upper(lo, hi)
    for k in range(20):
        exact_min, exact_max = hertz(lo[k], hi[k])
        assert lower[k] <= exact_min and exact_max <= upper[k]
        # Weyl's bound λ_min(mid) − ρ(rad) is at most 2ρ(rad) below Hertz's exact value
        slack = 2 * np.abs(rad[k]).sum(axis=1).max() + 1e-12
        assert exact_min - lower[k] <= slack and upper[k] - exact_max <= slack
        t = rng.random((2000, n, n))
        samples = lo[k] + np.triu(t) * (hi[k] - lo[k])
        samples = np.triu(samples) + np.swapaxes(np.triu(samples, 1), -1, -2)
        ev = np.linalg.eigvalsh(samples)
        assert lower[k] <= ev[:, 0].min() and ev[:, -1].max() <= upper[k]


def test_perron_upper() -> None:
    p = rng.random((200, 6, 6)) ** 3
    p[:20, :, 3] = 0.0  # reducible ones
    bound = perron_upper(p)
    for k in range(0, 200, 10):
        rho = max(abs(complex(e.real.mid(), e.imag.mid())) for e in
                  flint.acb_mat([[float(v) for v in r] for r in p[k]]).eig())
        assert rho <= bound[k]
    assert np.all(bound <= p.sum(axis=-1).max(axis=-1) * (1 + 1e-12))
    assert np.all(bound <= 1.02 * np.abs(np.linalg.eigvals(p)).max(axis=-1) + 1e-3 * p.max())
