"""``rctcert.native.kernels`` against numpy (SVD and eigvalsh) on hard small eigenproblems."""

from __future__ import annotations

import os
import subprocess
import sys
import tracemalloc
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from rctcert.bounds.vertices import contract, spectral_norm
from rctcert.native import kernels

TOL = {
    # Largest singular value / spectral radius: both routes are backward stable with an
    # absolute error of a few n·eps·‖A‖, i.e. ~1e-15 relative (worst seen: 1.3e-14, for the
    # Gram route against the SVD on clustered top singular values). The brief asks 1e-12.
    "rtol": 1e-12,
}

SIZES = (2, 3, 6, 7, 12, 16, 21)
FAMILIES = ("gauss", "rank1", "rank_half", "zero", "sparse", "orthogonal", "repeated",
            "cluster", "graded", "integer", "tiny", "huge", "extreme")

needs_c = pytest.mark.skipif(not kernels.available(), reason="no C compiler")


def _orthogonal(rng: np.random.Generator, size: int, n: int) -> np.ndarray:
    q, r = np.linalg.qr(rng.normal(size=(size, n, n)))
    return q * np.sign(np.diagonal(r, axis1=-2, axis2=-1))[:, None, :]


def matrices(family: str, n: int, size: int = 60, seed: int = 0) -> np.ndarray:
    """``size`` n×n (not necessarily symmetric) matrices of a hard kind."""
    rng = np.random.default_rng([seed, n, FAMILIES.index(family)])
    u, w = _orthogonal(rng, size, n), _orthogonal(rng, size, n)

    def with_singular_values(s: np.ndarray) -> np.ndarray:
        return (u * s[:, None, :]) @ w

    if family == "gauss":
        return rng.normal(size=(size, n, n))
    if family == "rank1":
        return rng.normal(size=(size, n, 1)) @ rng.normal(size=(size, 1, n))
    if family == "rank_half":
        r = max(1, n // 2)
        return rng.normal(size=(size, n, r)) @ rng.normal(size=(size, r, n))
    if family == "zero":
        return np.zeros((size, n, n))
    if family == "sparse":
        a = rng.normal(size=(size, n, n)) * (rng.uniform(size=(size, n, n)) < 0.2)
        a[::3] = 0.0
        return a
    if family == "orthogonal":  # all singular values equal
        return 3.0 * u
    if family == "repeated":  # singular values 1 and 1/2, each about n/2 times
        s = np.where(np.arange(n) < (n + 1) // 2, 1.0, 0.5)
        return with_singular_values(np.broadcast_to(s, (size, n)).copy())
    if family == "cluster":  # top singular values within 1e-16..1e-4 of each other
        s = 1.0 - 10.0 ** rng.uniform(-16, -4, size=(size, 1)) * rng.uniform(size=(size, n))
        s[:, 0] = 1.0
        return with_singular_values(s)
    if family == "graded":
        s = 10.0 ** rng.uniform(-12, 0, size=(size, n))
        s[:, 0] = 1.0
        return with_singular_values(s)
    if family == "integer":
        return rng.integers(-2, 3, size=(size, n, n)).astype(float)
    if family == "tiny":
        return 1e-8 * rng.normal(size=(size, n, n))
    if family == "huge":
        return 1e8 * rng.normal(size=(size, n, n))
    if family == "extreme":  # squares would overflow or underflow without scaling
        return rng.normal(size=(size, n, n)) * 10.0 ** rng.choice([-200.0, 200.0], (size, 1, 1))
    raise KeyError(family)


def _svd_norm(a: np.ndarray) -> np.ndarray:
    """Reference ‖a‖₂ by SVD, scaled so that 1e±200 entries neither overflow nor underflow."""
    scale = np.abs(a).max(axis=(-2, -1), keepdims=True)
    scale = np.where(scale > 0, scale, 1.0)
    return np.linalg.norm(a / scale, 2, axis=(-2, -1)) * scale[..., 0, 0]


def _eigvalsh(a: np.ndarray) -> np.ndarray:
    scale = np.abs(a).max(axis=(-2, -1), keepdims=True)
    scale = np.where(scale > 0, scale, 1.0)
    return np.linalg.eigvalsh(a / scale) * scale[..., 0]


def _gamma_with_vertices(a: np.ndarray, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Γ (size, n, n, n) and vertices V whose first vertex contracts Γ to exactly ``a``.

    The other vertices are random ±1 combinations, so the contraction itself is tested too.
    """
    rng = np.random.default_rng(seed)
    gamma = rng.normal(size=a.shape + (n,)) * np.abs(a).max(axis=(-2, -1))[:, None, None, None]
    gamma[..., 0] = a
    v = np.vstack([np.eye(1, n), rng.choice([-1.0, 1.0], size=(4, n)), np.zeros((1, n))])
    gamma[np.all(a == 0, axis=(-2, -1))] = 0.0  # keep the zero family all zero
    return gamma, v


def _assert_close(actual: np.ndarray, desired: np.ndarray, scale: np.ndarray) -> None:
    """``|actual - desired| <= rtol · scale`` elementwise (scale: the quantity's magnitude)."""
    err = np.abs(actual - desired)
    bad = err > TOL["rtol"] * scale
    assert not bad.any(), (f"max error {np.max(err / np.where(scale > 0, scale, 1.0)):.2e} "
                           f"relative at {np.argwhere(bad)[:3].tolist()}")


@contextmanager
def force_ql() -> Iterator[None]:
    """Run the C kernels with the implicit-QL eigenvalue path only (no Laguerre)."""
    lib = kernels._library()
    assert lib is not None
    lib.rct_set_force_ql(1)
    try:
        yield
    finally:
        lib.rct_set_force_ql(0)


BACKENDS = [pytest.param("c", marks=needs_c), "numpy", pytest.param("ql", marks=needs_c)]


def _run(backend: str, fn: Callable[..., Any], *args: np.ndarray) -> Any:
    if backend == "ql":
        with force_ql():
            return fn(*args, backend="c")
    return fn(*args, backend=backend)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("family", FAMILIES)
@pytest.mark.parametrize("n", SIZES)
def test_spectral_norms_match_svd(n: int, family: str, backend: str) -> None:
    a = matrices(family, n)
    gamma, v = _gamma_with_vertices(a, n, seed=n)
    got = _run(backend, kernels.vertex_spectral_norms, gamma, v)
    assert got.shape == (len(a), len(v))
    c = np.einsum("bilj,pj->bpil", gamma, v)  # exact for the first and the zero vertex
    c[:, 0] = a
    ref = _svd_norm(c)
    _assert_close(got, ref, ref)
    assert np.all(got[:, -1] == 0.0)  # zero vertex
    if family == "zero":
        assert np.all(got == 0.0)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("family", FAMILIES)
@pytest.mark.parametrize("n", SIZES)
def test_sym_eig_extremes_match_eigvalsh(n: int, family: str, backend: str) -> None:
    a = matrices(family, n)
    sym = 0.5 * (a + np.swapaxes(a, -1, -2))
    if family == "orthogonal":  # eigenvalues 2cos θ in pairs: repeated, for a symmetric input
        sym = a + np.swapaxes(a, -1, -2)
    lmin, lmax = _run(backend, kernels.sym_eig_extremes, sym)
    ev = _eigvalsh(sym)
    radius = np.abs(ev).max(axis=-1)
    _assert_close(lmin, ev[:, 0], radius)
    _assert_close(lmax, ev[:, -1], radius)
    assert np.all(lmin <= lmax)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("family", FAMILIES)
@pytest.mark.parametrize("n", SIZES)
def test_vertex_sym_abs_max_matches_eigvalsh(n: int, family: str, backend: str) -> None:
    a = matrices(family, n)
    gamma, v = _gamma_with_vertices(a, n, seed=n + 1)
    d = 0.5 * (gamma + np.swapaxes(gamma, 1, 2))  # symmetric in its first two axes
    got = _run(backend, kernels.vertex_sym_abs_max, d, v)
    s = np.einsum("bilj,pj->bpil", d, v)
    s = 0.5 * (s + np.swapaxes(s, -1, -2))
    ref = np.abs(_eigvalsh(s)).max(axis=-1)
    _assert_close(got, ref, ref)


@needs_c
@pytest.mark.parametrize("family", FAMILIES)
@pytest.mark.parametrize("n", SIZES)
def test_compiled_and_numpy_paths_agree(n: int, family: str) -> None:
    a = matrices(family, n, seed=7)
    gamma, v = _gamma_with_vertices(a, n, seed=3)
    for fn, arg in ((kernels.vertex_spectral_norms, gamma),
                    (kernels.vertex_sym_abs_max, 0.5 * (gamma + np.swapaxes(gamma, 1, 2)))):
        c, ref = fn(arg, v, backend="c"), fn(arg, v, backend="numpy")
        _assert_close(c, ref, ref)
    sym = a + np.swapaxes(a, -1, -2)
    c_lo, c_hi = kernels.sym_eig_extremes(sym, backend="c")
    n_lo, n_hi = kernels.sym_eig_extremes(sym, backend="numpy")
    radius = np.maximum(np.abs(n_lo), np.abs(n_hi))
    _assert_close(c_lo, n_lo, radius)
    _assert_close(c_hi, n_hi, radius)


@pytest.mark.parametrize("backend", BACKENDS)
def test_engine_route_is_reproduced(backend: str) -> None:
    """Drop-in for ``spectral_norm(contract(Γ, V, out_axis=1))`` and the Ṁ route of bounds.py."""
    rng = np.random.default_rng(5)
    n, k, p = 6, 4, 32
    gamma = rng.normal(size=(9, k, n, n, n))
    v = rng.choice([-1.0, 1.0], size=(p, n)) * rng.uniform(0.5, 2.0, size=n)
    old = spectral_norm(contract(gamma, v, out_axis=1))  # (N, P, K)
    new = np.moveaxis(_run(backend, kernels.vertex_spectral_norms, gamma, v), -1, 1)
    _assert_close(new, old, old)
    dm = rng.normal(size=(9, n, n, n))
    dm = dm + np.swapaxes(dm, 1, 2)
    old_md = np.abs(np.linalg.eigvalsh(contract(dm, v, out_axis=1))).max(axis=-1)
    _assert_close(_run(backend, kernels.vertex_sym_abs_max, dm, v), old_md, old_md)


def test_shapes_and_conversions() -> None:
    rng = np.random.default_rng(1)
    gamma = rng.normal(size=(2, 3, 4, 4, 4, 4))
    v = rng.normal(size=(5, 4))
    assert kernels.vertex_spectral_norms(gamma, v).shape == (2, 3, 4, 5)
    assert kernels.vertex_sym_abs_max(gamma, v).shape == (2, 3, 4, 5)
    lo, hi = kernels.sym_eig_extremes(gamma[..., 0])
    assert lo.shape == hi.shape == (2, 3, 4)
    assert kernels.vertex_spectral_norms(gamma[0, 0, 0], v).shape == (5,)  # no leading axes
    assert kernels.vertex_spectral_norms(np.zeros((0, 4, 4, 4)), v).shape == (0, 5)
    assert kernels.vertex_spectral_norms(gamma, np.zeros((0, 4))).shape == (2, 3, 4, 0)
    assert kernels.sym_eig_extremes(np.zeros((0, 3, 3)))[0].shape == (0,)
    # float32, non-contiguous and integer inputs are converted, not misread
    g32 = gamma.astype(np.float32)[:, ::-1]
    want = kernels.vertex_spectral_norms(np.ascontiguousarray(g32, dtype=float), v)
    np.testing.assert_array_equal(kernels.vertex_spectral_norms(g32, v), want)
    ints = rng.integers(-3, 4, size=(7, 3, 3))
    np.testing.assert_array_equal(kernels.sym_eig_extremes(ints)[1],
                                  kernels.sym_eig_extremes(ints.astype(float))[1])


def test_bad_input_is_refused() -> None:
    with pytest.raises(ValueError, match="gamma"):
        kernels.vertex_spectral_norms(np.zeros((3, 4, 4, 5)), np.zeros((2, 5)))
    with pytest.raises(ValueError, match="vertices"):
        kernels.vertex_spectral_norms(np.zeros((3, 4, 4, 4)), np.zeros((2, 5)))
    with pytest.raises(ValueError, match="a:"):
        kernels.sym_eig_extremes(np.zeros((3, 4, 5)))
    with pytest.raises(ValueError, match="backend"):
        kernels.sym_eig_extremes(np.eye(3), backend="fortran")  # type: ignore[arg-type]


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("poison", ["one", "all"])
@pytest.mark.filterwarnings("ignore:invalid value:RuntimeWarning")
def test_non_finite_input_behaves_like_numpy(backend: str, poison: str) -> None:
    """The C kernels refuse non-finite matrices and hand the whole call to numpy."""
    a = np.eye(3)[None].repeat(4, axis=0)
    if poison == "one":
        a[2, 1, 0] = np.nan  # numpy: NaN eigenvalues for that matrix
    else:
        a[2] = np.nan  # numpy: LinAlgError
    try:
        ev = np.linalg.eigvalsh(a)
    except np.linalg.LinAlgError:
        with pytest.raises(np.linalg.LinAlgError):
            _run(backend, kernels.sym_eig_extremes, a)
    else:
        lo, hi = _run(backend, kernels.sym_eig_extremes, a)
        np.testing.assert_array_equal(lo, ev[:, 0])
        np.testing.assert_array_equal(hi, ev[:, -1])
    gamma = np.zeros((4, 3, 3, 3))
    gamma[1] = np.inf if poison == "one" else np.nan
    with pytest.raises(np.linalg.LinAlgError):
        _run(backend, kernels.vertex_spectral_norms, gamma, np.ones((2, 3)))


def test_large_n_falls_back_to_numpy() -> None:
    rng = np.random.default_rng(2)
    n = kernels.N_MAX + 1
    a = rng.normal(size=(3, n, n))
    gamma, v = _gamma_with_vertices(a, n, seed=0)
    ref = _svd_norm(a)
    _assert_close(kernels.vertex_spectral_norms(gamma, v)[:, 0], ref, ref)
    with pytest.raises(RuntimeError, match="unavailable"):
        kernels.vertex_spectral_norms(gamma, v, backend="c")


def test_no_compile_env_uses_numpy(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("RCTCERT_NO_COMPILE", "1")
    assert not kernels.available()
    with pytest.raises(RuntimeError):
        kernels.sym_eig_extremes(np.eye(3), backend="c")
    lo, hi = kernels.sym_eig_extremes(np.diag([3.0, -1.0, 2.0]))
    assert (lo, hi) == (-1.0, 3.0)


@needs_c
def test_compiled_kernel_does_not_materialise_the_vertex_batch() -> None:
    rng = np.random.default_rng(3)
    n_cfg, k, p, n = 64, 8, 32, 6
    gamma = rng.normal(size=(n_cfg, k, n, n, n))
    v = rng.choice([-1.0, 1.0], size=(p, n))
    kernels.vertex_spectral_norms(gamma[:1], v)  # load the library outside the trace
    tracemalloc.start()
    try:
        out = kernels.vertex_spectral_norms(gamma, v)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    batch = n_cfg * p * k * n * n * 8  # what (N, P, K, n, n) would take: 4.7 MB
    assert peak < out.nbytes + 64 * 1024 < batch / 10


@needs_c
def test_library_is_cached_under_cache_dir(tmp_path: Path) -> None:
    code = ("from rctcert.native import kernels; import numpy as np; assert kernels.available(); "
            "print(kernels.sym_eig_extremes(np.diag([1.0, 2.0]), backend='c'))")
    env = {**os.environ, "RCTCERT_CACHE": str(tmp_path)}
    env.pop("RCTCERT_NO_COMPILE", None)
    for _ in range(2):  # compiles, then loads from the cache
        subprocess.run([sys.executable, "-c", code], env=env, check=True, capture_output=True)
    libs = list((tmp_path / "compiled").glob("rct_kernels-*.so"))
    assert len(libs) == 1
    assert not list((tmp_path / "compiled").glob("*.tmp"))


def test_c_and_python_agree_on_the_largest_size() -> None:
    """``N_MAX`` is the C source's ``NMAX`` (its stack arrays' size)."""
    from rctcert.native.build import native_source

    assert f"#define NMAX {kernels.N_MAX}\n" in native_source("kernels.c")
