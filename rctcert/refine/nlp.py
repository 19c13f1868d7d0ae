"""Building and solving one IPOPT problem: the variational forms of norms and eigenvalues."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
import scipy.linalg

from rctcert.refine.model import Form, _Model


# ------------------------------------------------------------------------------------------
# NLP construction
# ------------------------------------------------------------------------------------------
class _Builder:
    """Collects the decision variables (q first), constraints and warm-start rules."""

    def __init__(self, model: _Model):
        self.n = model.n
        self.vars: list[ca.SX] = [model.q]
        self.size = model.n
        self.g: list[ca.SX] = []
        self.warm: list[tuple[str, list[ca.SX], list[int]]] = []  # (kind, exprs, offsets)
        self.forms = False  # whether a term's objective is a form rather than its matrix

    def _new(self, name: str) -> tuple[ca.SX, int]:
        x = ca.SX.sym(f"{name}{len(self.vars)}", self.n)
        self.vars.append(x)
        offset, self.size = self.size, self.size + self.n
        return x, offset

    def _unit(self, name: str) -> tuple[ca.SX, int]:
        x, offset = self._new(name)
        self.g.append(ca.dot(x, x))
        return x, offset

    def eig(self, a: ca.SX, which: str, form: Form | None = None) -> ca.SX:
        """xᵀAx over ‖x‖ = 1.

        Warm start: the eigenvector of λmax (``which="max"``), of λmin (``"min"``), or the
        one the solve's sense asks for (``"auto"``). ``form``, when given, is A's bilinear
        form ``(x, y) -> xᵀAy`` written without the matrix (:mod:`rctcert.refine.model`):
        the objective then uses it, and A only serves the warm start.
        """
        x, off = self._unit("x")
        self.warm.append(("eig_" + which, [a], [off]))
        self.forms |= form is not None
        return form(x, x) if form is not None else ca.dot(x, ca.mtimes(a, x))

    def norm(self, a: ca.SX, form: Form | None = None) -> ca.SX:
        """xᵀAy over ‖x‖ = ‖y‖ = 1 (warm: the top singular pair; ``form`` as in :meth:`eig`)."""
        x, ox = self._unit("x")
        y, oy = self._unit("y")
        self.warm.append(("svd", [a], [ox, oy]))
        self.forms |= form is not None
        return form(x, y) if form is not None else ca.dot(x, ca.mtimes(a, y))

    def vnorm(self, u: ca.SX) -> ca.SX:
        """xᵀu over ‖x‖ = 1 (warm: u/‖u‖)."""
        x, off = self._unit("x")
        self.warm.append(("vec", [u], [off]))
        return ca.dot(x, u)

    def geig(self, a: ca.SX, b: ca.SX, form_a: Form | None = None,
             form_b: Form | None = None) -> ca.SX:
        """xᵀAx over xᵀBx = 1 (warm: the top generalised eigenvector; forms as in :meth:`eig`)."""
        x, off = self._new("x")
        self.g.append(form_b(x, x) if form_b is not None else ca.dot(x, ca.mtimes(b, x)))
        self.warm.append(("geig", [a, b], [off]))
        self.forms |= form_a is not None or form_b is not None
        return form_a(x, x) if form_a is not None else ca.dot(x, ca.mtimes(a, x))


@dataclass
class _NLP:
    """An NLP built once (for one constant, or a family of them): IPOPT and warm starts."""

    solver: ca.Function
    warm_fn: ca.Function
    warm: list[tuple[str, list[int]]]
    size: int
    n_g: int
    free_q: np.ndarray  # joints the objective depends on; the others stay at the start


def _sense(kind: str) -> float:
    """The factor that turns a constant into IPOPT's objective (IPOPT minimises)."""
    return -1.0 if kind == "sup" else 1.0


RESOLVE_GAIN = 1e-3
"""A start is solved again (up to ``rounds``) when, at the NLP's optimum, another vertex is
worse and the engine's value exceeds the NLP's by more than this fraction (on ur5 smaller
gains re-solved for 0.003 % on ‖w‖)."""

MAX_ITER = 300
"""IPOPT's iteration limit per solve (the default of :func:`rctcert.refine.refine`). On the
12-joint bench_dof chain κ_life's NLP needs 94–163 iterations from its 8 starts; at 100,
five stopped short and the best refined value came out 7.7e-6 below the converged one."""

IPOPT_OPTIONS: Mapping[str, Any] = {
    "ipopt.print_level": 0,
    "ipopt.sb": "yes",
    "print_time": False,
    "ipopt.tol": 1e-10,
    "ipopt.bound_relax_factor": 0.0,  # iterates stay in the region: f is at a real q
    "error_on_fail": False,  # a failed solve returns its status; the sample is kept
}
"""Options of every solver (``ipopt.max_iter`` comes from :func:`refine`)."""


def _finish(model: _Model, bld: _Builder, objective: ca.SX, params: list[ca.SX],
            kind: str | None, max_iter: int) -> _NLP:
    """Build the solver.

    ``kind=None``: the objective already carries the sense (as a parameter, for an NLP
    shared by a sup and an inf).
    """
    sense = 1.0 if kind is None else _sense(kind)
    # The last parameter scales the objective to order one (1/|value at the start|), so that
    # IPOPT's absolute tolerances are relative ones whatever the constant's unit.
    scale = ca.SX.sym("scale")
    p = ca.vertcat(*params, scale)
    # Common subexpressions merged: the forms' calls each inline the kinematics.
    nlp = {"x": ca.vertcat(*bld.vars), "f": ca.cse(sense * scale * objective),
           "g": ca.cse(ca.vertcat(*bld.g)), "p": p}
    opts = dict(IPOPT_OPTIONS)
    opts["ipopt.max_iter"] = max_iter
    solver = ca.nlpsol("rct_refine", "ipopt", nlp, opts)
    exprs = [e for _, es, _ in bld.warm for e in es]
    warm_fn = ca.Function("rct_warm", [model.q, p], exprs)
    warm = [(k, offs) for k, _, offs in bld.warm]
    # A joint the NLP does not depend on (e.g. the first joint of an arm whose base axis is
    # vertical: M, C and g are invariant under it) is a flat direction that only slows IPOPT;
    # it is held at the start (IPOPT removes fixed variables). Where terms are written as
    # forms, their matrices say it: a form is the same function of q, but the kinematics it
    # goes through depend structurally on joints the matrix's entries have shed.
    f_and_g = (ca.vertcat(*(ca.vec(e) for e in exprs)) if bld.forms
               else ca.vertcat(objective, *bld.g))
    free_q = np.zeros(model.n, dtype=bool)  # one sparsity sweep, not one per joint
    free_q[np.unique(np.asarray(ca.jacobian_sparsity(f_and_g, model.q).get_col(), int))] = True
    return _NLP(solver, warm_fn, warm, bld.size, len(bld.g), free_q)


def _warm_start(nlp: _NLP, q0: np.ndarray, p: np.ndarray, sense: float) -> np.ndarray:
    """The NLP's initial point: q0, and each auxiliary vector from its matrix at q0."""
    x0 = np.zeros(nlp.size)
    n = len(q0)
    x0[:n] = q0
    mats = [np.array(m) for m in nlp.warm_fn.call([q0, p])] if nlp.warm else []
    i = 0
    for kind, offs in nlp.warm:
        if kind.startswith("eig"):
            a = mats[i]
            i += 1
            _, vecs = np.linalg.eigh(0.5 * (a + a.T))
            top = kind == "eig_max" or (kind == "eig_auto" and sense < 0)
            x0[offs[0]:offs[0] + n] = vecs[:, -1 if top else 0]
        elif kind == "svd":
            a = mats[i]
            i += 1
            u, _, vt = np.linalg.svd(a)
            x0[offs[0]:offs[0] + n], x0[offs[1]:offs[1] + n] = u[:, 0], vt[0]
        elif kind == "vec":
            u = mats[i].reshape(-1)
            i += 1
            nu = np.linalg.norm(u)
            x0[offs[0]:offs[0] + n] = u / nu if nu > 0 else np.eye(n)[0]
        else:  # geig
            a, b = mats[i], mats[i + 1]
            i += 2
            _, vecs = scipy.linalg.eigh(0.5 * (a + a.T), 0.5 * (b + b.T))
            x0[offs[0]:offs[0] + n] = vecs[:, -1]
    return x0
