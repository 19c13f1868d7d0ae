"""``check``: from a spec to a certificate, the whole pipeline as one library call.

    spec -> robot -> samples of q -> bound constants -> thresholds -> verdict -> certificate

Usable from Python (``rctcert.check(load_spec("specs/ur5.toml"))``); the command line only
parses, calls this, and renders.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rctcert import __version__
from rctcert.blocks import BlockEngine, independent_blocks, refine_blocks
from rctcert.bounds import EXACT_LIMIT, Bound, BoundEngine
from rctcert.budget import use_blocks
from rctcert.certificate import SCHEMA, Certificate, timestamp, versions
from rctcert.checks.inputs import CheckInputs, refined_witnesses
from rctcert.confidence import (
    DEFAULT_CONFIDENCE,
    Assessment,
    assess,
    joint_scenario_epsilon,
    sample_with_iid,
    scenario_epsilon,
    stopping_looks,
)
from rctcert.options import CheckOptions
from rctcert.problem import Problem, resolve
from rctcert.refine import Refinement, refine
from rctcert.rounding import eigenvalue_allowance, exceeds
from rctcert.spec import DEFAULT_ULTIMATE_BOUND, Spec
from rctcert.status import Verdict
from rctcert.symbolic import Basis
from rctcert.theorems import (
    THEOREM_KEYS,
    Robustness,
    Threshold,
    gating,
    reaching_time_printed,
    robustness,
    thresholds,
)

Progress = Callable[[str, int, int], None]
"""Called as ``progress(stage, done, total)`` during long stages."""

TRACE_POINTS = 200
"""Points kept per trace in the certificate (the full run is written by ``simulate``)."""

LOWER_EIGEN_BOUNDS = {"sigma": "M_max", "sigma_c": "Mc_max"}
"""The eigenvalue lower bounds lowered by their rounding allowance, with the norm it scales
with (:func:`rctcert.rounding.eigenvalue_allowance`)."""


@dataclass(frozen=True)
class Result:
    """What :func:`check` computed, before and beside its certificate.

    Attributes:
        problem: The resolved spec and robot.
        samples: The sampled configurations, ``(N, n)``.
        bounds: The bound constants by name.
        thresholds: The thresholds by name.
        certificate: The certificate document.
        check_inputs: What the independent checks ran on (and what ``rctcert simulate``
            replays).
        timings: Seconds per stage (not part of the certificate: it is deterministic).
        basis: The model evaluator the bounds were computed with (reused by the checks).
        robustness: α, ultimate bound and reaching time per theorem (threshold key).
        gate: The gating threshold's key.

    """

    problem: Problem
    samples: np.ndarray
    bounds: Mapping[str, Bound]
    thresholds: Mapping[str, Threshold]
    certificate: Certificate
    check_inputs: CheckInputs
    timings: dict[str, float] = field(default_factory=dict)
    basis: Basis | None = field(default=None, repr=False)
    robustness: Mapping[str, Robustness] = field(default_factory=dict)
    gate: str = "k_relax"

    @property
    def gating_robustness(self) -> Robustness:
        """α and the ultimate bound of the gating theorem (what the runs check)."""
        return self.robustness[self.gate]


def check(spec: Spec, *, progress: Progress | None = None, exact_limit: int = EXACT_LIMIT,
          command: str | None = None, options: CheckOptions | None = None) -> Result:
    """Certify (or compute the thresholds of) the gains described by ``spec``.

    Args:
        spec: A validated spec (:func:`rctcert.spec.load_spec`).
        progress: Optional callback for long stages.
        exact_limit: Parameter vertices enumerated per configuration before the sound
            triangle bound is used.
        command: The command line to record in the certificate.
        options: The heavier checks to run (default :class:`CheckOptions`).

    Raises:
        InputError: The spec or the URDF is invalid (a failed certificate is not an error).

    """
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    problem = resolve(spec)
    robot = problem.robot
    basis = Basis(robot.model, robot.payload_joint, robot.payload_placement)
    timings["set-up"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    s = spec.sampling
    opts = options or CheckOptions()
    blocks = independent_blocks(robot.model) if use_blocks() else []
    engine: BoundEngine | BlockEngine
    if len(blocks) >= 2:  # M block-diagonal: per block (rctcert.blocks)
        engine = BlockEngine(problem, exact_limit=exact_limit, blocks=blocks)
    else:
        engine = BoundEngine(problem, basis, exact_limit=exact_limit)
    report = None if progress is None else (lambda done, total: progress("bounds", done, total))
    count = s.samples
    while True:
        qs, iid_mask = sample_with_iid(problem.q_min, problem.q_max, count, s.seed, s.method)
        bounds = engine.run(qs, progress=report)
        if not opts.until_converged or 2 * count > opts.max_samples:
            break
        # The decision to double is taken on the Sobol points' history only, which leaves
        # the iid set independent of it (confidence.sample_with_iid).
        if all(assess(b, iid_mask).converged for b in bounds.values()):
            break
        count *= 2
    timings["bounds"] = time.perf_counter() - t0

    refinements: dict[str, Refinement] = {}
    if opts.refine:
        t0 = time.perf_counter()
        if progress is not None:
            progress("refine", 0, 1)
        refinements = (refine_blocks(engine, bounds, qs) if isinstance(engine, BlockEngine)
                       else refine(engine, bounds, qs))
        timings["refine"] = time.perf_counter() - t0
    computed = {name: (refinements[name].value if name in refinements else b.value)
                for name, b in bounds.items()}
    looks = (stopping_looks(s.samples, opts.max_samples)
             if opts.until_converged and s.method == "iid" else 1)
    assessments = {name: assess(b, iid_mask, value=computed[name], looks=looks)
                   for name, b in bounds.items()}
    allowances = {name: float(eigenvalue_allowance(robot.dof, computed[norm]))
                  for name, norm in LOWER_EIGEN_BOUNDS.items()}
    values = {name: v - allowances.get(name, 0.0) for name, v in computed.items()}
    c = spec.controller
    rob = robustness(values, alpha=c.alpha, ultimate_bound=None if c.alpha is not None else (
        c.ultimate_bound if c.ultimate_bound is not None else DEFAULT_ULTIMATE_BOUND))
    ths = thresholds(values, mu=c.mu, alpha={k: r.alpha for k, r in rob.items()}, n=robot.dof)
    gate = gating(c.theorem, ths)
    g = rob[gate]
    if c.kv is None:
        verdict, margin = Verdict.NO_GAINS, None
    else:
        margin = c.kv / ths[gate].value
        verdict = Verdict.PASS if exceeds(c.kv, ths[gate].value) else Verdict.FAIL
    basis_entry = _basis(bounds, count, int(iid_mask.sum()), s.method, engine.exact_limit,
                         looks)
    basis_entry["assumptions"] = assumptions(problem)
    basis_entry["floating_point"] = _floating_point(allowances)
    if isinstance(engine, BlockEngine):
        basis_entry["blocks"] = {
            "joints": [[robot.joint_names[i] for i in idx] for idx in engine.blocks],
            "statement": (f"The joints form {len(engine.blocks)} dynamically independent "
                          "blocks (branches of the kinematic tree that share no moving "
                          "ancestor): M, C and the controller's model are block-diagonal, "
                          "each block a function of its own joints, so every constant was "
                          "computed per block and combined (rctcert.blocks; each bound's "
                          "basis and refined_by say how)."),
        }

    data: dict[str, Any] = {
        "schema": SCHEMA,
        "created": timestamp(),
        "verdict": verdict,
        "gating_theorem": gate,
        "margin": margin,
        "summary": _summary(verdict, gate, ths, c.kv, margin, basis_entry),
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
            "inertial_bodies": list(basis.body_names),
        },
        "spec": {"path": spec.source, "sha256": spec.sha256,
                 "includes": [{"path": p, "sha256": h} for p, h in spec.includes],
                 "resolved": problem.resolved()},
        "sampling": {
            "samples": count,
            "iid_samples": int(iid_mask.sum()),
            "evaluated": len(qs),
            "seed": s.seed,
            "method": ("scrambled Sobol, plus as many iid uniform points for the scenario "
                       "bound" if s.method == "sobol" else "iid uniform"),
            "until_converged": opts.until_converged,
            "over": "joint positions q in the region box; every other set is handled per "
                    "configuration (see bounds.*.method)",
        },
        "bounds": {name: _bound_entry(b, assessments[name], refinements.get(name),
                                      allowances.get(name, 0.0))
                   for name, b in bounds.items()},
        "w_terms": _w_terms(engine, bounds["w_max"], refinements.get("w_max")),
        "thresholds": {name: _threshold_entry(t) for name, t in ths.items()},
        "comparison": _comparison(ths),
        "gains": {
            "kv": c.kv,
            "mu": c.mu,
            "kp": None if c.kv is None else c.mu * c.kv,
            "alpha": g.alpha,
            "ultimate_bound": g.ultimate_bound,
            "lyapunov": g.lyapunov.function,
            "by_theorem": {k: r.entry() for k, r in rob.items()},
        },
        "reaching_time": _reaching(g, c.mu),
        "audit": _audit(ths, rob["k_life"], c.mu),
        "versions": versions(),
        "command": command,
    }
    data["versions"]["rctcert"] = __version__
    data["run"] = {"sdp": opts.sdp, "riccati": opts.riccati, "scenarios": opts.scenarios,
                   "empirical": opts.empirical, "refine": opts.refine,
                   "until_converged": opts.until_converged}
    inputs = CheckInputs(problem, qs, bounds, ths, g,
                         refined_witnesses(refinements, problem.joint_names), basis)
    if opts.sdp or opts.riccati or opts.scenarios:
        data.update(_run_checks(inputs, opts, data["thresholds"], timings, seed=s.seed))
    return Result(problem, qs, bounds, ths, Certificate(data), inputs, timings, basis, rob, gate)


def _run_checks(inputs: CheckInputs, opts: CheckOptions, stored: Mapping[str, Any],
                timings: dict[str, float], *, seed: int) -> dict[str, Any]:
    """The certificate's ``checks`` and its ``thresholds`` with k_sdp (and k_empirical)."""
    from rctcert.checks import run_checks  # cvxpy and scipy's integrators load only here

    t0 = time.perf_counter()
    rep = run_checks(inputs, kv=inputs.problem.spec.controller.kv, sdp=opts.sdp,
                     riccati=opts.riccati, scenarios=opts.scenarios, seed=seed,
                     empirical=opts.empirical and opts.scenarios > 0)
    checks = rep.to_dict()
    if rep.traces and "simulation" in checks:
        checks["simulation"]["traces"] = [_trace_entry(tr) for tr in rep.traces]
    timings.update({f"checks.{k}": v for k, v in rep.timings.items()})
    timings["checks"] = time.perf_counter() - t0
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


def _bound_entry(b: Bound, a: Assessment, r: Refinement | None = None,
                 allowance: float = 0.0) -> dict[str, Any]:
    """One bound in the certificate: the value used, how it was obtained, what it rests on.

    ``allowance`` is the rounding allowance taken off an eigenvalue lower bound
    (:data:`LOWER_EIGEN_BOUNDS`); ``value`` is then the worse of sampled and refined, less it.
    """
    d = b.definition
    improved = r is not None and r.improved
    entry: dict[str, Any] = {
        "value": (b.value if r is None else r.value) - allowance,
        "symbol": d.symbol,
        "unit": d.unit,
        "kind": d.kind,
        "at": r.at if improved and r is not None else b.at,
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
    if r is not None:
        entry.update(r.entry())  # sampled, refined, refined_at, refined_by, status, details
    entry.update(a.entry())
    return entry


def _threshold_entry(t: Threshold) -> dict[str, Any]:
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


def _w_terms(engine: BoundEngine | BlockEngine, w: Bound, r: Refinement | None) -> dict[str, float]:
    """The four parts of the ‖w‖ bound at its worst configuration, before ‖M⁻¹‖ (N·m)."""
    names = ("sup‖ΔM q̈_d‖", "‖ΔC‖‖q̇_d‖", "sup‖Δg‖", "‖F_v q̇‖ + ‖f_c‖ + d")
    parts = r.details.get("w_terms") if r is not None and r.improved else None
    if parts is None:
        parts = engine.w_terms[int(w.at["sample"])]
    if isinstance(parts, dict):
        return {k: float(v) for k, v in parts.items()}
    return {k: float(v) for k, v in zip(names, parts, strict=True)}


def _comparison(ths: Mapping[str, Threshold]) -> dict[str, Any]:
    vals = {k: ths[k].value for k in THEOREM_KEYS.values()}
    lowest = min(vals, key=lambda k: vals[k])
    return {
        "lowest": lowest,
        "values": vals,
        "ratio_to_lowest": {k: v / vals[lowest] for k, v in vals.items()},
        "note": (f"{lowest} gives the lowest threshold for this robot; "
                 + ", ".join(f"{k} is {v / vals[lowest]:.3g}x" for k, v in vals.items()
                             if k != lowest) + "."),
    }


def _summary(verdict: Verdict, gate: str, ths: Mapping[str, Threshold], kv: float | None,
             margin: float | None, basis: Mapping[str, Any]) -> str:
    th = ths[gate].value
    joint = basis["scenario"]
    caveat = (f" It rests on bounds sampled over q (all together, with confidence "
              f"{joint['confidence']:.0%}, they hold on all but {joint['joint_epsilon']:.3g} "
              "of the region by volume) and assumes the closed loop stays in the region (H4; "
              "basis.assumptions lists every assumption).")
    if verdict == Verdict.NO_GAINS:
        return f"No gain given: the lowest sufficient k_v is {th:.4g} 1/s ({gate}).{caveat}"
    word = "exceeds" if verdict == Verdict.PASS else "does not exceed"
    return (f"k_v = {kv:.4g} 1/s {word} {gate} = {th:.4g} 1/s "
            f"(margin k_v/threshold = {margin:.3g}).{caveat}")


def _basis(bounds: Mapping[str, Bound], samples: int, n_iid: int, method: str,
           exact_limit: int, looks: int = 1) -> dict[str, Any]:
    groups: dict[str, list[str]] = {}
    for name, b in bounds.items():
        groups.setdefault(b.method, []).append(name)
    eps = scenario_epsilon(n_iid, looks=looks)
    d = len(bounds)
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
    return {
        "statement": (
            f"Every bound is the worst case over {drawn}: a sampled estimate of the sup "
            "over the region, not a proof over q. By the scenario bound over the independent "
            f"points, with confidence {DEFAULT_CONFIDENCE:.0%} the configurations at which a "
            f"constant is worse than its certified value fill less than {eps:.3g} of the "
            f"region (each bound states it), and those at which any constant is fill less "
            f"than {joint:.3g} (basis.scenario.joint_statement). At each configuration the "
            "velocity, trajectory, parameter and disturbance sets are handled exactly (vertex "
            "enumeration, or nothing uncertain), by a sound bound, or by sampling, as listed. "
            "σ and σ_c are lowered by their floating-point allowance (basis.floating_point)."
            + looked),
        "methods": groups,
        "vertex_budget": exact_limit,
        "scenario": {"n_iid": n_iid, "epsilon": eps, "confidence": DEFAULT_CONFIDENCE,
                     "looks": looks, "constants": d, "joint_epsilon": joint,
                     "joint_statement": joint_statement},
    }


def assumptions(problem: Problem) -> list[str]:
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
        "H2: the gains are K_v = k_v I and K_p = μ k_v I with constant k_v and μ; H1/H3: M "
        f"and the controller's model (inertia {c.inertia!r}, Coriolis {c.coriolis!r}, "
        f"gravity {c.gravity!r}) are continuous and positive definite on the region.",
        "The bound constants are sampled over q, not proven (basis.scenario).",
    ]
    return out + list(problem.robot.assumptions)


def _floating_point(allowances: Mapping[str, float]) -> dict[str, Any]:
    return {
        "statement": ("Eigenvalues are computed in double precision by backward-stable "
                      "solvers; each one used as a lower bound (σ, σ_c) is lowered, and each "
                      "one compared with zero (the SDP re-check, Corollary 2 along the runs) "
                      "is raised, by n²·ε·‖A‖ (ε = 2⁻⁵²); a gain passes only when it exceeds "
                      "the threshold by its relative rounding allowance 64ε "
                      "(rctcert.rounding)."),
        "allowances": dict(allowances),
    }


def _reaching(g: Robustness, mu: float) -> dict[str, Any]:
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


def _audit(ths: Mapping[str, Threshold], life: Robustness, mu: float) -> list[dict[str, Any]]:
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


__all__ = ["CheckOptions", "Result", "assumptions", "check"]
