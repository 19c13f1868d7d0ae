"""``run_checks`` on the planar arm: statuses, certificate keys, and the empirical search."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import cvxpy as cp
import numpy as np
import pytest

from rctcert.certificate.document import _clean
from rctcert.check import Result, check
from rctcert.checks import STATUSES, run_checks, sdp
from rctcert.checks.empirical import minimal_gain
from rctcert.checks.trace import Trace
from rctcert.spec import load_spec


@pytest.fixture(scope="module")
def result(specs_dir: Path) -> Result:
    return check(load_spec(specs_dir / "planar_2link.toml"))


def test_default_checks_pass_at_the_shipped_gain(result: Result) -> None:
    kv = result.problem.spec.controller.kv
    rep = run_checks(result.check_inputs, kv=kv, states=24)
    d = json.loads(json.dumps(_clean(rep.to_dict())))
    assert set(d) == {"corollary2_sdp", "riccati_frozen"}
    c2 = d["corollary2_sdp"]
    assert c2["status"] == "pass"
    assert c2["margin"] < 0 and c2["k_min"] > 0 and c2["samples"] == 24
    assert c2["kv_over_k_min"] == pytest.approx(kv / c2["k_min"])
    assert d["riccati_frozen"]["status"] == "pass"
    assert 0 <= d["riccati_frozen"]["max_ratio"] < 1
    k = rep.thresholds["k_sdp"]
    assert k["value"] == c2["k_min"] and k["unit"] == "1/s"
    assert k["ratio"]["k_life"] == pytest.approx(result.thresholds["k_life"].value / k["value"])
    # The SDP gain is the exact Corollary 2 gain: below the closed form it refines.
    assert k["value"] < result.thresholds["k_cor2"].value
    assert set(rep.statuses.values()) <= set(STATUSES)


def test_without_a_gain(result: Result) -> None:
    rep = run_checks(result.check_inputs, kv=None, states=16, scenarios=1)
    d = rep.to_dict()
    assert d["corollary2_sdp"]["status"] == "inconclusive"
    assert d["corollary2_sdp"]["margin"] is None and d["corollary2_sdp"]["k_min"] > 0
    assert d["riccati_frozen"]["status"] == "inconclusive"
    assert d["riccati_frozen"]["max_ratio"] is None
    assert d["riccati_frozen"]["at_k_1"]["below_one"]
    assert d["riccati_frozen"]["k_1_frozen"] == result.thresholds["k_1_frozen"].value
    assert d["simulation"]["status"] == "inconclusive"
    assert d["riccati_trajectories"]["max_ratio"] is None
    assert rep.thresholds["k_sdp"]["value"] > 0
    assert "k_empirical" not in rep.thresholds


def test_below_the_sdp_gain_corollary2_fails(result: Result) -> None:
    k = run_checks(result.check_inputs, kv=None, states=16,
                   riccati=False).thresholds["k_sdp"]["value"]
    rep = run_checks(result.check_inputs, kv=0.5 * k, states=16, riccati=False)
    entry = rep.checks["corollary2_sdp"]
    assert entry["status"] == "fail" and entry["margin"] > 0


def test_solver_failure_is_never_a_pass(result: Result, monkeypatch) -> None:
    def broken(problem: cp.Problem) -> None:
        raise cp.error.SolverError("test: the solver crashed")

    monkeypatch.setattr(sdp, "_solve", broken)
    rep = run_checks(result.check_inputs, kv=result.problem.spec.controller.kv, states=8,
                     riccati=False)
    entry = rep.checks["corollary2_sdp"]
    assert entry["status"] == "solver-error"
    assert entry["k_min"] is None and entry["margin"] is None
    assert rep.thresholds["k_sdp"]["value"] is None
    assert rep.thresholds["k_sdp"]["outcome"] == "solver-error"


def test_scenarios_and_empirical_gain(result: Result) -> None:
    kv = result.problem.spec.controller.kv
    rep = run_checks(result.check_inputs, kv=kv, sdp=False, riccati=False, scenarios=2, seed=4,
                     empirical=True)
    sim, traj = rep.checks["simulation"], rep.checks["riccati_trajectories"]
    # Two random scenarios and the two adversarial ones through the witnesses (ids < 0).
    assert sim["status"] == "pass" and sim["scenarios"] == 4
    assert sim["worst_seed"] in (4, 5, -1, -2) and sim["adversarial"] == [-1, -2]
    assert traj["status"] == "pass" and traj["max_ratio"] < 1
    emp = rep.thresholds["k_empirical"]
    assert emp["outcome"] == "bracketed"
    lo, hi = emp["bracket"]
    assert emp["value"] == hi and hi / lo - 1 <= 0.05
    assert emp["value"] < result.thresholds["k_relax"].value
    assert emp["ratio"]["k_life"] == pytest.approx(result.thresholds["k_life"].value / hi)
    # the bracket is real: the runs pass at its top and some run fails at its bottom
    seeds = emp["seeds"]
    assert [e for e in emp["evaluations"] if e["kv"] == hi][0]["passed"]
    assert not [e for e in emp["evaluations"] if e["kv"] == lo][0]["passed"]
    assert set(seeds) == {4, 5, -1, -2} and emp["adversarial"] == [-1, -2]
    json.dumps(_clean(rep.thresholds))


def _fake(threshold: float, fail_integrator: bool = False):
    """A runner whose scenarios pass exactly when k_v ≥ threshold (per seed: + seed)."""
    t = np.zeros(1)

    def runner(kv: float, seed: int) -> Trace:
        ok = kv >= threshold + seed
        checks = {"passed": ok, "integrator": "failed: test" if fail_integrator else "ok"}
        return Trace(t, t[:, None], t[:, None], t[:, None], t[:, None], t[:, None],
                     t[:, None], t, t, t, t[:, None], t, checks)
    return runner


@pytest.mark.parametrize("start", [1e4, 10.0, 130.0])
def test_bisection_brackets_the_threshold(result: Result, start: float) -> None:
    out = minimal_gain(result.problem, mu=2.0, alpha=1.0, sigma=None, seeds=[0, 1, 2],
                       k_start=start, runner=_fake(123.4))
    assert out.status == "pass"
    lo, hi = out.bracket
    assert lo is not None and hi is not None
    assert lo < 125.4 <= hi and hi / lo - 1 <= 0.05


def test_bisection_reports_what_it_could_not_find(result: Result) -> None:
    never = minimal_gain(result.problem, mu=2.0, alpha=1.0, sigma=None, seeds=[0],
                         k_start=1.0, max_raise=2, runner=_fake(1e9))
    assert never.status == "inconclusive" and never.value is None
    broken = minimal_gain(result.problem, mu=2.0, alpha=1.0, sigma=None, seeds=[0],
                          k_start=1e3, runner=_fake(50.0, fail_integrator=True))
    assert broken.status == "solver-error"


def test_alpha_is_the_gating_theorems(result: Result) -> None:
    """The runs use the gating theorem's α: a larger α (smaller ultimate bound) fails."""
    gr = result.gating_robustness
    assert result.certificate.data["gains"]["alpha"] == gr.alpha
    assert result.certificate.data["checks"]["simulation"]["alpha"] == gr.alpha
    assert result.check_inputs.robustness == gr
    strict = replace(result.check_inputs, robustness=replace(gr, alpha=gr.alpha * 1e4))
    rep = run_checks(strict, kv=result.problem.spec.controller.kv, sdp=False, riccati=False,
                     scenarios=1)
    assert rep.checks["simulation"]["status"] == "fail"


def test_no_run_when_the_gating_theorem_has_no_alpha(result: Result) -> None:
    """A proof whose σ is not positive yet gives α = ∞ and T_b = ∞: the runs (and the
    empirical search) are not made, and say why, instead of integrating forever."""
    gr = result.gating_robustness
    unproven = replace(result.check_inputs, robustness=replace(gr, alpha=math.inf,
                                                               sigma=-3.8))
    rep = run_checks(unproven, kv=result.problem.spec.controller.kv, sdp=False,
                     riccati=False, scenarios=1, empirical=True)
    sim = rep.checks["simulation"]
    assert sim["status"] == "inconclusive" and "T_b" in sim["reason"], sim
    assert rep.checks["riccati_trajectories"]["status"] == "inconclusive"
    assert rep.traces == [] and "k_empirical" not in rep.thresholds


@pytest.mark.parametrize("fmt", ["csv", "npz"])
def test_simulate_result_writes_replayable_files(result: Result, tmp_path: Path,
                                                 fmt: str) -> None:
    from rctcert.checks import simulate_result, write_trace

    tr = simulate_result(result.check_inputs, seed=3, duration=1.0)
    assert tr.checks["kv"] == result.problem.spec.controller.kv
    assert tr.checks["s_bound"] == pytest.approx(
        result.certificate.data["gains"]["ultimate_bound"])
    files = write_trace(tr, tmp_path / "sim", fmt=fmt, joint_names=result.problem.joint_names)
    assert files["traces"].suffix == f".{fmt}" and files["plot"].suffix == ".svg"
    meta = json.loads(files["checks"].read_text())
    assert meta["scenario"]["seed"] == 3
    again = simulate_result(result.check_inputs, seed=meta["scenario"]["seed"], duration=1.0)
    assert np.array_equal(again.e, tr.e)


def test_entries_are_deterministic(result: Result) -> None:
    """The certificate is deterministic: the same inputs give the same checks, byte for byte."""
    kv = result.problem.spec.controller.kv

    def once() -> str:
        rep = run_checks(result.check_inputs, kv=kv, states=8, scenarios=1)
        return json.dumps(_clean({"checks": rep.to_dict(), "thresholds": rep.thresholds}))

    assert once() == once()


def test_refined_witnesses_are_checked(result: Result) -> None:
    """A refined witness configuration joins the states."""
    refined = replace(result.check_inputs, refined={
        **result.check_inputs.refined, "refined:kappa_life": np.array([0.123, -0.456])})
    rep = run_checks(refined, kv=None, states=64, riccati=False)  # room for every witness
    assert rep.states is not None
    i = rep.states.origin.index("refined:kappa_life")
    np.testing.assert_array_equal(rep.states.q[i], [0.123, -0.456])


def test_an_infinite_k1_is_reported_without_a_solve(result: Result) -> None:
    """No finite k_1 (σ not proven positive): the frozen check says so, and solves nothing.

    Solving at k_v = inf filled the run with numpy's invalid-value warnings.
    """
    inputs = result.check_inputs
    k1 = replace(inputs.thresholds["k_1"], terms={"σ has no positive bound": float("inf")})
    inf_inputs = replace(inputs, thresholds={**inputs.thresholds, "k_1": k1})
    with np.errstate(all="raise"):  # any inf·0 or inf − inf in a solve would raise here
        rep = run_checks(inf_inputs, kv=None, states=8, sdp=False)
    at = rep.to_dict()["riccati_frozen"]["at_k_1"]
    assert at["below_one"] is None and at["max_ratio"] is None
    assert "not finite" in at["reason"]
