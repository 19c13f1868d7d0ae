"""Where to start, and refining every constant from its best spread-out samples."""

from __future__ import annotations

import multiprocessing
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from rctcert.bounds.constants import CONSTANT_BY_NAME, CONSTANTS, PRODUCT_BY_NAME, PRODUCTS, Bound
from rctcert.bounds.engine import BoundEngine, default_workers, w_split, w_split_rows, w_terms
from rctcert.refine.direct import BUDGET_BASIS, BUDGET_NOTE, STATUS, refine_w
from rctcert.refine.nlp import _NLP, MAX_ITER, RESOLVE_GAIN, _warm_start
from rctcert.refine.problems import _WITNESS_OF, _cache, _Problem, _problem
from rctcert.refine.products import refine_products, search_groups
from rctcert.refine.result import DERIVED, REFINED_BY, Refinement
from rctcert.ties import worst_first


# ------------------------------------------------------------------------------------------
# Starts
# ------------------------------------------------------------------------------------------
def spread_starts(per_sample: np.ndarray, qs: np.ndarray, q_min: np.ndarray,
                  q_max: np.ndarray, kind: str, count: int, *, min_distance: float = 0.2
                  ) -> np.ndarray:
    """Indices of up to ``count`` good, spread-out samples.

    Greedy: the worst sample first, then, in order of badness, every sample farther than
    ``min_distance`` times the box diagonal (in coordinates normalised to [0, 1] per
    joint) from all chosen ones. If fewer qualify, the list is shorter.
    """
    order = worst_first(per_sample, largest=kind == "sup")
    unit = (qs - q_min) / (q_max - q_min)
    limit = min_distance * np.sqrt(qs.shape[1])
    chosen: list[int] = []
    for i in order:
        if not chosen or np.min(np.linalg.norm(unit[chosen] - unit[i], axis=1)) > limit:
            chosen.append(int(i))
            if len(chosen) == count:
                break
    return np.array(chosen, dtype=int)


# ------------------------------------------------------------------------------------------
# The driver
# ------------------------------------------------------------------------------------------
def _witness_row(chunk: Any, name: str, row: int) -> dict[str, int]:
    src = _WITNESS_OF.get(name, name)
    return {k: int(v[row]) for k, v in chunk.witness.get(src, {}).items()}


def _at(engine: BoundEngine, bound: Bound, q: np.ndarray, wit: Mapping[str, int]
        ) -> dict[str, Any]:
    """``Bound.at`` at configuration q.

    The vertex fields that depend on q are recomputed; the fixed ones (mass scale, payload
    mass) are kept from the sampled bound.
    """
    name = bound.name
    names = engine.p.joint_names
    at: dict[str, Any] = {k: v for k, v in bound.at.to_dict().items()
                          if k not in ("sample", "q", "qdot", "payload_offset")}
    at["q"] = {j: float(v) for j, v in zip(names, q, strict=True)}
    if name in ("Cc_max", "Mcdot_max", "dC_max") and "qdot" in wit:
        v = engine.velocity.vertex(wit["qdot"])
        at["qdot"] = {j: float(x) for j, x in zip(names, v, strict=True)}
    if "payload_position" in wit and engine.has_payload and name != "w_max":
        at["payload_offset"] = engine.payload_positions[wit["payload_position"]].tolist()
    return at


def _worse(kind: str, a: float, b: float) -> bool:
    """Whether a is worse (sup: larger, inf: smaller) than b."""
    return a > b if kind == "sup" else a < b


def _solve(nlp: _NLP, q0: np.ndarray, p: np.ndarray, lo: np.ndarray, hi: np.ndarray,
           sense: float, scale: float = 1.0) -> tuple[np.ndarray | None, float | None, str]:
    """One IPOPT solve from q0: (clipped q*, the NLP's value there, IPOPT's status)."""
    n = len(q0)
    p = np.concatenate([p, [scale]])
    lbx = np.full(nlp.size, -np.inf)
    ubx = np.full(nlp.size, np.inf)
    lbx[:n] = np.where(nlp.free_q, lo, q0)
    ubx[:n] = np.where(nlp.free_q, hi, q0)
    try:
        x0 = _warm_start(nlp, q0, p, sense)
        res = nlp.solver(x0=x0, p=p, lbx=lbx, ubx=ubx, lbg=np.ones(nlp.n_g),
                         ubg=np.ones(nlp.n_g))
    except Exception as exc:  # any solver failure keeps the sampled value
        return None, None, f"failed: {type(exc).__name__}: {exc}".splitlines()[0][:200]
    status = str(nlp.solver.stats().get("return_status", "unknown"))
    x = np.array(res["x"]).reshape(-1)
    if not np.all(np.isfinite(x[:n])):
        return None, None, f"failed: {status} (non-finite point)"
    return np.clip(x[:n], lo, hi), sense * float(res["f"]) / scale, status


def _scale(value: float) -> float:
    return 1.0 / abs(value) if np.isfinite(value) and value != 0 else 1.0


@dataclass
class _Starts:
    """The starts of every constant, and the engine's values at all of them (one batch)."""

    idx: dict[str, np.ndarray]
    rows: dict[int, int]  # sample index -> row of ``chunk``
    chunk: Any


def _all_starts(engine: BoundEngine, bounds: Mapping[str, Bound], qs: np.ndarray,
                names: Sequence[str], starts: int | Mapping[str, int] | None) -> _Starts:
    p = engine.p
    idx = {n: spread_starts(bounds[n].per_sample, qs, p.q_min, p.q_max,
                            CONSTANT_BY_NAME[n].kind, _starts_for(starts, n)) for n in names}
    union = sorted({int(i) for v in idx.values() for i in v})
    chunk = engine.evaluate(qs[union]) if union else None
    return _Starts(idx, {i: r for r, i in enumerate(union)}, chunk)


def _refine_one(engine: BoundEngine, prob: _Problem, bound: Bound, qs: np.ndarray,
                pre: _Starts, rounds: int) -> Refinement:
    t0 = time.perf_counter()
    name, kind = prob.name, prob.kind
    p = engine.p
    idx = pre.idx[name]
    current = qs[idx].copy()
    wits = [_witness_row(pre.chunk, name, pre.rows[int(i)]) for i in idx]
    scales = [_scale(pre.chunk.values[name][pre.rows[int(i)]]) for i in idx]
    best_val, best_q, best_wit = None, None, None
    best_status, best_nlp = "", None
    details: dict[str, Any] = {}
    statuses = [""] * len(idx)
    active = list(range(len(idx)))
    for _ in range(rounds):
        solved: list[tuple[int, np.ndarray, float | None, tuple]] = []
        for i in active:
            params = prob.params(current[i], wits[i])
            q_star, f_star, status = _solve(prob.nlp, current[i], params, p.q_min, p.q_max,
                                            prob.sense, scales[i])
            statuses[i] = status
            if q_star is not None:
                solved.append((i, q_star, f_star, tuple(np.round(params, 12))))
        if not solved:
            break
        # Only this constant (and the one its witness comes from) is re-evaluated: the
        # same values as a full evaluation, at a fraction of its cost on long chains.
        check = engine.evaluate(np.array([s[1] for s in solved]),
                                need=(name, _WITNESS_OF.get(name, name)))
        vals = check.values[name]
        next_active = []
        for row, (i, q_star, f_star, key) in enumerate(solved):
            val = float(vals[row])
            if best_val is None or _worse(kind, val, best_val):
                best_val, best_q, best_status, best_nlp = val, q_star, statuses[i], f_star
                best_wit = _witness_row(check, name, row)
                details = _details(engine, check, name, row)
            wit = _witness_row(check, name, row)
            new_key = tuple(np.round(prob.params(q_star, wit), 12))
            gained = f_star is None or _worse(kind, val, f_star + RESOLVE_GAIN * abs(f_star) * (
                1 if kind == "sup" else -1))
            if new_key != key and gained:
                # The worst vertex moved and the engine's value there beats the NLP's by more
                # than RESOLVE_GAIN: solve again with the new vertex held fixed.
                current[i], wits[i], scales[i] = q_star, wit, _scale(val)
                next_active.append(i)
        active = next_active
        if not active:
            break
    sampled = float(bound.value)
    tried = len(idx)
    if best_val is None:
        status = next((s for s in statuses if s), "failed: no start")
        return Refinement(name, sampled, sampled, sampled, dict(bound.at.q), status, tried,
                          time.perf_counter() - t0, bound.at.to_dict(), None, tuple(statuses),
                          _sampled_details(engine, bound))
    assert best_q is not None and best_wit is not None
    refined_at = _at(engine, bound, best_q, best_wit)
    if _worse(kind, best_val, sampled):
        value, at = best_val, refined_at
    else:
        value, at, details = sampled, bound.at.to_dict(), _sampled_details(engine, bound)
    return Refinement(name, sampled, best_val, value, dict(at["q"]), best_status, tried,
                      time.perf_counter() - t0, at, best_nlp, tuple(statuses), details,
                      refined_at)


W_BATCHES = 50
"""Most batches of ‖w‖'s pattern search (:func:`rctcert.refine.direct.refine_w`)."""


def _refine_w(engine: BoundEngine, bound: Bound, qs: np.ndarray, pre: _Starts) -> Refinement:
    """``w_max`` by the pattern search of :mod:`rctcert.refine.direct` (same quantity)."""
    idx = pre.idx["w_max"]
    sampled = float(bound.value)
    best, q, batches, seconds, capped = refine_w(engine, bound, qs, idx, W_BATCHES)
    check = engine.evaluate(q[None, :])
    refined = float(check.values["w_max"][0])  # the engine's value at q (= best)
    refined_at = _at(engine, bound, q, {})
    status = f"{STATUS}: {batches} batches" + (f", {BUDGET_NOTE}" if capped else "")
    if refined > sampled:
        value, at, details = refined, refined_at, _details(engine, check, "w_max", 0)
    else:
        value, at, details = sampled, bound.at.to_dict(), _sampled_details(engine, bound)
    basis = f"{REFINED_BY['w_max']} {BUDGET_BASIS}" if capped else None
    return Refinement("w_max", sampled, refined, value, dict(at["q"]), status, len(idx),
                      seconds, at, None, (), details, refined_at, basis)


def _details(engine: BoundEngine, chunk: Any, name: str, row: int) -> dict[str, Any]:
    if name == "dC_max" and not (engine.params_exact and engine.dc_velocity_exact):
        return {"attained": float(chunk.values["_dC_attained"][row])}
    if name in ("Cc_max", "Mcdot_max") and not engine.velocity.exact(1):
        return {"attained": float(chunk.values[f"_{name}_attained"][row])}
    if name == "w_max":
        rows = w_split_rows(chunk.values["_w_norm"][row:row + 1],
                            chunk.values["_w_split"][row:row + 1])
        return {"w_terms": w_terms(chunk.values["_w_terms"][row]), "w_split": w_split(rows[0])}
    return {}


def _sampled_details(engine: BoundEngine, bound: Bound) -> dict[str, Any]:
    if bound.name in ("dC_max", "Cc_max", "Mcdot_max") and bound.attained is not None:
        return {"attained": bound.attained}
    if bound.name == "w_max":
        q = np.array(list(bound.at.q.values()))[None, :]
        return _details(engine, engine.evaluate(q), "w_max", 0)
    return {}


def _unrefined(bound: Bound, status: str, seconds: float = 0.0) -> Refinement:
    return Refinement(bound.name, bound.value, bound.value, bound.value, dict(bound.at.q),
                      status, 0, seconds, bound.at.to_dict(), None, (), {})


def _derived(engine: BoundEngine, name: str, bound: Bound, source: Refinement) -> Refinement:
    """``1/σ`` at the refined σ's configuration, re-evaluated by the engine."""
    t0 = time.perf_counter()
    sampled = float(bound.value)
    status = f"derived from {source.name}: {source.status}"
    if source.refined_q is None:
        return _unrefined(bound, status)
    q = np.array([source.refined_q[j] for j in engine.p.joint_names])
    refined = float(engine.evaluate(q[None, :]).values[name][0])
    refined_at = _at(engine, bound, q, {})
    if refined > sampled:
        value, at = refined, refined_at
    else:
        value, at = sampled, bound.at.to_dict()
    nlp = None if not source.nlp_value else 1.0 / source.nlp_value
    return Refinement(name, sampled, refined, value, dict(at["q"]), status,
                      source.starts_tried, time.perf_counter() - t0, at, nlp,
                      source.start_statuses, {}, refined_at)


STARTS: Mapping[str, int] = {
    "M_max": 4, "sigma": 4, "Mc_max": 4, "sigma_c": 4, "dC_max": 4, "w_max": 4,
    "kappa_life": 8, "kappa_relax": 8, "Cc_max": 8, "Mcdot_max": 8,
}
"""Default starts per constant. On ur5 and panda from 256 samples (8 seeds), four starts
reached the best value found for λmax/λmin of M and M_c, ‖ΔC‖ and ‖w‖, but missed the
global maximum of κ_relax, κ_life and ‖Ṁ_c‖ by up to 1 % in some seeds; eight did not."""

_COST_ORDER = ("w_max", "dC_max", "Mcdot_max", "Cc_max", "kappa_life", "kappa_relax",
               "sigma", "sigma_c", "M_max", "Mc_max")
"""Most expensive first, so that parallel workers finish together."""


def _starts_for(starts: int | Mapping[str, int] | None, name: str) -> int:
    if isinstance(starts, int):
        return starts
    table = dict(STARTS)
    table.update(starts or {})
    return int(table.get(name, 4))


_FAMILY = {"M_max": "eig", "sigma": "eig", "Mc_max": "eig", "sigma_c": "eig"}
"""Constants that share one NLP: a parallel task refines a whole family."""

_JOB: tuple[Any, ...] | None = None
"""(engine, bounds, qs, starts, max_iter, rounds) for forked workers (inherited at fork)."""


def _refine_named(engine: BoundEngine, bounds: Mapping[str, Bound], qs: np.ndarray,
                  names: Sequence[str], pre: _Starts, max_iter: int, rounds: int
                  ) -> list[Refinement]:
    if names[0] in PRODUCT_BY_NAME:  # one search over a group of pointwise products
        return list(refine_products(engine, bounds, qs, names=names).values())
    out = []
    cache = _cache(engine, max_iter)
    for name in names:
        t0 = time.perf_counter()
        bound = bounds[name]
        if name == "w_max":
            out.append(_refine_w(engine, bound, qs, pre))
            continue
        prob = _problem(engine, cache, name)
        if isinstance(prob, str):
            out.append(_unrefined(bound, prob, time.perf_counter() - t0))
            continue
        r = _refine_one(engine, prob, bound, qs, pre, rounds)
        out.append(replace(r, seconds=time.perf_counter() - t0))
    return out


def _refine_in_worker(names: tuple[str, ...]) -> list[Refinement]:
    assert _JOB is not None
    engine, bounds, qs, pre, max_iter, rounds = _JOB
    return _refine_named(engine, bounds, qs, names, pre, max_iter, rounds)


def refine(engine: BoundEngine, bounds: Mapping[str, Bound], qs: np.ndarray, *,
           starts: int | Mapping[str, int] | None = None, max_iter: int = MAX_ITER,
           rounds: int = 2, names: Sequence[str] | None = None,
           workers: int | None = None) -> dict[str, Refinement]:
    """Refine every q-dependent sampled bound by local NLPs from the best samples.

    Args:
        engine: The engine that computed ``bounds``.
        bounds: ``engine.run(qs)``: the sampled bounds, with ``per_sample`` in the order
            of ``qs``; with the pointwise products of
            :func:`~rctcert.bounds.products.product_bounds` among them, those are refined
            too, by their compass searches (one task per
            :func:`~rctcert.refine.products.search_groups` group, in the same pool).
        qs: The sampled configurations, ``(N, n)``.
        starts: NLP starts per constant (an int for all, or a mapping that overrides
            :data:`STARTS` by name): the best sample, then the best ones farther than a fifth
            of the region's (normalised) diagonal from those chosen.
        max_iter: IPOPT iteration limit per solve.
        rounds: Solves per start when the worst vertex moves (1: never re-solve).
        names: Constants to refine (default: every constant of ``bounds``). ``Minv_max``
            and ``Mcinv_max`` need ``sigma`` and ``sigma_c``, which are then refined too.
        workers: Processes to spread the constants over (default: the usable cores, as
            :func:`rctcert.bounds.default_workers`; ``RCTCERT_WORKERS`` overrides). With
            one, everything runs here and the NLPs stay cached on the engine for the next
            call; with more, each forked worker builds the NLPs it needs (the result does
            not depend on it).

    Returns:
        One :class:`Refinement` per constant of ``bounds`` (or of ``names``), in the order
        of :data:`rctcert.bounds.CONSTANTS`, then the products in that of
        :data:`~rctcert.bounds.constants.PRODUCTS`. ``refined`` is always the engine's own value
        at a configuration of the region; ``value`` is the worse of ``sampled`` and
        ``refined``.

    """
    global _JOB
    qs = np.asarray(qs, dtype=float)
    wanted = {c.name for c in CONSTANTS if c.name in bounds}
    if names is not None:
        unknown = set(names) - set(CONSTANT_BY_NAME)
        if unknown:
            raise KeyError(f"unknown constants {sorted(unknown)}")
        asked = set(names) | {DERIVED[n] for n in names if n in DERIVED}
        wanted &= asked
    todo = [n for n in _COST_ORDER if n in wanted]
    todo += [c.name for c in CONSTANTS if c.name in wanted and c.name not in todo
             and c.name not in DERIVED]
    tasks: list[tuple[str, ...]] = []
    for name in todo:  # most expensive first; a family goes to one worker
        family = _FAMILY.get(name)
        if family is None:
            tasks.append((name,))
        elif not any(_FAMILY.get(t[0]) == family for t in tasks):
            tasks.append(tuple(n for n in todo if _FAMILY.get(n) == family))
    groups = search_groups(n for n in bounds if n in PRODUCT_BY_NAME
                           and (names is None or n in names))
    tasks[1:1] = groups  # the products' searches: after the ‖w‖ search, the costliest task
    pre = _all_starts(engine, bounds, qs, todo, starts)
    workers = min(default_workers() if workers is None else workers, len(tasks))
    out: dict[str, Refinement] = {}
    if workers > 1 and "fork" in multiprocessing.get_all_start_methods():
        _JOB = (engine, bounds, qs, pre, max_iter, rounds)
        try:
            with multiprocessing.get_context("fork").Pool(workers) as pool:
                for part in pool.imap_unordered(_refine_in_worker, tasks):
                    out.update({r.name: r for r in part})
        finally:
            _JOB = None
    else:
        for task in tasks:
            out.update({r.name: r for r in _refine_named(engine, bounds, qs, task, pre,
                                                         max_iter, rounds)})
    for name, src in DERIVED.items():
        if name in wanted and (names is None or name in names):
            out[name] = _derived(engine, name, bounds[name], out[src])
    return {c.name: out[c.name] for c in (*CONSTANTS, *PRODUCTS) if c.name in out}
