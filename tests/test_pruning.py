"""rctcert/bounds/pruning.py against the full vertex enumeration: the same maximum (as a
number, ==) and the same worst vertex, on random and on adversarial terms (rank one, where
the Frobenius bound is tight; zero terms; many ties), sum and max, both norms."""

from __future__ import annotations

import numpy as np
import pytest

from rctcert.bounds import pruning
from rctcert.bounds.pruning import combine, norms, upper_bounds, vertex_max
from rctcert.bounds.vertices import sign_patterns
from rctcert.dynamics.symbolic import christoffel
from rctcert.native.kernels import available
from rctcert.ties import worst_index

pytestmark = pytest.mark.skipif(not available(), reason="pruning needs the C kernels")


def _full(x, v, w, reduce, symmetric):
    vals = combine(norms(x, v, symmetric), w, reduce)
    return vals.max(axis=1), worst_index(vals, axis=1)


def _terms(kind: str, n: int, n_l: int, rng: np.random.Generator) -> np.ndarray:
    shape = (6, n_l, n, n, n)
    if kind == "random":
        return rng.normal(size=shape) * rng.uniform(0.01, 10, size=(6, n_l, 1, 1, n))
    if kind == "rank one":  # X_l[..., j] = a bᵀ c_j: N = ‖X v‖_F at every vertex
        a, b = rng.normal(size=(6, n_l, n, 1, 1)), rng.normal(size=(6, n_l, 1, n, 1))
        return a * b * rng.normal(size=(6, n_l, 1, 1, n))
    if kind == "extreme":  # rows whose squares would overflow or underflow unscaled
        x = rng.normal(size=shape)
        return x * 10.0 ** rng.choice([-200.0, 200.0], size=(6, 1, 1, 1, 1))
    if kind == "zero":
        x = rng.normal(size=shape)
        x[0] = 0.0
        x[1, :, :, :, 1:] = 0.0  # only joint 0 moves it: every vertex ties up to sign
        return x
    raise ValueError(kind)


def _counted_vertex_max(monkeypatch, x, v, w, reduce):
    """``vertex_max`` (spectral norm), and the vertices × configurations of each norms call."""
    calls = []
    real = pruning.norms

    def counted(x_, v_, sym):
        calls.append(len(v_) * x_.shape[0])
        return real(x_, v_, sym)

    monkeypatch.setattr(pruning, "norms", counted)
    got = vertex_max(x, v, w, reduce, False)
    monkeypatch.setattr(pruning, "norms", real)
    return got, calls


@pytest.mark.parametrize("kind", ["random", "rank one", "zero", "extreme"])
@pytest.mark.parametrize("reduce", ["sum", "max"])
@pytest.mark.parametrize("symmetric", [False, True])
def test_pruned_maximum_is_the_enumerated_one(kind, reduce, symmetric) -> None:
    rng = np.random.default_rng(abs(hash((kind, reduce, symmetric))) % 2**32)
    n = 10
    v = sign_patterns(n, symmetric=True) * rng.uniform(0.5, 2.0, size=n)  # 512 vertices
    assert len(v) >= pruning.PRUNE_FROM
    for n_l in (1, 3):
        x = _terms(kind, n, n_l, rng)
        w = rng.uniform(0.1, 2.0, size=n_l)
        got = vertex_max(x, v, w, reduce, symmetric)
        want = _full(x, v, w, reduce, symmetric)
        np.testing.assert_array_equal(got[0], want[0])
        np.testing.assert_array_equal(got[1], want[1])


@pytest.mark.parametrize("kind", ["random", "rank one", "zero"])
@pytest.mark.parametrize("reduce", ["sum", "max"])
def test_many_terms_few_vertices_prune_and_agree(monkeypatch, kind, reduce) -> None:
    """ΔC's triangle over the parameters: 32 vertices of 12 terms (384 norms) are pruned,
    a vertex or two per kernel call, and give the enumeration's maximum and vertex."""
    rng = np.random.default_rng(abs(hash((kind, reduce, "terms"))) % 2**32)
    n, n_l = 6, 12
    v = sign_patterns(n, symmetric=True) * rng.uniform(0.5, 2.0, size=n)
    assert len(v) < pruning.PRUNE_FROM <= len(v) * n_l
    x = _terms(kind, n, n_l, rng)
    w = rng.uniform(0.1, 2.0, size=n_l)
    got, calls = _counted_vertex_max(monkeypatch, x, v, w, reduce)
    want = _full(x, v, w, reduce, False)
    np.testing.assert_array_equal(got[0], want[0])
    np.testing.assert_array_equal(got[1], want[1])
    assert max(calls) <= max(1, pruning.BLOCK // n_l)  # vertices per call: terms count
    if kind == "rank one":  # Frobenius is tight there, so it skips (random terms: √n slack)
        assert sum(calls) < 0.5 * len(v) * len(x)


def test_cheap_bound_is_above_every_vertex() -> None:
    rng = np.random.default_rng(3)
    n = 8
    v = sign_patterns(n, symmetric=True) * rng.uniform(0.5, 2.0, size=n)
    for symmetric in (False, True):
        x = rng.normal(size=(4, 2, n, n, n))
        w = np.array([1.0, 0.5])
        bound, scale = upper_bounds(x, v, w, "sum", symmetric)
        vals = combine(norms(x, v, symmetric), w, "sum")
        assert np.all(bound * (1 + 1e-12) >= vals) and np.all(vals <= scale[:, None])


def test_pruning_skips_most_vertices_on_a_long_chain_like_batch(monkeypatch) -> None:
    """It is worth it on Coriolis-like terms: Christoffel symbols of a symmetric ∂M whose
    joints' influence decays along the chain (as a serial arm's does)."""
    rng = np.random.default_rng(5)
    n = 11
    v = sign_patterns(n, symmetric=True) * 2.0
    d = rng.normal(size=(8, n, n, n))
    d = 0.5 * (d + np.swapaxes(d, 1, 2))  # d[..., i, j, k] = ∂_k M_ij, symmetric in (i, j)
    s = 0.6 ** np.arange(n)
    d = d * s[:, None, None] * s[None, :, None] * s[None, None, :]
    x = christoffel(d)[:, None]
    got, calls = _counted_vertex_max(monkeypatch, x, v, np.ones(1), "sum")
    want = _full(x, v, np.ones(1), "sum", False)
    np.testing.assert_array_equal(got[0], want[0])
    np.testing.assert_array_equal(got[1], want[1])
    assert sum(calls) < 0.3 * len(v) * len(x)  # measured: 2-20 % of the vertices per row


@pytest.mark.parametrize("budget", [4096, 1024])
@pytest.mark.parametrize("symmetric", [False, True])
def test_velocity_box_sup_unchanged_by_pruning(monkeypatch, budget, symmetric) -> None:
    """VelocityBox.sup, every vertex (4096) and grouped (1024 < 2^10), gives the same
    value, attained value, vertex and group sizes with pruning as without."""
    from rctcert.bounds.velocity import VelocityBox

    rng = np.random.default_rng(11)
    n = 11
    d = rng.normal(size=(6, 2, n, n, n))
    d = 0.5 * (d + np.swapaxes(d, 2, 3))
    s = 0.6 ** np.arange(n)
    x = christoffel(d * s[:, None, None] * s[None, :, None] * s[None, None, :])
    if symmetric:
        x = d
    box = VelocityBox(rng.uniform(0.5, 2.0, size=n), budget)
    w = np.array([1.0, 0.3])
    got = box.sup(x, w, symmetric=symmetric)
    monkeypatch.setattr(pruning, "PRUNE_FROM", 10**9)
    want = box.sup(x, w, symmetric=symmetric)
    for field in ("value", "attained", "index"):
        np.testing.assert_array_equal(getattr(got, field), getattr(want, field), err_msg=field)
    assert got.exact == want.exact and got.groups == want.groups
