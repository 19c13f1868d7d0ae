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
"""

from __future__ import annotations

import time

import numpy as np

from rctcert.bounds.constants import Bound
from rctcert.bounds.engine import BoundEngine

FIRST_STEP = 0.05
"""Initial step, as a fraction of each joint's range."""
MIN_STEP = 1e-3
"""Smallest step, as a fraction of each joint's range."""
STATUS = "pattern search on the engine's value"


def pattern_search(engine: BoundEngine, starts: np.ndarray, values: np.ndarray,
                   max_iter: int) -> tuple[np.ndarray, np.ndarray, int]:
    """Locally maximise the engine's ``w_max`` from ``starts`` (S, n) with ``values`` (S,).

    Returns:
        The best configuration and value of each start, and the batches evaluated.

    """
    p = engine.p
    span = p.q_max - p.q_min
    q, val = starts.copy(), values.astype(float).copy()
    step = np.full(len(q), FIRST_STEP)
    n = q.shape[1]
    dirs = np.vstack([np.eye(n), -np.eye(n)])
    batches = 0
    for _ in range(max_iter):
        live = np.flatnonzero(step >= MIN_STEP)
        if not len(live):
            break
        cand = q[live, None, :] + step[live, None, None] * dirs[None] * span
        cand = np.clip(cand, p.q_min, p.q_max).reshape(-1, n)
        got = engine.evaluate(cand).values["w_max"].reshape(len(live), 2 * n)
        batches += 1
        best = got.argmax(axis=1)
        top = got[np.arange(len(live)), best]
        moved = top > val[live]
        for j, i in enumerate(live):
            if moved[j]:
                q[i], val[i] = cand[j * 2 * n + best[j]], top[j]
            else:
                step[i] *= 0.5
    return q, val, batches


def refine_w(engine: BoundEngine, bound: Bound, qs: np.ndarray, idx: np.ndarray,
             max_iter: int) -> tuple[float, np.ndarray, int, float]:
    """The search from the samples ``idx``: (best value, its q, batches, seconds)."""
    t0 = time.perf_counter()
    starts = qs[idx]
    q, val, batches = pattern_search(engine, starts, bound.per_sample[idx], max_iter)
    i = int(np.argmax(val))
    return float(val[i]), q[i], batches, time.perf_counter() - t0
