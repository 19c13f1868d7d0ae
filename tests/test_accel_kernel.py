"""``kernels.vertex_sq_norm_max`` (the Gray-code vertex walk) against direct enumeration.

References: a brute-force evaluation of every vertex in the C kernel's own summation order
(so the C value must match it bit for bit: the walk only selects candidates), and the numpy
path (one matrix product, BLAS's order: agreement to :data:`RTOL`). Then the engine on the
shipped panda and ur5 specs, whose ‖A(ΔM q̈_d + Δg)‖, sup‖ΔM q̈_d‖ and sup‖Δg‖ take this
route, with the kernel and with numpy.
"""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import pytest

from rctcert.bounds import residual, vertices
from rctcert.bounds.vertices import sign_patterns
from rctcert.native import kernels

RTOL = 1e-13
"""C against numpy: both values are within ``(2K + n + 2) u Σ V_i²`` of the exact squared
norm (kernels.vertex_sq_norm_max), a few 1e-15 relative for the sizes here."""

needs_c = pytest.mark.skipif(not kernels.available(), reason="no C compiler")


def _direct(base: np.ndarray, dirs: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """``(..., 2^K)`` squared norms, each vertex summed as the C kernel sums it directly:
    ``v_i = base_i ± t_0i ± t_1i ...`` in order of k, then ``Σ_i v_i²`` in order of i."""
    t = radii[:, None] * dirs  # fl(r_k d_ki), as in C
    signs = sign_patterns(dirs.shape[-2])  # (S, K)
    v = np.repeat(base[..., None, :], len(signs), axis=-2)  # (..., S, n)
    for k in range(dirs.shape[-2]):
        v = v + signs[:, k, None] * t[..., None, k, :]
    acc = np.zeros(v.shape[:-1])
    for i in range(v.shape[-1]):
        acc = acc + v[..., i] * v[..., i]
    return acc


def _random(rng: np.random.Generator, nb: int, k: int, n: int
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return (rng.normal(size=(nb, n)), rng.normal(size=(nb, k, n)),
            rng.uniform(0.05, 1.0, size=k))


def _tied(rng: np.random.Generator, nb: int, k: int, n: int
          ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact ties: zero base (every vertex ties with its negative), repeated and zero
    directions, integer data, orthogonal directions (all vertices tie)."""
    base, dirs, radii = _random(rng, nb, k, n)
    base[::2] = 0.0
    if k >= 2:
        dirs[:, 1] = dirs[:, 0]
        dirs[1::3, -1] = 0.0
    dirs[2::5] = rng.integers(-2, 3, size=dirs[2::5].shape)
    base[2::5] = rng.integers(-2, 3, size=base[2::5].shape)
    if k <= n:
        dirs[3::7] = np.eye(k, n)
        base[3::7] = 0.0
    return base, dirs, np.where(np.arange(k) % 3 == 0, 1.0, radii)


CASES = [(k, n) for k in (0, 1, 2, 3, 8, 10) for n in (1, 2, 7, 12, 21)]


@needs_c
@pytest.mark.parametrize("data", [_random, _tied])
@pytest.mark.parametrize(("k", "n"), CASES)
def test_c_is_the_direct_vertex_maximum(k: int, n: int, data: object) -> None:
    rng = np.random.default_rng([k, n])
    base, dirs, radii = data(rng, 40, k, n)  # type: ignore[operator]
    value, pattern = kernels.vertex_sq_norm_max(base, dirs, radii, backend="c")
    every = _direct(base, dirs, radii)
    np.testing.assert_array_equal(value, every.max(axis=-1))  # bit for bit
    np.testing.assert_array_equal(pattern, np.argmax(every, axis=-1))  # first maximiser
    assert np.all((pattern >= 0) & (pattern < 2**k))


@pytest.mark.parametrize("backend", [pytest.param("c", marks=needs_c), "numpy"])
@pytest.mark.parametrize("data", [_random, _tied])
@pytest.mark.parametrize(("k", "n"), CASES)
def test_backends_match_the_enumeration(k: int, n: int, data: object, backend: str) -> None:
    rng = np.random.default_rng([k, n, 1])
    base, dirs, radii = data(rng, 40, k, n)  # type: ignore[operator]
    value, pattern = kernels.vertex_sq_norm_max(base, dirs, radii,
                                                backend=backend)  # type: ignore[arg-type]
    every = _direct(base, dirs, radii)
    top = every.max(axis=-1)
    np.testing.assert_allclose(value, top, rtol=RTOL, atol=0)
    # the named pattern is a maximiser (to the same accuracy)
    picked = np.take_along_axis(every, pattern[:, None], axis=-1)[:, 0]
    np.testing.assert_allclose(picked, top, rtol=RTOL, atol=0)


@needs_c
def test_walk_rounding_does_not_leak_into_the_value() -> None:
    """Cancellation: large directions that nearly cancel in the best vertex, so the walk's
    accumulated rounding is large against the answer; the value is still the direct one."""
    rng = np.random.default_rng(11)
    k, n = 10, 7
    dirs = rng.normal(size=(30, k, n)) * 1e6
    signs = sign_patterns(k)[rng.integers(0, 2**k, size=30)]
    base = -np.einsum("bk,bki->bi", signs, dirs) + rng.normal(size=(30, n)) * 1e-3
    radii = np.ones(k)
    value, _ = kernels.vertex_sq_norm_max(base, dirs, radii, backend="c")
    np.testing.assert_array_equal(value, _direct(base, dirs, radii).max(axis=-1))


@needs_c
def test_value_does_not_depend_on_the_batch() -> None:
    """Each entry's result is its own: any slicing of the batch gives the same bits."""
    rng = np.random.default_rng(4)
    base, dirs, radii = _random(rng, 64, 8, 7)
    whole = kernels.vertex_sq_norm_max(base, dirs, radii, backend="c")
    for lo, hi in ((0, 1), (5, 9), (17, 64)):
        part = kernels.vertex_sq_norm_max(base[lo:hi], dirs[lo:hi], radii, backend="c")
        np.testing.assert_array_equal(part[0], whole[0][lo:hi])
        np.testing.assert_array_equal(part[1], whole[1][lo:hi])


@needs_c
@pytest.mark.parametrize("scale", [1e-160, 1e150])
def test_tiny_and_huge_data(scale: float) -> None:
    """Squares in the subnormal range (the margin's absolute term) and near overflow."""
    rng = np.random.default_rng(8)
    base, dirs, radii = _tied(rng, 40, 6, 7)
    base, dirs = base * scale, dirs * scale
    value, pattern = kernels.vertex_sq_norm_max(base, dirs, radii, backend="c")
    every = _direct(base, dirs, radii)
    np.testing.assert_array_equal(value, every.max(axis=-1))
    np.testing.assert_array_equal(pattern, np.argmax(every, axis=-1))


@needs_c
def test_portable_build_gives_the_same_bits(tmp_path: Path) -> None:
    """kernels.c without GNU extensions (scalar walk, bit loop) against the library."""
    import ctypes
    import subprocess

    from rctcert.native.build import FLAGS, compiler, native_source

    src, lib_path = tmp_path / "k.c", tmp_path / "k.so"
    src.write_text(native_source("kernels.c"))
    subprocess.run([str(compiler()), *FLAGS, "-DRCT_PORTABLE", str(src), "-o", str(lib_path),
                    "-lm"], check=True)
    fn = ctypes.CDLL(str(lib_path)).rct_vertex_sq_norm_max
    arr = np.ctypeslib.ndpointer(np.float64, flags="C_CONTIGUOUS")
    fn.argtypes = [arr, arr, arr, arr, np.ctypeslib.ndpointer(np.longlong), arr,
                   ctypes.c_long, ctypes.c_long, ctypes.c_long]
    fn.restype = ctypes.c_long
    rng = np.random.default_rng(6)
    for k, n in ((0, 3), (5, 7), (8, 8), (6, 12)):
        for data in (_random, _tied):
            base, dirs, radii = data(rng, 30, k, n)
            out, arg = np.empty(30), np.empty(30, np.longlong)
            assert fn(base, dirs, radii, out, arg, np.empty(2**k), 30, k, n) == 0
            want = kernels.vertex_sq_norm_max(base, dirs, radii, backend="c")
            np.testing.assert_array_equal(out, want[0])
            np.testing.assert_array_equal(arg, want[1])


def test_shapes_edges_and_bad_input(monkeypatch: pytest.MonkeyPatch) -> None:
    rng = np.random.default_rng(2)
    base, dirs = rng.normal(size=(2, 3, 5)), rng.normal(size=(2, 3, 4, 5))
    value, pattern = kernels.vertex_sq_norm_max(base, dirs, np.ones(4))
    assert value.shape == pattern.shape == (2, 3)
    assert kernels.vertex_sq_norm_max(np.zeros((0, 5)), np.zeros((0, 4, 5)),
                                      np.ones(4))[0].shape == (0,)
    one = kernels.vertex_sq_norm_max(base[0, 0], dirs[0, 0], np.ones(4))  # no leading axes
    assert one[0].shape == ()
    no_k = kernels.vertex_sq_norm_max(base, np.zeros((2, 3, 0, 5)), np.zeros(0))
    np.testing.assert_allclose(no_k[0], (base**2).sum(axis=-1), rtol=1e-15)
    assert np.all(no_k[1] == 0)
    with pytest.raises(ValueError, match="dirs"):
        kernels.vertex_sq_norm_max(base, dirs[..., :4], np.ones(4))
    with pytest.raises(ValueError, match="radii"):
        kernels.vertex_sq_norm_max(base, dirs, np.ones(3))
    with pytest.raises(ValueError, match="backend"):
        kernels.vertex_sq_norm_max(base, dirs, np.ones(4), backend="fortran")  # type: ignore[arg-type]
    big = kernels.N_MAX + 1  # above the C kernels' size: numpy, same answer
    b2, d2, r2 = _random(rng, 5, 3, big)
    np.testing.assert_allclose(kernels.vertex_sq_norm_max(b2, d2, r2)[0],
                               _direct(b2, d2, r2).max(axis=-1), rtol=RTOL)
    with pytest.raises(RuntimeError, match="unavailable"):
        kernels.vertex_sq_norm_max(b2, d2, r2, backend="c")
    monkeypatch.setenv("RCTCERT_NO_COMPILE", "1")
    with pytest.raises(RuntimeError, match="unavailable"):
        kernels.vertex_sq_norm_max(base, dirs, np.ones(4), backend="c")
    np.testing.assert_allclose(kernels.vertex_sq_norm_max(base, dirs, np.ones(4))[0],
                               _direct(base, dirs, np.ones(4)).max(axis=-1), rtol=RTOL)


@pytest.mark.parametrize("backend", [pytest.param("c", marks=needs_c), "numpy"])
@pytest.mark.filterwarnings("ignore:invalid value:RuntimeWarning")
def test_non_finite_input_goes_to_numpy(backend: str) -> None:
    """C refuses a call with a non-finite entry and numpy computes all of it (NaN/inf as
    numpy gives them, the finite entries unchanged)."""
    rng = np.random.default_rng(9)
    base, dirs, radii = _random(rng, 6, 3, 4)
    clean = kernels.vertex_sq_norm_max(base, dirs, radii, backend="numpy")[0]
    dirs[2, 1, 0] = np.nan
    base[4, 3] = np.inf
    value = kernels.vertex_sq_norm_max(base, dirs, radii, backend=backend)[0]  # type: ignore[arg-type]
    assert np.isnan(value[2]) and value[4] == np.inf
    ok = [0, 1, 3, 5]
    np.testing.assert_array_equal(value[ok], clean[ok])


@needs_c
def test_c_walk_does_not_materialise_the_vertices() -> None:
    import tracemalloc

    rng = np.random.default_rng(3)
    base, dirs, radii = _random(rng, 2048, 8, 7)
    kernels.vertex_sq_norm_max(base[:1], dirs[:1], radii)  # load outside the trace
    tracemalloc.start()
    try:
        kernels.vertex_sq_norm_max(base, dirs, radii, backend="c")
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 64 * 1024  # the vertices would be 2048 · 256 · 7 doubles: 29 MB


@needs_c
@pytest.mark.parametrize("spec", ["panda", "ur5"])
def test_engine_with_and_without_the_kernel(spec: str, specs_dir: Path,
                                            monkeypatch: pytest.MonkeyPatch) -> None:
    """Every constant of the engine on a shipped spec, Gray walk vs numpy (they differ by
    a few 1e-16 relative in some constants, so the comparison is not of equal values)."""
    from rctcert.bounds.engine import BoundEngine
    from rctcert.dynamics.symbolic import Basis
    from rctcert.problem import resolve
    from rctcert.samples import sample_region
    from rctcert.spec import load_spec

    problem = resolve(load_spec(specs_dir / f"{spec}.toml"))
    robot = problem.robot
    engine = BoundEngine(problem, Basis(robot.model, robot.payload_joint,
                                        robot.payload_placement))
    assert engine.residual.joint_exact  # the route under test
    qs = sample_region(problem.q_min, problem.q_max, 24, seed=3)
    with_c = engine.evaluate(qs).values
    numpy_only = functools.partial(kernels.vertex_sq_norm_max, backend="numpy")
    for module in (residual, vertices):  # ‖A(ΔM q̈_d + Δg)‖; sup‖ΔM q̈_d‖ and sup‖Δg‖
        monkeypatch.setattr(module, "vertex_sq_norm_max", numpy_only)
    with_numpy = engine.evaluate(qs).values
    assert with_c.keys() == with_numpy.keys()
    for key in with_c:
        np.testing.assert_allclose(with_c[key], with_numpy[key], rtol=1e-12, atol=0,
                                   err_msg=key)
