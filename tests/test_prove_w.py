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
from prove_support import loaded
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
PLANAR_GAP_LIMIT = 0.10
"""Proven w_max over the dense brute force of the norm inequality on planar_2link: the
gap target (5 % over the attained value) plus the triangle bounds' excess over the exact
vertex maxima; measured 1.049."""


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


def problem(name: str):
    return resolve(load_spec(SPECS / f"{name}.toml"))


@functools.cache
def planar_proof() -> ProofSet:
    return prove_constants(problem("planar_2link"), gap=GAP, workers=1)


def planar_truth(n1: int = 61, n2: int = 721) -> tuple[float, np.ndarray]:
    """max over a (q1, q2) grid of the norm inequality with every vertex enumerated exactly.

    At each q: σ = min over the parameter vertices of λ_min(M), A = max over the parameter
    and q̈_d vertices of ‖(M − M_c) a‖, D = max over the parameter and q̇ vertices of
    ‖C − C_c‖, B = max over the parameter vertices of ‖g − g_c‖ (closed form; nominal
    controller), φ = ‖viscous q̇_max‖ + ‖coulomb‖ + d. Returns the max and the grid.
    """
    p = problem("planar_2link")
    c = p.spec.controller
    assert (c.inertia, c.coriolis, c.gravity) == ("nominal", "nominal", "nominal")
    u = p.spec.uncertainty
    x, (m_lo, m_hi) = u.mass_scale, u.payload_mass
    q1 = np.linspace(p.q_min[0], p.q_max[0], n1)
    q2 = np.linspace(p.q_min[1], p.q_max[1], n2)
    q = np.stack(np.meshgrid(q1, q2, indexing="ij"), axis=-1).reshape(-1, 2)
    nom = cf.robot(q)
    accel = box_vertices(p.qd_ddot_max)
    vel = box_vertices(p.qdot_max)
    sigma = np.full(len(q), np.inf)
    a_max, d_max, b_max = (np.zeros(len(q)) for _ in range(3))
    for s1, s2, m in itertools.product((1 - x, 1 + x), (1 - x, 1 + x), (m_lo, m_hi)):
        real = cf.robot(q, (s1, s2), m)
        sigma = np.minimum(sigma, np.linalg.eigvalsh(real.M)[:, 0])
        dm = real.M - nom.M
        for a in accel:
            a_max = np.maximum(a_max, np.linalg.norm(dm @ a, axis=1))
        for v in vel:
            diff = real.coriolis(v) - nom.coriolis(v)
            d_max = np.maximum(d_max, np.linalg.norm(diff, ord=2, axis=(1, 2)))
        b_max = np.maximum(b_max, np.linalg.norm(real.g - nom.g, axis=1))
    phi = (np.linalg.norm(p.viscous * p.qdot_max) + np.linalg.norm(p.coulomb)
           + u.disturbance)
    w = (a_max + d_max * np.linalg.norm(p.qd_dot_max) + b_max + phi) / sigma
    return float(w.max()), q


def test_planar_w_is_proven_above_the_brute_force_and_the_engine() -> None:
    ps = planar_proof()
    c = ps.constants["w_max"]
    assert c.status == ProofStatus.PROVEN and c.kind == "sup"
    assert c.searches == (W_KEY,)
    truth, grid = planar_truth()
    assert c.bound >= truth, (c.bound, truth)
    assert c.bound <= (1 + PLANAR_GAP_LIMIT) * truth, (c.bound, truth)
    # The sampled engine's per-configuration ‖w‖ (the smaller of the norm inequality and
    # the Neumann split) and its norm inequality alone, on the same grid.
    p = problem("planar_2link")
    engine = BoundEngine(p, Basis(p.robot.model, p.robot.payload_joint,
                                  p.robot.payload_placement))
    vals = engine.evaluate(grid).values
    assert c.bound >= float(vals["_w_norm"].max()) >= float(vals["w_max"].max())
    # attained: the proven function at a real point, not above the bound
    fam = WFamily(plan(Models(p))[W_KEY].specs[0])  # type: ignore[arg-type]
    at = np.array([c.at[j] for j in p.joint_names])
    assert np.all((p.q_min <= at) & (at <= p.q_max))
    assert c.attained == pytest.approx(fam.value(at), rel=1e-12)
    assert truth * (1 - 1e-9) <= c.attained <= c.bound  # triangle ≥ exact at every q


def test_the_w_search_is_over_every_factor_it_needs() -> None:
    p = problem("planar_2link")
    fam = WFamily(plan(Models(p))[W_KEY].specs[0])  # type: ignore[arg-type]
    assert fam.active == (0, 1)  # g depends on q1, M and C on q2 only
    parts = fam.parts(np.array([0.3, 1.1]))
    assert parts["w"] == pytest.approx(
        (parts["accel"] + parts["dC"] * np.linalg.norm(p.qd_dot_max) + parts["gravity"]
         + parts["friction"]) / parts["sigma"])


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
