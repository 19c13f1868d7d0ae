"""The scenario bound: what N iid uniform samples say about the volume of the worse region.

Let ``f(q)`` be a constant's per-configuration value (its worst case over every other set
at that q, as the engine computes it) and let ``q_1..q_N`` be independent and uniformly
distributed in the region. With ``V ≥ max_i f(q_i)`` (for an inf: ``V ≤ min_i f(q_i)``),
the probability mass (volume fraction) of ``{q : f(q) > V}`` is below ε with confidence at
least ``1 − (1 − ε)^N``: the mass is at least ε only if all N samples missed a set of mass
at least ε, which has probability at most ``(1 − ε)^N`` (this holds for any distribution
of f(q), ties included). :func:`scenario_epsilon` inverts it for a chosen confidence,
:func:`joint_scenario_epsilon` states it for several constants at once, and
:func:`stopping_looks` counts the looks a sequential (doubling) procedure spends it over.
Sobol points are not independent, so the bound does not apply to them
(:mod:`rctcert.bounds.iid_samples` draws an iid set beside them).
"""

from __future__ import annotations

import math

DEFAULT_CONFIDENCE = 0.99
"""β of every scenario statement in a certificate."""


def scenario_epsilon(n_iid: int, confidence: float = DEFAULT_CONFIDENCE, *,
                     looks: int = 1) -> float:
    """The ε of the scenario bound: ``ε = 1 − (1 − β)^(1/N)``, β the confidence.

    Args:
        n_iid: N, the number of independent uniform samples (≥ 1).
        confidence: β in (0, 1).
        looks: When the sample count was chosen by looking at the iid values (e.g.
            doubling until converged, the decision taken on data that includes the iid
            points), the number of sample counts at which the procedure could have
            stopped; the union bound then spends ``(1 − β)/looks`` per count. Leave it at 1
            when the count was fixed in advance or decided on the Sobol points only.

    Returns:
        ε in (0, 1): with confidence β, less than this fraction of the region's volume has
        a value worse than the sampled worst case.

    """
    if n_iid < 1:
        raise ValueError(f"the scenario bound needs at least one iid sample, got {n_iid}")
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1), got {confidence}")
    if looks < 1:
        raise ValueError(f"looks must be at least 1, got {looks}")
    miss = (1.0 - confidence) / looks
    # 1 − miss^(1/N), written with expm1 so that large N keeps its digits.
    return -math.expm1(math.log(miss) / n_iid)


def joint_scenario_epsilon(n_iid: int, constants: int,
                           confidence: float = DEFAULT_CONFIDENCE, *, looks: int = 1) -> float:
    """ε for ``constants`` sampled worst cases at once: the scenario result with d variables.

    The d worst cases ``t_j = max_i f_j(q_i)`` are the unique solution of the scenario
    program ``min Σ_j t_j  s.t.  t_j ≥ f_j(q_i)`` for all i, j: convex, with d decision
    variables. Its violation probability is the volume fraction of
    ``{q : f_j(q) > t_j for some j}``, the set where any constant is worse than its
    certified value (and a certified value at least as bad as ``t_j`` only shrinks it). By
    Campi & Garatti (SIAM J. Optim. 19(3), 2008, Thm. 1), which needs no assumption on the
    f_j beyond existence and uniqueness of the solution, the probability over the N iid
    samples that it exceeds ε is at most ``Σ_{i<d} C(N, i) ε^i (1 − ε)^(N−i)``; ε is the
    root of that binomial tail at the miss probability ``(1 − β)/looks``. For d = 1 it is
    :func:`scenario_epsilon`.

    Args:
        n_iid: N, the independent uniform samples (≥ ``constants``).
        constants: d, the number of constants stated together (≥ 1).
        confidence: β in (0, 1).
        looks: As in :func:`scenario_epsilon`.

    """
    from scipy.special import betaincinv

    if constants < 1:
        raise ValueError(f"constants must be at least 1, got {constants}")
    if n_iid < constants:
        raise ValueError(f"the joint scenario bound needs at least {constants} iid samples, "
                         f"got {n_iid}")
    scenario_epsilon(n_iid, confidence, looks=looks)  # the same argument checks
    miss = (1.0 - confidence) / looks
    # BinomCDF(d − 1; N, ε) = I_{1−ε}(N − d + 1, d): solve I_x(N − d + 1, d) = miss for x,
    # then step ε up until the tail, summed independently, is within the miss probability
    # (it decreases in ε), so that rounding in the inversion never states too small an ε.
    eps = float(1.0 - betaincinv(n_iid - constants + 1, constants, miss))
    for _ in range(64):
        if binomial_tail(n_iid, constants, eps) <= miss:
            break
        eps = min(1.0, eps * (1.0 + 1e-12) + 1e-300)
    return eps


def binomial_tail(n_iid: int, constants: int, epsilon: float) -> float:
    """``Σ_{i<d} C(N, i) ε^i (1 − ε)^(N−i)``, the miss of :func:`joint_scenario_epsilon`.

    Summed in log space term by term (an independent route from the incomplete beta).
    """
    total = 0.0
    for i in range(constants):
        log_term = (math.lgamma(n_iid + 1) - math.lgamma(i + 1) - math.lgamma(n_iid - i + 1)
                    + i * math.log(epsilon) + (n_iid - i) * math.log1p(-epsilon))
        total += math.exp(log_term)
    return total


def stopping_looks(start: int, max_samples: int) -> int:
    """Sample counts at which doubling from ``start`` up to ``max_samples`` may stop (≥ 1)."""
    looks, count = 1, start
    while 2 * count <= max_samples:
        count *= 2
        looks += 1
    return looks


def scenario_confidence(n_iid: int, epsilon: float) -> float:
    """The confidence ``1 − (1 − ε)^N`` that less than ε of the region is worse."""
    if n_iid < 1:
        raise ValueError(f"the scenario bound needs at least one iid sample, got {n_iid}")
    if not 0.0 < epsilon < 1.0:
        raise ValueError(f"epsilon must be in (0, 1), got {epsilon}")
    return -math.expm1(n_iid * math.log1p(-epsilon))



__all__ = ["DEFAULT_CONFIDENCE", "binomial_tail", "joint_scenario_epsilon",
           "scenario_confidence", "scenario_epsilon", "stopping_looks"]
