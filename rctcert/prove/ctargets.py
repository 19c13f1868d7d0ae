"""The velocity-dependent constants of a Problem as searches: Cc_max, Mcdot_max, dC_max.

What each constant is a sup over q of (:mod:`rctcert.prove.velocity` bounds it per cell),
as the sampled engine (:mod:`rctcert.bounds.engine`) defines it per configuration:

* ``Cc_max`` = sup ‖C_c(q, q̇)‖ over the velocity box's vertices: the Christoffel matrix of
  the nominal M (``coriolis = "nominal"``); C_c = 0 for ``coriolis = "none"`` (no search);
* ``Mcdot_max`` = sup ‖Ṁ_c(q, q̇)‖: Σ_k q̇_k ∂M_nom/∂q_k (``inertia = "nominal"``), its
  diagonal (``"diagonal"``), 0 for a constant M_c (no search);
* ``dC_max`` = sup ‖C − C_c‖ over the velocity box and the parameter box, by the triangle
  inequality over the parameters (sound): with the real C = Σ_k s_k C_k + m_p C_p,
  s_k ∈ [1 − x, 1 + x], m_p ∈ [m_lo, m_hi] (payload at the frame's origin),

  - nominal C_c = Σ_k C_k: ``‖ΔC‖ ≤ x Σ_k ‖C_k‖ + m_hi ‖C_p‖``;
  - no C_c: ``‖ΔC‖ ≤ ‖C_nom + m̄ C_p‖ + x Σ_k ‖C_k‖ + r_m ‖C_p‖`` (m̄, r_m the payload
    mass range's centre and half-width),

  per velocity vertex and maximised over them: the function the engine computes per
  configuration when the vertices exceed its budget (``method = sound``); where it
  enumerates the vertices (exact), its value is below this one. A payload offset cube
  makes C_p quadratic in the position, which no vertex argument covers: dC_max is then
  not searched (it stays sampled, and the certificate says so).

Units: kg·m²/s.
"""

from __future__ import annotations

import casadi as ca

from rctcert.prove.coriolis import CORIOLIS, MDOT, MDOT_DIAGONAL
from rctcert.prove.model import crba
from rctcert.prove.targets import Models, with_payload
from rctcert.prove.velocity import VelocitySpec

CC_KEY, MCDOT_KEY, DC_KEY = "coriolis_max", "mcdot_max", "dc_max"
"""The searches' keys in a :class:`~rctcert.prove.proofset.ProofSet`."""


def dc_provable(models: Models) -> bool:
    """Whether dC_max is proven: the payload has one position (no offset cube)."""
    return len(models.positions) == 1 and not models.positions.any()


def dc_terms(models: Models) -> list[tuple[str, ca.SX, float]]:
    """``(label, M_m(q) in SX, weight)`` of the triangle bound of ‖ΔC‖ (empty: ΔC = 0)."""
    p = models.problem
    terms: list[tuple[str, ca.SX, float]] = []
    half = 0.5 * (models.m_hi - models.m_lo)
    if p.spec.controller.coriolis == "nominal":
        if models.m_hi > 0:
            terms.append(("payload", models.payload_unit(), models.m_hi))
    else:
        mid = 0.5 * (models.m_hi + models.m_lo)
        base = (models.nominal if mid == 0 else
                crba(with_payload(p, mid, models.positions[0]), models.q))
        terms.append(("nominal + mean payload", base, 1.0))
        if half > 0:
            terms.append(("payload", models.payload_unit(), half))
    if models.x > 0:
        terms += [(f"body {name}", expr, models.x) for name, expr in models.bodies()]
    return terms


def velocity_specs(models: Models) -> dict[str, VelocitySpec]:
    """The velocity searches a Problem needs, by key (none for a constant that is 0)."""
    c = models.problem.spec.controller
    v, rev = models.velocity_vertices(), models.revolute
    out: dict[str, VelocitySpec] = {}
    if c.coriolis == "nominal":
        out[CC_KEY] = VelocitySpec.of("C_c nominal", CORIOLIS, models.q, [models.nominal],
                                      [1.0], v, rev)
    if c.inertia in ("nominal", "diagonal"):
        kind = MDOT if c.inertia == "nominal" else MDOT_DIAGONAL
        out[MCDOT_KEY] = VelocitySpec.of(f"Mdot_c {c.inertia}", kind, models.q,
                                         [models.nominal], [1.0], v, rev)
    terms = dc_terms(models) if dc_provable(models) else []
    if terms:
        out[DC_KEY] = VelocitySpec.of(
            "Delta C triangle: " + ", ".join(label for label, _, _ in terms), CORIOLIS,
            models.q, [e for _, e, _ in terms], [w for _, _, w in terms], v, rev)
    return out


__all__ = ["CC_KEY", "DC_KEY", "MCDOT_KEY", "dc_provable", "dc_terms",
           "velocity_specs"]
