"""Cells are independent: evaluate the chunks of a batch on local processes or on Dask.

The branch and bound decides which cells to evaluate and cuts every batch into chunks of
:data:`~rctcert.prove.bnb.CHUNK` cells; an :class:`Evaluator` only runs chunks and
returns their bounds in order. Whatever runs them (this process, forked workers, a Dask
cluster), each chunk is evaluated by a :class:`~rctcert.prove.family.Family` built from
the same :class:`~rctcert.prove.family.MatrixSpec` s on the same cells, so the proof is
the same bit for bit.

* Local (default): ``workers`` forked processes (default the usable cores, as the bound
  engine's :func:`~rctcert.bounds.engine.default_workers`) inherit the families through
  a module global, as :meth:`rctcert.bounds.engine.BoundEngine.run` does; one worker, or
  no ``fork`` on the platform, evaluates in this process.
* Dask: ``scheduler`` is an address (``"tcp://host:8786"``) or a ``distributed.Client``.
  Each family is scattered to every worker once (it pickles as its specs and is rebuilt
  there); chunks are mapped and gathered in order. dask is imported only then (the
  optional extra ``rctcert[cluster]``).
"""

from __future__ import annotations

import multiprocessing
from collections.abc import Mapping, Sequence
from types import TracebackType
from typing import Any

import numpy as np

from rctcert.bounds.engine import default_workers
from rctcert.errors import InputError
from rctcert.prove.bnb import Mapper
from rctcert.prove.cell import CellBounds
from rctcert.prove.family import CellFamily

_FAMILIES: Mapping[str, CellFamily] = {}
"""The families a forked worker evaluates with (inherited from the parent at fork)."""

Job = tuple[str, np.ndarray, np.ndarray, bool, bool]


def _evaluate_local(job: Job) -> CellBounds:
    key, c, r, lower, upper = job
    return _FAMILIES[key](c, r, lower=lower, upper=upper)


def _evaluate_remote(family: CellFamily, c: np.ndarray, r: np.ndarray, lower: bool,
                     upper: bool) -> CellBounds:
    return family(c, r, lower=lower, upper=upper)


CONNECT_SECONDS = 10
"""How long to try to reach a Dask scheduler before giving up (s)."""

class Evaluator:
    """Runs chunks of cells of named families; a context manager (starts and stops workers).

    Args:
        families: The families the searches will use, by name.
        workers: Local worker processes (default: the usable cores); ignored with a
            scheduler.
        scheduler: A Dask scheduler address or a ``distributed.Client``; None for local.

    """

    def __init__(self, families: Mapping[str, CellFamily], *, workers: int | None = None,
                 scheduler: Any = None):
        self.families = dict(families)
        self.workers = max(1, default_workers() if workers is None else int(workers))
        self.scheduler = scheduler
        self._pool: Any = None
        self._client: Any = None
        self._own_client = False
        self._scattered: dict[str, Any] = {}

    @property
    def where(self) -> str:
        """Where the cells run, in words (for the certificate)."""
        if self.scheduler is not None:
            return "dask"
        return f"{self.workers} local process{'es' if self.workers > 1 else ''}"

    def __enter__(self) -> Evaluator:
        global _FAMILIES
        if self.scheduler is not None:
            try:
                from distributed import Client  # the optional extra, only when asked for
            except ImportError:
                raise InputError(
                    "a Dask scheduler was given, but dask's distributed package is not "
                    "installed: pip install 'rctcert[cluster]', or leave --scheduler out to "
                    "evaluate the cells in local processes.", where="--scheduler") from None
            if isinstance(self.scheduler, str):
                try:
                    self._client = Client(self.scheduler, timeout=CONNECT_SECONDS)
                except (OSError, TimeoutError, ValueError) as err:
                    raise InputError(
                        f"cannot reach the Dask scheduler at {self.scheduler!r} ({err}). "
                        "Start one with `dask scheduler` and its workers with `dask worker "
                        "ADDRESS` (README, 'A proof on a cluster'), check the address, or "
                        "leave --scheduler out to use local processes.",
                        where="--scheduler") from None
                self._own_client = True
            else:
                self._client = self.scheduler
            self._scattered = {k: self._client.scatter(f, broadcast=True, hash=False)
                               for k, f in self.families.items()}
        elif self.workers > 1 and "fork" in multiprocessing.get_all_start_methods():
            _FAMILIES = self.families
            self._pool = multiprocessing.get_context("fork").Pool(self.workers)
        return self

    def __exit__(self, kind: type[BaseException] | None, value: BaseException | None,
                 trace: TracebackType | None) -> None:
        global _FAMILIES
        if self._pool is not None:
            self._pool.terminate()
            self._pool.join()
            self._pool = None
            _FAMILIES = {}
        if self._client is not None:
            for fut in self._scattered.values():
                fut.release()
            if self._own_client:
                self._client.close()
            self._client, self._scattered = None, {}

    def mapper(self, key: str) -> Mapper:
        """The chunk evaluator of family ``key`` for :func:`~rctcert.prove.bnb.prove`."""
        family = self.families[key]

        def run(chunks: Sequence[tuple[np.ndarray, np.ndarray]], lower: bool, upper: bool
                ) -> list[CellBounds]:
            if self._client is not None:
                k = len(chunks)
                futures = self._client.map(
                    _evaluate_remote, [self._scattered[key]] * k, [c for c, _ in chunks],
                    [r for _, r in chunks], [lower] * k, [upper] * k, pure=False)
                return list(self._client.gather(futures))
            if self._pool is not None and len(chunks) > 1:
                return list(self._pool.map(
                    _evaluate_local, [(key, c, r, lower, upper) for c, r in chunks],
                    chunksize=1))
            return [family(c, r, lower=lower, upper=upper) for c, r in chunks]

        return run
