"""Adversarial scenarios (issue 12): the runs that give k_empirical pass through the worst states.

The scenario of each witness must really simulate the witness's robot (its parameter
vertex in pinocchio's model, compared with the bound engine's own ``Σ s_k M_k + m_p M_p``),
pass through the witness configuration with velocity and acceleration inside the
trajectory box, carry a disturbance of norm d̄, and be at least as bad at that state as the
random scenarios' robots; and the engine's sound bounds must lie above what it reaches.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from rctcert.bounds.engine import BoundEngine
from rctcert.checks.adversarial import (
    ADVERSARIAL,
    _Search,
    adversarial_scenarios,
    fractions,
    frequency,
)
from rctcert.checks.models import Dynamics, inertial_bodies, real_model
from rctcert.checks.run import run_checks
from rctcert.checks.scenarios import ScenarioConfig, draw_scenario
from rctcert.checks.simulate import run_scenario
from rctcert.dynamics.symbolic import Basis
from rctcert.problem import Problem, resolve
from rctcert.samples import sample_region
from rctcert.spec import load_spec

NAMES = ("planar_2link", "ur5")


def _setup(specs_dir, name: str) -> tuple[Problem, BoundEngine, dict]:
    p = resolve(load_spec(specs_dir / f"{name}.toml"))
    r = p.robot
    engine = BoundEngine(p, Basis(r.model, r.payload_joint, r.payload_placement))
    qs = sample_region(p.q_min, p.q_max, 64, seed=0)
    return p, engine, engine.run(qs, workers=1)


@pytest.fixture(scope="module", params=NAMES)
def case(request, specs_dir):
    p, engine, bounds = _setup(specs_dir, request.param)
    return p, engine, bounds, adversarial_scenarios(p, bounds)


def test_one_scenario_per_witness_through_its_configuration(case) -> None:
    p, _, bounds, adv = case
    assert sorted(adv) == sorted(ADVERSARIAL)
    config = ScenarioConfig()
    for ident, sc in adv.items():
        name = ADVERSARIAL[ident]
        q_star = bounds[name].at.configuration(p.joint_names)
        lo, hi = p.q_min + 2 * config.error0, p.q_max - 2 * config.error0
        q_expect = np.clip(q_star, lo, hi)
        qd, qd_dot, qd_ddot = sc.trajectory(0.0)
        np.testing.assert_allclose(qd, q_expect, atol=1e-12)
        np.testing.assert_allclose(qd_dot, sc.adversarial["qd_dot"], atol=1e-12)
        np.testing.assert_allclose(qd_ddot, sc.adversarial["qd_ddot"], atol=1e-12)
        # Every period (settle seconds) it is back at the same state.
        np.testing.assert_allclose(sc.trajectory(config.settle)[0], qd, atol=1e-9)
        # Inside the trajectory box and the region, throughout.
        t = np.linspace(0, 2 * np.pi / frequency(config), 2001)
        values = np.array([sc.trajectory(ti) for ti in t])  # (T, 3, n)
        tol = 1e-9
        assert np.all(np.abs(values[:, 1]) <= config.fill * p.qd_dot_max + tol)
        assert np.all(np.abs(values[:, 2]) <= config.fill * p.qd_ddot_max + tol)
        assert np.all(values[:, 0] >= lo - tol) and np.all(values[:, 0] <= hi + tol)
        # At a real share of the bounds where the region leaves room.
        beta = np.array(sc.adversarial["beta"])
        np.testing.assert_allclose(beta, fractions(p, q_expect, config))
        np.testing.assert_allclose(np.abs(qd_dot), beta * p.qd_dot_max, rtol=1e-12)
        # No initial error: T_b = 0, the ultimate bound holds from t = 0.
        assert not sc.e0.any() and not sc.edot0.any()


def test_the_robot_is_a_vertex_and_is_the_simulated_model(case) -> None:
    p, engine, _, adv = case
    u = p.spec.uncertainty
    x, (m_lo, m_hi), a = float(u.mass_scale), u.payload_mass, float(u.payload_offset)
    basis = engine.basis
    for sc in adv.values():
        real = sc.real
        assert len(real.scales) == len(inertial_bodies(p.robot.model))
        assert np.all(np.isclose(np.abs(real.scales - 1), x))
        assert real.payload_mass in (m_lo, m_hi)
        assert np.all(np.isclose(np.abs(real.payload_offset), a))
        np.testing.assert_array_equal(real.viscous, p.viscous)
        np.testing.assert_array_equal(real.coulomb, p.coulomb)
        # pinocchio's model of the realisation against the engine's Σ s_k M_k + m_p M_p(c).
        q = np.asarray(sc.adversarial["q"])
        bt = basis.bodies(q[None])
        m_ref = np.einsum("k,kij->ij", real.scales, bt.M[0])
        if real.payload_mass > 0:
            m_ref = m_ref + real.payload_mass * basis.payload(q[None], real.payload_offset).M[0, 0]
        m_sim = Dynamics(real_model(p, real)).mass(q)
        np.testing.assert_allclose(m_sim, m_ref, rtol=1e-10, atol=1e-12)
        # The disturbance is on the ball's sphere, and the run uses this robot and it.
        assert np.linalg.norm(sc.disturbance(0.7)[0]) == pytest.approx(u.disturbance)
        np.testing.assert_allclose(sc.disturbance(3.1)[0], sc.adversarial["disturbance"])


def test_a_run_replays_the_adversarial_scenario(specs_dir) -> None:
    p, _, bounds = _setup(specs_dir, "planar_2link")
    adv = adversarial_scenarios(p, bounds)
    sc = adv[-1]
    tr = run_scenario(p, 200.0, 2.0, 1.0, -1, metric="M_c", scenario=sc)
    assert tr.scenario["seed"] == -1
    assert tr.scenario["real_robot"] == sc.real.to_dict()
    assert tr.scenario["adversarial"]["bound"] == "w_max"
    np.testing.assert_allclose(tr.q[0], sc.adversarial["q"], atol=1e-12)
    assert tr.checks["T_b"] == 0.0


def test_worse_than_the_random_robots_and_below_the_sound_bounds(case) -> None:
    p, engine, _, adv = case
    config = ScenarioConfig()
    for ident, sc in adv.items():
        st = sc.adversarial
        q = np.asarray(st["q"])
        search = _Search(p, q, np.asarray(st["beta"]), config)
        objective = ADVERSARIAL[ident]
        mine = search.score(sc.real, objective)
        if objective == "w_max":
            assert mine == pytest.approx(st["w_norm"], rel=1e-9)
        for seed in range(8):  # the random scenarios' robots, at the same state
            assert mine >= search.score(draw_scenario(p, seed).real, objective) * (1 - 1e-12)
        # The engine's sound per-configuration bounds there lie above what the state reaches.
        vals = engine.evaluate(q[None]).values
        assert st["w_norm"] <= vals["w_max"][0] * (1 + 1e-9)
        assert st["minv_dC_norm"] <= vals["Minv_max"][0] * vals["dC_max"][0] * (1 + 1e-9)


def test_run_checks_runs_them_after_the_random_seeds(specs_dir) -> None:
    from rctcert.check import check
    from rctcert.options import CheckOptions

    r = check(load_spec(specs_dir / "planar_2link.toml"),
              options=CheckOptions(sdp=False, riccati=False, scenarios=0, refine=False))
    rep = run_checks(r.check_inputs, kv=3000.0, sdp=False, riccati=False, scenarios=1,
                     workers=1)
    assert rep.checks["simulation"]["seeds"] == [0, -1, -2]
    kinds = [run["kind"] for run in rep.checks["simulation"]["runs"]]
    assert kinds == ["vertex", "adversarial", "adversarial"]


def test_simulate_replays_an_adversarial_run(cli, specs_dir, tmp_path) -> None:
    out = tmp_path / "sim"
    res = cli("simulate", specs_dir / "planar_2link.toml", "--seed", "-1", "--kv", "3000",
              "--samples", "64", "--out", out)
    assert res.exit_code == 0, res.output
    meta = json.loads((out / "scenario--1.json").read_text())
    assert meta["scenario"]["adversarial"]["bound"] == "w_max"
    bad = cli("simulate", specs_dir / "planar_2link.toml", "--seed", "-7", "--out", out)
    assert bad.exit_code == 2 and "adversarial" in bad.output
