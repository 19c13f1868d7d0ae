"""Each constant's per-configuration worst case as an NLP over q (and unit vectors)."""

from __future__ import annotations

import weakref
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from rctcert.bounds.constants import CONSTANT_BY_NAME
from rctcert.bounds.engine import BoundEngine
from rctcert.bounds.velocity import VelocityBox
from rctcert.bounds.vertices import sign_patterns
from rctcert.refine.model import _coriolis, _is_zero, _Model
from rctcert.refine.nlp import _NLP, MAX_ITER, _Builder, _finish, _sense
from rctcert.refine.result import NOT_REFINED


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
    form: AffineForm | None = None
    """``(c, x, y) -> xᵀ(c_0·base + Σ c_k T_k)y`` over the kept terms, written without the
    matrices (matrix norms only): the objective then uses it, and the matrices only serve
    the warm start."""

    def expression(self, bld: _Builder) -> ca.SX:
        if self.zero:
            return ca.SX(0)
        count = len(self.terms)
        if self.exact:
            assert self.weights is not None
            total = self.base if self.base is not None else ca.SX.zeros(*self.terms[0].shape)
            for k, t in enumerate(self.terms):
                total = total + self.weights[k] * t
            coef = [1.0] + [self.weights[k] for k in range(count)]
            return self._norm(bld, total, coef)
        out = (self._norm(bld, self.base, [1.0] + [0.0] * count) if self.base is not None
               else ca.SX(0))
        for k, (r, t) in enumerate(zip(self.radii, self.terms, strict=True)):
            unit = [0.0] * (count + 1)
            unit[k + 1] = 1.0
            out = out + float(r) * self._norm(bld, t, unit)
        return out

    def _norm(self, bld: _Builder, a: ca.SX, coef: Sequence[ca.SX | float]) -> ca.SX:
        if not self.matrix:
            return bld.vnorm(a)
        form = self.form
        return bld.norm(a, None if form is None else (lambda x, y: form(coef, x, y)))

    @property
    def zero(self) -> bool:
        """Whether the sup is identically zero (no base, no uncertain direction)."""
        return self.base is None and not self.terms

    def evaluator(self, inputs: list[ca.SX]) -> ca.Function:
        zero = ca.SX.zeros(*self.terms[0].shape) if self.terms else ca.SX(0)
        outs = [self.base if self.base is not None else zero] + list(self.terms)
        return ca.Function("rct_affine", inputs, outs)


AffineForm = Callable[[Sequence[ca.SX | float], ca.SX, ca.SX], ca.SX]
"""``(c, x, y) -> xᵀ(c_0·base + Σ_k c_k T_k)y``."""


def _affine(base: ca.SX | None, terms: list[ca.SX], radii: np.ndarray, *, exact: bool,
            matrix: bool, tag: str, form: AffineForm | None = None) -> _Affine:
    """The kept terms; ``form`` takes the coefficients of ``[base, *terms]`` (all of them)."""
    keep = [k for k, (t, r) in enumerate(zip(terms, radii, strict=True))
            if r > 0 and not _is_zero(t)]
    if base is not None and _is_zero(base):
        base = None
    weights = ca.SX.sym(f"w_{tag}", len(keep)) if exact and keep else None
    kept_form = None
    if form is not None:
        full = form

        def kept_form(coef: Sequence[ca.SX | float], x: ca.SX, y: ca.SX) -> ca.SX:
            every: list[ca.SX | float] = [coef[0]] + [0.0] * len(terms)
            for c, k in zip(coef[1:], keep, strict=True):
                every[k + 1] = c
            return full(every, x, y)
    return _Affine(base, [terms[k] for k in keep], np.asarray(radii, float)[keep], exact,
                   matrix, weights, kept_form)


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

        def form(x: ca.SX, y: ca.SX) -> ca.SX:
            return (coef[1] * model.m_up_form(x, y) + coef[2] * model.m_lo_form(x, y)
                    + coef[3] * model.mc_form(x, y))
        self.nlp = _finish(model, bld, coef[0] * bld.eig(a, "auto", form), [coef, model.c],
                           None, max_iter)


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
    """‖A(q, v)‖ at the start's worst velocity vertex v (``Cc_max``, ``Mcdot_max``).

    Above the velocity budget the start's vertex is the one the engine's grouped bound
    reports as attained (a real vertex, not necessarily the worst): the refinement then
    pushes a value attained at that vertex, which stays below the sound bound.
    """

    def __init__(self, name: str, model: _Model, matrix: Callable[[ca.SX], ca.SX | None],
                 form: Callable[[ca.SX, ca.SX, ca.SX], ca.SX], velocity: VelocityBox,
                 max_iter: int):
        self.name, self.kind, self.velocity = name, "sup", velocity
        v = ca.SX.sym("v", model.n)
        a = matrix(v)
        assert a is not None
        bld = _Builder(model)
        self.nlp = _finish(model, bld, bld.norm(a, lambda x, y: form(x, y, v)), [v], "sup",
                           max_iter)

    def params(self, q0: np.ndarray, wit: Mapping[str, int]) -> np.ndarray:
        return self.velocity.vertex(int(wit["qdot"]))


class _DeltaParts:
    """The parameter-box sup of ‖ΔC‖ (``dC_max``) with its NLP parameters."""

    def __init__(self, engine: BoundEngine, model: _Model):
        self.engine, self.model = engine, model
        radii = engine.radii
        m_mid = engine.m_mid
        # ΔC = C_nom − C_c + m_mid C_p  +  Σ δ_k C_k + δ_p C_p
        self.c_dc = ca.SX.sym("c_dc", 3)
        self.v = ca.SX.sym("v", model.n)
        sub = ca.Function("rct_sub", [model.q, model.c], [model.m_p, *model.d_p])
        _, *dp_c = sub(model.q, self.c_dc)
        c_p = _coriolis(dp_c, self.v)
        c_nom_in_base = model.coriolis_model != "nominal"  # else C_nom − C_c = 0
        base = _coriolis(model.d0, self.v) if c_nom_in_base else None
        if m_mid != 0:
            base = m_mid * c_p if base is None else base + m_mid * c_p
        terms = [_coriolis(d, self.v) for d in model.d_k] + [c_p]

        def form(coef: Sequence[ca.SX | float], x: ca.SX, y: ca.SX) -> ca.SX:
            """The Christoffel form of ``coef · [base, bodies, payload]``'s inertias."""
            def mass(a: ca.SX, b: ca.SX) -> ca.SX:
                bodies = model.body_forms(a, b)
                out: ca.SX = ca.SX(0)
                if c_nom_in_base and not _zero(coef[0]):
                    out = out + coef[0] * sum(bodies[1:], bodies[0])
                for c, f in zip(coef[1:-1], bodies, strict=True):
                    if not _zero(c):
                        out = out + c * f
                pay = coef[-1] + coef[0] * m_mid
                if _zero(pay):
                    return out
                return out + pay * model.payload_form(a, b, self.c_dc)
            return model.coriolis_form(mass, x, y, self.v)

        self.dc = _affine(base, terms, radii, exact=engine.params_exact, matrix=True, tag="dc",
                          form=form)
        self.dc_eval = self.dc.evaluator([model.q, self.c_dc, self.v])

    def dc_params(self, q0: np.ndarray, wit: Mapping[str, int]) -> list[np.ndarray]:
        e = self.engine
        c = e.payload_positions[int(wit.get("payload_position", 0))]
        v = e.velocity.vertex(int(wit["qdot"]))
        out = [c, v]
        if self.dc.weights is not None:
            vals = [np.array(m) for m in self.dc_eval(q0, c, v)]
            choice, _ = _best_pattern(vals[0][None], np.stack(vals[1:])[None],
                                      self.dc.radii, True)
            out.append(choice[1:])
        return out


def _zero(c: ca.SX | float) -> bool:
    """Whether a coefficient is the number zero (a symbol never is)."""
    return isinstance(c, float | int) and c == 0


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


# ------------------------------------------------------------------------------------------
# Per-engine cache
# ------------------------------------------------------------------------------------------
@dataclass
class _Cache:
    model: _Model
    problems: dict[str, _Problem | str] = field(default_factory=dict)
    parts: _DeltaParts | None = None
    eig: _EigFamily | None = None
    max_iter: int = MAX_ITER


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
        prob = _Rayleigh(name, "sup", m, lambda b: b.eig(m.m_up, "max", m.m_up_form)
                         / b.eig(m.mc, "min", m.mc_form), True, pos, it)
    elif name == "kappa_relax":
        prob = _Rayleigh(name, "sup", m, lambda b: b.geig(m.m_up, m.mc, m.m_up_form, m.mc_form),
                         True, pos, it)
    elif name == "Cc_max":
        prob = _VelocityNorm(name, m, m.c_c, m.c_c_form, engine.velocity, it)
    elif name == "Mcdot_max":
        prob = _VelocityNorm(name, m, m.mc_dot, m.mc_dot_form, engine.velocity, it)
    elif name == "dC_max":
        if cache.parts is None:
            cache.parts = _DeltaParts(engine, m)
        if cache.parts.dc.zero:
            prob = f"{NOT_REFINED}: ΔC is identically zero (no uncertainty in C)"
        else:
            prob = _DeltaC(cache.parts, m, it)
    else:
        raise KeyError(name)
    cache.problems[name] = prob
    return prob
