"""The certificate's per-item sections, each recorded from one typed stage result.

A bound (:func:`bound_entry`: the value used, how it was obtained, what it rests on), the
parts of ‖w‖ (:func:`w_terms_entry`), a threshold (:func:`threshold_entry`), the comparison
of the theorems (:func:`comparison_entry`), the reaching-time table
(:func:`reaching_entry`) and the audit of the paper's printed formulas
(:func:`audit_entry`). :mod:`rctcert.certificate.build` lays them out in the document.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

from rctcert.bounds.assessment import Assessment
from rctcert.bounds.constants import PRODUCT_BY_NAME, Bound, ProductDef
from rctcert.refine import Refinement
from rctcert.theorems import (
    THEOREM_KEYS,
    Robustness,
    Threshold,
    reaching_time_printed,
    why_infinite,
)

if TYPE_CHECKING:  # pragma: no cover
    from rctcert.prove.proofset import ConstantProof


def bound_entry(b: Bound, a: Assessment, r: Refinement | None = None,
                allowance: float = 0.0, proof: ConstantProof | None = None) -> dict[str, Any]:
    """One bound in the certificate: the value used, how it was obtained, what it rests on.

    ``allowance`` is the rounding allowance taken off an eigenvalue lower bound
    (:data:`rctcert.check.LOWER_EIGEN_BOUNDS`); ``value`` is then the worse of sampled and
    refined, less it. With a ``proof`` over q, ``value`` is the proven bound and ``proof``
    says how it stands.
    """
    d = b.definition
    improved = r is not None and r.improved
    entry: dict[str, Any] = {
        "value": (b.value if r is None else r.value) - allowance,
        "symbol": d.symbol,
        "unit": d.unit,
        "kind": d.kind,
        "at": r.at if improved and r is not None else b.at.to_dict(),
        "method": b.method,
        "over_q": ("sampled" if not improved else "sampled, then refined by NLP"
                   if r is None or r.refined_at is not None else
                   "sampled, then refined by NLP per block and bounded above by combining "
                   "separate worst cases (refined_by)"),
        "basis": b.basis,
        "sampled": b.value,
        "refined": None,
    }
    if allowance:
        entry["fp_allowance"] = allowance
    if b.attained is not None:
        entry["attained"] = b.attained
    if isinstance(d, ProductDef):
        entry["factors"] = {name: power for name, power in d.factors}
        entry["product_of_sups"] = b.product_of_sups
        entry["used_in"] = list(d.used_in)
        entry["used"] = True
    if b.split is not None:
        split = r.details.get("w_split") if r is not None and r.improved else None
        entry["split"] = dict(split if isinstance(split, dict) else b.split)
    if r is not None:
        entry.update(r.entry())  # sampled, refined, refined_at, refined_by, status, details
    entry.update(a.entry())
    if proof is not None:
        entry["value"] = proof.bound
        entry["over_q"] = (f"proven over the whole region by branch and bound over q-cells "
                           f"(status {proof.status}: "
                           + ("gap target reached" if proof.status == "proven" else
                              "budget spent first; the looser bound is still proven") + ")")
        entry["proof"] = proof.entry()
    return entry


def pointwise_note(bounds: Mapping[str, Bound], *, proven: bool) -> dict[str, Any]:
    """``pointwise``: which threshold terms multiply norms per state, and whether they did."""
    names = [n for n in bounds if n in PRODUCT_BY_NAME]
    statement = (
        "Where the proof takes every factor of a term at one instant (Lemma 1 at t_c, Lemma "
        "2 at each t, and the relaxed theorem's analogues; not Samson's original theorem, "
        "whose proof is not reproduced), k_1, k_life and k_relax use the sup over the "
        "samples of the per-configuration product of the factors (bounds." + ", bounds.".join(
            names) + ") instead of the product of their sups (bounds.<name>.product_of_sups); "
        "derivation in docs/pointwise-products.md.")
    if proven:
        statement = ("No pointwise product is proven over q, so with the proof every "
                     "threshold uses the product of the proven (or sampled) sups; the sampled "
                     "products are reported for comparison only (bounds.<name>.used false).")
    return {"statement": statement, "used": not proven, "constants": names}


def threshold_entry(t: Threshold) -> dict[str, Any]:
    """One threshold in the certificate: its value (1/s), formula, terms and α."""
    entry = {
        "value": t.value,
        "title": t.title,
        "formula": t.formula,
        "terms": dict(t.terms),
        "dominant": t.dominant,
        "printed": t.printed,
        "unit": "1/s",
    }
    if t.alpha is not None:
        entry["alpha"] = t.alpha
        entry["lyapunov"] = t.lyapunov
    return entry


def w_terms_entry(w: Bound, r: Refinement | None) -> dict[str, float]:
    """The four parts of the ‖w‖ bound at its worst configuration, before ‖M⁻¹‖ (N·m)."""
    parts = r.details.get("w_terms") if r is not None and r.improved else None
    chosen = parts if isinstance(parts, dict) else w.terms
    assert chosen is not None, "the w_max bound carries its terms"
    return {k: float(v) for k, v in chosen.items()}


def comparison_entry(ths: Mapping[str, Threshold]) -> dict[str, Any]:
    """The three theorems' thresholds side by side, each over the lowest."""
    vals = {k: ths[k].value for k in THEOREM_KEYS.values()}
    lowest = min(vals, key=lambda k: vals[k])
    if not math.isfinite(vals[lowest]):
        return {"lowest": lowest, "values": vals, "ratio_to_lowest": dict.fromkeys(vals),
                "note": "No theorem gives a finite threshold: "
                        + "; ".join(f"{k}: {why_infinite(ths[k])}" for k in vals)
                        + " (bounds.<name>.proof, basis.proof)."}
    return {
        "lowest": lowest,
        "values": vals,
        "ratio_to_lowest": {k: v / vals[lowest] for k, v in vals.items()},
        "note": (f"{lowest} gives the lowest threshold for this robot; "
                 + ", ".join(f"{k} is {v / vals[lowest]:.3g}x" for k, v in vals.items()
                             if k != lowest) + "."),
    }


def reaching_entry(g: Robustness, mu: float) -> dict[str, Any]:
    """The gating theorem's reaching time T_b (s) at ‖s(0)‖ = 2, 10 and 100 s̄ (rad/s)."""
    ubar = g.ultimate_bound
    rows = [{"s0_norm": k * ubar, "T_b": g.reaching_time(mu, k * ubar)}
            for k in (2.0, 10.0, 100.0)]
    p = g.lyapunov.metric
    return {
        "theorem": g.theorem,
        "formula": (f"T_b = max(0, ln(α√‖{p}‖ ‖s(0)‖)/μ)  (s, theory.md; ‖s(0)‖ in rad/s; "
                    f"{g.lyapunov.function}, the gating theorem's)"),
        "table": rows,
    }


def audit_entry(ths: Mapping[str, Threshold], life: Robustness, mu: float
                ) -> list[dict[str, Any]]:
    """The paper's printed formulas (eqs. 24, 31, 70) beside their consistent forms."""
    s0 = 10.0 * life.ultimate_bound
    return [
        {
            "quantity": "k_life",
            "consistent": ths["k_life"].value,
            "printed": ths["k_life_printed"].value,
            "note": "eq. (24) adds ‖ΔC‖ (kg·m²/s) to terms in 1/s; the consistent term is "
                    "‖ΔC‖‖M^-½‖/√σ (theory.md, Lemma 1).",
        },
        {
            "quantity": "k_1",
            "consistent": ths["k_1"].value,
            "printed": ths["k_1_printed"].value,
            "note": "eq. (31), same term as eq. (24).",
        },
        {
            "quantity": f"T_b at ‖s(0)‖ = {s0:.3g} rad/s",
            "consistent": life.reaching_time(mu, s0),
            "printed": reaching_time_printed(life.alpha, mu, life.norm, s0),
            "note": "eq. (70) ‖M^½s(0)‖/(μα²) is not a time; the consistent form follows from "
                    "V̇ ≤ −2μV outside the ball (theory.md, Lemma 2; living choice, "
                    "V = ½ sᵀ M s, its α and s̄).",
        },
    ]


__all__ = ["audit_entry", "bound_entry", "comparison_entry", "reaching_entry",
           "threshold_entry", "w_terms_entry"]
