"""Corollary 2 at a state, in plain numpy: the exact worst case over L and bounds on it.

At a state (q, q̇, real robot) Corollary 2 asks ``sym(M L − k_v M_c + C_c) ≺ 0`` for every L
with ``‖L − μI‖ ≤ μ`` (theory.md). With ``A = sym(C_c) + μM − k_v M_c`` and ``L = μI + Q``
the worst case over Q is

    φ(k_v) = max_{‖x‖=1} xᵀ A x + μ ‖M x‖                                        (1)

and for every ε > 0, since ``xᵀMQx ≤ ‖Mx‖‖Qx‖ ≤ (ε/4)‖Mx‖² + ‖Qx‖²/ε``,

    φ(k_v) ≤ λmax(A + (ε/4) M² + (μ²/ε) I)                                       (2)

with equality at the best ε (Petersen's lemma is lossless for one full block). (2) is the
Schur complement of the block LMI of theory.md. Hence two-sided bounds that need no solver:

* an **upper** bound from any ε (2), minimised over ε by golden section (the right side
  is convex in ε, so unimodal in log ε, and the minimiser lies in
  ``[2μ/λmax(M), 2μ/λmin(M)]``, where ``ε = 2μ‖x‖/‖Mx‖`` makes (2) tight at x);
* a **lower** bound from any unit x (1).

The smallest gain is the same with M_c-weighted eigenvalues: Corollary 2 holds at k_v iff
``k_v > κ(ε) = λmax(M_c^-½ (B + (ε/4)M² + (μ²/ε)I) M_c^-½)`` for some ε, with
``B = sym(C_c) + μM``, and ``(xᵀBx + μ‖Mx‖‖x‖)/(xᵀM_c x)`` is a lower bound for any x ≠ 0
(the homogeneous form of (1)).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rctcert.native.kernels import sym_eig_extremes

GOLDEN = 0.5 * (np.sqrt(5.0) - 1.0)
WIDEN = 4.0  # the ε bracket [2μ/λmax(M), 2μ/λmin(M)] widened by this factor each side


def sym(a: np.ndarray) -> np.ndarray:
    """Symmetric part of each matrix of a batch."""
    return 0.5 * (a + np.swapaxes(a, -1, -2))


def top_eig(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Largest eigenvalue and its unit eigenvector of each symmetric matrix of a batch."""
    w, v = np.linalg.eigh(sym(a))
    return w[..., -1], v[..., :, -1]


@dataclass(frozen=True)
class Cor2:
    """The data of Corollary 2 at a batch of states (arrays over the first axis).

    Attributes:
        M: Real robot's inertia, (N, n, n), kg·m².
        Mc: Controller's inertia, (N, n, n).
        Cc: Controller's Coriolis matrix at the state's velocity, (N, n, n), kg·m²/s.
        mu: μ, 1/s.

    """

    M: np.ndarray
    Mc: np.ndarray
    Cc: np.ndarray
    mu: float

    @property
    def B(self) -> np.ndarray:
        """``sym(C_c) + μM``: the part of A that does not scale with k_v."""
        return sym(self.Cc) + self.mu * self.M

    def A(self, kv: float | np.ndarray) -> np.ndarray:
        """``A = sym(C_c) + μM − k_v M_c`` (k_v scalar or one per state)."""
        k = np.asarray(kv, dtype=float).reshape(-1, 1, 1) if np.ndim(kv) else float(kv)
        return self.B - k * self.Mc

    def eps_bracket(self) -> tuple[np.ndarray, np.ndarray]:
        """Per-state interval of ε that contains the minimiser of (2)."""
        lam = np.linalg.eigvalsh(self.M)
        return 2 * self.mu / lam[:, -1] / WIDEN, 2 * self.mu / lam[:, 0] * WIDEN

    def block(self, kv: float | np.ndarray, eps: np.ndarray, shift: np.ndarray | float = 0.0
              ) -> np.ndarray:
        """theory.md's block ``[[A − tI + (ε/4)M², μI], [μI, −εI]]`` per state, (N, 2n, 2n)."""
        n = self.M.shape[-1]
        eye = np.eye(n)
        eps = np.asarray(eps, dtype=float).reshape(-1, 1, 1)
        t = np.asarray(shift, dtype=float).reshape(-1, 1, 1)
        top = self.A(kv) - t * eye + 0.25 * eps * self.M @ self.M
        out = np.empty(self.M.shape[:-2] + (2 * n, 2 * n))
        out[..., :n, :n] = top
        out[..., :n, n:] = self.mu * eye
        out[..., n:, :n] = self.mu * eye
        out[..., n:, n:] = -eps * eye
        return out

    # -- the worst-case largest eigenvalue at a given k_v ---------------------------------
    def _margin_family(self, kv: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(2) as ``base + ε g + nmat/ε``: A, M²/4 and μ²I."""
        eye = np.broadcast_to(np.eye(self.M.shape[-1]), self.M.shape)
        return self.A(kv), 0.25 * self.M @ self.M, self.mu**2 * eye

    def margin_upper(self, kv: float, eps: np.ndarray) -> np.ndarray:
        """Upper bound (2) on φ(k_v) at the given ε per state."""
        return _family(*self._margin_family(kv), np.asarray(eps, dtype=float))[0]

    def margin_witness(self, kv: float, eps: np.ndarray) -> np.ndarray:
        """Top eigenvector of the right side of (2) at ε: a good x for the lower bound (1)."""
        return _family(*self._margin_family(kv), self._valid_eps(eps))[1]

    def margin_lower(self, kv: float, x: np.ndarray) -> np.ndarray:
        """Lower bound (1) on φ(k_v) at unit vectors x (N, n)."""
        x = x / np.linalg.norm(x, axis=-1, keepdims=True)
        quad = np.einsum("ni,nij,nj->n", x, self.A(kv), x)
        return quad + self.mu * np.linalg.norm(np.einsum("nij,nj->ni", self.M, x), axis=-1)

    def margin(self, kv: float, iterations: int = 80) -> Bracket:
        """φ(k_v) per state, bracketed by (1) and (2) (golden section over ε)."""
        eps, upper, x = _golden(*self._margin_family(kv), *self.eps_bracket(), iterations)
        return Bracket(self.margin_lower(kv, x), upper, eps, x)

    # -- the smallest gain ------------------------------------------------------------------
    def gain_witness(self, eps: np.ndarray) -> np.ndarray:
        """Top M_c-generalised eigenvector at ε: a good x for :meth:`gain_lower`."""
        b, g, nmat, w = self.whitened()
        xt = _family(b, g, nmat, self._valid_eps(eps))[1]
        return np.einsum("nji,nj->ni", w, xt)  # x = Wᵀ x̃

    def gain_lower(self, x: np.ndarray) -> np.ndarray:
        """``(xᵀBx + μ‖Mx‖‖x‖)/(xᵀM_c x)``: Corollary 2 fails at every k_v below it."""
        num = np.einsum("ni,nij,nj->n", x, self.B, x)
        num = num + self.mu * np.linalg.norm(np.einsum("nij,nj->ni", self.M, x), axis=-1) \
            * np.linalg.norm(x, axis=-1)
        return num / np.einsum("ni,nij,nj->n", x, self.Mc, x)

    def gain(self, iterations: int = 80) -> Bracket:
        """Smallest k_v per state, bracketed (golden section over ε)."""
        b, g, nmat, w = self.whitened()
        eps, upper, xt = _golden(b, g, nmat, *self.eps_bracket(), iterations)
        x = np.einsum("nji,nj->ni", w, xt)  # x = Wᵀ x̃
        return Bracket(self.gain_lower(x), upper, eps, x)

    def whitened(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``W B Wᵀ``, ``W M² Wᵀ/4``, ``μ² W Wᵀ`` and ``W = chol(M_c)⁻¹``.

        Congruence with W turns ``B − k_v M_c + (ε/4)M² + (μ²/ε)I`` into
        ``W B Wᵀ − k_v I + ε W M² Wᵀ/4 + (μ²/ε) W Wᵀ``: the gain becomes an eigenvalue.
        """
        w = np.linalg.inv(np.linalg.cholesky(self.Mc))
        wt = np.swapaxes(w, -1, -2)
        return (w @ self.B @ wt, 0.25 * w @ self.M @ self.M @ wt, self.mu**2 * w @ wt, w)

    def eps_unit(self) -> np.ndarray:
        """``2μ/λmax(M)`` per state: the lower end of the ε bracket, a natural unit of ε."""
        return 2 * self.mu / np.linalg.eigvalsh(self.M)[:, -1]

    def _valid_eps(self, eps: np.ndarray) -> np.ndarray:
        """``eps`` where it is a positive number, else :meth:`eps_unit`."""
        eps = np.asarray(eps, dtype=float)
        return np.where(np.isfinite(eps) & (eps > 0), eps, self.eps_unit())


@dataclass(frozen=True)
class Bracket:
    """A per-state quantity with a rigorous lower and upper bound.

    Attributes:
        lower: From a witness vector x (the quantity is at least this).
        upper: From a multiplier ε (the quantity is at most this).
        eps: The ε of ``upper``.
        x: The witness of ``lower``.

    """

    lower: np.ndarray
    upper: np.ndarray
    eps: np.ndarray
    x: np.ndarray

    @property
    def value(self) -> np.ndarray:
        """The upper bound (the sound side for a pass)."""
        return self.upper

    def gap(self) -> np.ndarray:
        """``upper − lower`` relative to ``max(|upper|, |lower|)``."""
        scale = np.maximum(np.abs(self.upper), np.abs(self.lower))
        return (self.upper - self.lower) / np.where(scale > 0, scale, 1.0)


def _family(base: np.ndarray, g: np.ndarray, nmat: np.ndarray, eps: np.ndarray
            ) -> tuple[np.ndarray, np.ndarray]:
    """λmax and top eigenvector of ``base + ε g + nmat/ε`` per state."""
    e = eps.reshape(-1, 1, 1)
    return top_eig(base + e * g + nmat / e)


def _lam_max(base: np.ndarray, g: np.ndarray, nmat: np.ndarray, eps: np.ndarray) -> np.ndarray:
    """λmax of ``base + ε g + nmat/ε`` per state, which steers the golden section.

    The value returned comes from :func:`_family`. The C kernel is 4–6× faster than
    ``eigvalsh`` on 6–20 joints and agrees with it to ~2e-15 relative
    (rctcert.native.kernels).
    """
    e = eps.reshape(-1, 1, 1)
    return sym_eig_extremes(sym(base + e * g + nmat / e))[1]


def _golden(base: np.ndarray, g: np.ndarray, nmat: np.ndarray, lo: np.ndarray,
            hi: np.ndarray, iterations: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Minimise ``λmax(base + ε g + nmat/ε)`` over ε ∈ [lo, hi] per state, in log ε.

    Returns the ε reached, the (upper-bound) value there and the top eigenvector.
    """
    a, b = np.log(lo), np.log(hi)
    c, d = b - GOLDEN * (b - a), a + GOLDEN * (b - a)
    fc = _lam_max(base, g, nmat, np.exp(c))
    fd = _lam_max(base, g, nmat, np.exp(d))
    for _ in range(iterations):
        left = fc < fd  # the minimum lies in [a, d]: drop (d, b]; else drop [a, c)
        b, a = np.where(left, d, b), np.where(left, a, c)
        c, d, fc, fd = (np.where(left, b - GOLDEN * (b - a), d),
                        np.where(left, c, a + GOLDEN * (b - a)),
                        np.where(left, np.nan, fd), np.where(left, fc, np.nan))
        if left.any():
            fc[left] = _lam_max(base[left], g[left], nmat[left], np.exp(c[left]))
        if (~left).any():
            fd[~left] = _lam_max(base[~left], g[~left], nmat[~left], np.exp(d[~left]))
    eps = np.exp(np.where(fc < fd, c, d))
    value, x = _family(base, g, nmat, eps)
    return eps, value, x


def screen_gain(c: Cor2, iterations: int = 8) -> np.ndarray:
    """A quick upper bound on the smallest gain per state (ranking only: few iterations)."""
    b, g, nmat, _ = c.whitened()
    lo, hi = c.eps_bracket()
    eps, value, _ = _golden(b, g, nmat, lo, hi, iterations)
    return value
