"""One BLAS thread per process: rctcert's linear algebra is batches of small matrices.

The engine, the searches and the proof multiply and factor batches of n×n matrices
(n ≤ 21) through numpy's batched routines; OpenBLAS would start a thread pool for each
call, and its threads spin while they wait. On a 6-joint chain
(``benchmarks/bench_threads.py``) the default pool cost about a third more CPU time
than one thread, for the same result, and its spinning threads compete with the forked
workers, which are where the parallelism is. :func:`one_blas_thread` limits every BLAS
library numpy loaded to one thread, through threadpoolctl (which knows each library's
own call for it), for the duration of a command; forked workers inherit the limit.
BLAS threading splits the output of a product, not its sums, so no value changes.
``RCTCERT_BLAS_THREADS`` sets another limit (``0``: leave the BLAS as it is).
"""

from __future__ import annotations

import os
from contextlib import AbstractContextManager, nullcontext

import numpy  # noqa: F401  (loads numpy's BLAS, so that the limit reaches it)
from threadpoolctl import threadpool_limits


def one_blas_thread() -> AbstractContextManager[object]:
    """A context in which every loaded BLAS uses one thread (restored on exit).

    ``RCTCERT_BLAS_THREADS`` overrides the limit; ``0`` leaves the BLAS alone.

    Importing this module loads numpy, so its BLAS is among those limited; a library
    loaded later inside the context is not.
    """
    limit = int(os.environ.get("RCTCERT_BLAS_THREADS", "1") or 1)
    return nullcontext() if limit <= 0 else threadpool_limits(limits=limit, user_api="blas")


__all__ = ["one_blas_thread"]
