"""The bound engine's numbers against brute force on the closed-form planar arm.

The reference (:func:`reference`) enumerates *every* vertex of every box (all four
velocity and acceleration vertices, not halved by symmetry; all 2³ combinations of the two
link scales and the payload mass) and computes norms by routes the engine does not use
(SVD for spectral norms and for λmin, explicit inverses for ‖M⁻¹‖, generalized symmetric
eigenvalues for κ_relax), on the closed-form dynamics of ``tests/closed_form.py``.
"""

from __future__ import annotations

import functools
import itertools
from pathlib import Path

import closed_form as cf
import numpy as np
import pinocchio as pin
import pytest
import scipy.linalg
from scipy.optimize import minimize, minimize_scalar

from rctcert.bounds.constants import CONSTANTS
from rctcert.bounds.engine import BoundEngine
from rctcert.check import check
from rctcert.dynamics.symbolic import Basis
from rctcert.problem import Problem, resolve
from rctcert.spec import Spec, parse_spec

# --------------------------------------------------------------------------------------
# Tolerances, all in one place.
# --------------------------------------------------------------------------------------
TOL = {
    # Engine vs brute force at the same q. Both are the same mathematical quantity computed
    # by different floating-point routes (eigvalsh of AᵀA vs SVD, Cholesky-whitened
    # eigvalsh vs generalized eigh, CasADi-generated code vs the closed form). On 2×2
    # matrices with condition numbers below ~10², each route is accurate to ~10²·eps ≈
    # 1e-14 relative; 1e-9 leaves five orders of margin for that, while any modelling error
    # (a missed vertex, a sign, a wrong factor, a wrong controller model) shows up at
    # 1e-3 or more.
    "per_sample_rtol": 1e-9,
    # Absolute floor for entries that are exactly zero by construction (‖Ṁ_c‖ of a
    # constant M_c, ‖C_c‖ without Coriolis): every nonzero value here is > 1e-4 in SI.
    "per_sample_atol": 1e-12,
    # Sampled sup over q vs the grid-and-refine sup: the sample may not exceed the true
    # sup. The reference sup is a 20001-point grid refined by a local optimiser, so it is
    # the true sup to ~1e-12 relative; 1e-9 covers roundoff only.
    "sampled_above_true": 1e-9,
    # How far the sampled sup (4096 scrambled Sobol points, as the check draws them) may
    # sit below the true sup, for the constants that depend on q2 only (all but ‖w‖). A
    # scrambled Sobol net puts exactly one of its 4096 points in each of the 4096 equal
    # intervals of every coordinate, so some sample lies within Δ = 4.4 rad/4096 ≈
    # 1.1e-3 rad (in q2) of the extremiser. All these extrema are smooth (at q2 = 0 or
    # q2 = -π/2) with |f''/f| ≤ 3 there, so the shortfall is at most ½·3·Δ² ≈ 1.7e-6
    # (observed: ≤ 3e-8). 1e-4 is sixty times that, and still far below what a sampling
    # fault (a shrunk or shifted region, a dropped chunk) produces.
    "sampled_below_true_1d": 1e-4,
    # The same for ‖w‖, which depends on q1 and q2 (through g). In two dimensions the net
    # only guarantees a point in each 1/64 × 1/64 box of the region, i.e. within
    # d = (3/64, 4.4/64) rad of the maximiser; with the relative Hessian of ‖w‖ there,
    # |H/f| = [[0.65, 0.30], [0.30, 2.96]] (rad⁻²), the worst shortfall is
    # ½ dᵀ|H/f|d ≈ 8.7e-3. Observed: 6.3e-4, so 1e-4 would fail for a correct engine
    # (16384 samples give 2.9e-5). 1e-2 is the net's guarantee, rounded up.
    "sampled_below_true_2d": 1e-2,
}

# --------------------------------------------------------------------------------------
# The problem: values written here once, used for both the spec and the brute force.
# --------------------------------------------------------------------------------------
Q_MIN = np.array([-1.0, -2.0])
Q_MAX = np.array([2.0, 2.4])  # asymmetric in q2, and contains q2 = 0 and ±π/2
QDOT_MAX = np.array([1.0, 1.5])  # region velocity
QD_DOT_MAX = 0.8 * QDOT_MAX  # the trajectory's default: 80 % of the region's speed
QDDOT_MAX = np.array([2.0, 2.0])
MASS_SCALE = 0.1
PAYLOAD_MASS = (0.0, 0.5)
VISCOUS = 0.1
COULOMB = 0.0
DISTURBANCE = 0.5
N_SAMPLES = 64


def make_spec(*, inertia: str = "nominal", coriolis: str = "nominal", gravity: str = "nominal",
              payload_offset: float = 0.0, samples: int = 4096) -> Spec:
    data = {
        "robot": "planar_2link",
        "region": {"q_min": Q_MIN.tolist(), "q_max": Q_MAX.tolist(),
                   "qdot_max": QDOT_MAX.tolist()},
        "trajectory": {"qddot_max": QDDOT_MAX.tolist()},
        "uncertainty": {"mass_scale": MASS_SCALE, "payload_mass": list(PAYLOAD_MASS),
                        "payload_frame": "tool0", "payload_offset": payload_offset,
                        "viscous_friction": VISCOUS, "coulomb_friction": COULOMB,
                        "disturbance": DISTURBANCE},
        "controller": {"inertia": inertia, "coriolis": coriolis, "gravity": gravity},
        "sampling": {"samples": samples},
    }
    return parse_spec(data, source="<dict>", base_dir=Path("."))


def make_engine(spec: Spec) -> tuple[Problem, BoundEngine]:
    """As :func:`rctcert.check.check` builds it."""
    problem = resolve(spec)
    robot = problem.robot
    basis = Basis(robot.model, robot.payload_joint, robot.payload_placement)
    return problem, BoundEngine(problem, basis)


# --------------------------------------------------------------------------------------
# Brute force
# --------------------------------------------------------------------------------------
def all_vertices(half_widths: np.ndarray) -> np.ndarray:
    """Every vertex of the box |x_i| <= half_widths[i] (2**n, not halved by symmetry)."""
    return np.array(list(itertools.product(*[(-h, h) for h in half_widths])), dtype=float)


def parameter_vertices(offsets: list[np.ndarray | None]) -> list[tuple]:
    """(s1, s2, payload mass, payload offset) at every vertex, for every payload position."""
    lo, hi = 1 - MASS_SCALE, 1 + MASS_SCALE
    return [(s1, s2, m, c) for s1 in (lo, hi) for s2 in (lo, hi) for m in PAYLOAD_MASS
            for c in offsets]


def spectral(a: np.ndarray) -> np.ndarray:
    """Largest singular value by SVD (the engine uses sqrt(λmax(AᵀA)))."""
    return np.linalg.svd(a, compute_uv=False)[..., 0]


def smallest_singular(a: np.ndarray) -> np.ndarray:
    return np.linalg.svd(a, compute_uv=False)[..., -1]


def controller_model(qs: np.ndarray, inertia: str, coriolis: str, gravity: str
                     ) -> tuple[np.ndarray, np.ndarray, cf.Term | None, np.ndarray]:
    """M_c, ∂M_c/∂q2, the term whose Christoffel matrix is C_c (None: C_c = 0), g_c."""
    nominal = cf.robot(qs)
    if inertia == "nominal":
        mc, dmc2 = nominal.M, nominal.dM2
    elif inertia == "diagonal":
        mc = nominal.M * np.eye(2)
        dmc2 = nominal.dM2 * np.eye(2)
    elif inertia == "constant":
        centre = cf.robot(0.5 * (Q_MIN + Q_MAX)[None, :]).M[0]
        mc = np.broadcast_to(centre, nominal.M.shape).copy()
        dmc2 = np.zeros_like(nominal.dM2)
    else:  # pragma: no cover
        raise ValueError(inertia)
    cc_term = nominal if coriolis == "nominal" else None
    gc = nominal.g if gravity == "nominal" else np.zeros_like(nominal.g)
    return mc, dmc2, cc_term, gc


def generalized_max_scipy(m: np.ndarray, mc: np.ndarray) -> np.ndarray:
    """λmax of the pencil (M, M_c), one scipy.linalg.eigh per configuration."""
    return np.array([scipy.linalg.eigh(a, b, eigvals_only=True)[-1]
                     for a, b in zip(m, mc, strict=True)])


def generalized_max_numpy(m: np.ndarray, mc: np.ndarray) -> np.ndarray:
    """λmax of M_c⁻¹M (real spectrum, similar to the symmetric M_c^-½MM_c^-½), batched."""
    return np.linalg.eigvals(np.linalg.solve(mc, m)).real.max(axis=-1)


def reference(qs: np.ndarray, *, inertia: str = "nominal", coriolis: str = "nominal",
              gravity: str = "nominal", offsets: list[np.ndarray | None] | None = None,
              generalized: str = "scipy") -> dict[str, np.ndarray]:
    """Every constant of :data:`rctcert.bounds.CONSTANTS` per configuration, by brute force.

    Also returns the four parts of the ‖w‖ bound (before the factor 1/σ) as ``_w_terms``.
    """
    qs = np.atleast_2d(qs)
    offsets = [None] if offsets is None else offsets
    thetas = parameter_vertices(offsets)
    vel = all_vertices(QDOT_MAX)
    acc = all_vertices(QDDOT_MAX)
    mc, dmc2, cc_term, gc = controller_model(qs, inertia, coriolis, gravity)
    real = [cf.robot(qs, (s1, s2), m, c) for s1, s2, m, c in thetas]

    def c_c(v: np.ndarray) -> np.ndarray:
        return cc_term.coriolis(v) if cc_term is not None else np.zeros((len(qs), 2, 2))

    m_norms = np.stack([spectral(r.M) for r in real])  # (P, N)
    out: dict[str, np.ndarray] = {}
    out["M_max"] = m_norms.max(axis=0)
    out["sigma"] = np.stack([smallest_singular(r.M) for r in real]).min(axis=0)
    out["Minv_max"] = np.stack([spectral(np.linalg.inv(r.M)) for r in real]).max(axis=0)
    out["Mc_max"] = spectral(mc)
    out["sigma_c"] = smallest_singular(mc)
    out["Mcinv_max"] = spectral(np.linalg.inv(mc))
    out["Cc_max"] = np.stack([spectral(c_c(v)) for v in vel]).max(axis=0)
    out["dC_max"] = np.stack([spectral(r.coriolis(v) - c_c(v))
                              for r in real for v in vel]).max(axis=0)
    out["Mcdot_max"] = np.stack([spectral(dmc2 * v[1]) for v in vel]).max(axis=0)
    out["kappa_life"] = (m_norms * out["Mcinv_max"]).max(axis=0)
    gen = generalized_max_scipy if generalized == "scipy" else generalized_max_numpy
    out["kappa_relax"] = np.stack([gen(r.M, mc) for r in real]).max(axis=0)

    dma = np.stack([np.linalg.norm(np.einsum("nij,j->ni", r.M - mc, a), axis=1)
                    for r in real for a in acc]).max(axis=0)
    dcq = out["dC_max"] * np.linalg.norm(QD_DOT_MAX)
    dg = np.stack([np.linalg.norm(r.g - gc, axis=1) for r in real]).max(axis=0)
    friction = (np.linalg.norm(VISCOUS * QDOT_MAX) + np.linalg.norm(np.full(2, COULOMB))
                + DISTURBANCE)
    out["w_max"] = (dma + dcq + dg + friction) / out["sigma"]
    out["_w_terms"] = np.stack([dma, dcq, dg, np.full(len(qs), friction)], axis=1)
    return out


def random_q(count: int, seed: int) -> np.ndarray:
    return np.random.default_rng(seed).uniform(Q_MIN, Q_MAX, size=(count, 2))


def assert_per_sample(engine_values: dict[str, np.ndarray], ref: dict[str, np.ndarray],
                      names: list[str]) -> None:
    bad = []
    for name in names:
        # The closed-form reference of ‖w‖ is the norm inequality; the engine's w_max is the
        # smaller of it and the Neumann split (issue 12, tests/test_w_bound.py).
        got, want = engine_values["_w_norm" if name == "w_max" else name], ref[name]
        if name == "w_max":
            assert np.all(engine_values["w_max"] <= got * (1 + 1e-12))
        err = np.abs(got - want) - TOL["per_sample_atol"] - TOL["per_sample_rtol"] * np.abs(want)
        if np.any(err > 0):
            i = int(np.argmax(err))
            bad.append(f"{name}: engine {got[i]!r} vs brute force {want[i]!r} "
                       f"(rel. diff {abs(got[i] - want[i]) / abs(want[i]):.3g}) at sample {i}")
    assert not bad, "\n".join(bad)


ALL_NAMES = [c.name for c in CONSTANTS]


# --------------------------------------------------------------------------------------
# (a) per sample, nominal controller
# --------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def nominal_engine() -> tuple[Problem, BoundEngine]:
    return make_engine(make_spec())


def test_closed_form_matches_the_mirror_per_body(nominal_engine):
    """Sanity of the reference itself: same M, ∂M/∂q, g per body and payload as the mirror."""
    _, engine = nominal_engine
    qs = random_q(N_SAMPLES, seed=11)
    bt = engine.basis.bodies(qs)
    for k, term in enumerate(cf.bodies(qs)):
        np.testing.assert_allclose(bt.M[:, k], term.M, rtol=0, atol=1e-13)
        np.testing.assert_allclose(bt.dM[:, k, ..., 1], term.dM2, rtol=0, atol=1e-13)
        np.testing.assert_allclose(bt.dM[:, k, ..., 0], 0.0, rtol=0, atol=1e-13)
        np.testing.assert_allclose(bt.g[:, k], term.g, rtol=0, atol=1e-12)
    for offset in (np.zeros(3), np.array([0.03, -0.02, 0.05])):
        pt = engine.basis.payload(qs, offset)
        term = cf.payload(qs, offset)
        np.testing.assert_allclose(pt.M[:, 0], term.M, rtol=0, atol=1e-13)
        np.testing.assert_allclose(pt.dM[:, 0, ..., 1], term.dM2, rtol=0, atol=1e-13)
        np.testing.assert_allclose(pt.g[:, 0], term.g, rtol=0, atol=1e-12)


def test_every_constant_per_sample_equals_brute_force(nominal_engine):
    _, engine = nominal_engine
    qs = random_q(N_SAMPLES, seed=1)
    got = engine.evaluate(qs).values
    ref = reference(qs)
    assert set(ALL_NAMES) <= set(got)
    assert_per_sample(got, ref, ALL_NAMES)
    # The parts of the w bound, too, so that a compensating error cannot hide.
    np.testing.assert_allclose(got["_w_terms"], ref["_w_terms"],
                               rtol=TOL["per_sample_rtol"], atol=TOL["per_sample_atol"])


def test_kappa_relax_routes_agree():
    """The two generalized-eigenvalue routes of the reference agree with each other."""
    qs = random_q(N_SAMPLES, seed=2)
    a = reference(qs, generalized="scipy")["kappa_relax"]
    b = reference(qs, generalized="numpy")["kappa_relax"]
    np.testing.assert_allclose(a, b, rtol=TOL["per_sample_rtol"])


# --------------------------------------------------------------------------------------
# (c) per sample, other controller models
# --------------------------------------------------------------------------------------
CONTROLLER_CHANGES = ["Mc_max", "sigma_c", "Mcinv_max", "Cc_max", "dC_max", "Mcdot_max",
                      "w_max", "kappa_life", "kappa_relax"]


@pytest.mark.parametrize(
    ("inertia", "coriolis", "gravity"),
    [("diagonal", "nominal", "nominal"), ("constant", "nominal", "nominal"),
     ("nominal", "none", "nominal"), ("nominal", "nominal", "none"),
     ("diagonal", "none", "none"), ("constant", "none", "none")],
)
def test_controller_models_per_sample(inertia, coriolis, gravity):
    _, engine = make_engine(make_spec(inertia=inertia, coriolis=coriolis, gravity=gravity))
    qs = random_q(N_SAMPLES, seed=3)
    got = engine.evaluate(qs).values
    ref = reference(qs, inertia=inertia, coriolis=coriolis, gravity=gravity)
    assert_per_sample(got, ref, ALL_NAMES)
    np.testing.assert_allclose(got["_w_terms"], ref["_w_terms"],
                               rtol=TOL["per_sample_rtol"], atol=TOL["per_sample_atol"])
    # The controller model must actually have changed something.
    nominal = reference(qs)
    assert any(not np.allclose(ref[k], nominal[k]) for k in CONTROLLER_CHANGES)


# --------------------------------------------------------------------------------------
# (b) over the region: the check's sampled bound vs the true sup (dense grid + refinement)
# --------------------------------------------------------------------------------------
GRID_Q2 = 20001  # constants that depend on q2 only (M, C and their controller models)
GRID_2D = (601, 2001)  # (q1, q2) for ‖w‖, which depends on both through g; then refined


def _one(name: str, q: np.ndarray) -> float:
    q = np.clip(np.asarray(q, dtype=float), Q_MIN, Q_MAX)
    return float(reference(q[None, :], generalized="numpy")[name][0])


@functools.cache
def q2_grid() -> tuple[np.ndarray, dict[str, np.ndarray]]:
    q2 = np.linspace(Q_MIN[1], Q_MAX[1], GRID_Q2)
    return q2, reference(np.stack([np.zeros_like(q2), q2], axis=1), generalized="numpy")


def true_extremum_q2(name: str, kind: str) -> tuple[float, float]:
    """(value, q2) of the sup/inf over the region of a constant that depends on q2 only."""
    sign = 1.0 if kind == "sup" else -1.0
    q2, ref = q2_grid()
    values = sign * ref[name]
    i = int(np.argmax(values))
    lo, hi = q2[max(i - 1, 0)], q2[min(i + 1, GRID_Q2 - 1)]
    res = minimize_scalar(lambda x: -sign * _one(name, np.array([0.0, x])), bounds=(lo, hi),
                          method="bounded", options={"xatol": 1e-12})
    if -res.fun > values[i]:
        return sign * -res.fun, float(res.x)
    return sign * values[i], float(q2[i])


@functools.cache
def true_sup_w() -> tuple[float, np.ndarray]:
    """(value, q) of the sup of the per-configuration ‖w‖ bound over the region."""
    q2 = np.linspace(Q_MIN[1], Q_MAX[1], GRID_2D[1])
    along_q2 = reference(np.stack([np.zeros_like(q2), q2], axis=1), generalized="numpy")
    rest = along_q2["_w_terms"][:, [0, 1, 3]].sum(axis=1)  # everything but sup‖Δg‖
    q1 = np.linspace(Q_MIN[0], Q_MAX[0], GRID_2D[0])
    mesh = np.stack(np.meshgrid(q1, q2, indexing="ij"), axis=-1).reshape(-1, 2)
    g1, g2 = (b.g for b in cf.bodies(mesh))
    gp = cf.payload(mesh).g
    # Nominal controller: g - g_c = (s1 - 1) g1 + (s2 - 1) g2 + m g_p, at every vertex.
    dg = np.max([np.linalg.norm((s1 - 1) * g1 + (s2 - 1) * g2 + m * gp, axis=1)
                 for s1, s2, m, _ in parameter_vertices([None])], axis=0)
    w = ((rest[None, :] + dg.reshape(len(q1), len(q2))) / along_q2["sigma"][None, :])
    i, j = np.unravel_index(np.argmax(w), w.shape)
    res = minimize(lambda q: -_one("w_max", q), np.array([q1[i], q2[j]]), method="Nelder-Mead",
                   options={"xatol": 1e-10, "fatol": 1e-12, "maxiter": 2000})
    if -res.fun > w[i, j]:
        return float(-res.fun), np.clip(res.x, Q_MIN, Q_MAX)
    return float(w[i, j]), np.array([q1[i], q2[j]])


@pytest.fixture(scope="module")
def sampled_check():
    return check(make_spec(samples=4096))


@pytest.mark.parametrize("constant", [c for c in CONSTANTS if c.name != "w_max"],
                         ids=lambda c: c.name)
def test_sampled_bound_vs_dense_grid(constant, sampled_check):
    true, at = true_extremum_q2(constant.name, constant.kind)
    got = sampled_check.bounds[constant.name].value
    if constant.kind == "sup":
        assert got <= true * (1 + TOL["sampled_above_true"]), (got, true, at)
        shortfall = (true - got) / true
    else:
        assert got >= true * (1 - TOL["sampled_above_true"]), (got, true, at)
        shortfall = (got - true) / true
    assert shortfall <= TOL["sampled_below_true_1d"], (constant.name, got, true, at)


def test_sampled_w_bound_vs_dense_grid(sampled_check):
    true, at = true_sup_w()
    w = sampled_check.bounds["w_max"]
    got = w.value
    assert got <= true * (1 + TOL["sampled_above_true"]), (got, true, at)
    # The norm inequality (the reference) is kept beside the split, at w_max's worst q.
    assert w.split is not None and w.split["norm inequality"] <= true * (
        1 + TOL["sampled_above_true"])


def test_engine_at_the_true_maximiser_of_w(sampled_check):
    """At the true maximiser the engine gives the reference value (not only at samples)."""
    true, at = true_sup_w()
    problem = sampled_check.problem
    _, engine = make_engine(problem.spec)
    vals = engine.evaluate(at[None, :]).values
    got = vals["_w_norm"][0]  # the reference is the norm inequality
    assert got == pytest.approx(true, rel=TOL["per_sample_rtol"])
    assert vals["w_max"][0] <= got


# --------------------------------------------------------------------------------------
# (d) payload anywhere in a cube around tool0
# --------------------------------------------------------------------------------------
OFFSET = 0.05
CUBE = [np.zeros(3)] + [np.array(c) for c in itertools.product((-OFFSET, OFFSET), repeat=3)]
N_INTERIOR = 400


@pytest.fixture(scope="module")
def offset_engine() -> BoundEngine:
    return make_engine(make_spec(payload_offset=OFFSET))[1]


def test_payload_offset_per_sample_over_corners_and_centre(offset_engine):
    qs = random_q(N_SAMPLES, seed=5)
    got = offset_engine.evaluate(qs).values
    ref = reference(qs, offsets=CUBE)
    assert_per_sample(got, ref, ALL_NAMES)
    np.testing.assert_allclose(got["_w_terms"], ref["_w_terms"],
                               rtol=TOL["per_sample_rtol"], atol=TOL["per_sample_atol"])
    # The offset matters: the bounds differ from those of the payload at tool0 itself.
    assert np.all(got["M_max"] > reference(qs)["M_max"])


def test_payload_offset_interior_never_exceeds(offset_engine):
    """λmax(M) is convex in the payload position: no interior position beats the corners.

    ‖ΔC‖ (affine in the position for this planar arm) and the parts of the ‖w‖ bound are
    checked the same way, since the engine enumerates the same nine positions for them.
    """
    qs = random_q(N_SAMPLES, seed=6)
    got = offset_engine.evaluate(qs).values
    inside = list(np.random.default_rng(7).uniform(-OFFSET, OFFSET, size=(N_INTERIOR, 3)))
    ref = reference(qs, offsets=inside, generalized="numpy")
    slack = 1 + TOL["per_sample_rtol"]
    got = {**got, "w_max": got["_w_norm"]}  # the reference is the norm inequality
    for name in ("M_max", "kappa_life", "kappa_relax", "dC_max", "w_max"):
        assert np.all(ref[name] <= got[name] * slack), name
    assert np.all(ref["_w_terms"] <= got["_w_terms"] * slack)


def test_payload_offset_delta_c_on_a_spatial_arm():
    """Over the offset cube ‖ΔC‖ is only sampled, and the certificate must say so.

    On the planar arm ΔC is affine in the payload position (∂M_p/∂q2 loses the ρ² term),
    so the test above cannot see it; on a spatial arm ∂M_p/∂q is quadratic in the position
    and the corners are not enough. Reference: pinocchio's Coriolis matrix with a point mass
    added (C(robot + payload) − C(robot) = ΔC with the nominal controller and no mass
    scale), over every velocity vertex and the 27 points of the 3×3×3 grid of the cube.
    This case has a grid point 3.9 % above the corners, so a label "vertex" (exact) or
    "sound" would be false: the engine labels it "sampled", and its value is still the
    worst of the 9 positions it enumerates (checked against the grid's corners and centre).
    """
    offset, mass = 0.3, 3.0
    spec = parse_spec({"robot": "ur3", "region": {"qdot_max": 1.0},
                       "trajectory": {"qddot_max": 3.0},
                       "uncertainty": {"mass_scale": 0.0, "payload_mass": [0.0, mass],
                                       "payload_offset": offset}},
                      source="<dict>", base_dir=Path("."))
    problem, engine = make_engine(spec)
    robot = problem.robot
    q = np.array([-1.628, -2.176, 1.364, -2.26, 2.433, 0.485])
    bound = engine.run(q[None, :])["dC_max"]
    assert bound.method == "sampled"  # the corners are not proven to be the worst
    assert engine.run(q[None, :])["w_max"].method == "sampled"  # w uses ΔC
    got = bound.value

    base, data0 = robot.model, robot.model.createData()
    velocities = all_vertices(problem.qdot_max)
    c0 = [pin.computeCoriolisMatrix(base, data0, q, v).copy() for v in velocities]
    worst, where, enumerated = 0.0, None, 0.0
    for c in itertools.product((-offset, 0.0, offset), repeat=3):
        model = pin.Model(base)
        pl = robot.payload_placement
        lever = np.asarray(pl.translation) + np.asarray(pl.rotation) @ np.array(c)
        j = robot.payload_joint
        model.inertias[j] = model.inertias[j] + pin.Inertia(mass, lever, np.zeros((3, 3)))
        data = model.createData()
        value = max(np.linalg.norm(pin.computeCoriolisMatrix(model, data, q, v) - c_nom, 2)
                    for v, c_nom in zip(velocities, c0, strict=True))
        if value > worst:
            worst, where = value, c
        if sum(abs(x) > 0 for x in c) in (0, 3):  # the centre and the 8 corners
            enumerated = max(enumerated, value)
    np.testing.assert_allclose(got, enumerated, rtol=TOL["per_sample_rtol"])
    assert worst > got * 1.01, (
        f"the grid no longer beats the corners ({where}): if ΔC became exact over the cube, "
        "update the method label and this test")
