"""The certificate entry of each independent check, built from its raw results.

* :func:`corollary2_entry` and :func:`k_sdp_entry`: Corollary 2 by SDP at the worst
  states (per state, batch, the margin at k_v) and the ``k_sdp`` threshold it gives;
* :func:`riccati_frozen_entry`: Lemma 1's Riccati equation frozen in time at those states;
* :func:`simulation_entries`: the closed-loop runs and the Riccati solution along them.

Every entry carries a status (:class:`rctcert.status.CheckStatus`), its margin and its
inputs. A solver or integrator failure, or a solution that does not survive its re-check,
is ``solver-error``; a check that needs a gain when none is given is ``inconclusive``.
Nothing here runs a check: :mod:`rctcert.checks.run` does, and passes the results in.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from rctcert.checks import riccati, sdp
from rctcert.checks.inputs import CheckInputs
from rctcert.checks.scenarios import ScenarioConfig
from rctcert.checks.state_model import States
from rctcert.checks.trace import Trace
from rctcert.status import CheckStatus
from rctcert.theorems import Robustness
from rctcert.ties import worst_index

THEOREMS = ("k_life", "k_relax", "k_original")
"""The closed-form theorem thresholds the checks compare against (1/s)."""


# -- Corollary 2 by SDP -----------------------------------------------------------------

def corollary2_entry(st: States, mu: float, kv: float | None, names: tuple[str, ...],
                     selection: dict[str, Any], workers: int | None = None
                     ) -> tuple[dict[str, Any], float | None]:
    """Corollary 2 by SDP at the worst states: the ``corollary2_sdp`` entry and k_sdp.

    Args:
        st: The worst states.
        mu: μ (1/s).
        kv: The gain checked (1/s); None computes k_min only.
        names: Joint names (for the worst state's entry).
        selection: How the states were chosen (:func:`rctcert.checks.worst_states.select_states`).
        workers: Processes for the per-state SDPs (:func:`rctcert.checks.sdp.gain_per_state`;
            the result does not depend on it).

    Returns:
        The entry, and k_sdp: the smallest gain that holds at every state (1/s; None when
        it failed).

    """
    c = st.cor2(mu)
    golden = c.gain()
    each = sdp.gain_per_state(c, golden.upper, workers)
    batch = sdp.gain_common(c, each, float(golden.upper.max()))
    k_batch = float(batch.certified[0]) if batch.all_ok else None
    problems: list[str] = []
    if not each.all_ok:
        problems.append(f"per-state SDP: {int((~each.ok).sum())} of {len(st)} solutions "
                        "failed the solver or the re-check")
    elif not batch.all_ok:
        problems.append("common gain: the largest per-state gain failed the re-check at "
                        "some state")
    agree_each = sdp.agreement(each, golden)
    if each.all_ok and np.max(agree_each) > sdp.AGREE_RTOL:
        problems.append(f"per-state SDP gains differ from the solver-free bracket by up to "
                        f"{np.max(agree_each):.2g} (relative)")
    worst = int(worst_index(np.where(np.isfinite(each.value), each.value, golden.upper)))
    entry: dict[str, Any] = {
        "status": CheckStatus.INCONCLUSIVE,
        "k_min": k_batch,
        "margin": None,
        "margin_unit": "kg·m²/s",
        "kv": kv,
        "kv_over_k_min": None,
        "samples": len(st),
        "definition": ("Corollary 2 at a state: sym(M L − k_v M_c + C_c) ≺ 0 for every L with "
                       "‖L − μI‖ ≤ μ; by Petersen's lemma iff [[A + (ε/4)M², μI], [μI, −εI]] ≺ 0 "
                       "for some ε > 0, A = sym(C_c) + μM − k_v M_c (theory.md). k_min: the "
                       "smallest k_v that holds at every state, one ε per state (the largest "
                       "per-state SDP gain: that problem decouples), re-checked at every "
                       "state; margin: the largest, over the states and over L, of "
                       "λmax(sym(M L − k_v M_c + C_c)) (negative: holds)."),
        "selection": selection,
        "per_state": {
            "k_min_max": _num(each.certified.max()) if each.all_ok else None,
            "k_min_min": _num(each.certified.min()) if each.all_ok else None,
            "solver": each.summary(),
            "golden_section_max": float(golden.upper.max()),
            "witness_lower_max": float(golden.lower.max()),
            "agreement_max": _num(np.max(agree_each)),
        },
        "solver": batch.summary(),
        "worst": {**st.entry(worst, names), "k_min": _num(each.value[worst]),
                  "k_min_golden": float(golden.upper[worst])},
    }
    if problems:
        entry["status"] = CheckStatus.SOLVER_ERROR
        entry["problems"] = problems
        return entry, None
    if kv is None:
        entry["reason"] = "no gain given: k_min computed, margin needs k_v"
        return entry, k_batch
    marg = sdp.margin_per_state(c, kv, workers)
    gm = c.margin(kv)
    scale = np.abs(np.linalg.eigvalsh(c.A(kv))).max(axis=-1)  # the margin's natural size
    entry["margin_per_state"] = {"solver": marg.summary(),
                                 "golden_section_max": float(gm.upper.max()),
                                 "witness_lower_max": float(gm.lower.max())}
    if not marg.all_ok or np.max(sdp.agreement(marg, gm, scale)) > sdp.AGREE_RTOL:
        entry["status"] = CheckStatus.SOLVER_ERROR
        entry["problems"] = ["margin SDP failed the solver, the re-check or the agreement "
                             "with the solver-free bracket"]
        return entry, k_batch
    margin = float(marg.certified.max())
    assert k_batch is not None
    entry["margin"] = margin
    entry["kv_over_k_min"] = kv / k_batch
    entry["worst"]["margin"] = float(marg.certified[worst])
    if margin < 0:
        entry["status"] = CheckStatus.PASS
    elif float(marg.lower.max()) > 0:
        entry["status"] = CheckStatus.FAIL
    else:
        entry["reason"] = "the margin is zero within the re-check's tolerance"
    return entry, k_batch


def k_sdp_entry(k_sdp: float | None, entry: dict[str, Any], result: CheckInputs
                ) -> dict[str, Any]:
    """``thresholds.k_sdp``: the smallest gain that holds at every worst state (1/s).

    Shown beside the closed-form thresholds.
    """
    closed = result.thresholds["k_cor2"].value
    return {
        "value": k_sdp,
        "title": "Corollary 2 by SDP over the worst sampled states",
        "formula": ("min k_v s.t. ∃ ε_i > 0: [[sym(C_c) + μM − k_v M_c + (ε_i/4)M², μI], "
                    "[μI, −ε_i I]] ≼ 0 at every state i"),
        "unit": "1/s",
        "printed": False,
        "outcome": "verified" if k_sdp is not None else "solver-error",
        "terms": {f"SDP over {entry['samples']} states": k_sdp} if k_sdp is not None else {},
        "dominant": f"SDP over {entry['samples']} states",
        "scope": ("exact (necessary and sufficient) for Corollary 2 at the sampled states; it "
                  "is one step of the living-choice proof, not a threshold of the theorem"),
        "ratio": ({"k_cor2": closed / k_sdp,
                   **{k: result.thresholds[k].value / k_sdp for k in THEOREMS}}
                  if k_sdp else None),
    }


# -- Riccati, frozen in time ----------------------------------------------------------------

def riccati_frozen_entry(st: States, mu: float, kv: float | None, names: tuple[str, ...],
                         result: CheckInputs) -> dict[str, Any]:
    """The frozen-time Riccati solve at the worst states: evidence, not a test of Lemma 1.

    Lemma 1's k_1 rests on passivity along the motion; with frozen coefficients Ṁ = 0 and
    k_v > k_1 predicts nothing (theory.md's counterexample). What the frozen flow does
    admit is ``k_1_frozen`` (:mod:`rctcert.theorems`): above it a ratio ≥ 1 contradicts
    the derivation (``fail``); below it a ratio ≥ 1 is ``inconclusive``.
    """
    data = riccati.FrozenData.from_matrices(st.M, st.Mc, st.C, st.Cc, mu)
    k1 = float(result.thresholds["k_1"].value)
    k_frozen = float(result.thresholds["k_1_frozen"].value)
    if np.isfinite(k1):
        at_k1 = riccati.solve_frozen(data, k1)
        at_k_1: dict[str, Any] = {"max_ratio": _num(at_k1.ratio.max()),
                                  "without_solution": int((~at_k1.exists).sum()),
                                  "below_one": bool(np.all(at_k1.ratio < 1))}
    else:  # no finite k_1 (σ or σ_c has no positive bound): no gain to solve at
        at_k_1 = {"max_ratio": None, "without_solution": None, "below_one": None,
                  "reason": "k_1 is not finite: there is no gain to solve at"}
    entry: dict[str, Any] = {
        "status": CheckStatus.INCONCLUSIVE,
        "role": ("evidence: with frozen coefficients Ṁ = 0, so Lemma 1's passivity step does "
                 "not apply and k_v > k_1 does not imply a ratio below 1; the frozen flow "
                 "admits k_1_frozen (k_1 with ‖C_c‖ replaced by ‖ΔC‖) instead"),
        "max_ratio": None,
        "kv": kv,
        "samples": len(st),
        "definition": ("at each state, the solution of 0 = F + (L − D)L on the branch that "
                       "starts at μI as k_v → ∞ (Newton continuation in k_v); the ratio "
                       "is ‖L − μI‖/μ (Lemma 1 asks < 1)"),
        "method": "continuation in k_v with Newton steps (Sylvester equations)",
        "residual_tol": riccati.RESIDUAL_TOL,
        "k_1": k1,
        "k_1_frozen": k_frozen,
        "at_k_1": at_k_1,
    }
    if kv is None:
        entry["reason"] = "no gain given (the ratio at k_1 is reported under at_k_1)"
        return entry
    sol = riccati.solve_frozen(data, kv)
    worst = int(worst_index(sol.ratio))
    predicted = kv > k_frozen
    entry.update({
        "max_ratio": _num(sol.ratio.max()),
        "without_solution": int((~sol.exists).sum()),
        "max_residual": _num(sol.residual[sol.exists].max()) if sol.exists.any() else None,
        "predicts": ("ratio < 1 (k_v > k_1_frozen)" if predicted
                     else "nothing (k_v ≤ k_1_frozen)"),
        "worst": {**st.entry(worst, names), "ratio": _num(sol.ratio[worst])},
    })
    held = bool(np.all(sol.exists) and np.all(sol.ratio < 1))
    entry["status"] = (CheckStatus.PASS if held else CheckStatus.FAIL if predicted
                       else CheckStatus.INCONCLUSIVE)
    if not np.all(sol.exists):
        entry["reason"] = (f"at {int((~sol.exists).sum())} states the μI branch has no real "
                           "solution at this gain (it folds above k_v)")
    elif not held and not predicted:
        entry["reason"] = ("the frozen ratio reaches 1 below k_1_frozen, where nothing "
                           "predicts it stays below")
    return entry


# -- closed-loop runs ---------------------------------------------------------------------------

def _badness(trace: Trace) -> float:
    c = trace.checks
    vals = [c["riccati_max_ratio"], c["s_ratio"]]
    if not c["cor2_ok"]:
        vals.append(1.5)
    if not c["in_region"]:
        vals.append(2.0)
    vals = [float("inf") if v is None or not np.isfinite(v) else float(v) for v in vals]
    return max(vals)


def simulation_entries(traces: list[Trace], seeds: list[int], kv: float | None,
                       config: ScenarioConfig, gr: Robustness, *, reason: str | None = None
                       ) -> tuple[dict[str, Any], dict[str, Any]]:
    """The ``simulation`` and ``riccati_trajectories`` entries of the closed-loop runs.

    Args:
        traces: The runs, in the order of ``seeds`` (empty without a gain).
        seeds: The scenario seeds (the adversarial scenarios' ids are negative).
        kv: The gain the runs used (1/s), or None.
        config: The scenario settings.
        gr: The gating theorem's α and ultimate bound (what each run checks).
        reason: Why the runs were not made though a gain was given, if they were not.

    """
    base: dict[str, Any] = {"kv": kv, "scenarios": len(seeds), "seeds": seeds,
                            "adversarial": [s for s in seeds if s < 0]}
    sim: dict[str, Any] = {"status": CheckStatus.INCONCLUSIVE, **base, "worst_seed": None,
                           "config": config.to_dict(),
                           "theorem": gr.theorem, "alpha": gr.alpha,
                           "ultimate_bound": gr.ultimate_bound,
                           "checks": ["Lemma 1: ‖L(t) − μI‖ < μ", "Corollary 2 along the run",
                                      f"{gr.theorem}'s conclusion: {gr.conclusion}",
                                      "q, q̇ in the region"]}
    traj: dict[str, Any] = {"status": CheckStatus.INCONCLUSIVE, **base, "max_ratio": None,
                            "worst_seed": None, "method": "SciPy BDF, analytic Jacobian, "
                            "along each run, L(0) = μI"}
    if not traces:
        sim["reason"] = traj["reason"] = reason or "no gain given: the runs need k_v"
        return sim, traj
    worst = max(traces, key=_badness)
    sim["worst_seed"] = worst.scenario["seed"]
    sim["worst"] = {**worst.checks, "scenario": worst.scenario}
    sim["runs"] = [{"seed": tr.scenario["seed"], "kind": tr.scenario["real_robot"]["kind"],
                    "passed": tr.passed,
                    **{k: tr.checks[k] for k in ("riccati_max_ratio", "cor2_max_eig",
                                                 "s_ratio", "T_b", "in_region")}}
                   for tr in traces]
    sim["passed"] = sum(tr.passed for tr in traces)
    failed_int = [tr for tr in traces if tr.checks["integrator"] != "ok"]
    if failed_int:
        sim["status"] = CheckStatus.SOLVER_ERROR
        sim["problems"] = [f"seed {tr.scenario['seed']}: {tr.checks['integrator']}"
                           for tr in failed_int]
    else:
        sim["status"] = (CheckStatus.PASS if all(tr.passed for tr in traces)
                         else CheckStatus.FAIL)
    ric = max(traces, key=lambda tr: tr.checks["riccati_max_ratio"])
    bad_ric = [tr for tr in traces if tr.checks["riccati_status"].startswith("integrator")]
    traj["max_ratio"] = ric.checks["riccati_max_ratio"]
    traj["worst_seed"] = ric.scenario["seed"]
    if failed_int or bad_ric:
        traj["status"] = CheckStatus.SOLVER_ERROR
    else:
        traj["status"] = (CheckStatus.PASS if all(tr.checks["riccati_ok"] for tr in traces)
                          else CheckStatus.FAIL)
    return sim, traj


def _num(v: Any) -> float | None:
    v = float(v)
    return v if np.isfinite(v) else (None if np.isnan(v) else v)


__all__ = ["THEOREMS", "corollary2_entry", "k_sdp_entry", "riccati_frozen_entry",
           "simulation_entries"]
