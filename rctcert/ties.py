"""Worst cases chosen the same way on every machine: ties broken by position, not by rounding.

A certificate names where each worst case was attained (a sample, a velocity vertex, a
payload position) and the checks start from those witnesses. Many of them tie: C_c is as
large at q̇ as at −q̇, a symmetric arm's constants repeat under q₁ → −q₁. In exact
arithmetic ``argmax`` would then take the first; in floating point the tied values differ
in their last bits, and numpy's SIMD paths round those bits differently on different CPUs,
so a plain ``argmax`` picks a different witness on a different machine, and the checks run
at different states.

Here values are compared after rounding to :data:`DIGITS` significant digits relative to the
largest magnitude in play, and among equals the first position wins. Only *which* index is
chosen changes; every value a certificate uses as a bound is still the exact max or min
(callers take ``values.max()``, never ``values[index]``, for the bound itself), so the
witness's value is within 10⁻¹² relative of it.
"""

from __future__ import annotations

import numpy as np

DIGITS = 12
"""Significant digits compared; differences below 10⁻¹² of the scale are ties."""


def _quantised(values: np.ndarray, axis: int | None) -> np.ndarray:
    v = np.asarray(values, dtype=float)
    finite = np.where(np.isfinite(v), np.abs(v), 0.0)
    scale = finite.max(axis=axis, keepdims=axis is not None) if v.size else 0.0
    scale = np.where(scale > 0, scale, 1.0)
    q = np.round(v / scale * 10.0**DIGITS)
    return np.where(np.isfinite(v), q, v)


def worst_index(values: np.ndarray, *, largest: bool = True, axis: int | None = None
                ) -> np.ndarray:
    """The first position of the largest (or smallest) value, ties as :data:`DIGITS` say.

    Like ``np.argmax`` / ``np.argmin`` (flat index when ``axis`` is None); NaN is never
    chosen unless everything is NaN.
    """
    q = _quantised(values, axis)
    if largest:
        q = np.where(np.isnan(q), -np.inf, q)
        return np.asarray(np.argmax(q, axis=axis))
    q = np.where(np.isnan(q), np.inf, q)
    return np.asarray(np.argmin(q, axis=axis))


def worst_first(values: np.ndarray, *, largest: bool = True) -> np.ndarray:
    """Indices of a 1-D array from worst to best, ties in order of position."""
    q = _quantised(np.asarray(values, dtype=float).ravel(), None)
    key = -q if largest else q
    return np.argsort(np.where(np.isnan(key), np.inf, key), kind="stable")


__all__ = ["DIGITS", "worst_first", "worst_index"]
