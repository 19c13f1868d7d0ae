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
        prove: Prove the M-family and velocity constants over the whole q-box by B&B
            (``[proof]`` of the spec sets the gap and the budget); the thresholds and the
            verdict then use the proven bounds.

    """

    sdp: bool = True
    riccati: bool = True
    scenarios: int = 4
    empirical: bool = False
    refine: bool = True
    until_converged: bool = False
    max_samples: int = 65536
    prove: bool = False


@dataclass(frozen=True)
class Resources:
    """Where the work runs: it changes the time a run takes, never a number it proves.

    (The certificate records where the proof's cells ran, ``proof.evaluated_on``.)

    Attributes:
        workers: Local worker processes for the proof's cells and the closed-loop scenario
            runs (default: the usable cores; ``RCTCERT_WORKERS`` sets that default).
        scheduler: Address of a Dask distributed scheduler (``tcp://host:8786``) that
            evaluates the proof's cells instead of local processes; needs
            ``pip install rctcert[cluster]``.

    """

    workers: int | None = None
    scheduler: str | None = None
