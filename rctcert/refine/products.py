"""The pointwise products' compass search over q (:mod:`rctcert.bounds.products`).

Each product of :data:`~rctcert.bounds.constants.PRODUCTS` is pushed further over q from
its best samples by the compass search of :mod:`rctcert.refine.direct` on the engine's own
per-configuration product. The products of one :func:`search_groups` group share the
engine's batches; :func:`rctcert.refine.refine` runs each group as one task of its worker
pool, beside the constants' refinements.
"""

from __future__ import annotations

import time
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np

from rctcert.bounds.constants import PRODUCTS, Bound
from rctcert.bounds.products import product_values
from rctcert.refine.direct import (
    BUDGET_BASIS,
    BUDGET_NOTE,
    STATUS,
    evaluate_unique,
    pattern_search,
)
from rctcert.refine.result import Refinement

REFINED_BY = ("Compass search over q on the engine's per-configuration product of the "
              "factors (rctcert.refine.direct), every point re-evaluated by the engine.")

SEARCH_STARTS = 4
"""Starts of the compass search per product: the best samples."""

BUDGET = 16_000_000
"""Eigenproblems the products' search may cost (as :data:`rctcert.refine.direct.BUDGET`).
It never binds at the default 50 batches on the shipped robots (panda: 8 products × 4
starts × 14 candidates × 50 batches × 710 eigenproblems = 1.59·10⁷) and caps long chains
(12 joints: 2066 configurations, two batches of 768)."""


def _products_at(engine: Any, cand: np.ndarray, which: np.ndarray) -> np.ndarray:
    """``(S, C)`` values of product ``PRODUCTS[which[s]]`` at the candidates ``cand[s]`` (S, C, n).

    The starts are grouped by the factors their products need, and each group is one call
    of the engine asking for those factors only (``evaluate(need=...)``; a product without
    ‖w‖ or ‖ΔC‖ skips the residual and the ΔC enumeration), each distinct row once.
    """
    out = np.empty(cand.shape[:2])
    needs = [tuple(sorted({f for f, _ in PRODUCTS[k].factors})) for k in which]
    for need in sorted(set(needs)):
        rows = np.array([i for i, x in enumerate(needs) if x == need])
        vals = evaluate_unique(engine, cand[rows].reshape(-1, cand.shape[2]), need)
        for j, i in enumerate(rows):
            sl = slice(j * cand.shape[1], (j + 1) * cand.shape[1])
            out[i] = product_values({k: v[sl] for k, v in vals.items()}, PRODUCTS[which[i]])
    return out


def _search(engine: Any, starts: np.ndarray, values: np.ndarray, which: np.ndarray,
            max_iter: int, budget: float) -> tuple[np.ndarray, np.ndarray, int, bool]:
    """The compass search of :func:`rctcert.refine.direct.pattern_search`, every product at once.

    Start ``i`` maximises product ``PRODUCTS[which[i]]``; each batch evaluates the
    candidates of every live start together (one engine call per set of factors needed,
    :func:`_products_at`), and each start reads its own product. It stops before a batch
    that would take its work past ``budget`` eigenproblems (then the flag is True).
    """
    def objective(cand: np.ndarray, live: np.ndarray) -> np.ndarray:
        return _products_at(engine, cand, which[live])

    return pattern_search(engine, starts, values, max_iter, budget, objective)


def search_groups(names: Iterable[str]) -> list[tuple[str, ...]]:
    """The products of ``names`` as independent searches, the most expensive first.

    Products with ‖w‖ among their factors (each candidate costs the residual), then those
    with ‖ΔC‖ (its vertex enumeration), then the rest. :func:`rctcert.refine.refine` runs
    each group as one task of its worker pool, beside the constants' refinements. A start's
    path does not depend on the other starts of its batch (the engine's value at a
    configuration does not depend on the rest of the batch), so the grouping changes the
    values only where a budget binds.
    """
    wanted = set(names)
    groups: list[list[str]] = [[], [], []]
    for d in PRODUCTS:
        if d.name in wanted:
            factors = {f for f, _ in d.factors}
            groups[0 if "w_max" in factors else 1 if "dC_max" in factors else 2].append(d.name)
    return [tuple(g) for g in groups if g]


def refine_products(engine: Any, products: Mapping[str, Bound], qs: np.ndarray, *,
                    names: Iterable[str] | None = None, max_iter: int = 50,
                    budget: float = BUDGET) -> dict[str, Refinement]:
    """Each product pushed further over q by a compass search on the engine's own product.

    ``engine`` is a :class:`~rctcert.bounds.engine.BoundEngine` (its ``evaluate`` gives
    every factor per configuration). Every value is the engine's at an actual
    configuration, so ``value`` is a valid worst-case estimate, never below the sampled one.
    The searches of the products refined together share the engine's batches
    (:func:`_search`): every product of ``products``, or those of ``names`` (one of
    :func:`search_groups`). ``budget`` is for all :data:`PRODUCTS`; a search over some of
    them may cost its share, and past it the search stops and the status says so (its
    values are still the engine's at the configurations tried).
    """
    t0 = time.perf_counter()
    names_q = engine.p.joint_names
    index = {d.name: k for k, d in enumerate(PRODUCTS)}
    chosen = set(products if names is None else names)
    todo = [name for name in products if name in index and name in chosen]
    budget = budget * len(todo) / len(PRODUCTS)
    picks = [np.argsort(-products[name].per_sample, kind="stable")[:SEARCH_STARTS]
             for name in todo]
    starts = np.concatenate([qs[idx] for idx in picks])
    values = np.concatenate([products[name].per_sample[idx] for name, idx in zip(todo, picks,
                                                                             strict=True)])
    which = np.concatenate([np.full(len(idx), index[name]) for name, idx in zip(todo, picks,
                                                                           strict=True)])
    q, val, batches, capped = _search(engine, starts, values, which, max_iter, budget)
    note = f", {BUDGET_NOTE}" if capped else ""
    seconds = time.perf_counter() - t0
    out = {}
    lo = 0
    for name, idx in zip(todo, picks, strict=True):
        b = products[name]
        i = lo + int(np.argmax(val[lo:lo + len(idx)]))
        lo += len(idx)
        refined = float(val[i])
        refined_at = {"q": {j: float(v) for j, v in zip(names_q, q[i], strict=True)}}
        value, at = ((refined, refined_at) if refined > b.value else (b.value, b.at.to_dict()))
        out[name] = Refinement(name, b.value, refined, value, dict(at["q"]),
                               f"{STATUS}: {batches} batches ({len(todo)} products together){note}",
                               len(idx), seconds, at, None, (), {}, refined_at,
                               f"{REFINED_BY} {BUDGET_BASIS}" if capped else REFINED_BY)
    return out


__all__ = ["BUDGET", "REFINED_BY", "SEARCH_STARTS", "refine_products", "search_groups"]
