"""Every number of a certificate that follows from its stored bounds, re-derived.

:func:`check_numbers` checks each bound against its own sampled, refined, proven and iid
values; α per theorem, every threshold and its terms, the gating theorem, the verdict and
the margin (from the bounds, μ, α and n: :mod:`rctcert.certificate.recompute`); the
comparison, the derivation audit and the reaching-time table.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from rctcert.certificate.findings import Mismatch, VerifyReport, show
from rctcert.certificate.recompute import (
    as_float,
    floats,
    recompute_robustness,
    recompute_thresholds,
)
from rctcert.rounding import exceeds, refuted
from rctcert.status import Verdict
from rctcert.theorems import THEOREM_KEYS, gating, reaching_time_printed


def check_numbers(cert: Mapping[str, Any], rep: VerifyReport) -> None:
    """Re-derive the certificate's numbers from its bounds and record each in ``rep``.

    Raises:
        KeyError, TypeError, ValueError: A field the recomputation needs is absent or not
            a number (:func:`rctcert.certificate.verify.verify_data` records it).

    """
    for name, b in cert["bounds"].items():
        hist = b.get("history")
        if "sampled" not in b:
            if hist:
                rep._expect(f"bounds.{name}.value", as_float(b["value"]),
                            as_float(hist[-1][1]), "the last entry of its running worst case")
            continue
        _check_sampled(name, b, rep)
    _check_products(cert["bounds"], rep)

    g = cert["gains"]
    mu, kv = as_float(g["mu"]), g.get("kv")
    resolved = cert.get("spec", {}).get("resolved", {})

    def setting(key: str) -> Any:
        return resolved.get(key, {}).get("value")

    rep._expect("gains.mu", mu, setting("controller.mu"), "spec.resolved controller.mu")
    rep._expect("gains.kv", kv, setting("controller.kv"), "spec.resolved controller.kv")
    rep._expect("gains.kp", g.get("kp"), None if kv is None else mu * kv, "K_p = μ k_v")
    rob = recompute_robustness(cert)
    for key, r in rob.items():
        stored_r = (g.get("by_theorem") or {}).get(key)
        if stored_r is None:
            rep.mismatches.append(Mismatch(f"gains.by_theorem.{key}", None, r.alpha,
                                           "α of this theorem", kind="missing"))
            continue
        note = (f"{r.rule} with the stored {r.lyapunov.sigma} ({r.lyapunov.function}, "
                "theory.md)")
        rep._expect(f"gains.by_theorem.{key}.alpha", stored_r.get("alpha"), r.alpha, note)
        rep._expect(f"gains.by_theorem.{key}.ultimate_bound", stored_r.get("ultimate_bound"),
                    r.ultimate_bound, note)

    ths = recompute_thresholds(cert)
    for key in THEOREM_KEYS.values():
        if key in cert["thresholds"]:
            rep._expect(f"thresholds.{key}.alpha", cert["thresholds"][key].get("alpha"),
                        rob[key].alpha, "the α of the theorem's own Lyapunov function")
    stored = cert["thresholds"]
    for name, t in ths.items():
        if name not in stored:
            rep.mismatches.append(Mismatch(f"thresholds.{name}", None, t.value,
                                           "recomputed but absent", kind="missing"))
            continue
        rep._expect(f"thresholds.{name}.value", as_float(stored[name]["value"]), t.value,
                    "recomputed from the stored bounds, μ, α and n")
        rep._expect(f"thresholds.{name}.terms", floats(stored[name].get("terms", {})),
                    dict(t.terms), "term by term")
    extra = sorted(set(stored) - set(ths))
    if extra:
        rep.notes.append(f"thresholds {', '.join(extra)} do not follow from the bounds alone "
                         "(they come from checks) and are not recomputed")

    theorem = setting("controller.theorem") or "best"
    gate = gating(theorem, ths)
    rep._expect("gating_theorem", cert.get("gating_theorem"), gate,
                f"theorem = {theorem!r} over the recomputed thresholds")
    gr = rob[gate]
    rep._expect("gains.alpha", as_float(g["alpha"]), gr.alpha, f"the gating {gate}'s α")
    rep._expect("gains.ultimate_bound", as_float(g["ultimate_bound"]), gr.ultimate_bound,
                f"the gating {gate}'s ultimate bound, {gr.conclusion}")
    if kv is None:
        verdict, margin = Verdict.NO_GAINS, None
    else:
        margin = kv / ths[gate].value
        verdict = Verdict.PASS if exceeds(kv, ths[gate].value) else Verdict.FAIL
    rep._expect("verdict", cert.get("verdict"), verdict,
                f"k_v = {show(kv)} against {gate} = {show(ths[gate].value)}")
    rep._expect("margin", cert.get("margin"), margin, "k_v / gating threshold")

    comp = cert.get("comparison")
    if comp is not None:
        vals = {k: ths[k].value for k in THEOREM_KEYS.values()}
        rep._expect("comparison.values", floats(comp.get("values", {})), vals)
        rep._expect("comparison.lowest", comp.get("lowest"), min(vals, key=lambda k: vals[k]))

    life = rob["k_life"]
    for row in cert.get("audit", []):
        q = row.get("quantity", "")
        if q in ("k_life", "k_1"):
            rep._expect(f"audit[{q}].consistent", row.get("consistent"), ths[q].value)
            rep._expect(f"audit[{q}].printed", row.get("printed"), ths[f"{q}_printed"].value)
        elif q.startswith("T_b"):
            s0 = 10.0 * life.ultimate_bound
            rep._expect(f"audit[{q}].consistent", row.get("consistent"),
                        life.reaching_time(mu, s0))
            rep._expect(f"audit[{q}].printed", row.get("printed"),
                        reaching_time_printed(life.alpha, mu, life.norm, s0))
    reaching = cert.get("reaching_time", {})
    rep._expect("reaching_time.theorem", reaching.get("theorem"), gate, "the gating theorem")
    for i, row in enumerate(reaching.get("table", [])):
        rep._expect(f"reaching_time.table[{i}].T_b", row.get("T_b"),
                    gr.reaching_time(mu, as_float(row["s0_norm"])))


def _check_sampled(name: str, b: Mapping[str, Any], rep: VerifyReport) -> None:
    """Check a sampled bound's own consistency.

    Its value is the worse of sampled and refined, and sampled is no better than the Sobol
    running worst case (``history``) or the iid worst case it rests on. A bound proven over
    q (``proof``) has the proven bound as its value, which no value the constant takes at a
    sampled or refined configuration may beat (the artefact behind it is re-checked by
    ``verify --proof``). Where the engine's method is ``sound`` its sampled and refined
    values are upper bounds, not values the constant takes (a proof of a tighter sound form
    may lie below them, as ‖w‖'s per-block proof does on a tree): the value it attains at a
    real vertex (``attained``) is compared instead, or nothing (check.py's ``_attained``).
    """
    sup = b.get("kind", "sup") == "sup"
    sampled = as_float(b["sampled"])
    refined = b.get("refined")
    expected = sampled if refined is None else (
        max(sampled, as_float(refined)) if sup else min(sampled, as_float(refined)))
    proof = b.get("proof")
    if isinstance(proof, Mapping):
        stored_bound = proof.get("bound")  # null: not finite, the side of no information
        bound = (as_float(stored_bound) if stored_bound is not None
                 else math.inf if sup else -math.inf)
        rep._expect(f"bounds.{name}.value", as_float(b["value"]), bound, "the proven bound")
        if b.get("method") == "sound":
            seen = b.get("attained")
            if seen is None:
                return
            expected = as_float(seen)
        if refuted(bound, expected, sup=sup):
            rep.mismatches.append(Mismatch(f"bounds.{name}.proof.bound", bound, expected,
                                           "a proven bound beaten by a value attained at a "
                                           "sampled or refined configuration: refuted"))
        return
    allowance = as_float(b.get("fp_allowance", 0.0))
    if allowance < 0 or (allowance and sup):
        rep.mismatches.append(Mismatch(f"bounds.{name}.fp_allowance", allowance, None,
                                       "a rounding allowance only lowers a lower bound"))
    rep._expect(f"bounds.{name}.value", as_float(b["value"]), expected - allowance,
                "the worse of its sampled and refined values"
                + (", less its rounding allowance" if allowance else ""))
    for label, ref in (("history", (b.get("history") or [[0, None]])[-1][1]),
                       ("iid_worst", b.get("iid_worst"))):
        if ref is None:
            continue
        ok = sampled >= as_float(ref) if sup else sampled <= as_float(ref)
        where = f"bounds.{name}.sampled"
        if ok:
            rep.checked.append(where)
        else:
            rep.mismatches.append(Mismatch(where, sampled, as_float(ref),
                                           f"better than its own {label}, which it is the "
                                           "worst case of"))


def _check_products(bounds: Mapping[str, Any], rep: VerifyReport) -> None:
    """A pointwise product is at most the product of its factors' stored sups.

    (The max over q of a product is at most the product of the maxima; a product above it
    means a factor's sup was beaten, or an edited number.)
    """
    for name, b in bounds.items():
        factors = b.get("factors")
        if not isinstance(factors, Mapping) or any(f not in bounds for f in factors):
            continue
        cap = math.prod(as_float(bounds[f]["value"]) ** as_float(p) for f, p in factors.items())
        where = f"bounds.{name}.value"
        if as_float(b["value"]) <= cap * (1 + 1e-9):
            rep.checked.append(where)
        else:
            rep.mismatches.append(Mismatch(where, as_float(b["value"]), cap,
                                           "a pointwise product above the product of its "
                                           "factors' sups"))


__all__ = ["check_numbers"]
