"""Compile C once per machine, cache it by the hash of its source, and load it with ctypes.

Both compiled routes use this: the batch loops around CasADi's generated code
(:mod:`rctcert.dynamics.batch`) and the eigenvalue kernels (:mod:`rctcert.native.kernels`).
The C sources themselves live beside this module as package data (``kernels.c``,
``batch_loop.c.in``), so they are highlighted, compiled with ``-Wall -Werror`` in the tests,
and hashed into the certificate cache's code digest.

Where no C compiler is found (or ``RCTCERT_NO_COMPILE=1``), :func:`shared_library` returns
None and each caller runs its Python/numpy path with identical semantics.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
from collections.abc import Callable
from pathlib import Path

from rctcert.files import cache_root

FLAGS = ("-O1", "-ffp-contract=off", "-fPIC", "-shared")  # -O2: twice the compile, ~10 % faster
"""Compiler flags of a shared library (part of its cache hash); :data:`LARGE_FLAGS` above
:data:`LARGE_SOURCE`."""

LARGE_SOURCE = 1_000_000
"""Characters of C above which :data:`LARGE_FLAGS` are used. A 12-joint chain's model is
3.3 MB of generated C: gcc took 74 s at -O1 and 29 s at -O0 here, and the -O0 code costs
0.16 ms per configuration instead of 0.07 ms, against ~48 ms for the engine's work per
configuration at 12 joints (``benchmarks/bench_compile.py``). The shipped robots' models
(≤ 7 joints) stay below it."""

LARGE_FLAGS = ("-O0", "-ffp-contract=off", "-fPIC", "-shared")
"""Flags for sources above :data:`LARGE_SOURCE`. Neither level reorders floating-point
operations (no -ffast-math) or fuses a product into an addition (``-ffp-contract=off``,
which matters where the base instruction set has FMA, e.g. aarch64), so both give the
same values."""


MAX_SOURCE = 8_000_000
"""Characters of C above which nothing is compiled (:func:`shared_library` returns None and
the model runs in CasADi's virtual machine). A 20-joint chain's model is 25 MB of C: gcc
took ~90 s at -O0 and its compiler process was seen at 4.8 GB of memory, while the virtual
machine costs ~53 ms per configuration there, against ~580 ms of the engine's own work per
configuration at 20 joints: ~9 % more time, no compile, no compiler memory (the 20-joint
check took 856 s this way, 1 018 s compiled). Up to 15 joints the model is compiled
(12 joints: 3.3 MB, 29 s; 14: 5.8 MB; 16: 9.6 MB)."""


def flags_for(source: str) -> tuple[str, ...]:
    """The compiler flags for ``source``: :data:`LARGE_FLAGS` above :data:`LARGE_SOURCE`."""
    return LARGE_FLAGS if len(source) > LARGE_SOURCE else FLAGS

NATIVE = Path(__file__).resolve().parent
"""The C sources shipped with the package (``rctcert/native/``)."""


def native_source(name: str) -> str:
    """The text of ``rctcert/native/<name>`` (part of every compiled library's hash)."""
    return (NATIVE / name).read_text(encoding="utf-8")


def cache_dir() -> Path:
    """Where compiled models are kept: ``$RCTCERT_CACHE`` or ``~/.cache/rctcert``."""
    return cache_root() / "compiled"


def compiler() -> str | None:
    """The C compiler (``$CC``, gcc or cc); None if none is found or ``RCTCERT_NO_COMPILE=1``."""
    if os.environ.get("RCTCERT_NO_COMPILE") == "1":
        return None
    return os.environ.get("CC") or shutil.which("gcc") or shutil.which("cc")


def shared_library(source: str, name: str,
                   flags: tuple[str, ...] | None = None) -> ctypes.CDLL | None:
    """Compile C ``source`` into a shared library once per machine and load it.

    The library is cached in :func:`cache_dir` under ``name`` and the hash of the source and
    flags, and written atomically, so concurrent runs never load half a file. ``flags``
    replaces :func:`flags_for`'s choice (e.g. a small hand-written loop that wants -O3).

    Returns:
        The loaded library, or None when no compiler is found, the source is above
        :data:`MAX_SOURCE` or compilation fails (the callers then fall back to
        Python/numpy paths with identical semantics).

    """
    cc = compiler()
    if cc is None or len(source) > MAX_SOURCE:
        return None
    flags = flags_for(source) if flags is None else flags
    digest = hashlib.sha256((source + " ".join(flags)).encode()).hexdigest()[:24]
    target = cache_dir() / f"{name}-{digest}.so"
    if not target.exists():
        target.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory() as tmp:
            src = Path(tmp) / f"{name}.c"
            src.write_text(source)
            out = Path(tmp) / f"{name}.so"
            cmd = [cc, *flags, str(src), "-o", str(out), "-lm"]
            if subprocess.run(cmd, capture_output=True).returncode != 0:
                return None
            tmp_target = target.with_suffix(f".{os.getpid()}.tmp")
            shutil.copy(out, tmp_target)
            os.replace(tmp_target, target)
    return ctypes.CDLL(str(target))


class LazyLibrary:
    """A shared library built (or loaded from the cache) on first use in this process.

    Calling it returns the library, or None when ``RCTCERT_NO_COMPILE=1`` or the build
    returned None; a failed build is remembered and not retried. Forked workers inherit
    what the parent built. The kernels (:mod:`rctcert.native.kernels`) and the interval VM
    (:mod:`rctcert.native.interval_vm`) each keep one.

    Args:
        build: Compiles and declares the library (e.g. through :func:`shared_library`).

    """

    def __init__(self, build: Callable[[], ctypes.CDLL | None]):
        self._build = build
        self.lib: ctypes.CDLL | None = None
        self._failed = False

    def __call__(self) -> ctypes.CDLL | None:
        """The library, built now if this is the first call; None without one."""
        if os.environ.get("RCTCERT_NO_COMPILE") == "1":
            return None
        if self.lib is None and not self._failed:
            self.lib = self._build()
            self._failed = self.lib is None
        return self.lib
