"""rctcert/threads.py: one BLAS thread inside a command, the environment's override, and
the same numbers either way (the engine on ur5, with and without the limit)."""

from __future__ import annotations

import numpy as np
from threadpoolctl import threadpool_info, threadpool_limits

from rctcert.bounds.engine import BoundEngine
from rctcert.dynamics.symbolic import Basis
from rctcert.problem import resolve
from rctcert.samples import sample_region
from rctcert.spec import load_spec
from rctcert.threads import one_blas_thread


def _blas_threads() -> dict[str, int]:
    return {str(i["filepath"]): int(i["num_threads"]) for i in threadpool_info()
            if i["user_api"] == "blas"}


def test_one_blas_thread_limits_and_restores(monkeypatch) -> None:
    """Every loaded BLAS at one thread inside, each back to its own setting after (some
    BLAS builds another library loads are single-threaded whatever is asked)."""
    monkeypatch.delenv("RCTCERT_BLAS_THREADS", raising=False)
    with threadpool_limits(limits=2, user_api="blas"):
        before = _blas_threads()
        assert 2 in before.values()  # numpy's OpenBLAS takes the limit
        with one_blas_thread():
            assert set(_blas_threads().values()) == {1}
        assert _blas_threads() == before
        monkeypatch.setenv("RCTCERT_BLAS_THREADS", "0")  # leave the BLAS alone
        with one_blas_thread():
            assert _blas_threads() == before


def test_engine_values_do_not_depend_on_blas_threads(specs_dir) -> None:
    p = resolve(load_spec(specs_dir / "ur5.toml"))
    r = p.robot
    engine = BoundEngine(p, Basis(r.model, r.payload_joint, r.payload_placement))
    qs = sample_region(p.q_min, p.q_max, 96, seed=2)
    with threadpool_limits(limits=1, user_api="blas"):
        one = engine.evaluate(qs).values
    with threadpool_limits(limits=2, user_api="blas"):
        two = engine.evaluate(qs).values
    for k, v in one.items():
        np.testing.assert_array_equal(v, two[k], err_msg=k)
