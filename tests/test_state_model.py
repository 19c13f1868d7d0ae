"""The checks' state matrices: the screening shortcuts give the full evaluation's numbers.

``StateModel.cor2`` (screening) takes M alone at rest and reuses each configuration's
terms across calls; ``StateModel.evaluate`` evaluates everything afresh. Both must give the
same M, M_c and C_c bit for bit (the same functions on the same inputs), whatever the
cache holds.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import rctcert.checks.state_model as sm
from rctcert.checks.state_model import StateModel
from rctcert.problem import resolve
from rctcert.spec import load_spec


@pytest.fixture(scope="module")
def ur5_model(specs_dir: Path) -> StateModel:
    return StateModel(resolve(load_spec(specs_dir / "ur5.toml")))


def states(model: StateModel, seed: int, at_rest: bool):
    """12 states over 4 configurations (repeated, as the block-wise search has them)."""
    rng = np.random.default_rng(seed)
    p = model.problem
    q = np.repeat(rng.uniform(p.q_min, p.q_max, (4, model.n)), 3, axis=0)
    qdot = np.zeros_like(q) if at_rest else rng.uniform(-p.qdot_max, p.qdot_max, q.shape)
    scales = rng.uniform(0.8, 1.2, (len(q), model.n_bodies))
    mass = rng.uniform(0.0, 1.0, len(q))
    offset = np.zeros((len(q), 3))
    return q, qdot, scales, mass, offset


@pytest.mark.parametrize("at_rest", [True, False])
@pytest.mark.parametrize("cache_doubles", [sm.SCREEN_CACHE_DOUBLES, 1])
def test_screening_matrices_equal_the_full_evaluation(ur5_model, monkeypatch, at_rest,
                                                      cache_doubles) -> None:
    monkeypatch.setattr(sm, "SCREEN_CACHE_DOUBLES", cache_doubles)  # 1: cleared each call
    ur5_model._screen_cache.clear()
    for seed in range(3):  # the second and third calls meet a filled (or cleared) cache
        args = states(ur5_model, seed % 2, at_rest)
        quick = ur5_model.cor2(*args)
        full = ur5_model.evaluate(*args)
        for a, b in ((quick.M, full.M), (quick.Mc, full.Mc), (quick.Cc, full.Cc)):
            assert np.array_equal(a, b)
        if not at_rest:
            assert np.abs(quick.Cc).max() > 0  # the velocity path is exercised
    if cache_doubles == 1:
        assert len(ur5_model._screen_cache) <= 4  # never more than one call's configurations
