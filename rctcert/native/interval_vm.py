"""The compiled interval virtual machine (``rctcert/native/intervals.c``).

:class:`rctcert.prove.interpreter.IntervalFunction` encodes its program as five flat arrays
(kind, out, a, b, constant; the codes are ``_VM_*`` in the interpreter) and :func:`run`
executes it in one C call: instructions outer, boxes inner, on two ``(n_work, N)`` arrays of
work rows like the numpy path's (reused per thread: :func:`work_rows`). Every operation is the
numpy path's, bit for bit (same formulas, IEEE double with ``-ffp-contract=off``, numpy's
min/max on NaN and signed zeros), except the end values of sin and cos, which come from the
C libm instead of numpy's (glibc here: the same bits, as numpy calls it too); soundness
rests on the ``TRIG_ULPS`` widening, and ``tests/test_prove_intervals.py`` measures this
libm against arb as well.

The source is one routine compiled once per machine (not code generated per function: the
Hessian graphs have up to ~55k instructions), cached by :mod:`rctcert.native.build` and
loaded lazily in each process (nothing compiled is pickled). Without a compiler,
``RCTCERT_NO_COMPILE=1`` or ``RCTCERT_INTERVALS=numpy``, ``backend="auto"`` runs numpy.
"""

from __future__ import annotations

import ctypes
import os
import threading
from typing import Literal

import numpy as np

from rctcert.native.build import LazyLibrary, compiler, native_source, shared_library

Backend = Literal["auto", "c", "numpy"]

FLAGS = ("-O3", "-ffp-contract=off", "-fno-math-errno", "-fPIC", "-shared")
"""-O3 vectorises the row loops (with runtime alias checks: an instruction may write the
slot it reads). Neither it nor -fno-math-errno (sqrt inline) changes a value: no
-ffast-math, no contraction. With gcc on x86-64 the routine is also cloned for AVX2
(``target_clones``, chosen at load time by the CPU): 4 doubles per vector instead of 2,
the same IEEE operations (no FMA), ~1.6× faster on the Hessian graphs here."""

ROW_PAD = 0
"""Doubles by which :func:`work_rows` lengthens each work row (the C routine takes any row
length ≥ N). With fresh arrays per call, rows of exactly 256 doubles ran panda's M Hessian
1.5-2.3x slower in some allocations here; with the reused buffer of :func:`work_rows`
padding by 8 measured no difference, so the rows are as long as the numpy path's."""

ENV = "RCTCERT_INTERVALS"
"""``numpy`` makes ``backend="auto"`` run the numpy path (for comparisons)."""

_SOURCE = native_source("intervals.c")

_SCRATCH = threading.local()
"""Per thread, one buffer for the work rows of every call (calls do not nest)."""


def work_rows(n_work: int, n: int, zero: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Two C-contiguous ``(n_work, n + ROW_PAD)`` arrays of work rows for one call.

    They come from this thread's scratch buffer, grown to the largest call seen and then
    kept. Reusing it matters here: two fresh zeroed arrays per call cost a page fault on
    every first touch, up to two thirds of a Hessian call's time on this (virtual) machine.
    The rows are not cleared (every slot of a CasADi program is written before it is read)
    unless ``zero``; the numpy path's peak is the same two arrays.
    """
    m = n_work * (n + ROW_PAD)
    buf = getattr(_SCRATCH, "buf", None)
    if buf is None or buf.size < 2 * m:
        buf = _SCRATCH.buf = np.empty(max(2 * m, 1))
    wlo, whi = buf[:m].reshape(n_work, n + ROW_PAD), buf[m:2 * m].reshape(n_work, n + ROW_PAD)
    if zero:
        wlo.fill(0.0)
        whi.fill(0.0)
    return wlo, whi


def _build() -> ctypes.CDLL | None:
    lib = shared_library(_SOURCE, "rct_intervals", FLAGS)
    return None if lib is None else declare(lib)


def declare(lib: ctypes.CDLL) -> ctypes.CDLL:
    """Set the argument and result types of a loaded build of intervals.c; returns it."""
    p, long = ctypes.c_void_p, ctypes.c_long
    lib.rct_ivm_run.argtypes = [long, p, p, p, p, p, long, long, p, p, p, p, p, p, p, p, p]
    lib.rct_ivm_run.restype = long
    lib.rct_ivm_sincos.argtypes = [long, p, p, p]
    lib.rct_ivm_sincos.restype = None
    return lib


library = LazyLibrary(_build)
"""The compiled VM, built (or loaded from the cache) on first use; None without one."""


def available() -> bool:
    """True when the VM is (or can be) compiled and loaded."""
    return library() is not None


def select(backend: Backend) -> bool:
    """Whether ``backend`` runs in C.

    "c" does (or raises RuntimeError without a compiler), "numpy" does not, "auto" does
    when the VM is available, unless ``RCTCERT_INTERVALS=numpy``.
    """
    if backend not in ("auto", "c", "numpy"):
        raise ValueError(f"backend must be 'auto', 'c' or 'numpy', not {backend!r}")
    if backend == "numpy" or (backend == "auto" and os.environ.get(ENV) == "numpy"):
        return False
    if library() is None:
        if backend == "c":
            raise RuntimeError(f"compiled interval VM unavailable (compiler = {compiler()})")
        return False
    return True


def _pointers(arrays: list[np.ndarray]) -> ctypes.Array:
    return (ctypes.c_void_p * max(1, len(arrays)))(*[a.ctypes.data for a in arrays])


def run(code: tuple[np.ndarray, ...], n: int, wlo: np.ndarray, whi: np.ndarray,
        ins: list[tuple[np.ndarray, np.ndarray]], outs: list[tuple[np.ndarray, np.ndarray]],
        trig: np.ndarray) -> None:
    """Execute an encoded program in place.

    Args:
        code: ``(kind, out, a, b)`` int32 arrays and the float64 constants, one entry per
            instruction.
        n: The number of boxes N.
        wlo: C-contiguous ``(n_work, N + ROW_PAD)`` float64 work rows of the lower ends
            (overwritten; any row length ≥ N works, the first N entries are used).
        whi: The same for the upper ends.
        ins: Per input, C-contiguous ``(N, nnz)`` float64 lower and upper ends.
        outs: Per output, C-contiguous ``(N, cols)`` float64 arrays, written by column.
        trig: TRIG_ULPS, TRIG_MAX_ABS, TRIG_MAX_WIDTH, PI_LO, PI_HI (float64).

    """
    lib = library()
    if lib is None:
        raise RuntimeError("compiled interval VM unavailable")
    kind, out, a, b, cst = code
    if wlo.shape != whi.shape or wlo.shape[1] < n or not (wlo.flags.c_contiguous
                                                         and whi.flags.c_contiguous):
        raise ValueError("work rows must be two C-contiguous (n_work, ≥ N) arrays")
    in_nnz = np.array([lo.shape[1] for lo, _ in ins] or [0], dtype=np.int64)
    out_cols = np.array([lo.shape[1] for lo, _ in outs] or [0], dtype=np.int64)
    status = lib.rct_ivm_run(
        len(kind), kind.ctypes.data, out.ctypes.data, a.ctypes.data, b.ctypes.data,
        cst.ctypes.data, n, wlo.shape[1], wlo.ctypes.data, whi.ctypes.data,
        _pointers([lo for lo, _ in ins]), _pointers([hi for _, hi in ins]), in_nnz.ctypes.data,
        _pointers([lo for lo, _ in outs]), _pointers([hi for _, hi in outs]),
        out_cols.ctypes.data, trig.ctypes.data)
    if status != 0:
        raise RuntimeError(f"interval VM: unknown instruction kind at {-1 - status}")


def sincos(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The C libm's sin and cos of ``x`` (what the VM widens), for accuracy tests."""
    lib = library()
    if lib is None:
        raise RuntimeError("compiled interval VM unavailable")
    x = np.ascontiguousarray(x, dtype=np.float64)
    s, c = np.empty_like(x), np.empty_like(x)
    lib.rct_ivm_sincos(x.size, x.ctypes.data, s.ctypes.data, c.ctypes.data)
    return s, c
