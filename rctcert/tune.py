"""``tune``: the smallest passing k_v, and the μ that minimises it, from a certificate.

The bound constants of a certificate (‖M‖, σ, ‖w‖, the κ's, ...) depend on the robot, the
region and the uncertainty, **not on μ or α**: those enter only the thresholds, which are
explicit functions of them (:func:`rctcert.theorems.thresholds`). So tuning needs no new
sampling: for each theorem, threshold(μ) is evaluated in closed form and minimised over μ.

α comes from the requested ultimate bound s̄ on ‖s‖ (rad/s) and each theorem's own
Lyapunov function (theory.md): α = 1/(s̄√σ) for the living choice (V = ½ sᵀ M s, eq. 36),
α = 1/(s̄√σ_c) for the relaxed and original theorems (V = ½ sᵀ M_c s); so it does not
depend on μ either. Then every threshold is affine in μ with a positive slope (its 3μ,
μ√(‖M‖/σ), ... terms), and **the minimising μ is the smallest admissible one**: the lower
end of ``mu_range``, or the μ that meets a requested reaching time
T_b = ln(α√‖P‖‖s(0)‖)/μ (P = M or M_c, theory.md, Lemma 2) when one is given. The
minimiser below does not rely on that shape (a log-spaced grid, then a golden-section
search around the best grid point, endpoints included), so it stays right if a later
threshold depends on μ otherwise. It needs nothing beyond numpy, so a report renders
without importing SciPy.

The gain is the threshold times ``1 + margin`` (k_v must exceed it strictly), rounded up to
four significant digits; μ is rounded up likewise (never below a reaching-time floor), and
the threshold is re-evaluated at the rounded μ. The result and its gains file (TOML) are
:mod:`rctcert.tune_result`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from decimal import ROUND_CEILING, Decimal
from typing import Any

import numpy as np

from rctcert.certificate.recompute import bound_values
from rctcert.errors import InputError
from rctcert.theorems import THEOREM_KEYS, robustness, thresholds
from rctcert.tune_result import TheoremGain, TuneResult

DEFAULT_MARGIN = 0.05
"""k_v = (1 + margin) × threshold."""

DEFAULT_MU_RANGE = (1e-3, 1e3)
"""Where μ (1/s) is searched."""

GRID_POINTS = 121
"""Log-spaced μ grid of the coarse stage (a dozen points per decade over six decades)."""

SIGNIFICANT = 4
"""Significant digits of the written gains (rounded up)."""


def minimise_over_mu(f: Callable[[float], float], lo: float, hi: float) -> tuple[float, float]:
    """(μ, f(μ)) minimising ``f`` on ``[lo, hi]`` (both > 0): grid in log μ, then refine.

    The coarse stage evaluates :data:`GRID_POINTS` log-spaced points (endpoints exact), so a
    local minimum elsewhere does not capture the search; the fine stage is a golden-section
    search in log μ between the best point's neighbours. The best of all evaluated points is
    returned, so a minimum at an endpoint is exact.
    """
    if not 0 < lo <= hi:
        raise ValueError(f"need 0 < lo <= hi, got [{lo}, {hi}]")
    if lo == hi:
        return lo, f(lo)
    grid = np.geomspace(lo, hi, GRID_POINTS)
    grid[0], grid[-1] = lo, hi
    vals = [f(float(m)) for m in grid]
    i = int(np.nanargmin(vals))
    best = (float(grid[i]), vals[i])
    a = math.log10(float(grid[max(i - 1, 0)]))
    b = math.log10(float(grid[min(i + 1, len(grid) - 1)]))
    for t in _golden_section(lambda t: f(10.0**t), a, b):
        m = min(max(10.0**t, lo), hi)
        v = f(m)
        if v < best[1]:
            best = (m, v)
    return best


GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0
XATOL = 1e-10
"""Golden-section stop: the bracket in log10 μ is narrower than this."""


def _golden_section(g: Callable[[float], float], a: float, b: float) -> list[float]:
    """The points a golden-section search for a minimum of ``g`` on [a, b] visits, last best."""
    c, d = b - GOLDEN * (b - a), a + GOLDEN * (b - a)
    gc, gd = g(c), g(d)
    while b - a > XATOL:
        if gc <= gd:
            b, d, gd = d, c, gc
            c = b - GOLDEN * (b - a)
            gc = g(c)
        else:
            a, c, gc = c, d, gd
            d = a + GOLDEN * (b - a)
            gd = g(d)
    return [c, d, (a + b) / 2]


def tune(cert: Mapping[str, Any], *, theorem: str = "best", ultimate_bound: float | None = None,
         mu_range: tuple[float, float] = DEFAULT_MU_RANGE, margin: float = DEFAULT_MARGIN,
         max_reaching_time: float | None = None, s0_norm: float | None = None,
         kv_max: float | None = None, tradeoff_points: int = 25) -> TuneResult:
    """Find, per theorem, the smallest passing k_v and the μ that minimises it.

    Works from the bound values of ``cert``, which do not depend on μ or α (see the module
    docstring), so no sampling is repeated.

    Args:
        cert: A certificate (``certificate.json`` loaded).
        theorem: ``living``, ``relaxed``, ``original``, or ``best`` (all three, the lowest
            k_v is chosen).
        ultimate_bound: s̄ (rad/s), the ultimate bound on ‖s‖; default: the certificate's.
        mu_range: (lowest, highest) μ (1/s) to consider.
        margin: k_v = (1 + margin) × threshold; must be > 0 (k_v must exceed it strictly).
        max_reaching_time: If given, T_b (s) from ‖s(0)‖ = ``s0_norm`` must not exceed it,
            which puts a floor under μ.
        s0_norm: ‖s(0)‖ (rad/s) of the reaching time; default 10 s̄ (as the audit).
        kv_max: If given, a gain above it (e.g. an actuator limit, 1/s) is not acceptable.
        tradeoff_points: Ultimate bounds in the trade-off curve (s̄/10 to 10 s̄, log-spaced).

    Raises:
        InputError: An unknown theorem, a non-positive margin, bound or range.

    """
    if theorem != "best" and theorem not in THEOREM_KEYS:
        raise InputError(f"theorem = {theorem!r} is not one of best, "
                         f"{', '.join(THEOREM_KEYS)}", where="tune --theorem")
    if not margin > 0:
        raise InputError(f"margin = {margin} must be > 0: k_v must exceed the threshold "
                         "strictly; e.g. margin = 0.05", where="tune --margin")
    lo, hi = (float(v) for v in mu_range)
    if not 0 < lo <= hi:
        raise InputError(f"mu_range = ({lo}, {hi}) needs 0 < low <= high, e.g. (1e-3, 1e3)",
                         where="tune --mu-range")
    if max_reaching_time is not None and not max_reaching_time > 0:
        raise InputError(f"max_reaching_time = {max_reaching_time} must be > 0 (s)",
                         where="tune --max-reaching-time")
    values = bound_values(cert)
    n = int(cert["robot"]["dof"])
    ubar = float(cert["gains"]["ultimate_bound"] if ultimate_bound is None else ultimate_bound)
    if not ubar > 0:
        raise InputError(f"ultimate_bound = {ubar} must be > 0 (rad/s)",
                         where="tune --ultimate-bound")
    s0 = 10.0 * ubar if s0_norm is None else float(s0_norm)
    names = list(THEOREM_KEYS) if theorem == "best" else [theorem]

    def solve(name: str, u: float) -> TheoremGain:
        key = THEOREM_KEYS[name]
        rob = robustness(values, ultimate_bound=u)
        alphas = {k: r.alpha for k, r in rob.items()}
        alpha = alphas[key]
        floor, limited = lo, "mu_min"
        if max_reaching_time is not None:
            need = math.log(alpha * math.sqrt(rob[key].norm) * s0) / max_reaching_time
            if need > lo:
                floor, limited = need, "reaching_time"
        if floor > hi:
            return TheoremGain(name, key, floor, math.inf, math.inf, max_reaching_time or 0.0,
                               limited, False, f"T_b ≤ {max_reaching_time} s needs μ ≥ "
                               f"{floor:.4g} 1/s, above the range's {hi:g}", alpha)

        def f(mu: float) -> float:
            return thresholds(values, mu=mu, alpha=alphas, n=n)[key].value

        mu, _ = minimise_over_mu(f, floor, hi)
        if mu >= hi * (1 - 1e-9):
            limited = "mu_max"
        elif mu > floor * (1 + 1e-9):
            limited = "interior"
        mu = min(_ceil_sig(mu), hi)
        th = f(mu)
        kv = _ceil_sig(th * (1.0 + margin))
        t_b = rob[key].reaching_time(mu, s0)
        if not math.isfinite(th):
            return TheoremGain(name, key, mu, th, kv, t_b, limited, False,
                               "the threshold is not finite (a bound is infinite or NaN)", alpha)
        if kv_max is not None and kv > kv_max:
            return TheoremGain(name, key, mu, th, kv, t_b, limited, False,
                               f"k_v = {kv:.4g} exceeds kv_max = {kv_max:.4g}", alpha)
        return TheoremGain(name, key, mu, th, kv, t_b, limited, alpha=alpha)

    gains = {name: solve(name, ubar) for name in names}
    feasible = [g for g in gains.values() if g.feasible]
    best = min(feasible, key=lambda g: g.kv) if feasible else None
    grid = (sorted({*np.geomspace(ubar / 10, ubar * 10, tradeoff_points).tolist(), ubar})
            if math.isfinite(ubar) else [])
    trade = {THEOREM_KEYS[name]: tuple((u, g.threshold, g.mu) for u in grid
                                       for g in [solve(name, u)] if math.isfinite(g.threshold))
             for name in names}
    spec = cert.get("spec", {})
    source = {"spec_path": spec.get("path"), "spec_sha256": spec.get("sha256", ""),
              "urdf_sha256": cert.get("robot", {}).get("urdf_sha256", ""),
              "created": cert.get("created")}
    alpha = (best.alpha if best is not None
             else robustness(values, ultimate_bound=ubar)["k_life"].alpha)
    return TuneResult(theorem, gains, best, ubar, alpha, margin, (lo, hi), max_reaching_time,
                      s0, kv_max, trade, source)


def threshold_vs_ultimate_bound(cert: Mapping[str, Any], ultimate_bounds: Sequence[float], *,
                                mu: float | None = None) -> dict[str, list[float]]:
    """Each theorem's threshold at ``mu`` (default: the certificate's) for each s̄ (rad/s)."""
    values = bound_values(cert)
    mu = float(cert["gains"]["mu"] if mu is None else mu)
    n = int(cert["robot"]["dof"])
    out: dict[str, list[float]] = {k: [] for k in THEOREM_KEYS.values()}
    for u in ultimate_bounds:
        rob = robustness(values, ultimate_bound=u)
        ths = thresholds(values, mu=mu, alpha={k: r.alpha for k, r in rob.items()}, n=n)
        for k in out:
            out[k].append(ths[k].value)
    return out


def _ceil_sig(x: float, digits: int = SIGNIFICANT) -> float:
    """``x`` rounded up to ``digits`` significant digits (x > 0); never below ``x``."""
    if not (math.isfinite(x) and x > 0):
        return x
    d = Decimal(repr(x))
    return float(d.quantize(Decimal(1).scaleb(d.adjusted() - digits + 1), rounding=ROUND_CEILING))


__all__ = ["DEFAULT_MARGIN", "DEFAULT_MU_RANGE", "GRID_POINTS", "SIGNIFICANT",
           "minimise_over_mu", "threshold_vs_ultimate_bound", "tune"]
