"""``check``: from a spec to a certificate, the whole pipeline as one library call.

    spec -> robot -> samples of q -> bound constants -> thresholds -> verdict -> checks

Each stage takes the typed results of the one before; the certificate document is laid out
from them by :mod:`rctcert.certificate.build`. :func:`rctcert.certify` adds the cache and
the seal.

Usable from Python (``rctcert.check(load_spec("specs/ur5.toml"))``); the command line only
parses, calls this, and renders.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from rctcert.bounds.assessment import assess
from rctcert.bounds.blocks import BlockEngine, independent_blocks
from rctcert.bounds.budget import use_blocks
from rctcert.bounds.constants import PRODUCT_BY_NAME, Bound
from rctcert.bounds.engine import EXACT_LIMIT, BoundEngine
from rctcert.bounds.iid_samples import sample_with_iid
from rctcert.bounds.products import product_bounds
from rctcert.bounds.scenario_bound import stopping_looks
from rctcert.certificate import Certificate
from rctcert.certificate.build import Stages, checks_entry, document
from rctcert.checks.inputs import CheckInputs, refined_witnesses
from rctcert.dynamics.symbolic import Basis
from rctcert.options import CheckOptions, Resources
from rctcert.problem import Problem, resolve
from rctcert.refine import Refinement, refine
from rctcert.refine.blocks import refine_blocks
from rctcert.rounding import eigenvalue_allowance, exceeds, refuted
from rctcert.spec import DEFAULT_ULTIMATE_BOUND, Spec
from rctcert.status import Method, Verdict
from rctcert.theorems import Robustness, Threshold, gating, robustness, thresholds
from rctcert.threads import one_blas_thread

if TYPE_CHECKING:  # pragma: no cover
    from rctcert.prove.proofset import ProofSet

Progress = Callable[[str, int, int], None]
"""Called as ``progress(stage, done, total)`` during long stages."""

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
        proofs: The proof over q of the constants it covers (``--prove``), else None.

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
    proofs: ProofSet | None = field(default=None, repr=False)

    @property
    def gating_robustness(self) -> Robustness:
        """α and the ultimate bound of the gating theorem (what the runs check)."""
        return self.robustness[self.gate]


def check(spec: Spec, *, progress: Progress | None = None, exact_limit: int = EXACT_LIMIT,
          command: str | None = None, options: CheckOptions | None = None,
          resources: Resources | None = None) -> Result:
    """Certify (or compute the thresholds of) the gains described by ``spec``.

    Args:
        spec: A validated spec (:func:`rctcert.spec.load_spec`).
        progress: Optional callback for long stages.
        exact_limit: Parameter vertices enumerated per configuration before the sound
            triangle bound is used.
        command: The command line to record in the certificate.
        options: The heavier checks to run (default :class:`CheckOptions`).
        resources: Workers or a Dask scheduler for the proof (never changes the result).

    Raises:
        InputError: The spec or the URDF is invalid (a failed certificate is not an error).

    """
    with one_blas_thread():  # batches of small matrices: BLAS threads only spin (threads.py)
        return _check(spec, progress=progress, exact_limit=exact_limit, command=command,
                      options=options, resources=resources)


def _check(spec: Spec, *, progress: Progress | None, exact_limit: int, command: str | None,
           options: CheckOptions | None, resources: Resources | None) -> Result:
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
    if len(blocks) >= 2:  # M block-diagonal: per block (rctcert.bounds.blocks)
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
        # the iid set independent of it (iid_samples.sample_with_iid).
        if all(assess(b, iid_mask).converged for b in bounds.values()):
            break
        count *= 2
    timings["bounds"] = time.perf_counter() - t0

    # Pointwise products need the per-sample values on one sample set (not per block).
    products = (product_bounds(bounds, qs, problem.joint_names)
                if isinstance(engine, BoundEngine) else {})
    refinements: dict[str, Refinement] = {}
    if opts.refine:
        t0 = time.perf_counter()
        if progress is not None:
            progress("refine", 0, 1)
        # The products' searches run in the refinement's worker pool, beside the constants.
        refinements = (refine_blocks(engine, bounds, qs) if isinstance(engine, BlockEngine)
                       else refine(engine, {**bounds, **products}, qs))
        timings["refine"] = time.perf_counter() - t0
    witnesses = refined_witnesses({k: r for k, r in refinements.items()
                                   if k not in PRODUCT_BY_NAME}, problem.joint_names)
    bounds = {**bounds, **products}
    computed = {name: (refinements[name].value if name in refinements else b.value)
                for name, b in bounds.items()}
    looks = (stopping_looks(s.samples, opts.max_samples)
             if opts.until_converged and s.method == "iid" else 1)
    assessments = {name: assess(b, iid_mask, value=computed[name], looks=looks)
                   for name, b in bounds.items()}
    allowances = {name: float(eigenvalue_allowance(robot.dof, computed[norm]))
                  for name, norm in LOWER_EIGEN_BOUNDS.items()}
    values = {name: v - allowances.get(name, 0.0) for name, v in computed.items()}
    proofs = None
    if opts.prove:
        t0 = time.perf_counter()
        proofs = _prove(problem, _attained(bounds, computed), resources or Resources(),
                        progress)
        values.update({name: p.bound for name, p in proofs.constants.items()})
        # No product is proven: the thresholds take the product of the (proven) sups.
        values = {k: v for k, v in values.items() if k not in PRODUCT_BY_NAME}
        allowances = {k: a for k, a in allowances.items() if k not in proofs.constants}
        timings["prove"] = time.perf_counter() - t0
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
    stages = Stages(
        problem=problem, body_names=tuple(basis.body_names), bounds=bounds,
        assessments=assessments, refinements=refinements, allowances=allowances,
        thresholds=ths, robustness=rob, gate=gate, verdict=verdict, margin=margin,
        samples=count, iid_samples=int(iid_mask.sum()), evaluated=len(qs),
        exact_limit=engine.exact_limit, looks=looks,
        blocks=([[robot.joint_names[i] for i in idx] for idx in engine.blocks]
                if isinstance(engine, BlockEngine) else None),
        options=opts, command=command, proofs=proofs)
    data = document(stages)
    inputs = CheckInputs(problem, qs, bounds, ths, g, witnesses, basis)
    if opts.sdp or opts.riccati or opts.scenarios:
        data.update(_run_checks(inputs, opts, data["thresholds"], timings, seed=s.seed,
                                workers=(resources or Resources()).workers))
    return Result(problem, qs, bounds, ths, Certificate(data), inputs, timings, basis, rob, gate,
                  proofs)


def _attained(bounds: Mapping[str, Bound], computed: Mapping[str, float]
              ) -> dict[str, float]:
    """Per constant, a value the constant really takes at a sampled or refined state.

    Where the engine's per-configuration value is exact (``vertex``, or an eigenvalue),
    that is its sampled or refined value. Where it is ``sound`` (an upper bound per
    configuration: the triangle inequality, the grouped bound, ‖w‖'s split), its value is
    not one the constant takes, and a proof of a different sound form may lie below it
    without contradiction; the value attained at a real vertex (``Bound.attained``) is
    used instead, or nothing when there is none (‖w‖).
    """
    out = {}
    for name, b in bounds.items():
        if b.method != Method.SOUND:
            out[name] = computed[name]
        elif b.attained is not None:
            out[name] = float(b.attained)
    return out


def _prove(problem: Problem, seen_values: Mapping[str, float], resources: Resources,
           progress: Progress | None) -> ProofSet:
    """The constants proven over the region (``--prove``), checked against the samples.

    A proven bound below a value attained at a sampled or refined state (above it, for σ;
    :func:`_attained`) would be a refuted proof: it stops the run instead of certifying
    anything. The tolerance covers the two models' rounding (the proof's CRBA and the
    mirror agree to ~1e-15 relative; rotation entries snapped within 1e-10,
    rctcert.prove.model).
    """
    from rctcert.prove.constants import prove_constants  # the interval engine loads only here

    pr = problem.spec.proof
    report = None
    if progress is not None:
        def report(search: str, gap: float, done: float, total: float) -> None:
            progress(f"prove {search} (gap {gap:.1%})", round(done), round(total))
    proofs = prove_constants(problem, gap=pr.gap, seconds=pr.seconds, cells=pr.cells,
                             workers=resources.workers, scheduler=resources.scheduler,
                             progress=report)
    for name, p in proofs.constants.items():
        if name not in seen_values:
            continue  # no value the constant really takes is known (_attained)
        seen = seen_values[name]
        sup = p.kind == "sup"
        if refuted(p.bound, seen, sup=sup):
            raise RuntimeError(
                f"refuted proof: {name} was proven {'≤' if sup else '≥'} {p.bound!r} over the "
                f"region, but {seen!r} is attained at a sampled or refined configuration. "
                "This is a bug in rctcert; please report it with the spec.")
    return proofs


def _run_checks(inputs: CheckInputs, opts: CheckOptions, stored: Mapping[str, Any],
                timings: dict[str, float], *, seed: int, workers: int | None = None
                ) -> dict[str, Any]:
    """The certificate's ``checks`` and its ``thresholds`` with k_sdp (and k_empirical)."""
    from rctcert.checks import run_checks  # cvxpy and scipy's integrators load only here

    t0 = time.perf_counter()
    rep = run_checks(inputs, kv=inputs.problem.spec.controller.kv, sdp=opts.sdp,
                     riccati=opts.riccati, scenarios=opts.scenarios, seed=seed,
                     empirical=opts.empirical and opts.scenarios > 0, workers=workers)
    timings.update({f"checks.{k}": v for k, v in rep.timings.items()})
    timings["checks"] = time.perf_counter() - t0
    return checks_entry(rep, stored)


__all__ = ["CheckOptions", "Result", "check"]
