"""The empirical minimal gain: the smallest k_v at which every scenario passes its checks.

A gain *passes* when every scenario run at it passes Lemma 1 (‖L − μI‖ < μ), Corollary 2
along the run and the ultimate bound of Lemma 2 after T_b, inside the region
(:func:`rctcert.checks.simulate.run_scenario`). The search starts at a gain expected to
pass (the lowest closed-form threshold), raises it by 10× until it passes (at most
``max_raise`` times), lowers it by 10× until it fails, then bisects in log k_v until the
bracket is narrower than ``rtol``. It assumes that passing is monotone in k_v, which a
bisection cannot verify; the bracket is reported, and the scenarios are fixed by their
seeds, so the value is reproducible. A gain's runs go to worker processes a batch at a time
(:class:`rctcert.checks.workers.RunPool`), read in the sequential order, so the result, the
evaluations and the run count are those of one run after another.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from rctcert.checks.scenarios import Scenario, ScenarioConfig
from rctcert.checks.simulate import run_scenario
from rctcert.checks.trace import Trace
from rctcert.checks.workers import RunPool
from rctcert.problem import Problem
from rctcert.status import CheckStatus

Runner = Callable[[float, int], Trace]
RTOL = 0.05
"""The bisection stops when the bracket ``k_pass/k_fail − 1`` is below this."""
CRITERIA = ("riccati_ok", "cor2_ok", "s_ok", "in_region")
"""The per-run verdicts of :func:`run_scenario` that a passing gain needs."""


@dataclass
class EmpiricalGain:
    """Result of :func:`minimal_gain`.

    Attributes:
        value: Smallest passing gain found (the upper end of the bracket), or None.
        bracket: ``(largest failing, smallest passing)`` gains (None where not found).
        status: ``"pass"`` (bracketed), ``"inconclusive"`` (no passing or no failing gain
            found in range) or ``"solver-error"`` (an integration failed).
        evaluations: ``(k_v, passed, failing seed or None, the checks it failed)`` in the
            order tried.
        runs: Scenario runs made.
        seconds: Wall time.

    """

    value: float | None
    bracket: tuple[float | None, float | None]
    status: str
    evaluations: list[tuple[float, bool, int | None, list[str]]] = field(default_factory=list)
    runs: int = 0
    seconds: float = 0.0
    note: str = ""


def minimal_gain(problem: Problem, *, mu: float, alpha: float, sigma: float | None,
                 seeds: list[int], k_start: float, metric: str = "M", rtol: float = RTOL,
                 k_floor: float = 1e-3, max_raise: int = 3,
                 config: ScenarioConfig | None = None,
                 runner: Runner | None = None, workers: int | None = None,
                 scenarios: Mapping[int, Scenario] | None = None) -> EmpiricalGain:
    """Bisect k_v for the smallest gain at which every scenario of ``seeds`` passes.

    Args:
        problem: The resolved spec and robot.
        mu: μ (1/s).
        alpha: α of the gating theorem.
        sigma: σ_P of the ultimate bound (None: each run's own).
        seeds: The scenarios.
        k_start: First gain tried (1/s).
        metric: The gating theorem's Lyapunov metric (``"M"`` or ``"M_c"``), whose own
            ultimate bound each run must meet (:func:`run_scenario`).
        rtol: Stop when ``k_pass/k_fail − 1 < rtol``.
        k_floor: Lowest gain tried.
        max_raise: Times k_start may be raised by 10× to find a passing gain.
        config: Scenario settings.
        runner: ``(k_v, seed) -> Trace``; default :func:`run_scenario` (tests replace it).
        workers: Worker processes for a gain's runs (see
            :func:`rctcert.checks.workers.usable_workers`); default the usable cores with
            the default runner, and none (this process) with a given runner, which need not
            survive a fork.
        scenarios: Scenarios by id that are not drawn from their seed (the adversarial
            ones, ids < 0), for the default runner.

    """
    t0 = time.perf_counter()

    def default_runner(kv: float, seed: int) -> Trace:
        return run_scenario(problem, kv, mu, alpha, seed, sigma=sigma, metric=metric,
                            config=config, scenario=(scenarios or {}).get(seed))

    run = runner or default_runner
    out = EmpiricalGain(None, (None, None), CheckStatus.INCONCLUSIVE)
    order = list(seeds)
    errors: list[str] = []

    def one(arg: tuple[float, int]) -> Trace:
        return run(*arg)

    def passes(kv: float, pool: RunPool[tuple[float, int], Trace]) -> bool:
        pending = list(order)
        while pending:  # a batch per round of workers, read in order: as run one by one
            batch, pending = pending[:pool.workers], pending[pool.workers:]
            for seed, trace in zip(batch, pool.map([(kv, s) for s in batch]), strict=True):
                out.runs += 1
                if not trace.checks.get("integrator", "ok") == "ok":
                    errors.append(f"k_v = {kv:.4g}, seed {seed}: {trace.checks['integrator']}")
                if not trace.passed:
                    order.remove(seed)
                    order.insert(0, seed)  # the next gain tries the hardest scenario first
                    out.evaluations.append((kv, False, seed, [
                        name for name in CRITERIA if not trace.checks.get(name, False)]))
                    return False
        out.evaluations.append((kv, True, None, []))
        return True

    with RunPool(one, len(order), workers if workers is not None
                 else None if runner is None else 1) as pool:
        return _bisect(lambda kv: passes(kv, pool), out, k_start, rtol=rtol, k_floor=k_floor,
                       max_raise=max_raise, t0=t0, errors=errors)


def _bisect(passes: Callable[[float], bool], out: EmpiricalGain, k_start: float, *,
            rtol: float, k_floor: float, max_raise: int, t0: float, errors: list[str]
            ) -> EmpiricalGain:
    """Raise k_v by 10× until it passes, lower it until it fails, then bisect in log k_v."""
    k_pass: float | None = None
    k = k_start
    for _ in range(max_raise + 1):
        if passes(k):
            k_pass = k
            break
        k *= 10
    if k_pass is None:
        out.note = f"no gain up to {k / 10:.4g} 1/s passed every scenario"
        return _finish(out, t0, errors)
    k_fail: float | None = None
    k = k_pass
    while k_fail is None:
        k /= 10
        if k < k_floor:
            out.bracket = (None, k_pass)
            out.value = k_pass
            out.note = f"every gain down to {k_floor:g} 1/s passed"
            return _finish(out, t0, errors)
        if passes(k):
            k_pass = k
        else:
            k_fail = k
    while k_pass / k_fail - 1 > rtol:
        mid = math.sqrt(k_pass * k_fail)
        if passes(mid):
            k_pass = mid
        else:
            k_fail = mid
    out.value, out.bracket, out.status = k_pass, (k_fail, k_pass), CheckStatus.PASS
    return _finish(out, t0, errors)


def _finish(out: EmpiricalGain, t0: float, errors: list[str]) -> EmpiricalGain:
    if errors:
        out.status = CheckStatus.SOLVER_ERROR
        out.note = (out.note + "; " if out.note else "") + "; ".join(errors[:3])
    out.seconds = time.perf_counter() - t0
    return out


def _binding(result: EmpiricalGain) -> list[str] | None:
    """The checks that failed at the bracket's lower end (what sets k_empirical)."""
    lo = result.bracket[0]
    for k, passed, _, failed in result.evaluations:
        if k == lo and not passed:
            return failed
    return None


def threshold_entry(result: EmpiricalGain, seeds: list[int], others: dict[str, float],
                    rtol: float = RTOL) -> dict[str, Any]:
    """``thresholds.k_empirical`` for the certificate (``ratio``: each threshold over it)."""
    value = result.value
    adversarial = [s for s in seeds if s < 0]
    term = f"bisection over {len(seeds)} scenarios"
    return {
        "value": value,
        "terms": {term: value} if value is not None else {},
        "dominant": term,
        "title": "empirical minimal gain (closed-loop scenarios)",
        "formula": ("smallest k_v at which every scenario passes Lemma 1, Corollary 2 and "
                    "the ultimate bound along its run (log bisection)"),
        "unit": "1/s",
        "printed": False,
        "outcome": "bracketed" if result.status == CheckStatus.PASS else str(result.status),
        "bracket": list(result.bracket),
        "rtol": rtol,
        "scenarios": len(seeds),
        "seeds": list(seeds),
        "adversarial": adversarial,
        "runs": result.runs,
        "evaluations": [{"kv": k, "passed": p, "failed_seed": s, "failed_checks": f}
                        for k, p, s, f in result.evaluations],
        "binding": _binding(result),
        "ratio": ({name: v / value for name, v in others.items()} if value else None),
        "note": result.note or ("an estimate from samples, not a proof: the scenarios sample "
                                "the uncertainty set, and passing is assumed monotone in "
                                "k_v"),
    }
