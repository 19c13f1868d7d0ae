"""Pointwise products: one per-configuration quantity in place of a product of sups.

Where a proof applies an inequality at one instant, the factors of a threshold's term are
evaluated at the same state, so the term needs ``sup_q Π f_i(q)`` rather than
``Π sup_q f_i`` (docs/pointwise-products.md, which says term by term where that holds).
The engine's per-sample value of each constant is a sound worst case over every set but q
at that q, and all are non-negative, so ``Π per_sample[f_i]`` bounds the product at that q
(a product of sups over θ, q̇, ... bounds the sup of the product). The constant is its max
over the samples (sampled over q like every constant), searched further over q by
:mod:`rctcert.refine.products`, and never above the product of the factors' sampled sups,
which is kept beside it.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from rctcert.bounds.constants import PRODUCTS, Bound, ProductDef, Witness
from rctcert.status import Method
from rctcert.ties import worst_index

BASIS = ("per configuration, the product of the factors' per-configuration worst cases "
         "(each over every set but q; the product of non-negative sups bounds the sup of "
         "the product), maximised over the samples of q; valid because the proof takes "
         "all factors at one instant (docs/pointwise-products.md)")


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


__all__ = ["BASIS", "product_bounds", "product_of_sups", "product_values"]
