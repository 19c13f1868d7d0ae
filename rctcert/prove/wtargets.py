"""The ‖w‖ bound of a Problem as one search: which terms its triangle bounds have.

With the real robot ``M = Σ_k s_k M_k + m_p M_p``, ``g = Σ_k s_k g_k + m_p g_p``
(s_k ∈ [1 − x, 1 + x], m_p ∈ [m_lo, m_hi], payload at its frame's origin) and the
controller's M_c, g_c (:mod:`rctcert.dynamics.controller`), with m̄ and r_m the payload
mass range's centre and half-width:

* ``ΔM = (M_nom − M_c + m̄ M_p) + Σ_k (s_k − 1) M_k + (m_p − m̄) M_p``, so
  ``‖ΔM a‖ ≤ ‖(M_nom − M_c + m̄ M_p) a‖ + x Σ_k ‖M_k a‖ + r_m ‖M_p a‖``; with a nominal
  M_c the first and last terms merge into ``m_hi ‖M_p a‖``;
* ``Δg`` likewise, with g_c = g_nom (``gravity = "nominal"``: ``m_hi ‖g_p‖ + x Σ ‖g_k‖``)
  or g_c = 0 (``‖g_nom + m̄ g_p‖ + r_m ‖g_p‖ + x Σ ‖g_k‖``);
* D is the ``dC_max`` search's triangle bound (:mod:`rctcert.prove.ctargets`), σ the
  ``sigma`` search's all-lower vertex (:mod:`rctcert.prove.constants`).

Not searched (w stays sampled, as dC_max does) with a payload offset cube, where M_p, g_p
and C_p depend on the position in a way no vertex argument covers, and above
:data:`MAX_ACCEL_VERTICES` vertices of the q̈_d box.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import casadi as ca
import numpy as np

from rctcert.bounds.vertices import box_vertices
from rctcert.prove import intervals as iv
from rctcert.prove.blocks import block_spec, partition, restrict, vanishes
from rctcert.prove.ctargets import dc_provable
from rctcert.prove.family import MatrixSpec
from rctcert.prove.model import gravity
from rctcert.prove.targets import Models, body_scales, with_payload
from rctcert.prove.velocity import VelocitySpec
from rctcert.prove.wbound import WSpec, sum_up, vector_norm_upper

W_KEY = "w_norm_max"
"""The search's key in a :class:`~rctcert.prove.proofset.ProofSet`."""
MAX_ACCEL_VERTICES = 256
"""Most q̈_d vertices (up to sign) enumerated per cell (9 joints); beyond, w stays sampled."""

Term = tuple[str, ca.SX, float]


def w_provable(models: Models) -> bool:
    """Whether w_max is proven: one payload position, and few enough q̈_d vertices."""
    return dc_provable(models) and len(box_vertices(models.problem.qd_ddot_max)) \
        <= MAX_ACCEL_VERTICES


def _payload_gravity(models: Models) -> ca.SX:
    """``g_p(q)`` of a 1 kg point mass at the payload frame's origin, alone."""
    return gravity(models.payload_model(), models.q)


def _body_gravity(models: Models) -> list[tuple[str, ca.SX]]:
    """``g_k(q)`` per body with inertia (the bodies of :meth:`Models.bodies`)."""
    model = models.problem.robot.model
    return [(name, gravity(model, models.q, scales=s)) for name, s, _ in body_scales(model)]


def accel_terms(models: Models) -> list[Term]:
    """``(label, M_m(q), weight)`` of the triangle bound of ‖ΔM a‖ (empty: ΔM = 0)."""
    p = models.problem
    inertia = p.spec.controller.inertia
    half, mid = 0.5 * (models.m_hi - models.m_lo), 0.5 * (models.m_hi + models.m_lo)
    terms: list[Term] = []
    if inertia == "nominal":
        if models.m_hi > 0:
            terms.append(("payload", models.payload_unit(), models.m_hi))
    else:
        mc = models.controller()
        base = models.nominal - (ca.SX(models.constant()) if mc is None else mc)
        if mid > 0:
            base = base + mid * models.payload_unit()
        terms.append(("nominal - controller + mean payload", base, 1.0))
        if half > 0:
            terms.append(("payload", models.payload_unit(), half))
    if models.x > 0:
        terms += [(f"body {name}", expr, models.x) for name, expr in models.bodies()]
    return terms


def gravity_terms(models: Models) -> list[Term]:
    """``(label, g_m(q), weight)`` of the triangle bound of ‖Δg‖ (empty: Δg = 0)."""
    p = models.problem
    half, mid = 0.5 * (models.m_hi - models.m_lo), 0.5 * (models.m_hi + models.m_lo)
    terms: list[Term] = []
    if p.spec.controller.gravity == "nominal":
        if models.m_hi > 0:
            terms.append(("payload", _payload_gravity(models), models.m_hi))
    else:
        model = (p.robot.model if mid == 0 else with_payload(p, mid, models.positions[0]))
        terms.append(("nominal + mean payload", gravity(model, models.q), 1.0))
        if half > 0:
            terms.append(("payload", _payload_gravity(models), half))
    if models.x > 0:
        terms += [(f"body {name}", expr, models.x) for name, expr in _body_gravity(models)]
    return terms


def mass_terms(models: Models) -> list[Term]:
    """``(label, N_j(q), weight)`` with ``M(θ, q) = Σ_j c_j(θ) N_j(q)``, ``|c_j| ≤ weight``.

    ``M = M_nom + m_p M_p + Σ_k (s_k − 1) M_k``: the nominal model (weight 1), the payload's
    unit M_p (m_hi) and each body's M_k (x). For the symmetries of the true ‖w‖
    (:func:`~rctcert.prove.wbound.w_symmetries`), which the split form needs.
    """
    terms: list[Term] = [("nominal", models.nominal, 1.0)]
    if models.m_hi > 0:
        terms.append(("payload", models.payload_unit(), models.m_hi))
    if models.x > 0:
        terms += [(f"body {name}", expr, models.x) for name, expr in models.bodies()]
    return terms


def friction_bound(models: Models, joints: Sequence[int] | None = None) -> float:
    """A float ≥ ‖viscous ∘ q̇_max‖ + ‖coulomb‖ + d_max (N·m), the engine's φ.

    Over ``joints`` (default: all): a block's friction and the whole disturbance bound.
    """
    p = models.problem
    idx = list(range(p.robot.dof)) if joints is None else list(joints)
    viscous = iv.up(np.abs(p.viscous[idx]) * p.qdot_max[idx])  # the products rounded up too
    return sum_up([vector_norm_upper(viscous), vector_norm_upper(p.coulomb[idx]),
                   float(p.spec.uncertainty.disturbance)])


def _numbers(models: Models, joints: Sequence[int]) -> dict[str, Any]:
    """The WSpec fields of the joints ``joints`` that are numbers, not graphs.

    The q̈_d vertices, ‖q̇_d‖, φ, the friction box and d: the whole robot's for
    :func:`w_spec`, a block's for :func:`w_blocks` (the same fields, one source).
    """
    p, idx = models.problem, list(joints)
    return dict(accel_vertices=box_vertices(p.qd_ddot_max[idx]),
                qd_dot_norm=vector_norm_upper(p.qd_dot_max[idx]),
                friction=friction_bound(models, idx),
                friction_box=(p.viscous * p.qdot_max + p.coulomb)[idx],
                disturbance=float(p.spec.uncertainty.disturbance))


def w_spec(models: Models, sigma: Sequence[MatrixSpec], dc: VelocitySpec | None) -> WSpec:
    """The ‖w‖ search of a Problem, given the σ search's members and the ΔC search's spec."""
    return WSpec.of(
        "norm inequality of w: (A + D |qd_dot| + B + friction) / sigma", models.q,
        sigma=sigma, sigma_factor=models.f_down, mass_scale=models.x, dc=dc,
        accel=accel_terms(models), gravity=gravity_terms(models), revolute=models.revolute,
        upper=models.upper(), upper_factor=models.f_up, mass=mass_terms(models),
        **_numbers(models, range(models.problem.robot.dof)))


def _part(terms: Sequence[tuple[ca.Function, float]], joints: Sequence[int]
          ) -> list[tuple[ca.Function, float]]:
    """Each weighted term's block ``joints``, the terms that vanish on it left out.

    See :func:`~rctcert.prove.blocks.restrict`.
    """
    restricted = [(restrict(f, joints), w) for f, w in terms]
    return [(f, w) for f, w in restricted if not vanishes(f)]


def w_blocks(models: Models, sigma: Sequence[MatrixSpec], dc: VelocitySpec | None
             ) -> list[tuple[tuple[int, ...], WSpec]] | None:
    """‖w‖'s search per block of a tree (:mod:`rctcert.prove.blocks`), or None.

    ``sigma`` and ``dc``: the whole robot's σ members and ΔC spec, as for :func:`w_spec`.
    Where every term is block-diagonal (M's, ΔC's and ΔM's) or block-separable (Δg's),
    ``w = M⁻¹r`` is stacked: ``w_b = M_b⁻¹ r_b`` with ``r_b`` the block's ΔM q̈_d, ΔC q̇_d,
    Δg and friction, which depend on the block's joints, accelerations, velocities and
    parameters alone, plus the block's part of the disturbance, ``‖u_b‖ ≤ ‖u‖ ≤ d``. So
    ``sup ‖w‖ ≤ (Σ_b (sup ‖w_b‖)²)^½``, each block's sup bounded by its own W_b (its own
    q̈_d vertices, ‖q̇_d,b‖, friction and the whole d). None when the terms do not split,
    when ΔC is not proven (a payload offset cube), or above :data:`MAX_ACCEL_VERTICES`
    vertices in a block.
    """
    if not dc_provable(models):
        return None
    p, q = models.problem, models.q

    def fns(terms: Sequence[Term]) -> list[tuple[ca.Function, float]]:
        return [(ca.Function(f"rct_w_{k}", [q], [e]), w) for k, (_, e, w) in enumerate(terms)]

    accel, grav = fns(accel_terms(models)), fns(gravity_terms(models))
    mass = fns(mass_terms(models))
    upper = [ca.Function(f"rct_w_up_{k}", [q], [e]) for k, e in enumerate(models.upper())]
    blocks = partition([*(s.function for s in sigma), *(dc.functions if dc else ()),
                        *(f for f, _ in accel), *(f for f, _ in grav), *upper,
                        *(f for f, _ in mass)])
    if len(blocks) == 1:
        return None
    out = []
    for joints in blocks:
        idx = list(joints)
        numbers = _numbers(models, idx)
        if len(numbers["accel_vertices"]) > MAX_ACCEL_VERTICES:
            return None
        label = "joints " + ", ".join(p.joint_names[j] for j in idx)
        b_sigma = tuple(block_spec(s, joints, label) for s in sigma)
        b_dc = block_spec(dc, joints, label) if dc is not None else None
        b_accel, b_grav, b_mass = (_part(t, idx) for t in (accel, grav, mass))
        out.append((joints, WSpec(
            f"norm inequality of w: (A + D |qd_dot| + B + friction) / sigma, {label}",
            sigma=b_sigma, sigma_factor=models.f_down, mass_scale=models.x,  # type: ignore[arg-type]
            dc=b_dc, accel=tuple(f for f, _ in b_accel),  # type: ignore[arg-type]
            accel_weights=tuple(float(w) for _, w in b_accel),
            accel_vertices=tuple(tuple(float(v) for v in row) for row in numbers["accel_vertices"]),
            gravity=tuple(f for f, _ in b_grav), gravity_weights=tuple(float(w) for _, w in b_grav),
            qd_dot_norm=numbers["qd_dot_norm"], friction=numbers["friction"],
            friction_box=tuple(float(h) for h in numbers["friction_box"]),
            disturbance=numbers["disturbance"], revolute=tuple(models.revolute[j] for j in idx),
            upper=tuple(restrict(f, idx) for f in upper), upper_factor=models.f_up,
            mass=tuple(f for f, _ in b_mass), mass_weights=tuple(float(w) for _, w in b_mass))))
    return out


__all__ = ["MAX_ACCEL_VERTICES", "W_KEY", "accel_terms", "friction_bound", "gravity_terms",
           "mass_terms", "w_blocks", "w_provable", "w_spec"]
