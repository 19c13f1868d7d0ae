"""The velocity-linear matrices of a cell, C(q, v) and Ṁ(q, v), and their certified norms.

Both are linear in the first derivatives ``D_k = ∂M/∂q_k`` of M (kg·m² per rad or m):

* Coriolis (eq. 2–3, :func:`rctcert.dynamics.symbolic.christoffel`):
  ``C(v)_ij = ½ Σ_k v_k (D_k,ij + D_j,ik − D_i,kj)``;
* the time derivative of M along v: ``Ṁ(v)_ij = Σ_k v_k D_k,ij`` (symmetric), or its
  diagonal for a diagonal controller.

:func:`apply` maps an interval enclosure of the D_k (midpoint ± radius, per entry) to an
enclosure of the matrix at each velocity vertex, with the floating-point error of the
midpoint's sums bounded (Higham §3.1: a sum of m terms of products, in any order, is off
by at most γ_m times the sum of the absolute terms). :func:`norm_upper` bounds the spectral
norm of every matrix inside an interval matrix by ``‖mid‖ + ‖rad‖``: ‖mid‖ certified by a
Cholesky bound (:func:`rctcert.prove.eig.lambda_min_point`) on the symmetric embedding
``[[0, A], [Aᵀ, 0]]`` (eigenvalues ±σ_i(A)), or on ±A for a symmetric A; ‖rad‖ by the
smaller of its Frobenius norm and ``sqrt(‖rad‖₁ ‖rad‖_∞)``, both rounded up.
"""

from __future__ import annotations

import numpy as np

from rctcert.prove import intervals as iv
from rctcert.prove.eig import U, certified_psd, lambda_min_point

CORIOLIS = "coriolis"
"""C(q, v) = Σ_k v_k Γ_k(q), Γ the Christoffel symbols of M (kg·m²/s)."""
MDOT = "mdot"
"""Ṁ(q, v) = Σ_k v_k ∂M/∂q_k, symmetric (kg·m²/s)."""
MDOT_DIAGONAL = "mdot_diagonal"
"""The diagonal of Ṁ(q, v): a diagonal controller's Ṁ_c."""
KINDS = (CORIOLIS, MDOT, MDOT_DIAGONAL)
TINY = 1e-290
"""Absolute slack for underflow in the products (the relative bounds assume none)."""


def _gamma(m: int) -> float:
    """A float ≥ γ_m = m u / (1 − m u), with margin (m u < 0.01 here)."""
    return 1.1 * m * U


def _terms(d: np.ndarray, kind: str) -> tuple[np.ndarray, ...]:
    """The tensors T with ``A(v)_ij = Σ_k v_k Σ_T c_T T[..., i, j, k]``, each with its c_T.

    ``d`` is (..., n_k, n, n) with ``d[..., k, i, j] = D_k,ij``; returned as (..., n, n, n)
    arrays indexed [i, j, k].
    """
    t1 = np.moveaxis(d, -3, -1)  # D_k,ij
    if kind == CORIOLIS:
        t2 = np.swapaxes(d, -3, -2)  # [i, j, k] -> D_j,ik
        t3 = np.swapaxes(d, -2, -1)  # [i, j, k] -> D_i,kj
        return t1, t2, t3
    if kind == MDOT_DIAGONAL:
        n = d.shape[-1]
        return (t1 * np.eye(n)[:, :, None],)
    return (t1,)


def _contract(t: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``out[n, p, i, j] = Σ_k t[n, i, j, k] v[(n,) p, k]`` as one matrix product (BLAS)."""
    size, n = t.shape[0], t.shape[-1]
    flat = t.reshape(size, n * n, n)
    if v.ndim == 2:
        out = (flat.reshape(-1, n) @ v.T).reshape(size, n * n, -1)
    else:
        out = flat @ np.swapaxes(v, -1, -2)  # (N, n², P)
    return np.swapaxes(out, 1, 2).reshape(size, -1, n, n)


def apply(mid: np.ndarray, rad: np.ndarray, vertices: np.ndarray, kind: str
          ) -> tuple[np.ndarray, np.ndarray]:
    """Enclose ``A(v)`` for every vertex v from the enclosure ``mid ± rad`` of the D_k.

    Args:
        mid: (N, n_k, n, n) floats, D_k's midpoints (k over all n joints).
        rad: (N, n_k, n, n) nonnegative floats, their radii.
        vertices: (P, n) velocities (rad/s or m/s), or (N, P, n): P per matrix.
        kind: :data:`CORIOLIS`, :data:`MDOT` or :data:`MDOT_DIAGONAL`.

    Returns:
        ``(a_mid, a_rad)``, each (N, P, n, n): every matrix A(v) with D inside the
        enclosure is within ``a_rad`` of ``a_mid``, entry by entry (real arithmetic).

    """
    a_mid, a_rad = contract(*combine(mid, rad, kind), vertices, kind)
    if a_rad.shape[1] != a_mid.shape[1]:
        a_rad = np.repeat(a_rad, a_mid.shape[1], axis=1)
    return a_mid, a_rad


def combine(mid: np.ndarray, rad: np.ndarray, kind: str) -> tuple[np.ndarray, np.ndarray]:
    """The tensor ``T[..., i, j, k]`` with ``A(v)_ij = h Σ_k v_k T_ijk``, as ``t_mid ± t_rad``.

    ``h`` is ½ for :data:`CORIOLIS` (``T = D_k,ij + D_j,ik − D_i,kj``), else 1 (``T =
    D_k,ij``, its diagonal for :data:`MDOT_DIAGONAL`), for every D within ``mid ± rad``
    ((..., n_k, n, n) as in :func:`apply`); the two roundings of the midpoint's sum of
    three terms are in ``t_rad``. With :func:`contract`, the two halves of :func:`apply`,
    so that a fixed matrix can act on T (n_k matrices) instead of on A (one per vertex).
    """
    tm, tr = _terms(mid, kind), _terms(rad, kind)
    if kind != CORIOLIS:
        return tm[0], tr[0]
    t_mid = tm[0] + tm[1] - tm[2]
    t_abs = np.abs(tm[0]) + np.abs(tm[1]) + np.abs(tm[2])
    t_rad = iv.up(iv.up(tr[0] + tr[1]) + tr[2])
    return t_mid, iv.up(t_rad + iv.up(_gamma(2) * t_abs))


def contract(t_mid: np.ndarray, t_rad: np.ndarray, vertices: np.ndarray, kind: str
             ) -> tuple[np.ndarray, np.ndarray]:
    """Enclose ``A(v) = h Σ_k v_k T[..., k]`` at every vertex from ``T ∈ t_mid ± t_rad``.

    Args:
        t_mid: (N, n, n, n_k) floats, indexed [i, j, k] (:func:`combine`).
        t_rad: (N, n, n, n_k) nonnegative floats.
        vertices: (P, n_k) velocities.
        kind: :data:`CORIOLIS` (h = ½), else h = 1.

    Returns:
        ``(a_mid, a_rad)``: a_mid (N, P, n, n); a_rad (N, 1, n, n) when every vertex has the
        same |v| (a velocity box symmetric about 0: the radius is the same at each), else
        (N, P, n, n). Every A(v) with T inside the enclosure is within a_rad of a_mid.

    """
    n = t_mid.shape[-1]
    half = 0.5 if kind == CORIOLIS else 1.0  # exact scaling
    v = np.asarray(vertices, float)
    av = np.abs(v)
    same = av.shape[-2] > 1 and bool((av == av[..., :1, :]).all())
    one = av[..., :1, :] if same else av
    a_mid = half * _contract(t_mid, v)
    a_abs = half * _contract(np.abs(t_mid), one)
    a_rad = half * _contract(t_rad, one)
    # a_mid: each term passes 1 (product) + n (sum) roundings; a_abs and a_rad are sums of
    # nonnegative terms, off by at most the same relative γ (covered by (1 + g)).
    g = _gamma(n + 1)
    return a_mid, iv.up((a_rad + g * a_abs) * (1.0 + g) + TINY)


def mag_apply(mid: np.ndarray, rad: np.ndarray, vertices: np.ndarray, kind: str
              ) -> np.ndarray:
    """An upper bound of ``|A(v)|`` entrywise over the enclosure ``mid ± rad`` of the D_k."""
    a_mid, a_rad = apply(mid, rad, vertices, kind)
    return iv.up(np.abs(a_mid) + a_rad)


def radius_norm_upper(rad: np.ndarray) -> np.ndarray:
    """Upper bound of ‖R‖₂ for every R with |R| ≤ rad entrywise, rad (..., n, n) ≥ 0.

    ‖R‖₂ ≤ ‖ |R| ‖₂ ≤ min(‖rad‖_F, sqrt(‖rad‖₁‖rad‖_∞)) (monotonicity of the spectral
    norm of nonnegative matrices; Hölder). Sums of nonnegative floats are off by at most
    γ_m relative (m terms), covered by the factor; square roots rounded up.
    """
    n = rad.shape[-1]
    g = 1.0 + _gamma(n * n + 2)
    fro = iv.up(np.sqrt(iv.up(np.sum(iv.up(rad * rad), axis=(-1, -2)) * g)))
    rows = iv.up(np.sum(rad, axis=-1) * g).max(axis=-1)
    cols = iv.up(np.sum(rad, axis=-2) * g).max(axis=-1)
    holder = iv.up(np.sqrt(iv.up(rows * cols)))
    return np.minimum(fro, holder)


def point_norm_upper(a: np.ndarray, *, symmetric: bool) -> np.ndarray:
    """Certified upper bound of ‖A‖₂ for float matrices ``a`` (..., n, n); inf if none.

    A symmetric A: ``max(λmax(A), −λmin(A))``, each certified. A general one: λmax of
    ``[[0, A], [Aᵀ, 0]]``, whose eigenvalues are ±σ_i(A) (and zeros).
    """
    if symmetric:
        return np.maximum(-lambda_min_point(-a), -lambda_min_point(a))
    n = a.shape[-1]
    big = np.zeros((*a.shape[:-2], 2 * n, 2 * n))
    big[..., :n, n:] = a
    big[..., n:, :n] = np.swapaxes(a, -1, -2)
    with np.errstate(invalid="ignore", over="ignore"):
        finite = np.isfinite(a).all(axis=(-1, -2))
        sigma = float_norms(np.where(finite[..., None, None], a, 0.0))  # cheaper than 2n×2n
    return -lambda_min_point(-big, guess=-sigma)


GRAM_MARGINS = (1e-3, 4e-3, 1.6e-2, 6.4e-2, 0.25)
"""Relative margins over the power-iteration estimate of λ_max(AᵀA) tried in turn by
:func:`gram_norm_upper` (a matrix none certifies takes :func:`point_norm_upper`)."""
GRAM_ITERATIONS = 12
"""Power iterations on AᵀA for that estimate (only the tightness depends on it)."""


def gram_norm_upper(a: np.ndarray, margins: tuple[float, ...] = GRAM_MARGINS) -> np.ndarray:
    """Certified upper bound of ‖A‖₂ for float matrices ``a`` (..., n, n), cheaply.

    With G = AᵀA and Ĝ its floating-point product (upper triangle mirrored),
    ``|G − Ĝ| ≤ E = γ_n |A|ᵀ|A|`` entrywise (Higham §3.5), so ``G ⪯ Ĝ + diag(E·1)``
    (Gershgorin on the symmetric G − Ĝ). A t with ``t² I − Ĝ − diag(E·1) ⪰ 0``, certified
    by one Cholesky (:func:`~rctcert.prove.eig.certified_psd`, its diagonal rounded down),
    gives ‖A‖₂ ≤ t. t² is a power-iteration estimate of λ_max(Ĝ) times 1 + m for each
    margin m of ``margins`` (default :data:`GRAM_MARGINS`); where none certifies, the
    embedding bound of :func:`point_norm_upper` (an SVD and a 2n × 2n eigenvalue bound,
    ~8× the cost).
    """
    a = np.asarray(a, dtype=float)
    lead, n = a.shape[:-2], a.shape[-1]
    flat = a.reshape(-1, n, n)
    finite = np.isfinite(flat).all(axis=(-1, -2))
    flat = np.where(finite[:, None, None], flat, 0.0)
    at = np.swapaxes(flat, -1, -2)
    g = at @ flat
    g = np.triu(g) + np.swapaxes(np.triu(g, 1), -1, -2)
    ab = np.abs(flat)
    # γ_n (1 + 2γ_n): the product's own rounding is inside _gamma's 10 % margin
    err = iv.up(iv.up(np.swapaxes(ab, -1, -2) @ ab) * (_gamma(n) * (1.0 + 2.0 * _gamma(n)))
                + TINY)
    erow = iv.up(iv.up(err.sum(axis=-1) * (1.0 + _gamma(n))) + TINY)
    x = np.sqrt(np.einsum("kij,kij->kj", flat, flat)) + 1e-300  # column norms: a start
    for _ in range(GRAM_ITERATIONS):
        x = np.einsum("kij,kj->ki", g, x)
        x = x / np.maximum(np.abs(x).max(axis=-1, keepdims=True), 1e-300)
    est = np.einsum("ki,kij,kj->k", x, g, x) / np.maximum(np.einsum("ki,ki->k", x, x), 1e-300)
    est = np.maximum(est, 0.0)
    out = np.full(flat.shape[0], np.inf)
    todo = np.flatnonzero(finite)
    ii = np.arange(n)
    for margin in margins:
        if not todo.size:
            break
        t2 = iv.up(est[todo] * (1.0 + margin) + TINY)
        b = -g[todo]
        b[:, ii, ii] = iv.down(iv.down(t2[:, None] - g[todo][:, ii, ii]) - erow[todo])
        ok = certified_psd(b)
        out[todo[ok]] = iv.up(np.sqrt(t2[ok]))
        todo = todo[~ok]
    if todo.size:
        out[todo] = point_norm_upper(flat[todo], symmetric=False)
    return out.reshape(lead)


NORM_MARGINS = GRAM_MARGINS[:3]
"""The margins :func:`norm_upper` tries before the embedding bound: at most 0.8 % above
the norm (:data:`GRAM_MARGINS`' last two allow 3 % and 12 %). On 1 024 random ur5 cells
(0.02–0.8 rad) the velocity bounds are at most 0.27 % above the embedding's, and 1.1×
(‖Ṁ_c‖) to 1.45× (‖ΔC‖) cheaper a cell."""


def norm_upper(lo: np.ndarray, hi: np.ndarray, *, symmetric: bool) -> np.ndarray:
    """Upper bound of ‖A‖₂ over every A in the interval matrices ``[lo, hi]`` (..., n, n).

    A symmetric interval matrix (``symmetric``) is read as the symmetric matrices in it.
    """
    mid, rad = iv.mid_rad(lo, hi)
    if symmetric:
        # |S_ij − ½(mid_ij + mid_ji)| ≤ max(rad_ij, rad_ji) for symmetric S; plus the
        # rounding of the average (≤ one ulp).
        mid_s = 0.5 * (mid + np.swapaxes(mid, -1, -2))
        rad = iv.up(np.maximum(rad, np.swapaxes(rad, -1, -2)) + np.spacing(np.abs(mid_s)))
        mid = mid_s
    with np.errstate(invalid="ignore", over="ignore"):
        out = iv.up(gram_norm_upper(mid, NORM_MARGINS) + radius_norm_upper(rad))
    return np.where(np.isnan(out), np.inf, out)



def float_norms(a: np.ndarray) -> np.ndarray:
    """‖A‖₂ in floating point (largest singular value) of (..., n, n); not a bound."""
    return np.linalg.svd(a, compute_uv=False)[..., 0]


__all__ = ["CORIOLIS", "KINDS", "MDOT", "MDOT_DIAGONAL", "apply", "float_norms", "gram_norm_upper",
           "mag_apply", "norm_upper", "point_norm_upper", "radius_norm_upper"]
