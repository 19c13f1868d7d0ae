"""The scenario bound, the reviewer's sentence, convergence flags and the iid sampling."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rctcert.bounds.assessment import (
    assess,
    converged,
    iid_worst,
    last_change,
    running_worst,
    statement,
)
from rctcert.bounds.iid_samples import sample_with_iid
from rctcert.bounds.scenario_bound import scenario_confidence, scenario_epsilon
from rctcert.samples import sample_region

Q_MIN = np.array([-1.0, -2.0, 0.5])
Q_MAX = np.array([2.0, 2.4, 0.75])


# --------------------------------------------------------------------------------------
# scenario bound
# --------------------------------------------------------------------------------------
@pytest.mark.parametrize("n", [1, 2, 10, 256, 4096, 65536, 10**7])
@pytest.mark.parametrize("beta", [0.5, 0.9, 0.99, 0.999999])
def test_epsilon_inverts_the_confidence(n, beta):
    eps = scenario_epsilon(n, beta)
    assert 0 < eps < 1
    # Direct computation of (1 - ε)^N, in long form for small N and with logs for large N.
    direct = 1 - (1 - eps) ** n
    assert direct == pytest.approx(beta, rel=1e-9)
    assert scenario_confidence(n, eps) == pytest.approx(beta, rel=1e-12)
    assert eps == pytest.approx(1 - (1 - beta) ** (1 / n), rel=1e-9, abs=1e-15)


def test_epsilon_at_4096_is_about_0_11_percent():
    eps = scenario_epsilon(4096)  # 99 % by default
    assert eps == pytest.approx(1 - 0.01 ** (1 / 4096), rel=1e-12)
    assert 0.00112 < eps < 0.00113
    # ln(1/0.01)/N is the familiar approximation (and an upper bound).
    assert eps < math.log(100) / 4096


def test_epsilon_is_monotone():
    assert scenario_epsilon(100) > scenario_epsilon(1000) > scenario_epsilon(10000)
    assert scenario_epsilon(1000, 0.999) > scenario_epsilon(1000, 0.99)
    # Looking at the data k times costs a union bound over the looks.
    assert scenario_epsilon(1000, 0.99, looks=5) == pytest.approx(
        scenario_epsilon(1000, 1 - 0.01 / 5))


@pytest.mark.parametrize(("args", "kwargs"), [((0,), {}), ((10, 1.0), {}), ((10, 0.0), {}),
                                              ((10, 0.99), {"looks": 0})])
def test_epsilon_rejects_bad_input(args, kwargs):
    with pytest.raises(ValueError):
        scenario_epsilon(*args, **kwargs)


def test_scenario_bound_by_simulation():
    """f(q) = q₁ on [0, 1]: the mass above the max of N iid draws is 1 − max, and the
    statement 'mass < ε' fails with probability exactly (1 − ε)^N = 1 − β."""
    n, beta, trials = 50, 0.9, 40_000
    eps = scenario_epsilon(n, beta)
    rng = np.random.default_rng(7)
    mass_above = 1 - rng.random((trials, n)).max(axis=1)
    failure = np.mean(mass_above >= eps)
    sd = math.sqrt((1 - beta) * beta / trials)
    assert abs(failure - (1 - beta)) < 5 * sd


# --------------------------------------------------------------------------------------
# the sentence
# --------------------------------------------------------------------------------------
def test_statement_reads_as_the_issue_asks():
    eps = scenario_epsilon(4096, 0.99)
    text = statement("M_max", "‖M‖", 4096, eps, 0.99, value=7.97903145)
    assert text == ("With confidence 99 %, the configurations of the region at which ‖M‖ "
                    "exceeds 7.97904 kg·m² make up less than 0.12 % of the region (by "
                    "volume), by the scenario bound over 4096 independent uniform samples.")


def test_statement_rounds_outwards():
    # ε = 0.1124 % is shown as 0.12 % (not 0.11 %): "less than" must stay true.
    text = statement("sigma", "σ", 4096, 0.0011237, 0.99, value=0.01266017476826659)
    assert "less than 0.12 %" in text
    assert "falls below 0.0126601 kg·m²" in text  # an inf: rounded down
    # A confidence is rounded down.
    assert "With confidence 99.902 %" in statement("x", "x", 10, 0.5, 1 - 0.5**10)
    assert "With confidence 99.995 %" in statement("x", "x", 10, 0.5, 0.99995)
    assert "With confidence 95 %" in statement("x", "x", 10, 0.5, 0.95)
    assert "With confidence 99 %" in statement("x", "x", 10, 0.5, 0.99)
    # Dimensionless constants carry no unit.
    eps = scenario_epsilon(4096)
    assert "exceeds 494.856 make" in statement("kappa_life", "κ_life", 4096, eps, 0.99,
                                               value=494.8556)


# --------------------------------------------------------------------------------------
# convergence
# --------------------------------------------------------------------------------------
def test_converged_flags_the_last_doubling():
    assert converged([(1, 1.0), (2, 2.0), (4, 3.0), (8, 3.0)])
    assert not converged([(1, 1.0), (2, 2.0), (4, 3.0), (8, 3.1)])  # 3.2 %
    assert converged([(1, 1.0), (2, 2.0), (4, 3.0), (8, 3.0299)])  # < 1 %
    assert not converged([(1, 1.0), (2, 2.0), (4, 3.0), (8, 3.0301)], rtol=0.01)
    assert converged([(1, 1.0), (2, 2.0), (4, 3.0), (8, 3.1)], rtol=0.05)
    # An inf (decreasing): the same relative test.
    assert not converged([(1, 1.0), (2, 0.5), (4, 0.45)])
    assert converged([(1, 1.0), (2, 0.5), (4, 0.4999)])
    # A last count that is not a power of two compares with the largest count ≤ N/2.
    assert last_change([(1, 1.0), (2, 2.0), (4, 3.0), (8, 4.0), (12, 4.02)]) == pytest.approx(
        (4.02 - 3.0) / 3.0)
    # Too short to tell.
    assert not converged([(1, 5.0)])
    assert not converged([])


def test_running_worst_matches_bound_history():
    values = np.array([3.0, 1.0, 4.0, 1.0, 5.0, 9.0, 2.0, 6.0, 5.0, 3.0])
    assert running_worst(values, "sup") == [(1, 3.0), (2, 3.0), (4, 4.0), (8, 9.0), (10, 9.0)]
    assert running_worst(values, "inf") == [(1, 3.0), (2, 1.0), (4, 1.0), (8, 1.0), (10, 1.0)]
    mask = np.arange(10) >= 5
    assert iid_worst(values, mask, "sup") == 9.0
    assert iid_worst(values, mask, "inf") == 2.0


# --------------------------------------------------------------------------------------
# sampling
# --------------------------------------------------------------------------------------
def test_sobol_plus_iid():
    qs, mask = sample_with_iid(Q_MIN, Q_MAX, 256, seed=3)
    assert qs.shape == (512, 3) and mask.shape == (512,)
    assert not mask[:256].any() and mask[256:].all()
    assert np.all(qs >= Q_MIN) and np.all(qs <= Q_MAX)
    # The Sobol part is exactly what the check draws.
    np.testing.assert_array_equal(qs[:256], sample_region(Q_MIN, Q_MAX, 256, seed=3))
    # Deterministic in the seed, different across seeds.
    again, _ = sample_with_iid(Q_MIN, Q_MAX, 256, seed=3)
    np.testing.assert_array_equal(qs, again)
    other, _ = sample_with_iid(Q_MIN, Q_MAX, 256, seed=4)
    assert not np.allclose(qs, other)
    # The iid stream is not the one that scrambles the Sobol points, nor the plain iid one.
    plain = sample_region(Q_MIN, Q_MAX, 256, seed=3, method="iid")
    assert not np.allclose(qs[256:], plain)
    # Prefix property: doubling the count only adds points.
    big, big_mask = sample_with_iid(Q_MIN, Q_MAX, 512, seed=3)
    np.testing.assert_array_equal(big[:256], qs[:256])
    np.testing.assert_array_equal(big[512:768], qs[256:])


def test_iid_only():
    qs, mask = sample_with_iid(Q_MIN, Q_MAX, 100, seed=5, method="iid")
    assert qs.shape == (100, 3) and mask.all()
    np.testing.assert_array_equal(qs, sample_region(Q_MIN, Q_MAX, 100, seed=5, method="iid"))


def test_iid_part_looks_uniform_and_independent():
    """Per coordinate, a Kolmogorov–Smirnov test; across coordinates, no correlation."""
    from scipy import stats

    lo, hi = np.zeros(4), np.ones(4)
    qs, mask = sample_with_iid(lo, hi, 4096, seed=11)
    iid = qs[mask]
    for j in range(4):
        assert stats.kstest(iid[:, j], "uniform").pvalue > 1e-3
    corr = np.corrcoef(iid.T) - np.eye(4)
    assert np.abs(corr).max() < 5 / math.sqrt(4096)
    # And no correlation with the Sobol points drawn beside them.
    cross = np.corrcoef(iid.T, qs[~mask].T)[:4, 4:]
    assert np.abs(cross).max() < 5 / math.sqrt(4096)


def test_sampling_rejects_bad_input():
    with pytest.raises(ValueError):
        sample_with_iid(Q_MIN, Q_MAX, 0, seed=0)
    with pytest.raises(ValueError):
        sample_with_iid(Q_MIN, Q_MAX, 8, seed=0, method="halton")


# --------------------------------------------------------------------------------------
# assess: the fields of one bound
# --------------------------------------------------------------------------------------
def _bound(name: str, per_sample: np.ndarray):
    from rctcert.bounds.constants import CONSTANT_BY_NAME, Bound

    kind = CONSTANT_BY_NAME[name].kind
    i = int(np.argmax(per_sample) if kind == "sup" else np.argmin(per_sample))
    return Bound(name, float(per_sample[i]), "vertex", "", {"sample": i, "q": {}}, per_sample)


def test_assess_a_sobol_plus_iid_bound():
    rng = np.random.default_rng(0)
    sobol = 5.0 - rng.random(1024) ** 8  # converges towards 5
    iid = 5.0 - rng.random(1024) ** 8
    b = _bound("M_max", np.concatenate([sobol, iid]))
    mask = np.arange(2048) >= 1024
    a = assess(b, mask, value=b.value * 1.01)  # a refined value, worse than the samples
    assert a.n_iid == 1024
    assert a.epsilon == scenario_epsilon(1024, 0.99)
    assert a.iid_worst == iid.max() <= b.value
    assert a.history == running_worst(sobol, "sup")  # over the Sobol points
    assert a.converged and a.last_change is not None and a.last_change < 0.01
    assert "‖M‖ exceeds" in a.statement and "over 1024 independent" in a.statement
    entry = a.entry()
    assert {"epsilon", "confidence", "converged", "history", "statement"} <= set(entry)
    assert entry["history"][-1] == [1024, float(sobol.max())]


def test_assess_flags_a_moving_inf_and_rejects_a_better_value():
    values = np.array([1.0, 0.9, 0.8, 0.5])  # the last doubling moved it 37 %
    b = _bound("sigma", values)
    a = assess(b, np.ones(4, dtype=bool))
    assert not a.converged and a.history == [(1, 1.0), (2, 0.9), (4, 0.5)]
    assert "σ falls below 0.5 kg·m²" in a.statement
    with pytest.raises(ValueError, match="better than the iid worst case"):
        assess(b, np.ones(4, dtype=bool), value=0.6)
