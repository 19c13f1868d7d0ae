"""A tighter sound bound of the residual ‖w‖ = ‖M(θ)⁻¹ r‖ per configuration (issue 12).

The residual of eq. (11) (theory.md, "Closed loop") is ``w = M(θ)⁻¹ r`` with

    r = ΔM(θ) q̈_d + ΔC(θ, q, q̇) q̇_d + Δg(θ) + f + u,

ΔM = M(θ) − M_c, ΔC = C(θ) − C_c, Δg = g(θ) − g_c, the friction ``f`` (``|f_i| ≤ h_i =
F_v,i q̇_max,i + f_c,i``, a box) and the disturbance ``‖u‖ ≤ d``. The norm inequality
``‖M⁻¹‖ ‖r‖`` pairs the worst direction of M⁻¹ (the light wrist) with the largest torque
error (the heavy shoulder). This module keeps M⁻¹ and r together.

**Derivation** (fixed q; one payload position c at a time, as the engine enumerates them).
``M(θ) = Σ_k s_k M_k + m_p M_p`` with ``M_k, M_p ⪰ 0``, ``s_k ∈ [1−x, 1+x]``,
``m_p ∈ [m_lo, m_hi]``, so (Loewner) ``M_lo ⪯ M(θ) ⪯ M_hi`` with M_lo (M_hi) every
parameter at its lower (upper) end: ``M(θ) − M_lo = Σ (s_k − 1 + x) M_k + (m_p − m_lo) M_p``
is a non-negative combination of PSD matrices. Take any reference ``R ≻ 0`` (below: scales
``1 − x²``, the harmonic mean of the scale range, and a payload mass chosen per q), its
Cholesky factor ``R = L Lᵀ``, and ``E = M − R``. Then, exactly,

    M⁻¹ = R⁻¹ − M⁻¹ E R⁻¹                                                   (i)

(multiply by M on the left: ``I = M R⁻¹ − E R⁻¹``). With ``Ẽ = L⁻¹ E L⁻ᵀ``,
``M = L(I + Ẽ)Lᵀ`` and ``M⁻¹ E R⁻¹ = L⁻ᵀ (I + Ẽ)⁻¹ Ẽ L⁻¹``. The eigenvalues of ``I + Ẽ =
L⁻¹ M L⁻ᵀ`` lie in ``[λ_lo, λ_hi]``, ``λ_lo = λmin(L⁻¹ M_lo L⁻ᵀ)``, ``λ_hi = λmax(L⁻¹ M_hi
L⁻ᵀ)`` (congruence keeps the Loewner order), so the symmetric ``(I + Ẽ)⁻¹ Ẽ = I − (I +
Ẽ)⁻¹`` has its eigenvalues ``1 − 1/μ``, μ ∈ [λ_lo, λ_hi], and norm at most

    η = max(|1 − 1/λ_lo|, |1 − 1/λ_hi|)   (< 1, as 1 − 1/μ is increasing in μ).   (ii)

Applying (i) to r and the triangle inequality, with ``‖L⁻ᵀ‖ = λmin(R)^-½``:

    ‖w‖ ≤ ‖R⁻¹ r‖ + ‖L⁻ᵀ‖ ‖(I + Ẽ)⁻¹Ẽ‖ ‖L⁻¹ r‖ ≤ ‖R⁻¹ r‖ + η λmin(R)^-½ ‖L⁻¹ r‖.    (iii)

Both terms are norms of a *fixed* matrix A (R⁻¹ or L⁻¹) times r, bounded over the sets
term by term: ``sup ‖A r‖ ≤ sup‖A(ΔM q̈_d + Δg)‖ + sup‖A ΔC q̇_d‖ + sup‖A f‖ + ‖A‖ d``:

* ``A(ΔM(θ) q̈_d + Δg(θ))`` is affine in θ for fixed q̈_d and affine in q̈_d for fixed θ, so
  its norm (convex in each) is largest at a vertex of the product of the two boxes: exact
  enumeration (every q̈_d vertex, both signs, times every parameter vertex) within the
  vector budget; else ``sup‖AΔM q̈_d‖ + sup‖AΔg‖``, each by
  :func:`~rctcert.bounds.vertices.sup_norm_affine` (vertex or triangle).
* ``‖A ΔC(θ, q̇) q̇_d‖ ≤ ‖A ΔC(θ, q̇)‖₂ ‖q̇_d,max‖``; the spectral norm, linear in q̇ and
  affine in θ, at the velocity vertices and the parameter vertices (or the triangle
  inequality over the parameters), as ‖ΔC‖ in the engine; above the velocity budget by the
  grouped bound of :mod:`rctcert.bounds.velocity` (the function of q̇ is a seminorm).
* ``sup_{|f_i| ≤ h_i} ‖A f‖``: a convex function on a box, exact at its vertices.
* ``sup_{‖u‖ ≤ d} ‖A u‖ = ‖A‖₂ d``: ``d/λmin(R)`` and ``d λmin(R)^-½``.

Since ``‖R⁻¹ r‖ ≤ λmin(R)^-½ ‖L⁻¹ r‖``, (iii) is at most ``(1 + η) λmin(R)^-½ sup‖L⁻¹r‖``;
with no payload ``η = x`` and this equals the half-split ``λmin(M_lo)^-½ sup‖L_lo⁻¹ r‖``
(from ``‖M⁻¹r‖ ≤ ‖M^-½‖‖M^-½r‖`` and ``rᵀM⁻¹r ≤ rᵀM_lo⁻¹r``), so (iii) is never worse than
that, and its first term is close to the true worst case when η is small. The disturbance
part is also bounded exactly by ``sup_θ ‖M(θ)⁻¹‖ d = d/λmin(M_lo)``; the smaller is used.
The engine takes the smaller of (iii) and the norm inequality at each configuration (both sound).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rctcert.bounds.velocity import VelocityBox
from rctcert.bounds.vertices import sign_patterns, sup_norm_affine, vector_norm
from rctcert.dynamics.symbolic import BodyTerms, christoffel
from rctcert.native.kernels import sym_eig_extremes, vertex_spectral_norms, vertex_sq_norm_max

SPLIT_KEYS = ("M⁻¹(ΔM q̈_d + Δg)", "M⁻¹ΔC q̇_d", "M⁻¹f", "M⁻¹u")
"""The parts of bound (iii) (rad/s²): (iii) applied to each part of r, as the sups are taken."""

@dataclass(frozen=True)
class Residual:
    """Bound (iii) per configuration.

    Attributes:
        first: ``(N, 4)`` the four sups of ``‖R⁻¹ r‖`` (rad/s²).
        second: ``(N, 4)`` the four sups of ``‖L⁻¹ r‖`` (rad/s² · √(kg·m²)).
        eta: ``(N,)`` η of (ii).
        sigma_ref: ``(N,)`` λmin(R) (kg·m²).
        disturbance_exact: ``(N,)`` ``sup_θ ‖M(θ)⁻¹‖ d = d/λmin(M_lo)`` (rad/s²).

    """

    first: np.ndarray
    second: np.ndarray
    eta: np.ndarray
    sigma_ref: np.ndarray
    disturbance_exact: np.ndarray

    def parts(self) -> np.ndarray:
        """``(N, 4)``: bound (iii) of each part of r (rad/s², named by :data:`SPLIT_KEYS`).

        Part i is ``first_i + η λmin(R)^-½ second_i``; for the disturbance the smaller of
        that and the exact ``d/λmin(M_lo)``. They add up to :attr:`value`.
        """
        out = self.first + (self.eta / np.sqrt(self.sigma_ref))[:, None] * self.second
        out[:, 3] = np.minimum(out[:, 3], self.disturbance_exact)
        return out

    @property
    def value(self) -> np.ndarray:
        """Bound (iii), rad/s²."""
        return self.parts().sum(axis=1)


class ResidualBound:
    """Evaluates bound (iii) on batches of configurations.

    Args:
        x: Mass-scale half-width (1).
        m_lo, m_hi: Payload mass range (kg).
        radii: ``(K + 1,)`` half-widths of the parameter box (bodies, then payload mass).
        accel_max: ``(n,)`` bound on |q̈_d,i| (rad/s²).
        velocity_vertices: ``(P, n)`` vertices of the velocity box up to sign (rad/s).
        qd_dot_norm: ``‖q̇_d,max‖`` (rad/s).
        friction: ``(n,)`` half-widths h of the friction box (N·m).
        disturbance: d (N·m).
        exact_vectors: Vector norms per configuration the joint enumeration may cost.
        params_exact: Whether ‖AΔC‖ enumerates the parameter vertices (as ‖ΔC‖ does).
        velocity: The velocity box when ‖AΔC‖ takes the grouped bound over it (as ‖ΔC‖
            does); None to enumerate ``velocity_vertices``.

    """

    def __init__(self, *, x: float, m_lo: float, m_hi: float, radii: np.ndarray,
                 accel_max: np.ndarray, velocity_vertices: np.ndarray, qd_dot_norm: float,
                 friction: np.ndarray, disturbance: float, exact_vectors: int,
                 params_exact: bool, velocity: VelocityBox | None = None):
        self.x, self.m_lo, self.m_hi = x, m_lo, m_hi
        self.radii = np.asarray(radii, float)
        self.keep = np.flatnonzero(self.radii > 0)
        self._patterns: np.ndarray | None = None
        n_patterns = 2 ** len(self.keep)
        # The q̈_d and friction boxes: their vertices within the vector budget, else the
        # grouped bound of rctcert.bounds.velocity (each sup is of a seminorm).
        self.accel_box = VelocityBox(np.asarray(accel_max, float), exact_vectors)
        self.friction_box = VelocityBox(np.asarray(friction, float), exact_vectors)
        half = self.accel_box.vertices
        self.joint_exact = (half is not None
                            and 2 * len(half) * n_patterns <= exact_vectors)
        self.accel = (np.unique(np.vstack([half, -half]), axis=0) if self.joint_exact
                      and half is not None else None)
        if self.accel is not None:
            self.joint_exact = len(self.accel) * n_patterns <= exact_vectors
        self.accel_half = half
        self.v = velocity_vertices
        self.velocity = velocity
        self.qd_dot_norm = qd_dot_norm
        self.friction_vertices = self.friction_box.vertices
        self.d = disturbance
        self.exact_vectors = exact_vectors
        self.params_exact = params_exact
        m_mid = 0.5 * (m_lo + m_hi)
        # Candidate payload masses of the reference (the one with the smallest η is used).
        self.ref_masses = (np.unique(np.linspace(m_lo, m_hi, 5)) if m_hi > m_lo
                           else np.array([m_mid]))
        self.m_mid = m_mid

    @property
    def patterns(self) -> np.ndarray:
        """Signs times radii of every parameter vertex, ``(2^K, K)``, built on first use.

        Only the exact enumerations read it; at 20 joints (K = 21) it is 350 MB that
        nothing reads, held by every engine (the checks build one more).
        """
        if self._patterns is None:
            self._patterns = sign_patterns(len(self.keep)) * self.radii[self.keep]
        return self._patterns

    # -- the reference and η -------------------------------------------------------------
    def reference(self, m0: np.ndarray, mp: np.ndarray | None
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """R's Cholesky factor L, η of (ii), λmin(R) and λmin(M_lo), per configuration.

        Args:
            m0: Nominal M ``(N, n, n)`` (kg·m²).
            mp: The payload's M_p at this position ``(N, n, n)``, or None.

        """
        x = self.x
        body = (1 - x * x) * m0
        m_lo, m_hi = (1 - x) * m0, (1 + x) * m0
        if mp is not None:
            m_lo, m_hi = m_lo + self.m_lo * mp, m_hi + self.m_hi * mp
        masses = self.ref_masses if mp is not None else np.zeros(1)
        best: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        for m_ref in masses:
            ref = body if mp is None else body + m_ref * mp
            chol = np.linalg.cholesky(ref)
            lo = sym_eig_extremes(_congruent(chol, m_lo))[0]
            hi = sym_eig_extremes(_congruent(chol, m_hi))[1]
            eta = np.maximum(np.abs(1 - 1 / lo), np.abs(1 - 1 / hi))
            if best is None:
                best = (chol, eta, ref)
                continue
            better = eta < best[1]
            best = (np.where(better[:, None, None], chol, best[0]),
                    np.where(better, eta, best[1]),
                    np.where(better[:, None, None], ref, best[2]))
        assert best is not None
        chol, eta, ref = best
        return chol, eta, sym_eig_extremes(ref)[0], sym_eig_extremes(m_lo)[0]

    # -- bound (iii) -----------------------------------------------------------------------
    def evaluate(self, *, m0: np.ndarray, dm_nom: np.ndarray, dg_nom: np.ndarray,
                 mk: np.ndarray, gk: np.ndarray, gamma_b: np.ndarray, gamma_k: np.ndarray,
                 mp: np.ndarray | None, gp: np.ndarray | None,
                 gamma_p: np.ndarray | None) -> Residual:
        """Bound (iii) at one payload position, for a batch of N configurations.

        Args:
            m0: Nominal M ``(N, n, n)`` (kg·m²).
            dm_nom: ΔM at the centre of the parameter box, ``M0 − M_c + m_mid M_p``.
            dg_nom: Δg there, ``g0 − g_c + m_mid g_p`` (N·m).
            mk: The bodies' ``M_k`` ``(N, K, n, n)``.
            gk: The bodies' ``g_k`` ``(N, K, n)``.
            gamma_b: Christoffel symbols of ΔC at the box centre ``(N, n, n, n)``.
            gamma_k: The bodies' Christoffel symbols ``(N, K, n, n, n)``.
            mp: The payload's M_p ``(N, n, n)`` at this position (None without payload).
            gp: Its g_p ``(N, n)`` (None without payload).
            gamma_p: Its Christoffel symbols (None without payload).

        """
        n_cfg, n = m0.shape[:2]
        chol, eta, sigma_ref, sigma_lo = self.reference(m0, mp)
        linv = np.linalg.solve(chol, np.broadcast_to(np.eye(n), chol.shape))
        rinv = np.swapaxes(linv, -1, -2) @ linv
        if mp is None:
            mp = np.zeros_like(m0)
            gp = np.zeros_like(dg_nom)
            gamma_p = np.zeros_like(gamma_b)
        assert gp is not None and gamma_p is not None
        mats = np.concatenate([mk, mp[:, None]], axis=1)[:, self.keep]
        grav = np.concatenate([gk, gp[:, None]], axis=1)[:, self.keep]
        gams = np.concatenate([gamma_k, gamma_p[:, None]], axis=1)[:, self.keep]
        a = np.concatenate([rinv, linv])  # (2N, n, n): both transforms as one batch

        def two(t: np.ndarray) -> np.ndarray:
            return np.concatenate([t, t])

        pa = self._param_accel(a, two(dm_nom), two(mats), two(dg_nom), two(grav),
                               self.joint_exact)
        cor = self._coriolis(a, two(gamma_b), two(gams)) * self.qd_dot_norm
        if self.friction_vertices is not None:
            fr = vector_norm(np.einsum("bij,pj->bpi", a, self.friction_vertices)).max(axis=1)
        else:
            fr = self.friction_box.sup(a[:, None], np.ones(1)).value
        dist = self.d * np.concatenate([1 / sigma_ref, 1 / np.sqrt(sigma_ref)])
        parts = np.stack([pa, cor, fr, dist], axis=1)
        return Residual(parts[:n_cfg], parts[n_cfg:], eta, sigma_ref,
                        self.d / sigma_lo)

    def over_positions(self, *, m0: np.ndarray, dm_nom: np.ndarray, dg_nom: np.ndarray,
                       mk: np.ndarray, gk: np.ndarray, gamma_b0: np.ndarray,
                       gamma_k: np.ndarray, payloads: list[BodyTerms]
                       ) -> tuple[np.ndarray, np.ndarray]:
        """Bound (iii), worst over the payload positions, and its parts ``(N, 4)`` there.

        Args are :meth:`evaluate`'s without the payload's centre share (added here);
        ``payloads`` holds the payload's terms per position (empty without payload).
        """
        rows = np.arange(len(m0))
        best_v, best_p = None, None
        options: list[BodyTerms | None] = list(payloads) or [None]
        for pt in options:
            if pt is None:
                res = self.evaluate(m0=m0, dm_nom=dm_nom, dg_nom=dg_nom, mk=mk, gk=gk,
                                    gamma_b=gamma_b0, gamma_k=gamma_k, mp=None, gp=None,
                                    gamma_p=None)
            else:
                mp, gp, gam_p = pt.M[:, 0], pt.g[:, 0], christoffel(pt.dM[:, 0])
                res = self.evaluate(m0=m0, dm_nom=dm_nom + self.m_mid * mp,
                                    dg_nom=dg_nom + self.m_mid * gp, mk=mk, gk=gk,
                                    gamma_b=gamma_b0 + self.m_mid * gam_p, gamma_k=gamma_k,
                                    mp=mp, gp=gp, gamma_p=gam_p)
            v, p = res.value, res.parts()
            if best_v is None or best_p is None:
                best_v, best_p = v, p
                continue
            worse = v > best_v
            best_v = np.where(worse, v, best_v)
            best_p = np.where(worse[:, None], p, best_p)
        assert best_v is not None and best_p is not None
        return best_v, best_p[rows]

    def _param_accel(self, a: np.ndarray, dm: np.ndarray, mats: np.ndarray, dg: np.ndarray,
                     grav: np.ndarray, joint: bool) -> np.ndarray:
        """Sup over (θ, q̈_d) of ‖A(ΔM q̈_d + Δg)‖ per batch entry."""
        am = a @ dm
        ak = a[:, None] @ mats  # (B, K, n, n)
        ag = np.einsum("bij,bj->bi", a, dg)
        akg = np.einsum("bij,bkj->bki", a, grav)
        r = self.radii[self.keep]
        half = self.accel_half
        if not joint and half is not None and 2 ** len(r) * len(half) <= self.exact_vectors:
            # Every (q̈_d, θ) vertex of ‖AΔM q̈_d‖ (in blocks), plus sup‖AΔg‖.
            m_part = sup_norm_affine(np.einsum("bij,pj->bpi", am, half),
                                     np.einsum("bkij,pj->bpki", ak, half), r, matrix=False,
                                     exact_limit=self.exact_vectors, per_config=len(half),
                                     worst_over=1)
            g_part = sup_norm_affine(ag, akg, r, matrix=False, exact_limit=self.exact_vectors)
            return m_part.value + g_part.value
        if not joint:
            # ‖A ΔM_0 q̈_d‖ + Σ r_k ‖A M_k q̈_d‖ (triangle over θ), a seminorm of q̈_d: every
            # q̈_d vertex within the vector budget, else the grouped bound; plus sup‖AΔg‖.
            y = np.concatenate([am[:, None], ak], axis=1)
            m_sup = self.accel_box.sup(y, np.concatenate([[1.0], r])).value
            g_sup = sup_norm_affine(ag, akg, r, matrix=False, exact_limit=self.exact_vectors)
            return m_sup + g_sup.value
        assert self.accel is not None
        # v(q̈_d, σ) = (A Δg_0 + A ΔM_0 q̈_d) + Σ_k σ_k r_k (A g_k + A M_k q̈_d), every σ
        # and q̈_d vertex: one Gray-code walk over σ per (entry, q̈_d) in C.
        n_b, n_k, n = ak.shape[:3]
        base = self.accel @ np.swapaxes(am, 1, 2)  # (B, P, n), C order as the kernel reads
        base += ag[:, None]
        dirs = self.accel @ np.swapaxes(ak.reshape(n_b, n_k * n, n), 1, 2)  # (B, P, K·n)
        dirs += akg.reshape(n_b, 1, n_k * n)
        sq, _ = vertex_sq_norm_max(base, dirs.reshape(n_b, len(self.accel), n_k, n), r)
        return np.sqrt(sq.max(axis=1))

    def _coriolis(self, a: np.ndarray, gamma_b: np.ndarray, gams: np.ndarray) -> np.ndarray:
        """Sup over (θ, q̇) of ‖A ΔC(θ, q̇)‖₂ per batch entry."""
        tb = np.einsum("bmi,bijk->bmjk", a, gamma_b)
        tk = np.einsum("bmi,bcijk->bcmjk", a, gams)
        r = self.radii[self.keep]
        if self.velocity is not None:  # the grouped bound over q̇ (rctcert.bounds.velocity)
            if self.params_exact:
                corners = tb[:, None] + np.einsum("sc,bcmjk->bsmjk", self.patterns, tk)
                return self.velocity.sup(corners, np.ones(corners.shape[1]),
                                         reduce="max").value
            x = np.concatenate([tb[:, None], tk], axis=1)
            return self.velocity.sup(x, np.concatenate([[1.0], r])).value
        if self.params_exact:
            corners = tb[:, None] + np.einsum("sc,bcmjk->bsmjk", self.patterns, tk)
            return vertex_spectral_norms(corners, self.v).max(axis=(1, 2))
        value = vertex_spectral_norms(tb, self.v) + np.einsum(
            "c,bcp->bp", r, vertex_spectral_norms(tk, self.v))
        return value.max(axis=1)


def _congruent(chol: np.ndarray, m: np.ndarray) -> np.ndarray:
    """``L⁻¹ M L⁻ᵀ`` (symmetrised) for batches of Cholesky factors L."""
    half = np.linalg.solve(chol, np.swapaxes(np.linalg.solve(chol, m), -1, -2))
    return 0.5 * (half + np.swapaxes(half, -1, -2))
