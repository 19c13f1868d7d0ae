"""The gain thresholds of the paper, in their dimensionally consistent forms.

Each threshold is a sum of terms, kept apart so that a reader sees which one dominates.
Where the paper's printed formula is dimensionally inconsistent (theory.md), the consistent
form gates and the printed one is computed beside it, labelled ``printed``: it is shown,
never used for the verdict.

Notation: ``‖M^-½‖ = 1/√σ`` and ``‖M⁻¹‖ = 1/σ`` with σ the lower bound of λmin(M); the
other constants are those of :mod:`rctcert.bounds.engine`. Every term has unit 1/s.

**The frozen-time comparison gain** ``k_1_frozen``, for the frozen Riccati check (evidence,
not a threshold of any theorem). Lemma 1 follows Q = L − μI along the motion; with Q̇ from
eq. (39), ``M Q̇ = M(Q + μI)² − k_v M_c Q − ΔC Q − μ ΔC``, so

    d/dt(QᵀMQ) = 2 sym(QᵀM(Q + μI)²) − 2k_v sym(QᵀM_cQ) − 2Qᵀsym(ΔC)Q − 2μ sym(QᵀΔC) + QᵀṀQ.

Passivity (Ṁ = 2 sym(C), C = C_c + ΔC) turns ``−2Qᵀsym(ΔC)Q + QᵀṀQ`` into
``2Qᵀsym(C_c)Q``: that is where ``‖C_c‖‖M⁻¹‖`` in k_1 comes from (theory.md). A frozen
check solves the algebraic equation at one state, the flow of eq. (39) with constant
coefficients: there Ṁ = 0, the ΔC term stays, and its bound ``2‖ΔC‖‖Q‖² ≤
2‖ΔC‖‖M⁻¹‖‖Y‖²`` takes the place of ``2‖C_c‖‖M⁻¹‖‖Y‖²`` in every later step. Hence k_1
with ‖C_c‖ replaced by ‖ΔC‖ (theory.md's candidate ‖C_c‖ + ‖ΔC‖ is larger, so also
sufficient). On theory.md's example (M = M_c = I, C_c = 0, C = −10I + 3J, μ = 1) it is
24.9 where k_1 is 14.4: the frozen ratio is 2.06 at 1.01·k_1 and below 1 at 1.01·k_1_frozen
(tests/test_checks_riccati.py).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace

from rctcert.bounds.constants import PRODUCTS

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
        alpha: The α its robust term uses (s/√(kg·m²)), None when it has none.
        lyapunov: The Lyapunov function that α belongs to, None when it has none.

    """

    name: str
    title: str
    formula: str
    terms: Mapping[str, float]
    printed: bool = False
    alpha: float | None = None
    lyapunov: str | None = None

    @property
    def value(self) -> float:
        """The threshold (1/s): the sum of its terms."""
        return float(sum(self.terms.values()))

    @property
    def dominant(self) -> str:
        """Label of the largest term."""
        return max(self.terms, key=lambda k: self.terms[k])


@dataclass(frozen=True)
class Lyapunov:
    """A theorem's Lyapunov function ``V = ½ sᵀ P s``, named by the bound constants of P.

    Attributes:
        metric: ``"M"`` (the real inertia, living choice) or ``"M_c"`` (the controller's).
        sigma: Key of the bound constant inf λmin(P) (``sigma`` or ``sigma_c``).
        norm: Key of the bound constant sup ‖P‖ (``M_max`` or ``Mc_max``).
        sigma_symbol: How inf λmin(P) is written (``σ`` or ``σ_c``).

    """

    metric: str
    sigma: str
    norm: str
    sigma_symbol: str

    @property
    def function(self) -> str:
        """``V = ½ sᵀ P s`` in words."""
        return f"V = ½ sᵀ {self.metric} s"


REAL_METRIC = Lyapunov("M", "sigma", "M_max", "σ")
CONTROLLER_METRIC = Lyapunov("M_c", "sigma_c", "Mc_max", "σ_c")
LYAPUNOV = {"k_life": REAL_METRIC, "k_relax": CONTROLLER_METRIC, "k_original": CONTROLLER_METRIC}
"""The Lyapunov function of each theorem (theory.md): the living choice uses M (that is what
lets it exploit passivity); the relaxed and original theorems use M_c, as their terms
α‖w‖√‖M_c‖ and ½‖Ṁ_c‖‖M_c⁻¹‖ show."""


@dataclass(frozen=True)
class Robustness:
    """α of one theorem, and the ultimate bound and reaching time it gives.

    The theorem's conclusion is ``‖P^½ s‖ ≤ 1/α`` after ``T_b``, hence ``‖s‖ ≤ 1/(α√σ_P)``
    with σ_P = inf λmin(P) (eq. 36 for P = M).

    Attributes:
        theorem: Threshold key (``k_life``, ``k_relax``, ``k_original``).
        lyapunov: Its Lyapunov function.
        alpha: α (s/√(kg·m²)).
        sigma: σ_P (kg·m²).
        norm: sup ‖P‖ (kg·m²), which bounds ‖P^½ s(0)‖ by √‖P‖ ‖s(0)‖.
        given: ``"ultimate_bound"`` when α was derived from s̄, ``"alpha"`` when it was given.

    """

    theorem: str
    lyapunov: Lyapunov
    alpha: float
    sigma: float
    norm: float
    given: str

    @property
    def ultimate_bound(self) -> float:
        """s̄ = 1/(α√σ_P) (rad/s): ‖s‖ after T_b."""
        return ultimate_bound_from_alpha(self.alpha, self.sigma)

    def reaching_time(self, mu: float, s0_norm: float) -> float:
        """T_b (s) from ‖s(0)‖ = ``s0_norm`` (rad/s) under this theorem's V."""
        return reaching_time(self.alpha, mu, self.norm, s0_norm)

    @property
    def rule(self) -> str:
        """How α was set, in symbols."""
        s = self.lyapunov.sigma_symbol
        return f"α = 1/(s̄√{s})" if self.given == "ultimate_bound" else f"α given; s̄ = 1/(α√{s})"

    @property
    def conclusion(self) -> str:
        """What the theorem concludes after T_b."""
        p, s = self.lyapunov.metric, self.lyapunov.sigma_symbol
        return f"‖{p}^½ s‖ ≤ 1/α after T_b, so ‖s‖ ≤ 1/(α√{s}) = s̄"

    def entry(self) -> dict[str, object]:
        """The certificate's ``gains.by_theorem.<key>``."""
        return {"alpha": self.alpha, "ultimate_bound": self.ultimate_bound,
                "lyapunov": self.lyapunov.function, "sigma_bound": self.lyapunov.sigma,
                "rule": self.rule, "conclusion": self.conclusion}


def robustness(b: Mapping[str, float], *, alpha: float | None = None,
               ultimate_bound: float | None = None) -> dict[str, Robustness]:
    """α per theorem from the user's ultimate bound s̄ (rad/s) or from a given α.

    With s̄, each theorem gets the α that makes its own conclusion ``‖s‖ ≤ s̄``:
    ``1/(s̄√σ)`` for the living choice, ``1/(s̄√σ_c)`` for the relaxed and original
    theorems (theory.md). With α given, every theorem uses it and gets its own s̄.

    Raises:
        ValueError: Not exactly one of ``alpha`` and ``ultimate_bound``.

    """
    if (alpha is None) == (ultimate_bound is None):
        raise ValueError("give exactly one of alpha and ultimate_bound")
    out = {}
    for key, lyap in LYAPUNOV.items():
        sigma = b[lyap.sigma]
        if ultimate_bound is not None:
            a, given = alpha_from_ultimate_bound(ultimate_bound, sigma), "ultimate_bound"
        else:
            assert alpha is not None
            a, given = alpha, "alpha"
        out[key] = Robustness(key, lyap, float(a), sigma, b[lyap.norm], given)
    return out


def alpha_from_ultimate_bound(ultimate_bound: float, sigma: float) -> float:
    """α such that ``‖s‖ ≤ 1/(α√σ)`` equals ``ultimate_bound`` (rad/s); σ of the theorem's V.

    Without a positive σ (a proof that did not reach one) no finite α is known: inf.
    """
    if not sigma > 0:
        return math.inf
    return 1.0 / (ultimate_bound * math.sqrt(sigma))


def ultimate_bound_from_alpha(alpha: float, sigma: float) -> float:
    """The ultimate bound 1/(α√σ) (rad/s) of eq. (36); σ of the theorem's V (inf if σ ≤ 0)."""
    if not sigma > 0:
        return math.inf
    return 1.0 / (alpha * math.sqrt(sigma))


def thresholds(b: Mapping[str, float], *, mu: float, alpha: Mapping[str, float],
               n: int) -> dict[str, Threshold]:
    """All thresholds from the bound values ``b`` (keys of :data:`rctcert.bounds.CONSTANTS`).

    Args:
        b: Bound constant values.
        mu: μ (1/s), K_p = μ k_v I.
        alpha: α (s/√(kg·m²)) per theorem key (``k_life``, ``k_relax``, ``k_original``),
            each for its own Lyapunov function (:func:`robustness`).
        n: Number of joints (Samson's original threshold grows with it).

    """
    if not (b["sigma"] > 0 and b["sigma_c"] > 0):
        return _without_positive_sigma(b, mu=mu, alpha=alpha, n=n)
    m, sigma, minv = b["M_max"], b["sigma"], b["Minv_max"]
    mc, sigma_c, mcinv = b["Mc_max"], b["sigma_c"], b["Mcinv_max"]
    cc, dc, w, mcdot = b["Cc_max"], b["dC_max"], b["w_max"], b["Mcdot_max"]
    k_l, k_r = b["kappa_life"], b["kappa_relax"]
    ratio = math.sqrt(m / sigma)
    pointwise = all(d.name in b for d in PRODUCTS)

    def pw(name: str, of_sups: float) -> float:
        """The pointwise product ``name`` when every product is given, else the sups'.

        A non-finite product of sups stays (a factor with no finite bound leaves none).
        """
        return b[name] if pointwise and math.isfinite(of_sups) else of_sups

    k1_sups = {
        "κ_life·‖C_c‖‖M⁻¹‖": k_l * cc * minv,
        "κ_life·3μ": k_l * 3 * mu,
        "κ_life·‖ΔC‖‖M^-½‖/√σ": k_l * dc * math.sqrt(minv) / math.sqrt(sigma),
        "κ_life·μ√(‖M‖/σ)": k_l * mu * ratio,
    }
    # Lemma 1 takes every factor at the instant t_c but σ (the ball's radius).
    k1_terms = {
        "κ_life·‖C_c‖‖M⁻¹‖": pw("life_CcMinv", k_l * cc * minv),
        "κ_life·3μ": k_l * 3 * mu,
        "κ_life·‖ΔC‖‖M^-½‖/√σ": pw("life_dCMinvh", k_l * dc * math.sqrt(minv))
        / math.sqrt(sigma),
        "κ_life·μ√(‖M‖/σ)": mu * pw("life_sqrtM", k_l * math.sqrt(m)) / math.sqrt(sigma),
    }
    a_life, a_relax, a_orig = alpha["k_life"], alpha["k_relax"], alpha["k_original"]
    w_life_sups = k_l * a_life * math.sqrt(m) * w
    w_life = a_life * pw("life_sqrtMw", k_l * math.sqrt(m) * w)
    printed_terms = {
        "κ_life·‖C_c‖‖M⁻¹‖": k1_sups["κ_life·‖C_c‖‖M⁻¹‖"],
        "κ_life·‖ΔC‖ (kg·m²/s, as printed)": k_l * dc,
        "κ_life·3μ": k1_sups["κ_life·3μ"],
        "κ_life·μ√(‖M‖/σ)": k1_sups["κ_life·μ√(‖M‖/σ)"],
    }
    # Frozen coefficients (Ṁ = 0): the −2Qᵀ sym(ΔC) Q term of d/dt(QᵀMQ) is not cancelled by
    # ½QᵀṀQ = Qᵀ sym(C) Q, so ‖ΔC‖ takes the place of ‖C_c‖ in k_1 (module docstring).
    frozen_terms = {"κ_life·‖ΔC‖‖M⁻¹‖": k_l * dc * minv,
                    **{k: v for k, v in k1_sups.items() if k != "κ_life·‖C_c‖‖M⁻¹‖"}}
    root_c = math.sqrt(mc / sigma_c)
    def relax_common(a: float) -> dict[str, float]:
        return {"κ_relax·α‖w‖√‖M_c‖": k_r * a * w * math.sqrt(mc),
                "κ_relax·½‖Ṁ_c‖‖M_c⁻¹‖": k_r * 0.5 * mcdot * mcinv}

    # The relaxed theorem's Lemma 1 and Lemma 2 analogues take every factor at one instant
    # but σ_c and α; Samson's original keeps the product of sups (docs/pointwise-products.md).
    relax_terms = {
        "κ_relax·√(‖M_c‖/σ_c)·2‖ΔC‖‖M⁻¹‖": 2 * pw("relax_sqrtMc_dCMinv",
                                                 k_r * math.sqrt(mc) * dc * minv)
        / math.sqrt(sigma_c),
        "κ_relax·√(‖M_c‖/σ_c)·μ": mu * pw("relax_sqrtMc", k_r * math.sqrt(mc))
        / math.sqrt(sigma_c),
        "κ_relax·α‖w‖√‖M_c‖": a_relax * pw("relax_sqrtMc_w", k_r * math.sqrt(mc) * w),
        "κ_relax·½‖Ṁ_c‖‖M_c⁻¹‖": 0.5 * pw("relax_McdotMcinv", k_r * mcdot * mcinv),
        "κ_relax·3μ": k_r * 3 * mu,
    }
    per_state = " (norms multiplied per state, docs/pointwise-products.md)" if pointwise else ""

    v_real, v_ctrl = REAL_METRIC.function, CONTROLLER_METRIC.function
    out = [
        Threshold("k_1", "Lemma 1 gain (eq. 31, consistent form)",
                  "κ_life(‖C_c‖‖M⁻¹‖ + 3μ + ‖ΔC‖‖M^-½‖/√σ + μ√(‖M‖/σ))" + per_state, k1_terms),
        Threshold("k_1_frozen", "frozen-time comparison gain for the Riccati check (evidence; "
                  "see the module docstring)",
                  "κ_life(‖ΔC‖‖M⁻¹‖ + 3μ + ‖ΔC‖‖M^-½‖/√σ + μ√(‖M‖/σ))", frozen_terms),
        Threshold("k_life", "living-choice theorem (eqs. 24/35, consistent form)",
                  "k_1 + κ_life α√‖M‖‖w‖" + per_state, {**k1_terms, "κ_life·α√‖M‖‖w‖": w_life},
                  alpha=a_life, lyapunov=v_real),
        Threshold("k_life_printed", "living-choice theorem, eq. (24) as printed",
                  "κ_life(‖C_c‖‖M⁻¹‖ + ‖ΔC‖ + 3μ + μ√(‖M‖/σ) + α√‖M‖‖w‖)",
                  {**printed_terms, "κ_life·α√‖M‖‖w‖": w_life_sups}, printed=True,
                  alpha=a_life, lyapunov=v_real),
        Threshold("k_1_printed", "Lemma 1 gain, eq. (31) as printed",
                  "κ_life(‖C_c‖‖M⁻¹‖ + ‖ΔC‖ + 3μ + μ√(‖M‖/σ))", printed_terms, printed=True),
        Threshold("k_relax", "relaxed theorem (eq. 26)",
                  "κ_relax(√(‖M_c‖/σ_c)(2‖ΔC‖‖M⁻¹‖ + μ) + α‖w‖√‖M_c‖ + ½‖Ṁ_c‖‖M_c⁻¹‖ + 3μ)"
                  + per_state, relax_terms, alpha=a_relax, lyapunov=v_ctrl),
        Threshold("k_original", "Samson's original theorem (eq. 28)",
                  "κ_relax(√(‖M_c‖/σ_c)((n+1)‖ΔC‖‖M⁻¹‖ + (n+1)μ) + α‖w‖√‖M_c‖ "
                  "+ ½‖Ṁ_c‖‖M_c⁻¹‖ + 2μ)",
                  {"κ_relax·√(‖M_c‖/σ_c)·(n+1)‖ΔC‖‖M⁻¹‖": k_r * root_c * (n + 1) * dc * minv,
                   "κ_relax·√(‖M_c‖/σ_c)·(n+1)μ": k_r * root_c * (n + 1) * mu,
                   **relax_common(a_orig),
                   "κ_relax·2μ": k_r * 2 * mu}, alpha=a_orig, lyapunov=v_ctrl),
        Threshold("k_cor2", "Corollary 2, closed form (theory.md)",
                  "‖M_c⁻¹‖(‖C_c‖ + 2μ‖M‖)",
                  {"‖M_c⁻¹‖‖C_c‖": mcinv * cc, "‖M_c⁻¹‖·2μ‖M‖": mcinv * 2 * mu * m}),
        Threshold("k_cor2_paper", "Corollary 2, eq. (64) (valid, weaker)",
                  "κ_life(‖M⁻¹‖‖C_c‖ + 2μ)",
                  {"κ_life·‖M⁻¹‖‖C_c‖": k_l * minv * cc, "κ_life·2μ": k_l * 2 * mu}),
    ]
    return {t.name: t for t in out}


NO_POSITIVE_SIGMA = "σ or σ_c not bounded away from 0"
"""The one term of every threshold when σ or σ_c has no positive lower bound."""


def why_infinite(t: Threshold) -> str:
    """Why a threshold is +inf, in words: which of its terms are unbounded.

    σ or σ_c without a positive lower bound makes every term infinite
    (:data:`NO_POSITIVE_SIGMA`); otherwise some constant in the named terms has no finite
    bound (e.g. a proven ‖w‖ whose search ran out of budget while a cell was unbounded).
    """
    names = [k for k, v in t.terms.items() if not math.isfinite(v)]
    if NO_POSITIVE_SIGMA in t.terms:
        return "σ or σ_c has no positive lower bound over the region"
    if not names:
        return "its value is not finite"
    return ("a constant in " + ("its term " if len(names) == 1 else "its terms ")
            + ", ".join(names) + " has no finite bound over the region")


def _without_positive_sigma(b: Mapping[str, float], *, mu: float,
                            alpha: Mapping[str, float], n: int) -> dict[str, Threshold]:
    """The thresholds when σ or σ_c is not bounded below by a positive number: all +inf.

    Every theorem assumes M and M_c positive definite on the region (H1, H3) and divides
    by σ or σ_c; a proof over q that did not reach a positive lower bound (``--prove`` out
    of budget) leaves no finite gain proven sufficient. Titles and formulas are the usual
    ones (computed at a stand-in σ = σ_c = 1 whose numbers are discarded).
    """
    stand_in = {**b, "sigma": 1.0, "sigma_c": 1.0, "Minv_max": 1.0, "Mcinv_max": 1.0}
    shaped = thresholds(stand_in, mu=mu, alpha=dict.fromkeys(alpha, 1.0), n=n)

    def own_alpha(name: str, t: Threshold) -> float | None:
        if t.alpha is None:
            return None
        return alpha["k_life"] if name.startswith("k_life") else alpha[name]

    return {name: replace(t, terms={NO_POSITIVE_SIGMA: math.inf}, alpha=own_alpha(name, t))
            for name, t in shaped.items()}


def gating(theorem: str, ths: Mapping[str, Threshold]) -> str:
    """Key of the threshold that gates: the named theorem's, or the lowest of the three."""
    if theorem == "best":
        return min(THEOREM_KEYS.values(), key=lambda k: ths[k].value)
    return THEOREM_KEYS[theorem]


def reaching_time(alpha: float, mu: float, m_max: float, s0_norm: float) -> float:
    """Time (s) by which ‖P^½ s‖ ≤ 1/α from ‖s(0)‖ = ``s0_norm`` (rad/s), theory.md.

    ``T_b = max(0, ln(α ‖P^½ s(0)‖)/μ)`` with ``‖P^½ s(0)‖ ≤ √‖P‖ ‖s(0)‖``; ``m_max`` is
    sup ‖P‖ of the theorem's V (‖M‖ for the living choice, ‖M_c‖ for the others).
    """
    return max(0.0, math.log(alpha * math.sqrt(m_max) * s0_norm) / mu)


def reaching_time_printed(alpha: float, mu: float, m_max: float, s0_norm: float) -> float:
    """Eq. (70) as printed, ``‖M^½ s(0)‖/(μα²)``: not a time (unit kg^1.5·m³·rad/s); audit only."""
    return math.sqrt(m_max) * s0_norm / (mu * alpha**2)
