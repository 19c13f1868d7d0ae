"""Small dense eigenproblems in bulk: spectral norms at velocity vertices, eigenvalue extremes.

The engine's time goes to many small (n = 2..16) symmetric eigenproblems. numpy solves them
one LAPACK call per matrix, and the vertex contractions in front of them materialise
``(N, P, K, n, n)`` arrays. Here a short hand-written C loop does, per matrix and vertex,
the contraction ``Σ_j v_j Γ[:, :, j]``, the Gram matrix, a Householder reduction to
tridiagonal form and then, for the extreme eigenvalue wanted, Laguerre's iteration on the
characteristic polynomial, with no temporary larger than one n×n matrix.

Why Laguerre. For a symmetric tridiagonal the characteristic polynomial has only real
roots, and Laguerre's iteration started above the largest (at the Gershgorin bound)
decreases monotonically to it, cubically: ~3.5 sweeps of the three-term recurrence per
eigenvalue on the engine's matrices, none of them dividing. Bisection needs ~50 sweeps of
dependent divisions and implicit QL (LAPACK ``dsterf``) needs all n eigenvalues, each ~3×
slower here. Where Laguerre is slow (a cluster of nearly equal top eigenvalues makes it
linear) it stops after 16 steps and implicit QL with Wilkinson shifts takes over.

Accuracy. Each matrix is first scaled by a power of two (exact) so that its largest entry
lies in [1/2, 1): nothing overflows or underflows, and results are exactly scale-equivariant.
The reduction is backward stable; off-diagonals below ``n·eps·‖T‖`` are deflated and the
iteration stops at steps below ``eps·‖T‖``, so each eigenvalue carries an absolute error of
a small multiple of ``n·eps·‖A‖``. For the largest eigenvalue of a Gram matrix and for the
spectral radius of a symmetric matrix that is a relative error: spectral norms agree with
``np.linalg.norm(·, 2)`` (SVD) to ~1e-15 relative (1.3e-14 at worst, for clustered top
singular values: the rounding of the Gram matrix itself, which numpy's Gram route shares).
The smallest eigenvalue is accurate to ``eps·‖A‖`` absolutely, as LAPACK's is, so its
relative accuracy degrades with the condition number.

One kernel is not an eigenproblem: :func:`vertex_sq_norm_max`, the largest squared norm of
an affine vector family over the 2^K vertices of a parameter box, walked in Gray-code order
(its own docstring states its method and accuracy).

Like the batch loops of :mod:`rctcert.dynamics.batch`, the C source is compiled once and
cached by its hash under :func:`rctcert.native.build.cache_dir`, with the same flags, and
is single-threaded (the engine
forks worker processes). Without a compiler (or with ``RCTCERT_NO_COMPILE=1``), for
``n > 16``, or when the C kernel meets a non-finite matrix (the whole call then goes to
numpy, which raises or returns NaN as it does today), numpy computes the same quantities
with the same scaling; the two paths agree to ~1e-15 relative.
"""

from __future__ import annotations

import ctypes
from collections.abc import Callable
from typing import Literal

import numpy as np

from rctcert.native.build import LazyLibrary, compiler, native_source, shared_library
from rctcert.ties import worst_index

N_MAX = 21
"""Largest matrix size the C kernels handle (numpy takes over above it): the most moving
joints rctcert takes (``rctcert.bounds.budget.MAX_VELOCITY_JOINTS``), so that every robot's
norms and the vertex pruning (:mod:`rctcert.bounds.pruning`) run in C. Must equal ``NMAX``
in kernels.c. At 32 the clustered-singular-value tests of tests/test_kernels.py miss their
1e-12 relative tolerance (1.8e-11), so the size stops at what is used and tested."""

Backend = Literal["auto", "c", "numpy"]

_CHUNK_ELEMENTS = 1 << 22
"""Doubles of temporaries the numpy fallback allows itself per step (32 MB)."""

_SOURCE = native_source("kernels.c")
"""The C kernels (``rctcert/native/kernels.c``)."""



def _build() -> ctypes.CDLL | None:
    """Compile (or load from the cache) the kernel library; None when it cannot be built."""
    lib = shared_library(_SOURCE, "rct_kernels")
    if lib is None:
        return None
    arr = np.ctypeslib.ndpointer(np.float64, flags="C_CONTIGUOUS")
    long = ctypes.c_long
    lib.rct_vertex_spectral_norms.argtypes = [arr, arr, arr, long, long, long]
    lib.rct_vertex_sym_abs_max.argtypes = [arr, arr, arr, long, long, long]
    lib.rct_sym_eig_extremes.argtypes = [arr, arr, arr, long, long]
    lib.rct_vertex_sq_norm_max.argtypes = [
        arr, arr, arr, arr, np.ctypeslib.ndpointer(np.longlong, flags="C_CONTIGUOUS"), arr,
        long, long, long]
    lib.rct_vertex_norm_combine.argtypes = [arr, arr, arr, arr, long, long, long, long, long]
    for fn in (lib.rct_vertex_spectral_norms, lib.rct_vertex_sym_abs_max,
               lib.rct_sym_eig_extremes, lib.rct_vertex_sq_norm_max,
               lib.rct_vertex_norm_combine):
        fn.restype = long
    return lib


_library = LazyLibrary(_build)
"""The compiled kernels, built on first use; None without a compiler."""


def available() -> bool:
    """True when the C kernels are (or can be) compiled and loaded; builds them if needed."""
    return _library() is not None


def _select(backend: Backend, n: int) -> ctypes.CDLL | None:
    if backend not in ("auto", "c", "numpy"):
        raise ValueError(f"backend must be 'auto', 'c' or 'numpy', not {backend!r}")
    if backend == "numpy":
        return None
    lib = _library() if n <= N_MAX else None
    if lib is None and backend == "c":
        raise RuntimeError(f"compiled kernels unavailable (n = {n}, compiler = {compiler()})")
    return lib


def _as_batch(x: np.ndarray, trailing: int, name: str) -> tuple[np.ndarray, tuple[int, ...]]:
    """C-contiguous float64 copy-if-needed of ``x``, and its leading shape."""
    x = np.ascontiguousarray(x, dtype=np.float64)
    if (x.ndim < trailing or len(set(x.shape[x.ndim - trailing:])) != 1
            or x.shape[-1] == 0):
        raise ValueError(f"{name}: expected shape (..., {', '.join('n' * trailing)}), "
                         f"got {x.shape}")
    return x, x.shape[: x.ndim - trailing]


def _as_vertices(vertices: np.ndarray, n: int) -> np.ndarray:
    v = np.ascontiguousarray(vertices, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] != n:
        raise ValueError(f"vertices: expected shape (P, {n}), got {v.shape}")
    return v


def _pow2_exponent(mx: np.ndarray) -> np.ndarray:
    """Exponent e with ``mx · 2^-e`` in [1/2, 1) (0 where mx is 0), as in the C kernels."""
    return np.frexp(mx)[1]


def _spectral_norms_numpy(a: np.ndarray) -> np.ndarray:
    """``‖a‖₂`` per matrix as sqrt(λmax(aᵀa)), after an exact power-of-two scaling."""
    ex = _pow2_exponent(np.abs(a).max(axis=(-1, -2)))
    a = np.ldexp(a, -ex[..., None, None])
    top = np.linalg.eigvalsh(np.swapaxes(a, -1, -2) @ a)[..., -1]
    return np.ldexp(np.sqrt(np.maximum(top, 0.0)), ex)


def _rows_per_chunk(per_row: int) -> int:
    return max(1, _CHUNK_ELEMENTS // max(per_row, 1))


def _sym_abs_max_numpy(a: np.ndarray) -> np.ndarray:
    """Max |λ| of sym(a) for a batch ``(..., n, n)``."""
    eig = np.linalg.eigvalsh(0.5 * (a + np.swapaxes(a, -1, -2)))
    return np.maximum(np.abs(eig[..., 0]), np.abs(eig[..., -1]))


def _per_vertex(x: np.ndarray, vertices: np.ndarray, what: str, c_name: str,
                reduce_numpy: Callable[[np.ndarray], np.ndarray], backend: Backend
                ) -> np.ndarray:
    """``reduce(Σ_j v_j x[..., :, :, j])`` for every vertex v: in C, else in numpy chunks.

    ``c_name`` is the C entry point computing the same reduction in one pass.
    """
    x, lead = _as_batch(x, 3, what)
    n = x.shape[-1]
    v = _as_vertices(vertices, n)
    flat = x.reshape(-1, n, n, n)
    nb, npv = flat.shape[0], v.shape[0]
    out = np.empty((nb, npv))
    lib = _select(backend, n)
    if nb * npv == 0:
        return out.reshape(*lead, npv)
    if lib is not None and getattr(lib, c_name)(flat, v, out, nb, npv, n) == 0:
        return out.reshape(*lead, npv)
    step = _rows_per_chunk(2 * npv * n * n)
    for lo in range(0, nb, step):
        a = np.moveaxis(np.tensordot(flat[lo:lo + step], v, axes=([3], [1])), -1, 1)
        out[lo:lo + step] = reduce_numpy(a)
    return out.reshape(*lead, npv)


def vertex_spectral_norms(gamma: np.ndarray, vertices: np.ndarray, *,
                          backend: Backend = "auto") -> np.ndarray:
    """``‖Σ_j v_j Γ[..., :, :, j]‖₂`` for every leading index and every vertex v.

    Args:
        gamma: ``(..., n, n, n)``, e.g. Christoffel symbols ``Γ[..., i, j, k]`` so that the
            Coriolis matrix at velocity v is ``Σ_k Γ[..., :, :, k] v_k``.
        vertices: ``(P, n)``.
        backend: ``"auto"`` (C when available), ``"c"`` (raise if unavailable) or ``"numpy"``.

    Returns:
        ``(..., P)``: the largest singular value, as ``sqrt(λmax(AᵀA))``.

    """
    return _per_vertex(gamma, vertices, "gamma", "rct_vertex_spectral_norms",
                       _spectral_norms_numpy, backend)


def vertex_sym_abs_max(d: np.ndarray, vertices: np.ndarray, *,
                       backend: Backend = "auto") -> np.ndarray:
    """``max |λ(S)|`` with ``S = sym(Σ_j v_j d[..., :, :, j])``, ``sym(X) = (X + Xᵀ)/2``.

    For ``d[..., i, l, j] = ∂_j M_il`` this is ``‖Ṁ‖₂`` at velocity v (Ṁ is symmetric; the
    symmetrisation only removes rounding asymmetry).

    Args:
        d: ``(..., n, n, n)``.
        vertices: ``(P, n)``.
        backend: ``"auto"``, ``"c"`` or ``"numpy"`` (see :func:`vertex_spectral_norms`).

    Returns:
        ``(..., P)``.

    """
    return _per_vertex(d, vertices, "d", "rct_vertex_sym_abs_max", _sym_abs_max_numpy, backend)


def sym_eig_extremes(a: np.ndarray, *, backend: Backend = "auto"
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Smallest and largest eigenvalue of each symmetric matrix of ``a`` ``(..., n, n)``.

    Only the lower triangle is read, as by ``np.linalg.eigvalsh``.

    Returns:
        ``(lmin, lmax)``, each of shape ``a.shape[:-2]``.

    """
    a, lead = _as_batch(a, 2, "a")
    n = a.shape[-1]
    flat = a.reshape(-1, n, n)
    nb = flat.shape[0]
    lmin, lmax = np.empty(nb), np.empty(nb)
    lib = _select(backend, n)
    if nb == 0:
        return lmin.reshape(lead), lmax.reshape(lead)
    if lib is None or lib.rct_sym_eig_extremes(flat, lmin, lmax, nb, n) != 0:
        step = _rows_per_chunk(2 * n * n)
        for lo in range(0, nb, step):
            eig = np.linalg.eigvalsh(flat[lo:lo + step])
            lmin[lo:lo + step], lmax[lo:lo + step] = eig[:, 0], eig[:, -1]
    return lmin.reshape(lead), lmax.reshape(lead)


K_MAX = 30
"""Most parameter directions :func:`vertex_sq_norm_max` walks in C (``KMAX`` in kernels.c);
numpy takes over above it (2^30 vertices per entry are beyond any vertex budget anyway)."""


def sign_rows(k: int) -> np.ndarray:
    """``(2^k, k)`` ±1 rows, the first sign varying slowest, +1 first.

    Bit ``k-1-j`` of a row's index is set when its sign j is -1: the order of
    :func:`rctcert.bounds.vertices.sign_patterns` (built on this one) and of the kernels'
    pattern indices.
    """
    bits = (np.arange(2**k)[:, None] >> np.arange(k - 1, -1, -1)) & 1
    return 1.0 - 2.0 * bits


def _sq_norm_max_numpy(base: np.ndarray, dirs: np.ndarray, radii: np.ndarray,
                       out: np.ndarray, arg: np.ndarray) -> None:
    """The enumeration as one matrix product per chunk: ``(σ·r) @ dirs + base``, squared."""
    nb, k, n = dirs.shape
    pats = sign_rows(k) * radii
    step = _rows_per_chunk(2 * len(pats) * n)
    for lo in range(0, nb, step):
        d = dirs[lo:lo + step]
        flat = np.moveaxis(d, 1, 0).reshape(k, len(d) * n)  # (K, b·n)
        vecs = (pats @ flat + base[lo:lo + step].reshape(-1)).reshape(len(pats), len(d), n)
        sq = np.einsum("sbi,sbi->sb", vecs, vecs)
        arg[lo:lo + step] = np.argmax(sq, axis=0)
        out[lo:lo + step] = sq.max(axis=0)


def vertex_sq_norm_max(base: np.ndarray, dirs: np.ndarray, radii: np.ndarray, *,
                       backend: Backend = "auto") -> tuple[np.ndarray, np.ndarray]:
    """``max_σ ‖base + Σ_k σ_k r_k dirs[..., k, :]‖²`` over all ``σ ∈ {±1}^K``, and where.

    The exact vertex enumeration of a norm affine in a box of K parameters (half-widths
    ``radii``), e.g. ``‖A(ΔM(θ) q̈_d + Δg(θ))‖`` at one q̈_d vertex
    (:mod:`rctcert.bounds.residual`).

    In C the 2^K vertices are walked in Gray-code order, one axpy of length n per vertex
    instead of numpy's K, with no temporary beyond one vector and a row of 2^K walked
    values; the walked values only select candidates. Accuracy guaranteed: the C value is
    *exactly* (bit for bit) the largest of the vertices' direct values ``fl(Σ_i v_i²)``,
    ``v_i = base_i + Σ_k ±fl(r_k dirs_ki)`` summed in order k = 0, 1, ..., because every
    vertex whose walked value is within twice the walk's rounding bound of the walked
    maximum (``8(2K + 2^K + n + 1) u
    Σ_i V_i²``, ``V_i = |base_i| + Σ_k r_k |dirs_ki|``, u = 2⁻⁵³) is re-evaluated directly.
    So it does not depend on the walk, the chunking or the worker, and each direct value is
    within ``(2K + n + 2) u Σ_i V_i²`` of the exact squared norm of that vertex (at most
    ``(K + 1)`` times that relative to the maximum, since the maximum is at least the mean
    ``‖base‖² + Σ_k r_k²‖dirs_k‖²``): at most 5e-14 relative for K ≤ 10, n ≤ 21 (a few
    1e-16 seen on the shipped specs). numpy (``pats @ dirs`` in BLAS's summation order)
    carries the same kind of error, so the two paths agree to that accuracy; they may name
    different patterns only where vertices tie to it. Non-finite data, ``n > N_MAX``,
    ``K > K_MAX`` or no compiler: the whole call runs in numpy.

    Args:
        base: ``(..., n)``.
        dirs: ``(..., K, n)``, the K parameter directions per entry.
        radii: ``(K,)`` half-widths (≥ 0).
        backend: ``"auto"``, ``"c"`` or ``"numpy"`` (see :func:`vertex_spectral_norms`).

    Returns:
        ``(value, pattern)``, each of shape ``base.shape[:-1]``: the largest squared norm
        and the index of the first pattern attaining it among
        :func:`rctcert.bounds.vertices.sign_patterns` ``(K)`` (the C path's first in that
        order among equal direct values; numpy's ``argmax``).

    """
    base = np.ascontiguousarray(base, dtype=np.float64)
    dirs = np.ascontiguousarray(dirs, dtype=np.float64)
    radii = np.ascontiguousarray(radii, dtype=np.float64)
    if base.ndim < 1 or dirs.ndim < 2 or dirs.shape[:-2] + dirs.shape[-1:] != base.shape:
        raise ValueError(f"dirs: expected shape (..., K, n) with base's (..., n) = "
                         f"{base.shape}, got {dirs.shape}")
    lead, n, k = base.shape[:-1], base.shape[-1], dirs.shape[-2]
    if radii.shape != (k,):
        raise ValueError(f"radii: expected shape ({k},), got {radii.shape}")
    nb = int(np.prod(lead))
    flat_b, flat_d = base.reshape(nb, n), dirs.reshape(nb, k, n)
    out, arg = np.empty(nb), np.empty(nb, dtype=np.longlong)
    lib = _select(backend, n)
    if k > K_MAX:
        if backend == "c":
            raise RuntimeError(f"compiled kernels unavailable for K = {k} > {K_MAX}")
        lib = None
    if nb == 0:
        return out.reshape(lead), arg.reshape(lead)
    work = np.empty(2**k) if lib is not None else np.empty(0)
    if lib is None or lib.rct_vertex_sq_norm_max(flat_b, flat_d, radii, out, arg, work,
                                                 nb, k, n) != 0:
        _sq_norm_max_numpy(flat_b, flat_d, radii, out, arg)
    return out.reshape(lead), arg.reshape(lead)


S_MAX = 26
"""Most columns :func:`vertex_norm_combine_max` walks in C (2^25 patterns per entry)."""


def _norm_combine_numpy(cols: np.ndarray, weights: np.ndarray, reduce: str) -> np.ndarray:
    """``f`` at every pattern, ``(b, P)``: one matrix product per term, as numpy sums it."""
    pats = sign_rows(cols.shape[-1])[: 2 ** max(cols.shape[-1] - 1, 0)]
    y = cols @ pats.T  # (b, L, m, P)
    norms = np.sqrt(np.einsum("blmp,blmp->blp", y, y)) * weights[:, None]
    return norms.sum(axis=1) if reduce == "sum" else norms.max(axis=1)


def vertex_norm_combine_max(cols: np.ndarray, weights: np.ndarray, reduce: str, *,
                            backend: Backend = "auto") -> tuple[np.ndarray, np.ndarray]:
    """``max_g reduce_l w_l ‖Σ_c σ_c(g) cols[..., l, :, c]‖`` over the sign patterns, and where.

    The exact vertex enumeration of a sum (or max) of vector seminorms over a box whose
    half-widths are already in the columns: ``cols[..., c] = d_c X[..., c]``
    (:class:`rctcert.bounds.velocity.VelocityBox` for torques linear in q̈_d, say). The
    patterns are those of :func:`rctcert.bounds.vertices.sign_patterns` ``(s,
    symmetric=True)``: the first column's sign +1, the function being even.

    In C the patterns are walked in Gray-code order (one signed column added per term and
    pattern, instead of a matrix product over every column), and each pattern the walk
    puts within twice its proven rounding bound of the top, or within the ties window of
    :data:`rctcert.ties.DIGITS` digits, is re-evaluated directly (``kernels.c``). So the
    value is the largest direct value, independent of the walk and of the chunking, and
    the index is :func:`rctcert.ties.worst_index` over the direct values. numpy (a matrix
    product per term, in BLAS's summation order) agrees with it to rounding (a few ulps of
    the terms' scale); the two may name different patterns only where patterns tie to
    that. Non-finite data, ``s > S_MAX`` or no compiler: numpy.

    Args:
        cols: ``(..., L, m, s)``: L terms of m rows, s columns.
        weights: ``(L,)``, non-negative and finite.
        reduce: ``"sum"`` or ``"max"`` over the terms.
        backend: ``"auto"``, ``"c"`` or ``"numpy"`` (see :func:`vertex_spectral_norms`).

    Returns:
        ``(value, index)``, each of shape ``cols.shape[:-3]``.

    """
    cols = np.ascontiguousarray(cols, dtype=np.float64)
    weights = np.ascontiguousarray(weights, dtype=np.float64)
    if cols.ndim < 3 or weights.shape != (cols.shape[-3],):
        raise ValueError(f"cols: expected (..., L, m, s) with L = len(weights) = "
                         f"{weights.shape}, got {cols.shape}")
    if reduce not in ("sum", "max"):
        raise ValueError(f"reduce must be 'sum' or 'max', not {reduce!r}")
    if not np.all(np.isfinite(weights) & (weights >= 0)):
        raise ValueError("weights must be finite and non-negative")
    lead, (n_l, m, n_s) = cols.shape[:-3], cols.shape[-3:]
    nb = int(np.prod(lead))
    flat = cols.reshape(nb, n_l, m, n_s)
    value, index = np.zeros(nb), np.zeros(nb, dtype=np.int64)
    if n_s == 0 or nb == 0:
        return value.reshape(lead), index.reshape(lead)
    lib = _select(backend, 1) if n_s <= S_MAX else None  # no size limit on L, m here
    if lib is None and backend == "c":
        raise RuntimeError(f"compiled kernels unavailable for s = {n_s} > {S_MAX}")
    count = 2 ** (n_s - 1)
    work = np.empty((2 * (n_s - 1) + 1) * n_l * m) if lib is not None else np.empty(0)
    step = max(1, _CHUNK_ELEMENTS // max(1, count * (1 if lib is not None else n_l * m)))
    for lo in range(0, nb, step):
        x = np.ascontiguousarray(flat[lo:lo + step])
        vals = np.empty((len(x), count))
        if lib is None or lib.rct_vertex_norm_combine(
                x, weights, vals, work, len(x), n_l, m, n_s, int(reduce == "max")) != 0:
            vals = _norm_combine_numpy(x, weights, reduce)
        value[lo:lo + step] = vals.max(axis=1)
        index[lo:lo + step] = worst_index(vals, axis=1)
    return value.reshape(lead), index.reshape(lead)
