"""What a sampled worst case says about the region: one bound's assessment.

:func:`assess` joins, for one sampled bound, the scenario statement over its iid samples
(:mod:`rctcert.bounds.scenario_bound`; :func:`statement` is the sentence a reviewer can
quote) and its convergence record: the running worst case against sample count, at powers
of two (:func:`running_worst`); a constant is flagged not converged when the last doubling
moved it by more than 1 % (:func:`converged`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from rctcert.bounds.constants import CONSTANT_BY_NAME, Bound
from rctcert.bounds.scenario_bound import DEFAULT_CONFIDENCE, scenario_epsilon

CONVERGENCE_RTOL = 0.01
"""A bound is converged when the last doubling of the samples moved it by at most this."""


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
        bound: From ``engine.run(qs)``, with ``qs`` from
            :func:`rctcert.bounds.iid_samples.sample_with_iid`.
        iid_mask: The mask ``sample_with_iid`` returned with ``qs``.
        value: The value the thresholds use (default ``bound.value``; pass the refined
            value). It must be at least as bad as the iid worst case (it is, when it is the
            worst over the union or worse).
        confidence: Of the scenario statement.
        rtol: Convergence tolerance of the last doubling.
        looks: Sample counts the procedure could have stopped at, when the decision looked
            at the iid points themselves (``sampling.method = "iid"`` with doubling until
            converged); see
            :func:`rctcert.bounds.scenario_bound.scenario_epsilon`.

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



__all__ = ["CONVERGENCE_RTOL", "Assessment", "assess", "converged", "iid_worst", "last_change",
           "running_worst", "statement"]
