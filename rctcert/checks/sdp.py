"""Corollary 2 by semidefinite programming (cvxpy + Clarabel), every solution re-checked.

The LMI of theory.md, at a state,

    X(k_v, ε, t) = [ A(k_v) − tI + (ε/4) M²   μ I ]
                   [ μ I                      −ε I ]  ≼ 0,   A = sym(C_c) + μM − k_v M_c,

is solved two ways: per state for the smallest k_v (t = 0), and per state for the margin
at the configured k_v (the smallest t: the worst case over L of
λmax(sym(ML − k_v M_c + C_c)), kg·m²/s). The one k_v that serves every state (one ε per
state) is the largest per-state gain (:func:`gain_common`: that problem decouples). The
solver sees a congruent, scaled copy of X (``diag(M_c^-½, c I)/√s``: the gain in units of
a reference value, ε in units of 2μ/λmax(M), both diagonal blocks of order one); the
re-check uses X itself.

**Nothing the solver says is trusted.** A returned (k, ε) is accepted only when
``λmax(X(k + η|k|, ε, 0)) < 0`` with the eigenvalue's rounding allowance added (so
``k + η|k|`` provably suffices) and k is not below the
lower bound of a witness vector (:mod:`rctcert.checks.lmi`); the margin likewise. A solver
exception, a status other than optimal, or a failed re-check is reported as
``solver-error``, never as a pass.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from functools import partial
from typing import Any

import cvxpy as cp
import numpy as np

from rctcert.checks.lmi import Bracket, Cor2, sym
from rctcert.checks.workers import map_runs, usable_workers
from rctcert.rounding import eigenvalue_allowance

SOLVER = "CLARABEL"
PARALLEL_FROM = 10
"""Joints from which the per-state SDPs are spread over worker processes: at 20 joints
one costs 0.33 s (64 states: 21 s in one process); at 6, ~10 ms, less than a fork."""
RECHECK_INFLATE = 1e-6
"""η: the re-check certifies k + η|k| (t + η·max(|t|, ‖A‖) for a margin). Clarabel's default
relative gap is 1e-8, so a correct solution passes with two orders to spare, and a value
changed by more than about 1e-6 (relative) fails either the certificate or the witness
bound."""
AGREE_RTOL = 1e-5
"""How far an SDP value may sit from the solver-free golden-section value (relative)."""


RETRY_SETTINGS = {"max_iter": 400, "equilibrate_max_iter": 50}
"""Clarabel settings for a second attempt when the first is not optimal. On ur5's batch of
64 states the default ends ``optimal_inaccurate``; more equilibration reaches ``optimal``
(and the re-check, which alone decides acceptance, passes)."""


def _solve(problem: cp.Problem) -> None:
    """Solve with Clarabel (one place, so that a test can make the solver fail).

    A non-optimal first attempt is retried once with :data:`RETRY_SETTINGS`. cvxpy's
    "may be inaccurate" warning is silenced: the status is recorded and the solution
    re-checked instead.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        problem.solve(solver=SOLVER)
        if problem.status != cp.OPTIMAL:
            problem.solve(solver=SOLVER, **RETRY_SETTINGS)


@dataclass(frozen=True)
class SdpSolution:
    """What one or more SDPs returned, per state, before and after the re-check.

    Attributes:
        value: The solver's k_v (or t) per state (NaN where it returned none).
        eps: The solver's ε per state.
        solver_status: cvxpy's status per state (``"optimal"``, ..., or ``"error: ..."``).
        certified: The value the re-check proves: k + η|k| (t + η·max(|t|, ‖A‖)).
        recheck_eig: λmax of the returned block matrix at the certified value.
        lower: The witness lower bound (solver-free).
        ok: Per state: solver optimal, block negative definite, value ≥ lower bound.

    """

    value: np.ndarray
    eps: np.ndarray
    solver_status: list[str]
    certified: np.ndarray
    recheck_eig: np.ndarray
    lower: np.ndarray
    ok: np.ndarray
    notes: list[str] = field(default_factory=list)

    @property
    def all_ok(self) -> bool:
        """Every state solved and re-checked."""
        return bool(np.all(self.ok))

    def summary(self) -> dict[str, Any]:
        """The solver's side of a certificate entry."""
        statuses = sorted(set(self.solver_status))
        return {
            "solver": SOLVER,
            "solver_status": statuses[0] if len(statuses) == 1 else statuses,
            "recheck": "passed" if self.all_ok else "failed",
            "recheck_max_eig": _finite_max(self.recheck_eig),
            **({"notes": self.notes} if self.notes else {}),
        }


def _finite_max(a: np.ndarray) -> float | None:
    a = a[np.isfinite(a)]
    return float(a.max()) if len(a) else None


class _StateProblem:
    """``min z`` s.t. ``sym([[P0 − zI + e·P1, P2], [P2ᵀ, −eI]]) ≼ 0``: one state, re-solvable.

    The data are cvxpy parameters (DPP), so each state costs a solve, not a compilation.
    """

    def __init__(self, n: int):
        self.p0 = cp.Parameter((n, n), symmetric=True)
        self.p1 = cp.Parameter((n, n), symmetric=True)
        self.p2 = cp.Parameter((n, n))
        self.z = cp.Variable()
        self.e = cp.Variable()
        eye = np.eye(n)
        x = cp.bmat([[self.p0 - self.z * eye + self.e * self.p1, self.p2],
                     [self.p2.T, -self.e * eye]])
        self.problem = cp.Problem(cp.Minimize(self.z), [0.5 * (x + x.T) << 0])

    def solve(self, p0: np.ndarray, p1: np.ndarray, p2: np.ndarray
              ) -> tuple[float, float, str]:
        self.p0.value, self.p1.value, self.p2.value = sym(p0), sym(p1), p2
        try:
            _solve(self.problem)
        except (cp.error.SolverError, ValueError, ArithmeticError) as err:
            return np.nan, np.nan, f"error: {err}"
        z, e = self.z.value, self.e.value
        if z is None or e is None:
            return np.nan, np.nan, str(self.problem.status)
        return float(z), float(e), str(self.problem.status)


def _solve_each(c: Cor2, p0: np.ndarray, p1: np.ndarray, p2: np.ndarray, s: np.ndarray,
                workers: int | None = None) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Per state, ``min z`` of ``X ≼ 0`` with X congruent to theory.md's block.

    ``p0`` is the ε-free top-left block (in units of ``s``), ``p1`` multiplies ε and ``p2``
    is the off-diagonal block before scaling; the second block row is scaled by
    ``c = √(s/ε₀)`` so that ε (in units of ε₀ = :meth:`Cor2.eps_unit`) meets ``−eI``.
    Returns z·s and ε per state, and the solver statuses.

    From :data:`PARALLEL_FROM` joints the states are cut into one contiguous chunk per
    worker (:func:`rctcert.checks.workers.map_runs`), each solved by its own
    :class:`_StateProblem`: every state is its own SDP (no warm start), so the solutions are
    those of one process, bit for bit.
    """
    eps0 = c.eps_unit()
    n = c.M.shape[-1]
    data = [(p0[i] / s[i], eps0[i] / s[i] * p1[i], c.mu * np.sqrt(s[i] / eps0[i]) / s[i] * p2[i])
            for i in range(len(s))]
    size = usable_workers(len(data), workers) if n >= PARALLEL_FROM else 1
    bounds = np.linspace(0, len(data), size + 1).round().astype(int)
    chunks = [data[a:b] for a, b in zip(bounds[:-1], bounds[1:], strict=True)]
    solved = [r for part in map_runs(partial(_solve_chunk, n), chunks, size) for r in part]
    value = np.array([z for z, _, _ in solved], float) * s if solved else np.zeros(0)
    eps = np.array([e for _, e, _ in solved], float) * eps0 if solved else np.zeros(0)
    return value, eps, [st for _, _, st in solved]


def _solve_chunk(n: int, data: list[tuple[np.ndarray, np.ndarray, np.ndarray]]
                 ) -> list[tuple[float, float, str]]:
    """``_StateProblem(n).solve`` on each state's scaled data, in order."""
    sp = _StateProblem(n)
    return [sp.solve(*d) for d in data]


def gain_per_state(c: Cor2, reference: np.ndarray, workers: int | None = None
                   ) -> SdpSolution:
    """Smallest k_v of Corollary 2 at each state (one SDP each), re-checked.

    Args:
        c: The states.
        reference: A positive gain scale per state (e.g. the golden-section value).
        workers: Processes for the SDPs (see :func:`_solve_each`; never changes them).

    """
    b, g, _, w = c.whitened()
    s = np.maximum(np.abs(reference), 1e-12)
    value, eps, status = _solve_each(c, b, g, w, s, workers)
    return recheck_gain(c, value, eps, status, s)


def gain_common(c: Cor2, each: SdpSolution, reference: float) -> SdpSolution:
    """The smallest k_v for which Corollary 2 holds at every state, from the per-state SDPs.

    The batch SDP ``min k s.t. ∃ ε_i > 0: X_i(k, ε_i) ≼ 0 at every state i`` decouples: its
    constraints share only k, and each state's feasible k form a half-line ``[k_i, ∞)``
    (X_i falls with k, as ``−k M_c`` with M_c ≻ 0). So its optimum is ``max_i k_i``, each
    state keeping its own ε_i, and no second solve is needed (at 20 joints the batch SDP
    cost 34 s against 20 s for all 64 per-state ones; ``tests/test_checks_sdp.py`` solves it
    as the reference). The common k is re-checked at every state, with that state's ε.

    Args:
        c: The states.
        each: :func:`gain_per_state` at those states.
        reference: A positive gain scale (the re-check's inflation floor).

    """
    size = len(each.value)
    k = float(np.max(each.value)) if np.all(np.isfinite(each.value)) else np.nan
    s = max(abs(reference), 1e-12)
    return recheck_gain(c, np.full(size, k), each.eps, list(each.solver_status),
                        np.full(size, s), batch=True)


def margin_per_state(c: Cor2, kv: float, workers: int | None = None) -> SdpSolution:
    """Worst case over L of λmax(sym(ML − k_v M_c + C_c)) at each state (kg·m²/s), re-checked."""
    a = c.A(kv)
    s = np.maximum(np.abs(np.linalg.eigvalsh(sym(a))).max(axis=-1), 1e-12)
    eye = np.broadcast_to(np.eye(c.M.shape[-1]), a.shape)
    value, eps, status = _solve_each(c, a, 0.25 * c.M @ c.M, eye, s, workers)
    return recheck_margin(c, kv, value, eps, status, s)


def recheck_margin(c: Cor2, kv: float, value: np.ndarray, eps: np.ndarray,
                   status: list[str], scale: np.ndarray) -> SdpSolution:
    """Re-check margins t with multipliers ε.

    Accepted: ``λmax(X(k_v, ε, t + η·max(|t|, scale))) < 0`` and t not below the witness
    bound (1) of :mod:`rctcert.checks.lmi`.
    """
    certified = value + RECHECK_INFLATE * np.maximum(np.abs(value), scale)
    eig = _block_eig(c, kv, eps, certified)
    lower = c.margin_lower(kv, c.margin_witness(kv, eps))
    ok = _accept(status, eig, value, lower, certified)
    return SdpSolution(value, eps, status, certified, eig, lower, ok)


def _block_eig(c: Cor2, kv: float | np.ndarray, eps: np.ndarray, shift: np.ndarray | float
               ) -> np.ndarray:
    """An upper bound of λmax of theory.md's block matrix per state (NaN where ε is not > 0).

    The computed λmax plus its rounding allowance (:func:`rctcert.rounding.eigenvalue_allowance`
    of the 2n×2n block), so that ``< 0`` holds for the exact matrix too.
    """
    good = np.isfinite(eps) & (eps > 0) & np.isfinite(np.broadcast_to(shift, eps.shape))
    out = np.full(len(eps), np.nan)
    if good.any():
        kvs = np.broadcast_to(np.asarray(kv, float), eps.shape)[good]
        sh = np.broadcast_to(np.asarray(shift, float), eps.shape)[good]
        sub = Cor2(c.M[good], c.Mc[good], c.Cc[good], c.mu)
        lam = np.linalg.eigvalsh(sym(sub.block(kvs, eps[good], sh)))
        out[good] = lam[:, -1] + eigenvalue_allowance(lam.shape[-1], np.abs(lam).max(axis=-1))
    return out


def recheck_gain(c: Cor2, value: np.ndarray, eps: np.ndarray, status: list[str],
                 scale: np.ndarray, batch: bool = False) -> SdpSolution:
    """Re-check gains k with multipliers ε.

    Accepted: ``λmax(X(k + η·max(|k|, scale), ε, 0)) < 0`` and k not below the witness
    bound of :mod:`rctcert.checks.lmi` (the largest over the states for a ``batch`` gain).
    """
    certified = value + RECHECK_INFLATE * np.maximum(np.abs(value), scale)
    eig = _block_eig(c, certified, eps, 0.0)
    x = c.gain_witness(eps)  # the solver's ε (or the unit ε where it gave none)
    lower = c.gain_lower(x)
    if batch:
        # One k for all: it must reach the largest witness bound.
        lower = np.full_like(lower, lower.max())
    ok = _accept(status, eig, value, lower, certified)
    return SdpSolution(value, eps, status, certified, eig, lower, ok)


def _accept(status: list[str], eig: np.ndarray, value: np.ndarray, lower: np.ndarray,
            certified: np.ndarray) -> np.ndarray:
    """Solver optimal, block matrix negative definite, value not below the witness bound."""
    optimal = np.array([s == cp.OPTIMAL for s in status])
    tol = RECHECK_INFLATE * np.maximum(np.abs(lower), np.abs(value))
    with np.errstate(invalid="ignore"):
        return optimal & (eig < 0) & (value >= lower - tol) & np.isfinite(certified)


def agreement(solution: SdpSolution, bracket: Bracket, scale: np.ndarray | None = None
              ) -> np.ndarray:
    """Distance of the SDP values from the golden-section ones, relative to max(|golden|, scale)."""
    ref = np.abs(bracket.upper) if scale is None else np.maximum(np.abs(bracket.upper), scale)
    return np.abs(solution.value - bracket.upper) / np.maximum(ref, 1e-300)
