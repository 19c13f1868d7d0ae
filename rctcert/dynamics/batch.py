"""Evaluate a CasADi function on a whole batch of inputs, fast.

CasADi's Python calls convert data at several microseconds per call, and converting a
large sparse result to numpy costs more than the evaluation itself. So the function is
generated as C once, a small batch loop is compiled beside it, and the shared library is
called through ctypes on numpy buffers. The loop is single-threaded on purpose: the engine
parallelises over forked processes, and GNU OpenMP is not safe across fork. The library
is cached by the hash of its source, so a model is compiled once per machine.

Where no C compiler is found (or ``RCTCERT_NO_COMPILE=1``), or the model's C is too large
to be worth compiling (``rctcert.native.build.MAX_SOURCE``: above ~15 joints), the same
function runs in CasADi's own virtual machine: identical results, slower.
"""

from __future__ import annotations

import ctypes

import casadi as ca
import numpy as np

from rctcert.native import build as native_build
from rctcert.native.build import native_source, shared_library

MIN_CHARS_PER_INSTRUCTION = 20
"""Characters of C CasADi writes per SX instruction, at least (measured 22–28 on chains of
6–20 joints). A function with more than ``MAX_SOURCE / MIN_CHARS_PER_INSTRUCTION``
instructions runs in the virtual machine without its C being generated first: generating
a 20-joint model's 900k instructions took 3 s, only to find 25 MB, above the limit. This
decides speed only; both routes give the same values."""

_BATCH_LOOP = native_source("batch_loop.c.in")
"""The batch loop appended to CasADi's generated code (``rctcert/native/batch_loop.c.in``)."""


class BatchFunction:
    """A CasADi function evaluated row by row over numpy batches.

    Every input is a dense column vector, every output a column vector whose sparsity is
    scattered back into a dense ``(N, rows)`` array.

    Args:
        fn: The function.
        compile: False to run in the virtual machine from the start (a small function that
            is cheaper to interpret than to compile).

    Attributes:
        compiled: True when generated C is used, False in CasADi's virtual machine.

    """

    def __init__(self, fn: ca.Function, *, compile: bool = True):
        self.fn = fn
        self._in_sizes = [fn.size1_in(i) * fn.size2_in(i) for i in range(fn.n_in())]
        self._out_sp = [fn.sparsity_out(i) for i in range(fn.n_out())]
        if any(sp.size2() != 1 for sp in self._out_sp):
            raise ValueError(f"{fn.name()}: BatchFunction needs column-vector outputs")
        if not all(fn.sparsity_in(i).is_dense() and fn.size2_in(i) == 1
                   for i in range(fn.n_in())):
            raise ValueError(f"{fn.name()}: BatchFunction needs dense column-vector inputs")
        self._lib = self._build() if compile else None
        self.compiled = self._lib is not None

    def _source(self) -> str:
        gen = ca.CodeGenerator(f"{self.fn.name()}.c", {"with_header": False})
        gen.add(self.fn)
        code = gen.dump()
        in_off = np.concatenate([[0], np.cumsum(self._in_sizes)[:-1]]).astype(int)
        nnz_off = np.concatenate([[0], np.cumsum([sp.nnz() for sp in self._out_sp])]).astype(int)
        dense = [sp.size1() for sp in self._out_sp]
        dense_off = np.concatenate([[0], np.cumsum(dense)[:-1]]).astype(int)
        rows = np.concatenate([sp.row() for sp in self._out_sp] + [np.zeros(0, int)])
        return code + _BATCH_LOOP % {
            "name": self.fn.name(),
            "n_in": len(self._in_sizes),
            "n_out": len(dense),
            "in_off": ", ".join(map(str, in_off)),
            "nnz_off": ", ".join(map(str, nnz_off)),
            "dense_off": ", ".join(map(str, dense_off)),
            "out_rows": ", ".join(map(str, rows.astype(int))) or "0",
            "in_width": sum(self._in_sizes),
            "out_width": sum(dense),
            "nnz_total": int(nnz_off[-1]),
        }

    def _build(self) -> ctypes.CDLL | None:
        if self.fn.n_instructions() * MIN_CHARS_PER_INSTRUCTION > native_build.MAX_SOURCE:
            return None
        lib = shared_library(self._source(), self.fn.name())
        if lib is None:
            return None
        lib.rct_batch.restype = ctypes.c_int
        lib.rct_batch.argtypes = [
            np.ctypeslib.ndpointer(np.float64, flags="C_CONTIGUOUS"),
            np.ctypeslib.ndpointer(np.float64, flags="C_CONTIGUOUS"),
            ctypes.c_long,
        ]
        return lib

    def __call__(self, *inputs: np.ndarray) -> list[np.ndarray]:
        """Evaluate on ``inputs``, each of shape ``(N, size_of_input)``.

        Returns:
            One dense array per output, of shape ``(N, rows)``.

        """
        rows = [np.ascontiguousarray(np.asarray(x, float).reshape(len(x), -1)) for x in inputs]
        size = rows[0].shape[0]
        if self._lib is not None:
            packed = np.ascontiguousarray(np.hstack(rows))
            widths = [sp.size1() for sp in self._out_sp]
            flat = np.empty((size, sum(widths)))
            if self._lib.rct_batch(packed, flat, size) != 0:
                raise FloatingPointError(f"{self.fn.name()}: generated code reported an error")
            return np.split(flat, np.cumsum(widths)[:-1], axis=1)
        mapped = self.fn.map(size, "serial")
        # The virtual machine on numpy memory: a row-major (N, width) input is the
        # column-major (width, N) matrix the map takes, and each output comes back as its
        # nonzeros per configuration, scattered here (DM → numpy went through a Python list
        # of every element: 15 ms per configuration at 20 joints, 15 % of the engine).
        # FunctionBuffer's stub asks for a byte size the binding takes from the memoryview.
        buf, run = mapped.buffer()
        for i, x in enumerate(rows):
            buf.set_arg(i, memoryview(x))  # type: ignore[call-arg, arg-type]
        nnz = [np.empty((size, sp.nnz())) for sp in self._out_sp]
        for i, v in enumerate(nnz):
            buf.set_res(i, memoryview(v))  # type: ignore[call-arg, arg-type]
        run()
        out = []
        for sp, v in zip(self._out_sp, nnz, strict=True):
            dense = np.zeros((size, sp.size1()))
            dense[:, sp.row()] = v
            out.append(dense)
        return out
