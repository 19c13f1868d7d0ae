"""M(q) as a body-frame composite-rigid-body recursion in CasADi SX, written for intervals.

The mirror in :mod:`rctcert.dynamics.symbolic` writes ``M = Σ Jᵀ (m, R I Rᵀ) J`` in the world frame:
fine in floating point, but interval evaluation loses ``cos² + sin² = 1`` and the
``R I Rᵀ`` cancellations and comes out 33–90× wider than the true range
(shared/design/proof.md). Here M is the composite-rigid-body algorithm (Featherstone's
CRBA), every quantity kept in the moving body's own frame:

* each joint frame is re-oriented (a constant rotation ``Q``, exact when the axis is a
  signed coordinate axis) so that the joint axis is ``z``;
* a composite inertia is ``(m, h = m·c, Ī)``, mass (kg), first moment (kg·m) and
  rotational inertia about the frame origin (kg·m²); it moves to the parent frame by the
  joint rotation ``Rz(q)``, written with ``cos 2q, sin 2q`` (each rotated entry of ``Ī`` a
  single-occurrence expression), then a constant rotation and translation whose
  parallel-axis terms are written entry by entry, so that no variable appears twice;
* ``M_ij`` is the joint-``j`` component of the spatial force ``I_i^c S_i`` carried from
  body ``i`` up to its ancestor ``j``.

Constants are the pinocchio model's, with the rotation entries snapped as the mirror
snaps them (within 1e-10 of 0 or ±1). Two roundings of *constants* happen before any
interval is formed, so an enclosure is exact for the SX graph but for a model within
~1e-16 relative of the pinocchio one (more where snapping moved an entry, up to 1e-10):
products of non-axis-aligned constant rotations and the body inertias re-expressed in
the joint frames are computed in floating point, and CasADi folds constant
sub-expressions (e.g. ``(I_xx + I_yy)/2`` of a leaf body) in floating point when the
graph is built. The result is checked against pinocchio's ``crba``.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass

import casadi as ca
import numpy as np
import pinocchio as pin

from rctcert.dynamics.symbolic import _joints  # the mirror's reading of the pinocchio joints
from rctcert.prove import intervals as iv
from rctcert.prove.lift import half_turns

Vec = list[ca.SX]  # three SX scalars
Sym = dict[tuple[int, int], ca.SX]  # a symmetric 3x3 matrix by (row, col), row <= col
Trig = tuple[ca.SX, ca.SX, ca.SX, ca.SX]  # cos q, sin q, cos 2q, sin 2q


def _axis_frame(axis: np.ndarray) -> np.ndarray:
    """A rotation Q with Q e_z = axis; a signed permutation when axis is ±e_k."""
    k = int(np.argmax(np.abs(axis)))
    if np.count_nonzero(axis) == 1:
        first = np.zeros(3)
        first[(k + 1) % 3] = 1.0
    else:
        seed = np.zeros(3)
        seed[int(np.argmin(np.abs(axis)))] = 1.0
        first = np.cross(seed, axis)
        first /= np.linalg.norm(first)
    return np.column_stack([first, np.cross(axis, first), axis])


def _rot_vec(r: np.ndarray, v: Vec) -> Vec:
    return [sum((float(r[k, a]) * v[a] for a in range(3) if r[k, a] != 0), ca.SX(0))
            for k in range(3)]


def _rot_sym(r: np.ndarray, s: Sym) -> Sym:
    """R S Rᵀ for constant R, each S_ab (a <= b) appearing once per output entry."""
    out: Sym = {}
    for k in range(3):
        for col in range(k, 3):
            acc = ca.SX(0)
            for a in range(3):
                for b in range(a, 3):
                    c = r[k, a] * r[col, b] + (r[k, b] * r[col, a] if a != b else 0.0)
                    if c != 0:
                        acc = acc + float(c) * s[a, b]
            out[k, col] = acc
    return out


def _translate(m: ca.SX, h: Vec, s: Sym, p: np.ndarray) -> tuple[Vec, Sym]:
    """Move a composite inertia's origin by −p (frame origin at p in the new frame).

    ``h' = h + m p`` and ``Ī' = Ī + m(|p|² I − p pᵀ) + 2(p·h) I − (h pᵀ + p hᵀ)``, the
    last two terms written per entry so that each h_j appears at most once.
    """
    h2 = [h[k] + float(p[k]) * m if p[k] != 0 else h[k] for k in range(3)]
    out: Sym = {}
    for k in range(3):
        for col in range(k, 3):
            acc = s[k, col]
            if k == col:
                others = [j for j in range(3) if j != k]
                coef = sum(float(p[j]) ** 2 for j in others)
                if coef != 0:
                    acc = acc + coef * m
                for j in others:
                    if p[j] != 0:
                        acc = acc + 2.0 * float(p[j]) * h[j]
            else:
                if p[k] * p[col] != 0:
                    acc = acc - float(p[k] * p[col]) * m
                if p[col] != 0:
                    acc = acc - float(p[col]) * h[k]
                if p[k] != 0:
                    acc = acc - float(p[k]) * h[col]
            out[k, col] = acc
    return h2, out


def _rotate_z(c: ca.SX, s: ca.SX, c2: ca.SX, s2: ca.SX, h: Vec, i: Sym) -> tuple[Vec, Sym]:
    """Rz(q) applied to (h, Ī), with c, s = cos q, sin q and c2, s2 = cos 2q, sin 2q."""
    avg, dif = 0.5 * (i[0, 0] + i[1, 1]), 0.5 * (i[0, 0] - i[1, 1])
    out: Sym = {
        (0, 0): avg + c2 * dif - s2 * i[0, 1],
        (1, 1): avg - c2 * dif + s2 * i[0, 1],
        (0, 1): s2 * dif + c2 * i[0, 1],
        (0, 2): c * i[0, 2] - s * i[1, 2],
        (1, 2): s * i[0, 2] + c * i[1, 2],
        (2, 2): i[2, 2],
    }
    return [c * h[0] - s * h[1], s * h[0] + c * h[1], h[2]], out


@dataclass(frozen=True)
class _Link:
    parent: int  # 0-based velocity index of the parent joint, -1 for the base
    revolute: bool
    rotation: np.ndarray  # C = Q_parentᵀ R0 Q: pre-joint frame in the parent body frame
    translation: np.ndarray  # pre-joint origin in the parent body frame (m)
    mass: float  # kg
    first_moment: np.ndarray  # m·c in this body frame (kg·m)
    inertia: np.ndarray  # about this frame's origin, in this body frame (kg·m²)


def _links(model: pin.Model, scales: np.ndarray) -> list[_Link]:
    joints = _joints(model)
    frames = [_axis_frame(j.axis) for j in joints]
    links = []
    for i, j in enumerate(joints):
        q_self = frames[i]
        q_parent = frames[j.parent - 1] if j.parent > 0 else np.eye(3)
        inertia = model.inertias[i + 1]
        m = float(inertia.mass) * scales[i]
        c = q_self.T @ np.asarray(inertia.lever, dtype=float)
        i_com = q_self.T @ np.asarray(inertia.inertia, dtype=float) @ q_self * scales[i]
        links.append(_Link(
            parent=j.parent - 1, revolute=j.revolute,
            rotation=q_parent.T @ j.rotation @ q_self,
            translation=q_parent.T @ j.translation,
            mass=m, first_moment=m * c,
            inertia=i_com + m * (float(c @ c) * np.eye(3) - np.outer(c, c)),
        ))
    return links


def crba(model: pin.Model, q: ca.SX, *, scales: np.ndarray | None = None,
         armature: float = 1.0) -> ca.SX:
    """M(q) (kg·m², n×n SX) of a fixed-base chain of 1-dof joints, by body-frame CRBA.

    Args:
        model: A pinocchio model with ``nq == nv`` (revolute and prismatic joints), joints
            in pinocchio's order (velocity index = joint index − 1).
        q: SX column of the n joint coordinates (rad or m).
        scales: Optional factor per joint multiplying its body's mass and inertia (the
            parameter vertices of the certificate); default all ones.
        armature: Factor multiplying the drives' rotor inertias ``model.armature``, which
            are added to the diagonal as pinocchio's CRBA does; default 1.

    """
    n = model.nv
    links = _links(model, np.ones(n) if scales is None else np.asarray(scales, float))
    mass: list[ca.SX] = [ca.SX(lk.mass) for lk in links]
    first: list[Vec] = [[ca.SX(float(v)) for v in lk.first_moment] for lk in links]
    rot: list[Sym] = [{(k, col): ca.SX(float(lk.inertia[k, col])) for k in range(3)
                       for col in range(k, 3)} for lk in links]
    trig: list[Trig] = [(ca.cos(q[i]), ca.sin(q[i]), ca.cos(2 * q[i]), ca.sin(2 * q[i]))
                        for i in range(n)]
    mat = ca.SX.zeros(n, n)
    for i in reversed(range(n)):
        h, s, lk = first[i], rot[i], links[i]
        if lk.revolute:  # S = (ω = e_z, v = 0): f = e_z × h, n = Ī e_z
            f: Vec = [-h[1], h[0], ca.SX(0)]
            tq: Vec = [s[0, 2], s[1, 2], s[2, 2]]
        else:  # S = (0, e_z): f = m e_z, n = h × e_z
            f, tq = [ca.SX(0), ca.SX(0), mass[i]], [h[1], -h[0], ca.SX(0)]
        mat[i, i] = tq[2] if lk.revolute else f[2]
        k = i
        while links[k].parent >= 0:
            f, tq = _force_to_parent(links[k], trig[k], q[k], f, tq)
            k = links[k].parent
            mat[i, k] = mat[k, i] = tq[2] if links[k].revolute else f[2]
        if lk.parent >= 0:
            h2, s2 = _inertia_to_parent(lk, trig[i], q[i], mass[i], h, s)
            p = lk.parent
            mass[p] = mass[p] + mass[i]
            first[p] = [first[p][k] + h2[k] for k in range(3)]
            rot[p] = {key: rot[p][key] + s2[key] for key in rot[p]}
    for i, a in enumerate(np.asarray(model.armature, dtype=float)):
        if a > 0 and armature != 0:
            mat[i, i] = mat[i, i] + float(armature * a)
    return mat


FLOOR_SLACK = 1e-8
"""Relative allowance, per body, for how far :func:`crba`'s graph may sit from the Gram form
``Σ X_kᵀ S_k X_k`` of its own constants: the rotation entries snapped within 1e-10, the
constants re-expressed and folded in floating point (~1e-16 each), and the eigensolver's
error on S_k. Checked: the floor stays below pinocchio's λ_min (tests/test_armature.py)."""


def structural_floor(model: pin.Model) -> float:
    """A lower bound of λ_min(M(q)) for every q, from the model's structure: or −∞.

    The CRBA computes ``M(q) = Σ_k X_k(q)ᵀ S_k X_k(q) + diag(a)``: S_k the 6×6 spatial
    inertia of body k about its frame (the constants of :func:`crba`'s graph), X_k(q) the
    map from q̇ to body k's spatial velocity, and a the drives' rotor inertias
    (``model.armature``). A column of X_k is a joint's unit axis and its moment about body
    k's origin (revolute, norm² ≤ 1 + ℓ²) or the axis alone (prismatic), with ℓ a bound on
    every distance between two joint or body frames of the chain for every q in the
    model's joint limits (the placements' lengths plus the prismatic travel). So
    ``‖X_k‖² ≤ ‖X_k‖_F² ≤ n(1 + ℓ²)`` and, with ``S_k ⪰ −δ_k I``,

        λ_min(M(q)) ≥ min_i a_i − n (1 + ℓ²) Σ_k δ_k,

    where δ_k is S_k's computed negative part (the URDF reader accepts principal moments
    negative by 1e-9 of the trace) plus :data:`FLOOR_SLACK` ‖S_k‖_F, rounded down. A
    payload added to a body by pinocchio's inertia sum is in its S_k. −∞ when some drive
    has no armature (the floor would be at most 0, which proves nothing) or a prismatic
    joint has no finite limit.
    """
    armature = np.asarray(model.armature, dtype=float)
    if model.nv == 0 or not np.all(armature > 0):
        return -np.inf
    n = model.nv
    links = _links(model, np.ones(n))
    reach = sum(float(np.linalg.norm(lk.translation)) for lk in links)
    for i, lk in enumerate(links):
        if not lk.revolute:
            travel = max(abs(float(model.lowerPositionLimit[i])),
                         abs(float(model.upperPositionLimit[i])))
            if not math.isfinite(travel):
                return -np.inf
            reach += travel
    negative = 0.0
    for lk in links:
        h = lk.first_moment
        cross = np.array([[0.0, -h[2], h[1]], [h[2], 0.0, -h[0]], [-h[1], h[0], 0.0]])
        spatial = np.block([[lk.mass * np.eye(3), -cross], [cross, lk.inertia]])
        lowest = float(np.linalg.eigvalsh(spatial)[0])
        negative += max(0.0, -lowest) + FLOOR_SLACK * float(np.linalg.norm(spatial))
    loss = float(iv.up(np.array(n * (1.0 + reach * reach) * negative)))
    return float(iv.down(np.array(float(armature.min()) - loss)))


def _inertia_to_parent(lk: _Link, trig: Trig, qi: ca.SX, m: ca.SX, h: Vec, s: Sym
                       ) -> tuple[Vec, Sym]:
    if lk.revolute:
        h, s = _rotate_z(trig[0], trig[1], trig[2], trig[3], h, s)
    else:
        h = [h[0], h[1], h[2] + qi * m]
        s = _prismatic_shift(m, h, s, qi)
    return _translate(m, _rot_vec(lk.rotation, h), _rot_sym(lk.rotation, s), lk.translation)


def _prismatic_shift(m: ca.SX, h_new: Vec, s: Sym, qi: ca.SX) -> Sym:
    """Ī after moving the origin by −q e_z, given the already shifted first moment.

    With t = q e_z and the old first moment h = h_new − m t: Ī' = Ī + m(|t|²I − t tᵀ)
    + 2(t·h)I − (h tᵀ + t hᵀ); in terms of h_new: xx, yy gain 2 q h_new_z − m q², and
    xz, yz lose q h_new_x, q h_new_y.
    """
    out = dict(s)
    zz = 2 * qi * h_new[2] - m * qi * qi
    out[0, 0], out[1, 1] = s[0, 0] + zz, s[1, 1] + zz
    out[0, 2], out[1, 2] = s[0, 2] - qi * h_new[0], s[1, 2] - qi * h_new[1]
    return out


def _force_to_parent(lk: _Link, trig: Trig, qi: ca.SX, f: Vec, tq: Vec) -> tuple[Vec, Vec]:
    """Carry a column of I^c S (f in kg·m, moment tq about the origin in kg·m²) upward."""
    if lk.revolute:
        c, s = trig[0], trig[1]
        f = [c * f[0] - s * f[1], s * f[0] + c * f[1], f[2]]
        tq = [c * tq[0] - s * tq[1], s * tq[0] + c * tq[1], tq[2]]
    else:  # origin moves by q e_z: n' = n + q e_z × f
        tq = [tq[0] - qi * f[1], tq[1] + qi * f[0], tq[2]]
    f, tq = _rot_vec(lk.rotation, f), _rot_vec(lk.rotation, tq)
    p = lk.translation
    cross = [p[1] * f[2] - p[2] * f[1], p[2] * f[0] - p[0] * f[2], p[0] * f[1] - p[1] * f[0]]
    return f, [tq[k] + cross[k] for k in range(3)]


@dataclass(frozen=True)
class MassModel:
    """M(q) of a robot as SX, with the functions the proof evaluates on cells.

    Attributes:
        n: Number of joints.
        q: The SX symbol of the joint coordinates (rad or m).
        M: The n×n SX inertia matrix (kg·m²).
        depends: Per joint, whether M depends on it *structurally* (CasADi's
            ``which_depends`` on the graph, not a numerical test).
        revolute: Per joint, revolute (M then depends on q_i only through sin and cos of
            q_i and 2q_i, so it is 2π-periodic in q_i) or prismatic.

    """

    n: int
    q: ca.SX
    M: ca.SX
    depends: tuple[bool, ...]
    revolute: tuple[bool, ...]

    @property
    def active(self) -> tuple[int, ...]:
        """Indices of the joints M depends on."""
        return tuple(i for i, d in enumerate(self.depends) if d)

    @functools.cached_property
    def half_turn(self) -> tuple[bool, ...]:
        """Per joint, M is π-periodic in it (read from the graph: :func:`half_turns`)."""
        return half_turns([self.function()], self.n)

    def upper(self) -> ca.SX:
        """The upper triangle of M, row by row, as a column of n(n+1)/2 entries."""
        return ca.vertcat(*[self.M[i, j] for i in range(self.n) for j in range(i, self.n)])

    def function(self) -> ca.Function:
        """The function q → M (n×n)."""
        return ca.Function("rct_crba", [self.q], [self.M], {"cse": True})

    def taylor_functions(self) -> Mapping[str, ca.Function]:
        """Functions of q for a Taylor model in the active joints, on the upper triangle.

        ``"value"``: q → (M_u, ∂M_u/∂q_A), shapes (t, 1) and (t, d); ``"hessian"``:
        q → ∂²M_u/∂q_A² as (t·d, d), row ``e·d + k`` holding ∂²M_e/∂q_k∂q_l in column l.
        Here t = n(n+1)/2, A the active joints, d = len(A).
        """
        qa = ca.vertcat(*[self.q[i] for i in self.active])
        mu = self.upper()
        grad = ca.jacobian(mu, qa)
        hess = ca.jacobian(ca.reshape(grad.T, -1, 1), qa)
        return {
            "value": ca.Function("rct_crba_value", [self.q], [mu, grad], {"cse": True}),
            "hessian": ca.Function("rct_crba_hessian", [self.q], [hess], {"cse": True}),
        }


def mass_model(model: pin.Model, *, scales: np.ndarray | None = None) -> MassModel:
    """Build :class:`MassModel` from a pinocchio model (see :func:`crba` for the args)."""
    q = ca.SX.sym("q", model.nv)
    m = crba(model, q, scales=scales)
    fn = ca.Function("rct_crba", [q], [m], ["q"], ["M"])
    depends = tuple(bool(d) for d in fn.which_depends("q", ["M"], 1, False))
    revolute = tuple(j.revolute for j in _joints(model))
    return MassModel(n=model.nv, q=q, M=m, depends=depends, revolute=revolute)


def unpack_upper(flat: np.ndarray, n: int) -> np.ndarray:
    """(..., n(n+1)/2) upper-triangle rows → (..., n, n) symmetric matrices."""
    iu = np.triu_indices(n)
    out = np.zeros((*flat.shape[:-1], n, n))
    out[..., iu[0], iu[1]] = flat
    out[..., iu[1], iu[0]] = flat
    return out


def _sum(terms: list[ca.SX]) -> ca.SX:
    """Σ terms, leaving structural zeros out of the graph."""
    acc = ca.SX(0)
    for t in terms:
        if not t.is_zero():
            acc = t if acc.is_zero() else acc + t
    return acc


def _rotz_t(c: ca.SX, s: ca.SX, v: Vec) -> Vec:
    """Rz(q)ᵀ v, with c, s = cos q, sin q."""
    return [_sum([c * v[0] if not v[0].is_zero() else ca.SX(0),
                  s * v[1] if not v[1].is_zero() else ca.SX(0)]),
            _sum([-s * v[0] if not v[0].is_zero() else ca.SX(0),
                  c * v[1] if not v[1].is_zero() else ca.SX(0)]), v[2]]


def _rot_vec_t(r: np.ndarray, v: Vec) -> Vec:
    """Rᵀ v for a constant rotation R (zero coefficients and zero entries left out)."""
    return [_sum([float(r[a, k]) * v[a] for a in range(3) if r[a, k] != 0 and not v[a].is_zero()])
            for k in range(3)]


def gravity(model: pin.Model, q: ca.SX, *, scales: np.ndarray | None = None) -> ca.SX:
    """g(q) (N·m or N, n×1 SX), the generalised gravity of a fixed-base chain, in body frames.

    The composite of the subtree of joint i, mass ``m_i`` (kg) and first moment ``h_i``
    (kg·m) in body frame i, is accumulated child to parent as in :func:`crba`; the gravity
    vector (m/s², pinocchio's ``model.gravity``) is carried from the base down into each
    joint's pre-joint frame, ``ĝ_i = Cᵢᵀ g_parent`` (then ``g_i = Rz(q_i)ᵀ ĝ_i`` for the
    children). The gravity wrench on the subtree about joint i's origin is ``(m g, h × g)``
    and ``g_i = −S_iᵀ`` of it: ``−((Rz(q_i) h_i) × ĝ_i)_z`` for a revolute joint (the z
    component of a cross product is invariant under Rz, and this way q_i enters one factor
    only), ``−m_i ĝ_i,z`` for a prismatic one. Checked against pinocchio's
    ``computeGeneralizedGravity``.

    Args:
        model: As for :func:`crba`.
        q: SX column of the n joint coordinates (rad or m).
        scales: Optional factor per joint multiplying its body's mass (default all ones).

    """
    n = model.nv
    links = _links(model, np.ones(n) if scales is None else np.asarray(scales, float))
    trig = [(ca.cos(q[i]), ca.sin(q[i])) for i in range(n)]
    g_world: Vec = [ca.SX(float(v)) for v in np.asarray(model.gravity.linear, float)]
    pre: list[Vec] = []  # ĝ_i, gravity in joint i's pre-joint frame
    body: list[Vec] = []  # gravity in body frame i
    for i, lk in enumerate(links):
        parent = g_world if lk.parent < 0 else body[lk.parent]
        g_hat = _rot_vec_t(lk.rotation, parent)
        pre.append(g_hat)
        body.append(_rotz_t(*trig[i], g_hat) if lk.revolute else g_hat)
    mass: list[ca.SX] = [ca.SX(lk.mass) for lk in links]
    first: list[Vec] = [[ca.SX(float(v)) for v in lk.first_moment] for lk in links]
    out = ca.SX.zeros(n, 1)
    for i in reversed(range(n)):
        lk, h, g_hat = links[i], first[i], pre[i]
        if lk.revolute:
            c, s = trig[i]
            h = [_sum([c * h[0], -s * h[1]]), _sum([s * h[0], c * h[1]]), h[2]]
            out[i] = _sum([h[1] * g_hat[0], -(h[0] * g_hat[1])])  # −(h × ĝ)_z
        else:
            h = [h[0], h[1], _sum([h[2], q[i] * mass[i]])]
            out[i] = -(mass[i] * g_hat[2])
        if lk.parent >= 0:
            h2 = _rot_vec(lk.rotation, h)
            p = lk.parent
            mass[p] = mass[p] + mass[i]
            first[p] = [_sum([first[p][k], h2[k], float(lk.translation[k]) * mass[i]])
                        for k in range(3)]
    return out
