"""‖w‖ proven over q: body-frame gravity, its enclosures, the search, and its re-check.

References are independent of the proof: pinocchio's ``computeGeneralizedGravity`` for g,
random points for the enclosures, and for planar_2link the closed form of
tests/closed_form.py with every vertex of the parameter, q̇ and q̈_d boxes enumerated on a
dense q-grid (the norm inequality with exact vertex maxima, which the proof's triangle
bounds are above), plus the sampled engine's own per-configuration ‖w‖.

Tolerances: gravity agrees with pinocchio to 1e-9 relative (the brief's bar; the CRBA's
snapping of rotation entries within 1e-10 gives 4e-11 on ur5, 1e-15 elsewhere).
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
from pathlib import Path

import casadi as ca
import closed_form as cf
import numpy as np
import pinocchio as pin
import pytest
from prove_support import loaded, rewrite_proof
from test_prove_model import random_model

from rctcert.bounds.engine import BoundEngine
from rctcert.bounds.vertices import box_vertices
from rctcert.dynamics.symbolic import Basis
from rctcert.problem import resolve
from rctcert.prove.artefact import recheck
from rctcert.prove.constants import prove_constants
from rctcert.prove.interpreter import IntervalFunction
from rctcert.prove.model import gravity
from rctcert.prove.proofset import ProofSet, ProofStatus, plan
from rctcert.prove.targets import Models
from rctcert.prove.wbound import VectorEnclosure, WFamily, norm_upper, vector_norm_upper
from rctcert.prove.wtargets import W_KEY
from rctcert.spec import load_spec

TOL_GRAVITY = 1e-9
GAP = 0.05
WIDTH_LIMIT = 3.0
"""Largest ‖enclosure width‖ / ‖sampled range‖ of g over a cell (ur5, 12 cells, radii
0.2, 0.05, 0.01 rad): measured 2.05-2.62 for the interval hull (median 1.03-1.15) and
1.07-2.05 for the mean-value form ∩ hull the proof uses (median 1.03-1.15)."""
PLANAR_GAP_LIMIT = 0.15
"""Proven w_max over the dense brute force of the smaller of the two forms on planar_2link:
the gap target (5 % over the attained value) plus the triangle bounds' excess over the
exact vertex maxima; measured 1.097 (64.18 against 58.52)."""


@pytest.mark.parametrize("name", ["ur5", "panda", "planar_2link", "z1", "kinova"])
def test_gravity_matches_pinocchio(name: str) -> None:
    robot, mm, lo, hi = loaded(name)
    fn = ca.Function("g", [mm.q], [gravity(robot.model, mm.q)])
    data = robot.model.createData()
    for q in np.random.default_rng(11).uniform(lo, hi, (25, mm.n)):
        ref = pin.computeGeneralizedGravity(robot.model, data, q)
        got = np.asarray(fn(q).full()).ravel()
        assert np.abs(got - ref).max() <= TOL_GRAVITY * np.abs(ref).max(), name


@pytest.mark.parametrize("seed", range(6))
def test_gravity_matches_pinocchio_on_random_chains(seed: int) -> None:
    model = random_model(seed)  # revolute, prismatic, unaligned axes
    data = model.createData()
    q = ca.SX.sym("q", model.nv)
    fn = ca.Function("g", [q], [gravity(model, q)])
    for x in np.random.default_rng(seed).uniform(-3, 3, (10, model.nv)):
        ref = pin.computeGeneralizedGravity(model, data, x)
        assert np.abs(np.asarray(fn(x).full()).ravel() - ref).max() <= \
            TOL_GRAVITY * np.abs(ref).max()


def test_scaled_gravity_is_the_sum_of_scaled_bodies() -> None:
    robot, mm, lo, hi = loaded("ur5")
    scales = np.array([1.2, 0.8, 1.1, 0.9, 1.3, 0.7])
    fn = ca.Function("g", [mm.q], [gravity(robot.model, mm.q, scales=scales)])
    basis = Basis(robot.model, robot.payload_joint, robot.payload_placement)
    q = np.random.default_rng(5).uniform(lo, hi)
    ref = np.einsum("k,ki->i", scales, basis.bodies(q[None]).g[0])
    got = np.asarray(fn(q).full()).ravel()
    assert np.abs(got - ref).max() <= TOL_GRAVITY * np.abs(ref).max()


@pytest.mark.parametrize("radius", [0.2, 0.05, 0.01])
def test_gravity_enclosures_contain_random_points_and_are_tight(radius: float) -> None:
    """10⁴ random points per cell inside both enclosures; widths within WIDTH_LIMIT."""
    robot, mm, lo, hi = loaded("ur5")
    fn = ca.Function("g", [mm.q], [gravity(robot.model, mm.q)])
    hull = IntervalFunction(fn)
    vec = VectorEnclosure(fn)
    act = list(vec.active)
    assert act == [1, 2, 3]  # read from the graph: not q1 (z axis ∥ gravity), not the wrist
    rng = np.random.default_rng(7)
    cs = rng.uniform(lo + radius, hi - radius, (12, mm.n))
    [(g_lo, g_hi)] = hull((cs - radius, cs + radius))
    (c_lo, c_hi), _, (j_lo, j_hi) = vec.enclose(cs[:, act], np.full((12, len(act)), radius))
    for c in range(12):
        qs = cs[c] + rng.uniform(-radius, radius, (10_000, mm.n))
        vals = np.asarray(fn.map(len(qs))(qs.T).full()).T
        spread = np.linalg.norm(vals.max(0) - vals.min(0))
        assert np.all((g_lo[c] <= vals.min(0)) & (vals.max(0) <= g_hi[c]))
        part = radius * np.maximum(np.abs(j_lo[c]), np.abs(j_hi[c])).sum(axis=1)
        m_lo, m_hi = np.maximum(c_lo[c] - part, g_lo[c]), np.minimum(c_hi[c] + part, g_hi[c])
        assert np.all((m_lo <= vals.min(0)) & (vals.max(0) <= m_hi))
        assert np.linalg.norm(g_hi[c] - g_lo[c]) <= WIDTH_LIMIT * spread
        assert np.linalg.norm(m_hi - m_lo) <= WIDTH_LIMIT * spread


def test_interval_norm_is_an_upper_bound() -> None:
    rng = np.random.default_rng(2)
    lo = rng.normal(size=(200, 5))
    hi = lo + rng.uniform(0, 1, size=(200, 5))
    bound = norm_upper(lo, hi, axis=1)
    corners = np.array(list(itertools.product((0, 1), repeat=5)), dtype=bool)
    worst = np.array([np.linalg.norm(np.where(corners, top, bottom), axis=1).max()
                      for bottom, top in zip(lo, hi, strict=True)])
    assert np.all(bound >= worst) and np.all(bound <= worst * (1 + 1e-14))
    x = np.array([3.0, 4.0])
    assert vector_norm_upper(x) >= 5.0


SPECS = Path(__file__).resolve().parents[1] / "specs"


@pytest.mark.parametrize("n", [2, 3, 6])
def test_split_bound_is_above_the_true_value_on_random_matrices(n: int) -> None:
    """‖M⁻¹ r‖ ≤ split_bound(‖TᵀT r‖, ‖T‖‖T r‖, μ, ν) for M whose T M Tᵀ has its
    eigenvalues anywhere in [f⁻μ, f⁺ν] (at the ends too), a T that only approximates
    P(c)^-½ (a cell's), r random or along the eigenvectors where (I + Ẽ)⁻¹Ẽ is largest;
    and it is never far above the exact value when the range is narrow (η small)."""
    from rctcert.prove.wbound import split_bound

    rng = np.random.default_rng(n)
    x = 0.2
    f_down, f_up = float(np.nextafter(1 - x, 0)), float(np.nextafter(1 + x, 2))
    worst = 0.0
    for _ in range(400):
        q0 = np.linalg.qr(rng.normal(size=(n, n)))[0]
        p_c = q0 @ np.diag(10.0 ** rng.uniform(-3, 1, n)) @ q0.T
        lam, vec = np.linalg.eigh(p_c)
        tm = (vec / np.sqrt(lam)).T @ (np.eye(n) + 0.05 * rng.normal(size=(n, n)))
        mu, nu = rng.uniform(0.3, 1.0), rng.uniform(1.0, 2.5)
        eigs = rng.uniform(f_down * mu, f_up * nu, n)
        eigs[rng.integers(n)] = f_down * mu
        eigs[rng.integers(n)] = f_up * nu
        qm = np.linalg.qr(rng.normal(size=(n, n)))[0]
        t_inv = np.linalg.inv(tm)
        m = t_inv @ qm @ np.diag(eigs) @ qm.T @ t_inv.T  # T M Tᵀ = Q diag(eigs) Qᵀ
        for r in (rng.normal(size=n), t_inv @ qm[:, 0], tm.T @ qm[:, -1]):
            tn = np.linalg.norm(tm, 2) * (1 + 1e-12)
            a = np.linalg.norm(tm.T @ (tm @ r)) * (1 + 1e-12)
            b = tn * np.linalg.norm(tm @ r) * (1 + 1e-12)
            bound = float(split_bound(np.array([a]), np.array([b]), np.array([mu]),
                                      np.array([nu]), f_down, f_up)[0])
            exact = float(np.linalg.norm(np.linalg.solve(m, r)))
            assert exact <= bound, (exact, bound)
            worst = max(worst, exact / bound)
    assert worst > 0.3  # attained within a small factor somewhere: not vacuous
    narrow = split_bound(np.array([1.0]), np.array([2.0]), np.array([1.0]), np.array([1.0]),
                         f_down, f_up)[0]  # η = x: (1 + 2x)/(1 − x²)
    assert narrow == pytest.approx((1 + 2 * x) / (1 - x * x), rel=1e-12)
    bad = split_bound(np.array([1.0, 1.0]), np.array([1.0, 1.0]), np.array([0.0, 1.0]),
                      np.array([1.0, np.inf]), f_down, f_up)
    assert np.all(np.isinf(bad))  # μ not positive, ν not finite: no bound


def problem(name: str):
    return resolve(load_spec(SPECS / f"{name}.toml"))


@functools.cache
def planar_proof() -> ProofSet:
    return prove_constants(problem("planar_2link"), gap=GAP, workers=1)


def planar_truth(n1: int = 61, n2: int = 721) -> tuple[float, float, np.ndarray]:
    """max over a (q1, q2) grid of both forms of W with every vertex enumerated exactly.

    At each q, every parameter vertex θ (closed form; nominal controller, so the lower
    vertex is M_lo = (1 − x) M_nom, the payload dropped at m_lo = 0): the norm inequality
    (A + D‖q̇_d‖ + B + φ)/σ with σ = min λ_min(M_θ), A = max over θ and the q̈_d vertices
    of ‖(M_θ − M_c) a‖, D = max over θ and the q̇ vertices of ‖C_θ − C_c‖, B = max over θ
    of ‖g_θ − g_c‖, φ = ‖viscous q̇_max‖ + ‖coulomb‖ + d; and the energy form
    λ^-½ (A_P + min(λ^-½ D, D_P)‖q̇_d‖ + B_P + F_P + λ^-½ d)/(1 − x), λ = λ_min(M_nom),
    each vector measured in ‖v‖_P = ‖L⁻¹ v‖ (M_nom = L Lᵀ), D_P = max ‖L⁻¹(C − C_c)‖₂,
    F_P over the friction box's vertices.
    Returns the max of the smaller form, the max of the norm inequality, and the grid.
    """
    p = problem("planar_2link")
    c = p.spec.controller
    assert (c.inertia, c.coriolis, c.gravity) == ("nominal", "nominal", "nominal")
    u = p.spec.uncertainty
    x, (m_lo, m_hi) = u.mass_scale, u.payload_mass
    assert m_lo == 0
    q1 = np.linspace(p.q_min[0], p.q_max[0], n1)
    q2 = np.linspace(p.q_min[1], p.q_max[1], n2)
    q = np.stack(np.meshgrid(q1, q2, indexing="ij"), axis=-1).reshape(-1, 2)
    nom = cf.robot(q)
    chol_inv = np.linalg.inv(np.linalg.cholesky(nom.M))  # L⁻¹, (N, 2, 2)
    lam = np.linalg.eigvalsh(nom.M)[:, 0]
    accel = box_vertices(p.qd_ddot_max)
    vel = box_vertices(p.qdot_max)
    sigma = np.full(len(q), np.inf)
    a_max, d_max, b_max, a_p, b_p, d_p = (np.zeros(len(q)) for _ in range(6))
    for s1, s2, m in itertools.product((1 - x, 1 + x), (1 - x, 1 + x), (m_lo, m_hi)):
        real = cf.robot(q, (s1, s2), m)
        sigma = np.minimum(sigma, np.linalg.eigvalsh(real.M)[:, 0])
        dm = real.M - nom.M
        for a in accel:
            a_max = np.maximum(a_max, np.linalg.norm(dm @ a, axis=1))
            a_p = np.maximum(a_p, np.linalg.norm(np.einsum("nij,nj->ni", chol_inv, dm @ a),
                                                 axis=1))
        for v in vel:
            diff = real.coriolis(v) - nom.coriolis(v)
            d_max = np.maximum(d_max, np.linalg.norm(diff, ord=2, axis=(1, 2)))
            d_p = np.maximum(d_p, np.linalg.norm(chol_inv @ diff, ord=2, axis=(1, 2)))
        dg = real.g - nom.g
        b_max = np.maximum(b_max, np.linalg.norm(dg, axis=1))
        b_p = np.maximum(b_p, np.linalg.norm(np.einsum("nij,nj->ni", chol_inv, dg), axis=1))
    h = p.viscous * p.qdot_max + p.coulomb
    f_p = np.max([np.linalg.norm(chol_inv @ f, axis=1) for f in box_vertices(h)], axis=0)
    phi = np.linalg.norm(p.viscous * p.qdot_max) + np.linalg.norm(p.coulomb) + u.disturbance
    qn = np.linalg.norm(p.qd_dot_max)
    w_norm = (a_max + d_max * qn + b_max + phi) / sigma
    root = 1 / np.sqrt(lam)
    w_energy = root * (a_p + np.minimum(root * d_max, d_p) * qn + b_p + f_p
                       + root * u.disturbance) / (1 - x)
    return float(np.minimum(w_norm, w_energy).max()), float(w_norm.max()), q


def planar_true_w(q: np.ndarray) -> np.ndarray:
    """A lower bound of the true sup of ‖M(θ)⁻¹ r‖ at each q (N, 2), closed form.

    Every vertex of the parameter box (both scales, the payload mass), of the q̈_d, q̇, q̇_d
    and friction boxes, and per combination the disturbance along M's pull on w and along
    ±M's weakest direction (each of norm d): values the true ‖w‖ takes, so its sup is at
    least their max.
    """
    p = problem("planar_2link")
    u = p.spec.uncertainty
    x, (m_lo, m_hi), d = u.mass_scale, u.payload_mass, u.disturbance
    nom = cf.robot(q)
    h = p.viscous * p.qdot_max + p.coulomb
    best = np.zeros(len(q))
    for s1, s2, m in itertools.product((1 - x, 1 + x), (1 - x, 1 + x), (m_lo, m_hi)):
        real = cf.robot(q, (s1, s2), m)
        m_inv = np.linalg.inv(real.M)
        weak = np.linalg.eigh(real.M)[1][:, :, 0]
        for v in box_vertices(p.qdot_max):
            for sv in (1.0, -1.0):
                dc = real.coriolis(sv * v) - nom.coriolis(sv * v)
                for a, qd, fr in itertools.product(
                        (s * a for a in box_vertices(p.qd_ddot_max) for s in (1, -1)),
                        (s * a for a in box_vertices(p.qd_dot_max) for s in (1, -1)),
                        (s * a for a in box_vertices(h) for s in (1, -1))):
                    r = ((real.M - nom.M) @ a + dc @ qd + (real.g - nom.g) + fr)
                    w = np.einsum("nij,nj->ni", m_inv, r)
                    pull = np.einsum("nij,nj->ni", real.M, w)
                    dirs = [pull / np.maximum(np.linalg.norm(pull, axis=1, keepdims=True),
                                              1e-300), weak, -weak]
                    for u_dir in dirs:
                        wu = w + d * np.einsum("nij,nj->ni", m_inv, u_dir)
                        best = np.maximum(best, np.linalg.norm(wu, axis=1))
    return best


def test_planar_w_is_proven_above_the_true_w_and_near_the_forms() -> None:
    """The proof is above the true ‖w‖ (every vertex enumerated on the dense grid), within
    PLANAR_GAP_LIMIT of the two older forms' exact maxima (the split form, what the cells
    also take, can only lower it), and far below the norm inequality."""
    ps = planar_proof()
    c = ps.constants["w_max"]
    assert c.status == ProofStatus.PROVEN and c.kind == "sup"
    assert c.searches == (W_KEY,)
    truth, norm_truth, grid = planar_truth()
    true_w = float(planar_true_w(grid[::3]).max())  # a third of the grid: 15k points
    assert true_w <= truth  # the forms are upper bounds of the true ‖w‖ (a check of both)
    assert c.bound >= true_w, (c.bound, true_w)
    assert c.bound <= (1 + PLANAR_GAP_LIMIT) * truth, (c.bound, truth)
    assert c.bound < 0.3 * norm_truth  # the energy and split forms bind here (4x smaller)
    # The sampled engine's norm inequality alone is the same function on the same grid.
    p = problem("planar_2link")
    engine = BoundEngine(p, Basis(p.robot.model, p.robot.payload_joint,
                                  p.robot.payload_placement))
    vals = engine.evaluate(grid).values
    assert float(vals["_w_norm"].max()) <= norm_truth * (1 + 1e-12)
    # attained: the proven function at a real point, not above the bound
    fam = WFamily(plan(Models(p))[W_KEY].specs[0])  # type: ignore[arg-type]
    at = np.array([c.at[j] for j in p.joint_names])
    assert np.all((p.q_min <= at) & (at <= p.q_max))
    assert c.attained == pytest.approx(fam.value(at), rel=1e-12)
    assert c.attained <= c.bound


def test_the_proven_function_is_at_least_the_true_w_at_random_states() -> None:
    """‖M(θ)⁻¹ r‖ at random q, θ in the box, q̇, q̈_d, friction and disturbance (closed
    form): never above the proof's per-configuration W at that q."""
    p = problem("planar_2link")
    fam = WFamily(plan(Models(p))[W_KEY].specs[0])  # type: ignore[arg-type]
    u = p.spec.uncertainty
    x, (m_lo, m_hi) = u.mass_scale, u.payload_mass
    rng = np.random.default_rng(9)
    h = p.viscous * p.qdot_max + p.coulomb
    for _ in range(40):
        q = rng.uniform(p.q_min, p.q_max)
        nom = cf.robot(q[None])
        w_q = fam.value(q)
        for _ in range(50):
            s1, s2 = rng.choice([1 - x, 1 + x], 2) if rng.random() < 0.5 else \
                rng.uniform(1 - x, 1 + x, 2)
            real = cf.robot(q[None], (float(s1), float(s2)), float(rng.uniform(m_lo, m_hi)))
            qd = rng.choice([-1, 1], 2) * p.qd_dot_max
            qdot = rng.choice([-1, 1], 2) * p.qdot_max
            a = rng.choice([-1, 1], 2) * p.qd_ddot_max
            f = rng.choice([-1, 1], 2) * h
            r = ((real.M - nom.M)[0] @ a + (real.coriolis(qdot) - nom.coriolis(qdot))[0] @ qd
                 + (real.g - nom.g)[0] + f)
            m_inv_r = np.linalg.solve(real.M[0], r)
            u_dir = np.linalg.solve(real.M[0], m_inv_r)  # the disturbance's worst direction
            d = u.disturbance * u_dir / np.linalg.norm(u_dir)
            w = np.linalg.norm(np.linalg.solve(real.M[0], r + d))
            assert w <= w_q * (1 + 1e-12), (q, w, w_q)


def test_the_w_search_is_over_every_factor_it_needs() -> None:
    p = problem("planar_2link")
    fam = WFamily(plan(Models(p))[W_KEY].specs[0])  # type: ignore[arg-type]
    assert fam.active == (0, 1)  # g depends on q1, M and C on q2 only
    parts = fam.parts(np.array([0.3, 1.1]))
    assert parts["w_norm"] == pytest.approx(
        (parts["accel"] + parts["dC"] * np.linalg.norm(p.qd_dot_max) + parts["gravity"]
         + parts["friction"]) / parts["sigma"])
    assert parts["w"] == min(parts["w_norm"], parts["w_energy"], parts["w_split"]) \
        == parts["w_split"] < parts["w_energy"]


def test_a_fresh_w_proof_rechecks_and_a_tampered_leaf_fails() -> None:
    ps = planar_proof()
    p = problem("planar_2link")
    assert recheck(ps, p) == []
    s = ps.searches[W_KEY]
    proof = s.result
    lo, hi, b = proof.leaves
    worst = int(np.argmax(b))
    tight = b.copy()
    tight[worst] *= 0.5  # a leaf claiming a tighter bound than it proves
    for leaves in ((lo, hi, tight), (lo[1:], hi[1:], b[1:])):  # ... or a leaf left out
        bad = dataclasses.replace(s, proof=dataclasses.replace(proof, leaves=leaves))
        tampered = dataclasses.replace(ps, searches={**ps.searches, W_KEY: bad})
        problems = recheck(tampered, p)
        assert problems and all(m.startswith(f"search {W_KEY}") for m in problems), problems
    low = dataclasses.replace(s, proof=dataclasses.replace(proof, bound=proof.bound * 0.9))
    problems = recheck(dataclasses.replace(ps, searches={**ps.searches, W_KEY: low}), p)
    assert any("beyond the proven" in m for m in problems), problems


@pytest.mark.parametrize("old,new", [
    ("disturbance = 0.5", "disturbance = 0.7"),
    ("qddot_max = [2.0, 2.0]", "qddot_max = [2.0, 2.5]"),
    ("[controller]", '[controller]\ngravity = "none"'),
])
def test_the_digest_covers_what_w_depends_on(tmp_path, old: str, new: str) -> None:
    """A proof made for other friction, q̈_d box or controller gravity fails its digest."""
    text = (SPECS / "planar_2link.toml").read_text()
    assert old in text
    spec = tmp_path / "planar_2link.toml"
    spec.write_text(text.replace(old, new))
    problems = recheck(planar_proof(), resolve(load_spec(spec)))
    assert any(m.startswith(f"search {W_KEY}: model digest") for m in problems), problems


@pytest.mark.parametrize("name,radius,gain", [("planar_2link", 0.3, 1.0), ("ur5", 0.05, 0.95)])
def test_cell_bounds_hold_at_random_points_of_their_cells(name: str, radius: float,
                                                          gain: float) -> None:
    """Each cell's bound is above the true ‖w‖ at random states inside it (pinocchio,
    test_w_bound's brute force) and at most the two older forms' bound; those are above
    their W (min of norm and energy forms, a function of q) at random points inside. The
    split form's cells bound the true ‖w‖ but not a function of q (R is the cell's). On
    ur5's 0.05 rad cells the split form is what binds (measured 0.79–0.90 of the older
    forms' bound); on planar_2link's 0.3 rad cells it does not."""
    from test_w_bound import brute_force_w

    p = problem(name)
    spec = plan(Models(p))[W_KEY].specs[0]
    fam, older = WFamily(spec), WFamily(dataclasses.replace(spec, mass=()))  # type: ignore[arg-type]
    assert fam.upper and not older.upper
    act = list(fam.active)
    rng = np.random.default_rng(4)
    lo, hi = p.q_min[act] + radius, p.q_max[act] - radius
    centres = rng.uniform(np.maximum(lo, -1.5), np.minimum(hi, 1.5), (6, len(act)))
    cb, cb_old = fam(centres, np.full_like(centres, radius)), \
        older(centres, np.full_like(centres, radius))
    assert np.all(np.isfinite(cb.lam_max))  # σ is certified positive on these cells
    assert np.all(cb.lam_max <= cb_old.lam_max)
    assert gain == 1.0 or np.all(cb.lam_max < gain * cb_old.lam_max)
    for k, (c, bound, value) in enumerate(zip(centres, cb.lam_max, cb.centre_max,
                                              strict=True)):
        q = np.zeros(p.robot.dof)
        q[act] = c
        assert value == pytest.approx(fam.value(q), rel=1e-9)
        assert value <= bound
        for j in range(15):
            q[act] = c + rng.uniform(-radius, radius, len(act))
            assert older.value(q) <= cb_old.lam_max[k], (c, cb_old.lam_max[k])
            if j < 2:
                assert brute_force_w(p, q, 40, seed=k) <= bound, (c, bound)


def test_verify_proof_fails_on_a_tampered_w_leaf(tmp_path) -> None:
    """End to end: `check --prove` writes the w leaves; verify --proof passes, then fails
    on one w leaf's bound halved (artefact re-hashed, so only the re-evaluation sees it)."""

    from rctcert import certify
    from rctcert.certificate.verify import verify
    from rctcert.options import CheckOptions, Resources

    spec = load_spec(SPECS / "planar_2link.toml", {"sampling.samples": 64})
    run = certify(spec, options=CheckOptions(sdp=False, riccati=False, scenarios=0,
                                             refine=False, prove=True),
                  resources=Resources(workers=1), use_cache=False)
    assert run.certificate.data["bounds"]["w_max"]["proof"]["searches"] == [W_KEY]
    path = run.write(tmp_path / "out")
    assert verify(path, proof=True).ok
    npz = path.parent / "proof.npz"
    with np.load(npz, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    key = f"{W_KEY}.leaf_bound"
    arrays[key] = arrays[key].copy()
    arrays[key][int(np.argmax(arrays[key]))] *= 0.5
    rewrite_proof(path, npz, arrays)
    rep = verify(path, proof=True)
    assert not rep.ok
    assert any(W_KEY in str(m) for m in rep.mismatches), rep.render()


@pytest.mark.parametrize("spec_name", ["ur5.toml", "panda.toml", "planar_2link.toml"])
def test_friction_bound_is_above_its_exact_value(spec_name) -> None:
    """φ = ‖viscous ∘ q̇_max‖ + ‖coulomb‖ + d from the floats, in ball arithmetic (arb, 200
    bits): the float bound is certainly at least it (products and sums rounded up)."""
    flint = pytest.importorskip("flint")
    from rctcert.prove.targets import Models
    from rctcert.prove.wtargets import friction_bound

    p = resolve(load_spec(SPECS / spec_name))
    flint.ctx.prec = 200
    exact = (sum((flint.arb(float(v)) * flint.arb(float(q))) ** 2
                 for v, q in zip(p.viscous, p.qdot_max, strict=True)).sqrt()
             + sum(flint.arb(float(c)) ** 2 for c in p.coulomb).sqrt()
             + flint.arb(float(p.spec.uncertainty.disturbance)))
    assert flint.arb(friction_bound(Models(p))) >= exact


def test_the_sigma_floor_bounds_wide_cells_and_is_in_the_digest() -> None:
    """ur5's ‖w‖ on 0.8 rad cells: some have no positive σ of their own (bound inf); with
    the σ search's proven bound as the floor every cell is finite, never below the
    unfloored bound, and the floor changes the digest (a re-check must rebuild it)."""
    from rctcert.prove.proofset import with_floor

    p = problem("ur5")
    searches = plan(Models(p))
    plain = WFamily(searches[W_KEY].specs[0])  # type: ignore[arg-type]
    floor = 0.8 * 0.015  # below ur5's inf λ_min(M_nom) = 0.01583 (proven 0.01507)
    floored_search = with_floor(searches[W_KEY], floor)
    assert floored_search.digest != searches[W_KEY].digest
    assert with_floor(searches[W_KEY], -1.0).digest == searches[W_KEY].digest
    floored = WFamily(floored_search.specs[0])  # type: ignore[arg-type]
    rng = np.random.default_rng(5)
    centres = rng.uniform(-np.pi, np.pi, (16, len(plain.active)))
    radii = np.full_like(centres, 0.8)
    a = plain(centres, radii).lam_max
    b = floored(centres, radii).lam_max
    assert np.isinf(a).any() and np.isfinite(b).all()
    assert np.all(b <= a)


def test_a_joint_wider_than_wide_is_split_first_the_widest_first() -> None:
    """The search halves, per cell, the joint of largest ``split``: any revolute joint wider
    than WIDE goes first, the widest of them; cells within WIDE keep the factors' shares."""
    from rctcert.prove.wbound import WIDE

    fam = WFamily(plan(Models(problem("planar_2link")))[W_KEY].specs[0])  # type: ignore[arg-type]
    assert fam.active == (0, 1) and all(fam.revolute)
    centres = np.zeros((3, 2))
    radii = np.array([[WIDE + 0.3, WIDE + 0.1], [0.1, WIDE + 0.2], [0.5 * WIDE, 0.2 * WIDE]])
    split = fam(centres, radii).split
    assert np.argmax(split[0]) == 0 and split[0, 0] > split[0, 1] > 0
    assert np.argmax(split[1]) == 1 and split[1, 0] == 0
    assert np.all(np.isfinite(split[2])) and np.all(split[2] >= 0) and split[2].sum() > 0


def test_cells_with_lifted_delta_c_hold_and_are_tighter(monkeypatch) -> None:
    """ur5's ‖w‖ on 0.45 rad cells, which lift ΔC's norms too (wbound.LIFT_DC_RADIUS): each
    cell's bound is above the true ‖w‖ at random states inside it (pinocchio, test_w_bound's
    brute force) and above W at random points, and it is at most, on most cells well
    below, the bound with ΔC's mean-value form alone (LIFT_DC_RADIUS at 0.3, as before)."""
    from test_w_bound import brute_force_w

    from rctcert.prove import wbound
    from rctcert.prove.proofset import with_floor

    p = problem("ur5")
    radius = 0.45
    assert wbound.LIFT_DC_RADIUS >= radius
    floor = 0.8 * 0.015  # below ur5's inf λ_min(M_nom) = 0.01583 (proven 0.01507)
    fam = WFamily(with_floor(plan(Models(p))[W_KEY], floor).specs[0])  # type: ignore[arg-type]
    act = list(fam.active)
    rng = np.random.default_rng(8)
    centres = rng.uniform(-np.pi, np.pi, (8, len(act)))
    radii = np.full_like(centres, radius)
    lifted = fam(centres, radii).lam_max
    monkeypatch.setattr(wbound, "LIFT_DC_RADIUS", 0.3)
    mean_value = fam(centres, radii).lam_max
    assert np.all(np.isfinite(lifted)) and np.all(lifted <= mean_value)
    assert np.mean(lifted < 0.9 * mean_value) >= 0.5
    q = np.zeros(p.robot.dof)
    for k, c in enumerate(centres):
        for j in range(12):
            q[act] = c + rng.uniform(-radius, radius, len(act))
            assert fam.value(q) <= lifted[k], (c, lifted[k])
            if j < 2:
                assert brute_force_w(p, q, 40, seed=k) <= lifted[k], (c, lifted[k])
