"""``w_max`` refined over q by a batched pattern search on the engine's own value.

The engine's ‖w‖ bound per configuration is the smaller of the Neumann split
(:mod:`rctcert.bounds.residual`: Cholesky factors, generalised eigenvalues, a choice of
reference and vertex maxima) and the norm inequality. The NLP of :mod:`rctcert.refine.problems`
writes only the norm inequality smoothly; maximising that would refine a different
quantity. So ``w_max`` is refined here by a derivative-free compass search over q on
:meth:`~rctcert.bounds.BoundEngine.evaluate` itself: from each start, the 2n points
``q ± h e_i`` (clipped to the region) of every start are evaluated in one batch; a start
moves to its best point when that is worse than where it stands, else its step h halves,
until h is below :data:`MIN_STEP` of the joint range or ``max_iter`` batches are spent.
Every value is the engine's at an actual configuration of the region, so the result is a
valid worst-case estimate, and the refined value is never below the sampled one.

Cost (issue 13). Each batch asks the engine for ``w_max`` only (``evaluate(need=...)``:
κ_relax, ‖C_c‖ and ‖Ṁ_c‖ are skipped) and evaluates each distinct candidate once. The
search also stops before a batch that would take its work past :data:`BUDGET`
eigenproblems (configurations times
:meth:`~rctcert.bounds.BoundEngine.eigenproblems_per_configuration`), so its cost is capped
on long chains; the status then says so. A search stopped at its budget is still the
engine's sound per-configuration value at the configurations it tried: a valid sampled
lower estimate of the sup, like every refined value.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from rctcert.bounds.constants import Bound
from rctcert.bounds.engine import BoundEngine

FIRST_STEP = 0.05
"""Initial step, as a fraction of each joint's range."""
MIN_STEP = 1e-3
"""Smallest step, as a fraction of each joint's range."""
STATUS = "pattern search on the engine's value"
BUDGET = 2_000_000
"""Eigenproblems one ‖w‖ search may cost. Chosen so that it never binds at the default 50
batches on the shipped robots (panda, the largest: 4 starts × 14 candidates × 50 batches ×
710 eigenproblems = 1.99·10⁶), and binds on bench_dof.py's chains from 8 joints (12: 7742 per
configuration, so 258 configurations, two batches of 96)."""
BUDGET_NOTE = "stopped at its work budget"
BUDGET_BASIS = ("The search stopped at its work budget (eigenproblems, scaled by the "
                "engine's cost per configuration; rctcert.refine.direct) before its steps "
                "converged: the value is still the engine's sound per-configuration value at "
                "the configurations tried, a sampled lower estimate of the sup over q.")
"""Appended to the refinement's basis (``refined_by``) when a search stopped at its budget."""


def affordable(engine: BoundEngine, spent: int, batch: int, budget: float) -> bool:
    """Whether ``batch`` more configurations keep ``spent + batch`` within ``budget``."""
    return (spent + batch) * engine.eigenproblems_per_configuration() <= budget


def evaluate_unique(engine: BoundEngine, cand: np.ndarray, need: tuple[str, ...]
                    ) -> dict[str, np.ndarray]:
    """``engine.evaluate(cand, need).values[k]`` for k in ``need``, each distinct row once.

    Starts that coincide (the same best sample for two products) propose the same
    candidates; they are evaluated once and the values copied back (the engine's value at
    a configuration does not depend on the rest of its batch). The rows go to the engine
    in chunks of :meth:`~rctcert.bounds.BoundEngine.chunk_size`, so a search's memory is
    bounded as the sampling's is (a 12-joint products batch is 768 configurations).
    """
    uniq, inverse = np.unique(cand, axis=0, return_inverse=True)
    size = engine.chunk_size()
    parts = [engine.evaluate(uniq[lo:lo + size], need=need).values
             for lo in range(0, len(uniq), size)]
    return {k: np.concatenate([np.asarray(v[k]) for v in parts])[inverse.reshape(-1)]
            for k in need}


Objective = Callable[[np.ndarray, np.ndarray], np.ndarray]
"""``objective(candidates (L, 2n, n), live (L,)) -> values (L, 2n)`` for
:func:`pattern_search`."""


def pattern_search(engine: BoundEngine, starts: np.ndarray, values: np.ndarray,
                   max_iter: int, budget: float | None = None,
                   objective: Objective | None = None
                   ) -> tuple[np.ndarray, np.ndarray, int, bool]:
    """Locally maximise an objective from ``starts`` (S, n) with ``values`` (S,).

    A compass search: each live start tries ``±step·span`` along every joint, moves to the
    best candidate when it improves, else halves its step; all live starts' candidates are
    evaluated in one batch.

    Args:
        engine: The bound engine (its region, and its cost per configuration for the
            budget).
        starts: ``(S, n)`` start configurations.
        values: ``(S,)`` the objective at the starts.
        max_iter: Most batches.
        budget: Eigenproblems the search may cost (default :data:`BUDGET`).
        objective: ``objective(candidates, live)`` gives the values ``(L, 2n)`` of the
            candidates ``(L, 2n, n)`` of the live starts ``live`` (indices into ``starts``);
            default: the engine's ``w_max``.

    Returns:
        The best configuration and value of each start, the batches evaluated, and whether
        the search stopped at ``budget`` (eigenproblems; default :data:`BUDGET`) with
        starts still live.

    """
    budget = BUDGET if budget is None else budget
    if objective is None:
        def objective(cand: np.ndarray, live: np.ndarray) -> np.ndarray:
            flat = cand.reshape(-1, cand.shape[-1])
            return evaluate_unique(engine, flat, ("w_max",))["w_max"].reshape(cand.shape[:2])
    p = engine.p
    span = p.q_max - p.q_min
    q, val = starts.copy(), values.astype(float).copy()
    step = np.full(len(q), FIRST_STEP)
    n = q.shape[1]
    dirs = np.vstack([np.eye(n), -np.eye(n)])
    batches = spent = 0
    for _ in range(max_iter):
        live = np.flatnonzero(step >= MIN_STEP)
        if not len(live):
            break
        if not affordable(engine, spent, 2 * n * len(live), budget):
            return q, val, batches, True
        cand = q[live, None, :] + step[live, None, None] * dirs[None] * span
        cand = np.clip(cand, p.q_min, p.q_max)
        got = objective(cand, live)
        batches += 1
        spent += cand.shape[0] * cand.shape[1]
        best = got.argmax(axis=1)
        top = got[np.arange(len(live)), best]
        for j, i in enumerate(live):
            if top[j] > val[i]:
                q[i], val[i] = cand[j, best[j]], top[j]
            else:
                step[i] *= 0.5
    return q, val, batches, False


def refine_w(engine: BoundEngine, bound: Bound, qs: np.ndarray, idx: np.ndarray,
             max_iter: int) -> tuple[float, np.ndarray, int, float, bool]:
    """The search from the samples ``idx``: (best value, its q, batches, seconds, capped)."""
    t0 = time.perf_counter()
    starts = qs[idx]
    q, val, batches, capped = pattern_search(engine, starts, bound.per_sample[idx], max_iter)
    i = int(np.argmax(val))
    return float(val[i]), q[i], batches, time.perf_counter() - t0, capped
