"""Lemma 1 by solving its Riccati equation, frozen in time at sampled states and along runs.

With ``D = M⁻¹(k_v M_c + ΔC)`` and ``F = μ k_v M⁻¹ M_c`` (theory.md, closed loop) the
living choice of L solves ``L̇ = F + (L − D)L`` from ``L(0) = μI``; Lemma 1 says that for
``k_v > k_1`` the solution stays in the ball ``‖L − μI‖ < μ``. Writing ``P = M⁻¹M_c`` and
``R = M⁻¹ΔC`` makes the gain explicit: ``D = k_v P + R``, ``F = μ k_v P``.

**Frozen time.** At a state the equilibria solve the quadratic matrix equation
``L² − DL + F = 0``. They are the graph subspaces ``[I; L]`` of
``H = [[0, I], [−F, D]]`` (``H [I; L] = [I; L] L``): as k_v → ∞ the eigenvalues of H split
into n near μ (the branch that starts at μI, L → μI + O(1/k_v)) and n near k_v·eig(P). The
branch is read off an ordered real Schur form of H (the n eigenvalues of smallest modulus),
after checking that the two groups stay apart at every gain of a ladder k_v·2^j above
k_v (else the branch has folded on the way down), and polished by Newton's method on the
Sylvester equation
``(L − D)H + HL = −(L² − DL + F)``; :func:`continuation` follows the same branch by
Newton from large gains down to k_v, and the tests check that the two agree. When the two
groups of eigenvalues have merged (a complex pair straddles the split) the branch has
ended: no real equilibrium continues μI there, and the ratio is reported as infinite.

**Along a run.** :func:`integrate` solves ``L̇ = F(t) + (L − D(t))L`` with a stiff
integrator (SciPy BDF, analytic Jacobian) along the state of a simulated run.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.linalg
from scipy.integrate import solve_ivp

RESIDUAL_TOL = 1e-9
"""Relative residual ``‖L² − DL + F‖ / (‖L‖² + ‖D‖‖L‖ + ‖F‖)`` a frozen solution must reach."""
NEWTON_STEPS = 30
JUMP = 0.25
SPLIT_GAP = 1e-9
LADDER_TOP = 2.0**24
"""The Schur route checks the eigenvalue split at k_v·2^j up to this factor (beyond it the
branch is within O(2^-24) of μI and cannot fold)."""
RATIO_CAP = 10.0
"""A run's ‖L − μI‖/μ above this stops the integration (L has left the ball for good)."""


@dataclass(frozen=True)
class FrozenData:
    """``P = M⁻¹M_c`` and ``R = M⁻¹ΔC`` per state (N, n, n), and μ."""

    P: np.ndarray
    R: np.ndarray
    mu: float

    @classmethod
    def from_matrices(cls, M: np.ndarray, Mc: np.ndarray, C: np.ndarray, Cc: np.ndarray,
                      mu: float) -> FrozenData:
        """From the real M and C and the controller's M_c and C_c."""
        return cls(np.linalg.solve(M, Mc), np.linalg.solve(M, C - Cc), float(mu))

    def coefficients(self, kv: float) -> tuple[np.ndarray, np.ndarray]:
        """D and F at gain k_v."""
        return kv * self.P + self.R, self.mu * kv * self.P


@dataclass(frozen=True)
class FrozenSolution:
    """The μI branch of ``L² − DL + F = 0`` at each state.

    Attributes:
        L: (N, n, n), NaN where the branch does not exist.
        ratio: ``‖L − μI‖/μ`` (inf where the branch does not exist).
        residual: Relative residual of the equation.
        exists: Whether a real solution on the branch was found and converged.

    """

    L: np.ndarray
    ratio: np.ndarray
    residual: np.ndarray
    exists: np.ndarray


def residual(L: np.ndarray, D: np.ndarray, F: np.ndarray) -> float:
    """Relative residual of ``L² − DL + F = 0``."""
    g = L @ L - D @ L + F
    scale = np.linalg.norm(L) ** 2 + np.linalg.norm(D) * np.linalg.norm(L) + np.linalg.norm(F)
    return float(np.linalg.norm(g) / scale)


def newton(L: np.ndarray, D: np.ndarray, F: np.ndarray, steps: int = NEWTON_STEPS
           ) -> tuple[np.ndarray, float]:
    """Newton's method on ``L² − DL + F = 0`` from L; returns L and its relative residual."""
    best, best_res = L, residual(L, D, F)
    for _ in range(steps):
        if best_res < RESIDUAL_TOL * 1e-3:
            break
        g = L @ L - D @ L + F
        try:
            step = scipy.linalg.solve_sylvester(L - D, L, -g)
        except (np.linalg.LinAlgError, ValueError):
            break
        if not np.all(np.isfinite(step)):
            break
        L = L + step
        res = residual(L, D, F)
        if res < best_res:
            best, best_res = L, res
        elif res > 10 * best_res:
            break
    return best, best_res


def _companion(D: np.ndarray, F: np.ndarray) -> np.ndarray:
    n = len(D)
    return np.block([[np.zeros((n, n)), np.eye(n)], [-F, D]])


def _split(D: np.ndarray, F: np.ndarray) -> float | None:
    """A modulus separating the n small eigenvalues of H from the n large, or None."""
    n = len(D)
    mods = np.sort(np.abs(np.linalg.eigvals(_companion(D, F))))
    if not mods[n - 1] < mods[n] * (1 - SPLIT_GAP):
        return None  # the two groups have merged
    return float(0.5 * (mods[n - 1] + mods[n]))


def on_branch(P: np.ndarray, R: np.ndarray, mu: float, kv: float) -> bool:
    """Whether the eigenvalue groups of H stay apart on the ladder ``k_v·2^j ≤ k_v·LADDER_TOP``.

    If they merge on the way, the μI branch has ended (folded) above k_v, and a split seen
    again at k_v belongs to another branch. A ladder can step over a narrow merge, so this
    is a screen; :func:`continuation` is the reference.
    """
    k = kv
    while k <= kv * LADDER_TOP:
        if _split(k * P + R, mu * k * P) is None:
            return False
        k *= 2
    return True


def schur_solvent(D: np.ndarray, F: np.ndarray) -> np.ndarray | None:
    """The solvent of the n smallest-modulus eigenvalues of ``[[0, I], [−F, D]]``, or None."""
    n = len(D)
    cut = _split(D, F)
    if cut is None:
        return None
    h = _companion(D, F)
    _, z, sdim = scipy.linalg.schur(h, output="real",
                                    sort=lambda re, im: np.hypot(re, im) < cut)
    if int(sdim) != n:
        return None
    z11, z21 = z[:n, :n], z[n:, :n]
    if np.linalg.cond(z11) > 1e12:
        return None
    return np.asarray(np.linalg.solve(z11.T, z21.T).T)


def solve_frozen(data: FrozenData, kv: float, *, method: str = "continuation"
                 ) -> FrozenSolution:
    """The μI branch at gain k_v at every state (``method``: continuation | schur)."""
    d_all, f_all = data.coefficients(kv)
    size, n = data.P.shape[0], data.P.shape[-1]
    out = np.full((size, n, n), np.nan)
    res = np.full(size, np.inf)
    for i in range(size):
        if method == "schur":
            start = (schur_solvent(d_all[i], f_all[i])
                     if on_branch(data.P[i], data.R[i], data.mu, kv) else None)
            if start is None:
                continue
            out[i], res[i] = newton(start, d_all[i], f_all[i])
        elif method == "continuation":
            sol = continuation(data.P[i], data.R[i], data.mu, kv)
            if sol is not None:
                out[i], res[i] = sol, residual(sol, d_all[i], f_all[i])
        else:
            raise ValueError(f"unknown method {method!r}; use schur or continuation")
    exists = res < RESIDUAL_TOL
    out[~exists] = np.nan
    eye = np.eye(n)
    ratio = np.full(size, np.inf)
    for j in np.flatnonzero(exists):
        ratio[j] = np.linalg.norm(out[j] - data.mu * eye, 2) / data.mu
    return FrozenSolution(out, ratio, res, exists)


def continuation(P: np.ndarray, R: np.ndarray, mu: float, kv: float, *,
                 start_ratio: float = 1e-4, max_factor: float = 2.0) -> np.ndarray | None:
    """Follow the branch from ``L ≈ μI`` at a large gain down to k_v by Newton steps.

    It starts where the first-order estimate ``‖Q‖/μ ≈ ‖P⁻¹(μI − R)‖/k`` is
    ``start_ratio`` (Newton from μI converges there at once), then lowers the gain by up to
    ``max_factor`` per step with a secant predictor. A step is halved (in log k) when
    Newton does not converge or lands more than ``JUMP·μ`` from the prediction (another
    branch); None when the step collapses before k_v (the branch folds).
    """
    n = len(P)
    eye = np.eye(n)
    k = max(kv, float(np.linalg.norm(np.linalg.solve(P, mu * eye - R), 2)) / start_ratio)
    L, res = newton(mu * eye, k * P + R, mu * k * P)
    if res > RESIDUAL_TOL:
        return None
    prev: tuple[float, np.ndarray] | None = None
    log_step = np.log(max_factor)
    while k > kv:
        k_next = max(kv, k / np.exp(log_step))
        pred = L if prev is None else L + (L - prev[1]) * (np.log(k_next / k)
                                                           / np.log(k / prev[0]))
        cand, res = newton(pred, k_next * P + R, mu * k_next * P)
        if res < RESIDUAL_TOL and np.linalg.norm(cand - pred, 2) <= JUMP * mu:
            prev, L, k = (k, L), cand, k_next
            log_step = min(log_step * 1.5, np.log(max_factor))
        else:
            log_step /= 2
            if log_step < 1e-6:
                return None
    return L


@dataclass(frozen=True)
class RiccatiRun:
    """L(t) along a run.

    Attributes:
        t: Times (s) where L is reported.
        L: (T, n, n), NaN after a terminated integration.
        ratio: ``‖L(t) − μI‖/μ`` (NaN after termination).
        max_ratio: Its largest value (≥ RATIO_CAP when the integration was stopped).
        status: ``"ok"``, ``"left-ball"`` (stopped at RATIO_CAP) or ``"integrator: ..."``.

    """

    t: np.ndarray
    L: np.ndarray
    ratio: np.ndarray
    max_ratio: float
    status: str


def integrate(coefficients: Callable[[float], tuple[np.ndarray, np.ndarray]], mu: float,
              n: int, t_eval: np.ndarray, *, rtol: float = 1e-8, atol: float = 1e-10
              ) -> RiccatiRun:
    """Integrate ``L̇ = F(t) + (L − D(t))L``, ``L(0) = μI`` (BDF, analytic Jacobian).

    Args:
        coefficients: ``t -> (D(t), F(t))`` along the run.
        mu: μ (1/s).
        n: Dimension.
        t_eval: Increasing output times starting at 0.
        rtol: Relative tolerance of the integrator.
        atol: Absolute tolerance, in units of μ.

    """
    eye = np.eye(n)

    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        d, f = coefficients(t)
        L = y.reshape(n, n)
        return (f + (L - d) @ L).reshape(-1)

    def jac(t: float, y: np.ndarray) -> np.ndarray:
        d, _ = coefficients(t)
        L = y.reshape(n, n)
        return np.kron(L - d, eye) + np.kron(eye, L.T)

    def leave(t: float, y: np.ndarray) -> float:
        return float(RATIO_CAP - np.linalg.norm(y.reshape(n, n) - mu * eye, 2) / mu)

    leave.terminal = True  # type: ignore[attr-defined]
    sol = solve_ivp(rhs, (float(t_eval[0]), float(t_eval[-1])), (mu * eye).reshape(-1),
                    method="BDF", t_eval=t_eval, jac=jac, rtol=rtol, atol=atol * mu,
                    events=leave)
    size = len(t_eval)
    big = np.full((size, n, n), np.nan)
    got = sol.y.shape[1]
    big[:got] = sol.y.T.reshape(got, n, n)
    ratio = np.full(size, np.nan)
    ratio[:got] = np.linalg.norm(big[:got] - mu * eye, 2, axis=(1, 2)) / mu
    if sol.status == 1:
        status, worst = "left-ball", RATIO_CAP
    elif sol.status == 0:
        status, worst = "ok", float(np.nanmax(ratio))
    else:
        status, worst = f"integrator: {sol.message}", float("nan")
    return RiccatiRun(np.asarray(t_eval), big, ratio, worst, status)
