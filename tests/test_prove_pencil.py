"""κ_relax's generalised eigenvalue per cell: against pinocchio at random points, tightness."""

from __future__ import annotations

import dataclasses
import functools
import pickle
import tempfile
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from rctcert.problem import resolve
from rctcert.prove import bnb
from rctcert.prove import intervals as iv
from rctcert.prove.bnb import LAMBDA_MAX, BranchAndBound
from rctcert.prove.lift import charged
from rctcert.prove.pencil import PencilFamily, PencilSpec, _estimates, _positive_eigenbasis
from rctcert.prove.targets import Models, with_payload
from rctcert.spec import load_spec

POINTS = 40  # random configurations per cell


@functools.cache
def setting(controller: str):
    text = Path("specs/ur5.toml").read_text()
    assert 'inertia = "nominal"' in text
    path = Path(tempfile.mkdtemp()) / f"ur5_{controller}.toml"
    path.write_text(text.replace('inertia = "nominal"', f'inertia = "{controller}"'))
    p = resolve(load_spec(path))
    models = Models(p)
    spec = PencilSpec.of("kappa relax", models.q, models.controller(), models.upper(),
                         models.revolute)
    return p, models, PencilFamily(spec)


def reference(p, models, controller: str, q: np.ndarray) -> float:
    """max over the payload corners of λ_max(M_c⁻¹ M_up) at q, from pinocchio's CRBA."""
    nominal = p.robot.model
    mc = pin.crba(nominal, nominal.createData(), q)
    mc = np.triu(mc) + np.triu(mc, 1).T
    if controller == "diagonal":
        mc = np.diag(np.diag(mc))
    low = np.linalg.cholesky(mc)
    out = -np.inf
    for c in models.positions:
        up = with_payload(p, models.m_plus, c)
        a = pin.crba(up, up.createData(), q)
        a = np.triu(a) + np.triu(a, 1).T
        k = np.linalg.solve(low, np.linalg.solve(low, a).T)
        out = max(out, float(np.linalg.eigvalsh(0.5 * (k + k.T))[-1]))
    return out


@pytest.mark.parametrize("controller", ["nominal", "diagonal"])
@pytest.mark.parametrize("radius", [0.5, 0.2, 0.05])
def test_cell_bounds_hold_at_random_points(controller: str, radius: float) -> None:
    p, models, fam = setting(controller)
    rng = np.random.default_rng(int(100 * radius))
    d = len(fam.active)
    centre = rng.uniform(-np.pi, np.pi, (24, d))
    b = fam(centre, np.full((24, d), radius), lower=False)
    assert np.isfinite(b.lam_max).sum() >= (6 if radius > 0.3 else 20)  # some certified
    for k in range(len(centre)):
        for _ in range(POINTS):
            q = np.zeros(p.robot.dof)
            q[list(fam.active)] = centre[k] + rng.uniform(-radius, radius, d)
            # pinocchio and the SX graph agree to ~1e-15 relative: the bound is not rounded
            # for their difference, hence the 1e-12
            assert reference(p, models, controller, q) <= b.lam_max[k] * (1 + 1e-12)
        assert b.centre_max[k] <= b.lam_max[k]


def test_small_cells_are_tight() -> None:
    """The vertex argument and the certification together lose ~1 % at 0.1 rad on ur5."""
    _, _, fam = setting("nominal")
    rng = np.random.default_rng(4)
    d = len(fam.active)
    for radius, within in ((0.1, 1.02), (0.02, 1.002)):
        b = fam(rng.uniform(-np.pi, np.pi, (40, d)), np.full((40, d), radius), lower=False)
        assert np.median(b.lam_max / b.centre_max) <= within, radius


def test_a_singular_denominator_certifies_nothing() -> None:
    """B = a unit payload's M has rank 3 on six joints: no t makes tB − A ⪰ 0."""
    p, models, _ = setting("nominal")
    spec = PencilSpec.of("singular", models.q, models.payload_unit(), [models.nominal],
                         models.revolute)
    fam = PencilFamily(spec)
    d = len(fam.active)
    b = fam(np.zeros((3, d)) + 0.3, np.full((3, d), 0.05), lower=False)
    assert np.all(np.isposinf(b.lam_max))


def test_the_eigenbasis_test_is_sound_and_sees_near_singular_directions() -> None:
    """Random PSD matrices with one near-null direction, and radii around it."""
    rng = np.random.default_rng(9)
    n, m = 6, 400
    q, _ = np.linalg.qr(rng.normal(size=(m, n, n)))
    ev = np.exp(rng.uniform(-4, 2, (m, n)))
    ev[:, 0] = rng.uniform(-1e-3, 1e-2, m)  # near-singular; some slightly indefinite
    mid = q @ (ev[..., None] * np.swapaxes(q, -1, -2))
    mid = 0.5 * (mid + np.swapaxes(mid, -1, -2))
    rad = np.abs(rng.normal(size=(m, n, n))) * 1e-4
    rad = 0.5 * (rad + np.swapaxes(rad, -1, -2))
    said = _positive_eigenbasis(mid, rad)
    joint = charged(mid, rad, 1.0, (0.75,)) >= 0
    assert said.sum() > joint.sum()  # it certifies more than the joint-coordinate charge
    for k in np.flatnonzero(said):  # and never a matrix that is not PSD
        for _ in range(20):
            e = rng.uniform(-1, 1, (n, n)) * rad[k]
            e = np.triu(e) + np.triu(e, 1).T
            assert np.linalg.eigvalsh(mid[k] + e)[0] >= -1e-13
        corner = mid[k] - np.sign(np.outer(q[k][:, 0], q[k][:, 0])) * rad[k]
        assert np.linalg.eigvalsh(corner)[0] >= -1e-13  # the worst sign pattern for v₀


def test_pickles_to_the_same_bounds() -> None:
    _, _, fam = setting("nominal")
    d = len(fam.active)
    c, r = np.full((4, d), 0.7), np.full((4, d), 0.1)
    back = pickle.loads(pickle.dumps(fam))
    assert np.array_equal(back(c, r).lam_max, fam(c, r).lam_max)


def test_a_floor_of_the_denominator_bounds_every_cell() -> None:
    """Wide cells, where M_c is not certified ≻ 0 at the vertices, take max λ_max(A)/floor.

    ur5's σ_c is proven ≥ 0.01507 over its region (the σ_c search, 600 s) and attained
    0.01583; 0.015 is below both, so the floor is sound here.
    """
    p, models, _ = setting("nominal")
    spec = dataclasses.replace(PencilSpec.of("kappa relax", models.q, models.controller(),
                                             models.upper(), models.revolute), floor=0.015)
    fam, plain = PencilFamily(spec), setting("nominal")[2]
    rng = np.random.default_rng(21)
    d = len(fam.active)
    centre, radius = rng.uniform(-np.pi, np.pi, (12, d)), np.full((12, d), 0.9)
    floored, bare = fam(centre, radius).lam_max, plain(centre, radius).lam_max
    assert np.isinf(bare).sum() >= 6 and np.isfinite(floored).all()
    assert np.all(floored <= bare)
    for k in range(len(centre)):
        for _ in range(POINTS):
            q = np.zeros(p.robot.dof)
            q[list(fam.active)] = centre[k] + rng.uniform(-0.9, 0.9, d)
            assert reference(p, models, "nominal", q) <= floored[k] * (1 + 1e-12)
    assert spec.fingerprint() != plain.spec.fingerprint()


def test_the_first_estimates_are_exact_at_the_top_combinations_and_low_elsewhere() -> None:
    """The Rayleigh quotients that stand in for t_v are below it (then the certification
    of the first t fails and the cell is redone exactly, never proven on a guess)."""
    _, _, fam = setting("nominal")
    rng = np.random.default_rng(5)
    d = len(fam.active)
    centre, radius = rng.uniform(-np.pi, np.pi, (16, d)), np.full((16, d), 0.15)
    opts = fam._bounders[0].options(centre, radius)
    b_mid, b_rad = iv.mid_rad(*fam._bounders[0].matrices(opts, centre, radius))
    a_mid, a_rad = iv.mid_rad(*fam._bounders[1].matrices(opts, centre, radius))
    exact, _ = _estimates(b_mid, b_rad, a_mid, a_rad, top=None)
    quick, _ = _estimates(b_mid, b_rad, a_mid, a_rad, top=8)
    assert np.all(quick <= exact * (1 + 1e-12))
    assert (np.isclose(quick, exact, rtol=1e-12, atol=0).sum(axis=1) >= 8).all()
    # the largest is among the top 8 in most cells (13 of 16 here); a miss costs a redo
    found = np.isclose(quick.max(axis=1), exact.max(axis=1), rtol=1e-12, atol=0)
    assert found.sum() >= 10


def test_with_armature_the_difference_bound_holds_and_beats_the_ratio(monkeypatch) -> None:
    """ur5 with armature: σ_c ≥ the structural floor 0.05, so a loose cell also gets
    1 + λ_max(A − B)⁺/floor. Against pinocchio at random points, never above the bound
    without it, and below it on the worst cell (0.5 rad cells)."""
    import rctcert.prove.pencil as pencil
    from rctcert.prove.model import structural_floor
    text = Path("specs/ur5.toml").read_text()
    path = Path(tempfile.mkdtemp()) / "ur5_armature.toml"
    path.write_text(text.replace('\nrobot = "ur5"\n',
                                 '\nrobot = "ur5"\narmature = [0.3, 0.3, 0.2, 0.1, 0.1, 0.05]\n'))
    p = resolve(load_spec(path))
    floor = structural_floor(p.robot.model)
    assert 0.0499 < floor < 0.05
    models = Models(p)
    spec = dataclasses.replace(PencilSpec.of("kappa relax", models.q, models.controller(),
                                             models.upper(), models.revolute), floor=floor)
    fam = PencilFamily(spec)
    rng = np.random.default_rng(22)
    d = len(fam.active)
    centre, radius = rng.uniform(-np.pi, np.pi, (16, d)), np.full((16, d), 0.5)
    bound = fam(centre, radius).lam_max
    monkeypatch.setattr(pencil, "_difference_bound",
                        lambda den, num, f: np.full(den[0].shape[0], np.inf))
    without = fam(centre, radius).lam_max
    assert np.isfinite(bound).all() and np.all(bound <= without)
    assert bound.max() < 0.8 * without.max(), (bound.max(), without.max())
    for k in range(len(centre)):
        for _ in range(POINTS):
            q = np.zeros(p.robot.dof)
            q[list(fam.active)] = centre[k] + rng.uniform(-0.5, 0.5, d)
            assert reference(p, models, "nominal", q) <= bound[k] * (1 + 1e-12)


def test_a_probed_search_tiles_its_box_and_its_leaves_hold(monkeypatch) -> None:
    """The pencil asks the search to probe its widest joint (rctcert.prove.bnb.PROBE).

    On a ur5 box of ±0.6 rad, 1 500 cells: probes were evaluated (counted beyond the
    1 + 2·splits of the kept children) and some won (the partition is not the one without
    probing), the leaves tile the box, and pinocchio's κ at random points of a leaf never
    exceeds its bound.
    """
    p, models, _ = setting("nominal")
    spec = dataclasses.replace(PencilSpec.of("kappa relax", models.q, models.controller(),
                                             models.upper(), models.revolute), floor=0.015)
    fam = PencilFamily(spec)
    assert fam.probe
    centre = np.array([0.0, -1.9, 1.9, -0.5, 1.0, 0.4])

    def search():
        run = BranchAndBound(fam, centre - 0.6, centre + 0.6, LAMBDA_MAX, gap=1e-6, batch=64)
        run.run(max_cells=1500)
        return run.result()

    proof = search()
    monkeypatch.setattr(bnb, "PROBE", False)
    plain = search()
    lo, hi, bounds = proof.leaves
    d_lo, d_hi = proof.domain
    assert proof.cells > 1 + 2 * (len(bounds) - 1)
    assert plain.cells == 1 + 2 * (len(plain.leaves[2]) - 1)
    assert lo.shape != plain.leaves[0].shape or not np.array_equal(lo, plain.leaves[0])
    assert np.all((lo >= d_lo) & (hi <= d_hi))
    assert np.prod(hi - lo, axis=1).sum() == pytest.approx(np.prod(d_hi - d_lo), rel=1e-12)
    assert bounds.max() == proof.bound >= proof.attained
    rng = np.random.default_rng(23)
    for k in rng.choice(len(bounds), 60, replace=False):
        q = np.zeros(p.robot.dof)
        q[list(proof.joints)] = rng.uniform(lo[k], hi[k])
        assert reference(p, models, "nominal", q) <= bounds[k] * (1 + 1e-12)
