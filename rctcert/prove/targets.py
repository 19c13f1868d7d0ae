"""The matrix functions of q whose extremes give the M-family constants of a Problem.

The uncertainty enters as the sampled engine (:mod:`rctcert.bounds.engine`) handles it:
``M = Σ s_k M_k + m_p M_p(c)`` with every term ⪰ 0, so M is Loewner-monotone in the
scales s_k ∈ [1 − x, 1 + x] and the payload mass m_p ∈ [m_lo, m_hi]. Every scale at one
end makes the bodies' sum ``(1 ± x) M_nom`` exactly (M_nom: the URDF's M), so

* sup λ_max: ``(1 + x) λ_max(M_nom + m⁺ M_p(c))`` with ``m⁺ ≥ m_hi / (1 + x)`` (rounded
  up: monotone), maximised over the payload offset cube's corners (λ_max is convex in c);
* inf λ_min: ``(1 − x) λ_min(M_nom)``, the payload dropped (it only adds inertia), or with
  ``m⁻ ≤ m_lo / (1 − x)`` at its single position when m_lo > 0 and the offset is 0;
* κ_relax = sup λ_max(M_c^-½ M M_c^-½) = sup λ_max(L⁻¹ M Lᵀ⁻¹) for any L Lᵀ = M_c (both
  are similar to M_c⁻¹M), L the Cholesky factor of M_c(q) written in SX: ``(1 + x)`` times
  that of ``M_nom + m⁺ M_p(c)``, over the same corners.

The scale factor is applied to the proven bound afterwards, with outward rounding (here
:func:`scale_up`, :func:`scale_down`), so no scaled constant enters a graph. Each model is
a :class:`~rctcert.prove.family.MatrixSpec`: the body-frame CRBA of
:mod:`rctcert.prove.model` of a pinocchio model (the payload added to its joint's body
by pinocchio's inertia sum, in floating point: model.py's caveat about constants).
"""

from __future__ import annotations

import functools
import hashlib
from collections.abc import Sequence

import casadi as ca
import numpy as np
import pinocchio as pin

from rctcert.bounds.vertices import box_vertices, sign_patterns
from rctcert.dynamics.symbolic import ARMATURE, armature_term, inertial_bodies
from rctcert.problem import Problem
from rctcert.prove import intervals as iv
from rctcert.prove.family import MatrixSpec
from rctcert.prove.model import crba, structural_floor
from rctcert.prove.pencil import PencilSpec, liftable
from rctcert.prove.velocity import VelocitySpec
from rctcert.prove.wbound import WSpec


def scale_up(factor: float, value: float) -> float:
    """A float ≥ (real) factor · value, for factor > 0."""
    return float(iv.up(np.array(factor * value)))


def scale_down(factor: float, value: float) -> float:
    """A float ≤ (real) factor · value, for factor > 0."""
    return float(iv.down(np.array(factor * value)))


def factors(problem: Problem) -> tuple[float, float]:
    """Floats ``f⁺ ≥ 1 + x`` and ``f⁻ ≤ 1 − x`` (x: ``uncertainty.mass_scale``)."""
    x = float(problem.spec.uncertainty.mass_scale)
    return float(iv.up(np.array(1.0 + x))), float(iv.down(np.array(1.0 - x)))


def payload_positions(problem: Problem) -> np.ndarray:
    """The payload offsets the sup is taken over (m, payload frame): the cube's corners."""
    a = float(problem.spec.uncertainty.payload_offset)
    return a * sign_patterns(3) if a > 0 else np.zeros((1, 3))


def with_payload(problem: Problem, mass: float, offset: np.ndarray) -> pin.Model:
    """The nominal pinocchio model with a point mass (kg) at ``offset`` (payload frame)."""
    model = pin.Model(problem.robot.model)
    if mass > 0:
        j = problem.robot.payload_joint
        lever = problem.robot.payload_placement.act(np.asarray(offset, float))
        model.inertias[j] = model.inertias[j] + pin.Inertia(mass, lever, np.zeros((3, 3)))
    return model


def _cholesky(a: ca.SX) -> ca.SX:
    """The lower Cholesky factor of a symmetric SX matrix (structural zeros stay zero)."""
    n = a.shape[0]
    low = ca.SX.zeros(n, n)
    for j in range(n):
        d = a[j, j] - sum((low[j, k] * low[j, k] for k in range(j)), ca.SX(0))
        low[j, j] = ca.sqrt(d)
        for i in range(j + 1, n):
            off = a[i, j] - sum((low[i, k] * low[j, k] for k in range(j)), ca.SX(0))
            low[i, j] = off / low[j, j]
    return low


def _forward(low: ca.SX, b: ca.SX) -> ca.SX:
    """L⁻¹ B by forward substitution, L lower triangular."""
    n, m = b.shape
    x = ca.SX.zeros(n, m)
    for col in range(m):
        for i in range(n):
            acc = b[i, col] - sum((low[i, k] * x[k, col] for k in range(i)), ca.SX(0))
            x[i, col] = acc / low[i, i]
    return x


def relative(mc: ca.SX, m: ca.SX) -> ca.SX:
    """``L⁻¹ M Lᵀ⁻¹`` with ``L Lᵀ = M_c``, symmetric node by node (upper triangle mirrored)."""
    low = _cholesky(mc)
    k = _forward(low, _forward(low, m).T)
    n = m.shape[0]
    out = ca.SX.zeros(n, n)
    for i in range(n):
        for j in range(i, n):
            out[i, j] = out[j, i] = k[i, j]
    return out


class Models:
    """The SX models of one Problem on a shared symbol q.

    Args:
        problem: The resolved spec and robot.

    """

    def __init__(self, problem: Problem):
        self.problem = problem
        u = problem.spec.uncertainty
        self.x = float(u.mass_scale)
        self.m_lo, self.m_hi = (float(v) for v in u.payload_mass)
        self.f_up, self.f_down = factors(problem)
        self.positions = payload_positions(problem)
        self.q = ca.SX.sym("q", problem.robot.dof)
        from rctcert.dynamics.symbolic import _joints

        self.revolute = tuple(j.revolute for j in _joints(problem.robot.model))
        self.nominal = crba(problem.robot.model, self.q)
        # m⁺ ≥ m_hi/(1 + x): M_up = (1 + x)(M_nom + (m_hi/(1 + x)) M_p) ⪯ (1 + x)(M_nom + m⁺ M_p).
        self.m_plus = float(iv.up(np.array(self.m_hi / (1.0 + self.x)))) if self.m_hi > 0 else 0.0
        self.m_minus = (float(iv.down(np.array(self.m_lo / (1.0 - self.x))))
                        if self.m_lo > 0 and len(self.positions) == 1 else 0.0)

    def spec(self, name: str, expr: ca.SX, floor: float = -np.inf) -> MatrixSpec:
        """``expr`` (a function of :attr:`q`) as a member, with a proven λ_min floor."""
        return MatrixSpec.of(name, self.q, expr, self.revolute, floor=floor)

    @functools.cached_property
    def floor(self) -> float:
        """A λ_min floor over every q shared by M_nom, M_nom + m⁻M_p and diag M_nom.

        :func:`~rctcert.prove.model.structural_floor` of the model with the payload's
        lower mass added (a payload only adds inertia; the diagonal of a matrix is at least
        its λ_min); −∞ without armature on every drive.
        """
        model = (with_payload(self.problem, self.m_minus, self.positions[0])
                 if self.m_minus > 0 else self.problem.robot.model)
        return min(structural_floor(model), structural_floor(self.problem.robot.model))

    def upper(self) -> list[ca.SX]:
        """``M_nom + m⁺ M_p(c)`` per payload corner (just M_nom without a payload)."""
        if self.m_plus == 0:
            return [self.nominal]
        return [crba(with_payload(self.problem, self.m_plus, c), self.q) for c in self.positions]

    def lower(self) -> ca.SX:
        """``M_nom + m⁻ M_p(c₀)`` (m⁻ = 0 unless m_lo > 0 at a single position)."""
        if self.m_minus == 0:
            return self.nominal
        return crba(with_payload(self.problem, self.m_minus, self.positions[0]), self.q)

    def controller(self) -> ca.SX | None:
        """M_c(q) in SX for a nominal or diagonal controller; None for a constant one."""
        inertia = self.problem.spec.controller.inertia
        if inertia == "nominal":
            return self.nominal
        if inertia == "diagonal":
            return ca.diag(ca.diag(self.nominal))
        return None

    @functools.cached_property
    def pencil(self) -> PencilSpec | None:
        """κ_relax's generalised eigenvalue problem λ_max(M_c⁻¹ M_up), built once.

        None for a constant controller, or where its graphs do not lift
        (:mod:`rctcert.prove.pencil`).
        """
        mc = self.controller()
        if mc is None:
            return None
        pencil = PencilSpec.of("M_c^-1 (M nominal + m+ M_p)", self.q, mc, self.upper(),
                               self.revolute)
        return pencil if liftable(pencil) else None

    def velocity_vertices(self) -> np.ndarray:
        """The velocity box's vertices up to sign (P, n; rad/s or m/s), as the engine's."""
        return box_vertices(self.problem.qdot_max)

    def bodies(self) -> list[tuple[str, ca.SX]]:
        """``M_k(q)``, the inertia matrix of one body alone, per body with inertia.

        The bodies are the engine's (:class:`rctcert.dynamics.symbolic.Basis`); each is the
        CRBA with that body's scale 1, the others 0. Built once (ΔC's and ΔM's triangle
        bounds both use them: 40 CRBAs, 2.7 s, on a 20-joint tree).
        """
        return list(self._bodies)

    @functools.cached_property
    def _bodies(self) -> tuple[tuple[str, ca.SX], ...]:
        model = self.problem.robot.model
        return tuple((name, crba(model, self.q, scales=s, armature=a))
                     for name, s, a in body_scales(model))

    def payload_model(self) -> pin.Model:
        """The robot with a 1 kg point mass at the payload frame's origin as its only mass."""
        model = pin.Model(self.problem.robot.model)
        for j in range(1, model.njoints):
            model.inertias[j] = pin.Inertia.Zero()
        model.armature = np.zeros(model.nv)
        j = self.problem.robot.payload_joint
        lever = self.problem.robot.payload_placement.act(np.zeros(3))
        model.inertias[j] = pin.Inertia(1.0, lever, np.zeros((3, 3)))
        return model

    def payload_unit(self) -> ca.SX:
        """``M_p(q)`` of a 1 kg point mass at the payload frame's origin (no offset), alone."""
        return crba(self.payload_model(), self.q)

    def constant(self) -> np.ndarray:
        """The constant controller's M_c: pinocchio's CRBA at the region's centre (kg·m²)."""
        model = self.problem.robot.model
        m = pin.crba(model, model.createData(), self.problem.q_centre)
        return np.triu(m) + np.triu(m, 1).T


def body_scales(model: pin.Model) -> list[tuple[str, np.ndarray, float]]:
    """``(name, scales, armature factor)`` per scaled term of M: its scale 1, the others 0.

    The terms of the engine's :class:`rctcert.dynamics.symbolic.Basis`, in its order: each
    body with inertia (named by its joint), then the drives' rotor inertias
    (:data:`~rctcert.dynamics.symbolic.ARMATURE`) when the model has any.
    """
    out = []
    for j in inertial_bodies(model):
        scales = np.zeros(model.nv)
        scales[j - 1] = 1.0
        out.append((str(model.names[j]), scales, 0.0))
    if armature_term(model) is not None:
        out.append((ARMATURE, np.zeros(model.nv), 1.0))
    return out


def digest(specs: Sequence[MatrixSpec | VelocitySpec | WSpec | PencilSpec]) -> str:
    """SHA-256 of the members' serialised CasADi functions (what a proof was proven for).

    A velocity spec adds its kind, weights and velocity vertices, a w spec its gravity and
    ΔM terms, weights, q̈_d vertices, σ members and ΔC spec (their fingerprints).
    """
    h = hashlib.sha256()
    for s in specs:
        if isinstance(s, MatrixSpec):
            h.update(s.name.encode())
            if np.isfinite(s.floor):  # (none: the digest of a proof made before floors)
                h.update(f"floor {s.floor!r}".encode())
            h.update(s.function.serialize().encode())
        else:
            h.update(s.fingerprint())
    return h.hexdigest()
