"""Proven bounds of the M-family constants of a Problem: one entry point, shared searches.

:func:`prove_constants` runs the branch and bound (:mod:`rctcert.prove.bnb`) once per
distinct search and derives every constant from the searches with outward rounding
(:mod:`rctcert.prove.targets` says which matrix each search is over):

* ``nominal ↑`` sup λ_max(M_nom): ``Mc_max`` (nominal controller) and, times f⁺ ≥ 1 + x,
  ``M_max`` without a payload; ``nominal ↓`` inf λ_min(M_nom): ``sigma_c`` and, times
  f⁻ ≤ 1 − x, ``sigma`` when the payload is dropped;
* ``upper ↑`` over the payload corners (with a payload), ``lower ↓`` (m_lo > 0 at one
  position), ``controller ↑/↓`` (diagonal controller: diag M_nom), ``relax ↑``
  (κ_relax per cell, diagonal controller: L⁻¹ M L⁻ᵀ with L = diag(M_nom)^½);
* derived: ``Minv_max = 1/sigma``, ``Mcinv_max = 1/sigma_c`` (rounded up),
  ``kappa_life = M_max / sigma_c`` (a ratio of proven bounds, loose where the two are at
  different q), ``kappa_relax`` = f⁺ exactly for the nominal controller without payload,
  else per cell (diagonal controller) or the product ``M_max · Mcinv_max`` (loose);
  a constant controller's M_c is a point matrix: certified eigenvalues, no search.

The budget (seconds and/or cells) is shared by a scheduler (:func:`schedule`): the
searches run in slices of a batch: a search that leaves a constant unbounded (σ not yet
positive) first, then one about to reach its target, otherwise the least served.
κ_relax's and ‖w‖'s searches run after them, each in its own stage (:data:`LATE`,
:data:`WEIGHTS`): their specs carry the proven σ_c and σ of the first stage as floors
(:func:`~rctcert.prove.proofset.with_floors`), so their workers start after those
searches end. What a finished search leaves of its share goes to the later stages (the
last stage's open searches take what is left): κ_relax multiplies k_relax and ‖w‖ is
most of it, where the first stage's last open search (‖ΔC‖ on ur5, a few % of k_relax)
would otherwise take it. A search's history and seconds count its own slices.
Status ``proven``: every search a constant rests on reached the gap target (a derived
constant's own gap may be larger, it says so).

A tree's block-diagonal searches run as one search per block (:mod:`rctcert.prove.blocks`),
scheduled together as their group (:class:`~rctcert.prove.blocks.Blocks`), and every
constant takes its search's joined view (:func:`~rctcert.prove.proofset.view`).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from rctcert.problem import Problem
from rctcert.prove.blocks import Blocks, group_of
from rctcert.prove.bnb import LAMBDA_MIN, PROVEN, BranchAndBound
from rctcert.prove.ctargets import CC_KEY, DC_KEY, MCDOT_KEY, dc_provable, dc_terms
from rctcert.prove.eig import lambda_min_point
from rctcert.prove.families import build_family
from rctcert.prove.family import MatrixSpec
from rctcert.prove.parallel import Evaluator
from rctcert.prove.proofset import (
    RELAX_KEY,
    ConstantProof,
    ProofSet,
    ProofStatus,
    Search,
    has,
    plan,
    view,
    with_floors,
)
from rctcert.prove.proofset import groups as search_groups
from rctcert.prove.targets import Models, scale_down, scale_up
from rctcert.prove.wtargets import W_KEY

ProgressFn = Callable[[str, float, float, float], None]
"""Called as ``progress(search, gap, done, total)`` after every slice of a search: its
current gap, and the budget used of the total (seconds, else cells; without a budget,
searches finished of all)."""

SLICE_BATCHES = 1
"""Batches a search runs each time the scheduler picks it."""
FINISH = 0.25
"""A search that would reach its target within this share of the time it has had is
served before the others (:func:`need`)."""
LATE = (RELAX_KEY, W_KEY)
"""Searches that run after the others, one at a time, in this order: κ_relax's
generalised eigenvalue (its M_c is floored at σ_c's proven bound, and it only has to
improve on the product ‖M‖·‖M_c⁻¹‖ of the first searches, its ceiling) and ‖w‖ (its σ
floor)."""
WEIGHTS = {RELAX_KEY: 2.0}
"""Budget weights (1 for the others): a stage gets its searches' weighted share of what
is left, and what it leaves goes to the next. κ_relax multiplies every term of k_relax,
and on ur5 its search falls from the product (459) to 6.7 in 100 s, most of it in the
last 15 s; an even share (75 s of 600 s) left the product."""
INF_WEIGHT = 2.0
"""Within its stage, a search of an inf (σ, σ_c) is served in proportion to this weight
(the others to 1, :func:`need`): its bound enters every threshold as 1/σ and floors
κ_relax's and ‖w‖'s searches, and it falls off a cliff at the end (every cell must be
fine; ur5's stays at 62 % from 16 000 to 21 000 cells, then reaches 5 % at 26 600), so
the recent-rate rule does not see it coming. On ur5 it needs 26 s of its own to reach
5 %; with an even share of 120 s it had 15 s and stayed at 62 %. It does not weigh in
the stages' budgets: counted there too, it gave the first stage's velocity searches 20 s
more of a 600 s proof, taken from ‖w‖'s (50 s instead of 65: ‖w‖ 10 490 instead of
8 464, k_relax 4.2e6 instead of 3.4e6)."""


def prove_constants(problem: Problem, *, gap: float = 0.05, seconds: float | None = None,
                    cells: int | None = None, workers: int | None = None,
                    scheduler: Any = None, progress: ProgressFn | None = None,
                    blocks: bool = True) -> ProofSet:
    """Sound bounds of the M-family constants over the region and the uncertainty set.

    Args:
        problem: The resolved spec and robot.
        gap: Target relative gap between proven bound and attained value, per search.
        seconds: Wall-time budget for all searches together (s); None for none.
        cells: Cell budget for all searches together; None for none.
        workers: Local worker processes (default: the usable cores).
        scheduler: A Dask scheduler address or ``distributed.Client`` (then no local
            workers); None for local.
        progress: Optional callback after every slice of a search.
        blocks: Split block-diagonal searches into their blocks
            (:mod:`rctcert.prove.blocks`); False only to measure what that gains.

    """
    start = time.perf_counter()
    models = Models(problem)
    searches = plan(models, blocks=blocks)
    groups = search_groups(searches)  # a search, or its blocks (rctcert.prove.blocks)
    done: dict[str, Search] = {}
    late = [g for g in LATE if g in groups]
    stages = [[g for g in groups if g not in late]] + [[g] for g in late]
    weight = {g: WEIGHTS.get(g, 1.0) for g in groups}  # of the stages' budgets
    serve = {g: INF_WEIGHT if searches[keys[0]].quantity == LAMBDA_MIN else weight[g]
             for g, keys in groups.items()}  # within a stage
    where = ""
    spent_cells = 0
    ceilings: dict[str, float] = {}
    for stage in stages:
        if stage is not stages[0]:
            searches = with_floors(searches, done)  # σ's and σ_c's from the first stage
            if RELAX_KEY in stage:  # what the product bound already gives, for the schedule
                product = derive(problem, models, done, gap)["kappa_relax"].bound
                ceilings[RELAX_KEY] = product / models.f_up
        # What the stages after this one get, at the least: their weighted share.
        left = sum(weight[g] for g, keys in groups.items() if keys[0] not in done)
        keep = (left - sum(weight[g] for g in stage)) / left
        budget = Budget(
            seconds=None if seconds is None
            else (seconds - (time.perf_counter() - start)) * (1 - keep),
            cells=None if cells is None else max(1, int((cells - spent_cells) * (1 - keep))))
        keys = [k for g in stage for k in groups[g]]
        families = {k: build_family(searches[k].specs) for k in keys}
        with Evaluator(families, workers=workers, scheduler=scheduler) as ev:
            where = ev.where
            runs: dict[str, BranchAndBound | Blocks] = {}
            for g in stage:
                one = [BranchAndBound(families[k], *searches[k].box(problem.q_min, problem.q_max),
                                      searches[k].quantity, gap=gap, mapper=ev.mapper(k),
                                      ceiling=ceilings.get(g) if groups[g] == [g] else None)
                       for k in groups[g]]
                runs[g] = (one[0] if groups[g] == [g] else
                           Blocks(one, ceiling=ceilings.get(g), rss=g == W_KEY))
            schedule(runs, budget, by_time=seconds is not None, progress=progress,
                     weights=serve, release=stage is not stages[-1])
        for g in stage:
            run = runs[g]
            results = run.results() if isinstance(run, Blocks) else [run.result()]
            for k, result in zip(groups[g], results, strict=True):
                s = searches[k]
                done[k] = dataclasses.replace(s, proof=result)
            spent_cells += run.cells
    return ProofSet(constants=derive(problem, models, done, gap), searches=done,
                    meta=_meta(problem, models, gap, where))


def need(run: BranchAndBound | Blocks, *, by_time: bool, weight: float = 1.0) -> tuple[int, float]:
    """How much a search needs the next slice; the scheduler takes the max.

    * ``(2, −spent/weight)`` while its bound leaves the constant unbounded (an inf at or
      below 0, a gap that is not finite even under its ceiling);
    * ``(1, −eta)`` while it is about to finish: at the rate at which log(1 + gap) fell
      over its last :data:`WINDOW` of its time, it reaches its target within
      :data:`FINISH` of the time it has had (:func:`eta`);
    * otherwise ``(0, −spent/weight)``: the least served for its weight first.

    ``spent`` and ``eta`` are in its own seconds (``by_time``) or cells.
    """
    spent = max(run.seconds if by_time else float(run.cells), 1e-9)
    if not np.isfinite(run.gap) or (run.quantity == LAMBDA_MIN and run.upper >= 0):
        return 2, -spent / weight
    left = eta(run, by_time=by_time)
    if left <= FINISH * spent:
        return 1, -left
    return 0, -spent / weight


WINDOW = 0.25
"""Share of a search's own time over which its recent rate of progress is measured."""


def eta(run: BranchAndBound | Blocks, *, by_time: bool) -> float:
    """Own seconds (or cells) to the gap target at the recent rate (inf if not falling)."""
    rows = run.history
    if len(rows) < 2:
        return np.inf
    column = 0 if by_time else 3
    now = rows[-1][column]
    recent = [r for r in rows if r[column] >= now * (1 - WINDOW)]
    first = recent[0] if len(recent) > 1 else rows[max(0, len(rows) - 2)]

    def log_gap(row: tuple[float, float, float, int]) -> float:
        gap = run.gap_of(row[1], row[2])
        return math.log1p(gap) if gap > -1 else -np.inf

    fall = log_gap(first) - log_gap(rows[-1])
    span = now - first[column]
    left = log_gap(rows[-1]) - math.log1p(run.target)
    if not (fall > 0 and span > 0 and np.isfinite(fall)):
        return np.inf
    return left / (fall / span)


@dataclass(frozen=True)
class Budget:
    """What a stage of searches may spend together (None: no limit).

    Attributes:
        seconds: Wall time from the stage's start (s).
        cells: Cells evaluated by its searches, their roots included.

    """

    seconds: float | None
    cells: int | None


def schedule(runs: Mapping[str, BranchAndBound | Blocks], budget: Budget, *, by_time: bool,
              progress: ProgressFn | None = None,
              weights: Mapping[str, float] | None = None, release: bool = False) -> None:
    """Run the searches of a stage in slices, each slice to the one that needs it most.

    A search whose bound leaves a constant unbounded (an inf at or below 0, which makes
    1/σ and every threshold built on it infinite; a gap not finite even under its
    ceiling) goes first, the least served of them first. Then a search about to reach its
    target at its recent rate (:func:`need`), so that it finishes and leaves the rest
    to the others; otherwise the least served one for its weight (``weights``, 1 by
    default): the open searches share the time in proportion to their weights, and what
    a finished one leaves goes to all the others. Two rules measured
    against it on ur5 (8 searches): the largest gap first (time in proportion to
    log(1 + gap)) left σ at 14 % and ‖M‖ at 7.5 % after 600 s, with 202 s on ‖ΔC‖ at
    56 %; the soonest to finish first, with a floor of half an even share, left ‖M_c‖ on
    its early plateau (86 % after 120 s). Time is the searches' own seconds with a time
    budget, cells otherwise (so that a cell budget gives the same proof on any machine).
    Ties go to the plan's order.

    ``release``: a search that closes gives back what it has not used of its share (its
    weight's part of each budget, its own seconds or cells) instead of
    leaving it to the open ones: the stage ends that much sooner, and the stages after it
    (κ_relax's and ‖w‖'s, which most thresholds rest on) start with it.
    """
    start = time.perf_counter()
    order = list(runs)
    total = sum((weights or {}).get(k, 1.0) for k in order)

    def returned(limit: float, cells: bool) -> float:
        """What the closed searches left of their shares of ``limit`` (seconds or cells)."""
        if not release:
            return 0.0
        return sum(max(0.0, limit * (weights or {}).get(k, 1.0) / total
                       - (float(runs[k].cells) if cells else runs[k].seconds))
                   for k in order if not runs[k].open)

    def used() -> float:
        if budget.seconds is not None:
            return time.perf_counter() - start
        return float(sum(r.cells for r in runs.values()))

    limit = budget.seconds if budget.seconds is not None else budget.cells
    while True:
        live = [k for k in order if runs[k].open]
        if not live or (budget.seconds is not None
                        and used() >= budget.seconds - returned(budget.seconds, False)) or (
                budget.cells is not None and sum(r.cells for r in runs.values())
                >= budget.cells - returned(budget.cells, True)):
            return
        key = max(live, key=lambda k: (*need(runs[k], by_time=by_time,
                                             weight=weights.get(k, 1.0) if weights else 1.0),
                                        -order.index(k)))
        runs[key].run(batches=SLICE_BATCHES)
        if progress is not None:
            closed = sum(not r.open for r in runs.values())
            progress(key, runs[key].gap, used() if limit is not None else closed,
                     limit if limit is not None else len(runs))


def _meta(problem: Problem, models: Models, gap: float, where: str) -> dict[str, Any]:
    u = problem.spec.uncertainty
    return {
        "urdf_sha256": problem.robot.urdf.sha256, "joints": list(problem.joint_names),
        "q_min": problem.q_min.tolist(), "q_max": problem.q_max.tolist(),
        "mass_scale": float(u.mass_scale), "payload_mass": [models.m_lo, models.m_hi],
        "payload_offset": float(u.payload_offset), "payload_frame": problem.robot.payload_frame,
        "payload_positions": models.positions.tolist(), "m_plus": models.m_plus,
        "controller_coriolis": problem.spec.controller.coriolis,
        "qdot_max": problem.qdot_max.tolist(),
        "armature": np.asarray(problem.robot.model.armature, dtype=float).tolist(),
        "m_minus": models.m_minus, "controller_inertia": problem.spec.controller.inertia,
        "gap_target": gap, "evaluated_on": where,
    }


def _const(name: str, kind: str, bound: float, attained: float, at: np.ndarray | None,
           problem: Problem, rests: list[Search], basis: str, factor: float = 1.0
           ) -> ConstantProof:
    ok = all(s.result.status == PROVEN for s in rests)
    g = (abs(bound - attained) / abs(attained) if attained != 0 else
         (0.0 if bound == 0 else np.inf))
    history = tuple((t, factor * b, factor * a, c) for s in rests[:1]
                    for t, b, a, c in s.result.history)
    floors = [sp.floor for s in rests for sp in s.specs
              if isinstance(sp, MatrixSpec) and np.isfinite(sp.floor)]
    if floors and kind == "inf":
        basis += (f" Every cell's bound on that λmin is at least the structural floor "
                  f"{min(floors):.6g} kg·m²: A(q) − floor·I ⪰ 0 at every q, from the drives' "
                  "armature on the diagonal and every body's spatial inertia positive "
                  "semi-definite (rctcert.prove.model.structural_floor).")
    halved = [s.result for s in rests if s.result.symmetry]
    if halved:
        basis += (f" Symmetries proven from the graph cut the searched box "
                  f"{'/'.join(str(2 ** len(r.symmetry)) for r in halved)}× "
                  f"(rctcert.prove.symmetry); their defect, at most "
                  f"{max(r.defect for r in halved):.2g}, is in the bound.")
    split = [s for s in rests if s.parts]
    if split:
        names = problem.joint_names
        basis += (" The graphs prove the matrices block-diagonal over independent branches "
                  "of the tree, each block a function of its own joints (" + "; ".join(
                      ", ".join(names[j] for j in p.block or ()) for p in split[0].parts)
                  + "): each block is searched over its own box, " + (
                      "and w = M⁻¹r is stacked (each block's torques from its own joints, "
                      "accelerations and parameters, each with the whole disturbance "
                      "ball), so the bound is the root of the sum of the blocks' squared "
                      "bounds, rounded up" if split[0].key == W_KEY else
                      "the bound is the worst block's") + " (rctcert.prove.blocks).")
    return ConstantProof(
        name=name, kind=kind, status=ProofStatus.PROVEN if ok else ProofStatus.BUDGET,
        bound=float(bound), attained=float(attained),
        at={} if at is None else dict(zip(problem.joint_names, map(float, at), strict=True)),
        gap=float(g), cells=sum(s.result.cells for s in rests),
        seconds=sum(s.result.seconds for s in rests), history=history, basis=basis,
        searches=tuple(p.key for s in rests for p in (s.parts or (s,))))


def _rests(problem: Problem, done: Mapping[str, Search], of: tuple[ConstantProof, ...]
           ) -> list[Search]:
    """The searches (joined where in blocks) the constants ``of`` rest on, in order."""
    keys = dict.fromkeys(group_of(k) for c in of for k in c.searches)
    return [view(done, k, problem.q_min) for k in keys]


def _inv(c: ConstantProof, name: str) -> ConstantProof:
    """1/σ rounded up; unbounded (inf) when the proven σ is not positive."""
    bound = scale_up(1.0, 1.0 / c.bound) if c.bound > 0 else np.inf
    return ConstantProof(
        name=name, kind="sup", status=c.status if c.bound > 0 else ProofStatus.BUDGET,
        bound=bound, attained=1.0 / c.attained, at=c.at,
        gap=abs(bound * c.attained - 1.0), cells=c.cells, seconds=c.seconds,
        history=tuple((t, 1 / b if b > 0 else np.inf, 1 / a, n) for t, b, a, n in c.history),
        basis=f"1/{c.name} of the proven {c.name}, rounded up.", searches=c.searches)


def derive(problem: Problem, models: Models, done: dict[str, Search], gap: float
           ) -> dict[str, ConstantProof]:
    """Every constant from the finished searches (see the module docstring)."""
    f_up, f_down = models.f_up, models.f_down
    out: dict[str, ConstantProof] = {}
    q0 = problem.q_min
    up_key = "upper_max" if has(done, "upper_max") else "nominal_max"
    s = view(done, up_key, q0)
    out["M_max"] = _const(
        "M_max", "sup", scale_up(f_up, s.result.bound), f_up * s.result.attained, s.result.at,
        problem, [s], "B&B over q-cells of sup λmax(M_nom" + (" + m⁺M_p(c)) over the payload "
        "cube's corners" if up_key == "upper_max" else ")") + ", times 1 + x (all-upper "
        "vertex: M is Loewner-increasing in the scales and the payload mass).", f_up)
    low_key = "lower_min" if has(done, "lower_min") else "nominal_min"
    s = view(done, low_key, q0)
    out["sigma"] = _const(
        "sigma", "inf", _scale_down(f_down, s.result.bound), f_down * s.result.attained,
        s.result.at, problem, [s], "B&B over q-cells of inf λmin(M_nom" + (" + m⁻M_p)" if
        low_key == "lower_min" else ")") + ", times 1 − x (all-lower vertex; the payload "
        + ("at its lower mass)." if low_key == "lower_min" else "dropped: it only adds "
           "inertia)."), f_down)
    out["Minv_max"] = _inv(out["sigma"], "Minv_max")
    inertia = problem.spec.controller.inertia
    if inertia == "constant":
        mc = models.constant()
        lo, hi = float(lambda_min_point(mc)), float(-lambda_min_point(-mc))
        ev = np.linalg.eigvalsh(mc)
        basis = "Constant M_c: certified eigenvalues of the point matrix (Cholesky bound)."
        out["Mc_max"] = _point("Mc_max", "sup", hi, float(ev[-1]), basis)
        out["sigma_c"] = _point("sigma_c", "inf", lo, float(ev[0]), basis)
    else:
        word = "M_nom" if inertia == "nominal" else "diag M_nom"
        for name, key, kind in (("Mc_max", "controller_max", "sup"),
                                ("sigma_c", "controller_min", "inf")):
            s = view(done, key if has(done, key) else key.replace("controller", "nominal"), q0)
            what = "sup λmax" if kind == "sup" else "inf λmin"
            out[name] = _const(name, kind, s.result.bound, s.result.attained, s.result.at,
                               problem, [s], f"B&B over q-cells of {what}({word}).")
    out["Mcinv_max"] = _inv(out["sigma_c"], "Mcinv_max")
    out["kappa_life"] = _ratio(problem, models, done, out)
    out["kappa_relax"] = _relax(problem, models, done, out)
    out.update(_derive_velocity(problem, models, done))
    if has(done, W_KEY):
        s = view(done, W_KEY, q0)
        out["w_max"] = _const(
            "w_max", "sup", s.result.bound, s.result.attained, s.result.at, problem, [s],
            W_BASIS)
    return out


W_BASIS = (
    "B&B over q-cells of the smallest of three sound forms of ‖w‖, every factor bounded on "
    "the same cell: the norm inequality (A + D‖q̇_d‖ + B + φ)/σ; the energy form "
    "λ^-½(A_P + λ^-½D‖q̇_d‖ + B_P + F_P + λ^-½d)/(1 − x) (‖·‖_P the energy norm of the "
    "all-lower vertex P, λ = λmin P, certified per cell through a float congruence T and "
    "μ ≤ λmin(T P Tᵀ)); and the Neumann split around the cell's reference R = s T⁻¹T⁻ᵀ, "
    "(sup‖TᵀT r‖ + η‖T‖ sup‖T r‖)/s with η from (1 − x)μ and (1 + x)ν, ν ≥ λmax(T U Tᵀ) "
    "for the all-upper vertex U; σ = (1 − x) λmin P (Taylor model, exact corners); A, B the "
    "triangle bounds over the parameter box of ‖ΔM q̈_d‖ (every q̈_d vertex) and ‖Δg‖ "
    "(body-frame gravity), D the triangle bound of sup‖ΔC‖ over the velocity box (dC_max's "
    "function), φ and F_P friction (F_P over the friction box's vertices), d the "
    "disturbance bound; vectors enclosed by the mean-value form ∩ the interval hull. "
    "Attained: the smallest of the three forms at a real q (the split with R from P(q)), "
    "itself an upper bound of ‖w‖ there.")


def _scale_down(f: float, v: float) -> float:
    """A lower bound of (1 − x)·λ for λ ≥ v, f ≤ 1 − x: f·v rounded down, or v if v ≤ 0."""
    return scale_down(f, v) if v > 0 else v


def _point(name: str, kind: str, bound: float, value: float, basis: str) -> ConstantProof:
    gap = abs(bound - value) / abs(value) if value != 0 else (0.0 if bound == 0 else np.inf)
    return ConstantProof(name=name, kind=kind, status=ProofStatus.PROVEN, bound=bound,
                         attained=value, at={}, gap=gap, cells=0,
                         seconds=0.0, history=(), basis=basis, searches=())


def _eig_at(models: Models, q: np.ndarray) -> tuple[float, float, float]:
    """At q (floating point): λmax of the all-upper M, λmin of M_c, λmax(M_c⁻¹ M_up)."""
    fn = ca.Function("rct_at", [models.q], [*models.upper()])
    ups = [np.asarray(m.full()) for m in (fn(q) if len(models.upper()) > 1 else [fn(q)])]
    mc_expr = models.controller()
    mc = (models.constant() if mc_expr is None
          else np.asarray(ca.Function("rct_mc", [models.q], [mc_expr])(q).full()))
    lam = max(float(np.linalg.eigvalsh(u)[-1]) for u in ups) * (1 + models.x)
    low = np.linalg.cholesky(mc)
    rel = max(float(np.linalg.eigvalsh(np.linalg.solve(low, np.linalg.solve(low, u).T))[-1])
              for u in ups) * (1 + models.x)
    return lam, float(np.linalg.eigvalsh(mc)[0]), rel


def _points(problem: Problem, out: dict[str, ConstantProof], names: tuple[str, ...]
            ) -> list[np.ndarray]:
    pts = [out[n].at for n in names if out[n].at]
    return [np.array([p[j] for j in problem.joint_names]) for p in pts] or [problem.q_centre]


def _ratio(problem: Problem, models: Models, done: dict[str, Search],
           out: dict[str, ConstantProof]) -> ConstantProof:
    m, sc = out["M_max"], out["sigma_c"]
    bound = scale_up(1.0, m.bound / sc.bound) if sc.bound > 0 else np.inf
    rests = _rests(problem, done, (m, sc))
    cands = [(lam / low, q) for q in _points(problem, out, ("M_max", "sigma_c"))
             for lam, low, _ in [_eig_at(models, q)]]
    attained, at = max(cands, key=lambda t: t[0])
    return _const("kappa_life", "sup", bound, attained, at, problem, rests,
                  "Ratio of two proven bounds, M_max / sigma_c rounded up (sound; loose where "
                  "the sup of ‖M‖ and the inf of σ_c lie at different q); attained: "
                  "‖M‖/σ_c at one of their attaining configurations.")


def _relax(problem: Problem, models: Models, done: dict[str, Search],
           out: dict[str, ConstantProof]) -> ConstantProof:
    inertia = problem.spec.controller.inertia
    if inertia == "nominal" and models.m_plus == 0:
        return _point("kappa_relax", "sup", models.f_up, 1.0 + models.x,
                      "Nominal controller, no payload: M = Σ s_k M_k ⪯ (1 + x) M_c exactly, "
                      "with equality at the all-upper vertex (no search).")
    m, mi = out["M_max"], out["Mcinv_max"]
    rests = _rests(problem, done, (m, mi))
    cands = [(rel, q) for q in _points(problem, out, ("M_max", "sigma_c"))
             for _, _, rel in [_eig_at(models, q)]]
    attained, at = max(cands, key=lambda t: t[0])
    product = _const("kappa_relax", "sup", scale_up(1.0, m.bound * mi.bound), attained, at,
                     problem, rests, "Product of proven bounds M_max · Mcinv_max (sound, "
                     "loose: λmax(M_c^-½ M M_c^-½) ≤ ‖M‖ ‖M_c⁻¹‖); attained: its value at "
                     "M_max's or sigma_c's configuration.")
    if not has(done, RELAX_KEY):
        return product
    s = view(done, RELAX_KEY, problem.q_min)
    how = ("B&B over q-cells of sup λmax(M_c⁻¹ M_up) (similar to M_c^-½ M_up M_c^-½), "
           "M_up = M_nom + m⁺M_p per payload corner: per cell the smallest t certified "
           "with t M_c − M_up ⪰ 0 at every vertex combination of the lifted "
           "trigonometric features (multi-affine in them, λ_min concave per joint), "
           "M_c certified positive definite there; times 1 + x."
           if models.pencil is not None else
           "B&B over q-cells of sup λmax(L⁻¹ M L⁻ᵀ), L Lᵀ = M_c(q) in SX (similar to "
           "M_c^-½ M M_c^-½), per payload corner, times 1 + x.")
    searched = _const("kappa_relax", "sup", scale_up(models.f_up, s.result.bound),
                      models.f_up * s.result.attained, s.result.at, problem, [s], how,
                      models.f_up)
    if searched.bound <= product.bound:
        return searched
    best = max((searched, product), key=lambda c: c.attained)  # values at real points
    return dataclasses.replace(
        product, attained=best.attained, at=best.at,
        gap=abs(product.bound - best.attained) / abs(best.attained),
        basis=f"{product.basis} Smaller than the bound its own search reached "
              f"({searched.bound:.6g}: {how})")


def _derive_velocity(problem: Problem, models: Models, done: Mapping[str, Search]
                     ) -> dict[str, ConstantProof]:
    """Cc_max, Mcdot_max and dC_max from their finished searches, or 0 where they vanish."""
    c = problem.spec.controller
    out: dict[str, ConstantProof] = {}
    zero: dict[str, str] = {}
    if c.coriolis != "nominal":
        zero["Cc_max"] = "No Coriolis compensation (coriolis = none): C_c = 0 exactly."
    if c.inertia == "constant":
        zero["Mcdot_max"] = "Constant M_c: Ṁ_c = 0 exactly."
    if dc_provable(models) and not dc_terms(models):
        zero["dC_max"] = ("Nominal C_c and no inertia or payload uncertainty: ΔC = 0 "
                          "exactly.")
    for name, why in zero.items():
        out[name] = _point(name, "sup", 0.0, 0.0, why)
    what: dict[str, tuple[str, Any]] = {
        "Cc_max": (CC_KEY, "sup over q-cells of max over the velocity vertices of ‖C_c‖ "
                   "(Christoffel matrix of the nominal M)"),
        "Mcdot_max": (MCDOT_KEY, "sup over q-cells of max over the velocity vertices of "
                      f"‖Ṁ_c‖ ({c.inertia} M_c)"),
        "dC_max": (DC_KEY, "sup over q-cells of max over the velocity vertices of the "
                   "triangle bound of ‖C − C_c‖ over the parameter box (x Σ_k ‖C_k‖ + "
                   "payload term; its attained value is that bound at a real q, not a "
                   "value of ‖ΔC‖)"),
    }
    for name, (key, text) in what.items():
        if has(done, key):
            s = view(done, key, problem.q_min)
            out[name] = _const(name, "sup", s.result.bound, s.result.attained, s.result.at,
                               problem, [s], f"B&B of {text}; per cell ‖mid‖ + ‖rad‖ of "
                               "interval enclosures of ∂M (mean-value form ∩ hull).")
    return out
