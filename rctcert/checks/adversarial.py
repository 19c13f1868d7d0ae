"""Adversarial scenarios: closed-loop runs through the worst states the bound engine found.

The random scenarios of :mod:`rctcert.checks.scenarios` sample the uncertainty set; a
k_empirical from them alone can be optimistic, because the states that set the bounds
(the witness configuration of ‖w‖ with the parameter vertex, velocity, acceleration and
disturbance direction that make ‖M⁻¹r‖ large there) are unlikely to be drawn. Each
adversarial scenario replays one bound's witness (issue 12):

* the configuration: the bound's witness q (the refined one when the refinement found a
  larger value, else the sample's), clipped into the region shrunk by the margin the
  random scenarios keep;
* the real robot: the vertex of the parameter box (a scale 1 ± x per body, the payload
  mass at an end of its range, the payload position at a corner of its cube, friction at
  its bounds) that makes the objective largest at that state, found by random vertices
  and then one-coordinate flips until none helps (a search, not an enumeration);
* the desired trajectory: per joint ``c + A sin(ωt + φ)`` with one ω for all joints, so
  that at t = 0 and every period ``2π/ω = settle`` after it, (q_d, q̇_d, q̈_d) is the
  witness q with the worst velocity and acceleration signs at a fraction β ≤ 1 of their
  bounds (the largest with |q̇_d| ≤ fill·q̇_d,max and |q̈_d| ≤ fill·q̈_d,max throughout and
  q_d in the region; velocity and acceleration cannot both sit at their bounds);
* the disturbance: constant, ‖d‖ = d̄, along whichever of the weakest direction of M and
  the direction that pushes M⁻¹r further makes ‖w‖ largest at the witness state;
* no initial error, so T_b = 0 and the ultimate bound is checked along the whole run.

The objective is ‖w‖ = ‖M⁻¹(ΔM q̈_d + ΔC q̇_d + Δg − τ_f − d)‖ at q̇ = q̇_d for the ‖w‖
witness, and ‖M⁻¹ΔC(q, q̇)‖ (what Lemma 1's Riccati equation sees) for the ‖ΔC‖ witness,
whose acceleration and disturbance are then chosen for ‖w‖ at that robot. The scenarios
have negative ids (:data:`ADVERSARIAL`) beside the random scenarios' seeds.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from rctcert.bounds.constants import Bound
from rctcert.checks.models import (
    ControllerModel,
    Dynamics,
    Realisation,
    real_model,
    scaled_terms,
)
from rctcert.checks.scenarios import Scenario, ScenarioConfig, Sinusoids
from rctcert.problem import Problem

ADVERSARIAL = {-1: "w_max", -2: "dC_max"}
"""Scenario id -> the bound whose witness the adversarial scenario replays."""

MAX_VERTICES = 256
"""Sign vectors of the velocity and acceleration boxes tried: all 2ⁿ up to this, else
this many drawn (seeded)."""

RANDOM_STARTS = 16
"""Random parameter vertices the search starts from (plus the all-upper and all-lower)."""


@dataclass(frozen=True)
class WorstState:
    """The state an adversarial scenario passes through, and how bad it is there.

    Attributes:
        bound: The bound constant whose witness it replays (``w_max``, ``dC_max``).
        q: The configuration (rad).
        qd_dot, qd_ddot: q̇_d = q̇ and q̈_d there (rad/s, rad/s²).
        beta: Per joint, the fraction of the trajectory bounds used.
        real: The parameter vertex (with friction at its bounds).
        disturbance: The constant disturbance torque d (N·m), ‖d‖ = d̄.
        w_norm: ‖w‖ at that state (rad/s²).
        minv_dc: ‖M⁻¹ΔC(q, q̇)‖ there (1/s).

    """

    bound: str
    q: np.ndarray
    qd_dot: np.ndarray
    qd_ddot: np.ndarray
    beta: np.ndarray
    real: Realisation
    disturbance: np.ndarray
    w_norm: float
    minv_dc: float

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready, for the scenario's record."""
        return {"bound": self.bound, "q": self.q.tolist(), "qd_dot": self.qd_dot.tolist(),
                "qd_ddot": self.qd_ddot.tolist(), "beta": self.beta.tolist(),
                "disturbance": self.disturbance.tolist(), "w_norm": self.w_norm,
                "minv_dC_norm": self.minv_dc}


def frequency(config: ScenarioConfig) -> float:
    """ω (rad/s) of the adversarial trajectory: one period per ``settle`` seconds."""
    return 2 * math.pi / config.settle


def fractions(problem: Problem, q: np.ndarray, config: ScenarioConfig) -> np.ndarray:
    """β per joint: the largest share of (q̇_d,max, q̈_d,max) a sinusoid at ω can hit at once.

    With q̇_d(0) = βv, q̈_d(0) = βa (|v|, |a| the bounds) the sinusoid has amplitude
    ``A = β√((a/ω²)² + (v/ω)²)``, so ``Aω ≤ fill·v`` and ``Aω² ≤ fill·a`` cap β, and so does
    the region: ``c ± A`` with ``c = q + βa/ω²`` (either sign) inside the shrunk box.
    """
    w = frequency(config)
    v, a = problem.qd_dot_max, problem.qd_ddot_max
    amp = np.hypot(a / w**2, v / w)  # A at β = 1
    with np.errstate(divide="ignore", invalid="ignore"):
        beta = np.minimum(np.where(v > 0, config.fill * v / (amp * w), np.inf),
                          np.where(a > 0, config.fill * a / (amp * w**2), np.inf))
        lo, hi = _shrunk(problem, config)
        reach = np.abs(a) / w**2 + amp
        room = np.minimum(hi - q, q - lo)
        beta = np.minimum(beta, np.where(reach > 0, room / reach, np.inf))
    return np.clip(np.where(np.isfinite(beta), beta, 0.0), 0.0, 1.0)


def _shrunk(problem: Problem, config: ScenarioConfig) -> tuple[np.ndarray, np.ndarray]:
    margin = 2 * config.error0
    return problem.q_min + margin, problem.q_max - margin


class _Search:
    """Objective evaluations at one configuration q (pinocchio's dynamics)."""

    def __init__(self, problem: Problem, q: np.ndarray, beta: np.ndarray, config: ScenarioConfig):
        self.p, self.q, self.config = problem, q, config
        n = problem.robot.dof
        ctl = ControllerModel(problem)
        self.mc, self.gc = ctl.mass(q), ctl.gravity(q)
        eye = np.eye(n)
        self.cc_basis = np.stack([ctl.coriolis(q, eye[k]) for k in range(n)])  # C_c(q, e_k)
        if 2**n <= MAX_VERTICES:
            signs = np.array(list(itertools.product((-1.0, 1.0), repeat=n)))
        else:
            signs = np.random.default_rng(0xAD5).choice([-1.0, 1.0], size=(MAX_VERTICES, n))
        self.v = signs * (beta * problem.qd_dot_max)  # (S, n) velocity vertices
        self.a = signs * (beta * problem.qd_ddot_max)  # (S, n) acceleration vertices
        self.d_bar = float(problem.spec.uncertainty.disturbance)

    def realisation(self, scales: np.ndarray, mass: float, offset: np.ndarray) -> Realisation:
        return Realisation(scales, mass, offset, self.p.viscous.copy(), self.p.coulomb.copy(),
                           "adversarial")

    def parts(self, real: Realisation) -> dict[str, np.ndarray]:
        """M, M⁻¹, ΔC(q, v) per velocity vertex, and r without ΔM q̈_d and d."""
        dyn = Dynamics(real_model(self.p, real))
        n = self.p.robot.dof
        m = dyn.mass(self.q)
        eye = np.eye(n)
        c_basis = np.stack([dyn.coriolis(self.q, eye[k]) for k in range(n)])
        dc = np.einsum("sk,kij->sij", self.v, c_basis - self.cc_basis)  # ΔC(q, v), linear in v
        fric = -real.viscous * self.v - real.coulomb * np.tanh(self.v / self.config.friction_eps)
        r0 = np.einsum("sij,sj->si", dc, self.v) + (dyn.gravity(self.q) - self.gc) - fric
        return {"M": m, "Minv": np.linalg.inv(m), "dC": dc, "r0": r0}

    def w_norms(self, parts: Mapping[str, np.ndarray]) -> np.ndarray:
        """‖w‖ with the worst disturbance, per (velocity vertex, acceleration vertex): (S, S)."""
        minv = parts["Minv"]
        w0 = (parts["r0"] @ minv.T)[:, None, :] + (self.a @ ((parts["M"] - self.mc).T @ minv.T)
                                                   )[None, :, :]
        return self._with_disturbance(w0, parts)[0]

    def _with_disturbance(self, w0: np.ndarray, parts: Mapping[str, np.ndarray]
                          ) -> tuple[np.ndarray, np.ndarray]:
        """The larger over two disturbance directions of ‖w0 + M⁻¹δ‖, ‖δ‖ = d̄; and the index."""
        m, minv, d = parts["M"], parts["Minv"], self.d_bar
        u = np.linalg.eigh(m)[1][:, 0]
        pull = minv @ u
        norm0 = np.linalg.norm(w0, axis=-1)
        weakest = np.sqrt(norm0**2 + d**2 * pull @ pull + 2 * d * np.abs(w0 @ pull))
        mw = np.linalg.norm(w0 @ m.T, axis=-1)  # δ ∥ M w0 makes M⁻¹δ ∥ w0
        along = norm0 * (1 + d / np.where(mw > 0, mw, np.inf))
        return np.maximum(weakest, along), (along > weakest).astype(int)

    def disturbance(self, w0: np.ndarray, parts: Mapping[str, np.ndarray]) -> np.ndarray:
        """δ (‖δ‖ = d̄) that :meth:`_with_disturbance` chose for one w0; d = −δ (w has −d)."""
        m, minv, d = parts["M"], parts["Minv"], self.d_bar
        if d == 0:
            return np.zeros_like(w0)
        _, which = self._with_disturbance(w0[None], parts)
        if which[0]:
            mw = m @ w0
            return d * mw / np.linalg.norm(mw)
        u = np.linalg.eigh(m)[1][:, 0]
        return d * u * (1.0 if w0 @ (minv @ u) >= 0 else -1.0)

    def minv_dc(self, parts: Mapping[str, np.ndarray]) -> np.ndarray:
        """‖M⁻¹ΔC(q, v)‖ per velocity vertex."""
        return np.linalg.norm(np.einsum("ij,sjk->sik", parts["Minv"], parts["dC"]), ord=2,
                              axis=(1, 2))

    def score(self, real: Realisation, objective: str) -> float:
        parts = self.parts(real)
        return float((self.w_norms(parts) if objective == "w_max"
                      else self.minv_dc(parts)).max())


def worst_state(problem: Problem, q: np.ndarray, objective: str,
                config: ScenarioConfig | None = None, *, seed: int = 0) -> WorstState:
    """The worst parameter vertex, velocity, acceleration and disturbance found at ``q``.

    Args:
        problem: The resolved spec and robot.
        q: The witness configuration (clipped into the shrunk region).
        objective: ``"w_max"`` (‖w‖) or ``"dC_max"`` (‖M⁻¹ΔC‖).
        config: The scenario settings (fill, settle, friction smoothing, margin).
        seed: Seed of the random starting vertices.

    """
    config = config or ScenarioConfig()
    lo, hi = _shrunk(problem, config)
    q = np.clip(np.asarray(q, float), np.minimum(lo, hi), np.maximum(lo, hi))
    beta = fractions(problem, q, config)
    s = _Search(problem, q, beta, config)
    u = problem.spec.uncertainty
    x, (m_lo, m_hi), half = float(u.mass_scale), u.payload_mass, float(u.payload_offset)
    k = scaled_terms(problem.robot.model)
    rng = np.random.default_rng([int(seed), 0xAD5])
    starts = [np.ones(k + 4), -np.ones(k + 4)] + [rng.choice([-1.0, 1.0], size=k + 4)
                                                  for _ in range(RANDOM_STARTS)]

    def real_of(signs: np.ndarray) -> Realisation:
        mass = float(m_hi if signs[k] > 0 else m_lo)
        return s.realisation(1 + x * signs[:k], mass, half * signs[k + 1:])

    free = [i for i in range(k + 4) if (x > 0 if i < k else m_hi > m_lo if i == k
                                        else half > 0 and m_hi > 0)]
    scored = [(s.score(real_of(st), objective), tuple(st)) for st in starts]
    best_val, best = max(scored)
    signs = np.array(best)
    for _ in range(3):  # one-coordinate flips until none helps
        improved = False
        for i in free:
            trial = signs.copy()
            trial[i] = -trial[i]
            val = s.score(real_of(trial), objective)
            if val > best_val:
                best_val, signs, improved = val, trial, True
        if not improved:
            break
    real = real_of(signs)
    parts = s.parts(real)
    wn = s.w_norms(parts)
    if objective == "w_max":
        iv, ia = (int(i) for i in np.unravel_index(int(np.argmax(wn)), wn.shape))
    else:
        iv = int(np.argmax(s.minv_dc(parts)))
        ia = int(np.argmax(wn[iv]))
    v, a = s.v[iv], s.a[ia]
    w0 = parts["Minv"] @ (parts["r0"][iv] + (parts["M"] - s.mc) @ a)
    delta = s.disturbance(w0, parts)
    w = w0 + parts["Minv"] @ delta
    minv_dc = float(s.minv_dc(parts)[iv])
    return WorstState(objective, q, v.copy(), a.copy(), beta, real, -delta,
                      float(np.linalg.norm(w)), minv_dc)


def scenario_through(problem: Problem, state: WorstState, ident: int,
                     config: ScenarioConfig | None = None) -> Scenario:
    """The scenario whose trajectory passes through ``state`` at t = 0 and every period.

    Per joint ``q_d = c + A sin(ωt + φ)`` with ``A sin φ = −q̈_d/ω²``, ``A cos φ = q̇_d/ω``,
    ``c = q + q̈_d/ω²``; the disturbance is the constant ``state.disturbance``; no initial
    error.
    """
    config = config or ScenarioConfig()
    n = problem.robot.dof
    w = frequency(config)
    sin_part, cos_part = -state.qd_ddot / w**2, state.qd_dot / w
    amp, phase = np.hypot(sin_part, cos_part), np.arctan2(sin_part, cos_part)
    centre = state.q - sin_part
    trajectory = Sinusoids(centre, amp[:, None], np.full((n, 1), w), phase[:, None])
    disturbance = Sinusoids(state.disturbance.copy(), np.zeros((n, 1)), np.ones((n, 1)),
                            np.zeros((n, 1)))
    return Scenario(ident, state.real, trajectory, disturbance, np.zeros(n), np.zeros(n),
                    adversarial=state.to_dict())


def witness_configuration(bound: Bound, joint_names: tuple[str, ...],
                          refined: Mapping[str, np.ndarray] | None = None) -> np.ndarray:
    """The bound's worst configuration: the refined one when there is one, else the sample's."""
    key = f"refined:{bound.name}"
    if refined and key in refined:
        return np.asarray(refined[key], float)
    return bound.at.configuration(joint_names)


def adversarial_scenarios(problem: Problem, bounds: Mapping[str, Bound],
                          refined: Mapping[str, np.ndarray] | None = None,
                          config: ScenarioConfig | None = None) -> dict[int, Scenario]:
    """Id -> the adversarial scenario of each bound of :data:`ADVERSARIAL` (see the module)."""
    out = {}
    for ident, name in ADVERSARIAL.items():
        if name not in bounds:
            continue
        q = witness_configuration(bounds[name], problem.joint_names, refined)
        state = worst_state(problem, q, name, config, seed=-ident)
        out[ident] = scenario_through(problem, state, ident, config)
    return out


__all__ = ["ADVERSARIAL", "WorstState", "adversarial_scenarios", "fractions", "frequency",
           "scenario_through", "witness_configuration", "worst_state"]
