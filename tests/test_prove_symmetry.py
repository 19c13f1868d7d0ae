"""Symmetries of the searched functions (rctcert.prove.symmetry), against references.

The claims: a map T with ``A(Tq) = S A(q) S + E(q)``, ``|E| ≤ Δ`` at every q; the
fundamental domain reaches every configuration of the box through the maps; the bounds
over the domain plus the defect hold over the box. The references: pinocchio's CRBA (a
second code path for M), a brute-force numerical search over every candidate map, exact
trigonometric identities of synthetic functions, and the world-frame velocity matrices.
"""

from __future__ import annotations

import itertools

import casadi as ca
import numpy as np
import pytest
from prove_support import loaded, pinocchio_eigs, pinocchio_m

from rctcert.problem import resolve
from rctcert.prove.bnb import LAMBDA_MAX, LAMBDA_MIN, as_family, prove, search_domain
from rctcert.prove.ctargets import CC_KEY, DC_KEY, MCDOT_KEY, velocity_specs
from rctcert.prove.lift import features, lift_function
from rctcert.prove.symmetry import (
    ACTIONS,
    FEATURE_SIGNS,
    Symmetry,
    coefficients,
    member_symmetries,
    reduce,
)
from rctcert.prove.targets import Models
from rctcert.prove.velocity import VelocityFamily
from rctcert.spec import load_spec

EVAL_TOL = 1e-10
"""What pinocchio's M may differ from the graph's by, on top of a proven Δ (kg·m²): up
to 6e-12 on ur5 (the placements' rotations are rounded differently; the graph's own
float value agrees with the coefficients to 1e-15)."""


def test_feature_signs_are_what_the_maps_do_to_the_features() -> None:
    rng = np.random.default_rng(0)
    q = rng.uniform(-7, 7, (100, 1))
    for action in ACTIONS:
        t = Symmetry((action,), 0.0).apply(q)
        assert np.allclose(features(t), features(q) * np.array(FEATURE_SIGNS[action]),
                           atol=1e-12, rtol=0), action


def test_coefficients_rebuild_pinocchios_mass_matrix() -> None:
    """Σ_α c_α Π u = M(q) at random q (pinocchio), within the enclosures' radii."""
    robot, mm, lo, hi = loaded("ur5")
    lift = lift_function(mm.function())
    assert lift is not None
    joints = mm.active
    c_lo, c_hi = coefficients(lift.function, joints)
    mid, rad = 0.5 * (c_lo + c_hi), 0.5 * (c_hi - c_lo)
    assert np.all(c_lo <= c_hi)
    rng = np.random.default_rng(1)
    qs = rng.uniform(lo, hi, (200, robot.dof))
    want = pinocchio_m(robot, qs)
    spread = rad.reshape(-1, robot.dof, robot.dof).sum(axis=0)
    for q, m in zip(qs, want, strict=True):
        got, width = mid, spread
        for j in joints:
            w = np.array([1.0, np.cos(q[j]), np.sin(q[j]), np.cos(2 * q[j]), np.sin(2 * q[j])])
            got = np.tensordot(w, got, axes=(0, 0))
        assert np.all(np.abs(got - m) <= width + EVAL_TOL), np.abs(got - m).max()


def _brute_force_maps(robot, joints: tuple[int, ...], qs: np.ndarray) -> set[tuple[str, ...]]:
    """Every map of the joints (4^d − 1) with M(Tq) = S M(q) S numerically, some S."""
    base = pinocchio_m(robot, qs)
    out = set()
    for combo in itertools.product(ACTIONS, repeat=len(joints)):
        if all(a == "id" for a in combo):
            continue
        actions = ["id"] * robot.dof
        for j, a in zip(joints, combo, strict=True):
            actions[j] = a
        moved = pinocchio_m(robot, Symmetry(tuple(actions), 0.0).apply(qs))
        s = np.sign(moved[0, 0] * base[0, 0])  # S_1 S_k from the first row, S_1 = 1
        s[s == 0] = 1.0
        if np.abs(moved - s[:, None] * base * s[None, :]).max() < 1e-9:
            out.add(tuple(actions))
    return out


def test_ur5_maps_are_the_brute_force_ones_and_hold_within_their_defect() -> None:
    robot, mm, lo, hi = loaded("ur5")
    info = member_symmetries(mm.function(), mm.revolute)
    assert info.reached == mm.active == (1, 2, 3, 4, 5)
    rng = np.random.default_rng(2)
    found = {m.actions for m in info.maps}
    assert found == _brute_force_maps(robot, mm.active, rng.uniform(lo, hi, (4, robot.dof)))
    assert len(found) == 15  # with the identity a group of 16
    qs = rng.uniform(lo, hi, (300, robot.dof))
    base = pinocchio_m(robot, qs)
    for m in info.maps:
        s = np.array(m.signs)
        moved = pinocchio_m(robot, Symmetry(m.actions, 0.0).apply(qs))
        err = np.abs(moved - s[:, None] * base * s[None, :])
        assert np.all(err <= m.delta + EVAL_TOL), m.actions
        assert float(np.max(m.delta)) < 1e-9  # the enclosures' widths, not a real defect


@pytest.mark.parametrize("eps", [1e-14, 1e-3])
def test_a_small_asymmetry_is_paid_and_a_large_one_breaks_the_map(eps: float) -> None:
    """A(q) = diag(2 + cos 2q + ε sin q, 1): π − q is exact; −q and q + π change A by
    2ε|sin q|. At ε = 1e-14 they are maps with a defect of at least 2ε; at 1e-3 not."""
    q = ca.SX.sym("q", 1)
    a = ca.diag(ca.vertcat(2 + ca.cos(2 * q[0]) + eps * ca.sin(q[0]), 1.0))
    fn = ca.Function("asym", [q], [a])
    maps = {m.actions: m for m in member_symmetries(fn, (True,)).maps}
    assert ("refl",) in maps and not np.any(maps[("refl",)].delta)
    if eps > 1e-6:
        assert set(maps) == {("refl",)}
        return
    assert set(maps) == {("neg",), ("shift",), ("refl",)}
    grid = np.linspace(-np.pi, np.pi, 2001)[:, None]
    f = ca.Function("f", [q], [a[0, 0]]).map(len(grid))
    for action in ("neg", "shift"):
        moved = Symmetry((action,), 0.0).apply(grid)
        true = np.abs(np.asarray(f(moved.T)) - np.asarray(f(grid.T))).max()
        assert maps[(action,)].delta[0, 0] >= true >= 1.9 * eps


def test_one_joint_quartered_by_its_symmetry_group() -> None:
    """cos 2q alone: −q, q + π, π − q all hold; a full turn folds to a quarter of it."""
    q = ca.SX.sym("q", 1)
    fn = ca.Function("c2", [q], [ca.reshape(ca.vertcat(3 + ca.cos(2 * q[0])), 1, 1)])
    maps = member_symmetries(fn, (True,)).maps
    syms = [Symmetry(m.actions, 0.0) for m in maps]
    red = reduce(syms, (0,), np.array([-np.pi]), np.array([np.pi]), [2])
    assert len(red.steps) == 2 and red.hi[0] - red.lo[0] == pytest.approx(np.pi / 2, abs=1e-12)
    rng = np.random.default_rng(3)
    x = rng.uniform(-20, 20, (5000, 1))
    y = red.fold(x)
    assert np.all((y >= red.lo - 1e-12) & (y <= red.hi + 1e-12))
    assert np.allclose(np.cos(2 * y), np.cos(2 * x), atol=1e-9)


def test_ur5_domain_reaches_every_configuration_with_the_same_spectrum() -> None:
    """σ's search box on ur5: 8× smaller than the half-turn box; 5 000 configurations over
    the whole region fold into it with pinocchio's eigenvalues unchanged."""
    robot, mm, lo, hi = loaded("ur5")
    fam = as_family(mm)
    red = search_domain(fam, lo, hi)
    plain = search_domain(fam, lo, hi, symmetries=False)
    ratio = np.prod(red.hi - red.lo) / np.prod(plain.hi - plain.lo)
    assert ratio == pytest.approx(1 / 8, rel=1e-12)
    assert 0 < red.defect < 1e-8
    rng = np.random.default_rng(4)
    qs = rng.uniform(lo, hi, (5000, robot.dof))
    folded = red.fold(qs)
    x = folded[:, list(fam.active)]
    assert np.all((x >= red.lo - 1e-12) & (x <= red.hi + 1e-12))
    assert np.allclose(pinocchio_eigs(robot, folded), pinocchio_eigs(robot, qs), atol=1e-10,
                       rtol=0)


@pytest.mark.parametrize("quantity", [LAMBDA_MAX, LAMBDA_MIN])
def test_ur5_bound_over_the_domain_holds_over_the_whole_region(quantity: str) -> None:
    """A budget-limited proof over the reduced box is on the safe side of 10⁴ pinocchio
    samples of the whole region (not folded)."""
    robot, mm, lo, hi = loaded("ur5")
    p = prove(mm, lo, hi, quantity, gap=1e-6, max_cells=1500)
    assert p.symmetry and p.status == "budget"
    ev = pinocchio_eigs(robot, np.random.default_rng(5).uniform(lo, hi, (10_000, robot.dof)))
    if quantity == LAMBDA_MAX:
        assert ev[:, -1].max() <= p.bound
    else:
        assert ev[:, 0].min() >= p.bound


@pytest.fixture(scope="module")
def ur5_velocity() -> dict[str, VelocityFamily]:
    p = resolve(load_spec("specs/ur5.toml"))
    return {k: VelocityFamily(v) for k, v in velocity_specs(Models(p)).items()}


@pytest.mark.parametrize("key", [CC_KEY, MCDOT_KEY, DC_KEY])
def test_ur5_velocity_constants_are_unchanged_by_their_maps(
        key: str, ur5_velocity: dict[str, VelocityFamily]) -> None:
    """F(Tq) = F(q) (max over the velocity vertices, float) within the defect, per map."""
    fam = ur5_velocity[key]
    assert fam.symmetries
    _, _, lo, hi = loaded("ur5")
    qs = np.random.default_rng(6).uniform(lo, hi, (25, fam.n))
    for sym in fam.symmetries:
        for q in qs:
            a, b = fam.value(q), fam.value(sym.apply(q))
            assert abs(a - b) <= sym.defect + 1e-12 * abs(a), (sym.describe(), a, b)
    # ΔC's payload term has fewer maps than C_c's M_c
    assert len(ur5_velocity[DC_KEY].symmetries) < len(ur5_velocity[CC_KEY].symmetries) == 15


def _kappa(fam, q: np.ndarray) -> float:
    """max_k λ_max(B⁻¹ A_k) at q, floating point (scipy's generalised eigenvalues)."""
    import scipy.linalg

    b = np.asarray(fam.spec.denominator(q).full())
    return max(float(scipy.linalg.eigh(np.asarray(a(q).full()), b, eigvals_only=True)[-1])
               for a in fam.spec.numerators)


def test_ur5_kappa_relax_maps_need_the_floor_and_hold_within_their_widening() -> None:
    from rctcert.prove.families import build_family
    from rctcert.prove.proofset import RELAX_KEY, plan, with_floor

    p = resolve(load_spec("specs/ur5.toml"))
    search = plan(Models(p))[RELAX_KEY]
    assert build_family(search.specs).symmetries == ()  # no floor of λ_min(M_c): none
    _, _, lo, hi = loaded("ur5")
    sigma_c = pinocchio_eigs(loaded("ur5")[0], np.random.default_rng(7).uniform(
        lo, hi, (2000, 6)))[:, 0].min()
    fam = build_family(with_floor(search, 0.9 * sigma_c).specs)  # a floor below the inf
    assert len(fam.symmetries) == 7  # the payload corners keep a group of 8
    qs = np.random.default_rng(8).uniform(lo, hi, (20, fam.n))
    for sym in fam.symmetries:
        assert 0 < sym.relative < 1e-6 and 0 < sym.defect < 1e-6
        for q in qs:
            a, b = _kappa(fam, q), _kappa(fam, sym.apply(q))
            assert a <= sym.widen(b) * (1 + 1e-9) and b <= sym.widen(a) * (1 + 1e-9)
    proof = prove(fam, p.q_min, p.q_max, LAMBDA_MAX, gap=1e-6, max_cells=600)
    assert proof.symmetry and proof.defect > 0
    ks = [_kappa(fam, q) for q in np.random.default_rng(9).uniform(p.q_min, p.q_max, (2000, 6))]
    assert max(ks) <= proof.bound


def test_a_map_of_m_is_one_of_c_only_when_the_velocities_can_follow() -> None:
    """M = [[3 + cos q1, sin q2], [sin q2, 3 + cos q1 cos q2]] is even in q1 (S = I), so Ṁ's
    norm is too (v ↦ (−v1, v2)); C's needs P_j S_j equal on both joints, which fails, and
    C's norm does change at some q (so the rule is not merely conservative there)."""
    from rctcert.bounds.vertices import sign_patterns
    from rctcert.prove import coriolis as co
    from rctcert.prove.velocity import VelocitySpec

    q = ca.SX.sym("q", 2)
    m = ca.blockcat([[3 + ca.cos(q[0]), ca.sin(q[1])],
                     [ca.sin(q[1]), 3 + ca.cos(q[0]) * ca.cos(q[1])]])
    vertices = sign_patterns(2) * np.array([1.0, 2.0])
    fams = {kind: VelocityFamily(VelocitySpec.of(f"toy {kind}", kind, q, [m], [1.0], vertices,
                                                 (True, True)))
            for kind in (co.CORIOLIS, co.MDOT)}
    neg1 = ("neg", "id")
    assert neg1 in {s.actions for s in fams[co.MDOT].symmetries}
    assert neg1 not in {s.actions for s in fams[co.CORIOLIS].symmetries}
    qs = np.random.default_rng(10).uniform(-np.pi, np.pi, (50, 2))
    t = Symmetry(neg1, 0.0)
    mdot = [abs(fams[co.MDOT].value(x) - fams[co.MDOT].value(t.apply(x))) for x in qs]
    cor = [abs(fams[co.CORIOLIS].value(x) - fams[co.CORIOLIS].value(t.apply(x))) for x in qs]
    assert max(mdot) < 1e-12 and max(cor) > 1e-3


def _w_family(name: str, floor: float | None):
    """The ‖w‖ search's family of a shipped spec, with σ floored at ``floor`` (None: as
    planned, without a floor)."""
    from rctcert.prove.families import build_family
    from rctcert.prove.proofset import plan, with_floor
    from rctcert.prove.wtargets import W_KEY

    p = resolve(load_spec(f"specs/{name}.toml"))
    search = plan(Models(p))[W_KEY]
    return p, build_family((search if floor is None else with_floor(search, floor)).specs)


def test_ur5_w_maps_need_the_floor_hold_within_their_widening_and_are_pinocchios() -> None:
    """‖w‖'s maps: none without σ's floor; with it, the 7 of M's 15 that gravity, the
    payload, ΔC's velocities and the q̈_d and friction boxes keep (a group of 8: q2
    quartered). Each is a real symmetry of the robot: pinocchio's |M| and |g| are
    unchanged by it entrywise (M ↦ S M S, g ↦ ±S g); and W moves within its widening."""
    import pinocchio as pin

    p, bare = _w_family("ur5", None)
    assert bare.symmetries == ()
    robot, _, lo, hi = loaded("ur5")
    floor = 0.9 * pinocchio_eigs(robot, np.random.default_rng(11).uniform(
        lo, hi, (2000, 6)))[:, 0].min()  # below σ's inf: P is the nominal M
    _, fam = _w_family("ur5", floor)
    assert len(fam.symmetries) == 7
    data = robot.model.createData()
    qs = np.random.default_rng(12).uniform(p.q_min, p.q_max, (20, 6))
    for sym in fam.symmetries:
        assert 0 <= sym.relative < 1e-6 and 0 <= sym.defect < 1e-5
        for q in qs:
            t = sym.apply(q)
            g, gt = (np.array(pin.computeGeneralizedGravity(robot.model, data, x)) for x in (q, t))
            assert np.allclose(np.abs(gt), np.abs(g), atol=1e-9, rtol=0)
            assert np.allclose(np.abs(pinocchio_m(robot, t[None])),
                               np.abs(pinocchio_m(robot, q[None])), atol=EVAL_TOL, rtol=0)
            a, b = fam.value(q), fam.value(t)
            assert a <= sym.widen(b) * (1 + 1e-9) and b <= sym.widen(a) * (1 + 1e-9)
    # M's own terms (the split form's true-‖w‖ widening) keep the same maps, each
    # widened at least as much as W's alone (ε_M/((1 − x) f) ≥ 0 joins ρ).
    import dataclasses

    from rctcert.prove.wbound import WFamily
    assert fam.spec.mass and fam.upper
    older = WFamily(dataclasses.replace(fam.spec, mass=()))
    widen = {m.actions: m for m in older.symmetries}
    assert set(widen) == {m.actions for m in fam.symmetries}
    for m in fam.symmetries:
        assert m.relative >= widen[m.actions].relative and m.defect >= widen[m.actions].defect
    domain = search_domain(fam, p.q_min, p.q_max)
    assert domain.hi[0] - domain.lo[0] == pytest.approx(np.pi / 2)  # q2: a quarter turn
    proof = prove(fam, p.q_min, p.q_max, LAMBDA_MAX, gap=1e-6, max_cells=300)
    assert proof.symmetry and proof.defect > 0
    ws = [fam.value(q) for q in np.random.default_rng(13).uniform(p.q_min, p.q_max, (500, 6))]
    assert max(ws) <= proof.bound


def test_gravity_keeps_w_from_a_map_of_m() -> None:
    """planar_2link's M is even in q2 (a map of σ's search); its gravity is not, and W
    does change under q2 ↦ −q2 (so refusing the map is not merely conservative)."""
    from rctcert.prove.families import build_family
    from rctcert.prove.proofset import plan

    p, fam = _w_family("planar_2link", 0.01)
    m = build_family(plan(Models(p))["nominal_min"].specs)
    neg2 = ("id", "neg")
    assert neg2 in {s.actions for s in m.symmetries}
    assert fam.symmetries == ()
    t = Symmetry(neg2, 0.0)
    qs = np.random.default_rng(14).uniform(p.q_min, p.q_max, (50, 2))
    assert max(abs(fam.value(q) - fam.value(t.apply(q))) for q in qs) > 1.0
