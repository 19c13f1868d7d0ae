"""NLP refinement of the sampled worst cases (rctcert.refine).

* On the planar two-link arm the refined bounds equal the closed-form extremes over the
  region (``tests/closed_form.py``, independent of rctcert) to 1e-8, for every controller
  model.
* On every bundled arm, refinement never makes a bound better than the samples (sup: not
  smaller; inf: not larger), the reported refined value is the engine's own value at the
  refined configuration, and the NLP's optimum does not exceed it (the NLP is a
  restriction of what the engine computes).
* (slow) On ur5 and panda, refining from 256 samples reaches within 0.5 % of the worst
  case of many more plain samples (``benchmarks/bench_refine.py`` runs 65 536).
"""

from __future__ import annotations

import functools
from dataclasses import replace
from pathlib import Path

import closed_form as cf
import numpy as np
import pytest
import scipy.linalg
from scipy.optimize import minimize_scalar

import rctcert.refine as rf
import rctcert.refine.driver as rf_driver
import rctcert.refine.problems as rf_problems
from rctcert.bounds.constants import CONSTANT_BY_NAME
from rctcert.bounds.engine import BoundEngine
from rctcert.dynamics.symbolic import Basis
from rctcert.problem import resolve
from rctcert.refine import NOT_REFINED, Refinement, refine, refined_values, spread_starts
from rctcert.robot.catalog import BUNDLED
from rctcert.samples import sample_region
from rctcert.spec import Spec, parse_spec

TOL = {
    # Refined vs the closed-form extreme. The NLP converges to IPOPT's tol (1e-10) at a
    # smooth interior extremum, where the value's error is quadratic in q's; the engine
    # then re-evaluates at that q. 1e-8 is the requirement.
    "closed_form": 1e-8,
    # The reference itself: a 20001-point grid in q2 refined by a bounded scalar search to
    # 1e-12 in q2, i.e. ~1e-13 relative in value at a smooth extremum.
    "reference_above": 1e-10,
    # NLP optimum vs the engine at the NLP's point: the NLP is a restriction (vertex held
    # fixed) of what the engine computes, up to IPOPT's feasibility (‖x‖² = 1 to ~1e-10).
    "nlp_vs_engine": 1e-7,
    # Refined vs sampled: refinement starts at the sampled worst configuration and only
    # climbs; roundoff only.
    "never_better": 1e-12,
}

N_SAMPLES = 64

# --------------------------------------------------------------------------------------
# Problems
# --------------------------------------------------------------------------------------
Q_MIN = np.array([-1.0, -2.0])
Q_MAX = np.array([2.0, 2.4])  # contains q2 = 0 and ±π/2
QDOT_MAX = np.array([1.0, 1.5])
MASS_SCALE = 0.1
PAYLOAD_MASS = (0.0, 0.5)


def planar_spec(*, inertia: str = "nominal", coriolis: str = "nominal",
                gravity: str = "nominal", payload_offset: float = 0.0,
                payload_mass: tuple[float, float] = PAYLOAD_MASS,
                mass_scale: float = MASS_SCALE) -> Spec:
    data = {
        "robot": "planar_2link",
        "region": {"q_min": Q_MIN.tolist(), "q_max": Q_MAX.tolist(),
                   "qdot_max": QDOT_MAX.tolist()},
        "trajectory": {"qddot_max": [2.0, 2.0]},
        "uncertainty": {"mass_scale": mass_scale, "payload_mass": list(payload_mass),
                        "payload_frame": "tool0", "payload_offset": payload_offset,
                        "viscous_friction": 0.1, "disturbance": 0.5},
        "controller": {"inertia": inertia, "coriolis": coriolis, "gravity": gravity},
        "sampling": {"samples": N_SAMPLES},
    }
    return parse_spec(data, source="<test>", base_dir=Path("."))


# Bundled robots whose URDF lacks a usable region, and the two that do not load as shipped
# (tests/test_dynamics.py::test_bundled_robot_loads_as_shipped, an engine bug elsewhere):
# loaded here with the smallest change that avoids it.
BUNDLED_EXTRA: dict[str, dict] = {
    "double_pendulum": {"region": {"q_min": [-3.0, -3.0], "q_max": [3.0, 3.0],
                                   "qdot_max": [2.0, 2.0]}},
    "kinova": {"region": {"q_min": [-3.0] * 6, "q_max": [3.0] * 6}},
    "z1": {"uncertainty": {"payload_frame": "gripperMover"}},
    "so100": {"robot": "<path>"},  # by path: the catalogue's default lock trips the bug
}


def bundled_spec(name: str) -> Spec:
    data: dict = {"robot": name, "trajectory": {"qddot_max": 2.0},
                  "uncertainty": {"mass_scale": 0.1, "payload_mass": [0.0, 0.5],
                                  "viscous_friction": 0.1, "disturbance": 0.1}}
    for key, value in BUNDLED_EXTRA.get(name, {}).items():
        if key == "robot":
            data["robot"] = str(BUNDLED[name].urdf_path())
        else:
            data.setdefault(key, {}).update(value)
    return parse_spec(data, source="<test>", base_dir=Path("."))


def make_engine(spec: Spec, **kwargs) -> BoundEngine:
    problem = resolve(spec)
    robot = problem.robot
    return BoundEngine(problem, Basis(robot.model, robot.payload_joint,
                                      robot.payload_placement), **kwargs)


def sampled(engine: BoundEngine, count: int = N_SAMPLES, seed: int = 0):
    p = engine.p
    qs = sample_region(p.q_min, p.q_max, count, seed=seed)
    return qs, engine.run(qs, workers=1)


def worse_or_equal(kind: str, a: float, b: float, rtol: float) -> bool:
    """a is at least as bad as b (sup: a ≥ b; inf: a ≤ b), up to rtol."""
    slack = rtol * abs(b)
    return a >= b - slack if kind == "sup" else a <= b + slack


# --------------------------------------------------------------------------------------
# Closed-form extremes of the planar arm (depend on q2 only)
# --------------------------------------------------------------------------------------
CLOSED_FORM_NAMES = ["M_max", "sigma", "Mc_max", "sigma_c", "kappa_life", "kappa_relax",
                     "Cc_max", "Mcdot_max"]


def closed_form_values(q2: np.ndarray, inertia: str, coriolis: str) -> dict[str, np.ndarray]:
    q = np.stack([np.zeros_like(q2), q2], axis=1)
    nominal = cf.robot(q)
    upper = cf.robot(q, (1 + MASS_SCALE, 1 + MASS_SCALE), PAYLOAD_MASS[1])
    lower = cf.robot(q, (1 - MASS_SCALE, 1 - MASS_SCALE), PAYLOAD_MASS[0])
    if inertia == "nominal":
        mc, dmc2 = nominal.M, nominal.dM2
    elif inertia == "diagonal":
        mc, dmc2 = nominal.M * np.eye(2), nominal.dM2 * np.eye(2)
    else:
        centre = cf.robot(0.5 * (Q_MIN + Q_MAX)[None, :]).M[0]
        mc, dmc2 = np.broadcast_to(centre, nominal.M.shape), np.zeros_like(nominal.dM2)
    vertices = [np.array([a, b]) * QDOT_MAX for a in (-1, 1) for b in (-1, 1)]

    def svd_max(a: np.ndarray) -> np.ndarray:
        return np.linalg.svd(a, compute_uv=False)[:, 0]

    out = {
        "M_max": np.linalg.svd(upper.M, compute_uv=False)[:, 0],
        "sigma": np.linalg.svd(lower.M, compute_uv=False)[:, -1],
        "Mc_max": np.linalg.svd(mc, compute_uv=False)[:, 0],
        "sigma_c": np.linalg.svd(mc, compute_uv=False)[:, -1],
        "kappa_relax": np.array([scipy.linalg.eigh(a, b, eigvals_only=True)[-1]
                                 for a, b in zip(upper.M, mc, strict=True)]),
        "Mcdot_max": np.max([svd_max(dmc2 * v[1]) for v in vertices], axis=0),
    }
    out["kappa_life"] = out["M_max"] / out["sigma_c"]
    out["Cc_max"] = (np.max([svd_max(nominal.coriolis(v)) for v in vertices], axis=0)
                     if coriolis == "nominal" else np.zeros_like(q2))
    return out


@functools.cache
def closed_form_extreme(name: str, inertia: str, coriolis: str) -> float:
    kind = CONSTANT_BY_NAME[name].kind
    sign = 1.0 if kind == "sup" else -1.0
    grid = np.linspace(Q_MIN[1], Q_MAX[1], 20001)
    values = sign * closed_form_values(grid, inertia, coriolis)[name]
    i = int(np.argmax(values))
    lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)]

    def f(x: float) -> float:
        return -sign * closed_form_values(np.array([x]), inertia, coriolis)[name][0]

    res = minimize_scalar(f, bounds=(lo, hi), method="bounded", options={"xatol": 1e-12})
    best = max(values[i], -res.fun, -f(lo), -f(hi))
    return float(sign * best)


CONTROLLERS = [("nominal", "nominal"), ("diagonal", "nominal"), ("constant", "none")]


@functools.cache
def planar_refined(inertia: str, coriolis: str) -> tuple[BoundEngine, dict, dict, np.ndarray]:
    engine = make_engine(planar_spec(inertia=inertia, coriolis=coriolis))
    qs, bounds = sampled(engine)
    return engine, bounds, refine(engine, bounds, qs, workers=1), qs


@pytest.mark.parametrize(("inertia", "coriolis"), CONTROLLERS)
@pytest.mark.parametrize("name", CLOSED_FORM_NAMES)
def test_refined_equals_closed_form_extreme(name, inertia, coriolis):
    engine, bounds, refs, _ = planar_refined(inertia, coriolis)
    true = closed_form_extreme(name, inertia, coriolis)
    r = refs[name]
    kind = CONSTANT_BY_NAME[name].kind
    # The samples themselves never pass the true extreme.
    assert worse_or_equal(kind, true, r.sampled, TOL["reference_above"])
    assert r.value == pytest.approx(true, rel=TOL["closed_form"], abs=1e-300), (
        f"{name}: sampled {r.sampled!r}, refined {r.refined!r}, true {true!r}, {r.status}")
    constant_in_q = ((inertia == "constant" and name in ("Mc_max", "sigma_c", "Mcdot_max"))
                     or (coriolis == "none" and name == "Cc_max"))
    if constant_in_q:
        assert r.status.startswith(NOT_REFINED) and r.refined == r.sampled
    else:
        assert r.status in rf.IPOPT_OK, r.status
        assert r.refined == pytest.approx(true, rel=TOL["closed_form"])


def test_refinement_improves_the_planar_samples():
    """With 64 samples the refinement has something to do: not every value was sampled."""
    _, _, refs, _ = planar_refined("nominal", "nominal")
    assert sum(r.improved for r in refs.values()) >= 6


def test_derived_reciprocals():
    _, bounds, refs, _ = planar_refined("nominal", "nominal")
    assert refs["Minv_max"].value == pytest.approx(1 / refs["sigma"].value, rel=1e-12)
    assert refs["Mcinv_max"].value == pytest.approx(1 / refs["sigma_c"].value, rel=1e-12)
    assert refs["Minv_max"].status.startswith("derived from sigma")
    assert refs["Minv_max"].q == refs["sigma"].q


def test_refinement_record():
    engine, bounds, refs, _ = planar_refined("nominal", "nominal")
    assert list(refs) == list(bounds)  # every constant, in CONSTANTS order
    r = refs["Cc_max"]
    assert isinstance(r, Refinement) and r.starts_tried == rf.STARTS["Cc_max"]
    assert r.seconds >= 0 and refs["kappa_relax"].starts_tried == rf.STARTS["kappa_relax"]
    assert set(r.q) == set(engine.p.joint_names)
    assert set(r.at) >= {"q", "qdot"}
    assert set(refs["M_max"].at) >= {"q", "payload_offset"}
    # The refined witness has the Bound.at format, fixed vertex fields included.
    m = refs["M_max"]
    assert m.improved and m.at == m.refined_at
    assert m.refined_at["mass_scale"] == bounds["M_max"].at.mass_scale
    assert "sample" not in m.refined_at and m.refined_q == m.refined_at["q"]
    entry = r.entry()
    assert {"sampled", "refined", "refined_by", "refine_status", "refined_at"} <= set(entry)
    assert entry["refined_at"] == r.refined_at
    assert refined_values(refs) == {k: v.value for k, v in refs.items()}
    w = refs["w_max"].details["w_terms"]
    assert len(w) == 4 and all(v >= 0 for v in w.values())
    # w_terms add up to the norm-inequality bound at its configuration (times ‖M⁻¹‖ there);
    # the value is the smaller of that and the Neumann split (issue 12).
    q = np.array([refs["w_max"].q[j] for j in engine.p.joint_names])[None, :]
    minv = engine.evaluate(q).values["Minv_max"][0]
    split = refs["w_max"].details["w_split"]
    assert minv * sum(w.values()) == pytest.approx(split["norm inequality"], rel=1e-12)
    assert min(split["norm inequality"], split["Neumann split"]) == pytest.approx(
        refs["w_max"].value, rel=1e-12)
    assert refs["w_max"].value >= refs["w_max"].sampled


# --------------------------------------------------------------------------------------
# Every bundled arm
# --------------------------------------------------------------------------------------
def check_refinement(engine: BoundEngine, bounds: dict, refs: dict[str, Refinement], *,
                     converged: bool = True) -> None:
    """The invariants of a refinement; ``converged=False`` for truncated solves, whose
    point may be worse than the start (only ``value`` must then not lose)."""
    names = engine.p.joint_names
    problems = []
    for name, r in refs.items():
        kind = CONSTANT_BY_NAME[name].kind
        assert r.sampled == bounds[name].value
        if converged and not worse_or_equal(kind, r.refined, r.sampled, TOL["never_better"]):
            problems.append(f"{name}: refined {r.refined!r} is better than sampled "
                            f"{r.sampled!r} ({r.status})")
        best = max(r.sampled, r.refined) if kind == "sup" else min(r.sampled, r.refined)
        assert r.value == best
        if r.refined_q is not None:
            q = np.array([r.refined_q[j] for j in names])
            assert np.all(q >= engine.p.q_min) and np.all(q <= engine.p.q_max)
            again = engine.evaluate(q[None, :]).values[name][0]
            assert again == pytest.approx(r.refined, rel=1e-12), name
        if r.nlp_value is not None and r.status in rf.IPOPT_OK and name not in rf.DERIVED:
            if not worse_or_equal(kind, r.refined, r.nlp_value, TOL["nlp_vs_engine"]):
                problems.append(f"{name}: the NLP's optimum {r.nlp_value!r} is worse than "
                                f"the engine's value {r.refined!r} there: the NLP is wrong")
    assert not problems, "\n".join(problems)


@pytest.mark.parametrize("robot", sorted(BUNDLED))
def test_refinement_never_loses_on_bundled_arm(robot):
    engine = make_engine(bundled_spec(robot))
    qs, bounds = sampled(engine)
    refs = refine(engine, bounds, qs, starts=2)
    check_refinement(engine, bounds, refs)
    assert all(not r.status.startswith("failed") for r in refs.values()), {
        k: r.status for k, r in refs.items()}


@pytest.mark.parametrize("variant", ["payload_cube", "sound_triangle_bound", "controller_none",
                                     "no_uncertainty"])
def test_refinement_never_loses_planar_variants(variant):
    """The payload offset cube (9 positions, with m_lo > 0), the sound triangle bound for
    ΔC (vertex budget 1), a controller without Coriolis or gravity, and an exact model
    (ΔC ≡ 0, ‖w‖ = friction/σ)."""
    if variant == "payload_cube":
        engine = make_engine(planar_spec(payload_offset=0.05, payload_mass=(0.2, 0.5)))
        assert len(engine.payload_positions) == 9
    elif variant == "sound_triangle_bound":
        engine = make_engine(planar_spec(), exact_limit=1)
        assert not engine.params_exact
    elif variant == "controller_none":
        engine = make_engine(planar_spec(coriolis="none", gravity="none"))
    else:
        engine = make_engine(planar_spec(mass_scale=0.0, payload_mass=(0.0, 0.0)))
    qs, bounds = sampled(engine)
    refs = refine(engine, bounds, qs)
    check_refinement(engine, bounds, refs)
    improved = [k for k, r in refs.items() if r.improved]
    assert len(improved) >= 6, improved
    if variant == "no_uncertainty":
        assert refs["dC_max"].value == 0.0 and refs["dC_max"].status.startswith(NOT_REFINED)
        assert refs["w_max"].improved


# --------------------------------------------------------------------------------------
# The guards
# --------------------------------------------------------------------------------------
def test_a_wrong_nlp_cannot_raise_the_bound(monkeypatch):
    """An NLP that overstates ‖M‖ tenfold: the reported value is still the engine's."""
    engine = make_engine(planar_spec())
    qs, bounds = sampled(engine)
    real = rf_problems._problem

    def wrong(engine_, cache, name):
        prob = real(engine_, cache, name)
        if name != "M_max":
            return prob
        m = cache.model
        return rf_problems._Rayleigh("M_max", "sup", m, lambda b: 10 * b.eig(m.m_up, "max"), True,
                            engine_.payload_positions, 100)

    rf_problems._CACHE.pop(engine, None)
    monkeypatch.setattr(rf_driver, "_problem", wrong)  # where the driver looks it up
    r = refine(engine, bounds, qs, names=["M_max"], workers=1)["M_max"]
    assert r.nlp_value > 9 * r.refined  # the NLP's own number is wrong ...
    true = closed_form_extreme("M_max", "nominal", "nominal")
    assert r.refined <= true * (1 + TOL["reference_above"])  # ... but not what is reported


def test_failed_or_truncated_solves_keep_a_valid_value():
    engine = make_engine(planar_spec())
    qs, bounds = sampled(engine)
    refs = refine(engine, bounds, qs, max_iter=1, rounds=1)
    check_refinement(engine, bounds, refs, converged=False)
    assert refs["M_max"].status == "Maximum_Iterations_Exceeded"


def test_solver_exception_keeps_the_sampled_value(monkeypatch):
    engine = make_engine(planar_spec())
    qs, bounds = sampled(engine)

    def boom(*args, **kwargs):
        raise RuntimeError("simulated IPOPT crash")

    monkeypatch.setattr(rf_driver, "_warm_start", boom)
    refs = refine(engine, bounds, qs, names=["sigma", "Minv_max"], workers=1)
    assert list(refs) == ["sigma", "Minv_max"]
    for r in refs.values():
        assert r.refined == r.sampled == r.value
        assert "simulated IPOPT crash" in r.status
        assert r.refined_q is None


def test_nlps_are_built_once_per_engine():
    engine, bounds, _, qs = planar_refined("nominal", "nominal")
    cache = rf_problems._CACHE[engine]
    before = {k: id(v) for k, v in cache.problems.items()}
    refine(engine, bounds, qs, starts=1, workers=1)
    assert {k: id(v) for k, v in rf_problems._CACHE[engine].problems.items()} == before


def test_spread_starts():
    rng = np.random.default_rng(0)
    lo, hi = np.array([0.0, -1.0, 0.0]), np.array([1.0, 1.0, 10.0])
    qs = lo + rng.random((500, 3)) * (hi - lo)
    values = -np.sum(((qs - lo) / (hi - lo) - 0.3) ** 2, axis=1)  # one peak
    idx = spread_starts(values, qs, lo, hi, "sup", 4)
    assert idx[0] == int(np.argmax(values)) and len(set(idx.tolist())) == len(idx) == 4
    unit = (qs[idx] - lo) / (hi - lo)
    gaps = [np.linalg.norm(unit[i] - unit[j]) for i in range(4) for j in range(i)]
    assert min(gaps) > 0.2 * np.sqrt(3)
    assert spread_starts(values, qs, lo, hi, "inf", 1)[0] == int(np.argmin(values))


def test_parallel_equals_serial():
    engine, bounds, serial, qs = planar_refined("nominal", "nominal")
    parallel = refine(engine, bounds, qs, workers=2)
    for name, r in serial.items():
        assert parallel[name].value == r.value and parallel[name].q == r.q, name
        assert parallel[name].status == r.status


def test_names_and_unknown_constants():
    engine, bounds, _, qs = planar_refined("nominal", "nominal")
    refs = refine(engine, bounds, qs, names=["Mcinv_max"], workers=1)
    assert list(refs) == ["sigma_c", "Mcinv_max"]  # the source is refined with it
    with pytest.raises(KeyError):
        refine(engine, bounds, qs, names=["nope"])


# --------------------------------------------------------------------------------------
# 256 samples + refinement vs many plain samples (benchmarks/bench_refine.py: 65 536)
# --------------------------------------------------------------------------------------
PLAIN_SAMPLES = 4096
"""Plain samples in the test (65 536 take ~3 min on ur5 and ~9 min on panda on 2 cores:
the benchmark runs those). Sobol with another seed than the 256."""


@pytest.mark.slow
@pytest.mark.parametrize("robot", ["ur5", "panda"])
def test_256_refined_reach_many_plain_samples(robot, specs_dir):
    from rctcert.spec import load_spec

    spec = load_spec(specs_dir / f"{robot}.toml")
    engine = make_engine(spec)
    qs, bounds = sampled(engine, 256, seed=0)
    refs = refine(engine, bounds, qs)
    p = engine.p
    plain_qs = sample_region(p.q_min, p.q_max, PLAIN_SAMPLES, seed=1)
    plain = engine.run(plain_qs)
    short = {}
    for name, r in refs.items():
        kind = CONSTANT_BY_NAME[name].kind
        ref = plain[name].value
        gap = (ref - r.value) / abs(ref) if kind == "sup" else (r.value - ref) / abs(ref)
        if gap > 0.005:
            short[name] = (r.sampled, r.value, ref, gap)
    assert not short, short


def test_replace_keeps_refinement_frozen():
    r = Refinement("M_max", 1.0, 2.0, 2.0, {}, "Solve_Succeeded", 1, 0.0)
    assert replace(r, seconds=1.0).seconds == 1.0
    with pytest.raises(AttributeError):
        r.value = 3.0  # type: ignore[misc]
