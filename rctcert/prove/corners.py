"""Certified λ_min of an affine matrix model over a box, at its corners.

The per-cell model of :mod:`rctcert.prove.cell` is ``M(c + δ) = L(δ) + E`` with
``L(δ) = M₀ + Σ_k δ_k G_k + S`` affine in δ ∈ [−r, r] and ``|E − S| ≤ R`` entrywise
(M₀, G_k enclosed as intervals; S, R floats).

**Directional Gershgorin.** In the eigenvector basis V of M₀ (floating point; any
invertible V will do), ``X = Vᵀ(E − S)V`` has ``|X| ≤ Q = |V|ᵀR|V|``, and for any v > 0
scaled diagonal dominance gives ``X ⪰ −D``, ``D = diag((Qv)_i / v_i)``. So

    VᵀMV  ⪰  N(δ) = VᵀL(δ)V − D,

affine in δ, and ``λ_min(M) ≥ min_y yᵀN(δ)y / yᵀVᵀVy`` is a minimum of affine functions
of δ, hence concave: its minimum over the box is at one of the 2^d corners, where N is
enclosed with outward rounding, its λ_min certified (:mod:`rctcert.prove.eig`) and
divided by the certified extreme eigenvalue of VᵀV (≈ 1). The weights
``v_i = λ_i^{-α}`` decide where the remainder is charged: ``D_ss = Σ_j Q_sj (λ_s/λ_j)^α``
in the smallest direction barely sees the remainders of the large directions (an
isotropic energy-norm bound −ρM₀ charged them to σ: 0.65 of the centre's λ_min
certified at 0.2 rad on ur5, against 0.85 here).

**Joint coordinates.** :func:`lambda_min_joint_corners` takes the same diagonal bound
without the change of basis, where a remainder concentrated in a few joints' entries
stays with them; the cell keeps the better of the two.

:func:`corners` also serves the λ_max bound of the cell (Weyl form).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rctcert.prove import intervals as iv
from rctcert.prove.eig import U, lambda_max_upper, lambda_min_lower, lambda_min_point, row_sum_upper

JOINT_ALPHAS = (0.25, 0.5, 0.75)
"""Exponents of the joint-coordinate weights ``w_i = M₀_ii^{-α}`` (all certified, the best
bound kept)."""
ALPHAS = (0.5, 1.0)
"""Exponents tried for the Gershgorin weights (both certified, the better bound kept;
choosing one by a float prediction at the centre lost panda's median certified fraction
of λ_min from 0.85 to 0.60 at 0.05 rad)."""


def corners(signs: np.ndarray, m0: iv.Pair, g: iv.Pair, radius: np.ndarray, shift: iv.Pair
            ) -> tuple[np.ndarray, np.ndarray]:
    """Corner matrices ``M₀ + Σ_k s_k r_k G_k + S`` as float midpoints and one radius.

    Args:
        signs: (2^d, d) the ±1 corners.
        m0: Interval (N, n, n).
        g: Interval (N, d, n, n).
        radius: (N, d) the box half-widths r (exact floats).
        shift: Interval (N, n, n).

    Returns:
        ``mids`` (N, 2^d, n, n) and ``rad`` (N,) such that every corner matrix, for
        every choice inside the enclosures, is within spectral distance ``rad`` of its
        midpoint. The radius is corner-independent: the enclosures' radii, plus the
        rounding of the float products and sums (any order: γ_{d+3} of the absolute
        terms, Higham §3.1), all rounded up.

    """
    d = radius.shape[1]
    m0_mid, m0_rad = iv.mid_rad(*m0)
    s_mid, s_rad = iv.mid_rad(*shift)
    g_mid, g_rad = iv.mid_rad(*g)
    rg = radius[:, :, None, None] * g_mid  # (N, d, n, n)
    mids = (m0_mid + s_mid)[:, None] + np.einsum("cd,ndij->ncij", signs, rg)
    gamma = (d + 4) * U / (1 - (d + 4) * U) * 1.01
    absolute = iv.up(iv.up(np.abs(m0_mid) + np.abs(s_mid))
                     + iv.up(np.abs(rg).sum(axis=1) * (1 + 2 * d * U)))
    spread = iv.up(iv.up(radius[:, :, None, None] * g_rad).sum(axis=1) * (1 + 2 * d * U))
    rad = iv.up(iv.up(m0_rad + s_rad) + spread)
    rad = iv.up(rad + iv.up(gamma * absolute))
    return mids, row_sum_upper(rad)


@dataclass(frozen=True)
class Rotated:
    """The cell model in the eigenbasis V of M₀'s midpoint (all enclosures rigorous).

    Attributes:
        w: (N, n) eigenvalues of M₀'s midpoint, ascending (floats; 1 where not PD).
        vecs: (N, n, n) the eigenvectors V (floats, columns).
        ok: (N,) M₀'s midpoint is positive definite and VᵀV certified invertible.
        m0: VᵀM₀V, interval. g: VᵀG_kV, interval (N, d, n, n). s: VᵀSV, interval.
        q: (N, n, n) upper bound of |V|ᵀR|V|.
        gram_min, gram_max: (N,) certified extreme eigenvalues of VᵀV.

    """

    w: np.ndarray
    vecs: np.ndarray
    ok: np.ndarray
    m0: iv.Pair
    g: iv.Pair
    s: iv.Pair
    q: np.ndarray
    gram_min: np.ndarray
    gram_max: np.ndarray


def rotate(m0: iv.Pair, g: iv.Pair, s: np.ndarray, r: np.ndarray) -> Rotated:
    """Express the cell model (M₀, G_k intervals; S, R floats) in M₀'s eigenbasis."""
    w, vecs = np.linalg.eigh(0.5 * m0[0] + 0.5 * m0[1])
    ok = w[:, 0] > 0
    vt = np.swapaxes(vecs, -1, -2)

    def congruence(lo: np.ndarray, hi: np.ndarray) -> iv.Pair:  # Vᵀ[A]V, outward rounded
        left = vt if lo.ndim == 3 else vt[:, None]
        right = vecs if lo.ndim == 3 else vecs[:, None]
        return iv.matmul(*iv.matmul(left, left, lo, hi), right, right)

    av = np.abs(vecs)
    _, q_hi = iv.matmul(*iv.matmul(av.swapaxes(-1, -2), av.swapaxes(-1, -2), r, r), av, av)
    gram = iv.matmul(vt, vt, vecs, vecs)
    gram_min, gram_max = lambda_min_lower(*gram), lambda_max_upper(*gram)
    return Rotated(w=np.where(ok[:, None], w, 1.0), vecs=vecs, ok=ok & (gram_min > 0),
                   m0=congruence(*m0), g=congruence(*g), s=congruence(s, s), q=q_hi,
                   gram_min=gram_min, gram_max=gram_max)


def lambda_min_corners(rot: Rotated, signs: np.ndarray, radius: np.ndarray
                       ) -> tuple[np.ndarray, np.ndarray]:
    """Certified lower bound (N,) of λ_min over the box, and the charge D_ss/λ_s.

    The relative charge in the smallest direction is a float, for the search only.
    """
    n = rot.w.shape[1]
    best, loss = np.full(len(rot.w), -np.inf), np.full(len(rot.w), np.inf)
    for alpha in ALPHAS:
        v = rot.w ** -alpha
        dd = diagonal_charge(rot.q, v)
        diag = np.eye(n) * dd[:, None, :]
        mids, rad = corners(signs, rot.m0, rot.g, radius, iv.sub(*rot.s, diag, diag))
        t = iv.down(lambda_min_point(mids).min(axis=1) - rad)
        with np.errstate(divide="ignore", invalid="ignore"):
            bound = np.where(t >= 0, iv.down(t / rot.gram_max), iv.down(t / rot.gram_min))
        best = np.maximum(best, np.where(rot.ok, bound, -np.inf))
        loss = np.minimum(loss, dd[:, 0] / rot.w[:, 0])
    return best, loss


def lambda_min_joint_corners(m0: iv.Pair, g: iv.Pair, s: np.ndarray, r: np.ndarray,
                             signs: np.ndarray, radius: np.ndarray) -> np.ndarray:
    """Certified lower bound (N,) of λ_min over the box, the remainder charged per joint.

    The same corners as :func:`lambda_min_corners` with the remainder's diagonal bound
    taken in the joint coordinates instead of the eigenbasis: for any w > 0,
    ``[−R, R] ⪰ −D``, ``D = diag((Rw)_i / w_i)`` (scaled diagonal dominance), so
    ``M ⪰ L(δ) − D`` with no change of basis at all. A remainder concentrated in a few
    entries, as the Hessian of ur5's base row ∂²M₁₁ is (6 kg·m² against a σ of 0.016),
    stays where it is: rotated into the eigenbasis, ``|V|ᵀR|V|`` spreads it over every
    direction that has a share of joint 1 (at q₂ = 1.4 rad, 0.2 rad cells, the
    eigenbasis charge was 1.2 kg·m² on a 0.71 kg·m² direction, and σ's bound −0.72).
    Weights ``w_i = M₀_ii^{-α}`` (M₀'s midpoint; any positive w is sound), α in
    :data:`JOINT_ALPHAS`, the best bound kept.
    """
    n = r.shape[-1]
    best = np.full(r.shape[0], -np.inf)
    diag_m0 = np.diagonal(0.5 * m0[0] + 0.5 * m0[1], axis1=-2, axis2=-1)
    ok = (diag_m0 > 0).all(axis=-1) & np.isfinite(r).all(axis=(-1, -2))
    diag_m0 = np.where(ok[:, None], diag_m0, 1.0)
    for alpha in JOINT_ALPHAS:
        w = diag_m0 ** -alpha
        dd = diagonal_charge(r, w)
        diag = np.eye(n) * dd[:, None, :]
        mids, rad = corners(signs, m0, g, radius, iv.sub(s, s, diag, diag))
        bound = iv.down(lambda_min_point(mids).min(axis=1) - rad)
        best = np.maximum(best, np.where(ok, bound, -np.inf))
    return best


def diagonal_charge(r: np.ndarray, w: np.ndarray) -> np.ndarray:
    """``D_i ≥ (R w)_i / w_i``, rounded up: ``[−R, R] ⪰ −diag(D)`` for any w > 0.

    Scaled diagonal dominance: ``W(diag(D) − X)W`` with ``|X| ≤ R``, W = diag(w), has
    diagonal ``w_i²(D_i − X_ii) ≥ Σ_{j≠i} R_ij w_i w_j``, its off-diagonal row sum.
    ``r`` (N, n, n) ≥ 0, ``w`` (N, n) > 0.
    """
    return iv.up(matvec_up(r, w) / w)


def matvec_up(p: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Upper bound of P v for nonnegative P (N, n, n) and v (N, n)."""
    s = iv.up(p[..., 0] * v[:, None, 0])
    for j in range(1, p.shape[-1]):
        s = iv.up(s + iv.up(p[..., j] * v[:, None, j]))
    return s
