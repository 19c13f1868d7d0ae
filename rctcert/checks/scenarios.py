"""A scenario of a closed-loop run, drawn from a seed (so that it can be replayed).

* the real robot (:func:`rctcert.checks.models.draw_realisation`): even seeds a random
  vertex of the parameter box (friction at its bounds), odd seeds a uniform interior point;
* the desired trajectory: per joint a sum of sinusoids whose amplitudes are scaled so that
  ``|q̇_d| ≤ fill·q̇_d,max``, ``|q̈_d| ≤ fill·q̈_d,max`` and ``q_d`` stays inside the region
  shrunk by the initial-error range;
* friction ``τ_f = −F_v q̇ − F_c tanh(q̇/ε_f)`` and a smooth disturbance with
  ``‖d(t)‖ ≤ d̄`` (each joint a sum of sinusoids bounded by ``d̄/√n``);
* the initial error, uniform in ``|e_i(0)| ≤ e₀``, ``|ė_i(0)| ≤ ė₀``.

:class:`ScenarioConfig` holds how scenarios are drawn and integrated;
:func:`rctcert.checks.simulate.run_scenario` runs one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from rctcert.checks.models import Realisation, draw_realisation
from rctcert.problem import Problem

KINDS = ("vertex", "interior")
"""The real robot of a scenario by seed parity: a vertex (even), an interior point (odd)."""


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
    adversarial: dict[str, Any] | None = None
    """For an adversarial scenario (:mod:`rctcert.checks.adversarial`, negative ids), the
    worst state it passes through; None for a scenario drawn from its seed."""

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: the realisation and the initial error.

        The rest follows the seed, or, for an adversarial scenario, its worst state,
        recorded beside.
        """
        out = {"seed": self.seed, "real_robot": self.real.to_dict(),
               "e0": self.e0.tolist(), "edot0": self.edot0.tolist()}
        if self.adversarial is not None:
            out["adversarial"] = dict(self.adversarial)
        return out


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



__all__ = ["KINDS", "Scenario", "ScenarioConfig", "Sinusoids", "draw_scenario"]
