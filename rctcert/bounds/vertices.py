"""Worst cases over boxes: vertex enumeration, and a sound bound where that is too costly.

For a fixed configuration every quantity rctcert bounds is a norm (a convex function) of
something affine in the uncertain parameters and linear in a velocity or acceleration. A
convex function of an affine map takes its maximum over a box at a vertex, so enumerating
the vertices is exact. When the vertices are too many, the triangle inequality gives a
sound upper bound instead. Every routine here says which of the two it did.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rctcert.native.kernels import sign_rows, vertex_sq_norm_max
from rctcert.status import Method
from rctcert.ties import worst_index


def sign_patterns(k: int, *, symmetric: bool = False) -> np.ndarray:
    """All ±1 vectors of length ``k``, shape ``(2**k, k)`` (``2**(k-1)`` when symmetric).

    With ``symmetric`` the first entry is always +1: for a function even in its argument
    (a norm of something linear in it) the other half of the vertices repeats these.
    """
    if k == 0:
        return np.ones((1, 0))
    rows = sign_rows(k)
    return rows[: len(rows) // 2] if symmetric else rows  # the first sign is +1 there


def box_vertices(half_widths: np.ndarray) -> np.ndarray:
    """Vertices of the box ``|x_i| <= half_widths[i]`` up to sign, shape ``(2**(n-1), n)``.

    Entries with zero half-width are collapsed, so a box that is flat in some directions
    has fewer vertices.
    """
    half_widths = np.asarray(half_widths, dtype=float)
    active = np.flatnonzero(half_widths > 0)
    out = np.zeros((max(1, 2 ** max(len(active) - 1, 0)), len(half_widths)))
    if len(active):
        out[:, active] = sign_patterns(len(active), symmetric=True) * half_widths[active]
    return out


def spectral_norm(a: np.ndarray) -> np.ndarray:
    """Largest singular value of each matrix in a batch ``(..., n, n)``.

    Computed as ``sqrt(λmax(AᵀA))``: two to three times cheaper than an SVD and accurate
    for the largest singular value (not for the smallest, nor for condition numbers).
    """
    gram = np.swapaxes(a, -1, -2) @ a
    return np.sqrt(np.maximum(np.linalg.eigvalsh(gram)[..., -1], 0.0))


def vector_norm(a: np.ndarray) -> np.ndarray:
    """Euclidean norm over the last axis."""
    return np.sqrt(np.einsum("...i,...i->...", a, a))


def contract(a: np.ndarray, weights: np.ndarray, *, axis: int = -1,
             out_axis: int | None = None) -> np.ndarray:
    """``Σ_k weights[p, k] a[..., k, ...]``, the new axis p placed at ``out_axis``.

    ``out_axis`` defaults to where k was.

    One matrix product (``tensordot``) instead of an einsum: contracting a batch with a
    small fixed matrix (vertices, sign patterns) is the engine's most frequent operation.
    """
    out = np.tensordot(a, weights, axes=([axis], [1]))
    return np.moveaxis(out, -1, axis if out_axis is None else out_axis)


def _norm(a: np.ndarray, matrix: bool) -> np.ndarray:
    return spectral_norm(a) if matrix else vector_norm(a)


@dataclass(frozen=True)
class BoxSup:
    """Result of :func:`sup_norm_affine` for a batch.

    Attributes:
        value: Upper value per batch entry: the exact maximum (``Method.VERTEX``) or a
            sound upper bound (``Method.SOUND``).
        attained: A value reached at an actual vertex, ``<= value``; equal to it when exact.
        pattern: Index of the maximising sign pattern (exact only; -1 otherwise). Ties:
            for matrices the first within :data:`rctcert.ties.DIGITS`; for vectors the
            first exact maximiser (:func:`rctcert.native.kernels.vertex_sq_norm_max`).
        method: ``"vertex"`` or ``"sound"``.
        which: With ``worst_over``, the index along that axis where ``value`` is largest.

    """

    value: np.ndarray
    attained: np.ndarray
    pattern: np.ndarray
    method: Method
    which: np.ndarray | None = None


def _pick(a: np.ndarray, which: np.ndarray, axis: int) -> np.ndarray:
    """``a`` at ``which`` along ``axis`` (``which`` is shaped like ``a`` without it)."""
    index = which.reshape(which.shape[:axis] + (1,) + which.shape[axis:]
                          + (1,) * (a.ndim - which.ndim - 1))
    return np.take_along_axis(a, index, axis=axis).squeeze(axis)


_BLOCK = 1 << 21
"""Floats per temporary of the vertex enumeration (16 MiB): the batch is enumerated in
blocks of entries, so memory does not grow with the vertex count times the batch."""


def _vertex_max(base: np.ndarray, terms: np.ndarray, signs: np.ndarray, matrix: bool
                ) -> tuple[np.ndarray, np.ndarray]:
    """Max over the sign patterns of ``‖base + Σ_k signs[s, k] terms[k]‖`` and its index.

    The leading batch axes are flattened and taken in blocks of at most :data:`_BLOCK`
    floats of vertex values; each entry's values do not depend on the block it is in.
    """
    tail = 2 if matrix else 1
    lead = base.shape[: base.ndim - tail]
    shape = base.shape[base.ndim - tail:]
    flat_b = base.reshape((-1, *shape))
    flat_t = terms.reshape((len(flat_b), terms.shape[len(lead)], *shape))
    size = int(np.prod(shape))
    step = max(1, _BLOCK // max(1, len(signs) * size))
    value = np.empty(len(flat_b))
    best = np.empty(len(flat_b), dtype=np.intp)
    axis = -3 if matrix else -2
    for lo in range(0, len(flat_b), step):
        b, t = flat_b[lo:lo + step], flat_t[lo:lo + step]
        stacked = b[..., None, :, :] if matrix else b[..., None, :]
        norms = _norm(stacked + contract(t, signs, axis=axis), matrix)
        best[lo:lo + step] = worst_index(norms, axis=-1)
        value[lo:lo + step] = norms.max(axis=-1)
    return value.reshape(lead), best.reshape(lead)


def sup_norm_affine(
    base: np.ndarray,
    terms: np.ndarray,
    radii: np.ndarray,
    *,
    matrix: bool,
    exact_limit: int,
    per_config: int = 1,
    worst_over: int | None = None,
) -> BoxSup:
    """Sup of ``‖base + Σ_k δ_k terms[k]‖`` over ``|δ_k| <= radii[k]``, for a batch.

    Args:
        base: ``(..., n)`` vectors or ``(..., n, n)`` matrices.
        terms: ``(..., K, n)`` or ``(..., K, n, n)``; the K directions of the parameter box.
        radii: ``(K,)`` half-widths of the box (same units as δ).
        matrix: Spectral norm of matrices (True) or Euclidean norm of vectors (False).
        exact_limit: Enumerate all ``2**K`` vertices when ``2**K`` times the number of
            batch entries per configuration (``per_config``) is at most this; otherwise
            bound by the triangle inequality ``‖base‖ + Σ r_k ‖terms[k]‖``.
        per_config: Batch entries that share one configuration (e.g. velocity vertices).
        worst_over: A batch axis (counted from the front, >= 0) to maximise over, e.g. the
            velocity vertices; the result is reduced along it and ``attained`` is evaluated
            only at the worst entry.

    Returns:
        A :class:`BoxSup` over the leading batch axes.

    """
    radii = np.asarray(radii, dtype=float)
    keep = np.flatnonzero(radii > 0)
    axis = -3 if matrix else -2
    terms = np.take(terms, keep, axis=axis) * radii[keep].reshape((-1,) + (1,) * (-axis - 1))
    k = len(keep)
    if 2**k * per_config <= exact_limit:
        if matrix:
            value, best = _vertex_max(base, terms, sign_patterns(k), matrix)
        else:  # a Gray-code walk in C (numpy without a compiler), no vertex batch
            sq, best = vertex_sq_norm_max(base, terms, np.ones(k))
            value = np.sqrt(sq)
        if worst_over is None:
            return BoxSup(value, value, best, Method.VERTEX)
        top = worst_index(value, axis=worst_over)
        value, best = value.max(axis=worst_over), _pick(best, top, worst_over)
        return BoxSup(value, value, best, Method.VERTEX, top)
    value = _norm(base, matrix) + _norm(terms, matrix).sum(axis=-1)
    which = None
    if worst_over is not None:
        which = worst_index(value, axis=worst_over)
        value = value.max(axis=worst_over)
        base, terms = _pick(base, which, worst_over), _pick(terms, which, worst_over)
    # The two uniform vertices (all δ at +r, all at -r) give a value actually attained.
    total = terms.sum(axis=axis)
    attained = np.maximum(_norm(base + total, matrix), _norm(base - total, matrix))
    return BoxSup(value, attained, np.full(value.shape, -1), Method.SOUND, which)
