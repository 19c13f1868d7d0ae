"""Sampling for a bound that carries a scenario statement: Sobol points plus an iid stream.

The scenario bound (:mod:`rctcert.bounds.scenario_bound`) needs independent uniform
samples, which Sobol points are not. :func:`sample_with_iid` draws an independent iid set
beside them; see its docstring for why the statement holds for the value computed over the
union (and for a refined value, which is only worse).
"""

from __future__ import annotations

import numpy as np

from rctcert.samples import sample_region

IID_STREAM = 0x11D
"""Spawn key of the iid stream beside a Sobol set (independent of the scrambling's stream)."""


def _iid_rng(seed: int, method: str) -> np.random.Generator:
    if method == "iid":
        return np.random.default_rng(seed)  # as rctcert.samples.sample_region(method="iid")
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(IID_STREAM,)))


def sample_with_iid(q_min: np.ndarray, q_max: np.ndarray, count: int, seed: int,
                    method: str = "sobol") -> tuple[np.ndarray, np.ndarray]:
    """Configurations for a sampled bound that carries a scenario statement.

    ``method="sobol"``: ``count`` scrambled Sobol points (exactly those of
    :func:`rctcert.samples.sample_region` with the same seed) followed by ``count`` iid
    uniform points from an independent stream (``SeedSequence(seed, spawn_key=(0x11D,))``,
    statistically independent of the stream that scrambles the Sobol points).
    ``method="iid"``: ``count`` iid points (those of ``sample_region(method="iid")``), every
    one marked iid. Deterministic in the seed; both parts have the prefix property (the
    first k points of a larger count are the points of count k), so doubling the count
    only adds points.

    Why the scenario statement holds for the union: only the iid part is used for it. Its
    N points are independent and uniform, so with probability at least
    ``1 − (1 − ε)^N`` the set ``{q : f(q) > max over the iid points}`` has volume fraction
    below ε. The value the certificate reports, V, is the worst case over the union (and
    after refinement possibly worse still), so ``V ≥ max over the iid points`` and
    ``{f > V}`` is a subset of that set: its fraction is below ε with at least the same
    confidence. The Sobol points only make V worse (and converge faster); nothing is
    claimed about them. When the count is chosen adaptively (doubling until converged),
    take the decision on the Sobol points alone: the iid stream is independent of them,
    so given the decision the N iid points are still iid uniform and the statement holds as
    written (otherwise use ``scenario_epsilon(..., looks=k)``).

    Args:
        q_min: Lower region bound per joint.
        q_max: Upper region bound per joint.
        count: Points of each kind.
        seed: The sampling seed.
        method: ``"sobol"`` or ``"iid"``.

    Returns:
        ``(qs, iid_mask)``: ``(2·count, n)`` (``(count, n)`` for iid) configurations, Sobol
        first, and a boolean mask of the iid rows.

    """
    q_min, q_max = np.asarray(q_min, float), np.asarray(q_max, float)
    n = len(q_min)
    if count < 1:
        raise ValueError(f"count must be at least 1, got {count}")
    iid = q_min + _iid_rng(seed, method).random((count, n)) * (q_max - q_min)
    if method == "iid":
        return iid, np.ones(count, dtype=bool)
    if method != "sobol":
        raise ValueError(f"unknown sampling method {method!r}; use 'sobol' or 'iid'")
    sobol = sample_region(q_min, q_max, count, seed=seed, method="sobol")
    mask = np.concatenate([np.zeros(count, dtype=bool), np.ones(count, dtype=bool)])
    return np.vstack([sobol, iid]), mask


__all__ = ["IID_STREAM", "sample_with_iid"]
