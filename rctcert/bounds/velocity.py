"""The joint-velocity box: every vertex within a budget, a sound grouped bound above it.

The velocity constants are, at each configuration, the sup over the box
``|q̇_j| <= d_j`` of a function ``f(q̇) = reduce_l w_l ‖X_l · q̇‖`` where ``X_l · q̇ =
Σ_j q̇_j X_l[:, :, j]`` is linear in q̇ (Christoffel symbols, ∂M), ``w_l >= 0``, the norm
is the spectral norm (or, for the symmetric Ṁ_c, the spectral radius of the symmetric
part) and ``reduce`` is a sum (ΔC with the triangle inequality over the parameters:
``‖B(q̇)‖ + Σ r_k ‖C_k(q̇)‖``) or a max (ΔC over the parameter vertices). Enumerating the
``2^(n-1)`` vertices (up to sign) is exact and costs ~2× per joint; :class:`VelocityBox`
does it while ``vertices × norms per vertex`` fits :data:`VELOCITY_BUDGET`, and above it
returns the grouped bound below, with a value attained at a real vertex beside it.

**The grouped bound (sound).** Each ``q̇ ↦ ‖X_l q̇‖`` is a seminorm; a non-negative
combination and a max of seminorms are seminorms, so f is even, convex and subadditive:
``f(u + v) <= f(u) + f(v)``. Split the joints into groups G_1..G_m. The box is the
Minkowski sum of the group boxes B_g (joints of G_g free, the others 0), so every q̇ in it
is ``Σ_g v_g`` with ``v_g ∈ B_g``, and

    f(q̇) <= Σ_g f(v_g) <= Σ_g max_{B_g} f = Σ_g max_{vertices of B_g} f

(the last by convexity; up to sign, f being even). With singleton groups this is the
triangle inequality ``Σ_j d_j ‖X_j‖``, and merging groups never increases the bound
(the same argument inside a group), so it is never worse than the triangle inequality. The
joints are ordered per configuration by ``d_j Σ_l w_l ‖X_l[..., j]‖_F`` (largest first,
ties by position after rounding to 12 digits) and the first group is the largest one the
budget affords: the terms it leaves out are the small ones, where the bound loses little.

**Attained.** The first group's worst vertex, completed group by group with the sign
(±) of each further group's worst vertex that makes f larger: a real vertex of the whole
box, so its value is ``<=`` the exact maximum (it is the certificate's ``attained``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rctcert.bounds.pruning import combine, vertex_max
from rctcert.bounds.vertices import box_vertices, sign_patterns
from rctcert.native.kernels import sym_eig_extremes, vertex_norm_combine_max

VELOCITY_BUDGET = 4096
"""Matrix norms per configuration and constant that the enumeration of the velocity
vertices may cost (vertices up to sign times norms per vertex) before the grouped bound
is used: every velocity box up to 13 joints for ‖C_c‖ and ‖Ṁ_c‖, fewer for ‖ΔC‖, which
takes one norm per parameter term at each vertex."""


@dataclass(frozen=True)
class VelocitySup:
    """The sup over the velocity box per configuration.

    Attributes:
        value: The exact vertex maximum (``exact``) or the grouped bound (sound), ``(N,)``.
        attained: The value of f at the vertex ``index``, ``<= value`` (``== value`` when
            exact).
        index: The vertex attaining ``attained``, as :meth:`VelocityBox.vertex` decodes it.
        exact: Whether every vertex was enumerated.
        groups: The joints per group of the grouped bound (one group when exact).

    """

    value: np.ndarray
    attained: np.ndarray
    index: np.ndarray
    exact: bool
    groups: tuple[int, ...]


class VelocityBox:
    """The box ``|q̇_j| <= qdot_max_j``: its vertices by index, and sups over it.

    Args:
        qdot_max: ``(n,)`` half-widths (rad/s); joints at 0 are locked in velocity.
        budget: Matrix norms per configuration the enumeration may cost.

    """

    def __init__(self, qdot_max: np.ndarray, budget: int = VELOCITY_BUDGET):
        self.half = np.asarray(qdot_max, dtype=float)
        self.n = len(self.half)
        self.active = np.flatnonzero(self.half > 0)
        self.count = 2 ** max(len(self.active) - 1, 0)
        """Vertices up to sign."""
        self.budget = budget
        self.vertices: np.ndarray | None = (box_vertices(self.half) if self.count <= budget
                                            else None)
        """Every vertex up to sign ``(count, n)`` (:func:`box_vertices` order), or None
        when there are more than the budget (no constant enumerates them then)."""

    def exact(self, norms_per_vertex: int = 1) -> bool:
        """Whether enumerating every vertex fits the budget at this cost per vertex."""
        return self.count * max(1, norms_per_vertex) <= self.budget

    def group_size(self, norms_per_vertex: int = 1) -> int:
        """Joints of the first group: the most with ``2^(s-1)`` vertices within budget."""
        s = 1
        while (s < len(self.active)
               and 2 ** s * max(1, norms_per_vertex) <= self.budget):
            s += 1
        return s

    def vertex(self, index: np.ndarray | int) -> np.ndarray:
        """The vertices (rad/s) of indices into :func:`box_vertices`'s order, ``(..., n)``.

        Index bit ``m-1-i`` set means active joint i (i >= 1) at ``-qdot_max``; the first
        active joint is always at ``+qdot_max`` (vertices are taken up to sign).
        """
        idx = np.asarray(index, dtype=np.int64)
        m = len(self.active)
        out = np.zeros(idx.shape + (self.n,))
        if m == 0:
            return out
        shifts = np.arange(m - 1, -1, -1, dtype=np.int64)
        signs = 1.0 - 2.0 * ((idx[..., None] >> shifts) & 1)
        out[..., self.active] = signs * self.half[self.active]
        return out

    def index_of(self, signs: np.ndarray) -> np.ndarray:
        """The index (:meth:`vertex`) of sign vectors ``(N, n)`` (±1 at the active joints)."""
        s = signs[:, self.active]
        s = s * np.where(s[:, :1] < 0, -1.0, 1.0) if s.shape[1] else s
        m = s.shape[1]
        bits = (s < 0).astype(np.int64) << np.arange(m - 1, -1, -1, dtype=np.int64)
        return bits.sum(axis=1)

    # -- the sup --------------------------------------------------------------------------
    def sup(self, x: np.ndarray, weights: np.ndarray, *, reduce: str = "sum",
            symmetric: bool = False) -> VelocitySup:
        """Sup over the box of ``f(q̇) = reduce_l w_l ‖X_l · q̇‖`` per configuration.

        Args:
            x: ``(N, L, n, n, n)``, ``X_l · q̇ = Σ_j q̇_j x[:, l, :, :, j]`` (matrices); or
                ``(N, L, m, n)``, ``X_l · q̇ = x[:, l] @ q̇`` (vectors, Euclidean norm; a
                box of accelerations or friction torques, say).
            weights: ``(L,)``, non-negative.
            reduce: ``"sum"`` or ``"max"`` over l.
            symmetric: Spectral radius of the symmetric part (Ṁ) instead of ‖·‖₂.

        """
        weights = np.asarray(weights, dtype=float)
        n_cfg, n_l = x.shape[:2]
        if self.exact(n_l):
            assert self.vertices is not None
            if x.ndim == 4:  # vectors: the box's half-widths into the columns
                cols = x[..., self.active] * self.half[self.active]
                value, best = vertex_norm_combine_max(cols, weights, reduce)
            else:
                value, best = vertex_max(x, self.vertices, weights, reduce, symmetric)
            return VelocitySup(value, value, best.astype(np.int64), True,
                               (len(self.active),))
        scaled = x * self.half
        inner = tuple(range(2, x.ndim - 1))
        score = np.einsum("l,nlj->nj", weights, np.sqrt((scaled * scaled).sum(axis=inner)))
        perm = _order(score)
        xp = np.take_along_axis(scaled, perm.reshape((n_cfg,) + (1,) * (x.ndim - 2) + (-1,)),
                                axis=-1)
        s = self.group_size(n_l)
        sizes, lo, m = [], 0, len(self.active)
        value = np.zeros(n_cfg)
        picks = []
        while lo < m:  # the active joints come first in perm (their scores are > 0 or tied)
            size = min(s, m - lo)
            pats = np.zeros((2 ** (size - 1), self.n))
            pats[:, lo:lo + size] = sign_patterns(size, symmetric=True)
            if x.ndim == 4:
                top, best = vertex_norm_combine_max(xp[..., lo:lo + size], weights, reduce)
            else:
                top, best = vertex_max(xp, pats, weights, reduce, symmetric)
            value += top
            picks.append(pats[best])
            sizes.append(size)
            lo += size
        u = picks[0]
        att = self._at(xp, u, weights, reduce, symmetric)
        for pick in picks[1:]:
            plus = self._at(xp, u + pick, weights, reduce, symmetric)
            minus = self._at(xp, u - pick, weights, reduce, symmetric)
            better = minus > plus
            u = np.where(better[:, None], u - pick, u + pick)
            att = np.where(better, minus, plus)
        signs = np.zeros((n_cfg, self.n))
        np.put_along_axis(signs, perm, u, axis=1)
        return VelocitySup(value, att, self.index_of(signs), False, tuple(sizes))

    def _at(self, xp: np.ndarray, u: np.ndarray, weights: np.ndarray, reduce: str,
            symmetric: bool) -> np.ndarray:
        """F at one velocity per configuration (``u`` in the permuted, scaled coordinates)."""
        if xp.ndim == 4:  # vectors
            y = np.einsum("nlmk,nk->nlm", xp, u)
            return combine(np.sqrt(np.einsum("nlm,nlm->nl", y, y))[..., None],
                                 weights, reduce)[:, 0]
        a = np.einsum("nlijk,nk->nlij", xp, u)
        if symmetric:
            lo, hi = sym_eig_extremes(0.5 * (a + np.swapaxes(a, -1, -2)))
            norms = np.maximum(np.abs(lo), np.abs(hi))
        else:
            norms = np.sqrt(np.maximum(sym_eig_extremes(np.swapaxes(a, -1, -2) @ a)[1], 0.0))
        return combine(norms[..., None], weights, reduce)[:, 0]


def _order(score: np.ndarray) -> np.ndarray:
    """Joints by decreasing score per row, ties (to 12 digits) by position."""
    scale = score.max(axis=1, keepdims=True)
    q = np.round(score / np.where(scale > 0, scale, 1.0) * 1e12)
    return np.argsort(-q, axis=1, kind="stable")


__all__ = ["VELOCITY_BUDGET", "VelocityBox", "VelocitySup"]
