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
import os
from collections.abc import Callable
from typing import Literal

import numpy as np

from rctcert.native.build import compiler, native_source, shared_library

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

_LIB: ctypes.CDLL | None = None
_LIB_FAILED = False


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
    for fn in (lib.rct_vertex_spectral_norms, lib.rct_vertex_sym_abs_max,
               lib.rct_sym_eig_extremes):
        fn.restype = long
    return lib


def _library() -> ctypes.CDLL | None:
    """The compiled kernels, built on first use; None without a compiler."""
    global _LIB, _LIB_FAILED
    if os.environ.get("RCTCERT_NO_COMPILE") == "1":
        return None
    if _LIB is None and not _LIB_FAILED:
        _LIB = _build()
        _LIB_FAILED = _LIB is None
    return _LIB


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
