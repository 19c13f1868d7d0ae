"""CasADi mirror of a loaded pinocchio model, split by inertial parameter.

pinocchio's PyPI build has no CasADi scalar type, so the kinematics are rebuilt here from
the pinocchio model itself (joint order, placements, motion subspaces, inertias, gravity):
pinocchio stays the one source of the model, and ``tests/test_symbolic.py`` checks the
mirror against it.

The real robot's inertia matrix is linear in its inertial parameters. rctcert scales each
body's mass and inertia by its own factor and adds a point payload, so it needs

    M(q, s, m_p, c) = sum_k s_k M_k(q) + m_p M_p(q, c)

where, when the spec gives the drives' rotor inertias (``armature``, which pinocchio keeps
in ``model.armature`` and adds to M's diagonal), the last term M_k is that constant
diagonal, scaled like a body; and the same split for ∂M/∂q (for the Christoffel
matrix, eqs. 2-3 of the paper) and for the gravity torque g. :class:`Basis` evaluates
those terms for a whole batch of configurations at once, so that every parameter vertex
reuses one evaluation per q.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import casadi as ca
import numpy as np
import pinocchio as pin

from rctcert.dynamics.batch import BatchFunction

ARMATURE = "armature"
"""The name of M's rotor-inertia term (``diag(model.armature)``) among :attr:`Basis.body_names`."""
_SNAP = 1e-10  # placement entries this close to 0 or ±1 are snapped (URDF round-off)


def _snap(a: np.ndarray) -> np.ndarray:
    """Snap round-off in rotation matrices (pi/2 written as 1.5707963, etc.)."""
    out = np.array(a, dtype=float)
    for target in (0.0, 1.0, -1.0):
        out[np.abs(out - target) < _SNAP] = target
    return out


def _skew(v: ca.SX) -> ca.SX:
    return ca.vertcat(
        ca.horzcat(0, -v[2], v[1]),
        ca.horzcat(v[2], 0, -v[0]),
        ca.horzcat(-v[1], v[0], 0),
    )


@dataclass(frozen=True)
class _Joint:
    parent: int  # pinocchio joint index of the parent (0 = universe)
    rotation: np.ndarray  # parent joint frame -> this joint frame, at q = 0
    translation: np.ndarray
    axis: np.ndarray  # unit vector in the joint frame
    revolute: bool  # else prismatic


def _joints(model: pin.Model) -> list[_Joint]:
    data = model.createData()
    pin.forwardKinematics(model, data, pin.neutral(model))
    joints = []
    for i in range(1, model.njoints):
        s = np.asarray(data.joints[i].S).reshape(6)
        lin, ang = s[:3], s[3:]
        if np.linalg.norm(ang) > 0 and np.linalg.norm(lin) == 0:
            axis, revolute = ang, True
        elif np.linalg.norm(ang) == 0 and np.linalg.norm(lin) > 0:
            axis, revolute = lin, False
        else:  # pragma: no cover - helical or multi-dof joints are refused on load
            raise ValueError(f"joint {model.names[i]!r}: only 1-dof revolute/prismatic joints")
        placement = model.jointPlacements[i]
        joints.append(
            _Joint(
                parent=model.parents[i],
                rotation=_snap(placement.rotation),
                translation=np.array(placement.translation, dtype=float),
                axis=axis / np.linalg.norm(axis),
                revolute=revolute,
            )
        )
    return joints


def _forward_kinematics(
    model: pin.Model, q: ca.SX
) -> tuple[list[ca.SX], list[ca.SX], list[list[tuple[int, ca.SX]]]]:
    """World rotation, position and world angular-velocity Jacobian columns of each joint.

    Returns lists indexed by pinocchio joint index (entry 0 is the universe).
    """
    rot: list[ca.SX] = [ca.SX.eye(3)]
    pos: list[ca.SX] = [ca.SX.zeros(3, 1)]
    ang_cols: list[list[tuple[int, ca.SX]]] = [[]]  # (velocity index, world axis) per joint
    for i, j in enumerate(_joints(model), start=1):
        r_parent, p_parent = rot[j.parent], pos[j.parent]
        r0 = ca.mtimes(r_parent, ca.DM(j.rotation))
        p0 = p_parent + ca.mtimes(r_parent, ca.DM(j.translation))
        qi = q[model.joints[i].idx_q]
        axis = ca.DM(j.axis)
        cols = list(ang_cols[j.parent])
        if j.revolute:
            k = _skew(ca.SX(axis))
            r_joint = ca.SX.eye(3) + ca.sin(qi) * k + (1 - ca.cos(qi)) * ca.mtimes(k, k)
            rot.append(ca.mtimes(r0, r_joint))
            pos.append(p0)
            cols.append((model.joints[i].idx_v, ca.mtimes(r0, axis)))
        else:
            rot.append(r0)
            pos.append(p0 + ca.mtimes(r0, axis) * qi)
        ang_cols.append(cols)
    return rot, pos, ang_cols


def _angular_jacobian(n: int, cols: list[tuple[int, ca.SX]]) -> ca.SX:
    jac = ca.SX.zeros(3, n)
    for idx, axis in cols:
        jac[:, idx] = axis
    return jac


def _body_forms(model: pin.Model, bodies: Sequence[int], rot: list[ca.SX], pos: list[ca.SX],
                ang_cols: list[list[tuple[int, ca.SX]]], q: ca.SX, x: ca.SX, y: ca.SX
                ) -> ca.SX:
    """``xᵀ M_k(q) y`` of every inertial body k, as a column, without forming M_k.

    ``xᵀ M_k y = m_k (J_v x)·(J_v y) + (Rᵀ J_ω x)ᵀ I_k (Rᵀ J_ω y)``: the body's kinetic
    co-energy at the velocities x and y. ``J_v x`` is one forward-mode derivative of all
    the centres of mass at once (:func:`casadi.jtimes`), so the graph grows with the chain's
    length where M_k's n² entries grow with its square. The refinement's NLPs are written on
    these forms (:mod:`rctcert.refine.model`): their exact Hessians cost a fraction of the
    matrices' (issue 13).
    """
    coms = ca.vertcat(*[pos[i] + ca.mtimes(rot[i], ca.DM(np.asarray(model.inertias[i].lever,
                                                                      dtype=float)))
                        for i in bodies])
    vx, vy = ca.jtimes(coms, q, x), ca.jtimes(coms, q, y)
    out = []
    for k, i in enumerate(bodies):
        inertia = model.inertias[i]
        wx = _body_rate(rot[i], ang_cols[i], x)
        wy = _body_rate(rot[i], ang_cols[i], y)
        out.append(float(inertia.mass) * ca.dot(vx[3 * k:3 * k + 3], vy[3 * k:3 * k + 3])
                   + ca.bilin(ca.DM(np.asarray(inertia.inertia, dtype=float)), wx, wy))
    armature = armature_term(model)
    if armature is not None:
        out.append(ca.bilin(ca.DM(np.diag(armature)), x, y))
    return ca.vertcat(*out) if out else ca.SX(0, 1)


def armature_term(model: pin.Model) -> np.ndarray | None:
    """The drives' reflected rotor inertias (``model.armature``), or None when all are 0.

    Not None exactly when M has the :data:`ARMATURE` term (here, in the proof's
    :func:`~rctcert.prove.targets.body_scales` and in a realisation's scales).
    """
    armature = np.asarray(model.armature, dtype=float)
    return armature if np.any(armature > 0) else None


def inertial_bodies(model: pin.Model) -> tuple[int, ...]:
    """The joint indices (pinocchio's) whose body has mass or inertia, in joint order.

    The bodies that are terms of M (:attr:`Basis.body_joints`; the proof's
    :func:`~rctcert.prove.targets.body_scales` and a realisation's scales follow them).
    """
    return tuple(i for i in range(1, model.njoints) if model.inertias[i].mass > 0
                 or np.any(np.asarray(model.inertias[i].inertia) != 0))


def _body_rate(rot: ca.SX, cols: list[tuple[int, ca.SX]], x: ca.SX) -> ca.SX:
    """The body-frame angular velocity ``Rᵀ J_ω x`` at joint velocity x."""
    world = ca.SX.zeros(3, 1)
    for idx, axis in cols:
        world = world + axis * x[idx]
    return ca.mtimes(rot.T, world)


def _flatten(mat: ca.SX) -> ca.SX:
    """Row-major flattening, so that numpy's reshape(n, n) reads it back."""
    return ca.reshape(mat.T, mat.numel(), 1)


def _outputs(m_k: ca.SX, g_k: ca.SX, q: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
    """M, ∂M/∂q (entry [i, j, k] = ∂M_ij/∂q_k, row-major) and g, as flat columns."""
    m_flat = _flatten(m_k)
    dm = ca.jacobian(m_flat, q)  # (n*n) x n, row (i*n + j), column k
    return m_flat, _flatten(dm), g_k


@dataclass(frozen=True)
class BodyTerms:
    """The per-configuration basis of one batch, as numpy arrays (SI units).

    Attributes:
        M: ``(N, nb, n, n)`` inertia contribution of each inertial body, kg·m².
        dM: ``(N, nb, n, n, n)``, ``dM[..., i, j, k] = ∂M_ij/∂q_k``, kg·m²/rad.
        g: ``(N, nb, n)`` gravity torque of each body, N·m.

    """

    M: np.ndarray
    dM: np.ndarray
    g: np.ndarray


class Basis:
    """Batched evaluation of the per-body and payload terms of M, ∂M/∂q and g.

    Args:
        model: A fixed-base pinocchio model with ``nq == nv`` (revolute and prismatic joints).
        payload_joint: pinocchio index of the joint the payload frame is attached to.
        payload_placement: Placement of the payload frame in that joint's frame.

    """

    def __init__(self, model: pin.Model, payload_joint: int, payload_placement: pin.SE3):
        n = model.nv
        self.n = n
        q = ca.SX.sym("q", n)
        rot, pos, ang_cols = _forward_kinematics(model, q)
        gravity = ca.DM(np.asarray(model.gravity.linear, dtype=float))

        bodies = inertial_bodies(model)
        self.body_joints: tuple[int, ...] = tuple(bodies)
        """pinocchio's joint index of each inertial body."""
        self.body_names: tuple[str, ...] = tuple(model.names[i] for i in bodies)
        """The terms of M, each scaled by its own factor: the inertial bodies (their joints'
        names, as in :attr:`body_joints`), then :data:`ARMATURE` when the model has one."""

        m_out: list[ca.SX] = []
        dm_out: list[ca.SX] = []
        g_out: list[ca.SX] = []
        for i in bodies:
            inertia = model.inertias[i]
            mass = float(inertia.mass)
            com = pos[i] + ca.mtimes(rot[i], ca.DM(np.asarray(inertia.lever, dtype=float)))
            jv = ca.jacobian(com, q)
            jw = _angular_jacobian(n, ang_cols[i])
            i_world = ca.mtimes([rot[i], ca.DM(np.asarray(inertia.inertia)), rot[i].T])
            m_k = mass * ca.mtimes(jv.T, jv) + ca.mtimes([jw.T, i_world, jw])
            g_k = -mass * ca.mtimes(jv.T, gravity)
            for out, val in zip((m_out, dm_out, g_out), _outputs(m_k, g_k, q), strict=True):
                out.append(val)
        # The drives' rotor inertias: a constant diagonal term of M, scaled like a body
        # (no ∂M/∂q, no gravity), after the bodies.
        armature = armature_term(model)
        if armature is not None:
            terms = _outputs(ca.SX(ca.DM(np.diag(armature))), ca.SX.zeros(n, 1), q)
            for out, val in zip((m_out, dm_out, g_out), terms, strict=True):
                out.append(val)
            self.body_names += (ARMATURE,)
        outputs = [ca.vertcat(*m_out), ca.vertcat(*dm_out), ca.vertcat(*g_out)]
        bodies_fn = ca.Function("rct_bodies", [q], outputs, {"cse": True})
        self.bodies_function: ca.Function = bodies_fn
        """q -> (M_k flat, ∂M_k/∂q flat, g_k), all bodies stacked; callable on SX/MX too."""
        self._bodies = BatchFunction(bodies_fn)
        # M alone, for the checks' screening at rest: ~1/n of the nodes of M with ∂M/∂q
        # (12 joints: 9.9k against 125k), so CasADi's virtual machine evaluates it as fast
        # as the compiled full model (0.12 ms per configuration at 12 joints, 0.5 ms at
        # 20, where the full model runs in the machine at ~50 ms) with no compiler run.
        self._masses = BatchFunction(
            ca.Function("rct_masses", [q], [outputs[0]], {"cse": True}), compile=False)
        x, y = ca.SX.sym("x", n), ca.SX.sym("y", n)
        self.forms_function: ca.Function = ca.Function(
            "rct_body_forms", [q, x, y], [_body_forms(model, bodies, rot, pos, ang_cols, q, x, y)])
        """(q, x, y) -> xᵀ M_k(q) y of every body, stacked (:func:`_body_forms`); on SX."""

        # A unit point mass at offset c (payload frame coordinates) from the payload frame.
        c = ca.SX.sym("c", 3)
        r_j, p_j = rot[payload_joint], pos[payload_joint]
        frame_rot = ca.mtimes(r_j, ca.DM(_snap(payload_placement.rotation)))
        frame_pos = p_j + ca.mtimes(r_j, ca.DM(np.asarray(payload_placement.translation)))
        point = frame_pos + ca.mtimes(frame_rot, c)
        jv = ca.jacobian(point, q)
        m_p = ca.mtimes(jv.T, jv)
        g_p = -ca.mtimes(jv.T, gravity)
        payload_fn = ca.Function("rct_payload", [q, c], list(_outputs(m_p, g_p, q)), {"cse": True})
        self.payload_function: ca.Function = payload_fn
        """(q, c) -> (M_p flat, ∂M_p/∂q flat, g_p) of a unit point mass; callable on SX/MX."""
        self._payload = BatchFunction(payload_fn)
        self.payload_form_function: ca.Function = ca.Function(
            "rct_payload_form", [q, c, x, y],
            [ca.dot(ca.jtimes(point, q, x), ca.jtimes(point, q, y))])
        """(q, c, x, y) -> xᵀ M_p(q, c) y of the unit point mass; on SX."""

    @property
    def compiled(self) -> bool:
        """Whether generated C (rather than CasADi's virtual machine) evaluates the model."""
        return self._bodies.compiled and self._payload.compiled

    def bodies(self, qs: np.ndarray) -> BodyTerms:
        """Evaluate every inertial body's terms at configurations ``qs`` of shape (N, n)."""
        qs = np.atleast_2d(np.asarray(qs, dtype=float))
        size, n, nb = qs.shape[0], self.n, len(self.body_names)
        m_all, dm_all, g_all = self._bodies(qs)
        return BodyTerms(
            M=m_all.reshape(size, nb, n, n),
            dM=dm_all.reshape(size, nb, n, n, n),
            g=g_all.reshape(size, nb, n),
        )

    def masses(self, qs: np.ndarray) -> np.ndarray:
        """Every inertial body's M_k at configurations ``qs`` (N, n): ``(N, nb, n, n)``.

        The ``M`` of :meth:`bodies` without ∂M/∂q and g (the same expressions).
        """
        qs = np.atleast_2d(np.asarray(qs, dtype=float))
        (m_all,) = self._masses(qs)
        return m_all.reshape(qs.shape[0], len(self.body_names), self.n, self.n)

    def payload(self, qs: np.ndarray, offset: np.ndarray) -> BodyTerms:
        """Terms of a 1 kg point mass at ``offset`` (m, payload frame) for configurations ``qs``.

        The returned arrays have a body axis of length 1, like :meth:`bodies`.
        """
        qs = np.atleast_2d(np.asarray(qs, dtype=float))
        size, n = qs.shape[0], self.n
        cs = np.broadcast_to(np.asarray(offset, dtype=float).reshape(1, 3), (size, 3))
        m_p, dm_p, g_p = self._payload(qs, cs)
        return BodyTerms(
            M=m_p.reshape(size, 1, n, n),
            dM=dm_p.reshape(size, 1, n, n, n),
            g=g_p.reshape(size, 1, n),
        )


def christoffel(dM: np.ndarray) -> np.ndarray:
    """Christoffel symbols of the first kind from ∂M/∂q (eq. 3), batched.

    ``gamma[..., i, j, k] = ½(∂_k M_ij + ∂_j M_ik − ∂_i M_kj)``, so that the Coriolis
    matrix of eq. (2) is ``C[..., i, j] = Σ_k gamma[..., i, j, k] q̇_k``.
    """
    return 0.5 * (dM + np.swapaxes(dM, -1, -2) - np.moveaxis(dM, -1, -3).swapaxes(-1, -2))
