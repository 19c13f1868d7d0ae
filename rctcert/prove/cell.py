"""Certified bounds of λ_min(M) and λ_max(M) over q-cells.

Where M's graph reaches every active joint through cos and sin of q and 2q (a CRBA
does), :class:`CellBounder` bounds a cell by trigonometric lifting
(:mod:`rctcert.prove.lift`: M multi-affine in per-joint features, eigenvalues at the
vertices of polytopes around the arcs), which needs no Taylor remainder: on ur5 it
certifies 0.96 of the centre's λ_min on 0.4 rad cells where the Taylor form below gives
−150x, and it proved σ over the full torus to 5 % in 99 s where the Taylor form had not
made it positive after 396 000 cells. Otherwise (``lift=False``, or a graph that is not
multi-affine in the features), "second-order Taylor, exact corners":

For a cell ``c ± r`` in the joints M depends on (proof.md), Taylor's theorem with the
Lagrange remainder gives, entry by entry,

    M(c + δ) = M(c) + Σ_k δ_k ∂_k M(c) + E(δ),    E(δ) ∈ S ± R  (entrywise)

with the Hessian enclosed over the whole cell by interval evaluation (S = 0 and
R = ½ Σ_kl r_k r_l |∂²_kl M| in the plain form; the diagonal terms δ_k² ≥ 0 keep the sign
of the curvature, so S ≠ 0 and R is smaller, see :meth:`CellBounder.remainder`). S joins
the affine part; R is what remains to bound.

The affine model and the remainder become certified eigenvalue bounds at the cell's
2^d corners (:mod:`rctcert.prove.corners`): for λ_min by a directional Gershgorin bound
in the eigenbasis of M(c); for λ_max by Weyl,
``M(q) ⪯ M(c) + Σ_k δ_k ∂_k M(c) + S + ρ(R) I`` (the directional form is ~3x smaller in
ur5's largest direction, but moving the model into the eigenbasis cost 2.6x per cell for
a 1 % tighter bound at 0.1 rad: ur5's ‖M‖ fell from 5 % to 10.6 % after 60 s).

Each bound kept is the better of this and the eigenvalue bound of the interval hull of
M over the cell (both are sound).
M, R, the bounds: kg·m²; q, r: rad (or m for prismatic joints).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rctcert.bounds.vertices import sign_patterns
from rctcert.prove import intervals as iv
from rctcert.prove.corners import corners, lambda_min_corners, lambda_min_joint_corners, rotate
from rctcert.prove.eig import lambda_max_upper, lambda_min_lower, lambda_min_point, perron_upper
from rctcert.prove.interpreter import IntervalFunction
from rctcert.prove.lift import LiftBounder, lift_function
from rctcert.prove.model import MassModel, unpack_upper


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
        lift: Bound by trigonometric lifting (:mod:`rctcert.prove.lift`) where the
            model's graph allows it (a CRBA does), instead of the Taylor form here.

    """

    def __init__(self, model: MassModel, *, lift: bool = True):
        self.model = model
        lifted = lift_function(model.function()) if lift else None
        self._lift = (None if lifted is None else
                      LiftBounder(lifted, model.active, model.revolute))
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
        if self._lift is not None:
            return self._lifted(centre, radius, lower, upper)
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
            rot = rotate((m0_lo, m0_hi), (g_lo, g_hi), e_mid, e_rad)
            lam_min, rho = lambda_min_corners(rot, self._signs, radius)
            joint = lambda_min_joint_corners((m0_lo, m0_hi), (g_lo, g_hi), e_mid, e_rad,
                                             self._signs, radius)
            lam_min = np.maximum(np.maximum(lam_min, joint), lambda_min_lower(hull_lo, hull_hi))
            # Split heuristic for σ: each joint's share of the remainder in the centre's
            # energy norm where the bound works (ρ < 1); the widest joint where it does not.
            scale = np.abs(rot.vecs) / np.sqrt(rot.w)[:, None, :]  # |V| Λ^{-1/2}
            energy = np.linalg.norm(np.swapaxes(scale, -1, -2)[:, None] @ parts
                                    @ scale[:, None], axis=(-1, -2))
            share = np.where((rho < 1)[:, None], energy, radius)
        lam_max = np.full(size, np.inf)
        if upper:
            mids, rad = corners(self._signs, (m0_lo, m0_hi), (g_lo, g_hi), radius,
                                (e_mid, e_mid))
            weyl = iv.up(iv.up(-lambda_min_point(-mids).min(axis=1) + rad)
                         + perron_upper(e_rad))
            lam_max = np.minimum(weyl, lambda_max_upper(hull_lo, hull_hi))
        return CellBounds(lam_min=lam_min, lam_max=lam_max, centre_min=w[:, 0],
                          centre_max=w[:, -1], rho=rho, split=share)

    def _lifted(self, centre: np.ndarray, radius: np.ndarray, lower: bool, upper: bool
                ) -> CellBounds:
        """The bounds by trigonometric lifting; the centres' eigenvalues in floating point."""
        assert self._lift is not None
        lam_min, lam_max, split = self._lift(centre, radius, lower=lower, upper=upper)
        (m0_lo, m0_hi), _ = self._value.points(self._full(centre))
        w = np.linalg.eigvalsh(unpack_upper(0.5 * m0_lo + 0.5 * m0_hi, self.model.n))
        return CellBounds(lam_min=lam_min, lam_max=lam_max, centre_min=w[:, 0],
                          centre_max=w[:, -1], rho=np.full(len(centre), np.inf), split=split)
