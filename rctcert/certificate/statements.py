"""The certificate's sentences: what a verdict rests on, said in words a reader can check.

The summary line, ``basis`` (how each bound was obtained over q and over the other sets, the
scenario statements, the vertex budget), ``basis.assumptions`` (everything the thresholds
and checks assume, H4 first) and ``basis.floating_point`` (the rounding allowances). Each
is built from the typed stage results; :mod:`rctcert.certificate.build` puts them in the
document.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from rctcert.bounds.constants import PRODUCT_BY_NAME, Bound
from rctcert.bounds.scenario_bound import (
    DEFAULT_CONFIDENCE,
    joint_scenario_epsilon,
    scenario_epsilon,
)
from rctcert.dynamics.symbolic import armature_term
from rctcert.problem import Problem
from rctcert.status import Verdict
from rctcert.theorems import Threshold, why_infinite


def summary(verdict: Verdict, gate: str, ths: Mapping[str, Threshold], kv: float | None,
            margin: float | None, basis: Mapping[str, Any]) -> str:
    """The certificate's one-line summary: the verdict, the gate, and what it rests on."""
    th = ths[gate].value
    joint = basis["scenario"]
    proven = basis.get("proof", {}).get("proven", [])
    rest = "the other bounds" if proven else "bounds"
    h4 = ("assumes the closed loop stays in the region (H4; basis.assumptions lists every "
          "assumption).")
    if proven and not basis["proof"].get("sampled"):
        caveat = (f" It rests on {len(proven)} bounds proven over q (basis.proof), none "
                  f"sampled, and {h4}")
    else:
        caveat = ((f" It rests on {len(proven)} bounds proven over q (basis.proof) and on "
                   if proven else " It rests on ")
                  + f"{rest} sampled over q (all together, with confidence "
                  f"{joint['confidence']:.0%}, they hold on all but "
                  f"{joint['joint_epsilon']:.3g} of the region by volume) and {h4}")
    if not math.isfinite(th):
        lead = ("No gain given" if verdict == Verdict.NO_GAINS else
                f"k_v = {kv:.4g} 1/s is not proven sufficient")
        return (f"{lead}: no finite k_v is proven sufficient: {gate} is infinite, since "
                f"{why_infinite(ths[gate])}.{caveat}")
    if verdict == Verdict.NO_GAINS:
        return f"No gain given: the lowest sufficient k_v is {th:.4g} 1/s ({gate}).{caveat}"
    word = "exceeds" if verdict == Verdict.PASS else "does not exceed"
    return (f"k_v = {kv:.4g} 1/s {word} {gate} = {th:.4g} 1/s "
            f"(margin k_v/threshold = {margin:.3g}).{caveat}")


def basis(bounds: Mapping[str, Bound], samples: int, n_iid: int, method: str,
          exact_limit: int, looks: int = 1, proven: Sequence[str] = ()) -> dict[str, Any]:
    """``basis``: over q (sampled or proven, the scenario statements) and per configuration.

    ``proven`` names the constants proven over q (``--prove``); the scenario statements
    then cover the others only.
    """
    groups: dict[str, list[str]] = {}
    for name, b in bounds.items():
        groups.setdefault(b.method, []).append(name)
    eps = scenario_epsilon(n_iid, looks=looks)
    # With a proof the thresholds use no pointwise product (docs/pointwise-products.md).
    sampled = [name for name in bounds if name not in proven
               and not (proven and name in PRODUCT_BY_NAME)]
    d = max(1, len(sampled))
    joint = joint_scenario_epsilon(n_iid, d, looks=looks)
    drawn = (f"{samples} scrambled Sobol and {n_iid} independent uniform configurations"
             if method == "sobol" else f"{n_iid} independent uniform configurations")
    looked = ("" if looks == 1 else
              f" The sample count was chosen by looking at these same points (doubling until "
              f"converged, {looks} possible stops), so ε spends the miss probability over the "
              "looks (union bound).")
    joint_statement = (
        f"With confidence {DEFAULT_CONFIDENCE:.0%}, the configurations at which any of the "
        f"{d} constants is worse than its certified value fill less than {joint:.3g} of the "
        f"region (by volume): the scenario bound for the {d} worst cases as one scenario "
        f"program with {d} decision variables (Campi & Garatti 2008: ε solves "
        f"Σ_(i<{d}) C(N,i) ε^i (1−ε)^(N−i) = {1 - DEFAULT_CONFIDENCE:.2g}/{looks} with "
        f"N = {n_iid}), tighter than the union bound over the constants "
        f"({d * scenario_epsilon(n_iid, 1 - (1 - DEFAULT_CONFIDENCE) / d, looks=looks):.3g})."
        + looked)
    over_q = (f"Every bound is the worst case over {drawn}: a sampled estimate of the sup "
              "over the region, not a proof over q." if not proven else
              f"{len(proven)} bounds ({', '.join(proven)}) are proven over the whole region "
              "(basis.proof)." + (
                  f" The other {len(sampled)} ({', '.join(sampled)}) are each the worst case "
                  f"over {drawn}: a sampled estimate of the sup over the region, not a proof "
                  "over q." if sampled else " No bound constant is sampled over q; the "
                  "scenario statements below are then about the samples only."))
    out = {
        "statement": (
            over_q + " By the scenario bound over the independent "
            f"points, with confidence {DEFAULT_CONFIDENCE:.0%} the configurations at which a "
            f"constant is worse than its certified value fill less than {eps:.3g} of the "
            f"region (each bound states it), and those at which any constant is fill less "
            f"than {joint:.3g} (basis.scenario.joint_statement). At each configuration the "
            "velocity, trajectory, parameter and disturbance sets are handled exactly (vertex "
            "enumeration, or nothing uncertain), by a sound bound, or by sampling, as listed. "
            + ("σ and σ_c are lowered by their floating-point allowance (basis.floating_point)."
               if not proven else
               "Sampled eigenvalue lower bounds are lowered by their floating-point allowance "
               "(basis.floating_point); proven ones are outward-rounded already.")
            + looked),
        "methods": groups,
        "vertex_budget": exact_limit,
        "scenario": {"n_iid": n_iid, "epsilon": eps, "confidence": DEFAULT_CONFIDENCE,
                     "looks": looks, "constants": d, "joint_epsilon": joint,
                     "joint_statement": joint_statement},
    }
    if proven:
        out["proof"] = proof(proven, sampled)
    return out


def proof(proven: Sequence[str], sampled: Sequence[str]) -> dict[str, Any]:
    """``basis.proof``: which constants are proven over q, by what, and what is not."""
    return {
        "proven": list(proven),
        "sampled": list(sampled),
        "statement": (
            f"Proven over the whole q-box of the region: {', '.join(proven)}, by best-first "
            "branch and bound over q-cells (rctcert.prove; bounds.<k>.proof gives each "
            "status, gap, cells and time). Each cell's bound is evaluated in interval "
            "arithmetic with every operation rounded outward (sin and cos included) on a "
            "body-frame CRBA of M whose constants are the pinocchio model's, rounded once "
            "when the graph is built; the parameter set enters through its Loewner-extreme "
            "vertices. The velocity constants (Cc_max, Mcdot_max, dC_max, where proven) are "
            "bounded per cell at every vertex of the velocity box (their norms are convex "
            "in q̇) from interval enclosures of ∂M/∂q (mean-value form with an interval "
            "Hessian, intersected with the interval hull), each norm bounded by ‖mid‖ "
            "(certified) + ‖rad‖; dC_max by the triangle inequality over the parameter box. "
            + ("w_max is proven as the smaller of two forms per cell, every factor bounded "
               "on the same cell: the norm inequality (A + D‖q̇_d‖ + B + φ)/σ and the energy "
               "form in the all-lower vertex's energy norm (σ at the all-lower vertex; A, B "
               "the triangle bounds of ‖ΔM q̈_d‖ over the q̈_d box's vertices and of ‖Δg‖ "
               "over the parameter box, from body-frame M and g; D dC_max's function; φ "
               "friction and the disturbance bound); the sampled engine's Neumann split "
               "around a reference inertia is not proven. "
               if "w_max" in proven else "")
            + "A proof whose status is budget proves its looser bound. Not proven: "
            + (f"{', '.join(sampled)} (sampled over q, as basis.scenario states), and " if
               sampled else "")
            + "the checks, which run at sampled states. The leaf cells are in the proof "
            "artefact (proof.artifact), which `rctcert verify --proof` re-evaluates."),
    }


def blocks(joints: Sequence[Sequence[str]]) -> dict[str, Any]:
    """``basis.blocks``: the joint blocks a tree robot was computed by, and why that is exact."""
    return {
        "joints": [list(b) for b in joints],
        "statement": (f"The joints form {len(joints)} dynamically independent "
                      "blocks (branches of the kinematic tree that share no moving "
                      "ancestor): M, C and the controller's model are block-diagonal, "
                      "each block a function of its own joints, so every constant was "
                      "computed per block and combined (rctcert.bounds.blocks; each bound's "
                      "basis and refined_by say how)."),
    }


def _armature_assumption(problem: Problem) -> list[str]:
    """The drives' rotor inertias the model adds to M, if the spec gives any."""
    a = armature_term(problem.robot.model)
    if a is None:
        return []
    values = (f"{a[0]:g}" if np.all(a == a[0])
              else "[" + ", ".join(f"{v:g}" for v in a) + "]")
    return [f"Each drive adds its reflected rotor inertia (armature = {values} kg·m², per "
            "joint in the certificate's joint order) to M's diagonal, in the real robot and "
            "in the controller's model; the real one lies within "
            f"±{problem.spec.uncertainty.mass_scale:g} of it, like a link (one factor for "
            "every drive). The URDF does not carry it; the spec does."]


def assumptions(problem: Problem, proven: Sequence[str] = ()) -> list[str]:
    """What every threshold and check of the certificate assumes, one sentence each."""
    u, c = problem.spec.uncertainty, problem.spec.controller
    out = [
        "H4: the closed loop stays in the region (q in [q_min, q_max], |q̇_i| ≤ q̇_max,i) and "
        "the desired trajectory in its box (|q̇_d,i| ≤ q̇_d,max,i, |q̈_d,i| ≤ q̈_d,max,i); "
        "every bound constant holds only there, and no theorem here proves that the motion "
        "stays in the region.",
        f"The real robot lies in the uncertainty set: link inertias within ±{u.mass_scale:g} "
        f"of the URDF's (each link scaled as a whole), a payload of {u.payload_mass[0]:g} to "
        f"{u.payload_mass[1]:g} kg at {problem.robot.payload_frame!r}, friction within the "
        f"stated bounds and a disturbance with ‖d‖ ≤ {u.disturbance:g} N·m.",
        *_armature_assumption(problem),
        "H2: the gains are K_v = k_v I and K_p = μ k_v I with constant k_v and μ; H1/H3: M "
        f"and the controller's model (inertia {c.inertia!r}, Coriolis {c.coriolis!r}, "
        f"gravity {c.gravity!r}) are continuous and positive definite on the region.",
        ("The bound constants are sampled over q, not proven (basis.scenario)." if not proven
         else f"The bound constants {', '.join(proven)} are proven over q (basis.proof); the "
         "others, if any (basis.proof.sampled), are sampled over q, not proven "
         "(basis.scenario)."),
    ]
    return out + list(problem.robot.assumptions)


def floating_point(allowances: Mapping[str, float]) -> dict[str, Any]:
    """``basis.floating_point``: the rounding allowances and the rule that sets them."""
    return {
        "statement": ("Eigenvalues are computed in double precision by backward-stable "
                      "solvers; each one used as a lower bound (σ, σ_c) is lowered, and each "
                      "one compared with zero (the SDP re-check, Corollary 2 along the runs) "
                      "is raised, by n²·ε·‖A‖ (ε = 2⁻⁵²); a gain passes only when it exceeds "
                      "the threshold by its relative rounding allowance 64ε "
                      "(rctcert.rounding)."),
        "allowances": dict(allowances),
    }


__all__ = ["assumptions", "basis", "blocks", "floating_point", "proof", "summary"]
