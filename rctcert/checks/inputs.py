"""What the independent checks take from the pipeline: typed stage results, never the JSON.

The checks run after the bounds and the thresholds and before the certificate exists, so
they cannot (and need not) read anything back out of it.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rctcert.bounds.constants import Bound
from rctcert.dynamics.symbolic import Basis
from rctcert.problem import Problem
from rctcert.theorems import Robustness, Threshold


@dataclass(frozen=True, eq=False)
class CheckInputs:
    """The stage results the checks need.

    Attributes:
        problem: The resolved spec and robot.
        samples: The sampled configurations, ``(N, n)``.
        bounds: The bound constants, with their witnesses (``Bound.at``).
        thresholds: The thresholds by name (``k_1``, ``k_relax``, ...).
        robustness: α and the ultimate bound of the gating theorem (what the runs check).
        refined: Refined witness configurations by ``refined:<bound>`` (from the NLP
            refinement), joined to the worst states.
        basis: The model evaluator the bounds used (the checks reuse it when given).

    """

    problem: Problem
    samples: np.ndarray
    bounds: Mapping[str, Bound]
    thresholds: Mapping[str, Threshold]
    robustness: Robustness
    refined: Mapping[str, np.ndarray] = field(default_factory=dict)
    basis: Basis | None = field(default=None, repr=False)


def refined_witnesses(refinements: Mapping[str, Any], joint_names: tuple[str, ...]
                      ) -> dict[str, np.ndarray]:
    """``refined:<bound>`` -> configuration, for each refinement that found a point."""
    out: dict[str, np.ndarray] = {}
    for name, r in refinements.items():
        q = (r.refined_at or {}).get("q")
        if isinstance(q, Mapping) and all(j in q for j in joint_names):
            out[f"refined:{name}"] = np.array([q[j] for j in joint_names], dtype=float)
    return out


__all__ = ["CheckInputs", "refined_witnesses"]
