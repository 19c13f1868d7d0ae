"""The states a check is run at, and their matrices.

A *state* is a configuration q, a velocity q̇ and a real robot (mass scales, payload mass
and position). Its matrices (the real M and Coriolis matrix C, the controller's M_c and
C_c) come from the same CasADi mirror and controller model as the bound engine's, so a
check and the closed-form thresholds see the same robot. :class:`StateModel` evaluates
them in batches and lists the velocity and parameter vertices the worst states are chosen
from (:mod:`rctcert.checks.worst_states`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from rctcert.bounds.blocks import independent_blocks
from rctcert.bounds.budget import use_blocks
from rctcert.bounds.engine import BoundEngine
from rctcert.bounds.vertices import box_vertices, sign_patterns
from rctcert.checks.lmi import Cor2
from rctcert.dynamics.symbolic import Basis, BodyTerms, christoffel
from rctcert.problem import Problem
from rctcert.ties import worst_index

PARAM_BUDGET = 256
"""Parameter-box vertices (times payload positions) above which only the all-upper,
all-lower and single-flip vertices are candidates (:meth:`StateModel.param_vertices`)."""
BLOCK_VELOCITY_LIMIT = 256
"""Velocity vertices (both signs) of a tree's whole box above which the worst velocity is
chosen block by block instead of over every vertex
(:func:`rctcert.checks.worst_states.select_states`)."""
CHAIN_VELOCITY_LIMIT = 1024
"""Velocity vertices (both signs) of a chain's box above which the worst velocity is
chosen group by group of joints (a local search) instead of over every vertex."""
SCREEN_CACHE_DOUBLES = 1 << 24
"""Doubles (128 MiB) of per-configuration terms :meth:`StateModel._screening_terms` keeps."""
GROUP_JOINTS = 8
"""Most joints of one group of that local search (2^8 vertices, both signs, per group)."""


@dataclass(frozen=True)
class States:
    """A batch of N states and their matrices (SI units).

    Attributes:
        q, qdot: (N, n) configuration and velocity.
        scales: (N, K) mass scale per inertial body.
        payload_mass: (N,) kg.
        payload_offset: (N, 3) m, in the payload frame.
        M, C: (N, n, n) the real robot's inertia and Coriolis (Christoffel) matrices.
        Mc, Cc: (N, n, n) the controller's.
        origin: Why each state was chosen (``witness:<bound>`` or ``top:<score>``).
        score: The screening score (quick Corollary 2 gain bound), 1/s.

    """

    q: np.ndarray
    qdot: np.ndarray
    scales: np.ndarray
    payload_mass: np.ndarray
    payload_offset: np.ndarray
    M: np.ndarray
    C: np.ndarray
    Mc: np.ndarray
    Cc: np.ndarray
    origin: tuple[str, ...]
    score: np.ndarray

    def __len__(self) -> int:
        return len(self.q)

    def cor2(self, mu: float) -> Cor2:
        """Corollary 2's data at these states."""
        return Cor2(self.M, self.Mc, self.Cc, mu)

    def entry(self, i: int, joint_names: tuple[str, ...]) -> dict[str, Any]:
        """State ``i`` as a JSON-ready dict."""
        return {
            "origin": self.origin[i],
            "q": dict(zip(joint_names, self.q[i].tolist(), strict=True)),
            "qdot": dict(zip(joint_names, self.qdot[i].tolist(), strict=True)),
            "mass_scales": self.scales[i].tolist(),
            "payload_mass": float(self.payload_mass[i]),
            "payload_offset": self.payload_offset[i].tolist(),
        }


class StateModel:
    """Evaluates the matrices of states in batches (mirror + the engine's controller)."""

    def __init__(self, problem: Problem, basis: Basis | None = None):
        robot = problem.robot
        self.problem = problem
        self.basis = basis or Basis(robot.model, robot.payload_joint, robot.payload_placement)
        self.engine = BoundEngine(problem, self.basis)
        self.n = robot.dof
        self.n_bodies = len(self.basis.body_names)
        # A tree whose whole velocity box is large, or a long chain: the worst velocity is
        # chosen block by block, each dynamically independent block split into groups of
        # at most GROUP_JOINTS joints (worst_states.select_states); None to score every
        # vertex of the box.
        blocks = independent_blocks(robot.model) if use_blocks() else []
        whole = 2 * self.engine.velocity.count
        self.tree = len(blocks) >= 2
        parts = blocks if self.tree else [list(range(self.n))]
        groups = [b[lo:lo + GROUP_JOINTS] for b in parts for lo in range(0, len(b),
                                                                         GROUP_JOINTS)]
        limit = BLOCK_VELOCITY_LIMIT if self.tree else CHAIN_VELOCITY_LIMIT
        self.blocks: list[list[int]] | None = (
            groups if len(groups) >= 2 and whole > limit else None)
        self._screen_cache: dict[bytes, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

    def evaluate(self, q: np.ndarray, qdot: np.ndarray, scales: np.ndarray,
                 payload_mass: np.ndarray, payload_offset: np.ndarray,
                 origin: tuple[str, ...] | None = None,
                 score: np.ndarray | None = None) -> States:
        """The matrices of N states (every argument has N rows)."""
        q, qdot = np.atleast_2d(q).astype(float), np.atleast_2d(qdot).astype(float)
        m, dm, mc, cc = self._matrices(q, qdot, scales, payload_mass, payload_offset,
                                       real_coriolis=True)
        assert dm is not None
        c = np.einsum("nijk,nk->nij", christoffel(dm), qdot)
        size = len(q)
        return States(q, qdot, np.asarray(scales, float), np.asarray(payload_mass, float),
                      np.atleast_2d(payload_offset).astype(float), m, c, mc, cc,
                      origin or ("given",) * size,
                      np.full(size, np.nan) if score is None else score)

    def cor2(self, q: np.ndarray, qdot: np.ndarray, scales: np.ndarray,
             payload_mass: np.ndarray, payload_offset: np.ndarray) -> Cor2:
        """Corollary 2's data only (no real Coriolis matrix): cheaper, for screening."""
        m, _, mc, cc = self._matrices(np.atleast_2d(q), np.atleast_2d(qdot), scales,
                                      payload_mass, payload_offset, real_coriolis=False)
        return Cor2(m, mc, cc, float(self.problem.spec.controller.mu))

    def _matrices(self, q: np.ndarray, qdot: np.ndarray, scales: np.ndarray,
                  payload_mass: np.ndarray, payload_offset: np.ndarray, *,
                  real_coriolis: bool
                  ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray, np.ndarray]:
        """M, ∂M/∂q (if asked), M_c and C_c; the model is evaluated once per distinct q.

        Screening (no real Coriolis matrix) at rest needs M alone (``Basis.masses``);
        screening at velocities reuses each configuration's terms across calls
        (:meth:`_screening_terms`).
        """
        uq, inv = np.unique(q, axis=0, return_inverse=True)
        inv = inv.reshape(-1)
        dm_k = gamma_c = None
        if real_coriolis:
            bt, mc, gamma_c = self._model_terms(uq)
            m_k, dm_k = bt.M, bt.dM
        elif not np.any(qdot):  # C_c = 0
            m_k = self.basis.masses(uq)
            mc = self.engine.controller.batch_mass(m_k.sum(axis=1))
        else:
            m_k, mc, gamma_c = self._screening_terms(uq)
        m = np.einsum("nk,nkij->nij", scales, m_k[inv])
        dm = np.einsum("nk,nkijl->nijl", scales, dm_k[inv]) if dm_k is not None else None
        offsets = np.broadcast_to(np.asarray(payload_offset, float), (len(q), 3))
        mass = np.broadcast_to(np.asarray(payload_mass, float), (len(q),))
        for off in np.unique(offsets, axis=0):
            rows = np.flatnonzero(np.all(offsets == off, axis=1) & (mass > 0))
            if len(rows):
                pt = self.basis.payload(uq, off)
                m[rows] += mass[rows, None, None] * pt.M[inv[rows], 0]
                if dm is not None:
                    dm[rows] += mass[rows, None, None, None] * pt.dM[inv[rows], 0]
        cc = (np.zeros_like(m) if gamma_c is None
              else np.einsum("nijk,nk->nij", gamma_c[inv], qdot))
        return m, dm, np.array(mc)[inv], cc

    def _model_terms(self, uq: np.ndarray) -> tuple[BodyTerms, np.ndarray, np.ndarray]:
        """The bodies' terms at ``uq``, M_c and C_c's Christoffel symbols (the controller's)."""
        bt = self.basis.bodies(uq)
        mc, _, gamma_c, _ = self.engine.controller.batch(bt.M.sum(axis=1), bt.dM.sum(axis=1),
                                                         bt.g.sum(axis=1))
        return bt, mc, gamma_c

    def _screening_terms(self, uq: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per distinct configuration: the bodies' M_k, M_c and C_c's Christoffel symbols.

        Kept across calls (up to :data:`SCREEN_CACHE_DOUBLES`): the block-wise velocity
        search screens the same candidate configurations at every group's vertices, and
        on a long chain the model's evaluation is the cost (20 joints, in CasADi's
        virtual machine: ~50 ms per configuration, evaluated ~180 times over).
        """
        keys = [row.tobytes() for row in uq]
        missing = [i for i, k in enumerate(keys) if k not in self._screen_cache]
        if missing:
            bt, mc, gamma_c = self._model_terms(uq[missing])
            size = bt.M[0].size + mc[0].size + gamma_c[0].size
            if size * (len(self._screen_cache) + len(missing)) > SCREEN_CACHE_DOUBLES:
                self._screen_cache.clear()
            for j, i in enumerate(missing):
                self._screen_cache[keys[i]] = (bt.M[j], np.array(mc[j]), gamma_c[j])
        terms = [self._screen_cache[k] for k in keys]
        return (np.stack([t[0] for t in terms]), np.stack([t[1] for t in terms]),
                np.stack([t[2] for t in terms]))

    # -- the parameter and velocity vertices --------------------------------------------
    def velocity_vertices(self, idx: list[int] | None = None) -> np.ndarray:
        """Every vertex of the velocity box, both signs, (V, n).

        With ``idx``, the vertices of those joints' box only, (V, len(idx)).
        """
        half = (self.engine.velocity_vertices if idx is None
                else box_vertices(self.problem.qdot_max[idx]))
        both = np.vstack([half, -half])
        return np.unique(both, axis=0)

    def upper_vertex(self, qs: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """All-upper mass vertex per configuration, the payload where λmax(M) is largest."""
        e = self.engine
        nq = len(qs)
        scales = np.full((nq, self.n_bodies), 1 + e.x)
        mass = np.full(nq, e.m_hi)
        positions = e.payload_positions if e.has_payload else np.zeros((1, 3))
        if len(positions) == 1:
            return scales, mass, np.repeat(positions, nq, axis=0)
        lam = np.stack([np.linalg.eigvalsh(self.cor2(
            qs, np.zeros_like(qs), scales, mass, np.repeat(c[None], nq, axis=0)).M)[:, -1]
            for c in positions])
        return scales, mass, positions[worst_index(lam, axis=0)]

    def param_vertices(self, budget: int = PARAM_BUDGET) -> tuple[np.ndarray, np.ndarray,
                                                                   np.ndarray, str]:
        """Parameter candidates: (scales (P, K), payload mass (P,), offset (P, 3), basis).

        Every vertex of the box (times every payload position of the engine) when they
        fit in ``budget``, else the all-upper, all-lower and single-flip vertices.
        """
        e = self.engine
        k = self.n_bodies
        active = [i for i in range(k + 1) if e.radii[i] > 0]
        positions = e.payload_positions if e.has_payload else np.zeros((1, 3))
        if 2 ** len(active) * len(positions) <= budget:
            signs = np.zeros((2 ** len(active), k + 1))
            signs[:, active] = sign_patterns(len(active))
            how = "every vertex of the parameter box"
        else:
            flips = -np.ones((k + 1, k + 1)) + 2 * np.eye(k + 1)
            signs = np.vstack([np.ones(k + 1), -np.ones(k + 1), -flips])
            how = ("the all-upper, all-lower and single-flip vertices (the box has "
                   f"{2 ** len(active)} vertices, above the budget of {budget})")
        scales = 1 + e.x * signs[:, :k]
        mass = e.m_mid + e.radii[k] * signs[:, k]
        p = len(signs)
        scales = np.repeat(scales, len(positions), axis=0)
        mass = np.repeat(mass, len(positions))
        offsets = np.tile(positions, (p, 1))
        return scales, mass, offsets, how



__all__ = ["BLOCK_VELOCITY_LIMIT", "PARAM_BUDGET", "StateModel", "States"]
