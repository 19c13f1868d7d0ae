"""``kernels.vertex_norm_combine_max`` (Gray walk of a seminorm sum) against enumeration.

References: every sign pattern evaluated in the C kernel's own direct summation order
(columns in order, squares in row order, terms in order: the C value must equal their
maximum bit for bit, since the walk only selects candidates), and the numpy path (one
matrix product per term, BLAS's order: agreement to :data:`RTOL`). Then
:class:`VelocityBox` on vectors, exact and grouped, against numpy.
"""

from __future__ import annotations

import numpy as np
import pytest

from rctcert.bounds.velocity import VelocityBox
from rctcert.bounds.vertices import sign_patterns
from rctcert.native import kernels
from rctcert.native.kernels import vertex_norm_combine_max
from rctcert.ties import worst_index

RTOL = 1e-13
"""C against numpy: both within ~(s + m + L) u of the terms' scale T of the exact value
(kernels.c), a few 1e-16 relative for the sizes here."""

needs_c = pytest.mark.skipif(not kernels.available(), reason="no C compiler")


def _direct(cols: np.ndarray, w: np.ndarray, reduce: str) -> np.ndarray:
    """``(b, P)`` values of every pattern, summed in the kernel's direct order (no scaling:
    a power-of-two scaling is exact, so it does not change the values)."""
    b, n_l, m, s = cols.shape
    signs = sign_patterns(s, symmetric=True)  # (P, s)
    out = np.zeros((b, len(signs)))
    for l_ in range(n_l):
        acc = np.zeros((b, len(signs)))
        for i in range(m):
            v = np.repeat(cols[:, l_, i, :1], len(signs), axis=1)
            for c in range(1, s):
                v = v + signs[:, c] * cols[:, l_, i, c, None]
            acc = acc + v * v
        t = w[l_] * np.sqrt(acc)
        out = out + t if reduce == "sum" else np.maximum(out, t)
    return out


@needs_c
@pytest.mark.parametrize("reduce", ["sum", "max"])
@pytest.mark.parametrize("shape", [(6, 3, 4, 7), (4, 5, 9, 10), (3, 1, 2, 1), (2, 2, 3, 2)])
def test_value_is_the_largest_direct_value_bit_for_bit(reduce, shape) -> None:
    rng = np.random.default_rng(sum(shape) + len(reduce))
    cols = rng.normal(size=shape) * 10.0 ** rng.uniform(-3, 3, size=(1, shape[1], 1, shape[3]))
    w = rng.uniform(0.1, 2.0, size=shape[1])
    got, idx = vertex_norm_combine_max(cols, w, reduce, backend="c")
    direct = _direct(cols, w, reduce)
    np.testing.assert_array_equal(got, direct.max(axis=1))
    np.testing.assert_array_equal(idx, worst_index(direct, axis=1))
    num, num_idx = vertex_norm_combine_max(cols, w, reduce, backend="numpy")
    np.testing.assert_allclose(got, num, rtol=RTOL, atol=0)


@needs_c
def test_walk_drift_is_caught_by_the_direct_re_evaluation() -> None:
    """Columns 10⁹ apart: the walked values drift by ~count·u·10⁹, far above the small
    columns' effect; the returned value is still the direct maximum, bit for bit."""
    rng = np.random.default_rng(7)
    cols = rng.normal(size=(5, 2, 6, 12))
    cols[..., :2] *= 1e9
    w = np.array([1.0, 0.5])
    got, idx = vertex_norm_combine_max(cols, w, "sum", backend="c")
    direct = _direct(cols, w, "sum")
    np.testing.assert_array_equal(got, direct.max(axis=1))
    np.testing.assert_array_equal(idx, worst_index(direct, axis=1))


@needs_c
def test_ties_pick_the_first_pattern_as_rctcert_ties_does() -> None:
    """A zero column makes every pattern tie with its partner; a duplicated column makes
    sign flips tie: the index is worst_index's (first of the ties)."""
    rng = np.random.default_rng(3)
    cols = rng.normal(size=(4, 3, 5, 6))
    cols[..., 2] = 0.0
    cols[..., 4] = cols[..., 3]
    w = np.ones(3)
    got, idx = vertex_norm_combine_max(cols, w, "sum", backend="c")
    direct = _direct(cols, w, "sum")
    np.testing.assert_array_equal(got, direct.max(axis=1))
    np.testing.assert_array_equal(idx, worst_index(direct, axis=1))
    assert np.all((idx >> (6 - 1 - 2)) & 1 == 0)  # column 2's sign +1: the first of a tie


def test_degenerate_and_bad_input() -> None:
    w = np.ones(2)
    value, idx = vertex_norm_combine_max(np.zeros((3, 2, 4, 5)), w, "sum")
    assert np.all(value == 0) and np.all(idx == 0)
    value, idx = vertex_norm_combine_max(np.zeros((3, 2, 4, 0)), w, "max")
    assert value.shape == (3,) and np.all(value == 0)
    cols = np.random.default_rng(0).normal(size=(3, 2, 4, 5))
    cols[1, 0, 0, 0] = np.nan  # non-finite: numpy for the chunk, NaN stays NaN there
    value, _ = vertex_norm_combine_max(cols, w, "sum")
    assert np.isnan(value[1]) and np.all(np.isfinite(value[[0, 2]]))
    with pytest.raises(ValueError, match="reduce"):
        vertex_norm_combine_max(cols, w, "mean")
    with pytest.raises(ValueError, match="non-negative"):
        vertex_norm_combine_max(cols, -w, "sum")
    with pytest.raises(ValueError, match="cols"):
        vertex_norm_combine_max(cols, np.ones(3), "sum")


def test_chunking_does_not_change_the_result(monkeypatch) -> None:
    rng = np.random.default_rng(11)
    cols = rng.normal(size=(9, 4, 6, 8))
    w = rng.uniform(0.1, 1.0, size=4)
    whole = vertex_norm_combine_max(cols, w, "sum")
    monkeypatch.setattr(kernels, "_CHUNK_ELEMENTS", 1)  # one entry per chunk
    rows = vertex_norm_combine_max(cols, w, "sum")
    for a, b in zip(whole, rows, strict=True):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("budget", [1 << 14, 16])
def test_velocity_box_on_vectors_against_numpy(budget) -> None:
    """VelocityBox.sup on vectors (every vertex, and the grouped bound at budget 16): the
    kernel route against a numpy enumeration of the same groups, and the exact maximum
    never above the grouped one."""
    rng = np.random.default_rng(5)
    n, n_l = 9, 3
    x = rng.normal(size=(6, n_l, n, n))
    half = rng.uniform(0.5, 2.0, size=n)
    half[4] = 0.0  # a locked joint
    w = np.array([1.0, 0.2, 0.2])
    box = VelocityBox(half, budget)
    got = box.sup(x, w)
    exact = VelocityBox(half, 1 << 20).sup(x, w)
    assert exact.exact
    v = VelocityBox(half, 1 << 20).vertices
    assert v is not None
    y = np.einsum("nlmj,pj->nlpm", x, v)
    brute = np.einsum("l,nlp->np", w, np.sqrt((y * y).sum(axis=-1))).max(axis=1)
    np.testing.assert_allclose(exact.value, brute, rtol=RTOL)
    assert np.all(got.value >= exact.value * (1 - RTOL))
    assert np.all(got.attained <= exact.value * (1 + RTOL))
    assert got.exact == (budget > 1 << 10)
