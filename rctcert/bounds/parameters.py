"""The worst case over the parameter box at each configuration: ΔC, ΔM q̈_d and Δg.

The real robot's parameters (a scale per link, the payload mass) enter M, C and g linearly,
so at each configuration the worst case over their box is a vertex maximum of an affine
function's norm (:func:`rctcert.bounds.vertices.sup_norm_affine`): exact by enumeration
within the engine's vertex budget, else the triangle inequality (sound, with the value
reached at a real vertex beside it). Over the velocity box ΔC is enumerated at every vertex
within the velocity budget, else bounded by the grouped bound of
:mod:`rctcert.bounds.velocity`. The payload position inside its offset cube is
enumerated at the cube's centre and corners. Each function takes the
engine's sets (:class:`Sets`: radii, vertices, budget).
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from rctcert.bounds.pruning import vertex_max
from rctcert.bounds.velocity import VelocityBox
from rctcert.bounds.vertices import contract, sign_patterns, spectral_norm, sup_norm_affine
from rctcert.dynamics.symbolic import BodyTerms, christoffel
from rctcert.native.kernels import vertex_spectral_norms
from rctcert.ties import worst_index


class Sets(Protocol):
    """What these arguments read of the engine: the sets other than q, and the budget."""

    radii: np.ndarray
    """Half-widths of the parameter box: one per inertial body (mass scale x), then the
    payload mass's half-range (kg)."""
    m_mid: float
    """The payload mass range's centre, kg."""
    m_lo: float
    """Its lower end, kg."""
    params_exact: bool
    """Whether the parameter vertices fit the budget (else the triangle inequality)."""
    exact_limit: int
    """Matrix norms per configuration that vertex enumeration may cost."""
    accel_vertices: np.ndarray
    """Vertices of the q̈_d box, rad/s², ``(A, n)``."""
    velocity_vertices: np.ndarray
    """Vertices of the q̇ box up to sign, rad/s, ``(P, n)`` (empty above the budget)."""
    velocity: VelocityBox
    """The q̇ box: its vertices by index, and the grouped bound above the budget."""
    dc_velocity_exact: bool
    """Whether ‖ΔC‖ enumerates every velocity vertex (else the grouped bound)."""
    accel_box: VelocityBox
    """The q̈_d box (the same sups, with vector norms)."""
    payload_positions: np.ndarray
    """The payload offsets enumerated (the cube's centre and corners), m, ``(C, 3)``."""

VECTOR_FACTOR = 64
"""Vector norms are ~n² times cheaper than a spectral norm, so enumerations of vectors get
this many times the engine's vertex budget."""


def payload_options(payloads: list[BodyTerms]) -> list[BodyTerms | None]:
    """The payload positions to maximise over, or [None] when there is no payload."""
    return list(payloads) if payloads else [None]

def param_terms(body: np.ndarray, payload: np.ndarray | None) -> np.ndarray:
    """Stack the K body directions and the payload direction on axis 2."""
    if payload is None:
        payload = np.zeros_like(body[:, :, :1])
    return np.concatenate([body, payload], axis=2)

def delta_c(e: Sets, bt: BodyTerms, gamma_c: np.ndarray, payloads: list[BodyTerms],
        v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """sup‖C − C_c‖ per (payload position, q): values, attained values, worst q̇ index."""
    gamma_k = christoffel(bt.dM)  # (N, K, n, n, n)
    # C − C_c at the centre is gamma_b0 · q̇. The Christoffel symbols of the summed ∂M
    # are computed as C_c's are, so that with a nominal C_c the difference is exactly 0
    # (summing the bodies' symbols instead leaves rounding noise of 1e-15).
    gamma_b0 = christoffel(bt.dM.sum(axis=1)) - gamma_c
    if not e.dc_velocity_exact:
        return _delta_c_grouped(e, gamma_k, gamma_b0, payloads)
    r = e.radii  # (K + 1,): the bodies, then the payload mass
    keep = np.flatnonzero(r > 0)
    # Sound bound: the body norms ‖Γ_k·v‖ do not depend on the payload position.
    norm_k = None if e.params_exact else vertex_spectral_norms(gamma_k, v)  # (N, K, P)
    out: list[np.ndarray] = []
    att: list[np.ndarray] = []
    which: list[np.ndarray] = []
    for pt in payload_options(payloads):
        gamma_p = np.zeros_like(gamma_b0) if pt is None else christoffel(pt.dM[:, 0])
        gamma_b = gamma_b0 + e.m_mid * gamma_p
        if norm_k is None:  # exact: every parameter vertex, every velocity vertex
            corners = _parameter_corners(gamma_b, gamma_k, gamma_p, r, keep)
            # max over the parameter vertices, then the velocity vertices (pruning.vertex_max:
            # the numbers of the full enumeration, fewer eigenproblems)
            top, worst = vertex_max(corners, v, np.ones(corners.shape[1]), "max", False)
            out.append(top)
            att.append(top)
        else:  # sound: ‖B(v)‖ + Σ_k r_k ‖C_k(v)‖ per velocity vertex
            value = vertex_spectral_norms(gamma_b, v) + np.einsum("k,bkp->bp", r[:-1], norm_k)
            if pt is not None and r[-1] > 0:
                value = value + r[-1] * vertex_spectral_norms(gamma_p, v)
            worst = worst_index(value, axis=1)
            # Attained: the two uniform parameter vertices, at the worst velocity vertex.
            total = np.einsum("k,bk...->b...", r[:-1], gamma_k) + r[-1] * gamma_p
            c_b, c_t = (np.einsum("bilj,bj->bil", g, v[worst]) for g in (gamma_b, total))
            out.append(value.max(axis=1))
            att.append(np.maximum(spectral_norm(c_b + c_t), spectral_norm(c_b - c_t)))
        which.append(worst)
    return np.stack(out), np.stack(att), np.stack(which)

def _parameter_corners(gamma_b: np.ndarray, gamma_k: np.ndarray, gamma_p: np.ndarray,
                       r: np.ndarray, keep: np.ndarray) -> np.ndarray:
    """ΔC's Christoffel tensor at every vertex of the parameter box, ``(N, 2^K, n, n, n)``.

    ``gamma_b + Σ_k ±r_k Γ_k`` over the bodies and the payload mass with ``r_k > 0``.
    """
    dirs = np.concatenate([gamma_k, gamma_p[:, None]], axis=1)[:, keep]
    dirs = dirs * r[keep][:, None, None, None]
    return gamma_b[:, None] + np.moveaxis(
        np.tensordot(sign_patterns(len(keep)), dirs, axes=([1], [1])), 0, 1)


def _delta_c_grouped(e: Sets, gamma_k: np.ndarray, gamma_b0: np.ndarray,
                     payloads: list[BodyTerms]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`delta_c` with the grouped bound over the velocity box.

    Per velocity vertex the parameter box is taken as in :func:`delta_c` (every vertex, a
    max of norms; or the triangle inequality, a weighted sum of norms): either way a
    seminorm of q̇, which :meth:`VelocityBox.sup` bounds. Attained: at the vertex it
    reports, the worst parameter vertex (exact) or the better uniform one (triangle).
    """
    r = e.radii
    keep = np.flatnonzero(r > 0)
    out: list[np.ndarray] = []
    att: list[np.ndarray] = []
    which: list[np.ndarray] = []
    for pt in payload_options(payloads):
        gamma_p = np.zeros_like(gamma_b0) if pt is None else christoffel(pt.dM[:, 0])
        gamma_b = gamma_b0 + e.m_mid * gamma_p
        if e.params_exact:
            x = _parameter_corners(gamma_b, gamma_k, gamma_p, r, keep)
            res = e.velocity.sup(x, np.ones(x.shape[1]), reduce="max")
            out.append(res.value)
            att.append(res.attained)
        else:
            x = np.concatenate([gamma_b[:, None], gamma_k, gamma_p[:, None]], axis=1)
            res = e.velocity.sup(x, np.concatenate([[1.0], r]))
            total = np.einsum("k,bk...->b...", r[:-1], gamma_k) + r[-1] * gamma_p
            v = e.velocity.vertex(res.index)
            c_b, c_t = (np.einsum("bilj,bj->bil", g, v) for g in (gamma_b, total))
            out.append(res.value)
            att.append(np.maximum(spectral_norm(c_b + c_t), spectral_norm(c_b - c_t)))
        which.append(res.index)
    return np.stack(out), np.stack(att), np.stack(which)


def delta_m_accel(e: Sets, bt: BodyTerms, dm_nom: np.ndarray,
              payloads: list[BodyTerms]) -> np.ndarray:
    """Sup over q̈_d vertices and parameters of ‖ΔM q̈_d‖, per configuration.

    Every (q̈_d, parameter) vertex while they fit the vector budget; else the triangle
    inequality over the parameters, ``‖ΔM_0 q̈_d‖ + Σ r_k ‖M_k q̈_d‖`` (a seminorm of
    q̈_d), by :meth:`~rctcert.bounds.velocity.VelocityBox.sup`: every q̈_d vertex within
    the budget (in blocks of configurations), the grouped bound above it.
    """
    box = e.accel_box
    n_keep = int(np.count_nonzero(e.radii > 0))
    if box.vertices is None or 2**n_keep * box.count > e.exact_limit * VECTOR_FACTOR:
        best = np.zeros(len(bt.M))
        keep = np.flatnonzero(e.radii > 0)
        for pt in payload_options(payloads):
            mp = np.zeros_like(dm_nom) if pt is None else pt.M[:, 0]
            base = dm_nom + e.m_mid * mp
            y = np.concatenate([base[:, None], np.concatenate([bt.M, mp[:, None]],
                                                              axis=1)[:, keep]], axis=1)
            grouped = box.sup(y, np.concatenate([[1.0], e.radii[keep]]))
            best = np.maximum(best, grouped.value)
        return best
    a = e.accel_vertices
    mk_a = contract(bt.M, a, out_axis=1)
    base0 = contract(dm_nom, a, out_axis=1)
    best = np.zeros(len(bt.M))
    for pt in payload_options(payloads):
        mp_a = None if pt is None else contract(pt.M[:, 0], a, out_axis=1)[:, :, None]
        base = base0 if mp_a is None else base0 + e.m_mid * mp_a[:, :, 0]
        res = sup_norm_affine(base, param_terms(mk_a, mp_a), e.radii, matrix=False,
                              exact_limit=e.exact_limit * VECTOR_FACTOR,
                              per_config=len(a), worst_over=1)
        best = np.maximum(best, res.value)
    return best

def delta_g(e: Sets, bt: BodyTerms, dg_nom: np.ndarray, payloads: list[BodyTerms]
        ) -> np.ndarray:
    """Sup over parameters of ‖g − g_c‖ (gravity only), per configuration."""
    best = np.zeros(len(bt.g))
    for pt in payload_options(payloads):
        gp = np.zeros_like(bt.g[:, :1]) if pt is None else pt.g
        base = dg_nom if pt is None else dg_nom + e.m_mid * pt.g[:, 0]
        res = sup_norm_affine(base, np.concatenate([bt.g, gp], axis=1), e.radii,
                              matrix=False, exact_limit=e.exact_limit * VECTOR_FACTOR)
        best = np.maximum(best, res.value)
    return best


__all__ = ["VECTOR_FACTOR", "Sets", "delta_c", "delta_g", "delta_m_accel", "param_terms",
           "payload_options"]
