"""The NLP refinement of a tree robot, block by block, and the blocks' exact combination.

A tree whose branches share no moving ancestor is computed per block
(:class:`~rctcert.bounds.blocks.BlockEngine`); :func:`refine_blocks` refines each block's
constants with the block's own engine (:func:`rctcert.refine.refine`), then combines them
over the region, which is the product of the blocks' boxes (see its docstring for each
constant's combination rule).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np

from rctcert.bounds.blocks import BlockEngine
from rctcert.bounds.constants import CONSTANTS, W_KEYS, Bound
from rctcert.bounds.residual import SPLIT_KEYS
from rctcert.refine.driver import refine
from rctcert.refine.nlp import MAX_ITER
from rctcert.refine.result import DERIVED, NOT_REFINED, REFINED_BY, Refinement

MAX_COMBINED = ("M_max", "Mc_max", "Cc_max", "dC_max", "Mcdot_max", "kappa_relax")
"""Constants whose per-configuration value is the largest block's."""
MIN_COMBINED = ("sigma", "sigma_c")
"""Constants whose per-configuration value is the smallest block's."""
PER_BLOCK = (*MAX_COMBINED, *MIN_COMBINED, "kappa_life")
"""The constants :func:`refine_blocks` refines in every block."""

_BOX = ("the region is a box, so the blocks' configurations vary independently")


def refine_blocks(engine: BlockEngine, bounds: dict[str, Bound], qs: np.ndarray, *,
                  starts: int | dict[str, int] | None = None, max_iter: int = MAX_ITER,
                  rounds: int = 2, workers: int | None = None) -> dict[str, Refinement]:
    """Refine every constant of a tree robot block by block, then combine the blocks.

    Each block's constants (:data:`PER_BLOCK`) are refined by :func:`rctcert.refine.refine`
    with the block's own engine, from its own samples (``engine.block_bounds``, set by
    :meth:`BlockEngine.run`). Since the region is the product of the blocks' boxes:

    * max- and min-combined constants (:data:`MAX_COMBINED`, :data:`MIN_COMBINED`): the
      configuration that puts every block at its own refined worst case attains the
      largest (smallest) block's value; the block engine re-evaluates it there. Exact
      combination.
    * κ_life = max_j λmax_j / min_l σ_c,l: its sup is the largest of sup λmax_j / inf σ_c,l
      over pairs of different blocks and of each block's own sup κ_life; every candidate
      configuration is re-evaluated and the worst kept. Exact combination.
    * ``Minv_max``, ``Mcinv_max``: 1/σ, 1/σ_c at the refined σ's (σ_c's) configuration.
    * ‖w‖ = (Σ_k‖ΔM_k q̈_d,k‖² )^½ + ‖ΔC‖‖q̇_d‖ + (Σ_k‖Δg_k‖²)^½ + friction, over σ, per
      configuration, couples the blocks: it is bounded by the same expression of each
      term's worst case over the region taken separately (σ and ‖ΔC‖ refined as above; the
      blocks' sup‖ΔM_k q̈_d‖ and sup‖Δg_k‖ the worst over the block's samples and its
      refined configurations). That upper combination is at least the per-configuration
      bound at every configuration where each term's worst case holds, possibly above the
      sup (the worst cases need not coincide); it is not attained at one configuration,
      so ``refined_at`` is ``None`` and the largest per-configuration value found at the
      candidate configurations is kept in ``details`` (``w_at_witnesses``).

    Returns:
        One :class:`~rctcert.refine.Refinement` per constant, as :func:`refine`'s.

    """
    t0 = time.perf_counter()
    names = engine.p.joint_names
    per: list[dict[str, Refinement]] = []
    for e, bb, idx in zip(engine.engines, engine.block_bounds, engine.blocks, strict=True):
        per.append(refine(e, bb, qs[:, idx], names=PER_BLOCK, starts=starts,
                          max_iter=max_iter, rounds=rounds, workers=workers))
    nb = len(engine.blocks)

    def compose(choice: list[str]) -> np.ndarray:
        q = np.zeros(engine.n)
        for k, name in enumerate(choice):
            r = per[k][name]
            for j, v in r.q.items():
                q[names.index(j)] = v
        return q

    def worst_at(name: str, candidates: list[np.ndarray]) -> Bound:
        bs, _, _ = engine._run(np.array(candidates))
        return bs[name]

    out: dict[str, Refinement] = {}
    for name in (*MAX_COMBINED, *MIN_COMBINED, "kappa_life"):
        b = bounds[name]
        statuses = [per[k][name].status for k in range(nb)]
        tried = sum(per[k][name].starts_tried for k in range(nb))
        if all(st.startswith(NOT_REFINED) for st in statuses):
            out[name] = Refinement(name, b.value, b.value, b.value, dict(b.at.q),
                                   statuses[0], 0, 0.0, b.at.to_dict())
            continue
        if name == "kappa_life":
            cands = [compose(["M_max" if m != j else "kappa_life" for m in range(nb)])
                     for j in range(nb)]
            cands += [compose(["sigma_c" if m == lo else "M_max" for m in range(nb)])
                      for lo in range(nb)]
            how = ("κ_life = max_j λmax_j / min_l σ_c,l per configuration: every pair of "
                   "blocks (j at its refined λmax, l at its refined σ_c) and every block at its "
                   "own refined κ_life, the others at their refined λmax; re-evaluated, the "
                   "worst kept. Each block's: ")
            src = ["M_max", "sigma_c", "kappa_life"]
        else:
            cands = [compose([name] * nb)]
            how = (f"the {'largest' if name in MAX_COMBINED else 'smallest'} block's, at the "
                   "configuration that puts every block at its own refined worst case; "
                   "re-evaluated there. Each block's: ")
            src = [name]
        found = worst_at(name, cands)
        at = {k: v for k, v in found.at.to_dict().items() if k != "sample"}
        refined = float(found.value)
        worse = refined > b.value if b.definition.kind == "sup" else refined < b.value
        value, where = (refined, at) if worse else (b.value, b.at.to_dict())
        k_worst = _block_of(engine, found)
        details: dict[str, Any] = {}
        if name == "dC_max" and b.attained is not None:
            dca = engine._run(np.array(cands))[1]["_dC_attained"]
            details = {"attained": float(dca.max())} if worse else {"attained": b.attained}
        text = (f"Per dynamically independent block ({nb} blocks; {_BOX}), combined exactly: "
                + how + " ".join(REFINED_BY[s] for s in src))
        out[name] = Refinement(name, b.value, refined, value, dict(where["q"]),
                               f"per block: {per[k_worst][name].status}", tried,
                               time.perf_counter() - t0, where, None,
                               tuple(s for k in range(nb) for s in per[k][name].start_statuses),
                               details, at, text)
    for name, src_name in DERIVED.items():
        b, source = bounds[name], out[src_name]
        if source.refined_at is None:
            out[name] = Refinement(name, b.value, b.value, b.value, dict(b.at.q),
                                   f"derived from {src_name}: {source.status}", 0, 0.0,
                                   b.at.to_dict())
            continue
        q = np.array([source.refined_at["q"][j] for j in names])
        found = worst_at(name, [q])
        at = {k: v for k, v in found.at.to_dict().items() if k != "sample"}
        refined = float(found.value)
        value, where = (refined, at) if refined > b.value else (b.value, b.at.to_dict())
        out[name] = Refinement(name, b.value, refined, value, dict(where["q"]),
                               f"derived from {src_name}: {source.status}",
                               source.starts_tried, 0.0, where, None, (), {}, at)
    out["w_max"] = _w_combined(engine, bounds["w_max"], out, per, qs, compose, nb)
    return {c.name: out[c.name] for c in CONSTANTS}


def _w_combined(engine: BlockEngine, b: Bound, out: dict[str, Refinement],
                per: list[dict[str, Refinement]], qs: np.ndarray,
                compose: Callable[[list[str]], np.ndarray], nb: int) -> Refinement:
    """The upper combination of ‖w‖'s terms' separate worst cases (see refine_blocks)."""
    sigma, dc = out["sigma"].value, out["dC_max"].value
    dma, dg = np.zeros(nb), np.zeros(nb)
    split = np.zeros((nb, 4))
    for k, e in enumerate(engine.engines):
        block_names = e.p.joint_names
        extra = np.array([[r.q[j] for j in block_names] for r in per[k].values()])
        at_extra = e.evaluate(extra).values
        terms = np.vstack([e.w_terms, at_extra["_w_terms"]])
        dma[k], dg[k] = terms[:, 0].max(), terms[:, 2].max()
        split[k] = np.vstack([e.w_split[:, 2:], at_extra["_w_split"]]).max(axis=0)
    parts = (float(np.sqrt((dma ** 2).sum())), dc * engine.qd_dot_norm,
             float(np.sqrt((dg ** 2).sum())), engine.friction_norm)
    split_parts = np.sqrt((split ** 2).sum(axis=0))
    split_parts[3] = min(split_parts[3], engine.p.spec.uncertainty.disturbance / sigma)
    # sup_q min(a, b) ≤ min(sup a, sup b): both upper combinations are sound; the smaller.
    refined = float(min(sum(parts) / sigma, split_parts.sum()))
    cands = [compose([s] * nb) for s in ("sigma", "dC_max")]
    at_w = engine._run(np.array(cands))[0]["w_max"]
    details: dict[str, Any] = {
        "w_terms": dict(zip(W_KEYS, parts, strict=True)),
        "w_split": {"norm inequality": float(sum(parts) / sigma),
                    "Neumann split": float(split_parts.sum()),
                    **dict(zip(SPLIT_KEYS, split_parts.tolist(), strict=True))},
        "w_at_witnesses": {"value": float(at_w.value), "q": dict(at_w.at.q)},
    }
    text = (f"Per dynamically independent block ({nb} blocks; {_BOX}): an upper combination, "
            "not attained at one configuration. ‖w‖ ≤ ‖M⁻¹‖((Σ_k sup‖ΔM_k q̈_d,k‖²)^½ + "
            "‖ΔC‖‖q̇_d‖ + (Σ_k sup‖Δg_k‖²)^½ + ‖F_v q̇‖ + ‖f_c‖ + d) per configuration, each "
            "term replaced by its own worst case over the region: 1/σ and ‖ΔC‖ as refined "
            "here (block-wise, combined exactly), each block's sup‖ΔM_k q̈_d,k‖ and "
            "sup‖Δg_k‖ the worst over its samples and its refined configurations. At least "
            "the per-configuration bound wherever those worst cases hold; possibly above its "
            "sup, since they need not coincide (w_at_witnesses: the per-configuration bound "
            "at the σ and ‖ΔC‖ witnesses). Likewise the Neumann split, each block's part "
            "its worst over the same configurations, combined as per configuration; the "
            "smaller of the two upper combinations is kept.")
    value = max(refined, b.value)
    return Refinement("w_max", b.value, refined, value, dict(b.at.q),
                      "per block: upper combination", 0, 0.0,
                      {**b.at.to_dict(), "combined": "upper combination of separate worst cases, "
                       "not attained at one configuration (refined_by)"} if refined > b.value
                      else b.at.to_dict(), None, (), details, None, text)


def _block_of(engine: BlockEngine, b: Bound) -> int:
    joints = b.at.block
    names = engine.p.joint_names
    for k, idx in enumerate(engine.blocks):
        if joints == tuple(names[i] for i in idx):
            return k
    return 0


__all__ = ["MAX_COMBINED", "MIN_COMBINED", "PER_BLOCK", "refine_blocks"]
