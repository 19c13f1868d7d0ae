"""Closed-loop runs: the real robot's model, the controller's, the scenarios and the traces.

References: with a perfect model (no mass error, payload, friction or disturbance) the
closed loop is exactly ë + k_v ė + μ k_v e = 0 per joint (eq. 7), whose solution is a closed
form; the perturbed pinocchio model against the mirror's ``Σ s_k M_k + m_p M_p(c)``; the
controller model against the bound engine's; pinocchio's Coriolis matrix against the
Christoffel symbols of the mirror.
"""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from rctcert.bounds.engine import BoundEngine
from rctcert.checks.models import (
    ControllerModel,
    Dynamics,
    Realisation,
    draw_realisation,
    inertial_bodies,
    real_model,
)
from rctcert.checks.plot import plot_trace
from rctcert.checks.scenarios import ScenarioConfig, draw_scenario
from rctcert.checks.simulate import run_scenario
from rctcert.dynamics.symbolic import Basis, christoffel
from rctcert.problem import Problem, resolve
from rctcert.spec import load_spec, parse_spec

TIGHT = ScenarioConfig(rtol=1e-10, atol=1e-12, samples=301)


def planar_spec(**uncertainty: object) -> Problem:
    u = {"mass_scale": 0.1, "payload_mass": [0.0, 0.5], "payload_frame": "tool0",
         "payload_offset": 0.05, "viscous_friction": 0.1, "coulomb_friction": 0.2,
         "disturbance": 0.5}
    u.update(uncertainty)
    data = {"robot": "planar_2link", "region": {"qdot_max": [1.0, 1.5]},
            "trajectory": {"qddot_max": [2.0, 2.0]}, "uncertainty": u,
            "controller": {"mu": 2.0, "ultimate_bound": 0.2}, "sampling": {"samples": 64}}
    return resolve(parse_spec(data, source="<dict>", base_dir=Path(".")))


@pytest.fixture(scope="module")
def problem() -> Problem:
    return planar_spec()


@pytest.fixture(scope="module")
def perfect() -> Problem:
    return planar_spec(mass_scale=0.0, payload_mass=[0.0, 0.0], payload_offset=0.0,
                       viscous_friction=0.0, coulomb_friction=0.0, disturbance=0.0)


def test_real_model_matches_the_mirror(problem: Problem) -> None:
    robot = problem.robot
    basis = Basis(robot.model, robot.payload_joint, robot.payload_placement)
    assert inertial_bodies(robot.model) == basis.body_joints
    rng = np.random.default_rng(0)
    for _ in range(3):
        real = draw_realisation(problem, rng, "interior")
        dyn = Dynamics(real_model(problem, real))
        q = rng.uniform(problem.q_min, problem.q_max)
        v = rng.uniform(-1, 1, size=2)
        bt = basis.bodies(q[None])
        pt = basis.payload(q[None], real.payload_offset)
        m = np.einsum("k,kij->ij", real.scales, bt.M[0]) + real.payload_mass * pt.M[0, 0]
        dm = np.einsum("k,kijl->ijl", real.scales, bt.dM[0]) + real.payload_mass * pt.dM[0, 0]
        g = bt.g[0].T @ real.scales + real.payload_mass * pt.g[0, 0]
        np.testing.assert_allclose(dyn.mass(q), m, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(dyn.coriolis(q, v), christoffel(dm) @ v, atol=1e-11)
        np.testing.assert_allclose(dyn.gravity(q), g, atol=1e-11)


@pytest.mark.parametrize("inertia,coriolis,gravity", [
    ("nominal", "nominal", "nominal"), ("diagonal", "nominal", "none"),
    ("constant", "none", "nominal")])
def test_controller_model_matches_the_engine(inertia: str, coriolis: str, gravity: str) -> None:
    data = {"robot": "planar_2link", "region": {"qdot_max": [1.0, 1.5]},
            "trajectory": {"qddot_max": 2.0},
            "controller": {"inertia": inertia, "coriolis": coriolis, "gravity": gravity},
            "sampling": {"samples": 8}}
    p = resolve(parse_spec(data, source="<dict>", base_dir=Path(".")))
    basis = Basis(p.robot.model, p.robot.payload_joint, p.robot.payload_placement)
    engine = BoundEngine(p, basis)
    ctrl = ControllerModel(p)
    rng = np.random.default_rng(1)
    qs = rng.uniform(p.q_min, p.q_max, size=(4, 2))
    v = rng.uniform(-1, 1, size=2)
    bt = basis.bodies(qs)
    mc, _, gamma, gc = engine.controller.batch(bt.M.sum(1), bt.dM.sum(1), bt.g.sum(1))
    for i, q in enumerate(qs):
        np.testing.assert_allclose(ctrl.mass(q), mc[i], atol=1e-12)
        np.testing.assert_allclose(ctrl.coriolis(q, v), gamma[i] @ v, atol=1e-11)
        np.testing.assert_allclose(ctrl.gravity(q), gc[i], atol=1e-11)


def test_perfect_model_follows_the_linear_closed_loop(perfect: Problem) -> None:
    kv, mu = 50.0, 2.0
    tr = run_scenario(perfect, kv, mu, alpha=20.0, seed=3, duration=3.0, config=TIGHT)
    assert tr.checks["integrator"] == "ok"
    disc = np.sqrt(kv * kv - 4 * mu * kv)
    r1, r2 = 0.5 * (-kv + disc), 0.5 * (-kv - disc)
    e0, ed0 = tr.e[0], tr.edot[0]
    c2 = (ed0 - r1 * e0) / (r2 - r1)
    c1 = e0 - c2
    exact = c1 * np.exp(r1 * tr.t[:, None]) + c2 * np.exp(r2 * tr.t[:, None])
    # The integrator works on q (~1 rad) at rtol 1e-10, and its global error may grow to
    # ~10× the local tolerance over the run: e = q_d − q is then good to ~1e-9 rad. Any
    # mismatch between the robot and the controller's model shows up at ~1e-4 or more.
    np.testing.assert_allclose(tr.e, exact, rtol=0, atol=1e-7 * np.abs(e0).max())
    # L stays scalar and follows l̇ = μk + l² − k l: in the ball, tending to the small root.
    lam1 = 0.5 * (kv - disc)
    assert tr.L_ratio[-1] == pytest.approx((lam1 - mu) / mu, rel=1e-6)
    assert tr.checks["riccati_ok"] and tr.checks["cor2_ok"]


def test_replay_gives_identical_traces(problem: Problem) -> None:
    a = run_scenario(problem, 300.0, 2.0, 18.0, seed=5)
    b = run_scenario(problem, 300.0, 2.0, 18.0, seed=5)
    for name, arr in a.arrays().items():
        assert np.array_equal(arr, getattr(b, name), equal_nan=True), name
    assert a.checks == b.checks
    c = run_scenario(problem, 300.0, 2.0, 18.0, seed=6)
    assert not np.array_equal(a.e, c.e)


def test_scenarios_respect_their_sets(problem: Problem) -> None:
    config = ScenarioConfig()
    t = np.linspace(0, 60, 6001)
    u = problem.spec.uncertainty
    for seed in range(6):
        sc = draw_scenario(problem, seed, config)
        assert sc.real.kind == ("vertex", "interior")[seed % 2]
        r = sc.real
        assert np.all(np.abs(r.scales - 1) <= u.mass_scale + 1e-15)
        assert u.payload_mass[0] <= r.payload_mass <= u.payload_mass[1]
        assert np.all(np.abs(r.payload_offset) <= u.payload_offset + 1e-15)
        assert np.all(r.viscous <= problem.viscous) and np.all(r.coulomb <= problem.coulomb)
        qd, qdd, qddd = (np.array(x) for x in zip(*(sc.trajectory(ti) for ti in t),
                                                   strict=True))
        margin = 2 * config.error0
        assert np.all(qd >= problem.q_min + margin - 1e-12)
        assert np.all(qd <= problem.q_max - margin + 1e-12)
        assert np.all(np.abs(qdd) <= config.fill * problem.qd_dot_max + 1e-12)
        assert np.all(np.abs(qddd) <= config.fill * problem.qd_ddot_max + 1e-12)
        d = np.array([sc.disturbance(ti)[0] for ti in t])
        assert np.all(np.linalg.norm(d, axis=1) <= u.disturbance + 1e-12)
        assert np.all(np.abs(sc.e0) <= config.error0)
        assert np.all(np.abs(sc.edot0) <= config.error_rate0)


def test_realisation_vertices_are_vertices(problem: Problem) -> None:
    r = draw_realisation(problem, np.random.default_rng(0), "vertex")
    assert np.all(np.isin(np.round(r.scales, 12), [0.9, 1.1]))
    assert r.payload_mass in (0.0, 0.5)
    assert np.all(np.abs(r.payload_offset) == 0.05)
    assert isinstance(r, Realisation)


def test_low_gain_run_fails_its_checks(problem: Problem) -> None:
    """A check that cannot fail is a defect: at k_v = 5 1/s the run must fail."""
    tr = run_scenario(problem, 5.0, 2.0, 18.0, seed=0)
    assert not tr.passed
    assert not (tr.checks["riccati_ok"] and tr.checks["s_ok"])


def test_trace_files(problem: Problem, tmp_path: Path) -> None:
    tr = run_scenario(problem, 300.0, 2.0, 18.0, seed=1, duration=1.0)
    npz = np.load(tr.save_npz(tmp_path / "run.npz"))
    np.testing.assert_array_equal(npz["e"], tr.e)
    assert json.loads(str(npz["meta"]))["scenario"]["seed"] == 1
    csv_path = tr.save_csv(tmp_path / "run.csv")
    lines = csv_path.read_text().splitlines()
    assert lines[0].split(",")[:4] == ["t", "q_0", "q_1", "qdot_0"]
    assert len(lines) == len(tr.t) + 1
    assert float(lines[5].split(",")[0]) == tr.t[4]
    svg = plot_trace(tr, tmp_path / "run.svg", problem.joint_names)
    root = ET.parse(svg).getroot()
    assert root.tag.endswith("svg")
    assert len(root.findall("{http://www.w3.org/2000/svg}polyline")) == 2 + 3


def test_shipped_spec_scenario_runs(specs_dir: Path) -> None:
    p = resolve(load_spec(specs_dir / "planar_2link.toml"))
    tr = run_scenario(p, 3e4, 2.0, 18.08, seed=0)
    assert tr.passed, tr.checks
