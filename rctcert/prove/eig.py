"""Certified eigenvalue bounds of symmetric matrices, point or interval.

LAPACK's eigenvalues are not verified. A lower bound ``λ_min(A) ≥ x`` is certified here
by a floating-point Cholesky factorisation of ``B = fl(A − x'I)`` and the backward error
bound of Higham (*Accuracy and Stability of Numerical Algorithms*, 2nd ed., Thm 10.3):
if the factorisation runs to completion, ``R̂ᵀR̂ = B + ΔB`` with
``|ΔB| ≤ γ_{n+1}|R̂ᵀ||R̂|``, ``γ_k = ku/(1 − ku)``, u = 2⁻⁵³, whatever the order of the
inner products. Since ``‖|R̂ᵀ||R̂|‖₂ ≤ ‖R̂‖_F² = tr(B + ΔB) ≤ tr(B)/(1 − γ_{n+1})``,

    B ⪰ −η I,    η = γ_{n+1}/(1 − γ_{n+1}) · tr(B)

(the same bound as Rump's, BIT 2006, for verifying positive definiteness). With the
rounding of the diagonal shift (≤ one ulp of each B_ii) and, for an interval matrix
``[mid ± rad]``, Weyl's inequality ``λ_min(A) ≥ λ_min(mid) − ρ(rad)`` with ``ρ(rad)``
bounded by its largest row sum, every step is rounded towards the safe side.

Units are those of the matrices (kg·m² for M). The bounds are for *every* symmetric
matrix inside the interval matrix; the inputs should be symmetric boxes.
"""

from __future__ import annotations

import math

import numpy as np

from rctcert.prove import intervals as iv

U = 2.0**-53
"""Unit roundoff of float64."""
TINY = 1e-290
"""Absolute slack for underflow in the factorisation (the bound above assumes none)."""
RETRIES = 4
"""Times a failed Cholesky is retried with a 100x larger shift before giving up (−inf)."""


def _cholesky_ok(b: np.ndarray) -> np.ndarray:
    """Run a plain Cholesky on each matrix of ``b`` (N, n, n); True where it completes."""
    n = b.shape[-1]
    ell = np.zeros_like(b)
    ok = np.ones(b.shape[0], dtype=bool)
    for j in range(n):
        d = b[:, j, j] - np.einsum("nk,nk->n", ell[:, j, :j], ell[:, j, :j])
        ok &= d > 0
        piv = np.sqrt(np.where(d > 0, d, 1.0))
        ell[:, j, j] = piv
        rest = b[:, j + 1:, j] - np.einsum("nik,nk->ni", ell[:, j + 1:, :j], ell[:, j, :j])
        ell[:, j + 1:, j] = rest / piv[:, None]
    return ok


def row_sum_upper(a: np.ndarray) -> np.ndarray:
    """Upper bound of the largest row sum of nonnegative matrices (..., n, n) (≥ ρ(a))."""
    s = a[..., 0]
    for j in range(1, a.shape[-1]):
        s = iv.up(s + a[..., j])
    return iv.up(s).max(axis=-1)


def _symmetric(lo: np.ndarray, hi: np.ndarray) -> iv.Pair:
    """Midpoint and radius of the symmetric matrices whose upper triangle is in [lo, hi]."""
    mid, rad = iv.mid_rad(lo, hi)

    def sym(a: np.ndarray) -> np.ndarray:
        return np.triu(a) + np.swapaxes(np.triu(a, 1), -1, -2)

    return sym(mid), sym(rad)


def lambda_min_point(a: np.ndarray, guess: np.ndarray | None = None) -> np.ndarray:
    """Certified lower bounds of λ_min of float symmetric matrices ``a`` (..., n, n).

    ``guess`` (shape ``a.shape[:-2]``): floating-point estimates of λ_min to start from
    (default: LAPACK's); only the tightness and the retries depend on it, never soundness.
    Returns ``-inf`` where no certificate was found (never a value above the truth).
    """
    a = np.asarray(a, dtype=float)
    lead, n = a.shape[:-2], a.shape[-1]
    flat = a.reshape(-1, n, n)
    flat = np.triu(flat) + np.swapaxes(np.triu(flat, 1), -1, -2)
    size = flat.shape[0]
    out = np.full(size, -np.inf)
    if size == 0:
        return out.reshape(lead)
    finite = np.isfinite(flat).all(axis=(-1, -2))  # an unbounded enclosure certifies nothing
    flat = np.where(finite[:, None, None], flat, 0.0)
    guess = (np.linalg.eigvalsh(flat)[:, 0] if guess is None else
             np.where(finite, np.asarray(guess, float).reshape(-1), 0.0))
    scale = np.abs(flat).max(axis=(-1, -2))
    gamma = (n + 1) * U / (1 - (n + 1) * U)
    coef = math.nextafter(1.001 * gamma / (1 - gamma), math.inf)
    delta = 8.0 * (n + 1) * U * (scale * n + np.abs(guess)) + TINY
    todo = np.arange(size)
    for _ in range(RETRIES + 1):
        shift = guess[todo] - delta[todo]
        b = flat[todo].copy()
        diag = b[:, np.arange(n), np.arange(n)] - shift[:, None]
        b[:, np.arange(n), np.arange(n)] = diag
        ok = _cholesky_ok(b)
        trace = row_sum_upper(np.abs(diag)[:, None, :])  # sum of |B_ii|, rounded up
        eta = iv.up(coef * trace)
        shift_err = np.spacing(np.abs(diag)).max(axis=-1)  # |fl(a_ii − x') − (a_ii − x')|
        bound = iv.down(iv.down(iv.down(shift - eta) - shift_err) - TINY)
        ok &= finite[todo]
        out[todo[ok]] = bound[ok]
        todo = todo[~ok]
        if todo.size == 0:
            break
        delta[todo] *= 100.0
    return out.reshape(lead)


def certified_psd(a: np.ndarray, *, strict: bool = False) -> np.ndarray:
    """Whether each float symmetric matrix ``a`` (..., n, n) is certified ⪰ 0 (``strict``: ≻ 0).

    The test of :func:`lambda_min_point` at the shift ``x' = s > 0`` chosen a priori
    (``s ≈ 3γ Σ|a_ii|``, above the backward error of the factorisation), so one Cholesky
    and no eigenvalues: if ``fl(a − sI)`` factorises, ``λ_min(a) ≥ s − η − (shift
    rounding) − TINY``, and the answer is whether that rounded-down bound is ≥ 0 (> 0).
    False says nothing (the matrix may still be ⪰ 0).
    """
    a = np.asarray(a, dtype=float)
    lead, n = a.shape[:-2], a.shape[-1]
    flat = a.reshape(-1, n, n)
    flat = np.triu(flat) + np.swapaxes(np.triu(flat, 1), -1, -2)
    if flat.shape[0] == 0:
        return np.zeros(lead, dtype=bool)
    finite = np.isfinite(flat).all(axis=(-1, -2))
    flat = np.where(finite[:, None, None], flat, 0.0)
    ii = np.arange(n)
    gamma = (n + 1) * U / (1 - (n + 1) * U)
    coef = math.nextafter(1.001 * gamma / (1 - gamma), math.inf)
    total = row_sum_upper(np.abs(flat[:, ii, ii])[:, None, :])  # ≥ Σ|a_ii|
    shift = iv.up(3.0 * coef * total + 4.0 * TINY)
    diag = flat[:, ii, ii] - shift[:, None]
    b = flat.copy()
    b[:, ii, ii] = diag
    ok = _cholesky_ok(b)
    eta = iv.up(coef * row_sum_upper(np.abs(diag)[:, None, :]))
    shift_err = np.spacing(np.abs(diag)).max(axis=-1)
    bound = iv.down(iv.down(iv.down(shift - eta) - shift_err) - TINY)
    return (ok & finite & ((bound > 0) if strict else (bound >= 0))).reshape(lead)


def lambda_min_lower(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Certified lower bound of λ_min over each symmetric interval matrix [lo, hi]."""
    mid, rad = _symmetric(np.asarray(lo, float), np.asarray(hi, float))
    n = mid.shape[-1]
    r = row_sum_upper(rad.reshape(-1, n, n)).reshape(mid.shape[:-2])
    return iv.down(lambda_min_point(mid) - r)


def lambda_max_upper(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Certified upper bound of λ_max over each symmetric interval matrix [lo, hi]."""
    return -lambda_min_lower(-np.asarray(hi, float), -np.asarray(lo, float))


def perron_upper(p: np.ndarray, iterations: int = 30) -> np.ndarray:
    """Upper bound of the spectral radius of nonnegative matrices ``p`` (N, n, n).

    Collatz–Wielandt: ρ(P) ≤ max_i (P v)_i / v_i for any v > 0. v comes from a few power
    iterations in floating point (any positive v is valid); the ratio is rounded up.
    """
    v = np.ones(p.shape[:-1])
    for _ in range(iterations):
        w = np.einsum("nij,nj->ni", p, v)
        v = w / np.maximum(w.max(axis=-1, keepdims=True), 1e-300)
    v = np.maximum(v, 1e-3)  # strictly positive; 1e-3 of the Perron vector's largest
    pv = _matvec_up(p, v)
    return iv.up(pv / v).max(axis=-1)


def _matvec_up(p: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Upper bound of P v for nonnegative P and v (N, n, n), (N, n)."""
    s = iv.up(p[..., 0] * v[:, None, 0])
    for j in range(1, p.shape[-1]):
        s = iv.up(s + iv.up(p[..., j] * v[:, None, j]))
    return s
