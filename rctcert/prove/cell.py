"""Certified bounds of λ_min(M) and λ_max(M) over q-cells: "second-order Taylor, exact corners".

For a cell ``c ± r`` in the joints M depends on (proof.md), Taylor's theorem with the
Lagrange remainder gives, entry by entry,

    M(c + δ) = M(c) + Σ_k δ_k ∂_k M(c) + E(δ),    E(δ) ∈ S ± R  (entrywise)

with the Hessian enclosed over the whole cell by interval evaluation (S = 0 and
R = ½ Σ_kl r_k r_l |∂²_kl M| in the plain form; the diagonal terms δ_k² ≥ 0 keep the sign
of the curvature, so S ≠ 0 and R is smaller, see :meth:`CellBounder.remainder`). S joins
the affine part; R is what remains to bound. The remainder goes
into the energy norm of the centre: for any invertible T (here ≈ M(c)^{-1/2}, computed in
floating point), ``|TᵀET| ≤ |T|ᵀR|T|`` gives ``TᵀET ⪯ ρ' I`` with ``ρ' ≥ ρ(|T|ᵀR|T|)``,
and ``TᵀM(c)T ⪰ γ I`` (certified) turns it into ``−ρ M(c) ⪯ E ⪯ ρ M(c)``, ρ = ρ'/γ. Hence

    M(q) ⪰ (1 − ρ) M(c) + Σ_k δ_k ∂_k M(c) + S,

affine in δ. λ_min of an affine matrix function is concave, so its minimum over the cell
is at one of the 2^d corners, where each corner matrix is enclosed with outward rounding
and its eigenvalue bound certified (:mod:`rctcert.prove.eig`). For λ_max the absolute
form ``M(q) ⪯ M(c) + Σ_k δ_k ∂_k M(c) + S + ρ(R) I`` (Weyl; λ_max convex, so corners again)
is tighter than the energy form: ‖M‖ is set by the large eigenvalues, where ρ's
relative scale of the smallest one only hurts. Each bound kept is the better of this and
the eigenvalue bound of the interval hull of M over the cell (both are sound).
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


@dataclass(frozen=True)
class CellBounds:
    """Bounds over a batch of N cells (kg·m²).

    Attributes:
        lam_min: Certified lower bound of λ_min(M(q)) over each cell.
        lam_max: Certified upper bound of λ_max(M(q)) over each cell.
        centre_min: λ_min(M) at each cell's centre, floating point (a value reached at a
            real point, not a bound).
        centre_max: λ_max(M) at each cell's centre, floating point.
        rho: The energy-norm remainder ρ of each cell (inf where not certified).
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
            rho, tmat = self._energy_rho(m0_lo, m0_hi, e_rad)
            # Split heuristic for σ: each joint's share in the energy norm of the centre
            # where the Taylor bound works (ρ < 1); the widest joint where it does not.
            at = np.abs(tmat)
            energy = np.linalg.norm(np.einsum("nji,nkjl,nlm->nkim", at, parts, at), axis=(-1, -2))
            share = np.where((rho < 1)[:, None], energy, radius)
            finite = np.isfinite(rho)
            scale = iv.down(1.0 - np.where(finite, rho, 0.0))  # ≤ 1 − ρ, and M(c) ⪰ 0
            mids, rad = self._corners(scale, m0_lo, m0_hi, g_lo, g_hi, radius, e_mid)
            corner = iv.down(lambda_min_point(mids).min(axis=1) - rad)
            lam_min = np.where(finite, corner, -np.inf)
            lam_min = np.maximum(lam_min, lambda_min_lower(hull_lo, hull_hi))
        lam_max = np.full(size, np.inf)
        if upper:
            # Weyl with the absolute remainder, M ⪯ L(δ) + ρ(R) I: measured tighter than
            # the energy form (1 + ρ)M(c) on every cell tried (ur5, panda, 0.01-0.2 rad).
            mids, rad = self._corners(np.ones(size), m0_lo, m0_hi, g_lo, g_hi, radius, e_mid)
            corner = -lambda_min_point(-mids).min(axis=1)  # max over corners of λ_max
            lam_max = iv.up(iv.up(corner + rad) + perron_upper(e_rad))
            lam_max = np.minimum(lam_max, lambda_max_upper(hull_lo, hull_hi))
        return CellBounds(lam_min=lam_min, lam_max=lam_max, centre_min=w[:, 0],
                          centre_max=w[:, -1], rho=rho, split=share)

    def _corners(self, scale: np.ndarray, m0_lo: np.ndarray, m0_hi: np.ndarray,
                 g_lo: np.ndarray, g_hi: np.ndarray, radius: np.ndarray, shift: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
        """Corners ``a·M(c) + Σ_k s_k r_k ∂_k M(c) + S`` as float midpoints and one radius.

        Returns ``mids`` (N, 2^d, n, n) and ``rad`` (N,) such that every corner matrix, for
        every M(c), ∂_k M(c) in their enclosures, is within spectral distance ``rad`` of its
        midpoint. The radius is corner-independent: the enclosures' radii, plus the
        rounding of the float products and sums (any order: γ_{d+3} of the absolute
        terms, Higham §3.1), all rounded up. ``S`` (N, n, n) is a float matrix (the
        remainder's midpoint), added exactly up to that rounding.
        """
        d = self.d
        m0_mid, m0_rad = iv.mid_rad(m0_lo, m0_hi)
        g_mid, g_rad = iv.mid_rad(g_lo, g_hi)
        rg = radius[:, :, None, None] * g_mid  # (N, d, n, n)
        am = scale[:, None, None] * m0_mid
        mids = (am + shift)[:, None] + np.einsum("cd,ndij->ncij", self._signs, rg)
        gamma = (d + 4) * U / (1 - (d + 4) * U) * 1.01
        absolute = iv.up(iv.up(np.abs(am) + np.abs(shift))
                         + iv.up(np.abs(rg).sum(axis=1) * (1 + 2 * d * U)))
        spread = iv.up(iv.up(radius[:, :, None, None] * g_rad).sum(axis=1) * (1 + 2 * d * U))
        rad = iv.up(iv.up(np.abs(scale)[:, None, None] * m0_rad) + spread)
        rad = iv.up(rad + iv.up(gamma * absolute))
        return mids, row_sum_upper(rad)

    @staticmethod
    def _energy_rho(m0_lo: np.ndarray, m0_hi: np.ndarray, rem: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray]:
        """ρ with −ρ M(c) ⪯ E − S ⪯ ρ M(c) for |E − S| ≤ rem, certified (inf if not), and T."""
        w, v = np.linalg.eigh(0.5 * (m0_lo + m0_hi))
        ok = w[:, 0] > 0
        inv_sqrt = np.where(ok[:, None], 1.0 / np.sqrt(np.where(ok[:, None], w, 1.0)), 1.0)
        tmat = (v * inv_sqrt[:, None, :]) @ np.swapaxes(v, -1, -2)  # any invertible T is fine
        tt = np.swapaxes(tmat, -1, -2)
        gamma = lambda_min_lower(*iv.matmul(*iv.matmul(tt, tt, m0_lo, m0_hi), tmat, tmat))
        at = np.abs(tmat)
        _, p_hi = iv.matmul(*iv.matmul(at.swapaxes(-1, -2), at.swapaxes(-1, -2), rem, rem),
                            at, at)
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(gamma > 0, iv.up(perron_upper(p_hi) / gamma), np.inf), tmat
