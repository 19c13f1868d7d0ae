"""Pointwise products: one per-configuration quantity in place of a product of sups.

Where a proof applies an inequality at one instant, the factors of a threshold's term are
evaluated at the same state, so the term needs ``sup_q Π f_i(q)`` rather than
``Π sup_q f_i`` (docs/pointwise-products.md, which says term by term where that holds).
The engine's per-sample value of each constant is a sound worst case over every set but q
at that q, and all are non-negative, so ``Π per_sample[f_i]`` bounds the product at that q
(a product of sups over θ, q̇, ... bounds the sup of the product). The constant is its max
over the samples (sampled over q like every constant), searched further over q by the
compass search of :mod:`rctcert.refine.direct` on the engine's own product (all products
in the same batches of the engine), and never
above the product of the factors' sampled sups, which is kept beside it.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from typing import Any

import numpy as np

from rctcert.bounds.constants import PRODUCTS, Bound, ProductDef, Witness
from rctcert.refine.direct import (
    BUDGET_BASIS,
    BUDGET_NOTE,
    STATUS,
    evaluate_unique,
    pattern_search,
)
from rctcert.refine.result import Refinement
from rctcert.status import Method
from rctcert.ties import worst_index

BASIS = ("per configuration, the product of the factors' per-configuration worst cases "
         "(each over every set but q; the product of non-negative sups bounds the sup of "
         "the product), maximised over the samples of q; valid because the proof takes "
         "all factors at one instant (docs/pointwise-products.md)")

REFINED_BY = ("Compass search over q on the engine's per-configuration product of the "
              "factors (rctcert.refine.direct), every point re-evaluated by the engine.")

SEARCH_STARTS = 4
"""Starts of the compass search per product: the best samples."""

BUDGET = 16_000_000
"""Eigenproblems the products' search may cost (as :data:`rctcert.refine.direct.BUDGET`).
It never binds at the default 50 batches on the shipped robots (panda: 8 products × 4
starts × 14 candidates × 50 batches × 710 eigenproblems = 1.59·10⁷) and caps long chains
(12 joints: 2066 configurations, two batches of 768)."""


def product_values(values: Mapping[str, np.ndarray], d: ProductDef) -> np.ndarray:
    """``Π values[f] ** power`` over the factors of ``d``, per configuration."""
    out = np.ones_like(np.asarray(values[d.factors[0][0]], dtype=float))
    for name, power in d.factors:
        out = out * np.asarray(values[name], dtype=float) ** power
    return out


def product_of_sups(sups: Mapping[str, float], d: ProductDef) -> float:
    """``Π sups[f] ** power``: the product of the factors' sups (what the threshold used)."""
    return float(np.prod([float(sups[name]) ** power for name, power in d.factors]))


def _method(bounds: Mapping[str, Bound], d: ProductDef) -> Method:
    """Sampled when a factor is only sampled over some set, else sound (not attained)."""
    methods = {bounds[name].method for name, _ in d.factors}
    return Method.SAMPLED if Method.SAMPLED in methods else Method.SOUND


def product_bounds(bounds: Mapping[str, Bound], qs: np.ndarray, joint_names: tuple[str, ...]
                   ) -> dict[str, Bound]:
    """Every pointwise product of :data:`PRODUCTS` from the engine's per-sample values."""
    out = {}
    for d in PRODUCTS:
        per = product_values({n: bounds[n].per_sample for n, _ in d.factors}, d)
        idx = int(worst_index(per, largest=True))
        at = Witness(idx, {j: float(v) for j, v in zip(joint_names, qs[idx], strict=True)})
        out[d.name] = Bound(d.name, float(per.max()), _method(bounds, d), BASIS, at, per,
                            product_of_sups=product_of_sups(
                                {n: bounds[n].value for n, _ in d.factors}, d))
    return out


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


def refine_products(engine: Any, products: Mapping[str, Bound], qs: np.ndarray, *,
                    max_iter: int = 50, budget: float = BUDGET) -> dict[str, Refinement]:
    """Each product pushed further over q by a compass search on the engine's own product.

    ``engine`` is a :class:`~rctcert.bounds.engine.BoundEngine` (its ``evaluate`` gives
    every factor per configuration). Every value is the engine's at an actual
    configuration, so ``value`` is a valid worst-case estimate, never below the sampled one.
    The searches of all products share the engine's batches (:func:`_search`); past
    ``budget`` eigenproblems the search stops and the status says so (its values are
    still the engine's at the configurations tried).
    """
    t0 = time.perf_counter()
    names = engine.p.joint_names
    index = {d.name: k for k, d in enumerate(PRODUCTS)}
    todo = [name for name in products if name in index]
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
        refined_at = {"q": {j: float(v) for j, v in zip(names, q[i], strict=True)}}
        value, at = ((refined, refined_at) if refined > b.value else (b.value, b.at.to_dict()))
        out[name] = Refinement(name, b.value, refined, value, dict(at["q"]),
                               f"{STATUS}: {batches} batches (all products together){note}",
                               len(idx), seconds, at, None, (), {}, refined_at,
                               f"{REFINED_BY} {BUDGET_BASIS}" if capped else REFINED_BY)
    return out


__all__ = ["BASIS", "product_bounds", "product_of_sups", "product_values", "refine_products"]
