"""Run options of ``rctcert check`` that are not part of the spec.

Kept apart from :mod:`rctcert.check` so that the command line can build them, and key the
certificate cache on them, without importing the numerical stack.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class CheckOptions:
    """Which of the heavier steps run (the certificate records the choice under ``run``).

    Attributes:
        sdp: Corollary 2 by SDP at the worst states.
        riccati: Frozen-time Riccati solves at the same states (and along the runs).
        scenarios: Closed-loop simulations of real robots from the uncertainty set.
        empirical: Bisect k_v for the smallest gain at which every scenario passes.
        refine: Push every q-dependent worst case further by local NLPs (IPOPT).
        until_converged: Double the sample count until every constant's last doubling
            moved it by at most 1 %, or ``max_samples`` is reached.
        max_samples: Cap of the Sobol count (the iid set has as many again).

    """

    sdp: bool = True
    riccati: bool = True
    scenarios: int = 4
    empirical: bool = False
    refine: bool = True
    until_converged: bool = False
    max_samples: int = 65536
