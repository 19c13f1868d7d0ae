"""Closed-loop runs: a real robot from the uncertainty set under the controller of eq. (8).

A run replays a scenario (:mod:`rctcert.checks.scenarios`: the real robot, the desired
trajectory, friction, disturbance and initial error, all drawn from a seed). The real robot
is integrated by pinocchio's forward dynamics (ABA) under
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

import math

import numpy as np
from scipy.integrate import solve_ivp

from rctcert.checks.lmi import sym
from rctcert.checks.models import ControllerModel, Dynamics, real_model
from rctcert.checks.riccati import RATIO_CAP, integrate
from rctcert.checks.scenarios import Scenario, ScenarioConfig, draw_scenario
from rctcert.checks.trace import Trace
from rctcert.problem import Problem
from rctcert.rounding import eigenvalue_allowance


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
                 metric: str = "M", config: ScenarioConfig | None = None,
                 scenario: Scenario | None = None) -> Trace:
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
        scenario: The scenario to run instead of the one drawn from ``seed`` (an
            adversarial scenario, :mod:`rctcert.checks.adversarial`).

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
    sc = scenario if scenario is not None else draw_scenario(problem, seed, config)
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


__all__ = ["output_times", "reaching_time", "run_scenario"]
