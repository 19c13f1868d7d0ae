"""How the worst states to check at are chosen.

The worst states are chosen in three steps (:func:`select_states`):

1. **Configurations**: every witness configuration of the engine's bounds (``at.q``), the
   refined witnesses where a refinement ran (passed in as ``extra``), and the samples that
   score worst on a quick bound of Corollary 2's gain over the velocity box
   (:func:`candidate_configurations`).
2. **Velocity**: at each, every vertex of the velocity box (both signs: sym(C_c) is odd in
   q̇), with the all-upper mass vertex; Corollary 2's worst case over L is convex in
   (q̇, parameters), so its maximum over the boxes is at a vertex. Above
   :data:`~rctcert.checks.state_model.CHAIN_VELOCITY_LIMIT` vertices (a tree: above
   :data:`~rctcert.checks.state_model.BLOCK_VELOCITY_LIMIT`), a local search instead:
   group by group of at most ``GROUP_JOINTS`` joints, each group's vertices with the
   others held (the report says so under ``velocity``).
3. **Parameters**: at the worst velocity, every vertex of the parameter box when there are
   at most ``param_budget`` of them (and every payload position the engine enumerates),
   else the all-upper, all-lower and single-flip vertices.

Each candidate is scored by a quick upper bound on the smallest Corollary 2 gain there
(:func:`rctcert.checks.lmi.screen_gain`); the witnesses are always kept, the rest filled
by score.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from rctcert.checks.lmi import screen_gain
from rctcert.checks.state_model import (
    CHAIN_VELOCITY_LIMIT,
    GROUP_JOINTS,
    PARAM_BUDGET,
    StateModel,
    States,
)
from rctcert.checks.workers import map_runs, usable_workers
from rctcert.ties import worst_first, worst_index

DEFAULT_STATES = 64
"""Worst states the SDP and the frozen Riccati run at by default."""

BLOCK_SWEEPS = 3
"""Most sweeps over the blocks of a tree in the block-wise choice of the worst velocity."""
SAMPLE_BATCH = 256
"""Samples screened together at rest (:func:`candidate_configurations`)."""
SCREEN_BATCH = 8192
"""States screened together in the block-wise choice (memory grows with it)."""
PARALLEL_FROM = 10
"""Joints from which the block-wise choice runs in chunks over the workers (20 joints: 20 s
in one process for 64 states; at 6, a fraction of a second, less than the forks)."""
STATE_CHUNK = 16
"""Configurations per chunk of the block-wise choice (a screening call takes fewer than
that at 20 joints: 3 configurations × 128 vertices of a block)."""


def screen_batch(model: StateModel) -> int:
    """States screened together: :data:`SCREEN_BATCH`, fewer for a long chain.

    Fewer so that the bodies' inertia matrices of a batch stay within 2^22 floats (32 MiB).
    """
    return int(min(SCREEN_BATCH, max(64, (1 << 22) // (model.n_bodies * model.n**2))))


def candidate_configurations(model: StateModel, result_bounds: Any, samples: np.ndarray,
                             count: int, extra: Mapping[str, np.ndarray] | None = None
                             ) -> tuple[np.ndarray, list[str]]:
    """Witness configurations of every bound, the ``extra`` ones, then the worst samples.

    ``extra`` maps labels to configurations (the refined witnesses, ``refined:<bound>``).

    Every sample is scored at the all-upper mass vertex: ``κ₀`` is the quick Corollary 2
    gain at q̇ = 0 (in the velocity box, so the worst case over q̇ is at least that) and
    ``κ₀ + ‖C_c‖‖M_c⁻¹‖`` bounds it over q̇ (``‖C_c‖``, ``‖M_c⁻¹‖``: the engine's
    per-sample values). The ``count`` samples with the largest bound and the ``count/2``
    with the largest ``κ₀`` are kept.
    """
    p = model.problem
    names = p.joint_names
    qs: list[np.ndarray] = []
    origin: list[str] = []
    for name, b in result_bounds.items():
        qs.append(b.at.configuration(names))
        origin.append(f"witness:{name}")
    for label, q in (extra or {}).items():
        qs.append(np.asarray(q, dtype=float))
        origin.append(label)
    scales, mass, offsets = model.upper_vertex(samples)
    # In batches: the model's ∂M/∂q per body is (N, K, n, n, n), gigabytes for a big tree.
    step = SAMPLE_BATCH
    at_rest = np.concatenate([
        screen_gain(model.cor2(samples[lo:lo + step], np.zeros_like(samples[lo:lo + step]),
                               scales[lo:lo + step], mass[lo:lo + step],
                               offsets[lo:lo + step]))
        for lo in range(0, len(samples), step)])
    over_v = at_rest + result_bounds["Cc_max"].per_sample * result_bounds["Mcinv_max"].per_sample
    for label, score, take in (("gain_bound", over_v, count), ("gain_at_rest", at_rest,
                                                                count // 2)):
        for i in worst_first(score)[:take]:
            qs.append(np.asarray(samples[i], dtype=float))
            origin.append(f"top:{label}")
    q = np.array(qs)
    _, first = np.unique(np.round(q, 12), axis=0, return_index=True)
    keep = np.sort(first)
    return q[keep], [origin[i] for i in keep]


def select_states(model: StateModel, result_bounds: Any, samples: np.ndarray, *,
                  count: int = DEFAULT_STATES, param_budget: int = PARAM_BUDGET,
                  extra: Mapping[str, np.ndarray] | None = None, workers: int | None = None
                  ) -> tuple[States, dict[str, Any]]:
    """The ``count`` worst states (see the module docstring) and how they were chosen.

    The witnesses (``witness:*`` and the ``extra`` configurations) are always kept.
    ``workers``: processes for the block-by-block velocity search (never changes it).
    """
    qs, origin = candidate_configurations(model, result_bounds, samples, count, extra)
    nq = len(qs)
    scales, mass, offsets, how = model.param_vertices(param_budget)

    # Step 2: every velocity vertex at the all-upper mass vertex (block by block for a tree).
    up_s, up_m, up_o = model.upper_vertex(qs)
    if model.blocks is not None:
        worst_v, first, velocity = _velocity_by_block(model, qs, up_s, up_m, up_o, workers)
    else:
        vel = model.velocity_vertices()
        velocity = len(vel)
        per = max(1, screen_batch(model) // len(vel))  # configurations screened together
        score_v = np.concatenate([screen_gain(model.cor2(
            np.repeat(qs[lo:lo + per], len(vel), axis=0), np.tile(vel, (len(qs[lo:lo + per]), 1)),
            np.repeat(up_s[lo:lo + per], len(vel), axis=0), np.repeat(up_m[lo:lo + per], len(vel)),
            np.repeat(up_o[lo:lo + per], len(vel), axis=0))).reshape(-1, len(vel))
            for lo in range(0, nq, per)])
        worst_v = vel[worst_index(score_v, axis=1)]
        first = score_v.max(axis=1)

    # Step 3: every parameter candidate at that velocity, for the witnesses and the
    # configurations that scored worst so far.
    count = max(count, 1)
    witnesses = [i for i, o in enumerate(origin) if not o.startswith("top:")]
    ranked = witnesses + [int(i) for i in worst_first(first) if i not in set(witnesses)]
    keep = np.array(ranked[:max(count, len(witnesses))])
    npar, nk = len(scales), len(keep)
    c2 = model.cor2(np.repeat(qs[keep], npar, axis=0), np.repeat(worst_v[keep], npar, axis=0),
                    np.tile(scales, (nk, 1)), np.tile(mass, nk), np.tile(offsets, (nk, 1)))
    score_p = screen_gain(c2).reshape(nk, npar)
    worst_p = worst_index(score_p, axis=1)
    score = score_p[np.arange(nk), worst_p]

    is_witness = np.array([not origin[i].startswith("top:") for i in keep])
    order = list(np.flatnonzero(is_witness)) + [j for j in worst_first(score)
                                               if not is_witness[j]]
    chosen = np.array(sorted(order[:count], key=lambda j: -score[j]))
    rows = keep[chosen]
    states = model.evaluate(qs[rows], worst_v[rows], scales[worst_p[chosen]],
                            mass[worst_p[chosen]], offsets[worst_p[chosen]],
                            tuple(origin[i] for i in rows), score[chosen])
    info = {
        "count": len(states),
        "configurations_screened": nq,
        "velocity_vertices": velocity,
        "parameter_candidates": npar,
        "parameters": how,
        "selection": ("the engine's witness configurations (refined where a refinement "
                      "ran) and the samples with the largest quick Corollary 2 gain bounds; "
                      "at each, the worst velocity vertex and then the worst parameter "
                      "vertex by that bound"),
    }
    if model.blocks is not None:
        what = (f"{len(model.blocks)} groups of at most {GROUP_JOINTS} joints of the "
                "dynamically independent blocks" if model.tree else
                f"{len(model.blocks)} groups of at most {GROUP_JOINTS} joints: the box has "
                f"{2 * model.engine.velocity.count} vertices, above the budget of "
                f"{CHAIN_VELOCITY_LIMIT}")
        info["velocity"] = (
            f"block by block ({what}): from the "
            "all-positive vertex, each block's velocity vertices in turn with the others "
            f"held, keeping the worst, until no block changes (at most {BLOCK_SWEEPS} "
            "sweeps; a local search over the "
            "vertices, not every vertex of the whole velocity box; velocity_vertices "
            "counts the vertices scored per configuration)")
    return states, info


def _velocity_by_block(model: StateModel, qs: np.ndarray, up_s: np.ndarray, up_m: np.ndarray,
                       up_o: np.ndarray, workers: int | None = None
                       ) -> tuple[np.ndarray, np.ndarray, int]:
    """The worst velocity vertex per configuration, block by block (coordinate ascent).

    A sweep after the first scores only the configurations whose velocity changed in the
    previous one (the others are already worst block by block). The states are screened
    in batches of at most :data:`SCREEN_BATCH`. Returns the vertices (nq, n), their scores
    and the vertices scored per configuration (at most).

    Each configuration's ascent is its own, so from :data:`PARALLEL_FROM` joints the
    configurations are cut into fixed chunks of :data:`STATE_CHUNK`, spread over the
    workers (:func:`rctcert.checks.workers.map_runs`): the chunks, not the workers, decide
    which configurations are screened together, so the result does not depend on them.
    """
    assert model.blocks is not None
    if model.problem.robot.dof < PARALLEL_FROM:
        return _ascent(model, qs, up_s, up_m, up_o)
    edges = list(range(0, len(qs), STATE_CHUNK)) + [len(qs)]
    chunks = list(zip(edges[:-1], edges[1:], strict=True))

    def one(span: tuple[int, int]) -> tuple[np.ndarray, np.ndarray, int]:
        a, b = span
        return _ascent(model, qs[a:b], up_s[a:b], up_m[a:b], up_o[a:b])

    parts = map_runs(one, chunks, usable_workers(len(chunks), workers))
    return (np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts]),
            max(p[2] for p in parts))


def _ascent(model: StateModel, qs: np.ndarray, up_s: np.ndarray, up_m: np.ndarray,
            up_o: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """:func:`_velocity_by_block` on one set of configurations, in this process."""
    assert model.blocks is not None
    nq = len(qs)
    current = np.tile(model.problem.qdot_max, (nq, 1)).astype(float)
    best = screen_gain(model.cor2(qs, current, up_s, up_m, up_o))
    scored = 1
    active = np.arange(nq)
    for _ in range(BLOCK_SWEEPS):
        changed = np.zeros(nq, dtype=bool)
        for idx in model.blocks:
            vk = model.velocity_vertices(idx)
            per = max(1, screen_batch(model) // len(vk))
            for lo in range(0, len(active), per):
                rows = active[lo:lo + per]
                cand = np.repeat(current[rows], len(vk), axis=0)
                cand[:, idx] = np.tile(vk, (len(rows), 1))
                c2 = model.cor2(np.repeat(qs[rows], len(vk), axis=0), cand,
                                np.repeat(up_s[rows], len(vk), axis=0),
                                np.repeat(up_m[rows], len(vk)),
                                np.repeat(up_o[rows], len(vk), axis=0))
                score = screen_gain(c2).reshape(len(rows), len(vk))
                pick = worst_index(score, axis=1)
                top = score[np.arange(len(rows)), pick]
                better = top > best[rows]
                current[rows[better]] = cand.reshape(len(rows), len(vk), -1)[better,
                                                                            pick[better]]
                best[rows] = np.maximum(best[rows], top)
                changed[rows[better]] = True
            scored += len(vk)
        active = np.flatnonzero(changed)
        if not len(active):
            break
    return current, best, scored


__all__ = ["DEFAULT_STATES", "candidate_configurations", "select_states"]
