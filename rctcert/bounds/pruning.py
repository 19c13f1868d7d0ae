"""The worst velocity vertex without every vertex's eigenproblem: cheap bounds first.

At a configuration a velocity constant is ``max_p f(v_p)`` over the vertices of the velocity
box, ``f(v) = reduce_l w_l N(X_l v)`` with ``X_l v = Σ_j v_j X_l[..., j]``, ``w_l >= 0``, N the
spectral norm or (``symmetric``) the spectral radius of the symmetric part, and ``reduce`` a
sum or a max (:mod:`rctcert.bounds.velocity`). Every N costs an eigenproblem. A cheaper
upper bound exists for each vertex: ``N(A) <= ‖A‖_F`` (for the symmetric case
``|λ(sym A)| <= ‖sym A‖_F``), and ``‖X_l v‖_F² = vᵀ G_l v`` with the Gram matrix
``G_l[j, k] = <X_l[..., j], X_l[..., k]>_F``, so ``U(v) = reduce_l w_l sqrt(vᵀ G_l v)`` bounds
f at every vertex for ``n²`` flops instead of ``n³`` (each configuration's terms scaled by a
power of two first, exactly, so that no square overflows or underflows).

:func:`vertex_max` takes the vertices by decreasing U, evaluates f with the same C kernels
as a full enumeration, a block at a time per configuration, and stops when the next U is
below the best f found by more than rounding could explain: :data:`MARGIN` relative,
plus :data:`SLACK` times the scale ``T = reduce_l w_l Σ_j d_j ‖X_l[..., j]‖_F`` (d_j the
box's half-widths; ``f <= T``). The Gram form loses up to ``n²ε T²`` to cancellation in
``vᵀGv``, i.e. ``n√ε T`` ≈ 2.4·10⁻⁷ T on U at n = 16, and the kernels err by ~nε T; the
slack of 10⁻⁶ T covers both. A skipped vertex then has a computed ``f`` below the best by
at least ~7·10⁻⁷ of it, so it can neither be the maximum nor tie with it at
:data:`rctcert.ties.DIGITS` digits; and the kernels compute each (matrix, vertex) pair
on its own. So the maximum is the same number, and the worst index the same index, as
enumerating every vertex (tested against the enumeration in tests/test_pruning.py). On
bench_dof's 12-joint chain a median 5 % of ‖C_c‖'s 2048 vertices (8 % of ‖Ṁ_c‖'s) need
their eigenproblem.

It prunes from :data:`PRUNE_FROM` norms per configuration (vertices times terms), where
the per-configuration loop costs less than it saves, and only with the compiled kernels
(whose per-pair independence the equality rests on); below, and for the numpy path, every
vertex is evaluated as before. Counting norms rather than vertices matters for ΔC's
triangle inequality over the parameters: at 20 joints its grouped bound's first group has
128 vertices but 22 terms, 2 816 eigenproblems of 20×20 per configuration, of which
pruning keeps a median 8.5 vertices' worth (the engine at 20 joints: 0.24 → 0.11 s per
configuration on one process, ``benchmarks/bench_dof.py``).
"""

from __future__ import annotations

import numpy as np

from rctcert.native.kernels import N_MAX, available, vertex_spectral_norms, vertex_sym_abs_max
from rctcert.ties import worst_index

PRUNE_FROM = 256
"""Norms per configuration (vertices × terms) from which :func:`vertex_max` prunes: a single
term from 9 joints, ΔC's parameter terms from 6 or 7; below, every vertex."""

MARGIN = 1e-8
"""Relative slack on the cheap bound (rounding of the Gram form's sums, ~n²ε)."""

SLACK = 1e-6
"""Absolute slack on the cheap bound, times the row's scale T (module docstring)."""

BLOCK = 32
"""Vertices evaluated per kernel call and configuration."""


def norms(x: np.ndarray, vertices: np.ndarray, symmetric: bool) -> np.ndarray:
    """``N(X_l v_p)`` per configuration, term and vertex: ``(N, L, P)`` from ``(N, L, n, n, n)``."""
    kernel = vertex_sym_abs_max if symmetric else vertex_spectral_norms
    return kernel(x, vertices)


def combine(vals: np.ndarray, weights: np.ndarray, reduce: str) -> np.ndarray:
    """``reduce_l w_l vals[:, l]``: ``(N, P)`` from ``(N, L, P)``."""
    if reduce == "sum":
        return np.einsum("l,nlp->np", weights, vals)
    if reduce == "max":
        return (vals * weights[:, None]).max(axis=1)
    raise ValueError(f"reduce must be 'sum' or 'max', not {reduce!r}")


def upper_bounds(x: np.ndarray, vertices: np.ndarray, weights: np.ndarray, reduce: str,
                 symmetric: bool) -> tuple[np.ndarray, np.ndarray]:
    """The Frobenius bound of f at every vertex ``(N, P)``, and the scale of each row ``(N,)``."""
    xs = 0.5 * (x + np.swapaxes(x, 2, 3)) if symmetric else x
    n = x.shape[-1]
    # Each row scaled by a power of two (exact) so that the squares neither overflow nor
    # underflow, as the kernels do; the bounds are scaled back at the end.
    ex = np.frexp(np.abs(xs).reshape(len(xs), -1).max(axis=1, initial=0.0))[1]
    xs = np.ldexp(xs, -ex.reshape((-1,) + (1,) * (xs.ndim - 1)))
    flat = xs.reshape(*xs.shape[:2], n * n, n)
    gram = np.swapaxes(flat, -1, -2) @ flat  # (N, L, n, n), G[j, k] = <X[..., j], X[..., k]>
    quad = (gram @ vertices.T) * vertices.T  # (N, L, n, P)
    u = np.sqrt(np.maximum(quad.sum(axis=2), 0.0))
    col = np.sqrt(np.maximum(np.diagonal(gram, axis1=-2, axis2=-1), 0.0))  # ‖X_l[..., j]‖_F
    scale = combine(np.einsum("nlj,j->nl", col, np.abs(vertices).max(axis=0))[..., None],
                    weights, reduce)[:, 0]
    return np.ldexp(combine(u, weights, reduce), ex[:, None]), np.ldexp(scale, ex)


def vertex_max(x: np.ndarray, vertices: np.ndarray, weights: np.ndarray, reduce: str,
               symmetric: bool) -> tuple[np.ndarray, np.ndarray]:
    """``max_p f(v_p)`` and its :func:`~rctcert.ties.worst_index` per configuration.

    Args:
        x: ``(N, L, n, n, n)``: the terms ``X_l`` per configuration.
        vertices: ``(P, n)``.
        weights: ``(L,)``, non-negative.
        reduce: ``"sum"`` or ``"max"`` over the terms.
        symmetric: Spectral radius of the symmetric part instead of the spectral norm.

    Returns:
        ``(N,)`` values and ``(N,)`` vertex indices, equal to those of the full
        enumeration ``combine(norms(x, vertices))`` (module docstring).

    """
    n = x.shape[-1]
    if len(vertices) * x.shape[1] < PRUNE_FROM or n > N_MAX or not available():
        vals = combine(norms(x, vertices, symmetric), weights, reduce)
        return vals.max(axis=1), worst_index(vals, axis=1)
    bound, scale = upper_bounds(x, vertices, weights, reduce, symmetric)
    order = np.argsort(-bound, axis=1, kind="stable")
    vals = np.full(bound.shape, -np.inf)
    for i in range(len(x)):
        best, slack = -np.inf, SLACK * scale[i]
        step = max(1, BLOCK // x.shape[1])
        for lo in range(0, len(vertices), step):
            block = order[i, lo:lo + step]
            if bound[i, block[0]] * (1 + MARGIN) + slack < best:
                break  # sorted: no later vertex can reach the best
            got = combine(norms(x[i:i + 1], vertices[block], symmetric), weights, reduce)[0]
            vals[i, block] = got
            best = max(best, float(got.max()))
    return vals.max(axis=1), worst_index(vals, axis=1)


__all__ = ["BLOCK", "MARGIN", "PRUNE_FROM", "SLACK", "combine", "norms", "upper_bounds",
           "vertex_max"]
