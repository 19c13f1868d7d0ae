"""Certified bounds of λ_min(M) and λ_max(M) over q-cells: "second-order Taylor, exact corners".

For a cell ``c ± r`` in the joints M depends on (proof.md), Taylor's theorem with the
Lagrange remainder gives, entry by entry,

    M(c + δ) = M(c) + Σ_k δ_k ∂_k M(c) + E(δ),    |E_ij| ≤ R_ij = ½ Σ_kl r_k r_l |∂²_kl M_ij|_cell

with the Hessian enclosed over the whole cell by interval evaluation. The remainder goes
into the energy norm of the centre: for any invertible T (here ≈ M(c)^{-1/2}, computed in
floating point), ``|TᵀET| ≤ |T|ᵀR|T|`` gives ``TᵀET ⪯ ρ' I`` with ``ρ' ≥ ρ(|T|ᵀR|T|)``,
and ``TᵀM(c)T ⪰ γ I`` (certified) turns it into ``−ρ M(c) ⪯ E ⪯ ρ M(c)``, ρ = ρ'/γ. Hence

    M(q) ⪰ (1 − ρ) M(c) + Σ_k δ_k ∂_k M(c),

affine in δ. λ_min of an affine matrix function is concave, so its minimum over the cell
is at one of the 2^d corners, where each corner matrix is enclosed with outward rounding
and its eigenvalue bound certified (:mod:`rctcert.prove.eig`). For λ_max the absolute
form ``M(q) ⪯ M(c) + Σ_k δ_k ∂_k M(c) + ρ(R) I`` (Weyl; λ_max convex, so corners again)
is tighter than the energy form: ‖M‖ is set by the large eigenvalues, where ρ's
relative scale of the smallest one only hurts. Each bound kept is the better of this and
the eigenvalue bound of the interval hull of M over the cell (both are sound).
M, R, the bounds: kg·m²; q, r: rad (or m for prismatic joints).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rctcert.prove import intervals as iv
from rctcert.prove.eig import lambda_max_upper, lambda_min_lower, perron_upper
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

    """

    lam_min: np.ndarray
    lam_max: np.ndarray
    centre_min: np.ndarray
    centre_max: np.ndarray
    rho: np.ndarray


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

    def remainder(self, lo: np.ndarray, hi: np.ndarray, radius: np.ndarray) -> np.ndarray:
        """R (N, n, n): entrywise bound of the second-order Taylor remainder over cells."""
        n, d, size = self.model.n, self.d, lo.shape[0]
        t = n * (n + 1) // 2
        [(h_lo, h_hi)] = self._hessian((self._full(lo), self._full(hi)))
        # column-major (t·d, d): [l][e·d + k] -> (N, t, k, l)
        mag = iv.mag(h_lo, h_hi).reshape(size, d, t, d).transpose(0, 2, 3, 1)
        mag = np.minimum(mag, np.swapaxes(mag, -1, -2))  # both enclose ∂²_kl = ∂²_lk
        acc = np.zeros((size, t))
        for k in range(d):
            for m in range(d):
                w = iv.up(radius[:, k] * radius[:, m])
                acc = iv.up(acc + iv.up(w[:, None] * mag[:, :, k, m]))
        return unpack_upper(0.5 * acc, n)  # halving is exact

    def __call__(self, centre: np.ndarray, radius: np.ndarray) -> CellBounds:
        """Bounds over the cells ``centre ± radius``, both (N, d) in the active joints."""
        centre, radius = np.atleast_2d(centre), np.atleast_2d(radius)
        n, d, size = self.model.n, self.d, centre.shape[0]
        lo, hi = iv.down(centre - radius), iv.up(centre + radius)  # covers the real cell
        (m0_lo, m0_hi), (g_lo, g_hi) = self._value.points(self._full(centre))
        (mb_lo, mb_hi), _ = self._value((self._full(lo), self._full(hi)))
        m0_lo, m0_hi = unpack_upper(m0_lo, n), unpack_upper(m0_hi, n)
        t = n * (n + 1) // 2
        g_lo = unpack_upper(g_lo.reshape(size, d, t), n)  # (N, d, n, n)
        g_hi = unpack_upper(g_hi.reshape(size, d, t), n)
        rem = self.remainder(lo, hi, radius)

        mid = 0.5 * (m0_lo + m0_hi)
        w, v = np.linalg.eigh(mid)
        ok = w[:, 0] > 0
        inv_sqrt = np.where(ok[:, None], 1.0 / np.sqrt(np.where(ok[:, None], w, 1.0)), 1.0)
        tmat = (v * inv_sqrt[:, None, :]) @ np.swapaxes(v, -1, -2)  # any invertible T is fine
        tt = np.swapaxes(tmat, -1, -2)
        c_lo, c_hi = iv.matmul(*iv.matmul(tt, tt, m0_lo, m0_hi), tmat, tmat)
        gamma = lambda_min_lower(c_lo, c_hi)
        at = np.abs(tmat)
        _, p_hi = iv.matmul(*iv.matmul(at.swapaxes(-1, -2), at.swapaxes(-1, -2), rem, rem),
                            at, at)
        rho_t = perron_upper(p_hi)
        with np.errstate(divide="ignore", invalid="ignore"):
            rho = np.where(gamma > 0, iv.up(rho_t / gamma), np.inf)

        # Corner matrices (1 ∓ ρ)M(c) + Σ_k s_k r_k ∂_k M(c), as interval matrices.
        step = self._signs[None, :, :] * radius[:, None, :]  # (N, 2^d, d), exact
        s_lo, s_hi = step[..., None, None], step[..., None, None]
        lin_lo = np.zeros((size, len(self._signs), n, n))
        lin_hi = lin_lo.copy()
        for k in range(d):
            p_lo, p_hi = iv.mul(s_lo[:, :, k], s_hi[:, :, k], g_lo[:, None, k], g_hi[:, None, k])
            lin_lo, lin_hi = iv.add(lin_lo, lin_hi, p_lo, p_hi)
        finite = np.isfinite(rho)
        r_safe = np.where(finite, rho, 0.0)[:, None, None, None]
        a_lo, a_hi = iv.down(1.0 - r_safe), iv.up(1.0 - r_safe)
        k_lo, k_hi = iv.add(*iv.mul(a_lo, a_hi, m0_lo[:, None], m0_hi[:, None]), lin_lo, lin_hi)
        lam_min = np.where(finite, lambda_min_lower(k_lo, k_hi).min(axis=1), -np.inf)
        # λ_max by Weyl with the absolute remainder, M ⪯ L(δ) + ρ(R) I: measured tighter
        # than the energy form (1 + ρ)M(c) on every cell tried (ur5, panda, 0.01-0.2 rad).
        lin_max = lambda_max_upper(*iv.add(m0_lo[:, None], m0_hi[:, None], lin_lo, lin_hi))
        lam_max = iv.up(lin_max.max(axis=1) + perron_upper(rem))
        lam_min = np.maximum(lam_min, lambda_min_lower(unpack_upper(mb_lo, n),
                                                       unpack_upper(mb_hi, n)))
        lam_max = np.minimum(lam_max, lambda_max_upper(unpack_upper(mb_lo, n),
                                                       unpack_upper(mb_hi, n)))
        return CellBounds(lam_min=lam_min, lam_max=lam_max, centre_min=w[:, 0],
                          centre_max=w[:, -1], rho=rho)
