"""``tune``: the smallest passing k_v and the μ that minimises it, from a certificate.

References: a dense μ grid (the tuned μ must be its minimiser to 1e-3), closed-form
minima of a + bμ + c/μ for the 1-D minimiser, a real re-check of the tuned gains on the
planar arm (the bounds do not depend on μ, so the same samples give the same bounds).
"""

from __future__ import annotations

import copy
import json
import math
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from rctcert.certificate.recompute import bound_values
from rctcert.errors import InputError
from rctcert.theorems import THEOREM_KEYS, gating, thresholds
from rctcert.tune import minimise_over_mu, threshold_vs_ultimate_bound, tune
from rctcert.tune_result import TuneResult

SAMPLES = 256


@pytest.fixture(scope="module")
def cert(specs_dir: Path) -> dict[str, Any]:
    from rctcert.check import check
    from rctcert.spec import load_spec

    spec = load_spec(specs_dir / "planar_2link.toml", {"sampling.samples": SAMPLES})
    return json.loads(check(spec).certificate.to_json())


def alphas_for(cert: dict[str, Any], ubar: float) -> dict[str, float]:
    """Each theorem's α for the ultimate bound s̄ (theory.md): σ for V = ½sᵀMs, σ_c for M_c."""
    values = bound_values(cert)
    return {"k_life": 1 / (ubar * math.sqrt(values["sigma"])),
            "k_relax": 1 / (ubar * math.sqrt(values["sigma_c"])),
            "k_original": 1 / (ubar * math.sqrt(values["sigma_c"]))}


def threshold_at(cert: dict[str, Any], key: str, mu: float, ubar: float) -> float:
    return thresholds(bound_values(cert), mu=mu, alpha=alphas_for(cert, ubar),
                      n=cert["robot"]["dof"])[key].value


@pytest.mark.parametrize("theorem", list(THEOREM_KEYS))
@pytest.mark.parametrize("max_reaching_time", [None, 2.0])
def test_tuned_mu_minimises_the_threshold_on_a_dense_grid(
        cert: dict[str, Any], theorem: str, max_reaching_time: float | None) -> None:
    result = tune(cert, theorem=theorem, max_reaching_time=max_reaching_time,
                  tradeoff_points=3)
    g = result.gains[theorem]
    lo, hi = result.mu_range
    grid = np.geomspace(lo, hi, 20001)
    ubar = result.ultimate_bound
    if max_reaching_time is not None:  # the reaching time puts a floor under μ
        m = bound_values(cert)["M_max" if g.key == "k_life" else "Mc_max"]
        alpha = alphas_for(cert, ubar)[g.key]
        assert g.alpha == pytest.approx(alpha, rel=1e-12)
        floor = math.log(alpha * math.sqrt(m) * result.s0_norm) / max_reaching_time
        assert g.limited_by == "reaching_time" and g.mu >= floor
        assert g.reaching_time <= max_reaching_time
        grid = grid[grid >= floor]
    else:
        assert g.limited_by == "mu_min"
    vals = np.array([threshold_at(cert, g.key, float(m), ubar) for m in grid])
    best = float(grid[int(np.argmin(vals))])
    assert g.mu == pytest.approx(best, rel=1e-3)
    assert g.threshold <= float(vals.min()) * (1 + 1e-3)
    assert g.threshold == threshold_at(cert, g.key, g.mu, ubar)


def test_the_tuned_gain_passes_when_rechecked(cert: dict[str, Any]) -> None:
    result = tune(cert, max_reaching_time=2.0)
    for g in result.gains.values():
        th = threshold_at(cert, g.key, g.mu, result.ultimate_bound)
        assert th < g.kv <= th * (1 + result.margin) * (1 + 1e-3)
    best = result.best
    assert best is not None and best.kv == min(g.kv for g in result.gains.values())
    ths = thresholds(bound_values(cert), mu=best.mu, alpha=alphas_for(cert, result.ultimate_bound),
                     n=cert["robot"]["dof"])
    assert gating(best.theorem, ths) == best.key and best.kv > ths[best.key].value


def test_the_tuned_gains_pass_a_real_check(cert: dict[str, Any], specs_dir: Path) -> None:
    from rctcert.check import check
    from rctcert.spec import load_spec

    result = tune(cert, max_reaching_time=2.0)
    gains = tomllib.loads(result.to_toml())["controller"]
    overrides = {"sampling.samples": SAMPLES, "controller.kv": gains["kv"],
                 "controller.mu": gains["mu"], "controller.theorem": gains["theorem"],
                 "controller.ultimate_bound": gains["ultimate_bound"]}
    again = check(load_spec(specs_dir / "planar_2link.toml", overrides)).certificate.data
    assert again["verdict"] == "pass", again["summary"]
    assert result.best is not None and again["gating_theorem"] == result.best.key
    assert again["margin"] == pytest.approx(1 + result.margin, rel=2e-3)


def test_the_gains_file_is_a_valid_controller_table(cert: dict[str, Any], specs_dir: Path,
                                                    repo_root: Path) -> None:
    from rctcert.spec import parse_spec

    result = tune(cert, max_reaching_time=2.0)
    text = result.to_toml(command="rctcert tune specs/planar_2link.toml")
    assert "# Made by: rctcert tune specs/planar_2link.toml" in text
    for path_text in (text, (repo_root / "specs" / "ur5_gains.toml").read_text()):
        gains = tomllib.loads(path_text)
        assert set(gains) == {"controller"}
        assert set(gains["controller"]) == {"kv", "mu", "ultimate_bound", "theorem"}
    parsed = tomllib.loads(text)["controller"]
    assert result.best is not None
    assert parsed["kv"] == result.best.kv and parsed["mu"] == result.best.mu
    assert parsed["ultimate_bound"] == result.ultimate_bound
    data = tomllib.loads((specs_dir / "planar_2link.toml").read_text())
    data["controller"].update(parsed)  # what including the file into the spec gives
    spec = parse_spec(data, source="<dict>", base_dir=specs_dir)
    assert spec.controller.kv == parsed["kv"] and spec.controller.theorem == parsed["theorem"]


def test_the_shipped_ur5_gains_file_parses_into_the_ur5_spec(specs_dir: Path) -> None:
    from rctcert.spec import parse_spec

    data = tomllib.loads((specs_dir / "ur5.toml").read_text())
    data["controller"].update(tomllib.loads((specs_dir / "ur5_gains.toml").read_text())
                              ["controller"])
    spec = parse_spec(data, source="<dict>", base_dir=specs_dir)
    assert spec.controller.kv is not None and spec.controller.kv > 0


def test_no_passing_gain_exits_1(cert: dict[str, Any]) -> None:
    limited = tune(cert, kv_max=10.0)
    assert limited.best is None and limited.exit_code == 1
    assert all(len(rows) >= 25 for rows in limited.tradeoff.values())  # still drawn
    assert all(not g.feasible and "kv_max" in g.reason for g in limited.gains.values())
    assert "nothing to write" in limited.to_toml()
    assert "\n[controller]\n" not in limited.to_toml()
    too_fast = tune(cert, max_reaching_time=1e-6, mu_range=(1e-3, 10.0))
    assert too_fast.exit_code == 1
    assert "above the range" in too_fast.gains["relaxed"].reason
    assert tune(cert).exit_code == 0


def test_infinite_bounds_give_no_gain(cert: dict[str, Any]) -> None:
    broken = copy.deepcopy(cert)
    broken["bounds"]["w_max"]["value"] = "inf"  # how the certificate stores a non-finite value
    result = tune(broken)
    assert result.exit_code == 1
    assert "not finite" in result.gains["living"].reason


def test_bad_arguments_are_input_errors(cert: dict[str, Any]) -> None:
    with pytest.raises(InputError, match="theorem"):
        tune(cert, theorem="fastest")
    with pytest.raises(InputError, match="margin"):
        tune(cert, margin=0.0)
    with pytest.raises(InputError, match="mu_range"):
        tune(cert, mu_range=(1.0, 0.1))
    with pytest.raises(InputError, match="ultimate_bound"):
        tune(cert, ultimate_bound=-1.0)
    with pytest.raises(InputError, match="max_reaching_time"):
        tune(cert, max_reaching_time=0.0)


def test_one_theorem_only(cert: dict[str, Any]) -> None:
    result = tune(cert, theorem="living")
    assert list(result.gains) == ["living"]
    assert result.best is not None and result.best.key == "k_life"
    assert list(result.tradeoff) == ["k_life"]


def test_tradeoff_costs_gain_for_a_tighter_bound(cert: dict[str, Any]) -> None:
    result = tune(cert, tradeoff_points=8)
    for key, rows in result.tradeoff.items():
        ubars = [r[0] for r in rows]
        ths = [r[1] for r in rows]
        assert ubars == sorted(ubars) and len(rows) == 9  # 8 points and the requested s̄
        assert all(a > b for a, b in zip(ths, ths[1:], strict=False)), key
        (here,) = [r for r in rows if r[0] == result.ultimate_bound]
        name = next(n for n, k in THEOREM_KEYS.items() if k == key)
        assert here[1] == result.gains[name].threshold
    curves = threshold_vs_ultimate_bound(cert, [0.1, 0.2])
    assert curves["k_relax"][1] == pytest.approx(cert["thresholds"]["k_relax"]["value"])


def test_to_dict_is_json(cert: dict[str, Any]) -> None:
    result = tune(cert)
    assert isinstance(result, TuneResult)
    data = json.loads(json.dumps(result.to_dict()))
    assert result.best is not None and data["best"] == result.best.theorem
    assert data["gains"]["relaxed"]["kv"] == result.gains["relaxed"].kv


# ------------------------------------------------------------------------------------------
# The 1-D minimiser on closed-form references
# ------------------------------------------------------------------------------------------


@pytest.mark.parametrize(("a", "b", "c"), [(5.0, 2.0, 8.0), (0.0, 1e-3, 1e3), (1e6, 38.0, 4e4)])
def test_minimiser_finds_the_interior_minimum(a: float, b: float, c: float) -> None:
    mu, val = minimise_over_mu(lambda m: a + b * m + c / m, 1e-3, 1e3)
    exact = math.sqrt(c / b)
    assert mu == pytest.approx(exact, rel=1e-5)
    assert val == pytest.approx(a + 2 * math.sqrt(b * c), rel=1e-9)


def test_minimiser_takes_an_endpoint_exactly() -> None:
    assert minimise_over_mu(lambda m: 3.0 + m, 0.5, 7.0) == (0.5, 3.5)
    assert minimise_over_mu(lambda m: 3.0 - m, 0.5, 7.0) == (7.0, -4.0)
    assert minimise_over_mu(lambda m: m, 2.0, 2.0) == (2.0, 2.0)


def test_minimiser_escapes_a_local_minimum() -> None:
    def f(m: float) -> float:  # local minimum at μ = 0.01, global at μ = 100
        t = math.log10(m)
        return min((t + 2) ** 2 + 1.0, (t - 2) ** 2)

    mu, val = minimise_over_mu(f, 1e-3, 1e3)
    assert mu == pytest.approx(100.0, rel=1e-4) and val == pytest.approx(0.0, abs=1e-8)
