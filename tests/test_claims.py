"""Every claim a certificate makes follows from its basis (issue 8).

Each test here failed on the code before the fix it guards:
- α, the ultimate bound and T_b belong to the gating theorem's own Lyapunov function;
- the assumptions (H4, the uncertainty set, ...) are stated, and inputs that strain them warned;
- the confidence of the verdict covers all constants at once;
- the frozen Riccati check says what it tests, and a cut-short run proves nothing;
- eigenvalues compared with a limit carry their rounding allowance;
- output files are written atomically.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from rctcert.bounds.scenario_bound import (
    binomial_tail,
    joint_scenario_epsilon,
    scenario_epsilon,
    stopping_looks,
)
from rctcert.certificate.verify import verify_data
from rctcert.check import Result, check
from rctcert.checks import riccati
from rctcert.checks.models import ControllerModel
from rctcert.checks.simulate import run_scenario
from rctcert.native.kernels import sym_eig_extremes
from rctcert.options import CheckOptions
from rctcert.problem import resolve
from rctcert.rounding import THRESHOLD_RTOL, eigenvalue_allowance, exceeds
from rctcert.spec import parse_spec
from rctcert.theorems import thresholds
from rctcert.tune import tune

ULTIMATE = 0.2  # rad/s


def payload_spec(**sampling: Any) -> dict[str, Any]:
    """The issue's counterexample: a payload of 1-1.5 kg on exact links, so σ > σ_c."""
    return {
        "robot": "planar_2link",
        "region": {"qdot_max": [1.0, 1.5]},
        "trajectory": {"qddot_max": [2.0, 2.0], "qdot_max": [1.0, 1.5]},
        "uncertainty": {"mass_scale": 0.0, "payload_mass": [1.0, 1.5]},
        "controller": {"mu": 2.0, "ultimate_bound": ULTIMATE, "theorem": "best"},
        "sampling": {"samples": 256, "seed": 0, **sampling},
    }


def certify(data: dict[str, Any], **options: Any) -> Result:
    opts = CheckOptions(**{"sdp": False, "riccati": False, "scenarios": 0, **options})
    return check(parse_spec(data, source="<dict>", base_dir=Path(".")), options=opts)


@pytest.fixture(scope="module")
def payload() -> Result:
    return certify(payload_spec())


def values_of(cert: dict[str, Any]) -> dict[str, float]:
    return {k: float(b["value"]) for k, b in cert["bounds"].items()}


# -- 1. α of the gating theorem --------------------------------------------------------------

def test_relaxed_theorem_uses_sigma_c_for_alpha(payload: Result) -> None:
    """α = 1/(s̄√σ_c) under k_relax: with σ > σ_c the old α = 1/(s̄√σ) was too small."""
    cert = payload.certificate.data
    v = values_of(cert)
    assert v["sigma"] > 1.2 * v["sigma_c"]  # the counterexample's premise
    assert cert["gating_theorem"] == "k_relax"
    alpha_c = 1 / (ULTIMATE * math.sqrt(v["sigma_c"]))
    alpha_m = 1 / (ULTIMATE * math.sqrt(v["sigma"]))
    assert cert["gains"]["alpha"] == pytest.approx(alpha_c, rel=1e-12)
    assert cert["thresholds"]["k_relax"]["alpha"] == pytest.approx(alpha_c, rel=1e-12)
    assert cert["thresholds"]["k_life"]["alpha"] == pytest.approx(alpha_m, rel=1e-12)
    # The threshold as the theorem states it, recomputed here term by term (theory.md), the
    # norms multiplied per state (docs/pointwise-products.md), and with the product of sups.
    rs = math.sqrt(v["sigma_c"])
    k_relax = (2 * v["relax_sqrtMc_dCMinv"] / rs + 2.0 * v["relax_sqrtMc"] / rs
               + alpha_c * v["relax_sqrtMc_w"] + 0.5 * v["relax_McdotMcinv"]
               + 3 * 2.0 * v["kappa_relax"])
    assert cert["thresholds"]["k_relax"]["value"] == pytest.approx(k_relax, rel=1e-12)
    root_c = math.sqrt(v["Mc_max"] / v["sigma_c"])
    of_sups = v["kappa_relax"] * (root_c * (2 * v["dC_max"] * v["Minv_max"] + 2.0)
                                  + alpha_c * v["w_max"] * math.sqrt(v["Mc_max"])
                                  + 0.5 * v["Mcdot_max"] * v["Mcinv_max"] + 3 * 2.0)
    assert k_relax <= of_sups
    # The numbers (256 samples, seed 0) were 48 873 1/s now, 38 525 before; with the
    # Neumann-split ‖w‖ bound (issue 12) they are 7 179 and 5 968 (products of sups), and
    # with the pointwise products the values below.
    assert of_sups == pytest.approx(7178.6, rel=2e-3)
    assert k_relax == pytest.approx(5961.1, rel=2e-3)
    old = thresholds(v, mu=2.0, alpha=dict.fromkeys(("k_life", "k_relax", "k_original"),
                                                    alpha_m), n=2)["k_relax"].value
    assert old == pytest.approx(4780.5, rel=2e-3)


def test_a_gain_between_the_old_and_the_new_threshold_fails(payload: Result) -> None:
    """Such a gain passed before although it does not give the ultimate bound s̄."""
    v = values_of(payload.certificate.data)
    alpha_m = 1 / (ULTIMATE * math.sqrt(v["sigma"]))
    old = thresholds(v, mu=2.0, alpha=dict.fromkeys(("k_life", "k_relax", "k_original"),
                                                    alpha_m), n=2)["k_relax"].value
    data = payload_spec()
    data["controller"]["kv"] = 1.1 * old
    cert = certify(data).certificate.data
    assert cert["verdict"] == "fail" and cert["margin"] < 1
    assert not verify_data(cert).mismatches


def test_reaching_time_and_audit_use_their_theorems_metric(payload: Result) -> None:
    cert = payload.certificate.data
    v = values_of(cert)
    alpha_c = cert["gains"]["by_theorem"]["k_relax"]["alpha"]
    assert cert["reaching_time"]["theorem"] == "k_relax"
    for row in cert["reaching_time"]["table"]:
        expected = max(0.0, math.log(alpha_c * math.sqrt(v["Mc_max"]) * row["s0_norm"]) / 2.0)
        assert row["T_b"] == pytest.approx(expected, rel=1e-12)
    alpha_m = cert["gains"]["by_theorem"]["k_life"]["alpha"]
    t_b = next(r for r in cert["audit"] if r["quantity"].startswith("T_b"))
    s0 = 10 * ULTIMATE
    assert t_b["consistent"] == pytest.approx(
        math.log(alpha_m * math.sqrt(v["M_max"]) * s0) / 2.0, rel=1e-12)


def test_given_alpha_gives_each_theorem_its_own_ultimate_bound() -> None:
    data = payload_spec()
    del data["controller"]["ultimate_bound"]
    data["controller"]["alpha"] = 20.0
    cert = certify(data).certificate.data
    v = values_of(cert)
    by = cert["gains"]["by_theorem"]
    assert by["k_life"]["ultimate_bound"] == pytest.approx(1 / (20 * math.sqrt(v["sigma"])))
    assert by["k_relax"]["ultimate_bound"] == pytest.approx(1 / (20 * math.sqrt(v["sigma_c"])))
    assert cert["gains"]["ultimate_bound"] == by[cert["gating_theorem"]]["ultimate_bound"]
    assert not verify_data(cert).mismatches


def test_tampered_alpha_is_caught_by_verify(payload: Result) -> None:
    cert = json.loads(payload.certificate.to_json())
    cert["gains"]["by_theorem"]["k_relax"]["alpha"] *= 0.8
    assert "gains.by_theorem.k_relax.alpha" in {m.where for m in verify_data(cert).mismatches}


def test_tune_uses_each_theorems_alpha(payload: Result) -> None:
    cert = json.loads(payload.certificate.to_json())
    res = tune(cert, theorem="relaxed")
    g = res.gains["relaxed"]
    assert g.alpha == pytest.approx(cert["gains"]["by_theorem"]["k_relax"]["alpha"], rel=1e-12)
    v = values_of(cert)
    alphas = {"k_life": 1 / (ULTIMATE * math.sqrt(v["sigma"])),
              "k_relax": g.alpha, "k_original": g.alpha}
    assert g.threshold == thresholds(v, mu=g.mu, alpha=alphas, n=2)["k_relax"].value


def test_relaxed_runs_check_the_controller_metric(payload: Result) -> None:
    """Under k_relax a run checks ‖M_c^½ s‖ ≤ 1/α after T_b = ln(α‖M_c^½ s(0)‖)/μ."""
    gr = payload.gating_robustness
    assert gr.lyapunov.metric == "M_c"
    kv = 3e4
    tr = run_scenario(payload.problem, kv, 2.0, gr.alpha, seed=1, sigma=gr.sigma,
                      metric="M_c")
    ctrl = ControllerModel(payload.problem)
    energy = np.array([math.sqrt(s @ ctrl.mass(q) @ s) for q, s in zip(tr.q, tr.s,
                                                                       strict=True)])
    np.testing.assert_allclose(tr.s_measure, energy / math.sqrt(gr.sigma), rtol=1e-12)
    assert tr.checks["s_measure"] == "‖M_c^½ s‖/√σ_c"
    s0 = tr.s[0]
    t_b = max(0.0, math.log(gr.alpha * math.sqrt(s0 @ ctrl.mass(tr.q[0]) @ s0)) / 2.0)
    assert tr.checks["T_b"] == pytest.approx(t_b, rel=1e-9)
    after = tr.t >= t_b
    assert tr.checks["s_ratio"] == pytest.approx(gr.alpha * energy[after].max(), rel=1e-12)
    # The measure is never below ‖s‖ (σ_c ≤ λmin(M_c)): the check is not weaker than ‖s‖ ≤ s̄.
    assert np.all(tr.s_measure >= tr.s_norm * (1 - 1e-12))


# -- 2. assumptions and warnings -------------------------------------------------------------

def test_assumptions_are_stated(payload: Result) -> None:
    cert = payload.certificate.data
    assumptions = cert["basis"]["assumptions"]
    assert assumptions[0].startswith("H4") and "no theorem" in assumptions[0]
    assert any("1.5 kg" in a and "uncertainty set" in a for a in assumptions)
    assert "H4" in cert["summary"] and "basis.assumptions" in cert["summary"]


def test_default_trajectory_speed_leaves_headroom() -> None:
    data = payload_spec()
    del data["trajectory"]["qdot_max"]
    problem = resolve(parse_spec(data, source="<dict>", base_dir=Path(".")))
    np.testing.assert_allclose(problem.qd_dot_max, 0.8 * np.array([1.0, 1.5]))
    assert problem.sources["trajectory.qdot_max"] == "default"
    assert problem.warnings == ()


def test_trajectory_as_fast_as_the_region_is_warned(payload: Result) -> None:
    warnings = payload.certificate.data["warnings"]
    assert any("[trajectory].qdot_max is not below [region].qdot_max" in w
               and "'shoulder', 'elbow'" in w for w in warnings)


def test_region_beyond_urdf_limits_is_warned(cli: Any, tmp_path: Path) -> None:
    from rctcert.robot.catalog import BUNDLED
    from rctcert.robot.urdf.read import read_urdf

    joints = {j.name: j for j in read_urdf(BUNDLED["planar_2link"].urdf_path()).movable()}
    upper, velocity = joints["elbow"].upper, joints["elbow"].velocity
    assert upper is not None and velocity is not None
    spec = tmp_path / "beyond.toml"
    spec.write_text(f"""robot = "planar_2link"
[region]
q_max = [1.0, {upper + 0.5}]
qdot_max = [1.0, {velocity * 2}]
[trajectory]
qddot_max = 2.0
[sampling]
samples = 64
""", encoding="utf-8")
    out = tmp_path / "out"
    result = cli("check", spec, "--out", out, "-q", "--no-sdp", "--no-riccati",
                 "--scenarios", "0", "--no-refine", "--no-html")
    assert result.exit_code == 0, result.output
    warnings = json.loads((out / "certificate.json").read_text())["warnings"]
    assert any("'elbow'" in w and "q_max" in w and "upper limit" in w
               and f"{upper:.6g} rad" in w for w in warnings), warnings
    assert any("'elbow'" in w and "velocity limit" in w for w in warnings), warnings
    assert not any("'shoulder'" in w and "limit" in w for w in warnings), warnings
    assert "warning:" in result.output  # on stderr, which the runner mixes in


# -- 3. the confidence of the verdict ---------------------------------------------------------

@pytest.mark.parametrize(("n", "d"), [(256, 12), (4096, 12), (4096, 1), (50, 3)])
def test_joint_epsilon_solves_the_binomial_tail(n: int, d: int) -> None:
    eps = joint_scenario_epsilon(n, d, 0.99)
    assert binomial_tail(n, d, eps) == pytest.approx(0.01, rel=1e-8)
    assert binomial_tail(n, d, eps) <= 0.01  # on the safe side of the root
    union = d * scenario_epsilon(n, 1 - 0.01 / d)
    assert scenario_epsilon(n) * (1 - 1e-12) <= eps <= union * (1 + 1e-12)
    if d == 1:
        assert eps == pytest.approx(scenario_epsilon(n), rel=1e-10)


def test_joint_epsilon_holds_by_monte_carlo() -> None:
    """d = 3 independent constants f_j(q) = q_j on the unit cube: vol{any f_j > max} > ε
    happens with probability at most 1 − β (here β = 0.9, so at most 10 % of trials)."""
    rng = np.random.default_rng(7)
    n, d, beta, trials = 40, 3, 0.9, 20000
    eps = joint_scenario_epsilon(n, d, beta)
    maxima = rng.random((trials, n, d)).max(axis=1)
    violated = 1.0 - maxima.prod(axis=1)  # volume of {q: some q_j above its max}
    rate = float(np.mean(violated > eps))
    assert rate <= (1 - beta) + 4 * math.sqrt(0.1 * 0.9 / trials)
    # ...and it is not vacuous: the single-constant ε would be violated far more often.
    assert float(np.mean(violated > scenario_epsilon(n, beta))) > 2 * (1 - beta)


def test_certificate_states_the_joint_confidence(payload: Result) -> None:
    sc = payload.certificate.data["basis"]["scenario"]
    # Twelve constants and eight pointwise products (docs/pointwise-products.md).
    assert sc["constants"] == len(payload.bounds) == 20
    assert sc["joint_epsilon"] == joint_scenario_epsilon(sc["n_iid"], 20)
    assert sc["joint_epsilon"] > sc["epsilon"]
    assert "Campi & Garatti" in sc["joint_statement"]
    assert f"{sc['joint_epsilon']:.3g}" in payload.certificate.data["summary"]


def test_iid_doubling_spends_confidence_on_every_look() -> None:
    data = payload_spec(method="iid", samples=64)
    res = certify(data, until_converged=True, max_samples=256, refine=False)
    cert = res.certificate.data
    looks = stopping_looks(64, 256)
    assert looks == 3
    n = cert["sampling"]["iid_samples"]
    assert cert["basis"]["scenario"]["looks"] == looks
    assert cert["basis"]["scenario"]["epsilon"] == scenario_epsilon(n, looks=looks)
    assert cert["bounds"]["M_max"]["epsilon"] == scenario_epsilon(n, looks=looks)
    assert cert["basis"]["scenario"]["joint_epsilon"] == joint_scenario_epsilon(n, 20,
                                                                                looks=looks)
    # Sobol points decide the doubling on their own: no looks are spent.
    sobol = certify(payload_spec(samples=64), until_converged=True, max_samples=256,
                    refine=False).certificate.data
    assert sobol["basis"]["scenario"]["looks"] == 1


# -- 4. checks that say what they test --------------------------------------------------------

def theory_counterexample() -> tuple[dict[str, float], riccati.FrozenData]:
    """theory.md: M = M_c = I, C_c = 0, C = −10I + 3J, μ = 1 (one frozen state)."""
    eye, j = np.eye(2), np.array([[0.0, 1.0], [-1.0, 0.0]])
    c = -10 * eye + 3 * j
    dc = float(np.linalg.norm(c, 2))
    values = {"M_max": 1.0, "sigma": 1.0, "Minv_max": 1.0, "Mc_max": 1.0, "sigma_c": 1.0,
              "Mcinv_max": 1.0, "Cc_max": 0.0, "dC_max": dc, "w_max": 0.0, "Mcdot_max": 0.0,
              "kappa_life": 1.0, "kappa_relax": 1.0}
    data = riccati.FrozenData.from_matrices(eye[None], eye[None], c[None],
                                            np.zeros((1, 2, 2)), 1.0)
    return values, data


def test_frozen_comparison_gain_on_the_theory_counterexample() -> None:
    values, data = theory_counterexample()
    ths = thresholds(values, mu=1.0, alpha=dict.fromkeys(("k_life", "k_relax", "k_original"),
                                                         1.0), n=2)
    k1, kf = ths["k_1"].value, ths["k_1_frozen"].value
    assert k1 == pytest.approx(14.44, abs=0.01) and kf == pytest.approx(24.88, abs=0.01)
    assert riccati.solve_frozen(data, 1.01 * k1).ratio[0] == pytest.approx(2.06, abs=0.01)
    assert riccati.solve_frozen(data, 1.01 * kf).ratio[0] < 1


def test_frozen_comparison_gain_holds_on_random_states() -> None:
    """Above k_1_frozen (with each state's own constants) the frozen ratio stays below 1."""
    rng = np.random.default_rng(3)
    for _ in range(200):
        n = int(rng.integers(2, 5))
        a = rng.normal(size=(n, n))
        m = a @ a.T + 0.2 * np.eye(n)
        mc = m + 0.3 * (lambda b: b @ b.T)(rng.normal(size=(n, n))) * rng.uniform(0, 1)
        c, cc = rng.normal(size=(n, n)) * 3, rng.normal(size=(n, n))
        mu = float(rng.uniform(0.5, 3))
        lam = np.linalg.eigvalsh(m)
        values = {"M_max": lam[-1], "sigma": lam[0], "Minv_max": 1 / lam[0],
                  "Cc_max": np.linalg.norm(cc, 2), "dC_max": np.linalg.norm(c - cc, 2),
                  "kappa_life": lam[-1] * np.linalg.norm(np.linalg.inv(mc), 2),
                  "Mc_max": 1.0, "sigma_c": 1.0, "Mcinv_max": 1.0, "w_max": 0.0,
                  "Mcdot_max": 0.0, "kappa_relax": 1.0}
        kf = thresholds(values, mu=mu, alpha=dict.fromkeys(("k_life", "k_relax",
                                                            "k_original"), 1.0),
                        n=n)["k_1_frozen"].value
        data = riccati.FrozenData.from_matrices(m[None], mc[None], c[None], cc[None], mu)
        sol = riccati.solve_frozen(data, 1.01 * kf)
        assert sol.exists[0] and sol.ratio[0] < 1, (n, sol.ratio)


def test_riccati_frozen_entry_is_labelled_evidence(payload: Result) -> None:
    from rctcert.checks import run_checks

    kv = 1.05 * payload.thresholds["k_1"].value
    rep = run_checks(payload.check_inputs, kv=kv, sdp=False, riccati=True, scenarios=0, states=8)
    entry = rep.checks["riccati_frozen"]
    assert entry["role"].startswith("evidence")
    assert "lemma1_predicts" not in entry
    expected = "ratio < 1" if kv > entry["k_1_frozen"] else "nothing"
    assert entry["predicts"].startswith(expected)


def test_a_run_cut_short_never_meets_the_ultimate_bound(payload: Result) -> None:
    """At a tiny gain the Riccati solution leaves its ball and the trace of s stops."""
    gr = payload.gating_robustness
    tr = run_scenario(payload.problem, 2.0, 2.0, gr.alpha, seed=0, sigma=gr.sigma,
                      metric="M_c", duration=3.0)
    assert tr.checks["riccati_status"] != "ok"
    assert not np.all(np.isfinite(tr.s_norm))  # the trace is partial...
    assert not tr.checks["s_checked"] and not tr.checks["s_ok"]  # ...so it proves nothing
    assert math.isnan(tr.checks["s_ratio"])


# -- floating point --------------------------------------------------------------------------

@pytest.mark.parametrize("n", [2, 6, 7, 12])
def test_eigenvalue_allowance_covers_the_solvers(n: int) -> None:
    """Tridiagonal Toeplitz matrices have exact entries and known eigenvalues
    a + 2b cos(kπ/(n+1)); both eigensolvers stay within the allowance of them."""
    rng = np.random.default_rng(n)
    for _ in range(50):
        a, b = float(rng.uniform(-5, 5)), float(rng.uniform(-3, 3)) * 10.0 ** rng.integers(-6, 3)
        t = a * np.eye(n) + b * (np.eye(n, k=1) + np.eye(n, k=-1))
        perm = rng.permutation(n)
        t = t[perm][:, perm]  # a permutation similarity: still exact, no longer tridiagonal
        exact = np.sort(a + 2 * b * np.cos(np.arange(1, n + 1) * np.pi / (n + 1)))
        allowance = eigenvalue_allowance(n, np.abs(exact).max())
        assert np.all(np.abs(np.linalg.eigvalsh(t) - exact) <= allowance)
        lo, hi = sym_eig_extremes(t[None])
        assert abs(float(lo[0]) - exact[0]) <= allowance
        assert abs(float(hi[0]) - exact[-1]) <= allowance


def test_sigma_is_lowered_by_its_allowance(payload: Result) -> None:
    b = payload.certificate.data["bounds"]
    for name, norm in (("sigma", "M_max"), ("sigma_c", "Mc_max")):
        expected = eigenvalue_allowance(2, b[norm]["value"])
        assert b[name]["fp_allowance"] == pytest.approx(expected, rel=1e-12) and expected > 0
        worst = min(b[name]["sampled"], b[name]["refined"] or math.inf)
        assert b[name]["value"] == worst - b[name]["fp_allowance"]
    assert "fp_allowance" not in b["M_max"]


def test_a_gain_equal_to_its_threshold_within_rounding_fails() -> None:
    th = 48873.0
    assert not exceeds(th, th)
    assert not exceeds(th * (1 + THRESHOLD_RTOL / 2), th)
    assert exceeds(th * (1 + 1e-12), th)


def test_tune_warns_when_mu_sits_at_its_floor(payload: Result) -> None:
    cert = json.loads(payload.certificate.to_json())
    free = tune(cert)
    assert free.best is not None and free.best.limited_by == "mu_min"
    assert free.warnings and f"T_b = {free.best.reaching_time:.4g} s" in free.warnings[0]
    assert not tune(cert, max_reaching_time=2.0).warnings


# -- atomic writes ---------------------------------------------------------------------------

WRITER = """
import sys
from rctcert.certificate import Certificate
payload = "x" * 8_000_000
while True:
    Certificate({"schema": "new", "blob": payload}).write(sys.argv[1])
"""


def test_a_killed_write_leaves_the_old_or_the_new_file(tmp_path: Path) -> None:
    from rctcert.certificate import Certificate

    Certificate({"schema": "old"}).write(tmp_path)
    target = tmp_path / "certificate.json"
    old = target.read_text()
    new_seen = False
    for delay in (0.3, 0.45, 0.6, 0.75, 0.9, 1.1):
        proc = subprocess.Popen([sys.executable, "-c", WRITER, str(tmp_path)],
                                env={**os.environ, "PYTHONPATH": str(Path(__file__).parents[1])})
        time.sleep(delay)
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        text = target.read_text()
        assert text == old or json.loads(text)["blob"] == "x" * 8_000_000
        new_seen |= text != old
    assert new_seen  # the writer did get through, so the kills landed during writes
    leftovers = [p.name for p in tmp_path.iterdir() if p.name != "certificate.json"]
    assert all(p.startswith(".certificate.json-") for p in leftovers)



# -- one way to locate a robot (issue 10) -----------------------------------------------------

@pytest.mark.parametrize("name", ["arm.xml", "arm.URDF", "sub/arm"])
def test_editing_a_robot_file_invalidates_the_cache(name: str, cli: Any,
                                                    tmp_path: Path) -> None:
    """The cache key hashes the file the spec names, whatever its ending (it hashed the
    string "unreadable:arm.xml" for an .xml robot, so an edit served the old verdict)."""
    from rctcert.robot.catalog import BUNDLED

    urdf = tmp_path / name
    urdf.parent.mkdir(parents=True, exist_ok=True)
    urdf.write_text(BUNDLED["planar_2link"].urdf_path().read_text())
    spec = tmp_path / "spec.toml"
    spec.write_text(f'robot = "{name}"\n[trajectory]\nqddot_max = 2.0\n[sampling]\nsamples = 32\n')
    args = ("check", spec, "--out", tmp_path / "out", "--no-sdp", "--no-riccati",
            "--scenarios", "0", "--no-refine", "--no-html")
    first = cli(*args)
    assert first.exit_code == 0, first.output
    assert "cached run" in cli(*args).output  # unchanged inputs: a hit
    text = urdf.read_text()
    heavier = text.replace('<mass value="', '<mass value="1', 1)
    assert heavier != text
    urdf.write_text(heavier)
    third = cli(*args)
    assert third.exit_code == 0 and "cached run" not in third.output, third.output
    cert = json.loads((tmp_path / "out" / "certificate.json").read_text())
    assert cert["robot"]["urdf_sha256"] == hashlib.sha256(urdf.read_bytes()).hexdigest()


# -- the library entry point (issue 10) -------------------------------------------------------

def test_certify_from_python_equals_the_command_line(cli: Any, specs_dir: Path,
                                                     tmp_path: Path) -> None:
    import rctcert

    flags = ("--samples", "64", "--no-sdp", "--no-riccati", "--scenarios", "0", "--no-refine")
    out = tmp_path / "cli"
    result = cli("check", specs_dir / "planar_2link.toml", *flags, "--out", out, "-q",
                 "--no-html", "--no-cache")
    assert result.exit_code == 0, result.output
    from_cli = json.loads((out / "certificate.json").read_text())
    spec = rctcert.load_spec(specs_dir / "planar_2link.toml", {"sampling.samples": 64})
    run = rctcert.certify(spec, options=rctcert.CheckOptions(sdp=False, riccati=False,
                                                             scenarios=0, refine=False),
                          command=from_cli["command"], use_cache=False)
    assert isinstance(run, rctcert.Run) and not run.cached and run.result is not None
    ours = json.loads(run.certificate.to_json())
    assert ours["digest"] and not verify_data(ours).mismatches
    strip = ("created", "digest")
    assert ({k: v for k, v in ours.items() if k not in strip}
            == {k: v for k, v in from_cli.items() if k not in strip})
    again = rctcert.certify(spec, options=rctcert.CheckOptions(sdp=False, riccati=False,
                                                               scenarios=0, refine=False),
                            command=from_cli["command"])
    assert again.cached and again.result is None
    assert again.certificate.data["thresholds"] == ours["thresholds"]


def test_why_an_infinite_threshold_is_infinite() -> None:
    """The reason names σ only when σ is the cause, else the unbounded terms (a ur5 proof
    with σ proven positive and ‖w‖ still unbounded was once reported as 'σ or σ_c has no
    positive lower bound')."""
    from rctcert.theorems import NO_POSITIVE_SIGMA, Threshold, why_infinite

    def th(terms: dict[str, float]) -> Threshold:
        return Threshold("k_life", "t", "f", terms)

    assert "σ or σ_c" in why_infinite(th({NO_POSITIVE_SIGMA: math.inf}))
    said = why_infinite(th({"κ_life·α√‖M‖‖w‖": math.inf, "κ_life·2μ": 3.0}))
    assert "κ_life·α√‖M‖‖w‖" in said and "σ or σ_c" not in said and "2μ" not in said
    assert "terms a, b" in why_infinite(th({"a": math.inf, "b": math.inf}))
