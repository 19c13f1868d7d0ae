"""``rctcert.bounds.vertices`` against brute force on random small problems."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from rctcert.bounds.vertices import (
    box_vertices,
    contract,
    spectral_norm,
    sup_norm_affine,
)
from rctcert.status import Method

TOL = {
    # Same quantity, different floating-point routes (sqrt(λmax(AᵀA)) by eigvalsh vs SVD,
    # tensordot vs einsum): the largest singular value via AᵀA is accurate to ~eps
    # relative (only the smallest loses accuracy), sums of a few products to a few ulps.
    "rtol": 1e-12,
    # A random interior point may tie a vertex value to roundoff, never exceed it by more.
    "interior": 1e-12,
}

SEEDS = range(12)


def problem(seed: int, *, matrix: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A batch (5, 3) of affine maps with K in 1..4 directions, some radii zero."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 5))
    k = int(rng.integers(1, 5))
    tail = (n, n) if matrix else (n,)
    base = rng.normal(size=(5, 3, *tail))
    terms = rng.normal(size=(5, 3, k, *tail))
    radii = rng.uniform(0.1, 2.0, size=k)
    if k > 1 and seed % 3 == 0:
        radii[rng.integers(k)] = 0.0
    return base, terms, radii


def norm(a: np.ndarray, matrix: bool) -> np.ndarray:
    return np.linalg.norm(a, ord=2, axis=(-2, -1)) if matrix else np.linalg.norm(a, axis=-1)


def at(base: np.ndarray, terms: np.ndarray, delta: np.ndarray, matrix: bool) -> np.ndarray:
    """‖base + Σ_k δ_k terms[k]‖, by einsum."""
    spec = "...kij,k->...ij" if matrix else "...ki,k->...i"
    return norm(base + np.einsum(spec, terms, delta), matrix)


def brute_force(base, terms, radii, matrix):
    values = [at(base, terms, np.array(s) * radii, matrix)
              for s in itertools.product((-1.0, 1.0), repeat=len(radii))]
    return np.max(values, axis=0)


@pytest.mark.parametrize("matrix", [False, True])
@pytest.mark.parametrize("seed", SEEDS)
def test_exact_mode_is_the_vertex_maximum(seed, matrix):
    base, terms, radii = problem(seed, matrix=matrix)
    res = sup_norm_affine(base, terms, radii, matrix=matrix, exact_limit=10**6)
    assert res.method == Method.VERTEX
    want = brute_force(base, terms, radii, matrix)
    np.testing.assert_allclose(res.value, want, rtol=TOL["rtol"])
    np.testing.assert_array_equal(res.attained, res.value)
    # The reported pattern is a vertex reaching the value (over the nonzero radii).
    keep = np.flatnonzero(radii > 0)
    patterns = np.array(list(itertools.product((1.0, -1.0), repeat=len(keep))))
    for idx in np.ndindex(res.value.shape):
        delta = np.zeros_like(radii)
        delta[keep] = patterns[res.pattern[idx]] * radii[keep]
        got = at(base[idx], terms[idx], delta, matrix)
        assert got == pytest.approx(res.value[idx], rel=TOL["rtol"])


@pytest.mark.parametrize("matrix", [False, True])
@pytest.mark.parametrize("seed", SEEDS)
def test_interior_points_never_exceed(seed, matrix):
    base, terms, radii = problem(seed, matrix=matrix)
    res = sup_norm_affine(base, terms, radii, matrix=matrix, exact_limit=10**6)
    rng = np.random.default_rng(100 + seed)
    for _ in range(200):
        delta = rng.uniform(-1, 1, size=radii.shape) * radii
        assert np.all(at(base, terms, delta, matrix) <= res.value * (1 + TOL["interior"]))


@pytest.mark.parametrize("matrix", [False, True])
@pytest.mark.parametrize("seed", SEEDS)
def test_sound_mode_brackets_the_exact_value(seed, matrix):
    base, terms, radii = problem(seed, matrix=matrix)
    exact = sup_norm_affine(base, terms, radii, matrix=matrix, exact_limit=10**6).value
    res = sup_norm_affine(base, terms, radii, matrix=matrix, exact_limit=0)
    assert res.method == Method.SOUND
    assert np.all(res.pattern == -1)
    assert np.all(res.value >= exact * (1 - TOL["rtol"]))
    assert np.all(res.attained <= exact * (1 + TOL["rtol"]))
    # The triangle inequality, written out.
    triangle = norm(base, matrix) + sum(r * norm(t, matrix) for r, t in
                                        zip(radii, np.moveaxis(terms, -3 if matrix else -2, 0),
                                            strict=True))
    np.testing.assert_allclose(res.value, triangle, rtol=TOL["rtol"])
    # "attained" is the value at the two uniform vertices (every δ_k = ±r_k together).
    uniform = np.maximum(at(base, terms, radii, matrix), at(base, terms, -radii, matrix))
    np.testing.assert_allclose(res.attained, uniform, rtol=TOL["rtol"])


def test_exact_limit_counts_vertices_times_per_config():
    base, terms, _ = problem(1, matrix=False)
    radii = np.ones(terms.shape[-2])
    need = 2 ** len(radii) * 3
    kw = {"matrix": False, "per_config": 3}
    assert sup_norm_affine(base, terms, radii, exact_limit=need, **kw).method == Method.VERTEX
    assert sup_norm_affine(base, terms, radii, exact_limit=need - 1, **kw).method == Method.SOUND


def test_zero_radii_mean_no_uncertainty():
    base, terms, _ = problem(2, matrix=True)
    res = sup_norm_affine(base, terms, np.zeros(terms.shape[-3]), matrix=True, exact_limit=1)
    assert res.method == Method.VERTEX
    np.testing.assert_allclose(res.value, norm(base, True), rtol=TOL["rtol"])


# --------------------------------------------------------------------------------------
# box_vertices
# --------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "half_widths",
    [[1.0, 2.0, 3.0], [0.0, 2.0, 0.5], [0.0, 0.0, 4.0], [0.0, 0.0], [1.5], [0.0], [2.0, 0.0]],
)
def test_box_vertices_with_zero_half_widths(half_widths):
    h = np.array(half_widths)
    v = box_vertices(h)
    active = np.flatnonzero(h > 0)
    assert v.shape == (max(1, 2 ** max(len(active) - 1, 0)), len(h))
    assert np.all(v[:, h == 0] == 0)
    np.testing.assert_array_equal(np.abs(v), np.broadcast_to(h, v.shape))
    # Up to sign, every vertex of the box appears exactly once.
    full = {tuple(x) for x in itertools.product(*[(-w, w) if w > 0 else (0.0,) for w in h])}
    covered = [tuple(x) for x in v] + [tuple(-x + 0.0) for x in v]
    assert set(covered) == full
    assert len({tuple(x) for x in v}) == len(v)
    if len(active):
        assert len(covered) == len(full)


# --------------------------------------------------------------------------------------
# spectral_norm, contract
# --------------------------------------------------------------------------------------
@pytest.mark.parametrize("n", [1, 2, 3, 6, 7])
def test_spectral_norm_matches_numpy(n):
    rng = np.random.default_rng(n)
    a = rng.normal(size=(4, 5, n, n)) * rng.uniform(1e-3, 1e3, size=(4, 5, 1, 1))
    want = np.linalg.norm(a, ord=2, axis=(-2, -1))
    np.testing.assert_allclose(spectral_norm(a), want, rtol=TOL["rtol"])
    # Rank-deficient and zero matrices.
    u = rng.normal(size=(n, 1))
    np.testing.assert_allclose(spectral_norm((u @ u.T)[None]), [np.linalg.norm(u) ** 2],
                               rtol=TOL["rtol"])
    assert spectral_norm(np.zeros((1, n, n)))[0] == 0.0


@pytest.mark.parametrize(("shape", "axis", "out_axis", "spec"), [
    ((3, 4, 5), -1, None, "abk,pk->abp"),
    ((3, 4, 5), -1, 1, "abk,pk->apb"),
    ((3, 4, 5), 1, None, "akb,pk->apb"),
    ((3, 4, 5), 1, 0, "akb,pk->pab"),
    ((2, 3, 4, 4, 5), -1, 1, "nbijk,pk->npbij"),
    ((2, 5, 4, 4), 1, 1, "nkij,pk->npij"),
])
def test_contract_matches_einsum(shape, axis, out_axis, spec):
    rng = np.random.default_rng([len(shape), axis % len(shape)])
    a = rng.normal(size=shape)
    w = rng.normal(size=(6, shape[axis]))
    got = contract(a, w, axis=axis, out_axis=out_axis)
    np.testing.assert_allclose(got, np.einsum(spec, a, w), rtol=TOL["rtol"], atol=1e-14)
