"""The bound constants of the theorems, over the certified region.

Only the configuration q is sampled. At each sampled q the worst case over every other set
is taken exactly or bounded soundly, and each constant says which (theory.md, "Where
convexity makes sampling unnecessary"):

* The real robot is ``M = Σ_k s_k M_k + m_p M_p(c)`` with every ``M_k, M_p ⪰ 0``, so M is
  Loewner-monotone in the scales s_k and the payload mass: λmax(M) and the κ's are largest
  at the all-upper vertex, λmin(M) smallest at the all-lower vertex. λmax is also convex in
  the payload position c (``M_p(c) = J(c)ᵀJ(c)`` with J affine in c), so the corners of the
  offset cube are exact for it.
* C(q, q̇) is linear in q̇, so ‖C_c‖, ‖Ṁ_c‖ and ‖ΔC‖ are largest at vertices of the velocity
  box (up to sign: the norms are even in q̇). Each is enumerated exactly while its vertices
  times its norms per vertex fit :data:`~rctcert.bounds.velocity.VELOCITY_BUDGET`, else
  bounded soundly by the grouped bound of :mod:`rctcert.bounds.velocity` (a value attained
  at a real vertex beside it).
* ‖ΔC‖ over the parameter box: vertex enumeration when ``2**K`` vertices fit the budget,
  else the triangle inequality over the bodies (sound, and the value reached at an actual
  vertex is reported beside it).
* ‖w‖, per configuration, is the smaller of two sound bounds: the Neumann split of
  :mod:`rctcert.bounds.residual` (M⁻¹ and r kept together, ``‖w‖ ≤ ‖R⁻¹r‖ + η
  λmin(R)^-½‖L⁻¹r‖``) and the norm inequality of theory.md
  ``‖w‖ ≤ ‖M⁻¹‖(sup‖ΔM q̈_d‖ + ‖ΔC‖ ‖q̇_d‖ + sup‖Δg‖ + ‖F_v q̇‖ + ‖f_c‖ + d)``, whose value
  and terms stay beside (``Bound.split``, ``Bound.terms``).

The engine works on chunks of configurations, sized from the work per configuration
(:meth:`BoundEngine.chunk_size`), so memory stays bounded for 10⁶ samples and for long
chains, and keeps one value per sample and constant, from which the running worst case and
the witness configuration are read.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Collection, Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from rctcert.bounds.budget import check_vertex_budget
from rctcert.bounds.constants import CONSTANTS, Bound, ConstantDef, Witness
from rctcert.bounds.methods import method_of
from rctcert.bounds.parameters import VECTOR_FACTOR, delta_c
from rctcert.bounds.residual import ResidualBound
from rctcert.bounds.velocity import VELOCITY_BUDGET, VelocityBox
from rctcert.bounds.vertices import (
    box_vertices,
    vector_norm,
)
from rctcert.bounds.wbound import w_split, w_split_rows, w_terms, w_values
from rctcert.dynamics.controller import Controller
from rctcert.dynamics.symbolic import Basis
from rctcert.native.kernels import available, sym_eig_extremes
from rctcert.problem import Problem
from rctcert.status import Method
from rctcert.ties import worst_index

EXACT_LIMIT = 1024
"""Matrix norms per configuration that vertex enumeration may cost before the sound bound
is used instead (parameter vertices times velocity vertices). Vector norms are ~n² times
cheaper than a spectral norm, so enumerations of vectors get
:data:`~rctcert.bounds.parameters.VECTOR_FACTOR` times more."""

CHUNK_FLOATS = 1 << 22
"""Floats (32 MiB) one per-configuration array of a chunk may take: the chunk is the
largest number of configurations (at most 256) whose Christoffel tensors per body, or
whose norms at the vertices enumerated, fit in it (:meth:`BoundEngine.chunk_size`)."""



@dataclass
class _Chunk:
    """Per-configuration values of one chunk (arrays of length N)."""

    values: dict[str, np.ndarray]
    witness: dict[str, dict[str, np.ndarray]]


class BoundEngine:
    """Computes every bound constant at batches of configurations.

    Args:
        problem: The resolved spec and robot.
        basis: The symbolic model's batched evaluator (built from ``problem.robot``).
        exact_limit: Parameter vertices enumerated exactly before the sound bound is used.
        velocity_budget: Matrix norms per configuration the enumeration of the velocity
            vertices may cost, per constant, before the grouped bound is used
            (:class:`~rctcert.bounds.velocity.VelocityBox`).

    """

    def __init__(self, problem: Problem, basis: Basis, *, exact_limit: int = EXACT_LIMIT,
                 velocity_budget: int = VELOCITY_BUDGET):
        self.p = problem
        self.basis = basis
        self.exact_limit = exact_limit
        u = problem.spec.uncertainty
        n = problem.robot.dof
        self.n = n
        self.n_bodies = len(basis.body_names)  # the terms of M: bodies, then the armature
        self.x = float(u.mass_scale)
        self.m_lo, self.m_hi = (float(v) for v in u.payload_mass)
        self.has_payload = self.m_hi > 0
        a = float(u.payload_offset)
        corners = box_vertices(np.full(3, a)) if a > 0 else np.zeros((1, 3))
        self.payload_positions = (np.vstack([np.zeros(3), corners, -corners]) if a > 0
                                  else corners)
        check_vertex_budget(problem.qdot_max, problem.spec.source)
        self.velocity = VelocityBox(problem.qdot_max, velocity_budget)
        self.velocity_vertices = (self.velocity.vertices if self.velocity.vertices is not None
                                  else np.zeros((0, n)))
        """Every velocity vertex up to sign when they fit the budget, else empty (no
        constant enumerates them; witnesses are decoded by ``velocity.vertex``)."""
        self.accel_box = VelocityBox(problem.qd_ddot_max, exact_limit * VECTOR_FACTOR)
        self.accel_vertices = (self.accel_box.vertices if self.accel_box.vertices is not None
                               else np.zeros((0, n)))
        """The q̈_d box's vertices up to sign, or empty above the vector budget (then
        sup‖ΔM q̈_d‖ takes the grouped bound, :func:`~rctcert.bounds.parameters.delta_m_accel`)."""
        self.friction_norm = float(
            vector_norm(problem.viscous * problem.qdot_max) + vector_norm(problem.coulomb)
            + u.disturbance
        )
        self.qd_dot_norm = float(vector_norm(problem.qd_dot_max))
        self.radii = np.concatenate([np.full(self.n_bodies, self.x),
                                     [0.5 * (self.m_hi - self.m_lo)]])
        self.m_mid = 0.5 * (self.m_hi + self.m_lo)
        n_vertices = 2 ** int(np.count_nonzero(self.radii > 0))
        self.params_exact = n_vertices * self.velocity.count <= exact_limit
        # Matrix norms per velocity vertex of ‖ΔC‖ (and of ‖AΔC‖ in the split): one per
        # parameter vertex, or the centre, every body and the payload (triangle inequality).
        self.dc_norms = n_vertices if self.params_exact else self.n_bodies + 2
        self.dc_velocity_exact = self.velocity.exact(self.dc_norms)
        self.accel_exact = n_vertices * self.accel_box.count <= exact_limit * VECTOR_FACTOR
        self.gravity_exact = n_vertices <= exact_limit * VECTOR_FACTOR
        self.residual = ResidualBound(
            x=self.x, m_lo=self.m_lo, m_hi=self.m_hi, radii=self.radii,
            accel_max=problem.qd_ddot_max, velocity_vertices=self.velocity_vertices,
            velocity=None if self.dc_velocity_exact else self.velocity,
            qd_dot_norm=self.qd_dot_norm, friction=problem.viscous * problem.qdot_max
            + problem.coulomb, disturbance=float(u.disturbance),
            exact_vectors=exact_limit * VECTOR_FACTOR, params_exact=self.params_exact)
        available()  # build the small-eigenproblem kernels once, before workers fork
        self.controller = Controller.of(problem)

    def eigenproblems_per_configuration(self) -> int:
        """Small symmetric eigenproblems (n×n) the engine solves per configuration.

        The engine's cost is dominated by these; the count makes benchmarks comparable.
        """
        p = max(1, len(self.payload_positions) if self.has_payload else 1)
        v = self.velocity_evaluated(1)
        k = int(np.count_nonzero(self.radii > 0))
        delta_c = p * self.velocity_evaluated(self.dc_norms) * (
            2**k if self.params_exact else k + 1) + (0 if self.params_exact else 2 * p)
        # M_max and κ_relax per payload position, σ, M_c, C_c and Ṁ_c per velocity vertex.
        return 2 * p + 1 + 1 + 2 * v + delta_c

    def velocity_evaluated(self, norms_per_vertex: int) -> int:
        """Velocity vertices evaluated per configuration by a constant of that cost."""
        vb = self.velocity
        if vb.exact(norms_per_vertex):
            return vb.count
        s, m = vb.group_size(norms_per_vertex), len(vb.active)
        return (m // s) * 2 ** (s - 1) + (2 ** (m % s - 1) if m % s else 0)

    def chunk_size(self) -> int:
        """Configurations per chunk: at most 256, fewer for a long chain.

        Fewer when a chunk's largest arrays (the bodies' Christoffel tensors, the norms at
        the velocity vertices enumerated, in both transforms of the split) would exceed
        :data:`CHUNK_FLOATS`.
        """
        n = self.n
        tensors = 2 * (self.n_bodies + 2) * n**3
        norms = 2 * self.dc_norms * self.velocity_evaluated(self.dc_norms)
        return int(min(256, max(8, CHUNK_FLOATS // max(tensors, norms, 1))))

    # -- one chunk ------------------------------------------------------------------------
    def evaluate(self, qs: np.ndarray, need: Collection[str] | None = None) -> _Chunk:
        """Every constant's per-configuration value at ``qs`` (N, n).

        With ``need`` (constant names), the costly parts no named constant depends on are
        skipped (κ_relax; ‖C_c‖ and ‖Ṁ_c‖; ‖ΔC‖ unless it or ``w_max`` is named; ``w_max``):
        a search that reads one value pays only for it (issue 13). What is computed is the
        same arithmetic either way, so the values named are the same; the eigenvalue
        constants of M and M_c are always there (they are cheap).
        """
        def want(*names: str) -> bool:
            return need is None or any(k in need for k in names)

        bt = self.basis.bodies(qs)
        m0, dm0, g0 = bt.M.sum(axis=1), bt.dM.sum(axis=1), bt.g.sum(axis=1)
        mc, dmc, gamma_c, gc = self.controller.batch(m0, dm0, g0)
        vals: dict[str, np.ndarray] = {}
        wit: dict[str, dict[str, np.ndarray]] = {}

        payloads = ([self.basis.payload(qs, c) for c in self.payload_positions]
                    if self.has_payload else [])

        # M_max and kappa_relax: all-upper vertex, worst payload position (convex in c).
        m_up = (1 + self.x) * m0
        m_hi = [m_up + self.m_hi * pt.M[:, 0] for pt in payloads] or [m_up]
        lam_max = np.stack([sym_eig_extremes(m)[1] for m in m_hi])
        vals["M_max"] = lam_max.max(axis=0)
        wit["M_max"] = {"payload_position": worst_index(lam_max, axis=0)}

        # sigma: all-lower vertex. The payload only adds inertia; at m_lo > 0 with an offset
        # cube its position enters non-convexly, so it is left out there (a sound lower bound).
        m_lo = (1 - self.x) * m0
        if self.m_lo > 0 and len(self.payload_positions) == 1:
            m_lo = m_lo + self.m_lo * payloads[0].M[:, 0]
        vals["sigma"] = sym_eig_extremes(m_lo)[0]
        vals["Minv_max"] = 1.0 / vals["sigma"]

        vals["sigma_c"], vals["Mc_max"] = sym_eig_extremes(mc)
        vals["Mcinv_max"] = 1.0 / vals["sigma_c"]
        vals["kappa_life"] = vals["M_max"] / vals["sigma_c"]
        wit["kappa_life"] = wit["M_max"]

        if want("kappa_relax"):
            chol = np.linalg.cholesky(mc)
            relax = []
            for m in m_hi:
                half = np.linalg.solve(chol, np.swapaxes(np.linalg.solve(chol, m), -1, -2))
                relax.append(sym_eig_extremes(0.5 * (half + np.swapaxes(half, -1, -2)))[1])
            relax_arr = np.stack(relax)
            vals["kappa_relax"] = relax_arr.max(axis=0)
            wit["kappa_relax"] = {"payload_position": worst_index(relax_arr, axis=0)}

        # Velocity-vertex constants: C_c, Ṁ_c (every vertex, or the grouped bound).
        v = self.velocity_vertices
        # VelocityBox.sup enumerates every vertex within the budget (attained = value).
        if want("Cc_max", "Mcdot_max"):
            one = np.ones(1)
            for key, x, sym in (("Cc_max", gamma_c, False), ("Mcdot_max", dmc, True)):
                res = self.velocity.sup(x[:, None], one, symmetric=sym)
                vals[key], wit[key] = res.value, {"qdot": res.index}
                vals[f"_{key}_attained"] = res.attained

        # ΔC over velocity vertices and the parameter box.
        if want("dC_max", "w_max"):
            dc, dc_att, dc_which = delta_c(self, bt, gamma_c, payloads, v)
            worst_pos = worst_index(dc, axis=0)
            rows = np.arange(len(qs))
            vals["dC_max"] = dc.max(axis=0)
            wit["dC_max"] = {"payload_position": worst_pos, "qdot": dc_which[worst_pos, rows]}
            vals["_dC_attained"] = dc_att.max(axis=0)

        # w: the norm inequality and the Neumann split, the smaller (rctcert.bounds.wbound).
        if want("w_max"):
            w_values(self, bt, m0, mc, dm0, g0, gc, gamma_c, payloads, vals)
        return _Chunk(vals, wit)

    # -- the whole sample -----------------------------------------------------------------
    def run(self, qs: np.ndarray, *, chunk: int | None = None, workers: int | None = None,
            progress: Callable[[int, int], None] | None = None) -> dict[str, Bound]:
        """All bound constants over the samples ``qs`` (N, n), with witnesses.

        Args:
            qs: Configurations, ``(N, n)``.
            chunk: Configurations evaluated together (memory grows linearly with it);
                default :meth:`chunk_size`. The result does not depend on it.
            workers: Processes to spread the chunks over (default: the usable cores). The
                result does not depend on it: chunks are pure and reassembled in order.
            progress: Called as ``progress(done, total)`` after each chunk.

        """
        chunks = list(_chunks(len(qs), chunk or self.chunk_size()))
        workers = min(default_workers() if workers is None else workers, len(chunks))
        parts: list[_Chunk] = []
        if workers > 1 and "fork" in multiprocessing.get_all_start_methods():
            global _WORKER_ENGINE
            _WORKER_ENGINE = self
            try:
                with multiprocessing.get_context("fork").Pool(workers) as pool:
                    jobs = pool.imap(_evaluate_in_worker, (qs[lo:hi] for lo, hi in chunks))
                    for (_, hi), part in zip(chunks, jobs, strict=True):
                        parts.append(part)
                        if progress is not None:
                            progress(hi, len(qs))
            finally:
                _WORKER_ENGINE = None
        else:
            for _, (lo, hi) in enumerate(chunks):
                parts.append(self.evaluate(qs[lo:hi]))
                if progress is not None:
                    progress(hi, len(qs))
        values = {k: np.concatenate([c.values[k] for c in parts]) for k in parts[0].values}
        witness = {
            name: {k: np.concatenate([c.witness[name][k] for c in parts]) for k in w}
            for name, w in parts[0].witness.items()
        }
        self.w_terms = values.pop("_w_terms")
        self.w_split = w_split_rows(values.pop("_w_norm"), values.pop("_w_split"))
        self.dC_attained = values.pop("_dC_attained")
        self.velocity_attained = {k: values.pop(f"_{k}_attained") for k in ("Cc_max",
                                                                             "Mcdot_max")}
        return {c.name: self._bound(c, values[c.name], witness.get(c.name, {}), qs)
                for c in CONSTANTS}

    def _bound(self, c: ConstantDef, per_sample: np.ndarray, wit: dict[str, np.ndarray],
               qs: np.ndarray) -> Bound:
        idx = int(worst_index(per_sample, largest=c.kind == "sup"))
        at: dict[str, Any] = {"sample": idx, "q": _by_joint(self.p.joint_names, qs[idx])}
        if "qdot" in wit:
            at["qdot"] = _by_joint(self.p.joint_names, self.velocity.vertex(wit["qdot"][idx]))
        if "payload_position" in wit and self.has_payload:
            at["payload_offset"] = self.payload_positions[wit["payload_position"][idx]].tolist()
        method, basis = method_of(self, c.name)
        if c.name in ("M_max", "kappa_life", "kappa_relax") and self.has_payload:
            at["payload_mass"] = self.m_hi
        if self.x > 0 and c.name in ("M_max", "kappa_life", "kappa_relax"):
            at["mass_scale"] = 1 + self.x
        if self.x > 0 and c.name in ("sigma", "Minv_max"):
            at["mass_scale"] = 1 - self.x
        attained = None
        if c.name == "dC_max" and method == Method.SOUND:
            attained = float(self.dC_attained[idx])
        if c.name in ("Cc_max", "Mcdot_max") and method == Method.SOUND:
            attained = float(self.velocity_attained[c.name][idx])
        value = float(per_sample.max() if c.kind == "sup" else per_sample.min())
        terms = w_terms(self.w_terms[idx]) if c.name == "w_max" else None
        split = w_split(self.w_split[idx]) if c.name == "w_max" else None
        return Bound(c.name, value, method, basis, Witness.from_dict(at), per_sample, attained,
                     terms, split)

_WORKER_ENGINE: BoundEngine | None = None
"""The engine a forked worker evaluates with (inherited from the parent at fork)."""


def _evaluate_in_worker(qs: np.ndarray) -> _Chunk:
    assert _WORKER_ENGINE is not None
    return _WORKER_ENGINE.evaluate(qs)


def default_workers() -> int:
    """Usable cores (``RCTCERT_WORKERS`` overrides)."""
    env = os.environ.get("RCTCERT_WORKERS")
    if env:
        return max(1, int(env))
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def _chunks(total: int, size: int) -> Iterator[tuple[int, int]]:
    for lo in range(0, total, size):
        yield lo, min(total, lo + size)


def _by_joint(names: tuple[str, ...], values: np.ndarray) -> dict[str, float]:
    return {n: float(v) for n, v in zip(names, values, strict=True)}


__all__ = ["EXACT_LIMIT", "BoundEngine", "default_workers", "w_split", "w_split_rows",
           "w_terms"]
