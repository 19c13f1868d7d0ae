"""Second-order bound of ‖A(q, v)‖ over a cell: the linear part exact at the cell's corners.

For a matrix A(q) (one velocity vertex v fixed) over the cell ``c ± r``, the mean value
theorem per entry, with ``G_l = ∂_l A(c)`` and ξ in the cell,

    A(c + δ) = A(c) + Σ_l δ_l G_l + Σ_l δ_l (∂_l A(ξ) − G_l),

and ``∂_l A(ξ)`` lies in the interval hull ``[S_l]`` of ∂_l A over the cell, so the last
sum is at most ``R = Σ_l r_l W_l`` entrywise, ``W_l = max(hi(S_l) − G_l, G_l − lo(S_l))``:
O(r²), since both the hull's width and its distance to G_l are O(r). The affine part's
norm is convex in δ, so its sup over the cell is at one of the 2^d corners, where the
corner matrices ``A(c) + Σ_l s_l r_l G_l`` are formed in floating point and their norms
certified (:func:`rctcert.prove.coriolis.point_norm_upper`). Everything that is not the
float corner matrix (the enclosures' radii of A(c) and G_l, the rounding of forming the
corners: γ_{d+2} of the absolute terms, Higham §3.1) joins R. So

    sup_cell ‖A‖ ≤ max_corners ‖K_s‖ + ‖R‖,

against ``‖A(c)‖ + O(r)`` for the first-order form of :mod:`rctcert.prove.velocity`, which
stays beside it (the smaller is kept). Costs 2^d certified norms per (cell, vertex), so the
caller evaluates it only at the few vertices whose first-order bound is largest.
"""

from __future__ import annotations

import numpy as np

from rctcert.prove import coriolis as co
from rctcert.prove import intervals as iv
from rctcert.prove.eig import U

CORNER_RADIUS = 0.05
"""Largest cell half-width (rad or m) at which the corner bound is evaluated: on ur5 its
remainder was 3 % of ‖A‖ against 12 % for the first-order form at 0.03 rad, but 38 %
against 64 % at 0.1 rad (the interval Hessian is wide there) for 3–4x the cost."""
TOP_VERTICES = 4
"""Velocity vertices per cell bounded by corners (those with the largest first-order bound;
the others keep their first-order bound, which is sound too)."""


def corner_bound(a0: iv.Pair, grads: list[iv.Pair], slopes: list[iv.Pair],
                 radius: np.ndarray, signs: np.ndarray, *, symmetric: bool) -> np.ndarray:
    """Upper bound of ‖A‖₂ over each cell, per selected vertex.

    Args:
        a0: A at the centres, midpoint and radius, (N, K, n, n) (K vertices per cell).
        grads: Per active joint l, ∂_l A at the centres, midpoint and radius (N, K, n, n).
        slopes: Per active joint l, ∂_l A over the cells, midpoint and radius.
        radius: (N, d) the cells' half-widths.
        signs: (2^d, d) the corners' ±1 patterns.
        symmetric: A is symmetric (Ṁ): its norm is max |λ|.

    Returns:
        (N, K) bounds (inf where a certificate failed).

    """
    a_mid, a_rad = a0
    d = radius.shape[1]
    r = radius[:, :, None, None, None]  # (N, d, 1, 1, 1)
    g_mid = np.stack([g[0] for g in grads], axis=1)  # (N, d, K, n, n)
    g_rad = np.stack([g[1] for g in grads], axis=1)
    s_lo = np.stack([iv.down(s[0] - s[1]) for s in slopes], axis=1)
    s_hi = np.stack([iv.up(s[0] + s[1]) for s in slopes], axis=1)
    dev = np.maximum(np.maximum(iv.up(s_hi - g_mid), iv.up(g_mid - s_lo)), 0.0)
    step = r * g_mid  # r_l G_l, floats (N, d, K, n, n)
    corners = a_mid[:, None] + np.einsum("cl,nlkij->nckij", signs, step)  # (N, 2^d, K, n, n)
    absolute = np.abs(a_mid) + np.sum(np.abs(step), axis=1)
    g = 1.1 * (d + 3) * U
    rem = iv.up(a_rad + np.sum(iv.up(r * iv.up(dev + g_rad)), axis=1) * (1.0 + g))
    rem = iv.up(rem + iv.up(absolute * g) + co.TINY)
    if symmetric:  # the norm bound reads the upper triangle: charge any asymmetry to R
        asym = np.abs(corners - np.swapaxes(corners, -1, -2)).max(axis=1)
        rem = iv.up(np.maximum(rem, np.swapaxes(rem, -1, -2)) + asym)
    with np.errstate(invalid="ignore", over="ignore"):
        top = co.point_norm_upper(corners, symmetric=symmetric).max(axis=1)  # (N, K)
        out = iv.up(top + co.radius_norm_upper(rem))
    return np.where(np.isnan(out), np.inf, out)


__all__ = ["CORNER_RADIUS", "TOP_VERTICES", "corner_bound"]
