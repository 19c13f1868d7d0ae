"""Pointwise products (issue 12, docs/pointwise-products.md) against brute force and the sups.

At fixed configurations a dense random search over the parameter box (vertices, the
all-upper and all-lower vertices, interior points), the payload mass and position, the
velocity, trajectory, friction and disturbance sets evaluates each product with every
factor **at the same point** of those sets (pinocchio's model of the realisation, the
controller's own model, Ṁ_c by central differences): the engine's per-configuration
product must lie above every value found, and below the product of the factors' sups.
The thresholds that use them must not fall below what a closed-loop run needs, and with a
proof over q they must use the product of the proven sups.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from rctcert.bounds.constants import PRODUCT_BY_NAME, PRODUCTS, Bound, Witness
from rctcert.bounds.engine import BoundEngine
from rctcert.bounds.products import product_bounds
from rctcert.checks.adversarial import adversarial_scenarios
from rctcert.checks.models import (
    ControllerModel,
    Dynamics,
    Realisation,
    inertial_bodies,
    real_model,
)
from rctcert.checks.simulate import run_scenario
from rctcert.dynamics.symbolic import Basis
from rctcert.problem import Problem, resolve
from rctcert.report.shipped import shipped_specs
from rctcert.samples import sample_region
from rctcert.spec import load_spec
from rctcert.status import Method
from rctcert.theorems import gating, robustness, thresholds

ROOT = Path(__file__).resolve().parents[1]


def _engine(p: Problem) -> BoundEngine:
    r = p.robot
    return BoundEngine(p, Basis(r.model, r.payload_joint, r.payload_placement))


def _box(rng: np.random.Generator, half: np.ndarray, vertex: bool) -> np.ndarray:
    return half * (rng.choice([-1.0, 1.0], size=len(half)) if vertex
                   else rng.uniform(-1, 1, size=len(half)))


def brute_force_products(p: Problem, q: np.ndarray, draws: int, seed: int) -> dict[str, float]:
    """The largest value of each product found at q, every factor at the same point."""
    rng = np.random.default_rng(seed)
    u = p.spec.uncertainty
    x, (m_lo, m_hi), a = float(u.mass_scale), u.payload_mass, float(u.payload_offset)
    ctl = ControllerModel(p)
    mc, gc = ctl.mass(q), ctl.gravity(q)
    lam_c = np.linalg.eigvalsh(mc)
    chol = np.linalg.cholesky(mc)
    k = len(inertial_bodies(p.robot.model))
    h = p.viscous * p.qdot_max + p.coulomb
    best = dict.fromkeys(PRODUCT_BY_NAME, 0.0)
    for i in range(draws):
        vertex = i % 2 == 0
        if i < 2:  # the all-upper and all-lower vertices
            scales, mass = np.full(k, 1 + (x if i == 0 else -x)), float(m_hi if i == 0 else m_lo)
        else:
            scales = 1 + x * (rng.choice([-1.0, 1.0], size=k) if vertex
                              else rng.uniform(-1, 1, size=k))
            mass = float(rng.choice([m_lo, m_hi]) if vertex else rng.uniform(m_lo, m_hi))
        offset = _box(rng, np.full(3, a), vertex)
        dyn = Dynamics(real_model(p, Realisation(scales, mass, offset, p.viscous, p.coulomb,
                                                 "vertex")))
        m, g = dyn.mass(q), dyn.gravity(q)
        lam = np.linalg.eigvalsh(m)
        half = np.linalg.solve(chol, np.linalg.solve(chol, m).T)
        k_life = lam[-1] / lam_c[0]
        k_relax = float(np.linalg.eigvalsh(0.5 * (half + half.T))[-1])
        minv = 1 / lam[0]
        for _ in range(6):
            qdot = _box(rng, p.qdot_max, vertex or rng.random() < 0.5)
            qd_dot = _box(rng, p.qd_dot_max, vertex or rng.random() < 0.5)
            qd_ddot = _box(rng, p.qd_ddot_max, vertex or rng.random() < 0.5)
            cc = ctl.coriolis(q, qdot)
            dc = dyn.coriolis(q, qdot) - cc
            eps = 1e-6
            mcdot = (ctl.mass(q + eps * qdot) - ctl.mass(q - eps * qdot)) / (2 * eps)
            r = (m - mc) @ qd_ddot + dc @ qd_dot + (g - gc) + _box(rng, h, True)
            w = 0.0
            lam_m, vec = np.linalg.eigh(m)
            for d in (rng.normal(size=len(q)), vec[:, 0], -vec[:, 0], np.linalg.solve(m, r)):
                w = max(w, float(np.linalg.norm(np.linalg.solve(
                    m, r + u.disturbance * d / np.linalg.norm(d)))))
            got = {
                "life_CcMinv": k_life * np.linalg.norm(cc, 2) * minv,
                "life_dCMinvh": k_life * np.linalg.norm(dc, 2) * math.sqrt(minv),
                "life_sqrtM": k_life * math.sqrt(lam[-1]),
                "life_sqrtMw": k_life * math.sqrt(lam[-1]) * w,
                "relax_sqrtMc_dCMinv": k_relax * math.sqrt(lam_c[-1]) * np.linalg.norm(dc, 2)
                * minv,
                "relax_sqrtMc": k_relax * math.sqrt(lam_c[-1]),
                "relax_sqrtMc_w": k_relax * math.sqrt(lam_c[-1]) * w,
                "relax_McdotMcinv": k_relax * np.linalg.norm(mcdot, 2) / lam_c[0],
            }
            best = {n: max(best[n], float(v)) for n, v in got.items()}
    return best


@pytest.mark.parametrize(("name", "n_q", "draws"), [("planar_2link", 6, 120), ("ur5", 3, 60)])
def test_products_above_brute_force_and_below_the_product_of_sups(specs_dir, name: str,
                                                                  n_q: int, draws: int) -> None:
    p = resolve(load_spec(specs_dir / f"{name}.toml"))
    engine = _engine(p)
    qs = sample_region(p.q_min, p.q_max, 64, seed=3)
    bounds = engine.run(qs, workers=1)
    products = product_bounds(bounds, qs, p.joint_names)
    for d in PRODUCTS:
        b = products[d.name]
        assert b.method in (Method.SOUND, Method.SAMPLED)
        assert b.product_of_sups is not None
        assert b.value <= b.product_of_sups * (1 + 1e-12), d.name
        assert b.value == pytest.approx(b.per_sample.max())
    # Where the products are largest, and one random configuration: brute force there.
    picks = {int(np.argmax(products[d.name].per_sample)) for d in PRODUCTS}
    picks = sorted(picks)[:n_q - 1] + [7]
    for j, i in enumerate(picks):
        found = brute_force_products(p, qs[i], draws, seed=20 + j)
        for d in PRODUCTS:
            mine = products[d.name].per_sample[i]
            tol = 1e-7 if d.name == "relax_McdotMcinv" else 1e-9  # Ṁ_c by differences
            assert found[d.name] <= mine * (1 + tol), (name, i, d.name, found[d.name], mine)
        # Where every factor peaks at the all-upper vertex the product is attained there
        # (M_c carries no uncertainty; the payload position only where the cube is a point).
        if float(p.spec.uncertainty.payload_offset) == 0:
            for key in ("life_sqrtM", "relax_sqrtMc"):
                assert found[key] == pytest.approx(products[key].per_sample[i], rel=1e-9)


def test_thresholds_use_the_products_only_where_the_proof_allows(specs_dir) -> None:
    p = resolve(load_spec(specs_dir / "ur5.toml"))
    qs = sample_region(p.q_min, p.q_max, 64, seed=0)
    bounds = _engine(p).run(qs, workers=1)
    sups = {k: b.value for k, b in bounds.items()}
    prods = {k: b.value for k, b in product_bounds(bounds, qs, p.joint_names).items()}
    rob = robustness(sups, ultimate_bound=0.2)
    alpha = {k: r.alpha for k, r in rob.items()}
    old = thresholds(sups, mu=2.0, alpha=alpha, n=6)
    new = thresholds({**sups, **prods}, mu=2.0, alpha=alpha, n=6)
    for key in ("k_1", "k_life", "k_relax"):
        assert new[key].terms.keys() == old[key].terms.keys()
        for term, v in new[key].terms.items():
            assert v <= old[key].terms[term] * (1 + 1e-12), (key, term)
        assert new[key].value < old[key].value
    # Samson's original, the frozen gain, the printed forms and Corollary 2 are unchanged.
    for key in ("k_original", "k_1_frozen", "k_1_printed", "k_life_printed", "k_cor2"):
        assert new[key].terms == old[key].terms, key
    # By hand: k_relax's w term is α·κ_relax√‖M_c‖‖w‖ at the worst state.
    assert new["k_relax"].terms["κ_relax·α‖w‖√‖M_c‖"] == pytest.approx(
        alpha["k_relax"] * prods["relax_sqrtMc_w"])
    # Some products but not all: no product is used.
    partial = {**sups, "relax_sqrtMc_w": prods["relax_sqrtMc_w"]}
    assert thresholds(partial, mu=2.0, alpha=alpha, n=6)["k_relax"].terms == old["k_relax"].terms


def test_with_a_proof_the_thresholds_use_the_proven_sups() -> None:
    from test_prove_pipeline import proven_run

    cert = proven_run().certificate.data
    used = {k: b["value"] for k, b in cert["bounds"].items() if b.get("used", True)}
    for name in PRODUCT_BY_NAME:
        assert cert["bounds"][name]["used"] is False
        assert name not in used
    assert cert["pointwise"]["used"] is False
    assert not set(PRODUCT_BY_NAME) & set(cert["basis"]["proof"]["sampled"])
    rob = robustness(used, ultimate_bound=cert["gains"]["by_theorem"]["k_relax"][
        "ultimate_bound"])
    ths = thresholds(used, mu=cert["gains"]["mu"], alpha={k: r.alpha for k, r in rob.items()},
                     n=cert["robot"]["dof"])
    for key in ("k_1", "k_life", "k_relax", "k_original"):
        assert cert["thresholds"][key]["value"] == pytest.approx(ths[key].value, rel=1e-12)
    # The pointwise products would have given a lower k_relax: they really were left out.
    everything = {k: b["value"] for k, b in cert["bounds"].items()}
    lower = thresholds(everything, mu=cert["gains"]["mu"],
                       alpha={k: r.alpha for k, r in rob.items()}, n=cert["robot"]["dof"])
    assert lower["k_relax"].value < cert["thresholds"]["k_relax"]["value"]


def _witness_bounds(cert: dict) -> dict[str, Bound]:
    return {name: Bound(name, float(b["value"]), b["method"], b["basis"],
                        Witness(int(b["at"].get("sample", -1)), dict(b["at"]["q"])),
                        np.zeros(1))
            for name, b in cert["bounds"].items() if name in ("w_max", "dC_max")}


@pytest.mark.parametrize("spec", [s.stem for s in shipped_specs(ROOT / "specs")])
def test_no_run_fails_at_the_shipped_thresholds(spec: str) -> None:
    """Every random and adversarial scenario passes at each theorem's shipped threshold.

    A threshold below k_empirical would be a refuted proof: at the threshold every run
    must pass (k_empirical is the bisection of the same runs, reports/README.md).
    """
    cert = json.loads((ROOT / "reports" / spec / "certificate.json").read_text())
    p = resolve(load_spec(ROOT / "specs" / f"{spec}.toml"))
    adv = adversarial_scenarios(p, _witness_bounds(cert))
    mu = float(cert["gains"]["mu"])
    gate = gating("best", {k: type("T", (), {"value": cert["thresholds"][k]["value"]})()
                           for k in ("k_life", "k_relax", "k_original")})
    entry = cert["gains"]["by_theorem"][gate]
    metric = "M" if gate == "k_life" else "M_c"
    kv = cert["thresholds"][gate]["value"]
    for seed in (0, 1, 2, 3, *adv):
        tr = run_scenario(p, kv, mu, entry["alpha"], seed, metric=metric,
                          sigma=cert["bounds"][entry["sigma_bound"]]["value"],
                          scenario=adv.get(seed))
        assert tr.passed, (spec, gate, kv, seed, tr.checks)
