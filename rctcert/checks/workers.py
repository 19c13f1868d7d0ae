"""Independent closed-loop runs in parallel worker processes, results in the order asked.

The scenario runs of :func:`rctcert.checks.run.run_checks`, and each gain's runs in the
empirical bisection (:mod:`rctcert.checks.empirical`), are independent: each is a pure
function of its seed and gain. A :class:`RunPool` evaluates them in forked worker processes,
as the bound engine does (:meth:`rctcert.bounds.engine.BoundEngine.run`): the function is
left in a module global before the fork, so the workers inherit it, and only the arguments
and the results (:class:`~rctcert.checks.trace.Trace`, numpy arrays) are pickled. The
results come back in the order of the arguments and are those of a sequential run (the
same code on the same inputs, bit for bit). Where ``fork`` is not available, inside a
daemonic process (a pool's worker may not have children), or for a single run, the pool
runs everything here, one run after another.
"""

from __future__ import annotations

import multiprocessing
from collections.abc import Callable, Sequence
from multiprocessing.pool import Pool
from types import TracebackType
from typing import Any, Generic, TypeVar

from rctcert.bounds.engine import default_workers

A = TypeVar("A")
R = TypeVar("R")

_WORKER_RUN: Callable[[Any], Any] | None = None
"""The function a forked worker runs (inherited from the parent at fork)."""


def _call(arg: Any) -> Any:
    assert _WORKER_RUN is not None
    return _WORKER_RUN(arg)


def usable_workers(runs: int, workers: int | None = None) -> int:
    """Worker processes worth starting for ``runs`` independent runs (1: run them here).

    Args:
        runs: How many runs there are at most at once.
        workers: Processes asked for; default :func:`rctcert.bounds.engine.default_workers`
            (the usable cores, or ``RCTCERT_WORKERS``).

    """
    n = default_workers() if workers is None else max(1, int(workers))
    if (n <= 1 or runs <= 1 or "fork" not in multiprocessing.get_all_start_methods()
            or multiprocessing.current_process().daemon):
        return 1
    return min(n, runs)


class RunPool(Generic[A, R]):
    """``run`` on batches of arguments, in forked workers or here (a context manager).

    Args:
        run: One run: a pure function of its argument (a seed, or a gain and a seed).
        runs: The most arguments :meth:`map` is given at once (caps the workers).
        workers: Processes asked for (see :func:`usable_workers`).

    """

    def __init__(self, run: Callable[[A], R], runs: int, workers: int | None = None):
        self.run = run
        self.workers = usable_workers(runs, workers)
        self._pool: Pool | None = None
        self._previous: Callable[[Any], Any] | None = None

    def __enter__(self) -> RunPool[A, R]:
        if self.workers > 1:
            global _WORKER_RUN
            self._previous, _WORKER_RUN = _WORKER_RUN, self.run
            self._pool = multiprocessing.get_context("fork").Pool(self.workers)
        return self

    def __exit__(self, kind: type[BaseException] | None, error: BaseException | None,
                 trace: TracebackType | None) -> None:
        if self._pool is not None:
            global _WORKER_RUN
            self._pool.terminate()
            self._pool.join()
            self._pool = None
            _WORKER_RUN = self._previous

    def map(self, args: Sequence[A]) -> list[R]:
        """The runs of ``args``, in their order (in the workers when there are any)."""
        if self._pool is None or len(args) <= 1:
            return [self.run(a) for a in args]
        return list(self._pool.map(_call, list(args), chunksize=1))


def map_runs(run: Callable[[A], R], args: Sequence[A], workers: int | None = None
             ) -> list[R]:
    """``[run(a) for a in args]``, with the runs spread over worker processes."""
    with RunPool(run, len(args), workers) as pool:
        return pool.map(args)


__all__ = ["RunPool", "map_runs", "usable_workers"]
