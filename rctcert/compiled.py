"""Evaluate a CasADi function on a whole batch of inputs, fast.

CasADi's Python calls convert data at several microseconds per call, and converting a
large sparse result to numpy costs more than the evaluation itself. So the function is
generated as C once, a small batch loop is compiled beside it, and the shared library is
called through ctypes on numpy buffers. The loop is single-threaded on purpose: the engine
parallelises over forked processes, and GNU OpenMP is not safe across fork. The library
is cached by the hash of its source, so a model is compiled once per machine.

Where no C compiler is found (or ``RCTCERT_NO_COMPILE=1``), the same function runs in
CasADi's own virtual machine: identical results, slower.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import casadi as ca
import numpy as np

_FLAGS = ("-O1", "-fPIC", "-shared")  # -O2 doubles compile time for ~10 % speed

NATIVE = Path(__file__).resolve().parent / "native"
"""The C sources shipped with the package (``rctcert/native/``)."""


def native_source(name: str) -> str:
    """The text of ``rctcert/native/<name>`` (part of every compiled library's hash)."""
    return (NATIVE / name).read_text(encoding="utf-8")


_BATCH_LOOP = native_source("batch_loop.c.in")
"""The batch loop appended to CasADi's generated code (``rctcert/native/batch_loop.c.in``)."""


def cache_dir() -> Path:
    """Where compiled models are kept: ``$RCTCERT_CACHE`` or ``~/.cache/rctcert``."""
    root = os.environ.get("RCTCERT_CACHE") or Path.home() / ".cache" / "rctcert"
    return Path(root) / "compiled"


def _compiler() -> str | None:
    if os.environ.get("RCTCERT_NO_COMPILE") == "1":
        return None
    return os.environ.get("CC") or shutil.which("gcc") or shutil.which("cc")


def shared_library(source: str, name: str) -> ctypes.CDLL | None:
    """Compile C ``source`` into a shared library once per machine and load it.

    The library is cached in :func:`cache_dir` under ``name`` and the hash of the source and
    flags, and written atomically, so concurrent runs never load half a file.

    Returns:
        The loaded library, or None when no compiler is found or compilation fails (the
        callers then fall back to Python/numpy paths with identical semantics).

    """
    cc = _compiler()
    if cc is None:
        return None
    digest = hashlib.sha256((source + " ".join(_FLAGS)).encode()).hexdigest()[:24]
    target = cache_dir() / f"{name}-{digest}.so"
    if not target.exists():
        target.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory() as tmp:
            src = Path(tmp) / f"{name}.c"
            src.write_text(source)
            out = Path(tmp) / f"{name}.so"
            cmd = [cc, *_FLAGS, str(src), "-o", str(out), "-lm"]
            if subprocess.run(cmd, capture_output=True).returncode != 0:
                return None
            tmp_target = target.with_suffix(f".{os.getpid()}.tmp")
            shutil.copy(out, tmp_target)
            os.replace(tmp_target, target)
    return ctypes.CDLL(str(target))


class BatchFunction:
    """A CasADi function evaluated row by row over numpy batches.

    Every input and output is a column vector; each output's sparsity is scattered back
    into a dense ``(N, rows)`` array.

    Attributes:
        compiled: True when generated C is used, False in CasADi's virtual machine.

    """

    def __init__(self, fn: ca.Function):
        self.fn = fn
        self._in_sizes = [fn.size1_in(i) * fn.size2_in(i) for i in range(fn.n_in())]
        self._out_sp = [fn.sparsity_out(i) for i in range(fn.n_out())]
        if any(sp.size2() != 1 for sp in self._out_sp):
            raise ValueError(f"{fn.name()}: BatchFunction needs column-vector outputs")
        self._lib = self._build()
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
        res = mapped(*[x.T for x in rows])
        res = res if isinstance(res, (list, tuple)) else [res]
        return [np.asarray(ca.densify(val)).T for val in res]
