"""Certified bounds of λ_min(M) and λ_max(M) over q-cells: "second-order Taylor, exact corners".

For a cell ``c ± r`` in the joints M depends on (proof.md), Taylor's theorem with the
Lagrange remainder gives, entry by entry,

    M(c + δ) = M(c) + Σ_k δ_k ∂_k M(c) + E(δ),    E(δ) ∈ S ± R  (entrywise)

with the Hessian enclosed over the whole cell by interval evaluation (S = 0 and
R = ½ Σ_kl r_k r_l |∂²_kl M| in the plain form; the diagonal terms δ_k² ≥ 0 keep the sign
of the curvature, so S ≠ 0 and R is smaller, see :meth:`CellBounder.remainder`). S joins
the affine part; R is what remains to bound.

**λ_min.** In the eigenvector basis V of M(c) (floating point, any invertible V will do),
``X = Vᵀ(E − S)V`` has ``|X| ≤ Q = |V|ᵀR|V|``, and for any v > 0 the scaled
Gershgorin argument gives ``X ⪰ −D``, ``D = diag((Qv)_i / v_i)``. With ``v_i = λ_i^{-α}``
the subtraction in the smallest direction, ``D_ss = Σ_j Q_sj (λ_s/λ_j)^α``, barely sees
the large, slowly relevant remainders of the shoulder entries (an isotropic energy-norm
bound −ρM(c) charged them to σ too: 0.65 of the centre's λ_min certified at 0.2 rad on
ur5, against 0.85 here). Hence, exactly,

    VᵀM(q)V ⪰ N(δ) = Vᵀ(M(c) + Σ_k δ_k ∂_k M(c) + S)V − D,

affine in δ, and ``λ_min(M) ≥ min_y yᵀN(δ)y / yᵀVᵀVy``, a minimum of affine functions of
δ, so concave: its minimum over the cell is at one of the 2^d corners. There N is
enclosed with outward rounding, its λ_min certified (:mod:`rctcert.prove.eig`) and divided
by the certified extreme eigenvalue of VᵀV (≈ 1). α = ½ and α = 1 are both certified
and the better bound kept.

**λ_max.** The absolute form ``M(q) ⪯ M(c) + Σ_k δ_k ∂_k M(c) + S + ρ(R) I`` (Weyl;
λ_max is convex, so corners again): ‖M‖ is set by the large eigenvalues, where a
relative scale only hurts.

Each bound kept is the better of this and the eigenvalue bound of the interval hull of
M over the cell (both are sound).
M, R, the bounds: kg·m²; q, r: rad (or m for prismatic joints).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rctcert.prove import intervals as iv
from rctcert.prove.eig import (
    U,
    lambda_max_upper,
    lambda_min_lower,
    lambda_min_point,
    perron_upper,
    row_sum_upper,
)
from rctcert.prove.interpreter import IntervalFunction
from rctcert.prove.model import MassModel, unpack_upper
from rctcert.vertices import sign_patterns

ALPHAS = (0.5, 1.0)
"""Exponents tried for the Gershgorin weights v_i = λ_i^{-α} of the λ_min bound."""


@dataclass(frozen=True)
class CellBounds:
    """Bounds over a batch of N cells (kg·m²).

    Attributes:
        lam_min: Certified lower bound of λ_min(M(q)) over each cell.
        lam_max: Certified upper bound of λ_max(M(q)) over each cell.
        centre_min: λ_min(M) at each cell's centre, floating point (a value reached at a
            real point, not a bound).
        centre_max: λ_max(M) at each cell's centre, floating point.
        rho: The λ_min bound's relative loss in the smallest eigen-direction of the
            centre (floating point, for the search; inf where not computed).
        split: (N, d) each joint's share of the remainder (a heuristic for where to split).

    """

    lam_min: np.ndarray
    lam_max: np.ndarray
    centre_min: np.ndarray
    centre_max: np.ndarray
    rho: np.ndarray
    split: np.ndarray


class CellBounder:
    """Per-cell eigenvalue bounds of M over boxes in its active joints.

    Args:
        model: The CRBA model; cells live in ``model.active`` (the other joints do not
            enter M structurally and are held at 0).

    """

    def __init__(self, model: MassModel):
        self.model = model
        self.active = np.array(model.active, dtype=int)
        self.d = len(self.active)
        fns = model.taylor_functions()
        self._value = IntervalFunction(fns["value"])
        self._hessian = IntervalFunction(fns["hessian"])
        self._signs = sign_patterns(self.d)  # (2^d, d)

    def _full(self, x: np.ndarray) -> np.ndarray:
        out = np.zeros((x.shape[0], self.model.n))
        out[:, self.active] = x
        return out

    def remainder(self, lo: np.ndarray, hi: np.ndarray, radius: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Enclosure ``E_mid ± E_rad`` (N, n, n) of the Taylor remainder over the cells.

        ``E_ij = ½ Σ_k δ_k² ∂²_kk M_ij(ξ) + Σ_{k<l} δ_k δ_l ∂²_kl M_ij(ξ)`` with δ_k² ∈
        [0, r_k²] and δ_k δ_l ∈ [−r_k r_l, r_k r_l]: the diagonal terms keep the sign of
        the curvature (near a maximum of λ_max it is negative, which halves the radius),
        and the two enclosures of ∂²_kl = ∂²_lk are intersected. Also returns each joint's
        part (N, d, n, n), ``r_k Σ_l r_l |∂²_kl M|`` in floating point, for the splitting
        heuristic only.
        """
        n, d, size = self.model.n, self.d, lo.shape[0]
        t = n * (n + 1) // 2
        [(h_lo, h_hi)] = self._hessian((self._full(lo), self._full(hi)))
        # column-major (t·d, d): [l][e·d + k] -> (N, t, k, l)
        h_lo = h_lo.reshape(size, d, t, d).transpose(0, 2, 3, 1)
        h_hi = h_hi.reshape(size, d, t, d).transpose(0, 2, 3, 1)
        h_lo = np.maximum(h_lo, np.swapaxes(h_lo, -1, -2))
        h_hi = np.minimum(h_hi, np.swapaxes(h_hi, -1, -2))
        mag = iv.mag(h_lo, h_hi)
        e_lo, e_hi = np.zeros((size, t)), np.zeros((size, t))
        parts = np.zeros((size, d, t))
        for k in range(d):
            w = 0.5 * iv.up(radius[:, k] * radius[:, k])[:, None]  # ≥ ½ r_k², exact halving
            e_lo, e_hi = iv.add(e_lo, e_hi, iv.down(w * np.minimum(h_lo[:, :, k, k], 0.0)),
                                iv.up(w * np.maximum(h_hi[:, :, k, k], 0.0)))
            row = mag[:, :, k, k] * radius[:, k, None] ** 2
            for m in range(d):
                if m != k:
                    row = row + mag[:, :, k, m] * (radius[:, k] * radius[:, m])[:, None]
                if m > k:
                    w = iv.up(iv.up(radius[:, k] * radius[:, m])[:, None] * mag[:, :, k, m])
                    e_lo, e_hi = iv.add(e_lo, e_hi, -w, w)
            parts[:, k] = row
        e_mid, e_rad = iv.mid_rad(unpack_upper(e_lo, n), unpack_upper(e_hi, n))
        return e_mid, e_rad, unpack_upper(parts, n)

    def __call__(self, centre: np.ndarray, radius: np.ndarray, *, lower: bool = True,
                 upper: bool = True) -> CellBounds:
        """Bounds over the cells ``centre ± radius``, both (N, d) in the active joints.

        ``lower=False`` (``upper=False``) skips the λ_min (λ_max) bound, returned as −inf
        (+inf), for a search that needs only one of them.
        """
        centre, radius = np.atleast_2d(centre), np.atleast_2d(radius)
        n, d, size = self.model.n, self.d, centre.shape[0]
        lo, hi = iv.down(centre - radius), iv.up(centre + radius)  # covers the real cell
        (m0_lo, m0_hi), (g_lo, g_hi) = self._value.points(self._full(centre))
        (mb_lo, mb_hi), _ = self._value((self._full(lo), self._full(hi)))
        m0_lo, m0_hi = unpack_upper(m0_lo, n), unpack_upper(m0_hi, n)
        t = n * (n + 1) // 2
        g_lo = unpack_upper(g_lo.reshape(size, d, t), n)  # (N, d, n, n)
        g_hi = unpack_upper(g_hi.reshape(size, d, t), n)
        e_mid, e_rad, parts = self.remainder(lo, hi, radius)
        share = np.linalg.norm(parts, axis=(-1, -2))
        mid = 0.5 * (m0_lo + m0_hi)
        w = np.linalg.eigvalsh(mid)
        hull_lo, hull_hi = unpack_upper(mb_lo, n), unpack_upper(mb_hi, n)

        lam_min, rho = np.full(size, -np.inf), np.full(size, np.inf)
        if lower:
            lam_min, rho, share = self._lower(m0_lo, m0_hi, g_lo, g_hi, radius, e_mid, e_rad,
                                              parts)
            lam_min = np.maximum(lam_min, lambda_min_lower(hull_lo, hull_hi))
        lam_max = np.full(size, np.inf)
        if upper:
            # Weyl with the absolute remainder, M ⪯ L(δ) + ρ(R) I: measured tighter than
            # the energy form (1 + ρ)M(c) on every cell tried (ur5, panda, 0.01-0.2 rad).
            mids, rad = self._corners(m0_lo, m0_hi, g_lo, g_hi, radius, (e_mid, e_mid))
            corner = -lambda_min_point(-mids).min(axis=1)  # max over corners of λ_max
            lam_max = iv.up(iv.up(corner + rad) + perron_upper(e_rad))
            lam_max = np.minimum(lam_max, lambda_max_upper(hull_lo, hull_hi))
        return CellBounds(lam_min=lam_min, lam_max=lam_max, centre_min=w[:, 0],
                          centre_max=w[:, -1], rho=rho, split=share)

    def _corners(self, m0_lo: np.ndarray, m0_hi: np.ndarray, g_lo: np.ndarray,
                 g_hi: np.ndarray, radius: np.ndarray, shift: iv.Pair
                 ) -> tuple[np.ndarray, np.ndarray]:
        """Corners ``M₀ + Σ_k s_k r_k G_k + S`` as float midpoints and one radius.

        M₀, G_k (N, d, n, n) and S are interval matrices. Returns ``mids`` (N, 2^d, n, n)
        and ``rad`` (N,) such that every corner matrix, for every choice inside the
        enclosures, is within spectral distance ``rad`` of its midpoint. The radius is
        corner-independent: the enclosures' radii, plus the rounding of the float
        products and sums (any order: γ_{d+3} of the absolute terms, Higham §3.1), all
        rounded up.
        """
        d = self.d
        m0_mid, m0_rad = iv.mid_rad(m0_lo, m0_hi)
        s_mid, s_rad = iv.mid_rad(*shift)
        g_mid, g_rad = iv.mid_rad(g_lo, g_hi)
        rg = radius[:, :, None, None] * g_mid  # (N, d, n, n)
        mids = (m0_mid + s_mid)[:, None] + np.einsum("cd,ndij->ncij", self._signs, rg)
        gamma = (d + 4) * U / (1 - (d + 4) * U) * 1.01
        absolute = iv.up(iv.up(np.abs(m0_mid) + np.abs(s_mid))
                         + iv.up(np.abs(rg).sum(axis=1) * (1 + 2 * d * U)))
        spread = iv.up(iv.up(radius[:, :, None, None] * g_rad).sum(axis=1) * (1 + 2 * d * U))
        rad = iv.up(iv.up(m0_rad + s_rad) + spread)
        rad = iv.up(rad + iv.up(gamma * absolute))
        return mids, row_sum_upper(rad)

    def _lower(self, m0_lo: np.ndarray, m0_hi: np.ndarray, g_lo: np.ndarray,
               g_hi: np.ndarray, radius: np.ndarray, e_mid: np.ndarray, e_rad: np.ndarray,
               parts: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Certified λ_min lower bound (N,) by the directional Gershgorin form (module doc).

        Also returns, for the search only (floating point): the relative loss D_ss/λ_s in
        the smallest direction, and each joint's share of the remainder in the centre's
        energy norm (the widest joint where the loss is ≥ 1).
        """
        w, vecs = np.linalg.eigh(0.5 * m0_lo + 0.5 * m0_hi)
        ok = w[:, 0] > 0
        w = np.where(ok[:, None], w, 1.0)
        vt = np.swapaxes(vecs, -1, -2)

        def rotate(lo: np.ndarray, hi: np.ndarray) -> iv.Pair:  # Vᵀ[A]V, outward rounded
            left = vt if lo.ndim == 3 else vt[:, None]
            right = vecs if lo.ndim == 3 else vecs[:, None]
            return iv.matmul(*iv.matmul(left, left, lo, hi), right, right)

        a0 = rotate(m0_lo, m0_hi)
        ag = rotate(g_lo, g_hi)
        sv = rotate(e_mid, e_mid)
        av = np.abs(vecs)
        _, q_hi = iv.matmul(*iv.matmul(av.swapaxes(-1, -2), av.swapaxes(-1, -2), e_rad, e_rad),
                            av, av)
        gram = iv.matmul(vt, vt, vecs, vecs)
        g_min, g_max = lambda_min_lower(*gram), lambda_max_upper(*gram)
        # v_i = λ_i^{-α}: α = 1 charges the smallest direction least, α = ½ the large
        # ones less; both are certified and the better kept (choosing one by a float
        # prediction at the centre lost panda's median from 0.85 to 0.60 at 0.05 rad).
        n = w.shape[1]
        best = np.full(len(w), -np.inf)
        loss = np.full(len(w), np.inf)
        for alpha in ALPHAS:
            v = w ** -alpha
            dd = iv.up(_matvec_up(q_hi, v) / v)  # ≥ (Qv)_i / v_i
            diag = np.eye(n) * dd[:, None, :]
            mids, rad = self._corners(*a0, *ag, radius, iv.sub(*sv, diag, diag))
            t_n = iv.down(lambda_min_point(mids).min(axis=1) - rad)
            with np.errstate(divide="ignore", invalid="ignore"):
                bound = np.where(t_n >= 0, iv.down(t_n / g_max), iv.down(t_n / g_min))
            best = np.maximum(best, np.where(ok & (g_min > 0), bound, -np.inf))
            loss = np.minimum(loss, dd[:, 0] / w[:, 0])
        scale = av / np.sqrt(w)[:, None, :]  # |V| Λ^{-1/2}
        energy = np.linalg.norm(np.swapaxes(scale, -1, -2)[:, None] @ parts @ scale[:, None],
                                axis=(-1, -2))
        share = np.where((loss < 1)[:, None], energy, radius)
        return best, loss, share


def _matvec_up(p: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Upper bound of P v for nonnegative P (N, n, n) and v (N, n)."""
    s = iv.up(p[..., 0] * v[:, None, 0])
    for j in range(1, p.shape[-1]):
        s = iv.up(s + iv.up(p[..., j] * v[:, None, j]))
    return s
