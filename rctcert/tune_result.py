"""What ``tune`` found, and how it is written: a gains file (TOML) or plain data.

:class:`TheoremGain` is one theorem's tuned gain, :class:`TuneResult` all of them with the
chosen one; :meth:`TuneResult.to_toml` writes the ``[controller]`` gains file that a spec
includes, :meth:`TuneResult.to_dict` the certificate's ``tune`` field. The search itself is
:func:`rctcert.tune.tune`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any


@dataclass(frozen=True)
class TheoremGain:
    """The tuned gain of one theorem.

    Attributes:
        theorem: ``living``, ``relaxed`` or ``original``.
        key: Its threshold in the certificate (``k_life``, ...).
        mu: μ (1/s), rounded up to
            :data:`rctcert.tune.SIGNIFICANT` digits.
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
    """What :func:`rctcert.tune.tune` found.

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


def _toml_float(x: float) -> str:
    text = repr(float(x))
    return text if ("e" in text or "." in text) else text + ".0"


def _g(x: float | None) -> str:
    return "?" if x is None else f"{x:.4g}"


__all__ = ["TheoremGain", "TuneResult"]
