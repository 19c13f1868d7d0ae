"""Re-check a :class:`~rctcert.prove.proofset.ProofSet` against a Problem, from its leaves.

Trusts nothing in the artefact but its leaves and recorded numbers, and checks:

1. what it was proven for: the URDF's SHA-256, the spec values (region, mass scale,
   payload, controller inertia), the searches the Problem needs (a tree's blocks among
   them, the partition recomputed from the graphs, :mod:`rctcert.prove.blocks`), each
   search's digest of its matrix functions, rebuilt here from the Problem, and a block
   search's joints;
2. per search, with a fresh :class:`~rctcert.prove.family.Family`
   (:func:`rctcert.prove.recheck.recheck`): the joints and the box, that the leaves tile
   the box exactly (bisection tiling: no gap, no overlap, no leaf outside), that every
   fresh per-leaf bound is on the safe side of the recorded search bound; and that each
   recorded per-leaf bound is the fresh one (within 1e-9 relative, never on the unsafe
   side);
3. the constants: each recorded bound is on the safe side of the one derived afresh
   from the recorded search bounds.

Returns the differences as sentences; an empty list means verified (up to outward-rounded
floating point, for the rebuilt SX graphs).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from rctcert.problem import Problem
from rctcert.prove.bnb import LAMBDA_MAX, Mapper
from rctcert.prove.constants import _meta, derive
from rctcert.prove.families import build_family
from rctcert.prove.family import CellFamily
from rctcert.prove.parallel import Evaluator
from rctcert.prove.proofset import ProofSet, Search, plan, with_floors
from rctcert.prove.recheck import MAX_PROBLEMS
from rctcert.prove.recheck import recheck as recheck_proof
from rctcert.prove.targets import Models

LEAF_RTOL = 1e-9
"""Relative agreement required between a recorded and a recomputed per-leaf bound."""
SPEC_KEYS = ("urdf_sha256", "joints", "q_min", "q_max", "mass_scale", "payload_mass",
             "payload_offset", "payload_frame", "payload_positions", "m_plus", "m_minus",
             "controller_inertia", "controller_coriolis", "qdot_max", "armature")


def recheck(artefact: ProofSet, problem: Problem, *, workers: int | None = None
            ) -> list[str]:
    """Differences between ``artefact`` and a fresh evaluation of its leaves for ``problem``.

    ``workers`` local processes evaluate the leaves (default: the usable cores); the result
    does not depend on it.
    """
    out: list[str] = []
    models = Models(problem)
    fresh_meta = _meta(problem, models, float(artefact.meta.get("gap_target", 0.05)), "")
    for k in SPEC_KEYS:
        recorded = artefact.meta.get(k)
        if k == "armature" and recorded is None:  # proofs older than the key had none
            recorded = [0.0] * len(problem.joint_names)
        if _norm(recorded) != _norm(fresh_meta[k]):
            out.append(f"meta {k}: the proof was made for {recorded!r}, the "
                       f"problem has {fresh_meta[k]!r}")
    needed = plan(models)
    # ‖w‖'s and κ_relax's floors are σ's and σ_c's recorded bounds, re-checked below
    needed = with_floors(needed, artefact.searches)
    if set(needed) != set(artefact.searches):
        out.append(f"searches: the proof has {sorted(artefact.searches)}, the problem needs "
                   f"{sorted(needed)}")
    families = {key: build_family(want.specs) for key, want in needed.items()}
    with Evaluator(families, workers=workers) as ev:
        for key, want in needed.items():
            got = artefact.searches.get(key)
            if got is None or got.proof is None:
                continue
            if got.digest != want.digest:
                out.append(f"search {key}: model digest {got.digest[:16]}… is not the "
                           f"problem's {want.digest[:16]}…")
                continue
            out += _search(key, want, got, problem, families[key], ev.mapper(key))
    if out:
        return out
    derived = derive(problem, models, dict(artefact.searches), 0.0)
    for name, c in derived.items():
        rec = artefact.constants.get(name)
        if rec is None:
            out.append(f"constant {name}: missing from the proof")
            continue
        unsafe = rec.bound < c.bound if c.kind == "sup" else rec.bound > c.bound
        if unsafe or not np.isfinite(rec.bound) and np.isfinite(c.bound):
            out.append(f"constant {name}: recorded bound {rec.bound:.10g} is beyond "
                       f"{c.bound:.10g}, what its searches prove")
    return out


def _search(key: str, want: Search, got: Search, problem: Problem, family: CellFamily,
            mapper: Mapper) -> list[str]:
    proof = got.proof
    assert proof is not None
    out: list[str] = []
    if got.quantity != want.quantity or proof.quantity != want.quantity:
        return [f"search {key}: quantity {proof.quantity!r} is not {want.quantity!r}"]
    if got.block is not None and got.block != want.block:
        return [f"search {key}: the proof is over the block of joints {list(got.block)}, the "
                f"problem's block is {None if want.block is None else list(want.block)}"]
    r = recheck_proof(family, proof, *want.box(problem.q_min, problem.q_max), mapper=mapper)
    out += [f"search {key}: {p}" for p in r.problems]
    if r.problems or not len(proof.leaves[0]):
        return out
    # The recorded per-leaf bounds against the fresh ones recheck_proof computed.
    recorded = proof.leaves[2]
    fresh = r.fresh
    assert fresh is not None  # complete whenever no problem was found
    sign = 1.0 if proof.quantity == LAMBDA_MAX else -1.0
    scale = np.maximum(np.abs(fresh), np.abs(recorded))
    with np.errstate(invalid="ignore"):  # inf − inf (both unbounded) agrees: NaN is no flag
        unsafe = sign * (recorded - fresh) < 0
        off = unsafe | (np.abs(recorded - fresh) > LEAF_RTOL * scale)
    for k in np.flatnonzero(off)[:MAX_PROBLEMS]:
        out.append(f"search {key}: leaf {k} recorded bound {recorded[k]:.12g} differs from "
                   f"its recomputed bound {fresh[k]:.12g}")
    top = float(recorded.max() if sign > 0 else recorded.min())
    if sign * (top - proof.bound) > 0:
        out.append(f"search {key}: the leaves' worst recorded bound {top:.12g} is beyond the "
                   f"recorded bound {proof.bound:.12g}")
    return out


def _norm(v: Any) -> Any:
    if isinstance(v, np.ndarray):
        return _norm(v.tolist())
    if isinstance(v, list | tuple):
        return [_norm(x) for x in v]
    if isinstance(v, float):
        return float(v)
    return v
