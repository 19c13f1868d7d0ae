"""The ‖w‖ bounds against brute force with pinocchio (issue 12).

At fixed configurations, a dense random search over the parameter box (vertices and
interior), the payload mass, the velocity, desired-velocity and desired-acceleration
boxes (vertices and interior), the friction box and the disturbance ball computes
``w = M(θ)⁻¹ r`` exactly with pinocchio's model of the realisation (``real_model``). The
Neumann split must lie above every value found, and the engine's ``w_max`` (the smaller of
the split and the norm inequality) must not exceed the norm inequality.
"""

from __future__ import annotations

import numpy as np
import pytest

from rctcert.bounds.engine import BoundEngine
from rctcert.checks.models import (
    ControllerModel,
    Dynamics,
    Realisation,
    inertial_bodies,
    real_model,
)
from rctcert.dynamics.symbolic import Basis
from rctcert.problem import Problem, resolve
from rctcert.spec import load_spec


def _problem(specs_dir, name: str) -> Problem:
    return resolve(load_spec(specs_dir / f"{name}.toml"))


def _engine(p: Problem) -> BoundEngine:
    r = p.robot
    return BoundEngine(p, Basis(r.model, r.payload_joint, r.payload_placement))


def _box(rng: np.random.Generator, half: np.ndarray, vertex: bool) -> np.ndarray:
    if vertex:
        return half * rng.choice([-1.0, 1.0], size=len(half))
    return half * rng.uniform(-1, 1, size=len(half))


def brute_force_w(p: Problem, q: np.ndarray, draws: int, seed: int) -> float:
    """The largest ‖M(θ)⁻¹ r‖ found at q over random points of every set."""
    rng = np.random.default_rng(seed)
    u = p.spec.uncertainty
    x, (m_lo, m_hi) = float(u.mass_scale), u.payload_mass
    ctl = ControllerModel(p)
    mc, gc = ctl.mass(q), ctl.gravity(q)
    n_bodies = len(inertial_bodies(p.robot.model))
    h = p.viscous * p.qdot_max + p.coulomb
    best = 0.0
    for i in range(draws):
        vertex = i % 2 == 0  # alternate: vertices of every box, and interior points
        scales = 1 + (x * rng.choice([-1.0, 1.0], size=n_bodies) if vertex
                      else x * rng.uniform(-1, 1, size=n_bodies))
        mass = float(rng.choice([m_lo, m_hi]) if vertex else rng.uniform(m_lo, m_hi))
        real = Realisation(scales, mass, np.zeros(3), p.viscous, p.coulomb, "vertex")
        dyn = Dynamics(real_model(p, real))
        m = dyn.mass(q)
        g = dyn.gravity(q)
        # Several velocity/acceleration/friction/disturbance draws per realisation.
        for _ in range(8):
            qdot = _box(rng, p.qdot_max, vertex or rng.random() < 0.5)
            qd_dot = _box(rng, p.qd_dot_max, vertex or rng.random() < 0.5)
            qd_ddot = _box(rng, p.qd_ddot_max, vertex or rng.random() < 0.5)
            fric = _box(rng, h, True)
            dist = rng.normal(size=len(q))
            dist *= u.disturbance / np.linalg.norm(dist)
            dc = dyn.coriolis(q, qdot) - ctl.coriolis(q, qdot)
            r = (m - mc) @ qd_ddot + dc @ qd_dot + (g - gc) + fric + dist
            w = np.linalg.solve(m, r)
            # The worst disturbance for this (θ, r): along M⁻¹'s pull on r, plus the
            # weakest direction of M (both are in the ball).
            lam, vec = np.linalg.eigh(m)
            for d_dir in (w / max(np.linalg.norm(w), 1e-300), vec[:, 0], -vec[:, 0]):
                r2 = r - dist + u.disturbance * (m @ d_dir) / np.linalg.norm(m @ d_dir)
                best = max(best, float(np.linalg.norm(np.linalg.solve(m, r2))))
            best = max(best, float(np.linalg.norm(w)))
    return best


@pytest.mark.parametrize(("name", "n_q", "draws"), [("planar_2link", 6, 400), ("ur5", 2, 150)])
def test_split_above_brute_force_and_below_norm(specs_dir, name: str, n_q: int,
                                                draws: int) -> None:
    p = _problem(specs_dir, name)
    engine = _engine(p)
    rng = np.random.default_rng(1)
    qs = rng.uniform(p.q_min, p.q_max, size=(64, p.robot.dof))
    vals = engine.evaluate(qs).values
    split = vals["_w_split"].sum(axis=1)
    assert np.all(vals["w_max"] <= vals["_w_norm"] * (1 + 1e-12))
    assert np.all(vals["w_max"] <= split * (1 + 1e-12))
    # Tighter on every sample, and by a real factor at the worst.
    assert np.all(split < vals["_w_norm"])
    assert vals["w_max"].max() < 0.5 * vals["_w_norm"].max()
    # The configurations where the split is largest relative to the norm bound, and the
    # worst one: brute force there.
    order = np.argsort(-split)[:n_q]
    for j, i in enumerate(order):
        found = brute_force_w(p, qs[i], draws, seed=10 + j)
        assert found <= split[i], (name, i, found, split[i])
        assert found <= vals["w_max"][i]


def test_split_parts_add_up_and_certificate_keeps_both(specs_dir) -> None:
    p = _problem(specs_dir, "planar_2link")
    engine = _engine(p)
    qs = np.random.default_rng(2).uniform(p.q_min, p.q_max, size=(128, 2))
    bounds = engine.run(qs, workers=1)
    w = bounds["w_max"]
    assert w.split is not None and w.terms is not None
    assert w.split["Neumann split"] == pytest.approx(
        sum(v for k, v in w.split.items() if k.startswith("M⁻¹")), rel=1e-12)
    assert w.value == pytest.approx(min(w.split["Neumann split"], w.split["norm inequality"]),
                                    rel=1e-12)
    assert w.split["Neumann split"] < w.split["norm inequality"]
    assert "Neumann split" in w.basis and "norm inequality" in w.basis
