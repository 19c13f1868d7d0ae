"""The certificate document, built from the typed results of every stage.

:func:`document` lays out the JSON the rest of rctcert reads (the report, JUnit, verify,
tune): verdict and summary, ``basis`` (:mod:`rctcert.certificate.statements`), the robot
and the spec it was run on, the sampling, every bound with how it was obtained, the
thresholds and their comparison, the gains with α per theorem, the reaching-time table and
the audit of the paper's printed formulas (each section from
:mod:`rctcert.certificate.sections`); :func:`proof_entry` records the proof artefact and
:func:`checks_entry` adds the independent checks. Nothing here computes a number the
certificate relies on; it only records them.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from rctcert import __version__
from rctcert.bounds.assessment import Assessment
from rctcert.bounds.constants import PRODUCT_BY_NAME, Bound
from rctcert.certificate import statements
from rctcert.certificate.document import SCHEMA, timestamp, versions
from rctcert.certificate.sections import (
    audit_entry,
    bound_entry,
    comparison_entry,
    pointwise_note,
    reaching_entry,
    threshold_entry,
    w_terms_entry,
)
from rctcert.options import CheckOptions
from rctcert.problem import Problem
from rctcert.refine import Refinement
from rctcert.status import Verdict
from rctcert.theorems import Robustness, Threshold

PROOF_FILE = "proof.npz"
"""The proof artefact's file name, beside ``certificate.json``."""

if TYPE_CHECKING:  # pragma: no cover
    from rctcert.prove.proofset import ProofSet

TRACE_POINTS = 200
"""Points kept per trace in the certificate (the full run is written by ``simulate``)."""


@dataclass(frozen=True, eq=False)
class Stages:
    """What the pipeline computed, as the certificate records it.

    Attributes:
        problem: The resolved spec and robot.
        body_names: The inertial bodies of the model (each scaled by the uncertainty).
        bounds: The sampled bound constants by name.
        assessments: Their scenario and convergence statements.
        refinements: The NLP refinements by bound name (empty when not run).
        allowances: Rounding allowances taken off σ and σ_c, kg·m².
        thresholds: The thresholds by name, 1/s.
        robustness: α, ultimate bound and reaching time per theorem (threshold key).
        gate: The gating threshold's key.
        verdict: The verdict on ``spec.controller.kv``.
        margin: k_v over the gating threshold (None without a gain).
        samples: Sampled configurations (Sobol or iid, as ``spec.sampling.method``).
        iid_samples: The independent uniform ones among the evaluated.
        evaluated: Configurations evaluated in all.
        exact_limit: The vertex budget per configuration.
        looks: Stops the sequential sampling could have made (1 without it).
        blocks: Joint names per independent block, or None for one block.
        options: The run options.
        command: The command line to record.
        proofs: The proof over q of the constants it covers (``--prove``), else None.

    """

    problem: Problem
    body_names: tuple[str, ...]
    bounds: Mapping[str, Bound]
    assessments: Mapping[str, Assessment]
    refinements: Mapping[str, Refinement]
    allowances: Mapping[str, float]
    thresholds: Mapping[str, Threshold]
    robustness: Mapping[str, Robustness]
    gate: str
    verdict: Verdict
    margin: float | None
    samples: int
    iid_samples: int
    evaluated: int
    exact_limit: int
    looks: int
    blocks: list[list[str]] | None
    options: CheckOptions
    command: str | None
    proofs: ProofSet | None = None


def document(s: Stages) -> dict[str, Any]:
    """The certificate's fields (without ``checks``; sealed later by :mod:`.seal`)."""
    problem, ths = s.problem, s.thresholds
    spec, robot, c = problem.spec, problem.robot, problem.spec.controller
    g = s.robustness[s.gate]
    proofs = dict(s.proofs.constants) if s.proofs is not None else {}
    basis_entry = statements.basis(s.bounds, s.samples, s.iid_samples, spec.sampling.method,
                                   s.exact_limit, s.looks, proven=tuple(proofs))
    basis_entry["assumptions"] = statements.assumptions(problem, tuple(proofs))
    basis_entry["floating_point"] = statements.floating_point(s.allowances)
    if s.blocks is not None:
        basis_entry["blocks"] = statements.blocks(s.blocks)
    data: dict[str, Any] = {
        "schema": SCHEMA,
        "created": timestamp(),
        "verdict": s.verdict,
        "gating_theorem": s.gate,
        "margin": s.margin,
        "summary": statements.summary(s.verdict, s.gate, ths, c.kv, s.margin, basis_entry),
        "basis": basis_entry,
        "warnings": [*robot.warnings, *problem.warnings],
        "robot": {
            "name": robot.name,
            "urdf": robot.urdf.path,
            "urdf_sha256": robot.urdf.sha256,
            "dof": robot.dof,
            "joints": list(robot.joint_names),
            "locked": list(robot.locked),
            "payload_frame": robot.payload_frame,
            "inertial_bodies": list(s.body_names),
        },
        "spec": {"path": spec.source, "sha256": spec.sha256,
                 "includes": [{"path": p, "sha256": h} for p, h in spec.includes],
                 "resolved": problem.resolved()},
        "sampling": {
            "samples": s.samples,
            "iid_samples": s.iid_samples,
            "evaluated": s.evaluated,
            "seed": spec.sampling.seed,
            "method": ("scrambled Sobol, plus as many iid uniform points for the scenario "
                       "bound" if spec.sampling.method == "sobol" else "iid uniform"),
            "until_converged": s.options.until_converged,
            "over": "joint positions q in the region box; every other set is handled per "
                    "configuration (see bounds.*.method)",
        },
        "bounds": {name: bound_entry(b, s.assessments[name], s.refinements.get(name),
                                      s.allowances.get(name, 0.0), proofs.get(name))
                   for name, b in s.bounds.items()},
        "w_terms": w_terms_entry(s.bounds["w_max"], s.refinements.get("w_max")),
        **({"pointwise": pointwise_note(s.bounds, proven=s.proofs is not None)}
           if any(name in PRODUCT_BY_NAME for name in s.bounds) else {}),
        "thresholds": {name: threshold_entry(t) for name, t in ths.items()},
        "comparison": comparison_entry(ths),
        "gains": {
            "kv": c.kv,
            "mu": c.mu,
            "kp": None if c.kv is None else c.mu * c.kv,
            "alpha": g.alpha,
            "ultimate_bound": g.ultimate_bound,
            "lyapunov": g.lyapunov.function,
            "by_theorem": {k: r.entry() for k, r in s.robustness.items()},
        },
        "reaching_time": reaching_entry(g, c.mu),
        "audit": audit_entry(ths, s.robustness["k_life"], c.mu),
        "versions": versions(),
        "command": s.command,
    }
    if s.proofs is not None:  # no product is proven: the thresholds use the proven sups
        for name in PRODUCT_BY_NAME:
            if name in data["bounds"]:
                data["bounds"][name]["used"] = False
    data["versions"]["rctcert"] = __version__
    o = s.options
    data["run"] = {"sdp": o.sdp, "riccati": o.riccati, "scenarios": o.scenarios,
                   "empirical": o.empirical, "refine": o.refine,
                   "until_converged": o.until_converged, "prove": o.prove}
    if s.proofs is not None:
        from rctcert.prove.proofset import content_sha256

        data["proof"] = proof_entry(s.proofs, content_sha256(s.proofs.arrays()), spec.proof)
    return data


def checks_entry(rep: Any, stored: Mapping[str, Any]) -> dict[str, Any]:
    """The certificate's ``checks``, and its ``thresholds`` joined by k_sdp (and k_empirical).

    Args:
        rep: The checks' report (:class:`rctcert.checks.run.ChecksReport`).
        stored: The thresholds already in the document.

    """
    checks = rep.to_dict()
    if rep.traces and "simulation" in checks:
        checks["simulation"]["traces"] = [_trace_entry(tr) for tr in rep.traces]
    return {"checks": checks, "thresholds": {**stored, **rep.thresholds}}


def _trace_entry(trace: Any) -> dict[str, Any]:
    """A run's scalar traces, thinned to :data:`TRACE_POINTS` points, for the report."""
    step = max(1, len(trace.t) // TRACE_POINTS)
    pick = slice(None, None, step)
    return {
        "seed": trace.scenario.get("seed"),
        "T_b": trace.checks.get("T_b"),
        "passed": trace.passed,
        "t": trace.t[pick].tolist(),
        "s_norm": trace.s_norm[pick].tolist(),
        "s_measure": trace.s_measure[pick].tolist(),
        "L_ratio": trace.L_ratio[pick].tolist(),
        "cor2_eig": trace.cor2_eig[pick].tolist(),
    }


def proof_entry(proofs: ProofSet, sha256: str, spec_proof: Any) -> dict[str, Any]:
    """The certificate's ``proof``: the artefact that holds the leaves, and the budget used.

    Args:
        proofs: The proof of the constants over q.
        sha256: Content SHA-256 of the artefact (:meth:`ProofSet.write` writes the same).
        spec_proof: ``spec.proof`` (gap target and budget).

    """
    meta = proofs.meta
    return {
        "artifact": PROOF_FILE,
        "sha256": sha256,
        "gap_target": spec_proof.gap,
        "seconds_budget": spec_proof.seconds,
        "cells_budget": spec_proof.cells,
        "evaluated_on": meta.get("evaluated_on"),
        "constants": list(proofs.constants),
        "searches": {k: {"quantity": v.quantity, "status": str(v.result.status),
                         "bound": v.result.bound, "attained": v.result.attained,
                         "gap": v.result.gap, "cells": v.result.cells,
                         "seconds": round(v.result.seconds, 3)}
                     for k, v in proofs.searches.items()},
        "statement": ("The leaf cells of every search, with their bounds and the model they "
                      f"were proven for, are in {PROOF_FILE} beside this certificate "
                      "(hashed here); `rctcert verify CERT --proof` re-evaluates each leaf "
                      "independently."),
    }


__all__ = ["PROOF_FILE", "TRACE_POINTS", "Stages", "checks_entry", "document", "proof_entry"]
