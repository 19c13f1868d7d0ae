"""Re-check a proof from its leaves, independently of the search that found it.

A :class:`~rctcert.prove.bnb.Proof` keeps its final partition of the searched box.
:func:`recheck` trusts nothing of the search and verifies:

1. the joints and the box: the model's structurally active joints (recomputed from the
   graph) are the proof's, and the box is the one :func:`~rctcert.prove.bnb.search_domain`
   derives from the region (period reduction included: a whole turn of a revolute joint
   whose range covers one, half a turn where the graphs prove M π-periodic in it; then
   the fundamental domain of the symmetries it proves afresh from the graphs,
   :mod:`rctcert.prove.symmetry`; the larger boxes of proofs written before either
   reduction pass too);
2. the tiling: the leaves tile the box exactly. Every split of the search cuts a box at
   the float ``½lo + ½hi`` of one joint, so the box is either a single leaf, equal to it,
   or is cut at that float on some joint with no leaf straddling the cut, and both halves
   are tiled in turn. Anything else (a gap, an overlap, a leaf outside, a foreign cut)
   fails;
3. the witnesses: a leaf keeps the bound of its witness cell, itself or an ancestor whose
   bound was tighter (:class:`~rctcert.prove.bnb.Proof`); each witness must contain its
   leaf;
4. the bound: a fresh per-cell bound of every distinct witness is on the safe side of the
   proven one, and so is their worst plus the symmetries' defect (recomputed).

Checking costs one cell evaluation per distinct witness, at most one per leaf: about half
of the cells the search used, or fewer.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rctcert.prove import intervals as iv
from rctcert.prove.bnb import (
    LAMBDA_MAX,
    Mapper,
    Proof,
    as_family,
    chunked,
    concat_bounds,
    search_domain,
)
from rctcert.prove.cell import CellBounder
from rctcert.prove.family import CellFamily
from rctcert.prove.model import MassModel

MAX_PROBLEMS = 10
"""Problems listed before the check stops looking for more."""


@dataclass(frozen=True)
class Recheck:
    """Outcome of :func:`recheck`.

    Attributes:
        ok: Every check passed: the proof's bound holds (up to outward-rounded floating
            point, for the model's SX graph).
        problems: What failed, one sentence each (at most :data:`MAX_PROBLEMS`).
        bound: The bound recomputed from the leaves (kg·m²); on the safe side of the
            proof's whenever ``ok``.
        leaves: Leaves checked.
        fresh: The recomputed bound of every leaf (its witness's), in leaf order (λmax
            for a sup, λmin for an inf, kg·m²); None when there are no leaves.

    """

    ok: bool
    problems: tuple[str, ...]
    bound: float
    leaves: int
    fresh: np.ndarray | None = None


def _tiling_problem(lo: np.ndarray, hi: np.ndarray, leaf_lo: np.ndarray,
                    leaf_hi: np.ndarray) -> str | None:
    """None if the leaves tile [lo, hi] by bisection, else where they do not."""
    stack = [(lo, hi, np.arange(len(leaf_lo)))]
    while stack:
        b_lo, b_hi, idx = stack.pop()
        if len(idx) == 0:
            return f"no leaf covers the box {b_lo.tolist()} .. {b_hi.tolist()}"
        if len(idx) == 1:
            k = int(idx[0])
            if np.array_equal(leaf_lo[k], b_lo) and np.array_equal(leaf_hi[k], b_hi):
                continue
            return (f"leaf {k} ({leaf_lo[k].tolist()} .. {leaf_hi[k].tolist()}) is not the "
                    f"box it alone must tile, {b_lo.tolist()} .. {b_hi.tolist()}")
        cuts = 0.5 * b_lo + 0.5 * b_hi
        for axis in range(len(b_lo)):
            cut = cuts[axis]
            below = leaf_hi[idx, axis] <= cut
            above = leaf_lo[idx, axis] >= cut
            if cut > b_lo[axis] and cut < b_hi[axis] and np.all(below | above) \
                    and below.any() and above.any():
                left_hi, right_lo = b_hi.copy(), b_lo.copy()
                left_hi[axis], right_lo[axis] = cut, cut
                stack.append((b_lo, left_hi, idx[below]))
                stack.append((right_lo, b_hi, idx[above]))
                break
        else:
            return (f"{len(idx)} leaves in the box {b_lo.tolist()} .. {b_hi.tolist()} are "
                    "not split at its midpoint on any joint (overlap, gap or foreign cut)")
    return None


def recheck(model: MassModel | CellFamily, proof: Proof, q_min: np.ndarray, q_max: np.ndarray, *,
            batch: int = 4096, bounder: CellBounder | None = None,
            mapper: Mapper | None = None) -> Recheck:
    """Verify ``proof`` for ``model`` over the region ``q_min ≤ q ≤ q_max`` (rad or m).

    Args:
        model: The CRBA model (or :class:`Family`) the proof is claimed for, rebuilt by
            the checker.
        proof: The proof to check; only its quantity, bound, joints, domain, leaves and
            witnesses are read.
        q_min: Lower corner of the region, all n joints.
        q_max: Upper corner.
        batch: Witness cells evaluated at once.
        bounder: A :class:`CellBounder` of ``model`` to reuse.
        mapper: Evaluates chunks of cells, e.g. on worker processes
            (:meth:`rctcert.prove.parallel.Evaluator.mapper`); default: in this process.
            The leaves and their bounds do not depend on it.

    """
    family = as_family(model, bounder)
    problems: list[str] = []
    leaf_lo, leaf_hi, _ = proof.leaves
    if tuple(family.active) != tuple(proof.joints):
        problems.append(f"the proof is over joints {list(proof.joints)} but M depends on "
                        f"joints {list(family.active)}")
    # The box the search covers, or the one it covered before symmetries, or before half
    # turns, were reduced (such a proof's leaves cover more of the box, which holds too).
    searched = [search_domain(family, q_min, q_max, half_turns=h, symmetries=s)
                for h, s in ((True, True), (True, False), (False, False))]
    same = [r for r in searched if len(r.lo) == len(proof.domain[0])
            and np.array_equal(r.lo, proof.domain[0]) and np.array_equal(r.hi, proof.domain[1])]
    domain = same[0] if same else searched[0]
    lo, hi = domain.lo, domain.hi
    if not same:
        problems.append(f"the proof's box {proof.domain[0].tolist()} .. "
                        f"{proof.domain[1].tolist()} is not the region's {lo.tolist()} .. "
                        f"{hi.tolist()}")
    if problems:
        return Recheck(False, tuple(problems), np.nan, len(leaf_lo))
    tiling = _tiling_problem(lo, hi, leaf_lo, leaf_hi)
    if tiling is not None:
        problems.append(f"the leaves do not tile the box: {tiling}")
    w_lo, w_hi = proof.witnesses if proof.witnesses is not None else (leaf_lo, leaf_hi)
    if w_lo.shape != leaf_lo.shape or w_hi.shape != leaf_hi.shape:
        problems.append(f"{len(w_lo)} witness cells for {len(leaf_lo)} leaves")
        return Recheck(False, tuple(problems), np.nan, len(leaf_lo))
    outside = np.flatnonzero(np.any((w_lo > leaf_lo) | (w_hi < leaf_hi), axis=1))
    for k in outside[:MAX_PROBLEMS - len(problems)]:
        problems.append(f"leaf {k}: its witness cell {w_lo[k].tolist()} .. "
                        f"{w_hi[k].tolist()} does not contain it")
    # Each distinct witness once (many leaves keep the bound of one ancestor).
    boxes, of = np.unique(np.hstack([w_lo, w_hi]), axis=0, return_inverse=True)
    of = of.reshape(-1)
    d = leaf_lo.shape[1]
    sign = 1.0 if proof.quantity == LAMBDA_MAX else -1.0
    parts_s: list[np.ndarray] = []
    for start in range(0, len(boxes), batch):
        c_lo, c_hi = boxes[start:start + batch, :d], boxes[start:start + batch, d:]
        c = 0.5 * c_lo + 0.5 * c_hi
        r = np.maximum(iv.up(c_hi - c), iv.up(c - c_lo))
        chunks = list(chunked(c, r))
        parts = (mapper(chunks, sign < 0, sign > 0) if mapper is not None else
                 [family(cc, rr, lower=sign < 0, upper=sign > 0) for cc, rr in chunks])
        b = concat_bounds(parts)
        parts_s.append(b.lam_max if sign > 0 else -b.lam_min)
    s = np.concatenate(parts_s)[of] if parts_s else np.empty(0)
    worst = float(s.max()) if len(s) else -np.inf
    for k in np.flatnonzero(s > sign * proof.bound)[:MAX_PROBLEMS - len(problems)]:
        problems.append(f"leaf {k}: its bound {sign * s[k]:.10g} is beyond the "
                        f"proven {proof.bound:.10g}")
    if domain.steps and len(s):
        # Over the box the domain's bound holds up to the symmetries' defects.
        top, worst = worst, domain.widen(worst)
        if worst > sign * proof.bound and len(problems) < MAX_PROBLEMS:
            problems.append(f"the leaves' bound plus the symmetries' defect "
                            f"{worst - top:.3g}, {sign * worst:.10g}, is beyond the "
                            f"proven {proof.bound:.10g}")
    fresh = sign * s if len(s) == len(leaf_lo) and len(s) else None
    return Recheck(not problems, tuple(problems), sign * worst, len(leaf_lo), fresh)
