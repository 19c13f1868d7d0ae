"""The refinement's bilinear forms equal the matrices they stand for.

The NLPs of :mod:`rctcert.refine` write ``xᵀAy`` through kinetic co-energies and
directional derivatives (:func:`rctcert.dynamics.symbolic._body_forms`,
:meth:`rctcert.refine.model._Model.coriolis_form`) instead of the matrices: a smaller graph
whose exact Hessian costs a fraction (issue 13). The references here are the matrices
themselves, from the Jacobian route the engine uses (``Basis.bodies``) and from pinocchio.

Tolerance: 1e-12 relative to ``‖A‖·‖x‖·‖y‖`` (``(‖A‖ + ‖M‖)·‖x‖·‖y‖`` where A may
vanish). Both sides are short sums of products of the same kinematics in double precision
(~1e-15); 1e-12 leaves room for the sums over up to 7 bodies and 3 directional
derivatives, and any wrong term is off by O(1).
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest
from test_refine import bundled_spec, make_engine, planar_spec

from rctcert.dynamics.symbolic import Basis, christoffel
from rctcert.refine.model import _Model
from rctcert.refine.problems import _DeltaParts

RTOL = 1e-12


def random_chain(seed: int, n: int = 5) -> pin.Model:
    """A chain of revolute and prismatic joints, aligned and unaligned axes."""
    rng = np.random.default_rng(seed)
    pin.seed(seed)
    model = pin.Model()
    kinds = [pin.JointModelRX, pin.JointModelRY, pin.JointModelRZ, pin.JointModelPX,
             pin.JointModelPZ]
    parent = 0
    for i in range(n):
        k = int(rng.integers(0, len(kinds) + 1))
        if k < len(kinds):
            joint = kinds[k]()
        else:
            axis = rng.normal(size=3)
            joint = pin.JointModelRevoluteUnaligned(axis / np.linalg.norm(axis))
        parent = model.addJoint(parent, joint, pin.SE3.Random(), f"j{i}")
        model.appendBodyToJoint(parent, pin.Inertia.Random(), pin.SE3.Identity())
    return model


def close(got: float, ref: float, scale: float) -> bool:
    return abs(got - ref) <= RTOL * scale


@pytest.mark.parametrize("seed", range(4))
def test_body_and_payload_forms_match_the_matrices(seed: int) -> None:
    model = random_chain(seed)
    basis = Basis(model, model.njoints - 1, pin.SE3.Random())
    rng = np.random.default_rng(seed)
    n = model.nv
    c = rng.normal(size=3)
    for q in rng.uniform(-3, 3, (5, n)):
        x, y = rng.normal(size=n), rng.normal(size=n)
        terms = basis.bodies(q[None])
        forms = np.asarray(basis.forms_function(q, x, y)).reshape(-1)
        assert len(forms) == terms.M.shape[1]
        for k, mk in enumerate(terms.M[0]):
            scale = np.linalg.norm(mk, 2) * np.linalg.norm(x) * np.linalg.norm(y)
            assert close(forms[k], x @ mk @ y, scale)
        mp = basis.payload(q[None], c).M[0, 0]
        got = float(basis.payload_form_function(q, c, x, y))
        assert close(got, x @ mp @ y, np.linalg.norm(mp, 2) * np.linalg.norm(x)
                     * np.linalg.norm(y))
        # and the sum is pinocchio's M
        m_pin = pin.crba(model, model.createData(), q)
        m_pin = np.triu(m_pin) + np.triu(m_pin, 1).T
        scale = np.linalg.norm(m_pin, 2) * np.linalg.norm(x) * np.linalg.norm(y)
        assert abs(forms.sum() - x @ m_pin @ y) <= 1e-10 * scale  # pinocchio vs ours


ENGINES = {
    "planar_nominal": lambda: make_engine(planar_spec()),
    "planar_diagonal": lambda: make_engine(planar_spec(inertia="diagonal")),
    "planar_constant_no_coriolis": lambda: make_engine(
        planar_spec(inertia="constant", coriolis="none")),
    "planar_payload_cube": lambda: make_engine(
        planar_spec(payload_offset=0.05, payload_mass=(0.2, 0.5))),
    "planar_triangle": lambda: make_engine(planar_spec(), exact_limit=1),
    "ur5": lambda: make_engine(bundled_spec("ur5")),
    "panda": lambda: make_engine(bundled_spec("panda")),
}


def _functions(model: _Model, parts: _DeltaParts) -> tuple[ca.Function, ca.Function]:
    """Every form, and the matching bilinear of its matrix, as two functions."""
    n = model.n
    x, y, v = ca.SX.sym("x", n), ca.SX.sym("y", n), parts.v  # ΔC's terms are in parts.v
    forms = [model.m0_form(x, y), model.m_up_form(x, y), model.m_lo_form(x, y),
             model.mc_form(x, y)]
    mats = [model.m0, model.m_up, model.m_lo, model.mc]
    if model.coriolis_model == "nominal":
        forms.append(model.c_c_form(x, y, v))
        mats.append(model.c_c(v))
    if model.dc is not None:
        forms.append(model.mc_dot_form(x, y, v))
        mats.append(model.mc_dot(v))
    dc = parts.dc
    if not dc.zero:
        assert dc.form is not None
        rng = np.random.default_rng(3)
        weights = rng.uniform(-1, 1, len(dc.terms))
        total = dc.base if dc.base is not None else ca.SX.zeros(n, n)
        for w, t in zip(weights, dc.terms, strict=True):
            total = total + float(w) * t
        forms.append(dc.form([1.0, *weights.tolist()], x, y))
        mats.append(total)
        for k, t in enumerate(dc.terms):  # each term alone: the triangle bound's norms
            unit = [0.0] * (len(dc.terms) + 1)
            unit[k + 1] = 1.0
            forms.append(dc.form(unit, x, y))
            mats.append(t)
    inputs = [model.q, model.c, parts.c_dc, x, y, v]
    return (ca.Function("forms", inputs, forms),
            ca.Function("mats", inputs, [ca.bilin(m, x, y) for m in mats]
                        + [ca.norm_fro(m) for m in mats]))


@pytest.mark.parametrize("case", list(ENGINES))
def test_model_forms_match_the_matrices(case: str) -> None:
    """Inertias, C_c, Ṁ_c and ΔC (with every parameter term) through forms and matrices."""
    engine = ENGINES[case]()
    model = _Model(engine)
    forms, mats = _functions(model, _DeltaParts(engine, model))
    rng = np.random.default_rng(0)
    p = engine.p
    count = forms.n_out()
    for _ in range(6):
        q = rng.uniform(p.q_min, p.q_max)
        c, c_dc = rng.normal(scale=0.1, size=3), rng.normal(scale=0.1, size=3)
        x, y, v = (rng.normal(size=model.n) for _ in range(3))
        got = [float(f) for f in forms(q, c, c_dc, x, y, v)]
        out = [float(m) for m in mats(q, c, c_dc, x, y, v)]
        ref, fro = out[:count], out[count:]
        for g, r, f in zip(got, ref, fro, strict=True):
            # ‖M‖ (fro[0]) floors the scale: a term that is zero as a matrix (a body ΔC
            # does not see) is ~1e-17 as a form, the rounding of terms that cancel.
            assert close(g, r, (f + fro[0]) * np.linalg.norm(x) * np.linalg.norm(y)), (g, r)


def test_coriolis_form_is_christoffel() -> None:
    """``coriolis_form`` against eq. (3)'s Christoffel symbols from the engine's ∂M/∂q."""
    engine = make_engine(bundled_spec("ur5"))
    model = _Model(engine)
    n = model.n
    x, y, v = ca.SX.sym("x", n), ca.SX.sym("y", n), ca.SX.sym("v", n)
    fn = ca.Function("c", [model.q, x, y, v], [model.coriolis_form(model.m0_form, x, y, v)])
    rng = np.random.default_rng(1)
    for q in rng.uniform(engine.p.q_min, engine.p.q_max, (4, n)):
        xs, ys, vs = (rng.normal(size=n) for _ in range(3))
        dm = engine.basis.bodies(q[None]).dM[0].sum(axis=0)
        c = christoffel(dm) @ vs
        scale = np.linalg.norm(c, 2) * np.linalg.norm(xs) * np.linalg.norm(ys)
        assert close(float(fn(q, xs, ys, vs)), xs @ c @ ys, scale)


@pytest.mark.parametrize("with_form", [False, True])
def test_joints_the_matrices_do_not_depend_on_are_held(with_form: bool) -> None:
    """A joint absent from every term's matrix is fixed at the start (``free_q``), also
    when the objective is written as a form whose kinematics mention it."""
    from rctcert.refine.nlp import _Builder, _finish

    model = _Model(make_engine(planar_spec()))
    a = ca.diag(ca.vertcat(2 + ca.cos(model.q[1]), 1.0))
    bld = _Builder(model)
    one = ca.exp(model.q[0]) * ca.exp(-model.q[0])  # 1, through q[0]

    def form(x: ca.SX, y: ca.SX) -> ca.SX:  # the same function, written through q[0]
        return ca.bilin(a, x, y) * one

    objective = bld.eig(a, "max", form if with_form else None)
    assert ca.depends_on(objective, model.q[0]) == with_form  # the test is not vacuous
    nlp = _finish(model, bld, objective, [], "sup", 10)
    assert nlp.free_q.tolist() == [False, True]
