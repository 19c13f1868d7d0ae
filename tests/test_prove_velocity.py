"""Proven velocity constants (Cc_max, Mcdot_max, dC_max): closed form, containment, artefact.

References are independent of the proof's body-frame CRBA: the planar arm's closed form
(tests/closed_form.py, numpy from the rigid-body equations) and, for ur5, the world-frame
mirror of rctcert.dynamics.symbolic (∂M from Jacobians, Christoffel symbols in numpy).
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import math
from fractions import Fraction

import closed_form as cf
import numpy as np
import pytest

from rctcert.dynamics.symbolic import Basis, christoffel
from rctcert.problem import resolve
from rctcert.prove import coriolis as co
from rctcert.prove.artefact import recheck
from rctcert.prove.constants import prove_constants
from rctcert.prove.ctargets import CC_KEY, DC_KEY, MCDOT_KEY, velocity_specs
from rctcert.prove.proofset import ProofSet, ProofStatus
from rctcert.prove.targets import Models
from rctcert.prove.velocity import VelocityFamily, VelocitySpec
from rctcert.spec import load_spec

GAP = 0.05
MIRROR_TOL = 1e-9
"""Relative agreement of the world-frame mirror and the CRBA graph (float rounding of two
formulations, and rotation entries snapped within 1e-10: rctcert.prove.model)."""


@functools.cache
def problem(name: str):
    return resolve(load_spec(f"specs/{name}.toml"))


@functools.cache
def planar_proof() -> ProofSet:
    return prove_constants(problem("planar_2link"), gap=GAP, workers=1)


def planar_truth() -> dict[str, float]:
    """sup over a dense q2 grid (critical points included), every velocity sign pattern and
    every parameter vertex of ‖C_c‖, ‖Ṁ_c‖ and ‖ΔC‖, from the closed form.

    The grid's maximum is a lower bound of the sup over the region; the norms are convex in
    q̇ and in the parameters (C is linear in both), so the box vertices are exact there.
    """
    p = problem("planar_2link")
    x, m_hi = p.spec.uncertainty.mass_scale, p.spec.uncertainty.payload_mass[1]
    lo, hi = p.q_min[1], p.q_max[1]
    crit = [k * np.pi / 2 for k in range(-8, 9) if lo <= k * np.pi / 2 <= hi]
    q2 = np.concatenate([np.linspace(lo, hi, 4001), crit])
    q = np.stack([np.zeros_like(q2), q2], axis=1)
    nom = cf.robot(q)
    vmax = p.qdot_max
    vs = [np.array([a * vmax[0], b * vmax[1]]) for a in (-1, 1) for b in (-1, 1)]
    cc = max(np.linalg.norm(nom.coriolis(v), ord=2, axis=(1, 2)).max() for v in vs)
    mdot = max(np.linalg.norm(v[1] * nom.dM2, ord=2, axis=(1, 2)).max() for v in vs)
    dc = 0.0
    for s1, s2, m in itertools.product((1 - x, 1 + x), (1 - x, 1 + x), (0.0, m_hi)):
        real = cf.robot(q, (s1, s2), m)
        for v in vs:
            diff = real.coriolis(v) - nom.coriolis(v)
            dc = max(dc, float(np.linalg.norm(diff, ord=2, axis=(1, 2)).max()))
    return {"Cc_max": float(cc), "Mcdot_max": float(mdot), "dC_max": dc}


def test_planar_velocity_constants_against_closed_form() -> None:
    ps = planar_proof()
    for name, truth in planar_truth().items():
        c = ps.constants[name]
        assert c.status == ProofStatus.PROVEN, name
        assert c.kind == "sup"
        assert c.bound >= truth, (name, c.bound, truth)  # never below the truth
        # planar: the triangle bound of ΔC is exact (C_1 = 0, C_2 ∥ C_p), so every
        # attained value is a value of the truth's function
        assert c.attained <= truth * (1 + 1e-9), name
        assert c.bound <= truth * (1 + 1.01 * GAP), (name, c.bound, truth)
        assert c.searches and c.cells > 0


def test_planar_delta_c_cells_small_and_large() -> None:
    """The triangle family of ΔC (body 1's M is constant: a term with no joint) on cells of
    every size, against the closed form at random points of each cell."""
    p = problem("planar_2link")
    specs = velocity_specs(Models(p))
    fam = VelocityFamily(specs[DC_KEY])
    assert len(fam.terms) < len(specs[DC_KEY].functions)  # the constant body is dropped
    x, m_hi = p.spec.uncertainty.mass_scale, p.spec.uncertainty.payload_mass[1]
    rng = np.random.default_rng(5)
    for r0 in (1.0, 0.04, 0.005):
        centre = rng.uniform(p.q_min[1] + r0, p.q_max[1] - r0, (200, 1))
        bound = fam(centre, np.full((200, 1), r0)).lam_max
        q2 = centre + r0 * rng.uniform(-1, 1, (200, 50))
        q = np.stack([np.zeros(q2.size), q2.ravel()], axis=1)
        nom = cf.robot(q)
        worst = np.zeros(q2.size)
        for s1, s2, m in itertools.product((1 - x, 1 + x), (1 - x, 1 + x), (0.0, m_hi)):
            real = cf.robot(q, (s1, s2), m)
            for a, b in itertools.product((-1, 1), (-1, 1)):
                v = np.array([a, b]) * p.qdot_max
                diff = real.coriolis(v) - nom.coriolis(v)
                worst = np.maximum(worst, np.linalg.norm(diff, ord=2, axis=(1, 2)))
        assert np.all(worst.reshape(200, 50).max(axis=1) <= bound * (1 + 1e-12)), r0


def _ur5_family(kind: str) -> tuple[VelocityFamily, Models]:
    m = Models(problem("ur5"))
    spec = VelocitySpec.of(f"test {kind}", kind, m.q, [m.nominal], [1.0],
                           m.velocity_vertices(), m.revolute)
    return VelocityFamily(spec), m


@pytest.mark.parametrize("kind", [co.CORIOLIS, co.MDOT, co.MDOT_DIAGONAL])
def test_random_points_inside_the_cell_enclosures(kind: str) -> None:
    """10⁵ (q, q̇) pairs, q in 1000 random cells, q̇ uniform in the velocity box.

    Cells of 0.01 and 0.02 rad get the corner bound (rctcert.prove.vcorners) as well.
    """
    fam, m = _ur5_family(kind)
    p = m.problem
    rng = np.random.default_rng(7)
    cells, per = 1000, 100
    d = len(fam.active)
    act = list(fam.active)
    radius = rng.choice([0.01, 0.02, 0.1, 0.3], size=(cells, 1)) * np.ones((1, d))
    centre = rng.uniform(p.q_min[act] + radius, p.q_max[act] - radius)
    v = rng.uniform(-1, 1, (per, p.robot.dof)) * p.qdot_max
    lo, hi, _, _ = fam.enclosure(0, centre, radius, v)  # (cells, per, n, n)
    cb = fam(centre, radius)
    bound = cb.lam_max
    pts = centre[:, None] + radius[:, None] * rng.uniform(-1, 1, (cells, per, d))
    q = np.zeros((cells * per, p.robot.dof))
    q[:, act] = pts.reshape(-1, d)
    basis = Basis(p.robot.model, p.robot.payload_joint, p.robot.payload_placement)
    dm = basis.bodies(q).dM.sum(axis=1)  # (N, n, n, n), last axis the joint
    vel = np.tile(v, (cells, 1))
    if kind == co.CORIOLIS:
        a = np.einsum("bijk,bk->bij", christoffel(dm), vel)
    else:
        a = np.einsum("bijk,bk->bij", dm, vel)
        if kind == co.MDOT_DIAGONAL:
            a = a * np.eye(p.robot.dof)
    a = a.reshape(cells, per, p.robot.dof, p.robot.dof)
    scale = MIRROR_TOL * np.abs(a).max(axis=(-1, -2), keepdims=True)
    assert np.all(lo <= a + scale) and np.all(a - scale <= hi)
    norms = np.linalg.norm(a, ord=2, axis=(-1, -2)).max(axis=1)
    assert np.all(norms <= bound * (1 + MIRROR_TOL))
    # not vacuous: on the smallest cells the bound is close to the value at the centre
    small = radius[:, 0] == 0.01
    excess = np.median(bound[small] / cb.centre_max[small]) - 1
    lo1, hi1, _, _ = fam.enclosure(0, centre[small], radius[small])
    first = co.norm_upper(lo1, hi1, symmetric=kind != co.CORIOLIS).max(axis=1)
    first_excess = np.median(first / cb.centre_max[small]) - 1
    print(f"{kind}: median excess over the centre at 0.01 rad: {excess:.4f} "
          f"(first-order form alone {first_excess:.4f})")
    assert excess < 0.03 and excess < first_excess  # the corner bound helps


def test_norm_bounds_against_brute_force_on_random_interval_matrices() -> None:
    rng = np.random.default_rng(3)
    for symmetric in (False, True):
        mid = rng.normal(size=(200, 5, 5))
        rad = np.abs(rng.normal(size=(200, 5, 5))) * rng.choice([1e-8, 1e-3, 0.3], (200, 1, 1))
        if symmetric:
            mid, rad = mid + np.swapaxes(mid, 1, 2), rad + np.swapaxes(rad, 1, 2)
        bound = co.norm_upper(mid - rad, mid + rad, symmetric=symmetric)
        for _ in range(50):
            e = rng.uniform(-1, 1, mid.shape)
            if symmetric:
                e = np.triu(e) + np.swapaxes(np.triu(e, 1), 1, 2)
            a = mid + rad * np.sign(e)  # vertices: where the norm (convex) is largest
            assert np.all(np.linalg.norm(a, ord=2, axis=(1, 2)) <= bound)
        # the point norm bound is tight: within 1e-12 of the float norm
        pt = co.point_norm_upper(mid, symmetric=symmetric)
        ref = np.linalg.norm(mid, ord=2, axis=(1, 2))
        assert np.all(pt >= ref) and np.all(pt <= ref * (1 + 1e-12))
        # norm_upper's point part certifies √(1 + m) above an estimate ≤ the norm, m at
        # most NORM_MARGINS' last (then the embedding): within 0.8 % of the float norm
        point = co.norm_upper(mid, mid, symmetric=symmetric)
        top = math.sqrt(1 + co.NORM_MARGINS[-1]) * (1 + 1e-12)
        assert np.all(point >= ref) and np.all(point <= ref * top)


def _exact_apply(d: np.ndarray, v: np.ndarray, kind: str) -> list[list[Fraction]]:
    """A(v) of float D_k (n_k, n, n) in exact rational arithmetic (coriolis's formulas)."""
    n = d.shape[-1]
    fd = [[[Fraction(float(x)) for x in row] for row in dk] for dk in d]
    fv = [Fraction(float(x)) for x in v]

    def entry(i: int, j: int) -> Fraction:
        if kind == co.CORIOLIS:
            return sum((Fraction(1, 2) * fv[k] * (fd[k][i][j] + fd[j][i][k] - fd[i][k][j])
                        for k in range(n)), Fraction(0))
        if kind == co.MDOT_DIAGONAL and i != j:
            return Fraction(0)
        return sum((fv[k] * fd[k][i][j] for k in range(n)), Fraction(0))

    return [[entry(i, j) for j in range(n)] for i in range(n)]


@pytest.mark.parametrize("kind", co.KINDS)
@pytest.mark.parametrize("symmetric_box", [True, False])
def test_apply_encloses_every_matrix_of_the_enclosure(kind: str, symmetric_box: bool) -> None:
    """co.apply against exact arithmetic (point D: the rounding alone) and brute force.

    A velocity box symmetric about 0 gives vertices that share |v|, whose radius apply
    computes once; a shifted vertex set takes the per-vertex path. Both are checked, and
    the two paths give the same radii up to the order of the sums (1e-14 relative).
    """
    rng = np.random.default_rng(11)
    n, cells = 4, 6
    vmax = np.array([1.5, 0.3, 2.0, 7.0])
    signs = np.array(list(itertools.product((-1.0, 1.0), repeat=n)))[:8]
    v = signs * vmax if symmetric_box else signs * vmax + rng.uniform(0.1, 1.0, n)
    mid = rng.normal(size=(cells, n, n, n)) * 10.0 ** rng.integers(-3, 3, (cells, 1, 1, 1))
    mid = mid + np.swapaxes(mid, -1, -2)  # ∂M/∂q_k is symmetric
    # A point enclosure: the radius must cover the floating-point error of the midpoint.
    a_mid, a_rad = co.apply(mid, np.zeros_like(mid), v, kind)
    for c in range(2):
        for p_ in range(len(v)):
            exact = _exact_apply(mid[c], v[p_], kind)
            for i, j in itertools.product(range(n), repeat=2):
                err = abs(exact[i][j] - Fraction(float(a_mid[c, p_, i, j])))
                assert err <= Fraction(float(a_rad[c, p_, i, j]))
    # A wide one: every D at a corner of the box (where the entries are extreme) inside.
    rad = np.abs(rng.normal(size=mid.shape)) * 1e-2 * np.abs(mid).max()
    rad = rad + np.swapaxes(rad, -1, -2)
    a_mid, a_rad = co.apply(mid, rad, v, kind)
    for _ in range(20):
        e = np.sign(rng.uniform(-1, 1, mid.shape))
        d = mid + rad * np.triu(e) + rad * np.swapaxes(np.triu(e, 1), -1, -2)
        a, _ = co.apply(d, np.zeros_like(d), v, kind)
        assert np.all(np.abs(a - a_mid) <= a_rad)
    # the shared-|v| path and the per-vertex one agree (both are valid radii)
    each = np.stack([co.apply(mid, rad, v[k:k + 1], kind)[1][:, 0] for k in range(len(v))],
                    axis=1)
    assert np.allclose(each, a_rad, rtol=1e-14, atol=0)


def test_velocity_specs_follow_the_controller(tmp_path) -> None:
    base = open("specs/planar_2link.toml").read()
    spec = tmp_path / "none.toml"
    spec.write_text(base.replace("[controller]", '[controller]\ncoriolis = "none"\n'
                                 'inertia = "constant"'))
    p = resolve(load_spec(spec))
    keys = set(velocity_specs(Models(p)))
    assert keys == {DC_KEY}  # C_c = 0 and Ṁ_c = 0 need no search; ΔC = C does
    ps = prove_constants(p, gap=GAP, workers=1)
    assert ps.constants["Cc_max"].bound == 0.0 and ps.constants["Mcdot_max"].bound == 0.0
    c = cf.robot(np.array([[0.0, np.pi / 2]]), (1 + p.spec.uncertainty.mass_scale,) * 2,
                 p.spec.uncertainty.payload_mass[1]).coriolis(p.qdot_max)
    assert ps.constants["dC_max"].bound >= np.linalg.norm(c[0], ord=2)


def test_a_tampered_velocity_leaf_fails_the_recheck(tmp_path) -> None:
    p = problem("planar_2link")
    ps = planar_proof()
    path = tmp_path / "proof.npz"
    back = ProofSet.read(path, sha256=ps.write(path))
    assert recheck(back, p) == []
    for key in (CC_KEY, MCDOT_KEY, DC_KEY):
        s = back.searches[key]
        lo, hi, b = s.proof.leaves
        tampered = b.copy()
        tampered[0] *= 0.9  # a leaf claims less than it proves
        proof = dataclasses.replace(s.proof, leaves=(lo, hi, tampered),
                                    bound=float(tampered.max()))
        altered = dataclasses.replace(back, searches={**back.searches,
                                                      key: dataclasses.replace(s, proof=proof)})
        msgs = recheck(altered, p)
        assert any(key in m and "leaf 0" in m for m in msgs), (key, msgs)
    # another velocity box is not what was proven
    spec = tmp_path / "faster.toml"
    spec.write_text(open("specs/planar_2link.toml").read().replace(
        "qdot_max = [1.0, 1.5]", "qdot_max = [1.0, 2.5]"))
    msgs = recheck(back, resolve(load_spec(spec)))
    assert any("qdot_max" in m for m in msgs) and any("digest" in m for m in msgs), msgs


@pytest.mark.parametrize("key", [CC_KEY, MCDOT_KEY])
def test_ur5_search_leaves_hold_at_random_configurations_of_the_whole_region(key: str) -> None:
    """A budget-limited ur5 search: 2000 configurations drawn over the whole region (±2π:
    the search covers one period, half a turn in q6, halved 8× by the symmetries), each
    moved into the searched box by the symmetries and whole periods, are never beyond
    their leaf's bound plus the symmetries' defect (the world-frame mirror, at every
    velocity vertex, at the configuration drawn)."""
    from rctcert.prove.bnb import LAMBDA_MAX, prove, search_domain

    p = problem("ur5")
    m = Models(p)
    spec = velocity_specs(m)[key]
    fam = VelocityFamily(spec)
    proof = prove(fam, p.q_min, p.q_max, LAMBDA_MAX, gap=1e-6, max_cells=1500)
    assert proof.status == "budget" and proof.bound >= proof.attained
    lo, hi, bound = proof.leaves
    rng = np.random.default_rng(11)
    q = rng.uniform(p.q_min, p.q_max, (2000, p.robot.dof))
    act = list(proof.joints)
    reduction = search_domain(fam, p.q_min, p.q_max)
    assert len(reduction.steps) == 3 and np.array_equal(reduction.lo, proof.domain[0])
    assert reduction.periods[-1] == np.pi  # ur5's q6: half a turn
    x = reduction.fold(q)[:, act]
    d_lo, d_hi = proof.domain
    assert np.all((x >= d_lo - 1e-12) & (x <= d_hi + 1e-12))
    x = np.clip(x, d_lo, d_hi)
    inside = np.all((lo[None] <= x[:, None]) & (x[:, None] <= hi[None]), axis=2)
    leaf = np.argmax(inside, axis=1)
    assert inside[np.arange(len(x)), leaf].all()
    basis = Basis(p.robot.model, p.robot.payload_joint, p.robot.payload_placement)
    dm = basis.bodies(q).dM.sum(axis=1)
    tensor = christoffel(dm) if key == CC_KEY else dm
    a = np.einsum("bijk,pk->bpij", tensor, m.velocity_vertices())
    norms = np.linalg.norm(a, ord=2, axis=(-1, -2)).max(axis=1)
    assert np.all(norms <= (bound[leaf] + proof.defect) * (1 + MIRROR_TOL))
    assert norms.max() <= proof.bound * (1 + MIRROR_TOL)
