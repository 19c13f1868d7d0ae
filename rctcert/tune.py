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
the threshold is re-evaluated at the rounded μ.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from decimal import ROUND_CEILING, Decimal
from typing import Any

import numpy as np

from rctcert.certificate.verify import bound_values
from rctcert.errors import InputError
from rctcert.theorems import THEOREM_KEYS, robustness, thresholds

DEFAULT_MARGIN = 0.05
"""k_v = (1 + margin) × threshold."""

DEFAULT_MU_RANGE = (1e-3, 1e3)
"""Where μ (1/s) is searched."""

GRID_POINTS = 121
"""Log-spaced μ grid of the coarse stage (a dozen points per decade over six decades)."""

SIGNIFICANT = 4
"""Significant digits of the written gains (rounded up)."""


@dataclass(frozen=True)
class TheoremGain:
    """The tuned gain of one theorem.

    Attributes:
        theorem: ``living``, ``relaxed`` or ``original``.
        key: Its threshold in the certificate (``k_life``, ...).
        mu: μ (1/s), rounded up to :data:`SIGNIFICANT` digits.
        threshold: The threshold at ``mu`` (1/s).
        kv: The gain to use (1/s): ``(1 + margin) × threshold``, rounded up.
        reaching_time: T_b (s) at ``mu`` from ‖s(0)‖ = ``s0_norm`` of the result, under
            the theorem's own Lyapunov function.
        limited_by: What set μ: ``mu_min`` / ``mu_max`` (an end of the range),
            ``reaching_time`` (the μ floor it imposes) or ``interior`` (a minimum inside).
        feasible: False when no gain satisfies the constraints.
        reason: Why not, when infeasible.
        alpha: The theorem's α for the ultimate bound (s/√(kg·m²)).

    """

    theorem: str
    key: str
    mu: float
    threshold: float
    kv: float
    reaching_time: float
    limited_by: str
    feasible: bool = True
    reason: str = ""
    alpha: float = math.nan


@dataclass(frozen=True)
class TuneResult:
    """What :func:`tune` found.

    Attributes:
        requested: The ``theorem`` asked for (``best`` or a theorem name).
        gains: Tuned gain per theorem considered.
        best: The chosen one (lowest k_v among the feasible), or None.
        ultimate_bound: s̄ (rad/s).
        alpha: α of the chosen theorem (of the living choice when none is feasible),
            s/√(kg·m²); each gain carries its own.
        margin: Relative margin over the threshold.
        mu_range: Where μ was searched (1/s).
        max_reaching_time: The requested T_b bound (s), or None.
        s0_norm: ‖s(0)‖ (rad/s) of the reaching times.
        kv_max: Largest acceptable k_v (1/s), or None.
        tradeoff: Per threshold key, ``(s̄, min threshold over μ, its μ)`` rows: what a
            tighter or looser ultimate bound would cost (``kv_max`` does not cut it).
        source: Where the bounds came from (spec path and hash, URDF hash, created).

    """

    requested: str
    gains: Mapping[str, TheoremGain]
    best: TheoremGain | None
    ultimate_bound: float
    alpha: float
    margin: float
    mu_range: tuple[float, float]
    max_reaching_time: float | None
    s0_norm: float
    kv_max: float | None
    tradeoff: Mapping[str, tuple[tuple[float, float, float], ...]]
    source: Mapping[str, Any] = field(default_factory=dict)

    @property
    def warnings(self) -> list[str]:
        """What a user should know before using the gains: μ at its floor, unconstrained."""
        b = self.best
        if b is None or b.limited_by != "mu_min" or self.max_reaching_time is not None:
            return []
        return [f"μ ended at the lower end of its range, {_g(self.mu_range[0])} 1/s: for a "
                "fixed ultimate bound every threshold grows with μ, so nothing else limits "
                f"it, and the reaching time is T_b = {b.reaching_time:.4g} s from "
                f"‖s(0)‖ = {_g(self.s0_norm)} rad/s. Pass --max-reaching-time to trade "
                "gain for a faster approach."]

    @property
    def exit_code(self) -> int:
        """0 when a passing gain exists, 1 when none does."""
        return 0 if self.best is not None else 1

    def to_toml(self, command: str | None = None) -> str:
        """A gains file: ``[controller]`` with kv, mu, ultimate_bound and theorem, commented.

        Args:
            command: The command line that produced it, recorded in the header.

        """
        src = self.source
        lines = [
            "# Gains from `rctcert tune`: the smallest k_v that passes, with the μ that",
            "# minimises it, computed from the bound constants of a certificate",
            f"# (spec {src.get('spec_path', '?')} sha256 {str(src.get('spec_sha256'))[:12]}…, "
            f"URDF sha256 {str(src.get('urdf_sha256'))[:12]}…, created {src.get('created', '?')}).",
            *([f"# Made by: {command}"] if command else []),
            "# Use: add `include = \"<this file>\"` at the top of the spec (it must not set",
            "# these keys itself), or pass --kv/--mu; then `rctcert check` certifies them.",
        ]
        for g in self.gains.values():
            state = (f"k_v > {g.threshold:.6g} at μ = {g.mu:.4g} (T_b = {g.reaching_time:.3g} s)"
                     if g.feasible else f"no gain: {g.reason}")
            lines.append(f"#   {g.theorem:<8} ({g.key}): {state}")
        if self.best is None:
            lines += ["# No theorem admits a gain under the constraints: nothing to write.", ""]
            return "\n".join(lines)
        b = self.best
        why = {"mu_min": f"the lower end of the μ range, {_g(self.mu_range[0])} 1/s",
               "mu_max": f"the upper end of the μ range, {_g(self.mu_range[1])} 1/s",
               "reaching_time": f"the reaching time T_b ≤ {_g(self.max_reaching_time)} s "
                                f"from ‖s(0)‖ = {_g(self.s0_norm)} rad/s",
               "interior": "the minimum of the threshold inside the μ range"}[b.limited_by]
        lines += [
            f"# μ is set by {why}: for a fixed ultimate bound every threshold grows with μ.",
            "",
            "[controller]",
            f"kv = {_toml_float(b.kv)}{' ' * 4}# 1/s, = {1 + self.margin:.4g} × {b.key} "
            f"({b.threshold:.6g})",
            f"mu = {_toml_float(b.mu)}{' ' * 4}# 1/s, K_p = μ k_v",
            f"ultimate_bound = {_toml_float(self.ultimate_bound)}{' ' * 4}# rad/s, ‖s‖ after "
            f"T_b; sets {b.key}'s α = {b.alpha:.6g}",
            f'theorem = "{b.theorem}"{" " * 4}# the theorem this gain was tuned for',
            "",
        ]
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        """Plain data (for a certificate field or JSON output)."""
        return {
            "requested": self.requested,
            "best": None if self.best is None else self.best.theorem,
            "gains": {k: vars(g).copy() for k, g in self.gains.items()},
            "ultimate_bound": self.ultimate_bound,
            "alpha": self.alpha,
            "margin": self.margin,
            "mu_range": list(self.mu_range),
            "max_reaching_time": self.max_reaching_time,
            "s0_norm": self.s0_norm,
            "kv_max": self.kv_max,
            "warnings": self.warnings,
            "tradeoff": {k: [list(r) for r in rows] for k, rows in self.tradeoff.items()},
            "source": dict(self.source),
        }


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
    grid = sorted({*np.geomspace(ubar / 10, ubar * 10, tradeoff_points).tolist(), ubar})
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


def _toml_float(x: float) -> str:
    text = repr(float(x))
    return text if ("e" in text or "." in text) else text + ".0"


def _g(x: float | None) -> str:
    return "?" if x is None else f"{x:.4g}"


__all__ = ["DEFAULT_MARGIN", "DEFAULT_MU_RANGE", "TheoremGain", "TuneResult",
           "minimise_over_mu", "threshold_vs_ultimate_bound", "tune"]
