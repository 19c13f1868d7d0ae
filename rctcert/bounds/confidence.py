"""What a sampled worst case says about the whole region: the scenario bound, convergence.

A sampled maximum is a lower estimate of the sup over the region. Two statements can be
made about it without any assumption on the robot:

* **Probabilistic (scenario bound).** Let ``f(q)`` be a constant's per-configuration value
  (its worst case over every other set at that q, as the engine computes it) and let
  ``q_1..q_N`` be independent and uniformly distributed in the region. With
  ``V ≥ max_i f(q_i)`` (for an inf: ``V ≤ min_i f(q_i)``), the probability mass
  (volume fraction) of ``{q : f(q) > V}`` is below ε with confidence at least
  ``1 − (1 − ε)^N``: the mass is at least ε only if all N samples missed a set of mass at
  least ε, which has probability at most ``(1 − ε)^N`` (this holds for any distribution of
  f(q), ties included). :func:`scenario_epsilon` inverts it for a chosen confidence.
* **Convergence.** The running worst case against sample count, at powers of two; a
  constant is flagged not converged when the last doubling moved it by more than 1 %
  (:func:`converged`).

Sobol points are not independent, so the scenario bound does not apply to them.
:func:`sample_with_iid` therefore draws an independent iid set beside them; see its
docstring for why the statement holds for the value computed over the union (and for a
refined value, which is only worse).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from rctcert.bounds.constants import CONSTANT_BY_NAME, Bound
from rctcert.samples import sample_region

DEFAULT_CONFIDENCE = 0.99
CONVERGENCE_RTOL = 0.01
IID_STREAM = 0x11D
"""Spawn key of the iid stream beside a Sobol set (independent of the scrambling's stream)."""


def scenario_epsilon(n_iid: int, confidence: float = DEFAULT_CONFIDENCE, *,
                     looks: int = 1) -> float:
    """The ε of the scenario bound: ``ε = 1 − (1 − β)^(1/N)``, β the confidence.

    Args:
        n_iid: N, the number of independent uniform samples (≥ 1).
        confidence: β in (0, 1).
        looks: When the sample count was chosen by looking at the iid values (e.g.
            doubling until converged, the decision taken on data that includes the iid
            points), the number of sample counts at which the procedure could have
            stopped; the union bound then spends ``(1 − β)/looks`` per count. Leave it at 1
            when the count was fixed in advance or decided on the Sobol points only.

    Returns:
        ε in (0, 1): with confidence β, less than this fraction of the region's volume has
        a value worse than the sampled worst case.

    """
    if n_iid < 1:
        raise ValueError(f"the scenario bound needs at least one iid sample, got {n_iid}")
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1), got {confidence}")
    if looks < 1:
        raise ValueError(f"looks must be at least 1, got {looks}")
    miss = (1.0 - confidence) / looks
    # 1 − miss^(1/N), written with expm1 so that large N keeps its digits.
    return -math.expm1(math.log(miss) / n_iid)


def joint_scenario_epsilon(n_iid: int, constants: int,
                           confidence: float = DEFAULT_CONFIDENCE, *, looks: int = 1) -> float:
    """ε for ``constants`` sampled worst cases at once: the scenario result with d variables.

    The d worst cases ``t_j = max_i f_j(q_i)`` are the unique solution of the scenario
    program ``min Σ_j t_j  s.t.  t_j ≥ f_j(q_i)`` for all i, j: convex, with d decision
    variables. Its violation probability is the volume fraction of
    ``{q : f_j(q) > t_j for some j}``, the set where any constant is worse than its
    certified value (and a certified value at least as bad as ``t_j`` only shrinks it). By
    Campi & Garatti (SIAM J. Optim. 19(3), 2008, Thm. 1), which needs no assumption on the
    f_j beyond existence and uniqueness of the solution, the probability over the N iid
    samples that it exceeds ε is at most ``Σ_{i<d} C(N, i) ε^i (1 − ε)^(N−i)``; ε is the
    root of that binomial tail at the miss probability ``(1 − β)/looks``. For d = 1 it is
    :func:`scenario_epsilon`.

    Args:
        n_iid: N, the independent uniform samples (≥ ``constants``).
        constants: d, the number of constants stated together (≥ 1).
        confidence: β in (0, 1).
        looks: As in :func:`scenario_epsilon`.

    """
    from scipy.special import betaincinv

    if constants < 1:
        raise ValueError(f"constants must be at least 1, got {constants}")
    if n_iid < constants:
        raise ValueError(f"the joint scenario bound needs at least {constants} iid samples, "
                         f"got {n_iid}")
    scenario_epsilon(n_iid, confidence, looks=looks)  # the same argument checks
    miss = (1.0 - confidence) / looks
    # BinomCDF(d − 1; N, ε) = I_{1−ε}(N − d + 1, d): solve I_x(N − d + 1, d) = miss for x,
    # then step ε up until the tail, summed independently, is within the miss probability
    # (it decreases in ε), so that rounding in the inversion never states too small an ε.
    eps = float(1.0 - betaincinv(n_iid - constants + 1, constants, miss))
    for _ in range(64):
        if binomial_tail(n_iid, constants, eps) <= miss:
            break
        eps = min(1.0, eps * (1.0 + 1e-12) + 1e-300)
    return eps


def binomial_tail(n_iid: int, constants: int, epsilon: float) -> float:
    """``Σ_{i<d} C(N, i) ε^i (1 − ε)^(N−i)``, the miss of :func:`joint_scenario_epsilon`.

    Summed in log space term by term (an independent route from the incomplete beta).
    """
    total = 0.0
    for i in range(constants):
        log_term = (math.lgamma(n_iid + 1) - math.lgamma(i + 1) - math.lgamma(n_iid - i + 1)
                    + i * math.log(epsilon) + (n_iid - i) * math.log1p(-epsilon))
        total += math.exp(log_term)
    return total


def stopping_looks(start: int, max_samples: int) -> int:
    """Sample counts at which doubling from ``start`` up to ``max_samples`` may stop (≥ 1)."""
    looks, count = 1, start
    while 2 * count <= max_samples:
        count *= 2
        looks += 1
    return looks


def scenario_confidence(n_iid: int, epsilon: float) -> float:
    """The confidence ``1 − (1 − ε)^N`` that less than ε of the region is worse."""
    if n_iid < 1:
        raise ValueError(f"the scenario bound needs at least one iid sample, got {n_iid}")
    if not 0.0 < epsilon < 1.0:
        raise ValueError(f"epsilon must be in (0, 1), got {epsilon}")
    return -math.expm1(n_iid * math.log1p(-epsilon))


def _ceil_sig(x: float, digits: int = 2) -> float:
    """``x`` rounded up to ``digits`` significant digits (so "less than" stays true)."""
    if x <= 0:
        return x
    scale = 10 ** (math.floor(math.log10(x)) - digits + 1)
    return math.ceil(round(x / scale, 9)) * scale


def _round_away(x: float, up: bool, digits: int = 6) -> float:
    """``x`` to ``digits`` significant digits, rounded up (``up``) or down."""
    if x == 0 or not math.isfinite(x):
        return x
    scale = 10 ** (math.floor(math.log10(abs(x))) - digits + 1)
    m = round(x / scale, 9)
    return (math.ceil(m) if up else math.floor(m)) * scale


def _floor_pct(x: float) -> str:
    """A confidence as a percentage, rounded down, with two significant digits of 1 − x."""
    pct, miss = 100 * x, 100 * (1 - x)
    decimals = max(0, 1 - math.floor(math.log10(miss))) if miss > 0 else 6
    scale = 10**decimals
    shown = math.floor(round(pct * scale, 6)) / scale
    text = f"{shown:.{decimals}f}"
    return text.rstrip("0").rstrip(".") if "." in text else text


def _fmt_pct(fraction: float) -> str:
    pct = _ceil_sig(100 * fraction)
    return f"{pct:.4g}"


def statement(name: str, symbol: str, n_iid: int, epsilon: float, confidence: float, *,
              value: float | None = None, unit: str | None = None,
              kind: str | None = None) -> str:
    """One sentence a reviewer can quote, for a sampled constant.

    Args:
        name: The constant's key (``M_max``, ``sigma``, ...); when it is one of
            :data:`rctcert.bounds.CONSTANTS`, ``unit`` and ``kind`` default to its own.
        symbol: How the constant is written (``‖M‖``).
        n_iid: Independent uniform samples the statement rests on.
        epsilon: ε (e.g. from :func:`scenario_epsilon`); shown rounded *up*.
        confidence: The confidence; shown rounded *down*.
        value: The value the thresholds use (sampled or refined): the statement holds for
            any value at least as bad as the worst of the iid samples. Shown to six
            significant digits, rounded outwards (up for a sup, down for an inf).
        unit: Unit of ``value``.
        kind: ``"sup"`` (exceeds) or ``"inf"`` (falls below).

    Example:
        "With confidence 99 %, the configurations of the region at which ‖M‖ exceeds
        7.98 kg·m² make up less than 0.12 % of the region (by volume), by the scenario
        bound over 4096 independent uniform samples."

    """
    known = CONSTANT_BY_NAME.get(name)
    if kind is None:
        kind = known.kind if known is not None else "sup"
    if unit is None and known is not None:
        unit = known.unit
    verb = "exceeds" if kind == "sup" else "falls below"
    if value is None:
        what = f"at which {symbol} {verb} its sampled worst case"
    else:
        # Rounded outwards, so that the set named is inside the set the bound is about.
        shown = (f"{_round_away(value, up=kind == 'sup'):.6g}"
                 + ("" if not unit or unit == "1" else f" {unit}"))
        what = f"at which {symbol} {verb} {shown}"
    return (f"With confidence {_floor_pct(confidence)} %, the configurations of the region "
            f"{what} make up less than {_fmt_pct(epsilon)} % of the region (by volume), by "
            f"the scenario bound over {n_iid} independent uniform samples.")


def running_worst(values: np.ndarray, kind: str) -> list[tuple[int, float]]:
    """Running worst case at 1, 2, 4, ... samples and at the last one (as ``Bound.history``).

    Use it on a subset, e.g. ``running_worst(bound.per_sample[~iid_mask], kind)`` for the
    Sobol points alone (whose power-of-two prefixes are balanced nets).
    """
    values = np.asarray(values, dtype=float)
    if len(values) == 0:
        return []
    acc = (np.maximum if kind == "sup" else np.minimum).accumulate(values)
    counts = [2**k for k in range(int(np.log2(len(acc))) + 1)]
    if counts[-1] != len(acc):
        counts.append(len(acc))
    return [(c, float(acc[c - 1])) for c in counts]


def last_change(history: Sequence[tuple[int, float]]) -> float | None:
    """Relative change of the worst case over the last doubling of the sample count.

    Compares the last entry (count N) with the entry at the largest count ≤ N/2, relative
    to the latter: ``|v_N − v_{N/2}| / |v_{N/2}|``. ``None`` when the history has no such
    pair (fewer than two samples).
    """
    if not history:
        return None
    n_last, v_last = history[-1]
    earlier = [(n, v) for n, v in history if 2 * n <= n_last]
    if not earlier:
        return None
    _, v_half = earlier[-1]
    scale = abs(v_half) or abs(v_last)
    if scale == 0:
        return 0.0
    return abs(v_last - v_half) / scale


def converged(history: Sequence[tuple[int, float]], rtol: float = CONVERGENCE_RTOL) -> bool:
    """False when the last doubling of the sample count moved the worst case by > ``rtol``.

    A history too short to contain a doubling is not converged.
    """
    change = last_change(history)
    return change is not None and change <= rtol


def iid_worst(values: np.ndarray, iid_mask: np.ndarray, kind: str) -> float:
    """The worst case over the iid samples alone (what the scenario bound is about)."""
    sub = np.asarray(values, dtype=float)[np.asarray(iid_mask, dtype=bool)]
    if len(sub) == 0:
        raise ValueError("no iid sample")
    return float(sub.max() if kind == "sup" else sub.min())


@dataclass(frozen=True)
class Assessment:
    """What the samples say about one bound: the fields the certificate adds to it.

    Attributes:
        epsilon: ε of the scenario bound (volume fraction of the region).
        confidence: The confidence of the statement.
        n_iid: The independent uniform samples it rests on.
        iid_worst: The worst case over those samples alone (``value`` is at least as bad).
        statement: :func:`statement` for ``value``.
        history: Running worst case at powers of two (see :func:`assess`).
        converged: :func:`converged` of ``history``.
        last_change: The relative move over the last doubling (``None``: too few samples).

    """

    epsilon: float
    confidence: float
    n_iid: int
    iid_worst: float
    statement: str
    history: list[tuple[int, float]]
    converged: bool
    last_change: float | None

    def entry(self) -> dict[str, Any]:
        """JSON-ready fields: epsilon, confidence, n_iid, statement, converged, history."""
        return {
            "epsilon": self.epsilon,
            "confidence": self.confidence,
            "n_iid": self.n_iid,
            "iid_worst": self.iid_worst,
            "statement": self.statement,
            "converged": self.converged,
            "last_change": self.last_change,
            "history": [[n, v] for n, v in self.history],
        }


def assess(bound: Bound, iid_mask: np.ndarray, *, value: float | None = None,
           confidence: float = DEFAULT_CONFIDENCE, rtol: float = CONVERGENCE_RTOL,
           looks: int = 1) -> Assessment:
    """The scenario statement and the convergence record of one sampled bound.

    Args:
        bound: From ``engine.run(qs)``, with ``qs`` from :func:`sample_with_iid`.
        iid_mask: The mask :func:`sample_with_iid` returned with ``qs``.
        value: The value the thresholds use (default ``bound.value``; pass the refined
            value). It must be at least as bad as the iid worst case (it is, when it is the
            worst over the union or worse).
        confidence: Of the scenario statement.
        rtol: Convergence tolerance of the last doubling.
        looks: Sample counts the procedure could have stopped at, when the decision looked
            at the iid points themselves (``sampling.method = "iid"`` with doubling until
            converged); see :func:`scenario_epsilon`.

    The history is taken over the Sobol points alone when there are any (their
    power-of-two prefixes are balanced nets, and a decision to stop doubling taken on them
    leaves the iid points independent of it), else over the iid points.

    Raises:
        ValueError: ``value`` is better than the iid worst case (the statement would not
            follow from the scenario bound).

    """
    mask = np.asarray(iid_mask, dtype=bool)
    d = bound.definition
    worst = iid_worst(bound.per_sample, mask, d.kind)
    value = bound.value if value is None else float(value)
    if (value < worst) if d.kind == "sup" else (value > worst):
        raise ValueError(f"{bound.name}: value {value!r} is better than the iid worst case "
                         f"{worst!r}; the scenario statement does not cover it")
    n_iid = int(mask.sum())
    eps = scenario_epsilon(n_iid, confidence, looks=looks)
    sobol = bound.per_sample[~mask]
    history = running_worst(sobol if len(sobol) else bound.per_sample, d.kind)
    return Assessment(
        epsilon=eps,
        confidence=confidence,
        n_iid=n_iid,
        iid_worst=worst,
        statement=statement(bound.name, d.symbol, n_iid, eps, confidence, value=value,
                            unit=d.unit, kind=d.kind),
        history=history,
        converged=converged(history, rtol),
        last_change=last_change(history),
    )


def _iid_rng(seed: int, method: str) -> np.random.Generator:
    if method == "iid":
        return np.random.default_rng(seed)  # as rctcert.samples.sample_region(method="iid")
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(IID_STREAM,)))


def sample_with_iid(q_min: np.ndarray, q_max: np.ndarray, count: int, seed: int,
                    method: str = "sobol") -> tuple[np.ndarray, np.ndarray]:
    """Configurations for a sampled bound that carries a scenario statement.

    ``method="sobol"``: ``count`` scrambled Sobol points (exactly those of
    :func:`rctcert.samples.sample_region` with the same seed) followed by ``count`` iid
    uniform points from an independent stream (``SeedSequence(seed, spawn_key=(0x11D,))``,
    statistically independent of the stream that scrambles the Sobol points).
    ``method="iid"``: ``count`` iid points (those of ``sample_region(method="iid")``), every
    one marked iid. Deterministic in the seed; both parts have the prefix property (the
    first k points of a larger count are the points of count k), so doubling the count
    only adds points.

    Why the scenario statement holds for the union: only the iid part is used for it. Its
    N points are independent and uniform, so with probability at least
    ``1 − (1 − ε)^N`` the set ``{q : f(q) > max over the iid points}`` has volume fraction
    below ε. The value the certificate reports, V, is the worst case over the union (and
    after refinement possibly worse still), so ``V ≥ max over the iid points`` and
    ``{f > V}`` is a subset of that set: its fraction is below ε with at least the same
    confidence. The Sobol points only make V worse (and converge faster); nothing is
    claimed about them. When the count is chosen adaptively (doubling until converged),
    take the decision on the Sobol points alone: the iid stream is independent of them,
    so given the decision the N iid points are still iid uniform and the statement holds as
    written (otherwise use ``scenario_epsilon(..., looks=k)``).

    Args:
        q_min: Lower region bound per joint.
        q_max: Upper region bound per joint.
        count: Points of each kind.
        seed: The sampling seed.
        method: ``"sobol"`` or ``"iid"``.

    Returns:
        ``(qs, iid_mask)``: ``(2·count, n)`` (``(count, n)`` for iid) configurations, Sobol
        first, and a boolean mask of the iid rows.

    """
    q_min, q_max = np.asarray(q_min, float), np.asarray(q_max, float)
    n = len(q_min)
    if count < 1:
        raise ValueError(f"count must be at least 1, got {count}")
    iid = q_min + _iid_rng(seed, method).random((count, n)) * (q_max - q_min)
    if method == "iid":
        return iid, np.ones(count, dtype=bool)
    if method != "sobol":
        raise ValueError(f"unknown sampling method {method!r}; use 'sobol' or 'iid'")
    sobol = sample_region(q_min, q_max, count, seed=seed, method="sobol")
    mask = np.concatenate([np.zeros(count, dtype=bool), np.ones(count, dtype=bool)])
    return np.vstack([sobol, iid]), mask


__all__ = ["CONVERGENCE_RTOL", "DEFAULT_CONFIDENCE", "Assessment", "assess", "binomial_tail",
           "converged", "iid_worst", "joint_scenario_epsilon", "last_change", "running_worst",
           "sample_with_iid", "scenario_confidence", "scenario_epsilon", "statement",
           "stopping_looks"]
