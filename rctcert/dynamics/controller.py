"""The controller's model (M_c, C_c, g_c): one rule, evaluated where each stage needs it.

``[controller]`` of the spec says how the computed-torque controller models the robot:

* ``inertia``: ``nominal`` (the URDF's M(q)), ``diagonal`` (its diagonal, so ∂M_c/∂q is the
  diagonal of ∂M/∂q) or ``constant`` (the nominal M at the region's centre, ∂M_c/∂q = 0);
* ``coriolis``: ``nominal`` (the nominal model's Christoffel matrix, whatever M_c is) or
  ``none``;
* ``gravity``: ``nominal`` or ``none``.

:class:`Controller` holds that rule once, with the constant matrix computed once (from
pinocchio's CRBA at the centre), and applies it to the nominal model as each stage has it:
numpy batches for the bound engine and the worst states, CasADi expressions for the NLP
refinement, single pinocchio matrices for the closed-loop runs. Units: kg·m² for M_c,
kg·m²/s for C_c, N·m for g_c (per joint: N for prismatic joints).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import casadi as ca
import numpy as np
import pinocchio as pin

from rctcert.dynamics.symbolic import christoffel
from rctcert.problem import Problem


@dataclass(frozen=True, eq=False)
class Controller:
    """The controller's model of the robot, per ``spec.controller``.

    Attributes:
        inertia: ``"nominal"``, ``"diagonal"`` or ``"constant"``.
        coriolis: ``"nominal"`` or ``"none"``.
        gravity: ``"nominal"`` or ``"none"``.
        constant_mass: M of the nominal model at the region's centre (kg·m²) when
            ``inertia == "constant"``, else None.

    """

    inertia: str
    coriolis: str
    gravity: str
    constant_mass: np.ndarray | None = field(default=None, repr=False)

    @classmethod
    def of(cls, problem: Problem) -> Controller:
        """The controller of ``problem``'s spec, on ``problem``'s nominal robot."""
        spec = problem.spec.controller
        constant = None
        if spec.inertia == "constant":
            model = problem.robot.model
            m = pin.crba(model, model.createData(), problem.q_centre)
            constant = np.triu(m) + np.triu(m, 1).T
        return cls(spec.inertia, spec.coriolis, spec.gravity, constant)

    @property
    def mass_varies(self) -> bool:
        """False when M_c does not depend on q (``inertia = "constant"``)."""
        return self.inertia != "constant"

    # -- numpy batches (the bound engine, the worst states) -------------------------------
    def batch(self, m: np.ndarray, dm: np.ndarray, g: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """M_c, ∂M_c/∂q, C_c's Christoffel symbols and g_c from the nominal model's batch.

        Args:
            m: Nominal M, ``(N, n, n)``.
            dm: Nominal ∂M/∂q, ``(N, n, n, n)`` (last axis: the joint differentiated).
            g: Nominal g, ``(N, n)``.

        """
        mc = self.batch_mass(m)
        if self.inertia == "nominal":
            dmc = dm
        elif self.inertia == "diagonal":
            dmc = dm * np.eye(m.shape[-1])[:, :, None]
        else:
            dmc = np.zeros_like(dm)
        gamma_c = christoffel(dm) if self.coriolis == "nominal" else np.zeros_like(dm)
        gc = g if self.gravity == "nominal" else np.zeros_like(g)
        return mc, dmc, gamma_c, gc

    def batch_mass(self, m: np.ndarray) -> np.ndarray:
        """M_c from the nominal M, ``(N, n, n)`` (a read-only view when M_c is constant)."""
        if self.inertia == "nominal":
            return m
        if self.inertia == "diagonal":
            return m * np.eye(m.shape[-1])
        assert self.constant_mass is not None
        return np.broadcast_to(self.constant_mass, m.shape)

    # -- CasADi expressions (the NLP refinement) ------------------------------------------
    def symbolic(self, m: ca.SX, dm: Sequence[ca.SX]) -> tuple[ca.SX, list[ca.SX] | None]:
        """M_c and its partial derivatives ∂M_c/∂q_j (None when M_c is constant)."""
        if self.inertia == "nominal":
            return m, list(dm)
        if self.inertia == "diagonal":
            return ca.diag(ca.diag(m)), [ca.diag(ca.diag(d)) for d in dm]
        assert self.constant_mass is not None
        return ca.SX(ca.DM(self.constant_mass)), None

    # -- one state (the closed-loop runs) -------------------------------------------------
    def mass(self, m: np.ndarray) -> np.ndarray:
        """M_c from the nominal M at one configuration."""
        if self.constant_mass is not None:
            return self.constant_mass.copy()
        return np.diag(np.diag(m)) if self.inertia == "diagonal" else m

    def coriolis_matrix(self, c: np.ndarray) -> np.ndarray:
        """C_c from the nominal Coriolis matrix at one state."""
        return c if self.coriolis == "nominal" else np.zeros_like(c)

    def gravity_vector(self, g: np.ndarray) -> np.ndarray:
        """g_c from the nominal gravity vector at one configuration."""
        return g if self.gravity == "nominal" else np.zeros_like(g)


__all__ = ["Controller"]
