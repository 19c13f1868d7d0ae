"""Vectorised interval arithmetic with outward rounding, on numpy arrays.

An interval array is a pair ``(lo, hi)`` of float64 arrays of one shape: element ``k``
stands for every real ``x`` with ``lo[k] <= x <= hi[k]``. Each operation returns an
enclosure of the exact (real) range of the operation over its inputs.

numpy has no directed rounding, so every result computed in round-to-nearest is pushed
at least one ulp outward. That is enough for ``+ − × ÷ sqrt``: IEEE 754 rounds them
correctly (error ≤ ½ ulp), and the neighbouring float below (above) a correctly rounded
result is below (above) the exact value, including at powers of two, in the subnormal
range, and on overflow (the float below +inf is the largest finite). The step is
``x ± (φ|x| + η)`` with φ = u(1 + 2u), η = 2⁻¹⁰⁷⁴, which Rump, Zimmermann, Boldo and
Melquiond (BIT 49, 2009, "Computing predecessor and successor in rounding to nearest")
prove to be at least the neighbouring float (at most two ulps); it is ~5x faster than
``np.nextafter`` and equal to it on almost all inputs. Multiplication by a power of two
(``twice``) and negation are exact and not widened.

``sin`` and ``cos`` come from the platform's libm through numpy, which IEEE does not
require to be correctly rounded. Their endpoint values are widened by :data:`TRIG_ULPS`
ulps; ``tests/test_prove_intervals.py`` measures the libm against python-flint's arb
(≤ 0.52 ulp on the development machine) and fails on a platform where it is worse than
1 ulp. The monotonicity of sin/cos between endpoints is decided rigorously: a critical
point ``(m + ½)π`` (sin) or ``mπ`` (cos) counts as inside ``[lo, hi]`` whenever its
enclosure, computed from the two floats around π, meets the interval. A doubtful case
therefore widens (to ±1), never narrows.

The functions accept NaN-free inputs with ``lo <= hi``; none of them checks it.
"""

from __future__ import annotations

import math

import numpy as np

Pair = tuple[np.ndarray, np.ndarray]
"""An interval array: lower and upper end, float64 arrays of one shape."""

TRIG_ULPS = 4
"""Ulps by which sin/cos endpoint values are widened (the libm's error, with margin)."""
TRIG_MAX_ABS = 2.0**20
"""Beyond this |x| (rad) sin/cos return [-1, 1]: keeps the critical-point index exact."""
TRIG_MAX_WIDTH = 6.25
"""Intervals at least this wide (rad, < 2π) get sin/cos = [-1, 1]."""
PI_LO = math.pi
"""The float below π (math.pi = 3.141592653589793116 < π)."""
PI_HI = math.nextafter(math.pi, math.inf)
"""The float above π."""

_INF = np.inf
_PHI = 2.0**-53 * (1.0 + 2.0**-52)  # u(1 + 2u), exactly representable
_ETA = 2.0**-1074  # smallest subnormal
_BIG = np.finfo(float).max  # caps the step, so that ±inf stays ±inf (not inf − inf)


def _step(x: np.ndarray) -> np.ndarray:
    return np.minimum(np.abs(x) * _PHI + _ETA, _BIG)


def down(x: np.ndarray) -> np.ndarray:
    """A float at least one ulp below each entry (≤ the exact value rounded to ``x``)."""
    return x - _step(x)


def up(x: np.ndarray) -> np.ndarray:
    """A float at least one ulp above each entry."""
    return x + _step(x)


def point(x: np.ndarray | float) -> Pair:
    """The degenerate interval ``[x, x]`` (copies)."""
    a = np.array(x, dtype=float)
    return a, a.copy()


def add(alo: np.ndarray, ahi: np.ndarray, blo: np.ndarray, bhi: np.ndarray) -> Pair:
    """[a] + [b]."""
    return down(alo + blo), up(ahi + bhi)


def sub(alo: np.ndarray, ahi: np.ndarray, blo: np.ndarray, bhi: np.ndarray) -> Pair:
    """[a] − [b]."""
    return down(alo - bhi), up(ahi - blo)


def neg(alo: np.ndarray, ahi: np.ndarray) -> Pair:
    """−[a] (exact)."""
    return -ahi, -alo


def twice(alo: np.ndarray, ahi: np.ndarray) -> Pair:
    """2·[a] (exact, except on overflow to ±inf, which stays an enclosure)."""
    return 2.0 * alo, 2.0 * ahi


def mul(alo: np.ndarray, ahi: np.ndarray, blo: np.ndarray, bhi: np.ndarray) -> Pair:
    """[a]·[b]: extremes of the four end products, each rounded outward."""
    p1, p2, p3, p4 = alo * blo, alo * bhi, ahi * blo, ahi * bhi
    lo = np.minimum(np.minimum(p1, p2), np.minimum(p3, p4))
    hi = np.maximum(np.maximum(p1, p2), np.maximum(p3, p4))
    return down(lo), up(hi)


def scale(c: float, alo: np.ndarray, ahi: np.ndarray) -> Pair:
    """Scale: c·[a] for a float constant ``c`` (two products instead of four)."""
    if c >= 0.0:
        return down(c * alo), up(c * ahi)
    return down(c * ahi), up(c * alo)


def shift(c: float, alo: np.ndarray, ahi: np.ndarray) -> Pair:
    """Shift: c + [a] for a float constant ``c``."""
    return down(alo + c), up(ahi + c)


def sqr(alo: np.ndarray, ahi: np.ndarray) -> Pair:
    """[a]²: the range of x² (0 when [a] contains 0), not [a]·[a]."""
    l2, h2 = alo * alo, ahi * ahi
    lo = np.where((alo <= 0.0) & (ahi >= 0.0), 0.0, down(np.minimum(l2, h2)))
    return np.maximum(lo, 0.0), up(np.maximum(l2, h2))


def inv(alo: np.ndarray, ahi: np.ndarray) -> Pair:
    """1/[a]; [-inf, inf] where [a] contains 0."""
    bad = (alo <= 0.0) & (ahi >= 0.0)
    with np.errstate(divide="ignore"):
        lo, hi = down(1.0 / ahi), up(1.0 / alo)
    return np.where(bad, -_INF, lo), np.where(bad, _INF, hi)


def div(alo: np.ndarray, ahi: np.ndarray, blo: np.ndarray, bhi: np.ndarray) -> Pair:
    """[a]/[b]; [-inf, inf] where [b] contains 0."""
    bad = (blo <= 0.0) & (bhi >= 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        q1, q2, q3, q4 = alo / blo, alo / bhi, ahi / blo, ahi / bhi
    lo = np.minimum(np.minimum(q1, q2), np.minimum(q3, q4))
    hi = np.maximum(np.maximum(q1, q2), np.maximum(q3, q4))
    return np.where(bad, -_INF, down(lo)), np.where(bad, _INF, up(hi))


def sqrt(alo: np.ndarray, ahi: np.ndarray) -> Pair:
    """Square root of [a] ∩ [0, inf); NaN where [a] is entirely negative."""
    with np.errstate(invalid="ignore"):
        lo = np.maximum(down(np.sqrt(np.maximum(alo, 0.0))), 0.0)
        hi = up(np.sqrt(ahi))
    return lo, hi


def fabs(alo: np.ndarray, ahi: np.ndarray) -> Pair:
    """|[a]| (exact)."""
    lo = np.where(alo >= 0.0, alo, np.where(ahi <= 0.0, -ahi, 0.0))
    return lo, np.maximum(-alo, ahi)


def fmin(alo: np.ndarray, ahi: np.ndarray, blo: np.ndarray, bhi: np.ndarray) -> Pair:
    """min([a], [b]) (exact)."""
    return np.minimum(alo, blo), np.minimum(ahi, bhi)


def fmax(alo: np.ndarray, ahi: np.ndarray, blo: np.ndarray, bhi: np.ndarray) -> Pair:
    """max([a], [b]) (exact)."""
    return np.maximum(alo, blo), np.maximum(ahi, bhi)


def _widen_trig(y: np.ndarray) -> Pair:
    step = TRIG_ULPS * np.spacing(np.abs(y))
    return down(y - step), up(y + step)


def _trig(alo: np.ndarray, ahi: np.ndarray, fn: np.ufunc, offset: float) -> Pair:
    """Range of sin (offset ½) or cos (offset 0) over [a].

    The critical points are ``t·π`` with ``t = m + offset``, where the function is
    ``(−1)^m``. Between critical points it is monotone, so the range is spanned by the end
    values and the critical values inside. Which critical points are inside is decided on
    their enclosures ``[t·PI_LO, t·PI_HI]`` (ordered by the sign of t), outward rounded.
    """
    alo, ahi = np.asarray(alo, dtype=float), np.asarray(ahi, dtype=float)
    llo, lhi = _widen_trig(fn(alo))
    hlo, hhi = _widen_trig(fn(ahi))
    lo, hi = np.minimum(llo, hlo), np.maximum(lhi, hhi)
    full = ~((np.abs(alo) <= TRIG_MAX_ABS) & (np.abs(ahi) <= TRIG_MAX_ABS)
             & (ahi - alo < TRIG_MAX_WIDTH))
    safe_lo = np.where(full, 0.0, alo)
    # Index estimate; off by at most one either way for |x| <= 2^20, hence the -1 and the
    # six candidates (a width below 6.25 rad holds critical indices m0+1 .. m0+4).
    m0 = np.floor(safe_lo / PI_LO - offset) - 1.0
    for j in range(6):
        t = m0 + j + offset  # exact: |m| < 2^21
        c_lo = down(np.where(t >= 0, t * PI_LO, t * PI_HI))
        c_hi = up(np.where(t >= 0, t * PI_HI, t * PI_LO))
        inside = (c_hi >= alo) & (c_lo <= ahi)
        even = np.remainder(m0 + j, 2.0) == 0.0
        hi = np.where(inside & even, 1.0, hi)
        lo = np.where(inside & ~even, -1.0, lo)
    lo = np.where(full, -1.0, np.maximum(lo, -1.0))
    hi = np.where(full, 1.0, np.minimum(hi, 1.0))
    return lo, hi


def sin(alo: np.ndarray, ahi: np.ndarray) -> Pair:
    """Sine of [a], with rigorous range reduction."""
    return _trig(alo, ahi, np.sin, 0.5)


def cos(alo: np.ndarray, ahi: np.ndarray) -> Pair:
    """Cosine of [a], with rigorous range reduction."""
    return _trig(alo, ahi, np.cos, 0.0)


def mid_rad(lo: np.ndarray, hi: np.ndarray) -> Pair:
    """Midpoint and a radius such that ``[mid − rad, mid + rad]`` contains ``[lo, hi]``."""
    mid = 0.5 * lo + 0.5 * hi  # no overflow; ≤ 1 rounding, covered by the radius below
    rad = np.maximum(up(hi - mid), up(mid - lo))
    return mid, rad


def mag(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Magnitude: max |x| over each interval (exact)."""
    return np.maximum(np.abs(lo), np.abs(hi))


def contains(lo: np.ndarray, hi: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Whether each ``x`` lies in its interval."""
    return (lo <= x) & (x <= hi)


def matmul(alo: np.ndarray, ahi: np.ndarray, blo: np.ndarray, bhi: np.ndarray) -> Pair:
    """[A]·[B] for batches of matrices ``(..., n, k)·(..., k, m)``, term by term.

    Each product and each partial sum is rounded outward, so no floating-point error
    analysis of a BLAS is needed; meant for the small matrices of the proof (n ≤ ~10).
    """
    k = alo.shape[-1]
    lo, hi = mul(alo[..., :, 0:1], ahi[..., :, 0:1], blo[..., 0:1, :], bhi[..., 0:1, :])
    for j in range(1, k):
        plo, phi = mul(alo[..., :, j:j + 1], ahi[..., :, j:j + 1],
                       blo[..., j:j + 1, :], bhi[..., j:j + 1, :])
        lo, hi = add(lo, hi, plo, phi)
    return lo, hi
