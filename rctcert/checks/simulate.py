"""Closed-loop runs: a real robot from the uncertainty set under the controller of eq. (8).

One *scenario* is drawn from a seed (so that it can be replayed):

* the real robot (:func:`rctcert.checks.models.draw_realisation`): even seeds a random
  vertex of the parameter box (friction at its bounds), odd seeds a uniform interior point;
* the desired trajectory: per joint a sum of sinusoids whose amplitudes are scaled so that
  ``|q̇_d| ≤ fill·q̇_d,max``, ``|q̈_d| ≤ fill·q̈_d,max`` and ``q_d`` stays inside the region
  shrunk by the initial-error range;
* friction ``τ_f = −F_v q̇ − F_c tanh(q̇/ε_f)`` and a smooth disturbance with
  ``‖d(t)‖ ≤ d̄`` (each joint a sum of sinusoids bounded by ``d̄/√n``);
* the initial error, uniform in ``|e_i(0)| ≤ e₀``, ``|ė_i(0)| ≤ ė₀``.

The real robot is integrated by pinocchio's forward dynamics (ABA) under
``τ = M_c(q̈_d + k_v ė + μ k_v e) + C_c q̇ + g_c`` with a stiff integrator (SciPy BDF), and
the living choice L(t) by :func:`rctcert.checks.riccati.integrate` along the run. A run
records e, ė, s = ė + L e, ‖L − μI‖/μ and λmax(sym(M L − k_v M_c + C_c)), and checks

1. Lemma 1: ``‖L(t) − μI‖ < μ`` throughout;
2. Corollary 2: ``sym(M L − k_v M_c + C_c) ≺ 0`` throughout;
3. the gating theorem's ultimate bound after ``T_b = max(0, ln(α‖P^½ s(0)‖)/μ)``, with P
   its Lyapunov metric (theory.md): for the living choice (P = M) ``‖s(t)‖ ≤ 1/(α√σ)``
   (eq. 36); for the relaxed and original theorems (P = M_c) their own conclusion
   ``‖M_c^½ s(t)‖ ≤ 1/α``, recorded in rad/s as ``‖M_c^½ s‖/√σ_c ≤ 1/(α√σ_c)``;

and that the run stayed in the region (q in the box, |q̇| ≤ q̇_max), where the theorems apply.
A run whose Riccati solution left its ball (the trace of L stops there) or whose
integration failed never counts as meeting the ultimate bound: the bound is checked only
on a complete trace.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp

from rctcert.checks.lmi import sym
from rctcert.checks.models import (
    ControllerModel,
    Dynamics,
    Realisation,
    draw_realisation,
    real_model,
)
from rctcert.checks.riccati import RATIO_CAP, integrate
from rctcert.problem import Problem
from rctcert.rounding import eigenvalue_allowance

KINDS = ("vertex", "interior")


@dataclass(frozen=True)
class ScenarioConfig:
    """How scenarios are drawn and integrated.

    Attributes:
        error0: Initial position error range, ``|e_i(0)| ≤ error0`` (rad).
        error_rate0: Initial velocity error range, ``|ė_i(0)| ≤ error_rate0`` (rad/s).
        harmonics: Sinusoids per joint in the desired trajectory and the disturbance.
        omega: Range of their angular frequencies (rad/s).
        fill: Fraction of the q̇_d and q̈_d bounds the trajectory may use.
        friction_eps: Velocity scale of the smooth Coulomb term (rad/s).
        samples: Output times on a uniform grid (plus a geometric grid near t = 0).
        settle: Time after T_b a run lasts when no duration is given (s).
        rtol, atol: Integrator tolerances.

    """

    error0: float = 0.05
    error_rate0: float = 0.1
    harmonics: int = 3
    omega: tuple[float, float] = (0.5, 3.0)
    fill: float = 0.8
    friction_eps: float = 0.01
    samples: int = 601
    settle: float = 2.0
    rtol: float = 1e-7
    atol: float = 1e-9

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready."""
        return {"error0_rad": self.error0, "error_rate0_rad_s": self.error_rate0,
                "harmonics": self.harmonics, "omega_rad_s": list(self.omega),
                "fill": self.fill, "friction_eps_rad_s": self.friction_eps,
                "samples": self.samples, "settle_s": self.settle,
                "rtol": self.rtol, "atol": self.atol}


@dataclass(frozen=True)
class Sinusoids:
    """``x_i(t) = c_i + Σ_h a_ih sin(ω_ih t + φ_ih)`` and its derivatives."""

    centre: np.ndarray
    amp: np.ndarray
    omega: np.ndarray
    phase: np.ndarray

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Value, first and second time derivatives at t."""
        arg = self.omega * t + self.phase
        s, c = np.sin(arg), np.cos(arg)
        return (self.centre + (self.amp * s).sum(axis=1),
                (self.amp * self.omega * c).sum(axis=1),
                -(self.amp * self.omega**2 * s).sum(axis=1))


@dataclass(frozen=True)
class Scenario:
    """Everything one run depends on, drawn from ``seed``."""

    seed: int
    real: Realisation
    trajectory: Sinusoids
    disturbance: Sinusoids
    e0: np.ndarray
    edot0: np.ndarray

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready (the realisation and the initial error; the rest follows the seed)."""
        return {"seed": self.seed, "real_robot": self.real.to_dict(),
                "e0": self.e0.tolist(), "edot0": self.edot0.tolist()}


def _sinusoids(rng: np.random.Generator, n: int, config: ScenarioConfig
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    h = config.harmonics
    amp = rng.uniform(0.2, 1.0, size=(n, h))
    omega = rng.uniform(*config.omega, size=(n, h))
    phase = rng.uniform(0, 2 * np.pi, size=(n, h))
    return amp, omega, phase


def draw_scenario(problem: Problem, seed: int, config: ScenarioConfig | None = None
                  ) -> Scenario:
    """The scenario of ``seed`` (see the module docstring)."""
    config = config or ScenarioConfig()
    rng = np.random.default_rng([int(seed), 0x5C3])
    n = problem.robot.dof
    real = draw_realisation(problem, rng, KINDS[int(seed) % 2])

    amp, omega, phase = _sinusoids(rng, n, config)
    margin = 2 * config.error0
    half = np.maximum(0.5 * (problem.q_max - problem.q_min) - margin, 0.0)
    scale = np.min(np.stack([
        config.fill * problem.qd_dot_max / (amp * omega).sum(axis=1),
        config.fill * problem.qd_ddot_max / (amp * omega**2).sum(axis=1),
        half / amp.sum(axis=1),
    ]), axis=0)
    amp = amp * scale[:, None]
    reach = amp.sum(axis=1)
    lo, hi = problem.q_min + margin + reach, problem.q_max - margin - reach
    centre = np.where(hi > lo, rng.uniform(np.minimum(lo, hi), np.maximum(lo, hi)),
                      problem.q_centre)
    trajectory = Sinusoids(centre, amp, omega, phase)

    d_amp, d_omega, d_phase = _sinusoids(rng, n, config)
    level = problem.spec.uncertainty.disturbance * (1.0 if real.kind == "vertex"
                                                    else rng.uniform(0, 1))
    d_amp = d_amp / d_amp.sum(axis=1, keepdims=True) * level / math.sqrt(n)
    disturbance = Sinusoids(np.zeros(n), d_amp, d_omega, d_phase)

    e0 = rng.uniform(-config.error0, config.error0, size=n)
    edot0 = rng.uniform(-config.error_rate0, config.error_rate0, size=n)
    return Scenario(int(seed), real, trajectory, disturbance, e0, edot0)


@dataclass
class Trace:
    """One closed-loop run: arrays over the output times, and its checks.

    Attributes:
        t: Times (s).
        q, qdot: The real robot's state (T, n).
        qd: Desired positions (T, n).
        e, edot: Tracking error and its rate (T, n).
        s: ``ė + L e`` (T, n).
        L_ratio: ``‖L(t) − μI‖/μ`` (T,).
        cor2_eig: ``λmax(sym(M L − k_v M_c + C_c))`` (T,), kg·m²/s.
        s_norm: ``‖s(t)‖`` (T,).
        tau: Controller torque (T, n).
        s_measure: What the ultimate bound is checked on (T,), rad/s: ``‖s‖`` for the
            living choice, ``‖M_c^½ s‖/√σ_c`` for the relaxed and original theorems.
        checks: The run's verdicts and margins (see :func:`run_scenario`).
        scenario: What the run was drawn from.

    """

    t: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    qd: np.ndarray
    e: np.ndarray
    edot: np.ndarray
    s: np.ndarray
    L_ratio: np.ndarray
    cor2_eig: np.ndarray
    s_norm: np.ndarray
    tau: np.ndarray
    s_measure: np.ndarray
    checks: dict[str, Any] = field(default_factory=dict)
    scenario: dict[str, Any] = field(default_factory=dict)

    ARRAYS = ("t", "q", "qdot", "qd", "e", "edot", "s", "L_ratio", "cor2_eig", "s_norm", "tau",
              "s_measure")

    @property
    def passed(self) -> bool:
        """All checks of the run passed."""
        return bool(self.checks.get("passed", False))

    def arrays(self) -> dict[str, np.ndarray]:
        """The time series by name."""
        return {k: getattr(self, k) for k in self.ARRAYS}

    def save_npz(self, path: str | Path) -> Path:
        """Write the arrays (and the checks as JSON text) to a ``.npz`` file."""
        import json

        path = Path(path)
        arrays: dict[str, Any] = dict(self.arrays())
        arrays["meta"] = np.array(json.dumps({"checks": self.checks, "scenario": self.scenario}))
        np.savez_compressed(path, **arrays)
        return path

    def save_csv(self, path: str | Path) -> Path:
        """Write one row per output time, one column per scalar (``e_0``, ``e_1``, ...)."""
        path = Path(path)
        cols: list[tuple[str, np.ndarray]] = []
        for name, arr in self.arrays().items():
            if arr.ndim == 1:
                cols.append((name, arr))
            else:
                cols.extend((f"{name}_{j}", arr[:, j]) for j in range(arr.shape[1]))
        with path.open("w", newline="", encoding="utf-8") as fh:
            writer = csv.writer(fh)
            writer.writerow([c for c, _ in cols])
            for i in range(len(self.t)):
                writer.writerow([repr(float(a[i])) for _, a in cols])
        return path


def output_times(duration: float, kv: float, samples: int) -> np.ndarray:
    """A uniform grid on [0, duration] plus a geometric one resolving the fast mode (1/k_v)."""
    fast = np.geomspace(min(0.01, 0.1 / kv), min(0.2, duration), 40)
    return np.unique(np.concatenate([np.linspace(0.0, duration, samples), fast]))


def reaching_time(alpha: float, mu: float, m0: np.ndarray, s0: np.ndarray) -> float:
    """``T_b = max(0, ln(α‖P^½ s(0)‖)/μ)`` (theory.md, Lemma 2) with the run's own P(q(0)).

    :func:`rctcert.theorems.reaching_time` is the certificate's version, which bounds
    ``‖M^½ s(0)‖`` by ``√‖M‖ ‖s(0)‖`` for a table of ``‖s(0)‖``.
    """
    norm = math.sqrt(max(float(s0 @ m0 @ s0), 0.0))
    return 0.0 if norm == 0 else max(0.0, math.log(alpha * norm) / mu)


def run_scenario(problem: Problem, kv: float, mu: float, alpha: float, seed: int,
                 duration: float | None = None, *, sigma: float | None = None,
                 metric: str = "M", config: ScenarioConfig | None = None) -> Trace:
    """Simulate the scenario of ``seed`` at gain ``kv`` and check it.

    Args:
        problem: The resolved spec and robot.
        kv: k_v (1/s).
        mu: μ (1/s).
        alpha: α of the gating theorem (s/√(kg·m²)), e.g. the certificate's ``gains.alpha``.
        seed: Scenario seed (the same seed replays the same run bit for bit).
        duration: Simulated time (s); default ``T_b + settle``.
        sigma: σ_P, inf λmin of the metric (σ for ``M``, σ_c for ``M_c``): the ultimate
            bound in rad/s is ``1/(α√σ_P)``; default the smallest eigenvalue of P along the
            run (its own, tighter, value). For ``M_c`` it only scales the recorded measure:
            the check ``α‖M_c^½ s‖ ≤ 1`` does not depend on it.
        metric: The gating theorem's Lyapunov metric P, ``"M"`` (living choice) or ``"M_c"``
            (relaxed, original).
        config: How the scenario is drawn and integrated.

    Returns:
        The trace, with ``checks``: ``riccati_max_ratio``, ``cor2_max_eig``,
        ``s_bound``, ``s_ratio`` (max of ‖s‖/bound after T_b), ``T_b``, ``in_region``,
        ``integrator``, the verdicts ``riccati_ok``, ``cor2_ok``, ``s_ok`` and ``passed``.
        A run that ends before T_b (an explicit short ``duration``), or whose trace of s
        is incomplete after T_b (the Riccati solution left its ball, the integrator
        failed), has ``s_checked`` false and does not pass.

    """
    if metric not in ("M", "M_c"):
        raise ValueError(f"metric must be 'M' or 'M_c', got {metric!r}")
    config = config or ScenarioConfig()
    sc = draw_scenario(problem, seed, config)
    n = problem.robot.dof
    real = Dynamics(real_model(problem, sc.real))
    ctrl = ControllerModel(problem)
    visc, coul = sc.real.viscous, sc.real.coulomb

    def torque(t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        qd, qd_dot, qd_ddot = sc.trajectory(t)
        e, edot = qd - q, qd_dot - v
        return (ctrl.mass(q) @ (qd_ddot + kv * edot + mu * kv * e)
                + ctrl.coriolis(q, v) @ v + ctrl.gravity(q))

    def rhs(t: float, x: np.ndarray) -> np.ndarray:
        q, v = x[:n], x[n:]
        tau = torque(t, q, v) - visc * v - coul * np.tanh(v / config.friction_eps)
        tau = tau + sc.disturbance(t)[0]
        return np.concatenate([v, real.forward(q, v, tau)])

    qd0, qd_dot0, _ = sc.trajectory(0.0)
    q0, v0 = qd0 - sc.e0, qd_dot0 - sc.edot0
    s0 = sc.edot0 + mu * sc.e0

    def lyapunov_metric(qq: np.ndarray) -> np.ndarray:
        return real.mass(qq) if metric == "M" else ctrl.mass(qq)

    t_b = reaching_time(alpha, mu, lyapunov_metric(q0), s0)
    if duration is None:
        duration = t_b + max(config.settle, 3.0 / mu)
    t_eval = output_times(duration, kv, config.samples)
    sol = solve_ivp(rhs, (0.0, duration), np.concatenate([q0, v0]), method="BDF",
                    t_eval=t_eval, dense_output=True, rtol=config.rtol, atol=config.atol)
    integrator = "ok" if sol.status == 0 else f"failed: {sol.message}"
    t = sol.t
    q, v = sol.y[:n].T, sol.y[n:].T
    traj = [sc.trajectory(ti) for ti in t]
    qd = np.array([tr[0] for tr in traj])
    e = qd - q
    edot = np.array([tr[1] for tr in traj]) - v

    def coefficients(time: float) -> tuple[np.ndarray, np.ndarray]:
        x = sol.sol(min(max(time, 0.0), t[-1]))
        qq, vv = x[:n], x[n:]
        m = real.mass(qq)
        mc = ctrl.mass(qq)
        p = np.linalg.solve(m, mc)
        r = np.linalg.solve(m, real.coriolis(qq, vv) - ctrl.coriolis(qq, vv))
        return kv * p + r, mu * kv * p

    ric = integrate(coefficients, mu, n, t, rtol=config.rtol, atol=config.atol)
    s = edot + np.einsum("tij,tj->ti", ric.L, e)
    cor2 = np.full(len(t), np.nan)
    lam_min = np.inf
    energy = np.full(len(t), np.nan)  # ‖M_c^½ s‖, for the controller metric
    tau = np.empty_like(q)
    for i, ti in enumerate(t):
        m, mc = real.mass(q[i]), ctrl.mass(q[i])
        p = m if metric == "M" else mc
        if sigma is None:  # the run's own σ_P, only when none is given
            lam_min = min(lam_min, float(np.linalg.eigvalsh(p)[0]))
        if metric == "M_c":
            energy[i] = math.sqrt(max(float(s[i] @ p @ s[i]), 0.0))
        tau[i] = torque(ti, q[i], v[i])
        if np.all(np.isfinite(ric.L[i])):
            a = sym(m @ ric.L[i] - kv * mc + ctrl.coriolis(q[i], v[i]))
            lam = np.linalg.eigvalsh(a)
            # An upper bound of the true λmax: the computed one plus its rounding allowance.
            cor2[i] = lam[-1] + eigenvalue_allowance(n, np.abs(lam).max())
    s_norm = np.linalg.norm(s, axis=1)
    sigma_p = sigma if sigma is not None else lam_min
    bound = 1.0 / (alpha * math.sqrt(sigma_p))
    s_measure = s_norm if metric == "M" else energy / math.sqrt(sigma_p)
    after = t >= t_b
    finished = sol.status == 0 and ric.status == "ok"
    complete = bool(after.any() and finished and np.all(np.isfinite(s_measure[after])))
    s_ratio = float(np.max(s_measure[after]) / bound) if complete else float("nan")
    slack = 1e-9
    in_region = bool(np.all(q >= problem.q_min - slack) and np.all(q <= problem.q_max + slack)
                     and np.all(np.abs(v) <= problem.qdot_max + slack))
    checks = {
        "riccati_max_ratio": ric.max_ratio,
        "riccati_status": ric.status,
        "riccati_ok": bool(ric.status == "ok" and ric.max_ratio < 1),
        "cor2_max_eig": float(np.nanmax(cor2)) if np.isfinite(cor2).any() else None,
        "cor2_ok": bool(finished and np.all(cor2 < 0)),
        "T_b": t_b,
        "s_bound": bound,
        "s_measure": "‖s‖" if metric == "M" else "‖M_c^½ s‖/√σ_c",
        "metric": metric,
        "sigma": sigma_p,
        "sigma_source": "given" if sigma is not None else f"λmin({metric}) along the run",
        "s_ratio": s_ratio,
        "s_checked": complete,
        "s_ok": bool(complete and s_ratio <= 1),
        "in_region": in_region,
        "integrator": integrator,
        "duration": float(duration),
        "kv": float(kv),
    }
    checks["passed"] = bool(checks["riccati_ok"] and checks["cor2_ok"] and checks["s_ok"]
                            and in_region and sol.status == 0)
    if ric.status == "left-ball":
        checks["riccati_max_ratio"] = max(ric.max_ratio, RATIO_CAP)
    return Trace(t, q, v, qd, e, edot, s, ric.ratio, cor2, s_norm, tau, s_measure, checks,
                 {**sc.to_dict(), "config": config.to_dict()})
