"""Closed-form dynamics of the shipped ``planar_2link`` arm, independent of rctcert.

Plain numpy, written from the rigid-body equations of a vertical planar two-link arm (both
joints about y, gravity 9.81 m/s² along -z), not from rctcert's CasADi mirror or from
pinocchio. The parameters are those of ``rctcert/robots/planar_2link.urdf``.

Every inertial term has the shape of a two-link arm's inertia matrix

    M(q) = [[a + 2 b cos(q2 - β), d + b cos(q2 - β)],
            [d + b cos(q2 - β),   d               ]]

(β = 0 except for a payload placed off the link axis), which depends on q2 only, so

    ∂M/∂q1 = 0,  ∂M/∂q2 = [[-2 b sin(q2 - β), -b sin(q2 - β)], [-b sin(q2 - β), 0]]

and the Christoffel (textbook) Coriolis matrix is, with h = -b sin(q2 - β),

    C(q, q̇) = [[h q̇2, h (q̇1 + q̇2)], [-h q̇1, 0]].

All terms are linear in the inertial parameters, so a scaled body or a payload of mass m
is the term multiplied by its scale or by m, and the sum of the terms is the robot.
Arrays are batched over configurations: q has shape (N, 2).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

GRAVITY = 9.81
L1, M1, LC1 = 1.0, 2.0, 0.5
L2, M2, LC2 = 0.8, 1.5, 0.4
I1 = M1 * L1**2 / 12  # about y, the joint axis
I2 = M2 * L2**2 / 12


@dataclass(frozen=True)
class Term:
    """One inertial term (a body, or a 1 kg point payload) at a batch of configurations.

    Attributes:
        M: (N, 2, 2) inertia matrix, kg·m².
        dM2: (N, 2, 2) ∂M/∂q2 (∂M/∂q1 is zero), kg·m²/rad.
        h: (N,) the Coriolis coefficient h = ½ ∂M11/∂q2.
        g: (N, 2) gravity torque, N·m.

    """

    M: np.ndarray
    dM2: np.ndarray
    h: np.ndarray
    g: np.ndarray

    def coriolis(self, qdot: np.ndarray) -> np.ndarray:
        """Christoffel Coriolis matrix (N, 2, 2) at velocity ``qdot`` (2,) or (N, 2)."""
        qd = np.broadcast_to(np.asarray(qdot, dtype=float), (len(self.h), 2))
        c = np.zeros((len(self.h), 2, 2))
        c[:, 0, 0] = self.h * qd[:, 1]
        c[:, 0, 1] = self.h * (qd[:, 0] + qd[:, 1])
        c[:, 1, 0] = -self.h * qd[:, 0]
        return c

    def scaled(self, s: float) -> Term:
        """The term times ``s`` (a mass scale or a payload mass)."""
        return Term(s * self.M, s * self.dM2, s * self.h, s * self.g)

    def __add__(self, other: Term) -> Term:
        return Term(self.M + other.M, self.dM2 + other.dM2, self.h + other.h,
                    self.g + other.g)


def _two_link(q: np.ndarray, a: float, b: float, d: float, beta: float,
              g: np.ndarray) -> Term:
    q = np.atleast_2d(np.asarray(q, dtype=float))
    c, s = np.cos(q[:, 1] - beta), np.sin(q[:, 1] - beta)
    m = np.empty((len(q), 2, 2))
    m[:, 0, 0] = a + 2 * b * c
    m[:, 0, 1] = m[:, 1, 0] = d + b * c
    m[:, 1, 1] = d
    dm = np.zeros((len(q), 2, 2))
    dm[:, 0, 0] = -2 * b * s
    dm[:, 0, 1] = dm[:, 1, 0] = -b * s
    return Term(m, dm, -b * s, g)


def body1(q: np.ndarray) -> Term:
    """Link 1: a uniform rod of mass M1, length L1, centre of mass at LC1 on joint 1."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    g = np.zeros((len(q), 2))
    g[:, 0] = -GRAVITY * M1 * LC1 * np.cos(q[:, 0])
    return _two_link(q, a=I1 + M1 * LC1**2, b=0.0, d=0.0, beta=0.0, g=g)


def body2(q: np.ndarray) -> Term:
    """Link 2: a uniform rod of mass M2, length L2, centre of mass at LC2 from joint 2."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    c12 = np.cos(q[:, 0] + q[:, 1])
    g = np.stack([-GRAVITY * M2 * (L1 * np.cos(q[:, 0]) + LC2 * c12),
                  -GRAVITY * M2 * LC2 * c12], axis=1)
    return _two_link(q, a=I2 + M2 * (L1**2 + LC2**2), b=M2 * L1 * LC2, d=I2 + M2 * LC2**2,
                     beta=0.0, g=g)


def bodies(q: np.ndarray) -> list[Term]:
    """The two links, in joint order."""
    return [body1(q), body2(q)]


def payload(q: np.ndarray, offset: np.ndarray | None = None) -> Term:
    """A 1 kg point mass at ``offset`` (m, tool0 frame coordinates) from tool0.

    tool0 sits at L2 along link 2 with link 2's orientation. A point (x, y, z) in that frame
    lies at distance ρ = hypot(L2 + x, z) from joint 2, at angle β = atan2(z, L2 + x) from
    link 2's axis (rotating about +y takes x towards -z); y is along the joint axes and does
    not enter. With offset zero: the point mass at (L1, L2) of the brief.
    """
    q = np.atleast_2d(np.asarray(q, dtype=float))
    x, _, z = (0.0, 0.0, 0.0) if offset is None else (float(v) for v in offset)
    rho, beta = float(np.hypot(L2 + x, z)), float(np.arctan2(z, L2 + x))
    c12 = np.cos(q[:, 0] + q[:, 1] - beta)
    g = np.stack([-GRAVITY * (L1 * np.cos(q[:, 0]) + rho * c12), -GRAVITY * rho * c12], axis=1)
    return _two_link(q, a=L1**2 + rho**2, b=L1 * rho, d=rho**2, beta=beta, g=g)


def robot(q: np.ndarray, scales: tuple[float, float] = (1.0, 1.0), payload_mass: float = 0.0,
          offset: np.ndarray | None = None) -> Term:
    """The real robot: each link scaled by its own factor, plus a point payload."""
    b1, b2 = bodies(q)
    total = b1.scaled(scales[0]) + b2.scaled(scales[1])
    if payload_mass != 0.0:
        total = total + payload(q, offset).scaled(payload_mass)
    return total
