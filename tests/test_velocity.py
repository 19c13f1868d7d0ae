"""The velocity box's grouped bound (issue 13) against brute-force vertex enumeration.

On random Christoffel-like batches (n up to 10, many seeds) and on generated serial chains
(``benchmarks/bench_dof.py``'s ``chain_urdf``) with the budget forced low, the grouped
bound must lie above the exact vertex maximum (computed independently with numpy's SVD
over every vertex), and the value reported as attained must be the value at the vertex it
names, hence at most the exact maximum. Tolerances: 1e-12 relative (rounding of the
norms; the bound itself is a sum of exact maxima).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from rctcert.bounds.engine import BoundEngine
from rctcert.bounds.residual import ResidualBound
from rctcert.bounds.velocity import VelocityBox
from rctcert.bounds.vertices import box_vertices
from rctcert.dynamics.symbolic import Basis
from rctcert.problem import Problem, resolve
from rctcert.spec import load_spec
from rctcert.status import Method

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from bench_dof import SPEC, chain_urdf  # noqa: E402

RTOL = 1e-12


def f_brute(x: np.ndarray, w: np.ndarray, v: np.ndarray, reduce: str, sym: bool
            ) -> np.ndarray:
    """``reduce_l w_l ‖Σ_j v_j x[:, l, :, :, j]‖`` at velocities ``v`` (P, n): (N, P)."""
    a = np.einsum("nlijk,pk->nplij", x, v)
    if sym:
        a = 0.5 * (a + np.swapaxes(a, -1, -2))
    norms = np.linalg.norm(a, ord=2, axis=(-2, -1)) * w
    return norms.sum(axis=2) if reduce == "sum" else norms.max(axis=2)


def random_case(seed: int, n: int, n_l: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    half = rng.uniform(0.3, 2.0, n)
    half[rng.random(n) < 0.1] = 0.0  # some joints locked in velocity
    decay = 0.75 ** rng.permutation(n)  # joints of unequal weight, in any order
    x = rng.normal(size=(12, n_l, n, n, n)) * decay
    return half, x, rng.uniform(0.1, 1.0, n_l)


@pytest.mark.parametrize("seed", range(24))
@pytest.mark.parametrize(("reduce", "sym", "n_l"), [("sum", False, 1), ("sum", True, 1),
                                                    ("sum", False, 3), ("max", False, 3)])
def test_grouped_bound_is_above_every_vertex(seed, reduce, sym, n_l) -> None:
    n = 3 + seed % 8  # 3..10 joints
    half, x, w = random_case(seed, n, n_l)
    every = box_vertices(half)
    exact = f_brute(x, w, every, reduce, sym).max(axis=1)
    for budget in (1, 4, 16, 64):
        box = VelocityBox(half, budget * n_l)
        res = box.sup(x, w, reduce=reduce, symmetric=sym)
        assert np.all(res.value >= exact * (1 - RTOL))
        assert np.all(res.attained <= exact * (1 + RTOL))
        at = f_brute(x, w, box.vertex(res.index), reduce, sym)  # (N, N)
        np.testing.assert_allclose(res.attained, np.diagonal(at), rtol=1e-10)
        if res.exact:
            np.testing.assert_allclose(res.value, exact, rtol=1e-10)


def test_grouped_bound_tightens_with_the_budget() -> None:
    half, x, w = random_case(3, 10, 1)
    values = [VelocityBox(half, b).sup(x, w).value for b in (1, 8, 64, 512)]
    for looser, tighter in zip(values, values[1:], strict=False):
        assert np.all(tighter <= looser * (1 + RTOL))


def test_vertex_index_round_trip() -> None:
    half = np.array([1.0, 0.0, 2.0, 0.5, 3.0])
    box = VelocityBox(half, 10**6)
    every = box_vertices(half)
    np.testing.assert_array_equal(box.vertex(np.arange(len(every))), every)
    signs = np.sign(every + (half == 0))  # ±1 at active joints
    np.testing.assert_array_equal(box.index_of(signs), np.arange(len(every)))
    np.testing.assert_array_equal(box.index_of(-signs), np.arange(len(every)))


# -- on generated chains -------------------------------------------------------------------
def chain_problem(tmp_path: Path, n: int) -> Problem:
    (tmp_path / f"chain{n}.urdf").write_text(chain_urdf(n), encoding="utf-8")
    spec = tmp_path / "spec.toml"
    spec.write_text(f'robot = "chain{n}.urdf"\n' + SPEC.format(n=n, samples=64),
                    encoding="utf-8")
    return resolve(load_spec(spec))


def engine(p: Problem, budget: int) -> BoundEngine:
    r = p.robot
    return BoundEngine(p, Basis(r.model, r.payload_joint, r.payload_placement),
                       velocity_budget=budget)


@pytest.mark.parametrize("n", [5, 8])
def test_chain_sound_bounds_above_exact(tmp_path, n) -> None:
    p = chain_problem(tmp_path, n)
    qs = np.random.default_rng(n).uniform(p.q_min, p.q_max, size=(24, n))
    exact_e, low_e = engine(p, 10**6), engine(p, 8)
    exact = exact_e.run(qs, workers=1)
    low = low_e.run(qs, workers=1)
    assert exact_e.velocity.exact(exact_e.dc_norms) and not low_e.dc_velocity_exact
    for name in ("Cc_max", "Mcdot_max", "dC_max", "w_max"):
        assert np.all(low[name].per_sample >= exact[name].per_sample * (1 - RTOL)), name
        assert low[name].method == Method.SOUND
        assert "grouped bound" in low[name].basis
    for name in ("Cc_max", "Mcdot_max"):
        assert exact[name].method == Method.VERTEX
        att = low[name].attained
        assert att is not None and att <= exact[name].value * (1 + RTOL)
    # The attained ΔC is at a real vertex of both boxes: at most the exact vertex maximum
    # when the parameter box is enumerated too, else at most the (sound) exact-velocity one.
    assert low["dC_max"].attained <= exact["dC_max"].value * (1 + RTOL)
    # Every other constant does not depend on the velocity box.
    for name in ("M_max", "sigma", "Mc_max", "sigma_c", "kappa_life", "kappa_relax"):
        np.testing.assert_array_equal(low[name].per_sample, exact[name].per_sample)


def test_twelve_joints_run_within_budget(tmp_path, monkeypatch) -> None:
    """The 12-joint chain through the engine directly (the CLI run takes > 30 s).

    Without compiling the 12-joint model: gcc takes minutes on it on a cold cache (a CI
    machine), and 16 configurations evaluate as well through CasADi's own evaluator.
    """
    monkeypatch.setenv("RCTCERT_NO_COMPILE", "1")
    p = chain_problem(tmp_path, 12)
    e = engine(p, 1024)
    assert e.chunk_size() < 256
    qs = np.random.default_rng(0).uniform(p.q_min, p.q_max, size=(16, 12))
    b = e.run(qs, workers=1)
    for name in ("Cc_max", "Mcdot_max", "dC_max"):
        assert b[name].method == Method.SOUND
        assert np.isfinite(b[name].value) and b[name].attained is not None
        assert b[name].attained <= b[name].value * (1 + RTOL)
        assert b[name].at.qdot is not None
        assert set(np.abs(list(b[name].at.qdot.values()))) <= {2.0}


# -- the split's sup‖A(ΔM q̈_d + Δg)‖ ----------------------------------------------------------
def _split_case(seed: int, n: int = 4, k: int = 3):
    rng = np.random.default_rng(seed)
    radii = rng.uniform(0.1, 0.4, k)
    accel = rng.uniform(1.0, 4.0, n)

    def rb(exact_vectors: int) -> ResidualBound:
        return ResidualBound(x=0.2, m_lo=0.0, m_hi=0.0, radii=radii, accel_max=accel,
                             velocity_vertices=box_vertices(np.ones(n)), qd_dot_norm=1.0,
                             friction=np.ones(n), disturbance=0.0,
                             exact_vectors=exact_vectors, params_exact=True)

    b = 5
    args = (rng.normal(size=(b, n, n)), rng.normal(size=(b, n, n)),
            rng.normal(size=(b, k, n, n)), rng.normal(size=(b, n)), rng.normal(size=(b, k, n)))
    return rb, radii, accel, args


def _split_reference(radii, accel, a, dm, mats, dg, grav) -> np.ndarray:
    """sup‖AΔM q̈_d‖ + sup‖AΔg‖ by enumerating every (q̈_d, θ) vertex with numpy."""
    from rctcert.bounds.vertices import sign_patterns

    thetas = sign_patterns(len(radii)) * radii  # (S, k)
    acc = box_vertices(accel)  # (P, n)
    dms = dm[:, None] + np.einsum("sk,bkij->bsij", thetas, mats)  # (B, S, n, n)
    m = np.linalg.norm(np.einsum("bij,bsjl,pl->bspi", a, dms, acc), axis=-1).max(axis=(1, 2))
    dgs = dg[:, None] + np.einsum("sk,bki->bsi", thetas, grav)
    g = np.linalg.norm(np.einsum("bij,bsj->bsi", a, dgs), axis=-1).max(axis=1)
    return m + g


@pytest.mark.parametrize("seed", range(6))
def test_split_accel_part_is_the_sum_of_both_sups(seed) -> None:
    """The path without the joint (q̈_d, θ) enumeration is sup‖AΔM q̈_d‖ + sup‖AΔg‖ over the
    real parameter box (±r, not ±1), exactly where both enumerate; the grouped path (budget
    forced low) lies above it; the joint enumeration lies below it."""
    rb, radii, accel, args = _split_case(seed)
    ref = _split_reference(radii, accel, *args)
    np.testing.assert_allclose(rb(10**6)._param_accel(*args, joint=False), ref, rtol=1e-10)
    low = rb(4)._param_accel(*args, joint=False)
    assert np.all(low >= ref * (1 - RTOL))
    assert np.all(rb(10**6)._param_accel(*args, joint=True) <= ref * (1 + RTOL))


def test_parameter_patterns_are_built_only_when_read() -> None:
    """21 parameter directions (a 20-joint chain with a payload): 2^21 × 21 patterns are
    350 MB, and above the budgets nothing enumerates them, so nothing builds them."""
    from rctcert.bounds.vertices import sign_patterns

    n, k = 3, 21
    radii = np.full(k, 0.2)
    rb = ResidualBound(x=0.2, m_lo=0.0, m_hi=0.0, radii=radii, accel_max=np.ones(n),
                       velocity_vertices=box_vertices(np.ones(n)), qd_dot_norm=1.0,
                       friction=np.ones(n), disturbance=0.0, exact_vectors=4096,
                       params_exact=False)
    assert not rb.joint_exact and rb._patterns is None
    small = ResidualBound(x=0.2, m_lo=0.0, m_hi=0.0, radii=radii[:3], accel_max=np.ones(n),
                          velocity_vertices=box_vertices(np.ones(n)), qd_dot_norm=1.0,
                          friction=np.ones(n), disturbance=0.0, exact_vectors=4096,
                          params_exact=True)
    assert small.joint_exact  # 8 patterns × 8 q̈_d vertices: the joint enumeration
    np.testing.assert_array_equal(small.patterns, sign_patterns(3) * radii[:3])


@pytest.mark.parametrize("k", [0, 1, 3])
def test_split_joint_enumeration_is_every_vertex(k) -> None:
    """The joint (q̈_d, θ) enumeration (the C Gray-code walk) against numpy over every
    vertex of both boxes at once; k = 0 is a model with no uncertain parameter."""
    from rctcert.bounds.vertices import sign_patterns

    rb, radii, accel, (a, dm, mats, dg, grav) = _split_case(10 + k, k=k)
    thetas = sign_patterns(k) * radii  # (S, k)
    acc = box_vertices(accel)
    acc = np.vstack([acc, -acc])  # every q̈_d vertex
    dms = dm[:, None] + np.einsum("sk,bkij->bsij", thetas, mats)  # (B, S, n, n)
    dgs = dg[:, None] + np.einsum("sk,bki->bsi", thetas, grav)  # (B, S, n)
    vecs = np.einsum("bij,bsjl,pl->bspi", a, dms, acc) + np.einsum("bij,bsj->bsi", a,
                                                                   dgs)[:, :, None]
    ref = np.linalg.norm(vecs, axis=-1).max(axis=(1, 2))
    bound = rb(10**6)
    assert bound.joint_exact
    np.testing.assert_allclose(bound._param_accel(a, dm, mats, dg, grav, joint=True), ref,
                               rtol=1e-12)
