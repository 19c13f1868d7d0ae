"""Dynamically independent blocks of a tree-structured robot, computed separately.

Branches of the kinematic tree that share no moving ancestor (the legs of a quadruped on a
fixed trunk, two arms on a fixed torso) are dynamically decoupled: a body below joint i
and joint j exists only when one is an ancestor of the other, so M(q), ∂M/∂q, C(q, q̇)
and the controller's M_c, C_c are block-diagonal over these branches, each block a
function of its own joints only, and the region (a box) is the product of the blocks'
boxes. :class:`BlockEngine` evaluates every block with its own
:class:`~rctcert.bounds.BoundEngine` (its own velocity, acceleration and parameter
vertices, 2^(n_1) + 2^(n_2) + ... instead of 2^(n_1 + n_2 + ...)) at the same sampled
configurations, and recombines the blocks **per configuration**:

* λmax(M), λmax(M_c), ‖C_c‖, ‖Ṁ_c‖, ‖ΔC‖, κ_relax = ‖M_c^-½ M M_c^-½‖: the largest
  block's (the spectrum, and the spectral norm, of a block-diagonal matrix is the union of
  the blocks'; the velocity and parameter vertices of different blocks are chosen
  independently). Exact.
* λmin(M), λmin(M_c): the smallest block's; ‖M⁻¹‖ = 1/σ, ‖M_c⁻¹‖ = 1/σ_c. Exact.
* κ_life = ‖M‖/σ_c at the same q: the combined ‖M‖ over the combined σ_c, which is *not*
  the largest block's κ_life (the largest ‖M‖ and the smallest σ_c may sit in different
  blocks). Exact: the same expression as for the whole robot.
* ‖w‖'s norm bound ‖M⁻¹‖(sup‖ΔM q̈_d‖ + ‖ΔC‖‖q̇_d‖ + sup‖Δg‖ + ‖F_v q̇‖ + ‖f_c‖ + d):
  ΔM q̈_d and Δg are stacked vectors whose blocks depend on disjoint accelerations and
  parameters, so their sups combine as the square root of the sum of the blocks' squared
  sups (each block's worst case can be attained at once); ‖ΔC‖ and ‖M⁻¹‖ as above;
  ‖q̇_d‖ and the friction and disturbance term are those of the whole robot. Exact where
  each block's sup is exact; where a block uses the sound triangle bound, the combination
  is that sound bound's (never below the whole robot's exact value).
* ‖w‖'s Neumann split (:mod:`rctcert.bounds.residual`): w = M⁻¹r is stacked too (M and
  every reference R block-diagonal), so each part i of the split combines by Minkowski's
  inequality, ``‖w‖ ≤ Σ_i (Σ_k P_ki²)^½`` over the blocks' parts P_ki (each block takes
  the whole disturbance ball, which is sound); the disturbance part is capped by the whole
  robot's exact ``d‖M⁻¹‖``. Sound but not equal to the whole robot's split; ``w_max`` is
  the smaller of it and the norm bound above, per configuration.

So at every configuration the combined value equals what :class:`BoundEngine` computes
for the whole robot, up to rounding, wherever both enumerate their vertices exactly, and
is never below it otherwise (``tests/test_blocks.py`` checks both on a small tree).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import numpy as np
import pinocchio as pin

from rctcert.bounds.constants import CONSTANTS, Bound, Witness
from rctcert.bounds.engine import (
    EXACT_LIMIT,
    BoundEngine,
    _Chunk,
    w_split,
    w_split_rows,
    w_terms,
)
from rctcert.bounds.methods import method_of
from rctcert.dynamics.symbolic import Basis
from rctcert.problem import Problem
from rctcert.status import Method
from rctcert.ties import worst_index

_WEAKNESS = {Method.EXACT: 0, Method.VERTEX: 1, Method.SOUND: 2, Method.SAMPLED: 3}


def independent_blocks(model: pin.Model) -> list[list[int]]:
    """The velocity indices of each dynamically independent block, in model order.

    Two joints are in one block when they share a moving ancestor: the blocks are the
    subtrees of the joints whose parent is the universe (locked joints are fixed in the
    model already, so a branch hanging from a locked joint is its own block).

    Args:
        model: A fixed-base pinocchio model of 1-dof joints.

    Returns:
        One list of velocity indices per block, each ascending; one block for a chain.

    """
    top: dict[int, int] = {}
    for i in range(1, model.njoints):
        parent = int(model.parents[i])
        top[i] = i if parent == 0 else top[parent]
    blocks: dict[int, list[int]] = {}
    for i in range(1, model.njoints):
        blocks.setdefault(top[i], []).append(int(model.joints[i].idx_v))
    return [sorted(b) for b in blocks.values()]


class BlockEngine:
    """Every bound constant of a tree robot, computed block by block (see the module text).

    Args:
        problem: The resolved spec and robot (the whole tree).
        exact_limit: As for :class:`~rctcert.bounds.BoundEngine`, per block.
        blocks: Velocity indices per block; default :func:`independent_blocks`.

    """

    def __init__(self, problem: Problem, *, exact_limit: int = EXACT_LIMIT,
                 blocks: list[list[int]] | None = None):
        self.p = problem
        self.exact_limit = exact_limit
        robot = problem.robot
        self.blocks = blocks if blocks is not None else independent_blocks(robot.model)
        self.n = robot.dof
        u = problem.spec.uncertainty
        whole = [i for i in range(1, robot.model.njoints)]
        payload_v = (int(robot.model.joints[robot.payload_joint].idx_v)
                     if robot.payload_joint > 0 else -1)
        self.engines: list[BoundEngine] = []
        self.payload_block: int | None = None
        for k, idx in enumerate(self.blocks):
            keep_joints = [i for i in whole if int(robot.model.joints[i].idx_v) in idx]
            lock = [i for i in whole if i not in keep_joints]
            sub_model = (pin.buildReducedModel(robot.model, lock, pin.neutral(robot.model))
                         if lock else robot.model)
            carries = payload_v in idx
            if carries:
                self.payload_block = k
                frame = sub_model.frames[sub_model.getFrameId(robot.payload_frame)]
                pj, placement = int(frame.parentJoint), frame.placement
            else:
                pj, placement = 1, pin.SE3.Identity()
            sub_robot = dataclasses.replace(
                robot, model=sub_model, joint_names=tuple(sub_model.names[1:]),
                payload_joint=pj, payload_placement=placement)
            sub_u = u if carries else dataclasses.replace(u, payload_mass=(0.0, 0.0),
                                                          payload_offset=0.0)
            sub_spec = dataclasses.replace(problem.spec, uncertainty=sub_u)
            sub_problem = Problem(
                sub_spec, sub_robot, problem.q_min[idx], problem.q_max[idx],
                problem.qdot_max[idx], problem.qd_dot_max[idx], problem.qd_ddot_max[idx],
                problem.viscous[idx], problem.coulomb[idx], problem.sources)
            basis = Basis(sub_model, pj, placement)
            self.engines.append(BoundEngine(sub_problem, basis, exact_limit=exact_limit))
        self.friction_norm, self.qd_dot_norm = _whole_terms(problem)

    def evaluate(self, qs: np.ndarray) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Every constant's per-configuration value at ``qs`` (N, n), recombined.

        Returns:
            The values by constant (and ``_w_terms``, ``_dC_attained``), and per constant
            the block that attained it at each configuration plus that block's witness.

        """
        parts: list[_Chunk] = [e.evaluate(qs[:, idx]) for e, idx in
                               zip(self.engines, self.blocks, strict=True)]
        vals: dict[str, np.ndarray] = {}
        which: dict[str, np.ndarray] = {}

        def pick(name: str, largest: bool) -> None:
            stack = np.stack([c.values[name] for c in parts])
            vals[name] = stack.max(axis=0) if largest else stack.min(axis=0)
            which[name] = worst_index(stack, largest=largest, axis=0)

        for name in ("M_max", "Mc_max", "kappa_relax", "Cc_max", "Mcdot_max", "dC_max",
                     "_dC_attained"):
            pick(name, largest=True)
        for name in ("sigma", "sigma_c"):
            pick(name, largest=False)
        vals["Minv_max"] = 1.0 / vals["sigma"]
        which["Minv_max"] = which["sigma"]
        vals["Mcinv_max"] = 1.0 / vals["sigma_c"]
        which["Mcinv_max"] = which["sigma_c"]
        vals["kappa_life"] = vals["M_max"] / vals["sigma_c"]
        which["kappa_life"] = which["M_max"]
        terms = np.stack([c.values["_w_terms"] for c in parts])  # (B, N, 4)
        dma = np.sqrt((terms[:, :, 0] ** 2).sum(axis=0))
        dg = np.sqrt((terms[:, :, 2] ** 2).sum(axis=0))
        vals["_w_norm"] = vals["Minv_max"] * (dma + vals["dC_max"] * self.qd_dot_norm + dg
                                              + self.friction_norm)
        which["w_max"] = which["sigma"]
        vals["_w_terms"] = np.stack([dma, vals["dC_max"] * self.qd_dot_norm, dg,
                                     np.full(len(qs), self.friction_norm)], axis=1)
        # The Neumann split per block, each part combined by Minkowski's inequality
        # ‖(w_k)_k‖ ≤ Σ_i (Σ_k P_ki²)^½ (every block's own sets, the whole disturbance ball in
        # each, so sound); the disturbance part at most the exact d‖M⁻¹‖ of the whole robot.
        split = np.sqrt((np.stack([c.values["_w_split"] for c in parts]) ** 2).sum(axis=0))
        split[:, 3] = np.minimum(split[:, 3],
                                 self.p.spec.uncertainty.disturbance * vals["Minv_max"])
        vals["_w_split"] = split
        vals["w_max"] = np.minimum(vals["_w_norm"], split.sum(axis=1))
        return vals, {"which": which, "parts": parts}

    def run(self, qs: np.ndarray, *, chunk: int = 256,
            progress: Callable[[int, int], None] | None = None) -> dict[str, Bound]:
        """All bound constants over the samples ``qs`` (N, n), as :meth:`BoundEngine.run`.

        Also sets ``w_terms`` and ``dC_attained`` (as :class:`BoundEngine`), and
        ``block_bounds``: each block's own bounds over its columns of ``qs`` (what
        :func:`refine_blocks` refines), with the block engines' ``w_terms`` and
        ``dC_attained``.
        """
        bounds, merged, extras = self._run(qs, chunk, progress)
        self.w_terms = merged["_w_terms"]
        self.w_split = w_split_rows(merged["_w_norm"], merged["_w_split"])
        self.dC_attained = merged["_dC_attained"]
        self.block_bounds: list[dict[str, Bound]] = []
        for k, (e, idx) in enumerate(zip(self.engines, self.blocks, strict=True)):
            chunks = [x["parts"][k] for x in extras]
            values = {n: np.concatenate([c.values[n] for c in chunks]) for n in chunks[0].values}
            witness = {n: {w: np.concatenate([c.witness[n][w] for c in chunks]) for w in ws}
                       for n, ws in chunks[0].witness.items()}
            e.w_terms = values.pop("_w_terms")
            e.w_split = w_split_rows(values.pop("_w_norm"), values.pop("_w_split"))
            e.dC_attained = values.pop("_dC_attained")
            e.velocity_attained = {k: values.pop(f"_{k}_attained") for k in ("Cc_max",
                                                                              "Mcdot_max")}
            self.block_bounds.append({c.name: e._bound(c, values[c.name],
                                                       witness.get(c.name, {}), qs[:, idx])
                                      for c in CONSTANTS})
        return bounds

    def _run(self, qs: np.ndarray, chunk: int = 256,
             progress: Callable[[int, int], None] | None = None
             ) -> tuple[dict[str, Bound], dict[str, np.ndarray], list[dict[str, Any]]]:
        """The bounds over ``qs``, the merged per-sample values and the chunks' extras."""
        values: list[dict[str, np.ndarray]] = []
        extras: list[dict[str, Any]] = []
        for lo in range(0, len(qs), chunk):
            v, e = self.evaluate(qs[lo:lo + chunk])
            values.append(v)
            extras.append(e)
            if progress is not None:
                progress(min(len(qs), lo + chunk), len(qs))
        merged = {k: np.concatenate([v[k] for v in values]) for k in values[0]}
        attained = merged["_dC_attained"]
        w_rows = (merged["_w_terms"], w_split_rows(merged["_w_norm"], merged["_w_split"]))
        bounds = {c.name: self._bound(c.name, c.kind, merged[c.name], qs, extras, chunk,
                                      attained, w_rows)
                  for c in CONSTANTS}
        return bounds, merged, extras

    def _bound(self, name: str, kind: str, per_sample: np.ndarray, qs: np.ndarray,
               extras: list[dict[str, Any]], chunk: int, dc_attained: np.ndarray,
               w_rows: tuple[np.ndarray, np.ndarray]) -> Bound:
        idx = int(worst_index(per_sample, largest=kind == "sup"))
        part = extras[idx // chunk]
        block = int(part["which"][name][idx % chunk])
        names = self.p.joint_names
        at: dict[str, Any] = {"sample": idx,
                              "q": {n: float(v) for n, v in zip(names, qs[idx], strict=True)},
                              "block": [names[i] for i in self.blocks[block]]}
        engine = self.engines[block]
        witness = part["parts"][block].witness.get(name, {})
        if "qdot" in witness:
            qdot = np.zeros(self.n)
            qdot[self.blocks[block]] = engine.velocity.vertex(witness["qdot"][idx % chunk])
            at["qdot"] = {n: float(v) for n, v in zip(names, qdot, strict=True)}
        # The parameter vertex, as BoundEngine states it (the block's own payload, if any).
        if "payload_position" in witness and engine.has_payload:
            at["payload_offset"] = engine.payload_positions[
                witness["payload_position"][idx % chunk]].tolist()
        if name in ("M_max", "kappa_life", "kappa_relax") and engine.has_payload:
            at["payload_mass"] = engine.m_hi
        if engine.x > 0 and name in ("M_max", "kappa_life", "kappa_relax"):
            at["mass_scale"] = 1 + engine.x
        if engine.x > 0 and name in ("sigma", "Minv_max"):
            at["mass_scale"] = 1 - engine.x
        method, basis = self._method(name)
        attained = float(dc_attained[idx]) if name == "dC_max" and method == Method.SOUND \
            else None
        terms = w_terms(w_rows[0][idx]) if name == "w_max" else None
        split = w_split(w_rows[1][idx]) if name == "w_max" else None
        value = float(per_sample.max() if kind == "sup" else per_sample.min())
        return Bound(name, value, method, basis, Witness.from_dict(at), per_sample, attained, terms,
                     split)

    def _method(self, name: str) -> tuple[Method, str]:
        methods = [method_of(e, name) for e in self.engines]
        method, basis = max(methods, key=lambda mb: _WEAKNESS.get(mb[0], 3))
        return method, (basis + f" Computed per dynamically independent block "
                        f"({len(self.blocks)} blocks, M block-diagonal) and combined "
                        "exactly (rctcert.bounds.blocks).")


def _whole_terms(problem: Problem) -> tuple[float, float]:
    """The whole robot's friction-and-disturbance norm and ‖q̇_d‖ (as BoundEngine's)."""
    from rctcert.bounds.vertices import vector_norm

    u = problem.spec.uncertainty
    friction = float(vector_norm(problem.viscous * problem.qdot_max)
                     + vector_norm(problem.coulomb) + u.disturbance)
    return friction, float(vector_norm(problem.qd_dot_max))


__all__ = ["BlockEngine", "independent_blocks"]
