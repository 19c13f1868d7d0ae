"""Floating-point allowances, taken on the safe side wherever a number meets a comparison.

Two places in a certificate compare a computed number with a limit, and both carry rounding:

* **Eigenvalues.** The symmetric eigensolvers used here (LAPACK's, and the kernels'
  Householder tridiagonalisation followed by Laguerre's iteration) are backward stable:
  the computed eigenvalues are the exact ones of ``A + E`` with ``‖E‖₂ ≤ p(n) u ‖A‖₂``, u the
  unit round-off and p(n) a modest polynomial (Golub & Van Loan, *Matrix Computations*,
  4th ed., §8.3.2 and §8.4; Weyl's inequality then moves each eigenvalue by at most ‖E‖₂).
  :func:`eigenvalue_allowance` uses ``p(n) = n²`` with ε = 2u, which covers the
  tridiagonalisation (O(n) reflections, each O(n) operations per entry) with room to spare.
  A lower bound (σ, σ_c) is lowered by it; an upper bound compared with zero (the SDP
  re-check, Corollary 2 along a run) is raised by it.
* **Thresholds.** A threshold is a sum of at most a dozen positive terms, each a product
  of at most six bound values, square roots included: its relative rounding error is below
  ``(6 + 12) u`` per term. :data:`THRESHOLD_RTOL` allows 64 ε, and :func:`exceeds` asks the
  gain to clear the threshold by that much.

These allowances cover rounding only. The sampled constants are estimates over q whatever
the rounding (see ``basis.scenario``).
"""

from __future__ import annotations

import numpy as np

EPS = float(np.finfo(float).eps)
"""Machine epsilon of IEEE double precision, 2⁻⁵² (twice the unit round-off)."""

THRESHOLD_RTOL = 64 * EPS
"""Relative rounding allowance of a threshold (see the module docstring)."""


PROOF_TOLERANCE = 1e-8
"""Relative tolerance of the check that no sampled or refined value beats a bound proven
over q: the proof's CRBA and the sampled mirror evaluate the same model to ~1e-15
relative, except where rotation entries were snapped within 1e-10 (rctcert.prove.model)."""


def eigenvalue_allowance(n: int, norm: float | np.ndarray) -> float | np.ndarray:
    """``n² ε ‖A‖₂``: how far a computed eigenvalue of a symmetric n×n A may sit from the true one.

    Args:
        n: Order of the matrix.
        norm: ‖A‖₂, or an upper bound of it (for example the largest |eigenvalue| computed,
            which is within the allowance of the true norm; the n² already covers that).

    """
    return n * n * EPS * np.abs(norm)


def exceeds(kv: float, threshold: float) -> bool:
    """True when ``kv`` exceeds ``threshold`` by more than its rounding allowance."""
    return kv > threshold * (1.0 + THRESHOLD_RTOL)


def refuted(bound: float, seen: float, *, sup: bool) -> bool:
    """True when ``seen``, a value attained at a real configuration, beats a proven ``bound``.

    For a sup the bound must be at least every attained value, for an inf at most, up to
    :data:`PROOF_TOLERANCE` relative to ``seen``. An infinite bound is never refuted.
    """
    beyond = seen - bound if sup else bound - seen
    return bool(beyond > PROOF_TOLERANCE * abs(seen))


__all__ = ["EPS", "PROOF_TOLERANCE", "THRESHOLD_RTOL", "eigenvalue_allowance", "exceeds",
           "refuted"]
