"""The C sources compile without a warning (they are code like any other, not strings)."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import casadi as ca
import pytest

from rctcert.dynamics.batch import BatchFunction
from rctcert.native.build import NATIVE, native_source

CC = shutil.which("gcc") or shutil.which("cc")
pytestmark = pytest.mark.skipif(CC is None, reason="no C compiler")


def compile_clean(source: str, tmp_path: Path, *flags: str) -> None:
    path = tmp_path / "unit.c"
    path.write_text(source, encoding="utf-8")
    proc = subprocess.run([str(CC), "-Wall", "-Werror", *flags, "-fsyntax-only", str(path)],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr


@pytest.mark.parametrize("variant", [(), ("-DRCT_PORTABLE",)], ids=["default", "portable"])
def test_kernels_compile_without_warnings(tmp_path: Path, variant: tuple[str, ...]) -> None:
    """Also the plain-C branches a compiler without GNU extensions builds."""
    compile_clean(native_source("kernels.c"), tmp_path, "-Wextra", "-pedantic", *variant)


@pytest.mark.parametrize("variant", [(), ("-DRCT_PORTABLE",)], ids=["default", "portable"])
def test_interval_vm_compiles_without_warnings(tmp_path: Path, variant: tuple[str, ...]) -> None:
    """Also without the AVX2 clone (target_clones, a GNU extension)."""
    compile_clean(native_source("intervals.c"), tmp_path, "-Wextra", "-pedantic", *variant)


def test_batch_loop_compiles_without_warnings_around_generated_code(tmp_path: Path) -> None:
    """-Wall only: CasADi's generated functions have unused parameters (-Wextra)."""
    x = ca.SX.sym("x", 3)
    fn = ca.Function("rct_native_test", [x], [ca.sin(x) * x[0], ca.vertcat(x[1], x[2] ** 2)])
    compile_clean(BatchFunction(fn)._source(), tmp_path)


def test_every_native_source_is_package_data(repo_root: Path) -> None:
    text = (repo_root / "pyproject.toml").read_text()
    for path in NATIVE.iterdir():
        if path.suffix in (".c", ".in"):
            assert f"native/*{path.suffix if path.suffix == '.c' else '.c.in'}" in text, path


def test_a_source_above_the_size_limit_runs_in_the_virtual_machine(monkeypatch) -> None:
    """Above MAX_SOURCE nothing is compiled; the function gives the compiled values."""
    import numpy as np

    from rctcert.native import build

    q = ca.SX.sym("q", 3)
    fn = ca.Function("rct_test_size", [q], [ca.vertcat(ca.sin(q[0]) * q[1], q[2] ** 2 / 3)])
    x = np.random.default_rng(0).normal(size=(7, 3))
    compiled = BatchFunction(fn)
    if not compiled.compiled:
        pytest.skip("no C compiler here")
    monkeypatch.setattr(build, "MAX_SOURCE", 10)
    vm = BatchFunction(fn)
    assert not vm.compiled
    np.testing.assert_array_equal(vm(x)[0], compiled(x)[0])


def test_the_virtual_machine_on_numpy_buffers_matches_casadis_own_call() -> None:
    """The VM path writes into numpy memory (Function.buffer); structural zeros of a sparse
    output come back as zeros, in the rows of the sparsity, equal to densifying the call."""
    import numpy as np

    q, v = ca.SX.sym("q", 3), ca.SX.sym("v", 2)
    sparse = ca.SX(5, 1)
    sparse[1], sparse[4] = ca.sin(q[0]) * v[1], q[2] ** 2 - v[0]
    fn = ca.Function("rct_test_vm_buffer", [q, v], [sparse, ca.vertcat(q * v[0], v)])
    assert not fn.sparsity_out(0).is_dense()
    rng = np.random.default_rng(1)
    x, y = rng.normal(size=(9, 3)), rng.normal(size=(9, 2))
    got = BatchFunction(fn, compile=False)(x, y)
    want = fn.map(9, "serial")(x.T, y.T)
    for g, w in zip(got, want, strict=True):
        np.testing.assert_array_equal(g, np.asarray(ca.densify(w)).T)
    assert np.all(got[0][:, [0, 2, 3]] == 0.0)
    a = ca.SX.sym("a", 2, 2)  # a matrix input: refused, as the batch layout has none
    with pytest.raises(ValueError, match="dense column-vector inputs"):
        BatchFunction(ca.Function("rct_test_matrix_in", [a], [a[0, 1]]), compile=False)


def test_a_function_too_large_for_the_limit_is_not_even_generated(monkeypatch) -> None:
    """Above MAX_SOURCE / MIN_CHARS_PER_INSTRUCTION instructions no C is generated (that
    alone cost seconds at 20 joints); the function runs in the virtual machine."""
    import numpy as np

    from rctcert.dynamics import batch
    from rctcert.native import build

    q = ca.SX.sym("q", 3)
    fn = ca.Function("rct_test_no_codegen", [q], [ca.vertcat(ca.sin(q[0]) * q[1], q[2])])
    limit = fn.n_instructions() * batch.MIN_CHARS_PER_INSTRUCTION - 1
    monkeypatch.setattr(build, "MAX_SOURCE", limit)

    def no_source(self) -> str:
        raise AssertionError("C generated for a function known to be too large")

    monkeypatch.setattr(BatchFunction, "_source", no_source)
    vm = BatchFunction(fn)
    assert not vm.compiled
    x = np.random.default_rng(2).normal(size=(4, 3))
    np.testing.assert_array_equal(vm(x)[0][:, 1], x[:, 2])
