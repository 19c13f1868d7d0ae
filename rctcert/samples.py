"""Configurations q drawn in the certified region: the only dimension that is sampled.

``sobol`` (default) draws a scrambled Sobol sequence, which covers the box evenly and makes
the running worst case converge faster than independent draws; ``iid`` draws independent
uniform points, for which the scenario bound of the certificate holds as stated. Both are
seeded and deterministic: the same region, count and seed give the same points.
"""

from __future__ import annotations

import warnings

import numpy as np
from scipy.stats import qmc

METHODS = ("sobol", "iid")


def sample_region(q_min: np.ndarray, q_max: np.ndarray, count: int, *, seed: int,
                  method: str = "sobol") -> np.ndarray:
    """``count`` configurations in the box ``[q_min, q_max]``, shape ``(count, n)``.

    Args:
        q_min: Lower region bound per joint (rad or m).
        q_max: Upper region bound per joint.
        count: Number of configurations.
        seed: Seed of the scrambling (sobol) or of the generator (iid).
        method: ``"sobol"`` or ``"iid"``.

    """
    q_min, q_max = np.asarray(q_min, float), np.asarray(q_max, float)
    if method == "sobol":
        sampler = qmc.Sobol(d=len(q_min), scramble=True, seed=np.random.default_rng(seed))
        with warnings.catch_warnings():
            # A count that is not a power of two loses Sobol's balance property, not its use.
            warnings.simplefilter("ignore", UserWarning)
            unit = sampler.random(count)
    elif method == "iid":
        unit = np.random.default_rng(seed).random((count, len(q_min)))
    else:
        raise ValueError(f"unknown sampling method {method!r}; use one of {METHODS}")
    return q_min + unit * (q_max - q_min)
