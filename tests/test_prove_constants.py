"""Proven M-family constants of a Problem: closed-form truth, containment, artefact, workers."""

from __future__ import annotations

import dataclasses
import functools
import math
import types

import numpy as np
import pinocchio as pin
import pytest
from prove_support import planar_truth

from rctcert.problem import resolve
from rctcert.prove.artefact import recheck
from rctcert.prove.bnb import LAMBDA_MAX, LAMBDA_MIN, PROVEN, BranchAndBound
from rctcert.prove.constants import INF_WEIGHT, Budget, eta, need, prove_constants, schedule
from rctcert.prove.ctargets import CC_KEY, DC_KEY, MCDOT_KEY
from rctcert.prove.families import build_family
from rctcert.prove.proofset import ProofSet, ProofStatus, plan
from rctcert.prove.targets import Models, with_payload
from rctcert.spec import load_spec

GAP = 0.05
VELOCITY_KEYS = (CC_KEY, MCDOT_KEY, DC_KEY)
FLOAT_TOL = 1e-12


@functools.cache
def problem(name: str):
    return resolve(load_spec(f"specs/{name}.toml"))


@functools.cache
def planar_proof(workers: int = 1):
    return prove_constants(problem("planar_2link"), gap=GAP, workers=workers)


def test_planar_constants_against_closed_form() -> None:
    ps = planar_proof()
    truth = planar_truth(problem("planar_2link"))
    # the M family here; the velocity constants: tests/test_prove_velocity.py
    assert set(truth) <= set(ps.constants)
    for name, t in truth.items():
        c = ps.constants[name]
        assert c.status == ProofStatus.PROVEN, name
        if c.kind == "sup":
            assert c.bound >= t, name  # safe side of the truth (a dense sample of it)
            assert c.attained <= t * (1 + 1e-9), name
        else:
            assert c.bound <= t, name
            assert c.attained >= t * (1 - 1e-9), name
        if name != "kappa_life":  # a ratio of two bounds: sound, not within the target
            assert abs(c.bound - t) <= 1.01 * GAP * abs(t), (name, c.bound, t)
        e = c.entry()
        assert {"status", "bound", "attained", "gap", "cells", "seconds", "basis"} <= set(e)


def test_random_points_inside_leaves_never_beyond_the_leaf_bound() -> None:
    """10⁴ points per search, M from pinocchio (not the SX graph), for the models searched."""
    ps = planar_proof()
    p = problem("planar_2link")
    rng = np.random.default_rng(1)
    m_plus = ps.meta["m_plus"]
    for key, s in ps.searches.items():
        if key == "relax_max" or key in VELOCITY_KEYS:  # velocity: test_prove_velocity.py
            continue
        model = with_payload(p, m_plus, np.zeros(3)) if key == "upper_max" else p.robot.model
        data = model.createData()
        lo, hi, bound = s.proof.leaves
        pick = rng.integers(0, len(lo), 10_000)
        pts = lo[pick] + rng.uniform(size=(10_000, lo.shape[1])) * (hi[pick] - lo[pick])
        q = np.zeros((10_000, p.robot.dof))
        q[:, list(s.proof.joints)] = pts
        for qi, b in zip(q, bound[pick], strict=True):
            ev = np.linalg.eigvalsh(pin.crba(model, data, qi), UPLO="U")
            if s.quantity == LAMBDA_MAX:
                assert ev[-1] <= b * (1 + FLOAT_TOL)
            else:
                assert ev[0] >= b * (1 - FLOAT_TOL)


def test_budget_exhausted_ur5_is_still_sound() -> None:
    p = problem("ur5")
    ps = prove_constants(p, gap=1e-4, cells=3000, workers=1)
    x = p.spec.uncertainty.mass_scale
    up = with_payload(p, p.spec.uncertainty.payload_mass[1] / (1 + x), np.zeros(3))
    rng = np.random.default_rng(2)
    qs = rng.uniform(p.q_min, p.q_max, size=(2000, p.robot.dof))
    d_up, d_nom = up.createData(), p.robot.model.createData()
    ev_up = np.array([np.linalg.eigvalsh(pin.crba(up, d_up, q), UPLO="U") for q in qs])
    ev_nom = np.array([np.linalg.eigvalsh(pin.crba(p.robot.model, d_nom, q), UPLO="U")
                       for q in qs])
    c = ps.constants
    for name in ("M_max", "sigma", "sigma_c", "Mc_max"):
        assert c[name].status == ProofStatus.BUDGET
    assert c["M_max"].bound >= (1 + x) * ev_up[:, -1].max()
    assert c["Mc_max"].bound >= ev_nom[:, -1].max()
    assert c["sigma_c"].bound <= ev_nom[:, 0].min()
    assert c["sigma"].bound <= (1 - x) * ev_nom[:, 0].min()
    assert c["kappa_relax"].bound >= c["kappa_relax"].attained
    assert sum(s.proof.cells for s in ps.searches.values()) <= 3000 + 2 * 1024


def stub(quantity: str, upper: float, gap: float, seconds: float, cells: int,
         history=((0.0, 2.0, 1.0, 1), (1.0, 2.0, 1.0, 1))):
    sign = 1.0 if quantity == LAMBDA_MAX else -1.0
    run = types.SimpleNamespace(quantity=quantity, upper=upper, gap=gap, target=GAP,
                                seconds=seconds, cells=cells, sign=sign, ceiling=None,
                                history=[tuple(map(float, h)) for h in history])
    run.gap_of = functools.partial(BranchAndBound.gap_of, run)
    return run


def falling(gaps: list[float], seconds: list[float]) -> list[tuple]:
    """A sup's history whose gap is ``gaps[i]`` at own time ``seconds[i]`` (attained 1)."""
    pairs = enumerate(zip(seconds, gaps, strict=True))
    return [(t, 1.0 + g, 1.0, 100 * (i + 1)) for i, (t, g) in pairs]


def test_need_puts_an_unbounded_constant_first_then_one_about_to_finish() -> None:
    # an inf search stores the upper bound of −λ_min: upper ≥ 0 is a σ bound ≤ 0
    sigma_not_positive = stub(LAMBDA_MIN, 0.01, 3.0, 50.0, 9000)
    sup_unbounded = stub(LAMBDA_MAX, np.inf, np.inf, 1.0, 10)
    by = functools.partial(need, by_time=True)
    assert by(sigma_not_positive)[0] == by(sup_unbounded)[0] == 2
    assert by(sup_unbounded) > by(sigma_not_positive)  # the less served one
    # 0.5 → 0.1 over the last second of ten: at that rate the 5 % target is ~0.2 s away
    finishing = stub(LAMBDA_MAX, 1.1, 0.1, 10.0, 1000,
                     falling([1.0, 0.5, 0.1], [0.0, 9.0, 10.0]))
    slow = stub(LAMBDA_MAX, 1.1, 0.1, 10.0, 1000, falling([1.0, 0.12, 0.1], [0.0, 1.0, 10.0]))
    plateau = stub(LAMBDA_MAX, 1.5, 0.5, 2.0, 100, falling([0.5, 0.5], [1.0, 2.0]))
    served = stub(LAMBDA_MAX, 1.5, 0.5, 30.0, 100, falling([0.5, 0.5], [1.0, 30.0]))
    assert by(finishing)[0] == 1 and by(slow)[0] == 0  # slow: 23 s to go at its last rate
    assert by(sigma_not_positive) > by(finishing) > by(plateau) > by(served)
    rate = (math.log1p(0.5) - math.log1p(0.1)) / 1.0
    assert eta(finishing, by_time=True) == pytest.approx(
        (math.log1p(0.1) - math.log1p(GAP)) / rate, rel=1e-12)
    assert eta(plateau, by_time=True) == np.inf
    assert by(stub(LAMBDA_MIN, -0.01, 0.2, 1.0, 10))[0] == 0  # σ ≥ 0.01: bounded
    by_cells = need(served, by_time=False)  # in cells: 100 each
    assert by_cells == need(plateau, by_time=False)


@functools.cache
def planned(robot: str, key: str) -> tuple:
    p = problem(robot)
    s = plan(Models(p))[key]
    return build_family(s.specs), p.q_min, p.q_max, s.quantity


def run(key: str, gap: float = GAP, robot: str = "ur5") -> BranchAndBound:
    family, lo, hi, quantity = planned(robot, key)
    return BranchAndBound(family, lo, hi, quantity, gap=gap, batch=32)


def test_schedule_gives_every_slice_to_a_sigma_that_is_not_positive() -> None:
    runs = {"nominal_max": run("nominal_max"), "nominal_min": run("nominal_min")}
    seen = []
    schedule(runs, Budget(seconds=None, cells=1200), by_time=False,
              progress=lambda key, gap, done, total: seen.append((key, done, total)))
    assert runs["nominal_min"].upper >= 0  # still not positive after 1 200 cells of it
    assert runs["nominal_max"].cells == 1  # its root only
    assert {k for k, _, _ in seen} == {"nominal_min"} and seen[-1][2] == 1200
    assert 1200 <= runs["nominal_min"].cells + 1 < 1200 + 64


def test_schedule_gives_a_finished_share_to_the_open_search() -> None:
    easy = run("nominal_max", gap=0.02, robot="double_pendulum")  # one joint: quick
    hard = run("upper_max", gap=1e-4)
    schedule({"easy": easy, "hard": hard}, Budget(seconds=None, cells=1500), by_time=False)
    assert easy.status == PROVEN and not easy.open and hard.open
    assert easy.cells + hard.cells >= 1500 and hard.cells > 1500 - easy.cells - 64
    assert hard.cells > 2 * easy.cells  # it had the larger gap all along


def test_schedule_can_release_a_finished_share_to_the_next_stages() -> None:
    """With ``release`` the open search keeps its own share (half of 1 500 cells) and
    the stage ends: what the finished one did not use is left to the stages after."""
    easy = run("nominal_max", gap=0.02, robot="double_pendulum")
    hard = run("upper_max", gap=1e-4)
    schedule({"easy": easy, "hard": hard}, Budget(seconds=None, cells=1500), by_time=False,
             release=True)
    assert easy.status == PROVEN and hard.open and easy.cells < 750
    assert 750 <= hard.cells < 750 + 64


def test_schedule_serves_in_proportion_to_the_weights() -> None:
    """Two open searches on their plateaus: the one of weight 2 gets twice the cells
    (within a slice: 2·batch cells), and an inf search has that weight in a proof."""
    a, b = run("coriolis_max"), run("mcdot_max")
    schedule({"a": a, "b": b}, Budget(seconds=None, cells=3000), by_time=False,
             weights={"a": 2.0})
    assert a.open and b.open
    assert abs(a.cells - 2 * b.cells) <= 2 * 64 + 2
    assert need(a, by_time=False, weight=2.0)[1] == -a.cells / 2.0
    assert INF_WEIGHT > 1.0


def same(a: ProofSet, b: ProofSet) -> None:
    assert a.searches.keys() == b.searches.keys()
    for k in a.searches:
        pa, pb = a.searches[k].proof, b.searches[k].proof
        assert pa.bound == pb.bound and pa.cells == pb.cells, k
        for x, y in zip(pa.leaves, pb.leaves, strict=True):
            assert np.array_equal(x, y), k
    for k in a.constants:
        assert a.constants[k].bound == b.constants[k].bound, k


def test_worker_count_does_not_change_the_proof() -> None:
    p = problem("double_pendulum")
    one = prove_constants(p, gap=0.01, cells=6000, workers=1)
    two = prove_constants(p, gap=0.01, cells=6000, workers=2)
    same(one, two)


def test_dask_local_cluster_gives_the_local_proof() -> None:
    distributed = pytest.importorskip("distributed")
    p = problem("planar_2link")
    with distributed.LocalCluster(n_workers=2, processes=False, dashboard_address=None) as lc, \
            distributed.Client(lc) as client:
        remote = prove_constants(p, gap=GAP, scheduler=client)
    same(planar_proof(), remote)


def test_artefact_round_trip_and_tampering(tmp_path) -> None:
    p = problem("planar_2link")
    ps = planar_proof()
    path = tmp_path / "proof.npz"
    sha = ps.write(path)
    back = ProofSet.read(path, sha256=sha)
    assert recheck(back, p) == []
    with pytest.raises(ValueError, match="SHA-256"):
        ProofSet.read(path, sha256="0" * 64)

    key = "nominal_min"
    s = back.searches[key]
    lo, hi, b = s.proof.leaves

    def with_leaves(lo2, hi2, b2, **proof_over):
        proof = dataclasses.replace(s.proof, leaves=(lo2, hi2, b2), **proof_over)
        return dataclasses.replace(back, searches={**back.searches,
                                                   key: dataclasses.replace(s, proof=proof)})

    tampered = b.copy()
    tampered[3] += 0.01  # a leaf bound raised above what the leaf proves (inf search)
    msgs = recheck(with_leaves(lo, hi, tampered), p)
    assert any("leaf 3" in m and key in m for m in msgs), msgs
    msgs = recheck(with_leaves(lo[1:], hi[1:], b[1:]), p)
    assert any("tile" in m and key in m for m in msgs), msgs
    msgs = recheck(with_leaves(lo, hi, b, bound=s.proof.bound + 0.01), p)
    assert any("beyond the proven" in m and key in m for m in msgs), msgs
    c = back.constants["sigma"]
    altered = dataclasses.replace(back, constants={
        **back.constants, "sigma": dataclasses.replace(c, bound=c.bound * 1.01)})
    msgs = recheck(altered, p)
    assert any("constant sigma" in m for m in msgs), msgs
    # a different problem (another mass scale) is not what was proven
    spec = tmp_path / "other.toml"
    spec.write_text(open("specs/planar_2link.toml").read().replace("mass_scale = 0.1",
                                                                   "mass_scale = 0.2"))
    other = resolve(load_spec(spec))
    assert any("mass_scale" in m for m in recheck(back, other))
