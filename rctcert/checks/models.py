"""The two models a check compares: a real robot from the uncertainty set, and the controller's.

The controller's model (M_c, C_c, g_c) follows the spec. A *realisation* of the uncertainty
is one point of the parameter box of theory.md: a scale ``s_k ∈ [1 − x, 1 + x]`` per
inertial body (mass and rotational inertia together), a point payload of mass ``m_p`` at
``offset`` (payload frame, within the cube of half-width ``payload_offset``), and, for
closed-loop runs, the friction coefficients. It becomes a pinocchio model by scaling
``model.inertias[j]`` and adding the payload to the inertia of the payload frame's joint,
so the real robot of a simulation is simulated by pinocchio's own forward dynamics (ABA),
and its M is ``Σ s_k M_k + m_p M_p(offset)`` as the bound engine writes it
(``tests/test_checks_simulate.py`` checks the two against each other).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from rctcert.dynamics.controller import Controller
from rctcert.dynamics.symbolic import armature_term, inertial_bodies
from rctcert.problem import Problem


def scaled_terms(model: pin.Model) -> int:
    """How many terms of M carry a scale: the inertial bodies, and the armature if any.

    The order of :attr:`rctcert.dynamics.symbolic.Basis.body_names`.
    """
    return len(inertial_bodies(model)) + int(armature_term(model) is not None)


@dataclass(frozen=True)
class Realisation:
    """One real robot from the uncertainty set.

    Attributes:
        scales: Mass/inertia scale per inertial body (order of :func:`inertial_bodies`),
            then the armature's scale when the model has one (:func:`scaled_terms`).
        payload_mass: Point payload, kg.
        payload_offset: Its position in the payload frame, m.
        viscous: Viscous friction coefficient per joint, N·m·s/rad (runs only).
        coulomb: Coulomb friction level per joint, N·m (runs only).
        kind: ``"nominal"``, ``"upper"``, ``"lower"``, ``"vertex"`` or ``"interior"``.

    """

    scales: np.ndarray
    payload_mass: float
    payload_offset: np.ndarray
    viscous: np.ndarray
    coulomb: np.ndarray
    kind: str

    def to_dict(self) -> dict[str, object]:
        """JSON-ready description (for certificates and replay)."""
        return {"kind": self.kind, "mass_scales": self.scales.tolist(),
                "payload_mass": self.payload_mass,
                "payload_offset": self.payload_offset.tolist(),
                "viscous_friction": self.viscous.tolist(),
                "coulomb_friction": self.coulomb.tolist()}


def nominal_realisation(problem: Problem) -> Realisation:
    """The URDF robot itself: scales 1, no payload, no friction."""
    n = problem.robot.dof
    k = scaled_terms(problem.robot.model)
    return Realisation(np.ones(k), 0.0, np.zeros(3), np.zeros(n), np.zeros(n), "nominal")


def draw_realisation(problem: Problem, rng: np.random.Generator, kind: str) -> Realisation:
    """A realisation at a random vertex of the parameter box, or uniformly inside it.

    At a vertex every scale, the payload mass and the payload position sit at an end of
    their range and the friction coefficients at their bounds; inside, each is uniform.
    ``"upper"`` / ``"lower"`` are the all-upper / all-lower mass vertices (friction at its
    bounds).
    """
    u = problem.spec.uncertainty
    x, (m_lo, m_hi), a = float(u.mass_scale), u.payload_mass, float(u.payload_offset)
    k = scaled_terms(problem.robot.model)
    if kind == "vertex":
        scales = 1 + x * rng.choice([-1.0, 1.0], size=k)
        mass = float(rng.choice([m_lo, m_hi]))
        offset = a * rng.choice([-1.0, 1.0], size=3)
        visc, coul = problem.viscous.copy(), problem.coulomb.copy()
    elif kind == "interior":
        scales = 1 + x * rng.uniform(-1, 1, size=k)
        mass = float(rng.uniform(m_lo, m_hi))
        offset = a * rng.uniform(-1, 1, size=3)
        visc = problem.viscous * rng.uniform(0, 1, size=problem.robot.dof)
        coul = problem.coulomb * rng.uniform(0, 1, size=problem.robot.dof)
    elif kind in ("upper", "lower"):
        sign = 1.0 if kind == "upper" else -1.0
        scales = np.full(k, 1 + sign * x)
        mass = float(m_hi if kind == "upper" else m_lo)
        offset = np.zeros(3)
        visc, coul = problem.viscous.copy(), problem.coulomb.copy()
    else:
        raise ValueError(f"unknown realisation kind {kind!r}")
    return Realisation(scales, mass, offset, visc, coul, kind)


def real_model(problem: Problem, real: Realisation) -> pin.Model:
    """A copy of the robot's pinocchio model with the realisation's inertias and payload."""
    model = pin.Model(problem.robot.model)
    bodies = inertial_bodies(model)
    for s, j in zip(real.scales[:len(bodies)], bodies, strict=True):
        i = model.inertias[j]
        model.inertias[j] = pin.Inertia(float(i.mass) * s, np.array(i.lever),
                                        np.asarray(i.inertia) * s)
    if len(real.scales) > len(bodies):  # the drives' rotor inertias, the last term
        model.armature = np.asarray(model.armature, dtype=float) * float(real.scales[-1])
    if real.payload_mass > 0:
        j = problem.robot.payload_joint
        lever = problem.robot.payload_placement.act(np.asarray(real.payload_offset, float))
        model.inertias[j] = model.inertias[j] + pin.Inertia(real.payload_mass, lever,
                                                            np.zeros((3, 3)))
    return model


def _symmetric(m: np.ndarray) -> np.ndarray:
    return np.triu(m) + np.triu(m, 1).T


class Dynamics:
    """M, the Coriolis matrix and gravity of one pinocchio model at a state.

    The Coriolis matrix is pinocchio's ``computeCoriolisMatrix``, which is the Christoffel
    matrix of eqs. (2)-(3) (``tests/test_checks_models.py`` checks it against the mirror).
    """

    def __init__(self, model: pin.Model):
        self.model = model
        self.data = model.createData()

    def mass(self, q: np.ndarray) -> np.ndarray:
        """M(q), kg·m²."""
        return _symmetric(pin.crba(self.model, self.data, q))

    def coriolis(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """C(q, q̇), kg·m²/s."""
        return np.array(pin.computeCoriolisMatrix(self.model, self.data, q, v))

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """g(q) (gravity only), N·m."""
        return np.array(pin.computeGeneralizedGravity(self.model, self.data, q))

    def forward(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """q̈ from the articulated-body algorithm."""
        return np.array(pin.aba(self.model, self.data, q, v, tau))


class ControllerModel:
    """The controller's (M_c, C_c, g_c) at a state, from the nominal pinocchio model.

    The rule is :class:`~rctcert.dynamics.controller.Controller`'s, the one the bounds use.
    """

    def __init__(self, problem: Problem):
        self.rule = Controller.of(problem)
        self.nominal = Dynamics(problem.robot.model)

    def mass(self, q: np.ndarray) -> np.ndarray:
        """M_c(q)."""
        return self.rule.mass(self.nominal.mass(q))

    def coriolis(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """C_c(q, q̇)."""
        return self.rule.coriolis_matrix(self.nominal.coriolis(q, v))

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """g_c(q)."""
        return self.rule.gravity_vector(self.nominal.gravity(q))
