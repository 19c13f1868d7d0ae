"""Scenario runs in worker processes: the same results, in the same order, as one by one."""

from __future__ import annotations

import multiprocessing
import os
from pathlib import Path

import numpy as np
import pytest

from rctcert.check import Result, check
from rctcert.checks import run_checks
from rctcert.checks.empirical import minimal_gain
from rctcert.checks.trace import Trace
from rctcert.checks.workers import RunPool, map_runs, usable_workers
from rctcert.spec import load_spec

FORK = "fork" in multiprocessing.get_all_start_methods()


def _square_and_pid(x: int) -> tuple[int, int]:
    return x * x, os.getpid()


@pytest.mark.skipif(not FORK, reason="no fork on this platform")
def test_map_runs_keeps_the_order_and_uses_workers() -> None:
    out = map_runs(_square_and_pid, list(range(7)), workers=2)
    assert [v for v, _ in out] == [x * x for x in range(7)]
    assert os.getpid() not in {pid for _, pid in out}  # every run in a worker


def test_one_run_or_one_worker_runs_here(monkeypatch: pytest.MonkeyPatch) -> None:
    assert usable_workers(1, 8) == 1
    assert usable_workers(5, 1) == 1
    assert usable_workers(3, 8) == (3 if FORK else 1)
    monkeypatch.setenv("RCTCERT_WORKERS", "1")
    assert usable_workers(5) == 1
    with RunPool(_square_and_pid, 4) as pool:
        assert pool.workers == 1
        assert pool.map([3]) == [(9, os.getpid())]


@pytest.fixture(scope="module")
def result(specs_dir: Path) -> Result:
    return check(load_spec(specs_dir / "planar_2link.toml"))


@pytest.mark.skipif(not FORK, reason="no fork on this platform")
def test_parallel_scenarios_equal_the_sequential_ones(result: Result) -> None:
    kv = result.problem.spec.controller.kv
    runs = {w: run_checks(result.check_inputs, kv=kv, sdp=False, riccati=False, scenarios=3,
                          seed=5, workers=w) for w in (1, 2)}
    seq, par = runs[1], runs[2]
    assert seq.to_dict() == par.to_dict()
    # The three seeds, then the adversarial scenarios (rctcert.checks.adversarial).
    assert [tr.scenario["seed"] for tr in par.traces] == [5, 6, 7, -1, -2]
    for a, b in zip(seq.traces, par.traces, strict=True):
        assert a.checks == b.checks and a.scenario == b.scenario
        for name, arr in a.arrays().items():
            assert np.array_equal(arr, b.arrays()[name], equal_nan=True), name


def _fake(threshold: float):
    t = np.zeros(1)

    def runner(kv: float, seed: int) -> Trace:
        checks = {"passed": kv >= threshold + 10 * seed, "integrator": "ok"}
        return Trace(t, t[:, None], t[:, None], t[:, None], t[:, None], t[:, None],
                     t[:, None], t, t, t, t[:, None], t, checks)
    return runner


@pytest.mark.skipif(not FORK, reason="no fork on this platform")
def test_parallel_bisection_equals_the_sequential_one(result: Result) -> None:
    out = {w: minimal_gain(result.problem, mu=2.0, alpha=1.0, sigma=None, seeds=[0, 3, 1, 2],
                           k_start=1e3, runner=_fake(100.0), workers=w) for w in (1, 2, 3)}
    for w in (2, 3):
        assert out[w].evaluations == out[1].evaluations
        assert (out[w].runs, out[w].value, out[w].bracket) == (out[1].runs, out[1].value,
                                                                out[1].bracket)


def test_check_passes_its_workers_to_the_scenario_runs(monkeypatch: pytest.MonkeyPatch) -> None:
    """``check --workers N`` sizes the scenario runs too, and the certificate's checks agree."""
    import rctcert.checks.run as run_module
    from rctcert.options import CheckOptions, Resources

    seen: list[int | None] = []
    original = run_module.run_checks

    def spy(*args: object, **kwargs: object) -> object:
        seen.append(kwargs.get("workers"))  # type: ignore[arg-type]
        return original(*args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr("rctcert.checks.run_checks", spy)
    spec = load_spec(Path(__file__).resolve().parents[1] / "specs" / "planar_2link.toml",
                     {"sampling.samples": 64})
    opts = CheckOptions(sdp=False, riccati=False, scenarios=2, refine=False)
    one = check(spec, options=opts, resources=Resources(workers=1))
    two = check(spec, options=opts, resources=Resources(workers=2))
    assert seen == [1, 2]
    assert one.certificate.data["checks"] == two.certificate.data["checks"]
