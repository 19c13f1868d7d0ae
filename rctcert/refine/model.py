"""The engine's model rebuilt in CasADi SX for the NLPs: the same bodies, the same controller."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import casadi as ca

from rctcert.bounds.engine import BoundEngine

Form = Callable[[ca.SX, ca.SX], ca.SX]
"""A symmetric bilinear form ``(x, y) -> xᵀ N(q) y`` of the model's configuration q."""


# ------------------------------------------------------------------------------------------
# The symbolic model, replicating BoundEngine (and its _controller) in CasADi SX.
# ------------------------------------------------------------------------------------------
def _mat(flat: ca.SX, n: int) -> ca.SX:
    """An n×n matrix from a row-major flat column."""
    return ca.reshape(flat, n, n).T


def _is_zero(expr: Any) -> bool:
    """Whether an SX expression is identically (structurally) zero."""
    if isinstance(expr, int | float):
        return expr == 0
    sx = ca.SX(expr)
    return all(sx.nz[k].is_zero() for k in range(sx.nnz()))


def _coriolis(dm: Sequence[ca.SX], v: ca.SX) -> ca.SX:
    """Christoffel Coriolis matrix from ∂M/∂q_l (list over l) at velocity v.

    ``C_ij = Σ_k ½(∂_k M_ij + ∂_j M_ik − ∂_i M_kj) v_k = ½(Ṁ + A − Aᵀ)`` with
    ``Ṁ = Σ_k v_k ∂_k M`` and column j of A equal to ``(∂_j M) v``.
    """
    mdot = sum((v[k] * dm[k] for k in range(len(dm))), ca.SX(*dm[0].shape))
    a = ca.horzcat(*[ca.mtimes(d, v) for d in dm])
    return 0.5 * (mdot + a - a.T)


class _Model:
    """The engine's real and controller models as CasADi SX expressions of q (and c)."""

    def __init__(self, engine: BoundEngine):
        b, n, nb = engine.basis, engine.n, engine.n_bodies
        self.n = n
        self.q = q = ca.SX.sym("q", n)
        self.c = c = ca.SX.sym("c", 3)
        mf, dmf, gf = b.bodies_function(q)
        self.m_k = [_mat(mf[k * n * n:(k + 1) * n * n], n) for k in range(nb)]
        self.d_k = [[_mat(dmf[k * n**3 + j:(k + 1) * n**3:n], n) for j in range(n)]
                    for k in range(nb)]
        self.g_k = [gf[k * n:(k + 1) * n] for k in range(nb)]
        mp, dmp, gp = b.payload_function(q, c)
        self.m_p, self.g_p = _mat(mp, n), gp
        self.d_p = [_mat(dmp[j::n], n) for j in range(n)]
        self.m_p0 = _mat(b.payload_function(q, ca.DM.zeros(3))[0], n)

        self.m0 = sum(self.m_k[1:], self.m_k[0])
        self.d0 = [sum((d[j] for d in self.d_k[1:]), self.d_k[0][j]) for j in range(n)]
        self.g0 = sum(self.g_k[1:], self.g_k[0])

        ctl = engine.controller
        self.inertia, self.coriolis_model, self.gravity = ctl.inertia, ctl.coriolis, ctl.gravity
        self.mc, self.dc = engine.controller.symbolic(self.m0, self.d0)
        x = engine.x
        self.m_up = (1 + x) * self.m0 + engine.m_hi * self.m_p
        self.m_lo = (1 - x) * self.m0
        self._lo_payload = engine.m_lo > 0 and len(engine.payload_positions) == 1
        if self._lo_payload:
            self.m_lo = self.m_lo + engine.m_lo * self.m_p0
        self._x, self._m_hi, self._m_lo = float(x), float(engine.m_hi), float(engine.m_lo)
        self._forms, self._payload_form = b.forms_function, b.payload_form_function

    # -- bilinear forms: the NLPs' objectives, without the matrices ----------------------
    def body_forms(self, x: ca.SX, y: ca.SX) -> list[ca.SX]:
        """``xᵀ M_k y`` of every body (:func:`rctcert.dynamics.symbolic._body_forms`)."""
        col = self._forms(self.q, x, y)
        return [col[k] for k in range(col.numel())]

    def payload_form(self, x: ca.SX, y: ca.SX, c: ca.SX) -> ca.SX:
        """``xᵀ M_p(q, c) y`` of the unit point mass at offset c."""
        return self._payload_form(self.q, c, x, y)

    def m0_form(self, x: ca.SX, y: ca.SX) -> ca.SX:
        """``xᵀ M y`` of the nominal model."""
        forms = self.body_forms(x, y)
        return sum(forms[1:], forms[0])

    def m_up_form(self, x: ca.SX, y: ca.SX) -> ca.SX:
        """``xᵀ M_up(c) y``, the all-upper inertia (payload at ``self.c``)."""
        out = (1 + self._x) * self.m0_form(x, y)
        return out + self._m_hi * self.payload_form(x, y, self.c) if self._m_hi else out

    def m_lo_form(self, x: ca.SX, y: ca.SX) -> ca.SX:
        """``xᵀ M_lo y``, the all-lower inertia."""
        out = (1 - self._x) * self.m0_form(x, y)
        if self._lo_payload:
            out = out + self._m_lo * self.payload_form(x, y, ca.SX.zeros(3, 1))
        return out

    def mc_form(self, x: ca.SX, y: ca.SX) -> ca.SX:
        """``xᵀ M_c y`` (a diagonal or constant M_c through its matrix)."""
        return self.m0_form(x, y) if self.inertia == "nominal" else ca.bilin(self.mc, x, y)

    def coriolis_form(self, form: Form, x: ca.SX, y: ca.SX, v: ca.SX) -> ca.SX:
        """``xᵀ C(q, v) y`` of the Christoffel matrix of the symmetric form ``form``.

        With ``form(a, b) = aᵀ N(q) b``, :func:`_coriolis`'s three terms are directional
        derivatives in q: ``½(D_v(xᵀNy) + D_y(xᵀNv) − D_x(yᵀNv))``.
        """
        q = self.q
        return 0.5 * (ca.jtimes(form(x, y), q, v) + ca.jtimes(form(x, v), q, y)
                      - ca.jtimes(form(y, v), q, x))

    def c_c_form(self, x: ca.SX, y: ca.SX, v: ca.SX) -> ca.SX:
        """``xᵀ C_c(q, v) y`` (the controller's Coriolis matrix must be the nominal one)."""
        assert self.coriolis_model == "nominal"
        return self.coriolis_form(self.m0_form, x, y, v)

    def mc_dot_form(self, x: ca.SX, y: ca.SX, v: ca.SX) -> ca.SX:
        """``xᵀ Ṁ_c y = D_v(xᵀ M_c y)`` (a diagonal M_c through its matrix)."""
        if self.inertia == "nominal":
            return ca.jtimes(self.m0_form(x, y), self.q, v)
        mdot = self.mc_dot(v)
        assert mdot is not None
        return ca.bilin(mdot, x, y)

    # -- matrices: the warm starts (and the forms' reference in the tests) ----------------
    def c_c(self, v: ca.SX) -> ca.SX | None:
        """The controller's Coriolis matrix (None when the controller has none)."""
        return _coriolis(self.d0, v) if self.coriolis_model == "nominal" else None

    def mc_dot(self, v: ca.SX) -> ca.SX | None:
        """Σ_k v_k ∂M_c/∂q_k (None when M_c is constant)."""
        if self.dc is None:
            return None
        return sum((v[k] * self.dc[k] for k in range(self.n)), ca.SX(self.n, self.n))
