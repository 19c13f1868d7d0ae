"""The gain thresholds of the paper, in their dimensionally consistent forms.

Each threshold is a sum of terms, kept apart so that a reader sees which one dominates.
Where the paper's printed formula is dimensionally inconsistent (theory.md), the consistent
form gates and the printed one is computed beside it, labelled ``printed``: it is shown,
never used for the verdict.

Notation: ``‖M^-½‖ = 1/√σ`` and ``‖M⁻¹‖ = 1/σ`` with σ the lower bound of λmin(M); the
other constants are those of :mod:`rctcert.bounds`. Every term has unit 1/s.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

THEOREM_KEYS = {"living": "k_life", "relaxed": "k_relax", "original": "k_original"}


@dataclass(frozen=True)
class Threshold:
    """A gain threshold and its additive terms (1/s).

    Attributes:
        name: Key in the certificate.
        title: What it is, with the paper's equation number.
        formula: The formula as computed.
        terms: Label -> contribution; the contributions sum to ``value``.
        printed: True for an as-printed formula kept for the derivation audit only.

    """

    name: str
    title: str
    formula: str
    terms: Mapping[str, float]
    printed: bool = False

    @property
    def value(self) -> float:
        """The threshold (1/s): the sum of its terms."""
        return float(sum(self.terms.values()))

    @property
    def dominant(self) -> str:
        """Label of the largest term."""
        return max(self.terms, key=lambda k: self.terms[k])


def alpha_from_ultimate_bound(ultimate_bound: float, sigma: float) -> float:
    """α such that the ultimate bound ‖s‖ ≤ 1/(α√σ) (eq. 36) equals ``ultimate_bound`` (rad/s)."""
    return 1.0 / (ultimate_bound * math.sqrt(sigma))


def ultimate_bound_from_alpha(alpha: float, sigma: float) -> float:
    """The ultimate bound 1/(α√σ) (rad/s) of eq. (36)."""
    return 1.0 / (alpha * math.sqrt(sigma))


def thresholds(b: Mapping[str, float], *, mu: float, alpha: float, n: int) -> dict[str, Threshold]:
    """All thresholds from the bound values ``b`` (keys of :data:`rctcert.bounds.CONSTANTS`).

    Args:
        b: Bound constant values.
        mu: μ (1/s), K_p = μ k_v I.
        alpha: α (s/√(kg·m²)) of Lemma 2.
        n: Number of joints (Samson's original threshold grows with it).

    """
    m, sigma, minv = b["M_max"], b["sigma"], b["Minv_max"]
    mc, sigma_c, mcinv = b["Mc_max"], b["sigma_c"], b["Mcinv_max"]
    cc, dc, w, mcdot = b["Cc_max"], b["dC_max"], b["w_max"], b["Mcdot_max"]
    k_l, k_r = b["kappa_life"], b["kappa_relax"]
    ratio = math.sqrt(m / sigma)
    k1_terms = {
        "κ_life·‖C_c‖‖M⁻¹‖": k_l * cc * minv,
        "κ_life·3μ": k_l * 3 * mu,
        "κ_life·‖ΔC‖‖M^-½‖/√σ": k_l * dc * math.sqrt(minv) / math.sqrt(sigma),
        "κ_life·μ√(‖M‖/σ)": k_l * mu * ratio,
    }
    w_life = k_l * alpha * math.sqrt(m) * w
    printed_terms = {
        "κ_life·‖C_c‖‖M⁻¹‖": k1_terms["κ_life·‖C_c‖‖M⁻¹‖"],
        "κ_life·‖ΔC‖ (kg·m²/s, as printed)": k_l * dc,
        "κ_life·3μ": k1_terms["κ_life·3μ"],
        "κ_life·μ√(‖M‖/σ)": k1_terms["κ_life·μ√(‖M‖/σ)"],
    }
    root_c = math.sqrt(mc / sigma_c)
    relax_common = {
        "κ_relax·α‖w‖√‖M_c‖": k_r * alpha * w * math.sqrt(mc),
        "κ_relax·½‖Ṁ_c‖‖M_c⁻¹‖": k_r * 0.5 * mcdot * mcinv,
    }
    out = [
        Threshold("k_1", "Lemma 1 gain (eq. 31, consistent form)",
                  "κ_life(‖C_c‖‖M⁻¹‖ + 3μ + ‖ΔC‖‖M^-½‖/√σ + μ√(‖M‖/σ))", k1_terms),
        Threshold("k_life", "living-choice theorem (eqs. 24/35, consistent form)",
                  "k_1 + κ_life α√‖M‖‖w‖", {**k1_terms, "κ_life·α√‖M‖‖w‖": w_life}),
        Threshold("k_life_printed", "living-choice theorem, eq. (24) as printed",
                  "κ_life(‖C_c‖‖M⁻¹‖ + ‖ΔC‖ + 3μ + μ√(‖M‖/σ) + α√‖M‖‖w‖)",
                  {**printed_terms, "κ_life·α√‖M‖‖w‖": w_life}, printed=True),
        Threshold("k_1_printed", "Lemma 1 gain, eq. (31) as printed",
                  "κ_life(‖C_c‖‖M⁻¹‖ + ‖ΔC‖ + 3μ + μ√(‖M‖/σ))", printed_terms, printed=True),
        Threshold("k_relax", "relaxed theorem (eq. 26)",
                  "κ_relax(√(‖M_c‖/σ_c)(2‖ΔC‖‖M⁻¹‖ + μ) + α‖w‖√‖M_c‖ + ½‖Ṁ_c‖‖M_c⁻¹‖ + 3μ)",
                  {"κ_relax·√(‖M_c‖/σ_c)·2‖ΔC‖‖M⁻¹‖": k_r * root_c * 2 * dc * minv,
                   "κ_relax·√(‖M_c‖/σ_c)·μ": k_r * root_c * mu,
                   **relax_common,
                   "κ_relax·3μ": k_r * 3 * mu}),
        Threshold("k_original", "Samson's original theorem (eq. 28)",
                  "κ_relax(√(‖M_c‖/σ_c)((n+1)‖ΔC‖‖M⁻¹‖ + (n+1)μ) + α‖w‖√‖M_c‖ "
                  "+ ½‖Ṁ_c‖‖M_c⁻¹‖ + 2μ)",
                  {"κ_relax·√(‖M_c‖/σ_c)·(n+1)‖ΔC‖‖M⁻¹‖": k_r * root_c * (n + 1) * dc * minv,
                   "κ_relax·√(‖M_c‖/σ_c)·(n+1)μ": k_r * root_c * (n + 1) * mu,
                   **relax_common,
                   "κ_relax·2μ": k_r * 2 * mu}),
        Threshold("k_cor2", "Corollary 2, closed form (theory.md)",
                  "‖M_c⁻¹‖(‖C_c‖ + 2μ‖M‖)",
                  {"‖M_c⁻¹‖‖C_c‖": mcinv * cc, "‖M_c⁻¹‖·2μ‖M‖": mcinv * 2 * mu * m}),
        Threshold("k_cor2_paper", "Corollary 2, eq. (64) (valid, weaker)",
                  "κ_life(‖M⁻¹‖‖C_c‖ + 2μ)",
                  {"κ_life·‖M⁻¹‖‖C_c‖": k_l * minv * cc, "κ_life·2μ": k_l * 2 * mu}),
    ]
    return {t.name: t for t in out}


def gating(theorem: str, ths: Mapping[str, Threshold]) -> str:
    """Key of the threshold that gates: the named theorem's, or the lowest of the three."""
    if theorem == "best":
        return min(THEOREM_KEYS.values(), key=lambda k: ths[k].value)
    return THEOREM_KEYS[theorem]


def reaching_time(alpha: float, mu: float, m_max: float, s0_norm: float) -> float:
    """Time (s) by which ‖M^½ s‖ ≤ 1/α from ‖s(0)‖ = ``s0_norm`` (rad/s), theory.md.

    ``T_b = max(0, ln(α ‖M^½ s(0)‖)/μ)`` with ``‖M^½ s(0)‖ ≤ √‖M‖ ‖s(0)‖``.
    """
    return max(0.0, math.log(alpha * math.sqrt(m_max) * s0_norm) / mu)


def reaching_time_printed(alpha: float, mu: float, m_max: float, s0_norm: float) -> float:
    """Eq. (70) as printed, ``‖M^½ s(0)‖/(μα²)``: not a time (unit kg^1.5·m³·rad/s); audit only."""
    return math.sqrt(m_max) * s0_norm / (mu * alpha**2)
