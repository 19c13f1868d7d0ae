"""Local NLP refinement of the sampled worst cases over q (issue 3).

A sampled maximum is a lower estimate of the sup over the region. For each constant whose
worst case depends on q, :func:`refine` starts from the best sampled configurations
(several, spread out over the region) and solves a local NLP with IPOPT (through CasADi)
over q in the region box, the other sets held at the vertex that was worst at the start.
Every eigenvalue and norm is written smoothly through its variational form:

* ``λmax(A) = max xᵀAx`` and ``λmin(A) = min xᵀAx`` over ``‖x‖ = 1``;
* ``‖A‖₂ = max xᵀAy`` over ``‖x‖ = ‖y‖ = 1`` (one pair per norm), ``‖u‖ = max xᵀu``;
* ``λmax(M_c^-½ M M_c^-½) = max xᵀMx`` over ``xᵀM_c x = 1``;
* ``‖M‖/λmin(M_c) = max (xᵀMx)/(yᵀM_c y)`` over ``‖x‖ = ‖y‖ = 1``.

The NLP value is never reported as such. The configuration IPOPT returns is clipped to
the region and handed back to the engine (:meth:`rctcert.bounds.BoundEngine.evaluate`),
which computes the constant there exactly as it does at a sample (every vertex, every
payload position, the sound bound where the engine uses it). That re-evaluated value is
``refined``: it is the engine's value at an actual configuration of the region, so it is
a valid worst-case estimate whatever IPOPT's status, and a mis-specified NLP can only
make refinement useless, never make a bound smaller. When the worst vertex at the new
configuration differs from the one the NLP held fixed, the NLP is solved again from there
with the new vertex (at most ``rounds`` times).

What is refined, per constant (``REFINED_BY`` holds the same text, for the certificate):

* ``M_max``, ``sigma``, ``Mc_max``, ``sigma_c``, ``kappa_life``, ``kappa_relax``: the
  Rayleigh-quotient forms above, at the engine's parameter vertex (all-upper / all-lower)
  and at the payload position that was worst at the start.
* ``Cc_max``, ``Mcdot_max``: ``max xᵀA(q, q̇*)y`` at the velocity vertex q̇* worst at the
  start.
* ``dC_max``: where the engine enumerates the parameter vertices, ``max xᵀΔC(q, q̇*, θ*)y``
  at the worst velocity and parameter vertex of the start. Where the engine uses the
  sound triangle bound ``‖B‖ + Σ r_k‖C_k‖``, the NLP maximises that same expression's
  q-dependence, ``x₀ᵀBy₀ + Σ r_k x_kᵀC_k y_k`` with one unit pair per term.
* ``w_max``: the engine's per-configuration bound
  ``‖M⁻¹‖(sup‖ΔM q̈_d‖ + ‖ΔC‖‖q̇_d‖ + sup‖Δg‖ + friction)`` is a composition of sups;
  with every discrete choice (velocity, acceleration and parameter vertex, payload
  position, or the triangle bound) fixed at the start's worst, it is the smooth
  ``(Σ norms in variational form) / (zᵀM_lo z)``, maximised jointly over q and the unit
  vectors.
* ``Minv_max = 1/σ`` and ``Mcinv_max = 1/σ_c`` follow from the refined ``sigma`` and
  ``sigma_c`` (same configuration).
* A constant that does not depend on q (``M_c`` constant, no Coriolis in the controller)
  is not refined; its status says so.

Cost. Each NLP is built once (the vertex choice, and for the eigenvalue
family the constant itself, are NLP parameters) and cached on the engine; solves are a
few milliseconds to a few tens. The constants are spread over forked worker processes
(``workers``; as the engine's chunks). Starts per constant: :data:`STARTS`.

Usage::

    bounds = engine.run(qs)
    refinements = refine(engine, bounds, qs)
    values = refined_values(refinements)               # what the thresholds use
"""

from __future__ import annotations

import multiprocessing
import time
import weakref
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import casadi as ca
import numpy as np
import scipy.linalg

from rctcert.bounds import CONSTANT_BY_NAME, CONSTANTS, Bound, BoundEngine, default_workers
from rctcert.vertices import sign_patterns

IPOPT_OK = ("Solve_Succeeded", "Solved_To_Acceptable_Level")
"""IPOPT return statuses that mean a local optimum was found."""

NOT_REFINED = "not refined"
"""Prefix of the status of a constant that refinement leaves as sampled."""

DERIVED = {"Minv_max": "sigma", "Mcinv_max": "sigma_c"}
"""Constants that are the reciprocal of another one, at the same configuration."""

REFINED_BY: Mapping[str, str] = {
    "M_max": "IPOPT: max xᵀM(q)x over ‖x‖ = 1 and q in the region, M at the all-upper "
             "vertex and the start's worst payload position.",
    "sigma": "IPOPT: min xᵀM(q)x over ‖x‖ = 1 and q in the region, M at the all-lower "
             "vertex.",
    "Mc_max": "IPOPT: max xᵀM_c(q)x over ‖x‖ = 1 and q in the region.",
    "sigma_c": "IPOPT: min xᵀM_c(q)x over ‖x‖ = 1 and q in the region.",
    "Minv_max": "1/σ at the refined σ's configuration.",
    "Mcinv_max": "1/σ_c at the refined σ_c's configuration.",
    "Cc_max": "IPOPT: max xᵀC_c(q, q̇*)y over ‖x‖ = ‖y‖ = 1 and q, q̇* the start's worst "
              "velocity vertex.",
    "dC_max": "IPOPT over q at the start's worst velocity vertex (and parameter vertex when "
              "the engine enumerates them; else the triangle bound ‖B‖ + Σ r_k‖C_k‖ with one "
              "unit pair (x_k, y_k) per term).",
    "w_max": "IPOPT over q of the engine's norm-inequality bound, each sup at the start's "
             "worst vertex (or triangle bound) and each norm in variational form, divided "
             "by min zᵀM_lo z.",
    "Mcdot_max": "IPOPT: max xᵀ(Σ_k q̇*_k ∂M_c/∂q_k)y over ‖x‖ = ‖y‖ = 1 and q, q̇* the "
                 "start's worst velocity vertex.",
    "kappa_life": "IPOPT: max (xᵀMx)/(yᵀM_c y) over ‖x‖ = ‖y‖ = 1 and q (‖M‖/λmin(M_c) at "
                  "the same q).",
    "kappa_relax": "IPOPT: max xᵀMx over xᵀM_c x = 1 and q (generalised λmax).",
}


@dataclass(frozen=True)
class Refinement:
    """The refined worst case of one bound constant.

    Attributes:
        name: Key of the constant (``M_max``, ``sigma``, ...).
        sampled: The sampled worst case (``Bound.value``).
        refined: The engine's own value at the best configuration the NLP reached (over
            every start and round). Equal to ``sampled`` when the constant was not refined
            or every solve failed.
        value: The worse of the two (sup: the larger; inf: the smaller): what the
            thresholds use.
        q: Where ``value`` is attained, by joint.
        status: IPOPT's return status at the start that gave ``refined`` (e.g.
            ``"Solve_Succeeded"``), or a sentence beginning with ``"not refined"``, or
            ``"derived from sigma: ..."``, or ``"failed: ..."``.
        starts_tried: Starts from which an NLP was solved.
        seconds: Wall time spent on this constant (NLP construction included).
        at: Where ``value`` is attained, in the format of ``Bound.at`` (``q``, and
            ``qdot`` / ``payload_offset`` where the constant has that witness). Holds
            ``sample`` only when the sampled value was kept.
        nlp_value: The NLP's own optimum at ``refined``'s solve (a diagnostic: ``refined``
            is at least this up to IPOPT's tolerance, since the engine also maximises over
            the vertices the NLP held fixed). ``None`` when no NLP was solved.
        start_statuses: IPOPT's status from each start (last round).
        details: Extra values at ``value``'s configuration: ``attained`` for a sound
            ``dC_max``; ``w_terms`` (the four parts of the ‖w‖ bound, N·m) for ``w_max``.
        refined_at: Where ``refined`` is attained, in the format of ``Bound.at`` (``None``
            if nothing was solved); ``refined_at["q"]`` is the configuration by joint.
        refined_by: How ``refined`` was obtained, when not :data:`REFINED_BY`'s text (the
            block-wise combination of :func:`rctcert.blocks.refine_blocks`).

    """

    name: str
    sampled: float
    refined: float
    value: float
    q: dict[str, float]
    status: str
    starts_tried: int
    seconds: float
    at: dict[str, Any] = field(default_factory=dict)
    nlp_value: float | None = None
    start_statuses: tuple[str, ...] = ()
    details: dict[str, Any] = field(default_factory=dict)
    refined_at: dict[str, Any] | None = None
    refined_by: str | None = None

    @property
    def refined_q(self) -> dict[str, float] | None:
        """Where ``refined`` is attained, by joint (``None`` if nothing was solved)."""
        return None if self.refined_at is None else self.refined_at["q"]

    @property
    def improved(self) -> bool:
        """Whether refinement found a worse case than the samples."""
        kind = CONSTANT_BY_NAME[self.name].kind
        return self.refined > self.sampled if kind == "sup" else self.refined < self.sampled

    @property
    def gain(self) -> float:
        """Relative change of the bound from sampled to ``value`` (≥ 0; 0.01 = 1 % worse)."""
        if self.sampled == 0:
            return 0.0
        return abs(self.value - self.sampled) / abs(self.sampled)

    def entry(self) -> dict[str, Any]:
        """The fields the certificate records beside ``value`` and ``method``.

        ``value`` and ``at`` (where the value is attained) are left to the caller, who
        replaces the bound's own with :attr:`value` and :attr:`at`.
        """
        out: dict[str, Any] = {
            "sampled": self.sampled,
            "refined": self.refined,
            "refined_at": self.refined_at,
            "refined_by": (self.refined_by if self.refined_by is not None
                           else REFINED_BY.get(self.name, "")),
            "refine_status": self.status,
            "refine_starts": self.starts_tried,
        }
        out.update(self.details)
        return out


def refined_values(refinements: Mapping[str, Refinement]) -> dict[str, float]:
    """``{name: value}``: the worse of sampled and refined, for the thresholds."""
    return {name: r.value for name, r in refinements.items()}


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

        ctl = engine.p.spec.controller
        self.inertia, self.coriolis_model, self.gravity = ctl.inertia, ctl.coriolis, ctl.gravity
        if ctl.inertia == "nominal":
            self.mc: ca.SX = self.m0
            self.dc: list[ca.SX] | None = self.d0
        elif ctl.inertia == "diagonal":
            self.mc = ca.diag(ca.diag(self.m0))
            self.dc = [ca.diag(ca.diag(d)) for d in self.d0]
        else:  # constant: M at the region's centre, as BoundEngine computes it
            centre = b.bodies(engine.p.q_centre[None, :]).M.sum(axis=1)[0]
            self.mc = ca.SX(ca.DM(centre))
            self.dc = None
        x = engine.x
        self.m_up = (1 + x) * self.m0 + engine.m_hi * self.m_p
        self.m_lo = (1 - x) * self.m0
        if engine.m_lo > 0 and len(engine.payload_positions) == 1:
            self.m_lo = self.m_lo + engine.m_lo * self.m_p0

    def c_c(self, v: ca.SX) -> ca.SX | None:
        """The controller's Coriolis matrix (None when the controller has none)."""
        return _coriolis(self.d0, v) if self.coriolis_model == "nominal" else None

    def mc_dot(self, v: ca.SX) -> ca.SX | None:
        """Σ_k v_k ∂M_c/∂q_k (None when M_c is constant)."""
        if self.dc is None:
            return None
        return sum((v[k] * self.dc[k] for k in range(self.n)), ca.SX(self.n, self.n))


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

    def _new(self, name: str) -> tuple[ca.SX, int]:
        x = ca.SX.sym(f"{name}{len(self.vars)}", self.n)
        self.vars.append(x)
        offset, self.size = self.size, self.size + self.n
        return x, offset

    def _unit(self, name: str) -> tuple[ca.SX, int]:
        x, offset = self._new(name)
        self.g.append(ca.dot(x, x))
        return x, offset

    def eig(self, a: ca.SX, which: str) -> ca.SX:
        """xᵀAx over ‖x‖ = 1.

        Warm start: the eigenvector of λmax (``which="max"``), of λmin (``"min"``), or the
        one the solve's sense asks for (``"auto"``).
        """
        x, off = self._unit("x")
        self.warm.append(("eig_" + which, [a], [off]))
        return ca.dot(x, ca.mtimes(a, x))

    def norm(self, a: ca.SX) -> ca.SX:
        """xᵀAy over ‖x‖ = ‖y‖ = 1 (warm: the top singular pair)."""
        x, ox = self._unit("x")
        y, oy = self._unit("y")
        self.warm.append(("svd", [a], [ox, oy]))
        return ca.dot(x, ca.mtimes(a, y))

    def vnorm(self, u: ca.SX) -> ca.SX:
        """xᵀu over ‖x‖ = 1 (warm: u/‖u‖)."""
        x, off = self._unit("x")
        self.warm.append(("vec", [u], [off]))
        return ca.dot(x, u)

    def geig(self, a: ca.SX, b: ca.SX) -> ca.SX:
        """xᵀAx over xᵀBx = 1 (warm: the top generalised eigenvector)."""
        x, off = self._new("x")
        self.g.append(ca.dot(x, ca.mtimes(b, x)))
        self.warm.append(("geig", [a, b], [off]))
        return ca.dot(x, ca.mtimes(a, x))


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
    nlp = {"x": ca.vertcat(*bld.vars), "f": sense * scale * objective, "g": ca.vertcat(*bld.g),
           "p": p}
    opts = dict(IPOPT_OPTIONS)
    opts["ipopt.max_iter"] = max_iter
    solver = ca.nlpsol("rct_refine", "ipopt", nlp, opts)
    exprs = [e for _, es, _ in bld.warm for e in es]
    warm_fn = ca.Function("rct_warm", [model.q, p], exprs)
    warm = [(k, offs) for k, _, offs in bld.warm]
    # A joint the NLP does not depend on (e.g. the first joint of an arm whose base axis is
    # vertical: M, C and g are invariant under it) is a flat direction that only slows IPOPT;
    # it is held at the start (IPOPT removes fixed variables).
    f_and_g = ca.vertcat(objective, *bld.g)
    free_q = np.array([ca.depends_on(f_and_g, model.q[i]) for i in range(model.n)], dtype=bool)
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


# ------------------------------------------------------------------------------------------
# Per-constant problems: how the NLP is written and how the start's vertex is chosen.
# ------------------------------------------------------------------------------------------
@dataclass
class _Affine:
    """A sup over the parameter box of ‖base + Σ δ_k r_k T_k‖, as the engine handles it.

    ``terms`` are the kept directions (radius > 0 and not identically zero); ``exact``
    says whether the engine enumerates the vertices (then the NLP holds δ fixed through
    the parameter ``weights``) or uses the triangle bound.
    """

    base: ca.SX | None
    terms: list[ca.SX]
    radii: np.ndarray
    exact: bool
    matrix: bool
    weights: ca.SX | None  # NLP parameter, exact only

    def expression(self, bld: _Builder) -> ca.SX:
        norm = bld.norm if self.matrix else bld.vnorm
        if self.zero:
            return ca.SX(0)
        if self.exact:
            assert self.weights is not None
            total = self.base if self.base is not None else ca.SX.zeros(*self.terms[0].shape)
            for k, t in enumerate(self.terms):
                total = total + self.weights[k] * t
            return norm(total)
        out = norm(self.base) if self.base is not None else ca.SX(0)
        for r, t in zip(self.radii, self.terms, strict=True):
            out = out + float(r) * norm(t)
        return out

    @property
    def zero(self) -> bool:
        """Whether the sup is identically zero (no base, no uncertain direction)."""
        return self.base is None and not self.terms

    def evaluator(self, inputs: list[ca.SX]) -> ca.Function:
        zero = ca.SX.zeros(*self.terms[0].shape) if self.terms else ca.SX(0)
        outs = [self.base if self.base is not None else zero] + list(self.terms)
        return ca.Function("rct_affine", inputs, outs)


def _affine(base: ca.SX | None, terms: list[ca.SX], radii: np.ndarray, *, exact: bool,
            matrix: bool, tag: str) -> _Affine:
    keep = [k for k, (t, r) in enumerate(zip(terms, radii, strict=True))
            if r > 0 and not _is_zero(t)]
    if base is not None and _is_zero(base):
        base = None
    weights = ca.SX.sym(f"w_{tag}", len(keep)) if exact and keep else None
    return _Affine(base, [terms[k] for k in keep], np.asarray(radii, float)[keep], exact,
                   matrix, weights)


def _best_pattern(base: np.ndarray, terms: np.ndarray, radii: np.ndarray, matrix: bool
                  ) -> tuple[np.ndarray, float]:
    """Weights δ_k r_k of the worst sign pattern, and its norm (numeric, one config).

    ``base`` is ``(B, ...)`` and ``terms`` ``(B, K, ...)`` over a batch B of candidate
    vertices (velocity or acceleration); returns the best over the batch and the patterns.
    """
    k = terms.shape[1]
    pats = sign_patterns(k) * radii  # (P, K)
    if matrix:
        mats = base[:, None] + np.einsum("pk,bkij->bpij", pats, terms)
        vals = np.linalg.norm(mats, 2, axis=(-2, -1))
    else:
        vecs = base[:, None] + np.einsum("pk,bki->bpi", pats, terms)
        vals = np.linalg.norm(vecs, axis=-1)
    b, pidx = np.unravel_index(int(np.argmax(vals)), vals.shape)
    return np.concatenate([[b], pats[pidx]]), float(vals[b, pidx])


class _Problem:
    """Build the NLP of one constant and choose its parameters at a start."""

    name: str
    kind: str
    nlp: _NLP

    @property
    def sense(self) -> float:
        """IPOPT's objective is ``sense`` times the constant."""
        return _sense(self.kind)

    def params(self, q0: np.ndarray, wit: Mapping[str, int]) -> np.ndarray:
        """NLP parameters (the vertex held fixed) at start q0; ``wit`` is the engine's."""
        raise NotImplementedError


class _Rayleigh(_Problem):
    """Every eigenvalue-type constant: an objective of q (and the payload position c)."""

    def __init__(self, name: str, kind: str, model: _Model, build: Callable[[_Builder], ca.SX],
                 uses_c: bool, positions: np.ndarray, max_iter: int):
        self.name, self.kind = name, kind
        self.uses_c, self.positions = uses_c, positions
        bld = _Builder(model)
        objective = build(bld)
        self.nlp = _finish(model, bld, objective, [model.c] if uses_c else [], kind, max_iter)

    def params(self, q0: np.ndarray, wit: Mapping[str, int]) -> np.ndarray:
        if not self.uses_c:
            return np.zeros(0)
        return self.positions[int(wit.get("payload_position", 0))]


class _EigFamily:
    """One NLP for λmax/λmin of M (all-upper, all-lower) and of M_c.

    The sense and the matrix are NLP parameters: ``sgn · xᵀ(a·M_up(c) + b·M_lo + d·M_c)x``.
    """

    def __init__(self, model: _Model, max_iter: int):
        coef = ca.SX.sym("coef", 4)  # sgn, a, b, d
        bld = _Builder(model)
        a = coef[1] * model.m_up + coef[2] * model.m_lo + coef[3] * model.mc
        self.nlp = _finish(model, bld, coef[0] * bld.eig(a, "auto"), [coef, model.c], None,
                           max_iter)


class _EigView(_Problem):
    """``M_max``, ``sigma``, ``Mc_max`` or ``sigma_c`` on the shared :class:`_EigFamily`."""

    COEF: Mapping[str, tuple[float, float, float]] = {
        "M_max": (1.0, 0.0, 0.0), "sigma": (0.0, 1.0, 0.0),
        "Mc_max": (0.0, 0.0, 1.0), "sigma_c": (0.0, 0.0, 1.0),
    }

    def __init__(self, name: str, family: _EigFamily, positions: np.ndarray):
        self.name, self.kind = name, CONSTANT_BY_NAME[name].kind
        self.nlp, self.positions = family.nlp, positions

    def params(self, q0: np.ndarray, wit: Mapping[str, int]) -> np.ndarray:
        c = (self.positions[int(wit.get("payload_position", 0))] if self.name == "M_max"
             else np.zeros(3))
        return np.concatenate([[self.sense, *self.COEF[self.name]], c])


class _VelocityNorm(_Problem):
    """‖A(q, v)‖ at the start's worst velocity vertex v (``Cc_max``, ``Mcdot_max``)."""

    def __init__(self, name: str, model: _Model, matrix: Callable[[ca.SX], ca.SX | None],
                 vertices: np.ndarray, max_iter: int):
        self.name, self.kind, self.vertices = name, "sup", vertices
        v = ca.SX.sym("v", model.n)
        a = matrix(v)
        assert a is not None
        bld = _Builder(model)
        self.nlp = _finish(model, bld, bld.norm(a), [v], "sup", max_iter)

    def params(self, q0: np.ndarray, wit: Mapping[str, int]) -> np.ndarray:
        return self.vertices[int(wit["qdot"])]


class _DeltaParts:
    """The three parameter-box sups of ‖w‖ (and ``dC_max``) with their NLP parameters."""

    def __init__(self, engine: BoundEngine, model: _Model):
        n = model.n
        self.engine, self.model = engine, model
        radii = engine.radii
        m_mid = engine.m_mid
        # ΔC = C_nom − C_c + m_mid C_p  +  Σ δ_k C_k + δ_p C_p
        self.c_dc = ca.SX.sym("c_dc", 3)
        self.v = ca.SX.sym("v", n)
        sub = ca.Function("rct_sub", [model.q, model.c], [model.m_p, *model.d_p, model.g_p])
        _, *dp_c = sub(model.q, self.c_dc)[:n + 1]
        c_p = _coriolis(dp_c, self.v)
        base = None if model.coriolis_model == "nominal" else _coriolis(model.d0, self.v)
        if m_mid != 0:
            base = m_mid * c_p if base is None else base + m_mid * c_p
        terms = [_coriolis(d, self.v) for d in model.d_k] + [c_p]
        self.dc = _affine(base, terms, radii, exact=engine.params_exact, matrix=True, tag="dc")
        self.dc_eval = self.dc.evaluator([model.q, self.c_dc, self.v])
        # ΔM q̈_d = (M0 − M_c + m_mid M_p) a + Σ δ_k M_k a + δ_p M_p a  (linear in a)
        self.c_ma = ca.SX.sym("c_ma", 3)
        self.a = ca.SX.sym("a", n)
        mp_a = sub(model.q, self.c_ma)[0]
        base_m = None if model.inertia == "nominal" else model.m0 - model.mc
        if m_mid != 0:
            base_m = m_mid * mp_a if base_m is None else base_m + m_mid * mp_a
        mats = list(model.m_k) + [mp_a]
        self.ma = _affine(None if base_m is None else ca.mtimes(base_m, self.a),
                          [ca.mtimes(m, self.a) for m in mats], radii,
                          exact=engine.accel_exact, matrix=False, tag="ma")
        zero_m = ca.SX.zeros(n, n)
        self.ma_eval = ca.Function("rct_ma", [model.q, self.c_ma],
                                   [base_m if base_m is not None else zero_m, *mats])
        # Δg = g0 − g_c + m_mid g_p + Σ δ_k g_k + δ_p g_p
        self.c_g = ca.SX.sym("c_g", 3)
        gp = sub(model.q, self.c_g)[n + 1]
        base_g = None if model.gravity == "nominal" else model.g0
        if m_mid != 0:
            base_g = m_mid * gp if base_g is None else base_g + m_mid * gp
        self.dg = _affine(base_g, list(model.g_k) + [gp], radii, exact=engine.gravity_exact,
                          matrix=False, tag="dg")
        zero_g = ca.SX.zeros(n, 1)
        self.dg_eval = ca.Function("rct_dg", [model.q, self.c_g],
                                   [base_g if base_g is not None else zero_g,
                                    *model.g_k, gp])
        self.keep_ma = self._kept(mats, radii)
        self.keep_g = self._kept(list(model.g_k) + [gp], radii)

    @staticmethod
    def _kept(terms: list[ca.SX], radii: np.ndarray) -> list[int]:
        return [k for k, (t, r) in enumerate(zip(terms, radii, strict=True))
                if r > 0 and not _is_zero(t)]

    # -- parameters of each part at a start ----------------------------------------------
    def dc_params(self, q0: np.ndarray, wit: Mapping[str, int]) -> list[np.ndarray]:
        e = self.engine
        c = e.payload_positions[int(wit.get("payload_position", 0))]
        v = e.velocity_vertices[int(wit["qdot"])]
        out = [c, v]
        if self.dc.weights is not None:
            vals = [np.array(m) for m in self.dc_eval(q0, c, v)]
            choice, _ = _best_pattern(vals[0][None], np.stack(vals[1:])[None],
                                      self.dc.radii, True)
            out.append(choice[1:])
        return out

    def ma_params(self, q0: np.ndarray) -> list[np.ndarray]:
        e = self.engine
        acc = e.accel_vertices
        best: tuple[float, list[np.ndarray]] = (-1.0, [])
        for c in (e.payload_positions if e.has_payload else e.payload_positions[:1]):
            base_m, *mats = (np.array(m) for m in self.ma_eval(q0, c))
            base = acc @ base_m.T  # (A, n)
            terms = np.einsum("kij,aj->aki", np.stack([mats[k] for k in self.keep_ma]), acc) \
                if self.keep_ma else np.zeros((len(acc), 0, len(q0)))
            if self.ma.exact:
                choice, val = _best_pattern(base, terms, self.ma.radii, False)
                params = [c, acc[int(choice[0])]]
                params += [choice[1:]] if self.ma.weights is not None else []
            else:
                vals = (np.linalg.norm(base, axis=-1)
                        + np.linalg.norm(terms, axis=-1) @ self.ma.radii)
                i = int(np.argmax(vals))
                val, params = float(vals[i]), [c, acc[i]]
            if val > best[0]:
                best = (val, params)
        return best[1]

    def dg_params(self, q0: np.ndarray) -> list[np.ndarray]:
        e = self.engine
        best: tuple[float, list[np.ndarray]] = (-1.0, [])
        for c in (e.payload_positions if e.has_payload else e.payload_positions[:1]):
            base, *terms = (np.array(g).reshape(-1) for g in self.dg_eval(q0, c))
            kept = np.stack([terms[k] for k in self.keep_g]) if self.keep_g else np.zeros((0,
                                                                                          len(q0)))
            if self.dg.exact:
                choice, val = _best_pattern(base[None], kept[None], self.dg.radii, False)
                params = [c] + ([choice[1:]] if self.dg.weights is not None else [])
            else:
                val = float(np.linalg.norm(base) + np.linalg.norm(kept, axis=-1) @ self.dg.radii)
                params = [c]
            if val > best[0]:
                best = (val, params)
        return best[1]


class _DeltaC(_Problem):
    """``dC_max``: the engine's exact vertex maximum, or its triangle bound, over q."""

    def __init__(self, parts: _DeltaParts, model: _Model, max_iter: int):
        self.name, self.kind, self.parts = "dC_max", "sup", parts
        bld = _Builder(model)
        objective = parts.dc.expression(bld)
        params = [parts.c_dc, parts.v] + ([parts.dc.weights] if parts.dc.weights is not None
                                          else [])
        self.nlp = _finish(model, bld, objective, params, "sup", max_iter)

    def params(self, q0: np.ndarray, wit: Mapping[str, int]) -> np.ndarray:
        return np.concatenate(self.parts.dc_params(q0, wit))


class _W(_Problem):
    """``w_max``: (sup‖ΔM q̈_d‖ + ‖q̇_d‖ sup‖ΔC‖ + sup‖Δg‖ + friction) / λmin(M_lo)."""

    def __init__(self, parts: _DeltaParts, engine: BoundEngine, model: _Model, max_iter: int):
        self.name, self.kind, self.parts = "w_max", "sup", parts
        bld = _Builder(model)
        numerator = (parts.ma.expression(bld) + engine.qd_dot_norm * parts.dc.expression(bld)
                     + parts.dg.expression(bld) + engine.friction_norm)
        objective = numerator / bld.eig(model.m_lo, "min")
        params = [parts.c_dc, parts.v]
        params += [parts.dc.weights] if parts.dc.weights is not None else []
        params += [parts.c_ma, parts.a] + ([parts.ma.weights] if parts.ma.weights is not None
                                           else [])
        params += [parts.c_g] + ([parts.dg.weights] if parts.dg.weights is not None else [])
        self.nlp = _finish(model, bld, objective, params, "sup", max_iter)

    def params(self, q0: np.ndarray, wit: Mapping[str, int]) -> np.ndarray:
        return np.concatenate(self.parts.dc_params(q0, wit) + self.parts.ma_params(q0)
                              + self.parts.dg_params(q0))


# ------------------------------------------------------------------------------------------
# Per-engine cache
# ------------------------------------------------------------------------------------------
@dataclass
class _Cache:
    model: _Model
    problems: dict[str, _Problem | str] = field(default_factory=dict)
    parts: _DeltaParts | None = None
    eig: _EigFamily | None = None
    max_iter: int = 100


_CACHE: weakref.WeakKeyDictionary[BoundEngine, _Cache] = weakref.WeakKeyDictionary()

_WITNESS_OF = {"kappa_life": "M_max", "w_max": "dC_max"}
"""Constants whose start vertex is read from another constant's witness."""


def _cache(engine: BoundEngine, max_iter: int) -> _Cache:
    cache = _CACHE.get(engine)
    if cache is None or cache.max_iter != max_iter:
        cache = _Cache(_Model(engine), max_iter=max_iter)
        _CACHE[engine] = cache
    return cache


def _problem(engine: BoundEngine, cache: _Cache, name: str) -> _Problem | str:
    """The constant's NLP (built on first use), or why it is not refined."""
    if name in cache.problems:
        return cache.problems[name]
    m, it = cache.model, cache.max_iter
    pos = engine.payload_positions
    prob: _Problem | str
    if name in ("Mc_max", "sigma_c") and m.inertia == "constant":
        prob = f"{NOT_REFINED}: M_c is constant in q (exact)"
    elif name == "Cc_max" and m.coriolis_model != "nominal":
        prob = f"{NOT_REFINED}: the controller has no Coriolis term (C_c = 0)"
    elif name == "Mcdot_max" and m.dc is None:
        prob = f"{NOT_REFINED}: M_c is constant in q (Ṁ_c = 0)"
    elif name in _EigView.COEF:
        if cache.eig is None:
            cache.eig = _EigFamily(m, it)
        prob = _EigView(name, cache.eig, pos)
    elif name == "kappa_life":
        prob = _Rayleigh(name, "sup", m,
                         lambda b: b.eig(m.m_up, "max") / b.eig(m.mc, "min"), True, pos, it)
    elif name == "kappa_relax":
        prob = _Rayleigh(name, "sup", m, lambda b: b.geig(m.m_up, m.mc), True, pos, it)
    elif name == "Cc_max":
        prob = _VelocityNorm(name, m, m.c_c, engine.velocity_vertices, it)
    elif name == "Mcdot_max":
        prob = _VelocityNorm(name, m, m.mc_dot, engine.velocity_vertices, it)
    elif name in ("dC_max", "w_max"):
        if cache.parts is None:
            cache.parts = _DeltaParts(engine, m)
        if name == "w_max":
            prob = _W(cache.parts, engine, m, it)
        elif cache.parts.dc.zero:
            prob = f"{NOT_REFINED}: ΔC is identically zero (no uncertainty in C)"
        else:
            prob = _DeltaC(cache.parts, m, it)
    else:
        raise KeyError(name)
    cache.problems[name] = prob
    return prob


# ------------------------------------------------------------------------------------------
# Starts
# ------------------------------------------------------------------------------------------
def spread_starts(per_sample: np.ndarray, qs: np.ndarray, q_min: np.ndarray,
                  q_max: np.ndarray, kind: str, count: int, *, min_distance: float = 0.2
                  ) -> np.ndarray:
    """Indices of up to ``count`` good, spread-out samples.

    Greedy: the worst sample first, then, in order of badness, every sample farther than
    ``min_distance`` times the box diagonal (in coordinates normalised to [0, 1] per
    joint) from all chosen ones. If fewer qualify, the list is shorter.
    """
    order = np.argsort(-per_sample if kind == "sup" else per_sample, kind="stable")
    unit = (qs - q_min) / (q_max - q_min)
    limit = min_distance * np.sqrt(qs.shape[1])
    chosen: list[int] = []
    for i in order:
        if not chosen or np.min(np.linalg.norm(unit[chosen] - unit[i], axis=1)) > limit:
            chosen.append(int(i))
            if len(chosen) == count:
                break
    return np.array(chosen, dtype=int)


# ------------------------------------------------------------------------------------------
# The driver
# ------------------------------------------------------------------------------------------
def _witness_row(chunk: Any, name: str, row: int) -> dict[str, int]:
    src = _WITNESS_OF.get(name, name)
    return {k: int(v[row]) for k, v in chunk.witness.get(src, {}).items()}


def _at(engine: BoundEngine, bound: Bound, q: np.ndarray, wit: Mapping[str, int]
        ) -> dict[str, Any]:
    """``Bound.at`` at configuration q.

    The vertex fields that depend on q are recomputed; the fixed ones (mass scale, payload
    mass) are kept from the sampled bound.
    """
    name = bound.name
    names = engine.p.joint_names
    at: dict[str, Any] = {k: v for k, v in bound.at.items()
                          if k not in ("sample", "q", "qdot", "payload_offset")}
    at["q"] = {j: float(v) for j, v in zip(names, q, strict=True)}
    if name in ("Cc_max", "Mcdot_max", "dC_max") and "qdot" in wit:
        v = engine.velocity_vertices[wit["qdot"]]
        at["qdot"] = {j: float(x) for j, x in zip(names, v, strict=True)}
    if "payload_position" in wit and engine.has_payload and name != "w_max":
        at["payload_offset"] = engine.payload_positions[wit["payload_position"]].tolist()
    return at


def _worse(kind: str, a: float, b: float) -> bool:
    """Whether a is worse (sup: larger, inf: smaller) than b."""
    return a > b if kind == "sup" else a < b


def _solve(nlp: _NLP, q0: np.ndarray, p: np.ndarray, lo: np.ndarray, hi: np.ndarray,
           sense: float, scale: float = 1.0) -> tuple[np.ndarray | None, float | None, str]:
    """One IPOPT solve from q0: (clipped q*, the NLP's value there, IPOPT's status)."""
    n = len(q0)
    p = np.concatenate([p, [scale]])
    lbx = np.full(nlp.size, -np.inf)
    ubx = np.full(nlp.size, np.inf)
    lbx[:n] = np.where(nlp.free_q, lo, q0)
    ubx[:n] = np.where(nlp.free_q, hi, q0)
    try:
        x0 = _warm_start(nlp, q0, p, sense)
        res = nlp.solver(x0=x0, p=p, lbx=lbx, ubx=ubx, lbg=np.ones(nlp.n_g),
                         ubg=np.ones(nlp.n_g))
    except Exception as exc:  # any solver failure keeps the sampled value
        return None, None, f"failed: {type(exc).__name__}: {exc}".splitlines()[0][:200]
    status = str(nlp.solver.stats().get("return_status", "unknown"))
    x = np.array(res["x"]).reshape(-1)
    if not np.all(np.isfinite(x[:n])):
        return None, None, f"failed: {status} (non-finite point)"
    return np.clip(x[:n], lo, hi), sense * float(res["f"]) / scale, status


def _scale(value: float) -> float:
    return 1.0 / abs(value) if np.isfinite(value) and value != 0 else 1.0


@dataclass
class _Starts:
    """The starts of every constant, and the engine's values at all of them (one batch)."""

    idx: dict[str, np.ndarray]
    rows: dict[int, int]  # sample index -> row of ``chunk``
    chunk: Any


def _all_starts(engine: BoundEngine, bounds: Mapping[str, Bound], qs: np.ndarray,
                names: Sequence[str], starts: int | Mapping[str, int] | None) -> _Starts:
    p = engine.p
    idx = {n: spread_starts(bounds[n].per_sample, qs, p.q_min, p.q_max,
                            CONSTANT_BY_NAME[n].kind, _starts_for(starts, n)) for n in names}
    union = sorted({int(i) for v in idx.values() for i in v})
    chunk = engine.evaluate(qs[union]) if union else None
    return _Starts(idx, {i: r for r, i in enumerate(union)}, chunk)


def _refine_one(engine: BoundEngine, prob: _Problem, bound: Bound, qs: np.ndarray,
                pre: _Starts, rounds: int) -> Refinement:
    t0 = time.perf_counter()
    name, kind = prob.name, prob.kind
    p = engine.p
    idx = pre.idx[name]
    current = qs[idx].copy()
    wits = [_witness_row(pre.chunk, name, pre.rows[int(i)]) for i in idx]
    scales = [_scale(pre.chunk.values[name][pre.rows[int(i)]]) for i in idx]
    best_val, best_q, best_wit = None, None, None
    best_status, best_nlp = "", None
    details: dict[str, Any] = {}
    statuses = [""] * len(idx)
    active = list(range(len(idx)))
    for _ in range(rounds):
        solved: list[tuple[int, np.ndarray, float | None, tuple]] = []
        for i in active:
            params = prob.params(current[i], wits[i])
            q_star, f_star, status = _solve(prob.nlp, current[i], params, p.q_min, p.q_max,
                                            prob.sense, scales[i])
            statuses[i] = status
            if q_star is not None:
                solved.append((i, q_star, f_star, tuple(np.round(params, 12))))
        if not solved:
            break
        check = engine.evaluate(np.array([s[1] for s in solved]))
        vals = check.values[name]
        next_active = []
        for row, (i, q_star, f_star, key) in enumerate(solved):
            val = float(vals[row])
            if best_val is None or _worse(kind, val, best_val):
                best_val, best_q, best_status, best_nlp = val, q_star, statuses[i], f_star
                best_wit = _witness_row(check, name, row)
                details = _details(engine, check, name, row)
            wit = _witness_row(check, name, row)
            new_key = tuple(np.round(prob.params(q_star, wit), 12))
            gained = f_star is None or _worse(kind, val, f_star + RESOLVE_GAIN * abs(f_star) * (
                1 if kind == "sup" else -1))
            if new_key != key and gained:
                # The worst vertex moved and the engine's value there beats the NLP's by more
                # than RESOLVE_GAIN: solve again with the new vertex held fixed.
                current[i], wits[i], scales[i] = q_star, wit, _scale(val)
                next_active.append(i)
        active = next_active
        if not active:
            break
    sampled = float(bound.value)
    tried = len(idx)
    if best_val is None:
        status = next((s for s in statuses if s), "failed: no start")
        return Refinement(name, sampled, sampled, sampled, dict(bound.at["q"]), status, tried,
                          time.perf_counter() - t0, dict(bound.at), None, tuple(statuses),
                          _sampled_details(engine, bound))
    assert best_q is not None and best_wit is not None
    refined_at = _at(engine, bound, best_q, best_wit)
    if _worse(kind, best_val, sampled):
        value, at = best_val, refined_at
    else:
        value, at, details = sampled, dict(bound.at), _sampled_details(engine, bound)
    return Refinement(name, sampled, best_val, value, dict(at["q"]), best_status, tried,
                      time.perf_counter() - t0, at, best_nlp, tuple(statuses), details,
                      refined_at)


def _details(engine: BoundEngine, chunk: Any, name: str, row: int) -> dict[str, Any]:
    if name == "dC_max" and not engine.params_exact:
        return {"attained": float(chunk.values["_dC_attained"][row])}
    if name == "w_max":
        keys = ("sup‖ΔM q̈_d‖", "‖ΔC‖‖q̇_d‖", "sup‖Δg‖", "‖F_v q̇‖ + ‖f_c‖ + d")
        terms = chunk.values["_w_terms"][row]
        return {"w_terms": {k: float(v) for k, v in zip(keys, terms, strict=True)}}
    return {}


def _sampled_details(engine: BoundEngine, bound: Bound) -> dict[str, Any]:
    if bound.name == "dC_max" and bound.attained is not None:
        return {"attained": bound.attained}
    if bound.name == "w_max":
        q = np.array(list(bound.at["q"].values()))[None, :]
        return _details(engine, engine.evaluate(q), "w_max", 0)
    return {}


def _unrefined(bound: Bound, status: str, seconds: float = 0.0) -> Refinement:
    return Refinement(bound.name, bound.value, bound.value, bound.value, dict(bound.at["q"]),
                      status, 0, seconds, dict(bound.at), None, (), {})


def _derived(engine: BoundEngine, name: str, bound: Bound, source: Refinement) -> Refinement:
    """``1/σ`` at the refined σ's configuration, re-evaluated by the engine."""
    t0 = time.perf_counter()
    sampled = float(bound.value)
    status = f"derived from {source.name}: {source.status}"
    if source.refined_q is None:
        return _unrefined(bound, status)
    q = np.array([source.refined_q[j] for j in engine.p.joint_names])
    refined = float(engine.evaluate(q[None, :]).values[name][0])
    refined_at = _at(engine, bound, q, {})
    if refined > sampled:
        value, at = refined, refined_at
    else:
        value, at = sampled, dict(bound.at)
    nlp = None if not source.nlp_value else 1.0 / source.nlp_value
    return Refinement(name, sampled, refined, value, dict(at["q"]), status,
                      source.starts_tried, time.perf_counter() - t0, at, nlp,
                      source.start_statuses, {}, refined_at)


STARTS: Mapping[str, int] = {
    "M_max": 4, "sigma": 4, "Mc_max": 4, "sigma_c": 4, "dC_max": 4, "w_max": 4,
    "kappa_life": 8, "kappa_relax": 8, "Cc_max": 8, "Mcdot_max": 8,
}
"""Default starts per constant. On ur5 and panda from 256 samples (8 seeds), four starts
reached the best value found for λmax/λmin of M and M_c, ‖ΔC‖ and ‖w‖, but missed the
global maximum of κ_relax, κ_life and ‖Ṁ_c‖ by up to 1 % in some seeds; eight did not."""

_COST_ORDER = ("w_max", "dC_max", "Mcdot_max", "Cc_max", "kappa_life", "kappa_relax",
               "sigma", "sigma_c", "M_max", "Mc_max")
"""Most expensive first, so that parallel workers finish together."""


def _starts_for(starts: int | Mapping[str, int] | None, name: str) -> int:
    if isinstance(starts, int):
        return starts
    table = dict(STARTS)
    table.update(starts or {})
    return int(table.get(name, 4))


_FAMILY = {"M_max": "eig", "sigma": "eig", "Mc_max": "eig", "sigma_c": "eig"}
"""Constants that share one NLP: a parallel task refines a whole family."""

_JOB: tuple[Any, ...] | None = None
"""(engine, bounds, qs, starts, max_iter, rounds) for forked workers (inherited at fork)."""


def _refine_named(engine: BoundEngine, bounds: Mapping[str, Bound], qs: np.ndarray,
                  names: Sequence[str], pre: _Starts, max_iter: int, rounds: int
                  ) -> list[Refinement]:
    out = []
    cache = _cache(engine, max_iter)
    for name in names:
        t0 = time.perf_counter()
        bound = bounds[name]
        prob = _problem(engine, cache, name)
        if isinstance(prob, str):
            out.append(_unrefined(bound, prob, time.perf_counter() - t0))
            continue
        r = _refine_one(engine, prob, bound, qs, pre, rounds)
        out.append(replace(r, seconds=time.perf_counter() - t0))
    return out


def _refine_in_worker(names: tuple[str, ...]) -> list[Refinement]:
    assert _JOB is not None
    engine, bounds, qs, pre, max_iter, rounds = _JOB
    return _refine_named(engine, bounds, qs, names, pre, max_iter, rounds)


def refine(engine: BoundEngine, bounds: Mapping[str, Bound], qs: np.ndarray, *,
           starts: int | Mapping[str, int] | None = None, max_iter: int = 100,
           rounds: int = 2, names: Sequence[str] | None = None,
           workers: int | None = None) -> dict[str, Refinement]:
    """Refine every q-dependent sampled bound by local NLPs from the best samples.

    Args:
        engine: The engine that computed ``bounds``.
        bounds: ``engine.run(qs)``: the sampled bounds, with ``per_sample`` in the order
            of ``qs``.
        qs: The sampled configurations, ``(N, n)``.
        starts: NLP starts per constant (an int for all, or a mapping that overrides
            :data:`STARTS` by name): the best sample, then the best ones farther than a fifth
            of the region's (normalised) diagonal from those chosen.
        max_iter: IPOPT iteration limit per solve.
        rounds: Solves per start when the worst vertex moves (1: never re-solve).
        names: Constants to refine (default: every constant of ``bounds``). ``Minv_max``
            and ``Mcinv_max`` need ``sigma`` and ``sigma_c``, which are then refined too.
        workers: Processes to spread the constants over (default: the usable cores, as
            :func:`rctcert.bounds.default_workers`; ``RCTCERT_WORKERS`` overrides). With
            one, everything runs here and the NLPs stay cached on the engine for the next
            call; with more, each forked worker builds the NLPs it needs (the result does
            not depend on it).

    Returns:
        One :class:`Refinement` per constant of ``bounds`` (or of ``names``), in the order
        of :data:`rctcert.bounds.CONSTANTS`. ``refined`` is always the engine's own value
        at a configuration of the region; ``value`` is the worse of ``sampled`` and
        ``refined``.

    """
    global _JOB
    qs = np.asarray(qs, dtype=float)
    wanted = {c.name for c in CONSTANTS if c.name in bounds}
    if names is not None:
        unknown = set(names) - set(CONSTANT_BY_NAME)
        if unknown:
            raise KeyError(f"unknown constants {sorted(unknown)}")
        asked = set(names) | {DERIVED[n] for n in names if n in DERIVED}
        wanted &= asked
    todo = [n for n in _COST_ORDER if n in wanted]
    todo += [c.name for c in CONSTANTS if c.name in wanted and c.name not in todo
             and c.name not in DERIVED]
    tasks: list[tuple[str, ...]] = []
    for name in todo:  # most expensive first; a family goes to one worker
        family = _FAMILY.get(name)
        if family is None:
            tasks.append((name,))
        elif not any(_FAMILY.get(t[0]) == family for t in tasks):
            tasks.append(tuple(n for n in todo if _FAMILY.get(n) == family))
    pre = _all_starts(engine, bounds, qs, todo, starts)
    workers = min(default_workers() if workers is None else workers, len(tasks))
    out: dict[str, Refinement] = {}
    if workers > 1 and "fork" in multiprocessing.get_all_start_methods():
        _JOB = (engine, bounds, qs, pre, max_iter, rounds)
        try:
            with multiprocessing.get_context("fork").Pool(workers) as pool:
                for part in pool.imap_unordered(_refine_in_worker, tasks):
                    out.update({r.name: r for r in part})
        finally:
            _JOB = None
    else:
        for task in tasks:
            out.update({r.name: r for r in _refine_named(engine, bounds, qs, task, pre,
                                                         max_iter, rounds)})
    for name, src in DERIVED.items():
        if name in wanted and (names is None or name in names):
            out[name] = _derived(engine, name, bounds[name], out[src])
    return {c.name: out[c.name] for c in CONSTANTS if c.name in out}


__all__ = ["DERIVED", "IPOPT_OK", "NOT_REFINED", "REFINED_BY", "STARTS", "Refinement",
           "refine", "refined_values", "spread_starts"]
