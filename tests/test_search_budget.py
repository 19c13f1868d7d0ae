"""The searches' cheaper evaluation and work budget (issue 13) against the full engine.

``BoundEngine.evaluate(need=...)`` must give the named constants exactly as the full
evaluation does (the same arithmetic, parts skipped), on the exact and on the grouped
velocity paths; the ‖w‖ and product searches must give the same result with a budget that
does not bind, and with one that binds must stop, say so, and still report the engine's
own value at the configuration returned (re-evaluated here), which lies above a brute-force
search over every other set at that configuration (tests/test_pointwise.py's).
"""

from __future__ import annotations

import numpy as np
import pytest
from test_pointwise import brute_force_products

from rctcert.bounds.constants import PRODUCT_BY_NAME, PRODUCTS
from rctcert.bounds.engine import BoundEngine
from rctcert.bounds.products import product_bounds, product_values
from rctcert.dynamics.symbolic import Basis
from rctcert.problem import Problem, resolve
from rctcert.refine import direct, refine
from rctcert.refine.direct import BUDGET_BASIS, BUDGET_NOTE, evaluate_unique, pattern_search
from rctcert.refine.products import refine_products
from rctcert.samples import sample_region
from rctcert.spec import load_spec


def _engine(p: Problem, **kw: int) -> BoundEngine:
    r = p.robot
    return BoundEngine(p, Basis(r.model, r.payload_joint, r.payload_placement), **kw)


@pytest.mark.parametrize("velocity_budget", [None, 8])
def test_evaluate_need_equals_the_full_evaluation(specs_dir, velocity_budget) -> None:
    p = resolve(load_spec(specs_dir / "ur5.toml"))
    engine = _engine(p) if velocity_budget is None else _engine(
        p, velocity_budget=velocity_budget)
    assert velocity_budget is None or not engine.velocity.exact(1)  # the grouped path
    qs = sample_region(p.q_min, p.q_max, 12, seed=5)
    full = engine.evaluate(qs)
    needs = [("w_max",), ("dC_max",), ("Cc_max", "Mcdot_max"), ("kappa_relax", "M_max")]
    needs += [tuple(sorted({f for f, _ in d.factors})) for d in PRODUCTS]
    for need in needs:
        part = engine.evaluate(qs, need=need)
        for k in need:
            np.testing.assert_array_equal(part.values[k], full.values[k], err_msg=k)
            for key, w in full.witness.get(k, {}).items():
                np.testing.assert_array_equal(part.witness[k][key], w, err_msg=k)
    # Repeated rows are evaluated once and copied back, in chunks: the same values.
    for size in (256, 5):
        engine.chunk_size = lambda size=size: size  # type: ignore[method-assign]
        got = evaluate_unique(engine, np.vstack([qs[3:], qs[:6]]), ("w_max",))["w_max"]
        np.testing.assert_array_equal(got, np.concatenate([full.values["w_max"][3:],
                                                           full.values["w_max"][:6]]))


def test_w_search_budget(specs_dir) -> None:
    p = resolve(load_spec(specs_dir / "ur5.toml"))
    engine = _engine(p)
    qs = sample_region(p.q_min, p.q_max, 64, seed=2)
    w = engine.evaluate(qs).values["w_max"]
    idx = np.argsort(-w)[:3]
    free = pattern_search(engine, qs[idx], w[idx], 20, budget=np.inf)
    same = pattern_search(engine, qs[idx], w[idx], 20)  # the default budget: not binding
    assert not free[3] and not same[3]
    np.testing.assert_array_equal(free[0], same[0])
    np.testing.assert_array_equal(free[1], same[1])
    assert free[2] == same[2] > 1
    one_batch = 3 * 2 * p.robot.dof * engine.eigenproblems_per_configuration()
    q, val, batches, capped = pattern_search(engine, qs[idx], w[idx], 20, budget=one_batch)
    assert capped and batches == 1
    assert np.all(val >= w[idx])
    assert np.all((q >= p.q_min) & (q <= p.q_max))
    np.testing.assert_array_equal(engine.evaluate(q).values["w_max"][val > w[idx]],
                                  val[val > w[idx]])  # the engine's value where it moved
    assert np.all(free[1] >= val)  # more work never finds less


def test_w_refinement_says_when_its_search_was_capped(specs_dir, monkeypatch) -> None:
    p = resolve(load_spec(specs_dir / "planar_2link.toml"))
    engine = _engine(p)
    qs = sample_region(p.q_min, p.q_max, 64, seed=4)
    bounds = engine.run(qs, workers=1)
    free = refine(engine, bounds, qs, names=["w_max"], workers=1)["w_max"]
    monkeypatch.setattr(direct, "BUDGET", 4 * 4 * engine.eigenproblems_per_configuration())
    r = refine(engine, bounds, qs, names=["w_max"], workers=1)["w_max"]
    assert BUDGET_NOTE in r.status and BUDGET_NOTE not in free.status
    assert r.refined_by is not None and BUDGET_BASIS in r.refined_by
    assert free.refined_by is None
    q = np.array([r.refined_q[j] for j in p.joint_names])  # type: ignore[index]
    assert engine.evaluate(q[None, :]).values["w_max"][0] == r.refined
    assert bounds["w_max"].value <= r.value <= free.value


def test_products_budget(specs_dir) -> None:
    p = resolve(load_spec(specs_dir / "planar_2link.toml"))
    engine = _engine(p)
    qs = sample_region(p.q_min, p.q_max, 64, seed=3)
    products = product_bounds(engine.run(qs, workers=1), qs, p.joint_names)
    free = refine_products(engine, products, qs, max_iter=30, budget=np.inf)
    same = refine_products(engine, products, qs, max_iter=30)
    starts = 4 * len(PRODUCTS)
    capped = refine_products(engine, products, qs, max_iter=30,
                             budget=2 * starts * 4 * engine.eigenproblems_per_configuration())
    for name, r in capped.items():
        assert same[name].value == free[name].value
        assert BUDGET_NOTE not in same[name].status
        assert BUDGET_NOTE in r.status and "2 batches" in r.status
        assert r.refined_by is not None and BUDGET_BASIS in r.refined_by
        assert same[name].refined_by is not None and BUDGET_BASIS not in same[name].refined_by
        assert r.value >= products[name].value
        assert free[name].value >= r.refined  # more work never finds less here
        q = np.array([r.refined_q[j] for j in p.joint_names]) if r.refined_q else None
        assert q is not None
        d = PRODUCT_BY_NAME[name]
        at = engine.evaluate(q[None, :]).values
        assert product_values(at, d)[0] == pytest.approx(r.refined, rel=1e-12)
    # Soundness at a configuration the capped search returned: above brute force there.
    r = capped["life_sqrtMw"]
    q = np.array([r.refined_q[j] for j in p.joint_names])
    brute = brute_force_products(p, q, 120, seed=0)
    assert r.refined >= brute["life_sqrtMw"] * (1 - 1e-9)


def test_products_grouped_in_the_refinement_pool(specs_dir) -> None:
    """The products' searches split into groups and run by ``refine`` (in its pool) give
    the values of one search over all products: a start's path does not depend on the
    other starts of its batch. The groups cover every product once, ‖w‖'s first."""
    from rctcert.refine.products import search_groups

    groups = search_groups(d.name for d in PRODUCTS)
    assert sorted(n for g in groups for n in g) == sorted(d.name for d in PRODUCTS)
    assert all("w_max" in {f for f, _ in PRODUCT_BY_NAME[n].factors} for n in groups[0])
    p = resolve(load_spec(specs_dir / "planar_2link.toml"))
    engine = _engine(p)
    qs = sample_region(p.q_min, p.q_max, 64, seed=3)
    bounds = engine.run(qs, workers=1)
    products = product_bounds(bounds, qs, p.joint_names)
    together = refine_products(engine, products, qs)
    for workers in (1, 2):
        refs = refine(engine, {**bounds, **products}, qs, workers=workers)
        assert list(refs)[-len(PRODUCTS):] == [d.name for d in PRODUCTS]
        for name, r in together.items():
            assert (refs[name].value, refs[name].refined_q) == (r.value, r.refined_q)
