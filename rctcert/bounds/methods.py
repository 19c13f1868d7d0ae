"""How each bound constant handles the sets other than q, said in one sentence.

The method (:class:`~rctcert.status.Method`: exact, vertex, sound or sampled) and the
argument behind it (monotonicity, convexity, linearity in q̇, the triangle inequality, the
Neumann split of ‖w‖) as the certificate states them in ``bounds.<k>.method`` and
``bounds.<k>.basis``.
"""

from __future__ import annotations

from rctcert.bounds.parameters import Sets
from rctcert.status import Method


def method_of(e: Sets, name: str) -> tuple[Method, str]:
    """How constant ``name`` handles the sets other than q, and the sentence saying why."""
    offset = len(e.payload_positions) > 1
    if name in ("Mc_max", "sigma_c", "Mcinv_max"):
        return Method.EXACT, ("The controller's model has no uncertain parameter: exact "
                              "at each q.")
    if name in ("M_max", "kappa_life", "kappa_relax"):
        upper = ("M is Loewner-increasing in every mass scale and in the payload mass, so "
                 "the all-upper vertex is the worst")
        return Method.VERTEX, upper + ("; λmax is convex in the payload position, so the "
                                       "cube's corners are exact." if offset else ".")
    if name in ("sigma", "Minv_max"):
        if e.m_lo > 0 and offset:
            return Method.SOUND, ("All mass scales at their lower end; the payload (only "
                                  "adding inertia, but non-convex in its position) is "
                                  "left out: a lower bound on λmin.")
        return Method.VERTEX, ("M is Loewner-increasing in every parameter: the all-lower "
                               "vertex.")
    vb = e.velocity
    grouped = (f"the grouped bound over the velocity box (its {vb.count} vertices up to sign "
               f"exceed the budget of {vb.budget} norms): the norm is a seminorm of q̇, so "
               "its sup is at most the sum over groups of joints of each group's vertex "
               "maximum (rctcert.bounds.velocity)")
    if name in ("Cc_max", "Mcdot_max"):
        if not vb.exact(1):
            return Method.SOUND, ("Linear in q̇: " + grouped + "; attained is the value "
                                  "at a real vertex.")
        return Method.VERTEX, ("Linear in q̇: exact at the vertices of the velocity box "
                               f"({vb.count} up to sign).")
    not_convex = (" ΔC and ΔM q̈_d are quadratic in the payload position, so over its cube "
                  "they are sampled at the centre and corners, not proven.")
    if name == "dC_max" and not e.dc_velocity_exact:
        over = ("every parameter vertex" if e.params_exact else "the triangle inequality "
                "‖B‖ + Σ r_k‖C_k‖ over the parameter box")
        text = (f"Bilinear in (q̇, parameters): {over} at each q̇, then " + grouped + ".")
        return (Method.SAMPLED, text + not_convex) if offset else (Method.SOUND, text)
    if name == "dC_max":
        if e.params_exact:
            text = "Bilinear in (q̇, parameters): exact over the vertices of both boxes."
        else:
            text = ("Exact over the velocity vertices; over the parameter box, the "
                    "triangle inequality ‖B‖ + Σ r_k‖C_k‖ (2^K vertices exceed the "
                    f"budget of {e.exact_limit}).")
        if offset:
            return Method.SAMPLED, text + not_convex
        return (Method.VERTEX if e.params_exact else Method.SOUND), text
    if name == "w_max":
        text = ("The smaller, per configuration, of the Neumann split around a reference "
                "inertia R, ‖w‖ ≤ ‖R⁻¹r‖ + η λmin(R)^-½‖L⁻¹r‖ with M_lo ⪯ M ⪯ M_hi "
                "(rctcert.bounds.residual), and the norm inequality ‖M⁻¹‖(sup‖ΔM q̈_d‖ "
                "+ ‖ΔC‖‖q̇_d‖ + sup‖Δg‖ + ‖F_v q̇‖ + ‖f_c‖ + d); each sup at vertices "
                "(or by the triangle inequality over the parameters)"
                + ("" if e.dc_velocity_exact else "; over q̇, " + grouped) + ".")
        return (Method.SAMPLED, text + not_convex) if offset else (Method.SOUND, text)
    raise KeyError(name)  # pragma: no cover


__all__ = ["method_of"]
