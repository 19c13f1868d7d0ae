"""Outward-rounded interval arithmetic against exact references (fractions, python-flint).

Containment is tested twice: at 10⁵ random interior points evaluated in floating point,
and at a subset evaluated exactly in arb ball arithmetic (python-flint, 120 bits), which
must lie inside the enclosure as a whole ball.
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest

from rctcert.prove import intervals as iv

flint = pytest.importorskip("flint")
flint.ctx.prec = 120

N_POINTS = 100_000
N_EXACT = 2_000
rng = np.random.default_rng(11)


def random_intervals(n: int, scale: float = 4.0) -> tuple[np.ndarray, np.ndarray]:
    """Mixed widths: points, ulp-wide, narrow and wide; both signs and straddling 0."""
    c = rng.uniform(-scale, scale, n)
    w = np.where(rng.random(n) < 0.2, 0.0, 10.0 ** rng.uniform(-16, 0.5, n))
    return c - w * rng.random(n), c + w * rng.random(n)


def interior(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    t = rng.random(lo.shape)
    t[: len(t) // 10] = 0.0  # the ends themselves
    t[len(t) // 10: len(t) // 5] = 1.0
    return np.clip(lo + t * (hi - lo), lo, hi)


def arb_inside(ball, lo: float, hi: float) -> bool:
    return bool(ball.lower() >= flint.arb(lo)) and bool(ball.upper() <= flint.arb(hi))


UNARY = {
    "sqr": (iv.sqr, np.square, lambda x: x * x),
    "sin": (iv.sin, np.sin, flint.arb.sin),
    "cos": (iv.cos, np.cos, flint.arb.cos),
    "fabs": (iv.fabs, np.abs, abs),
    "neg": (iv.neg, np.negative, lambda x: -x),
    "twice": (iv.twice, lambda x: 2 * x, lambda x: 2 * x),
}
BINARY = {
    "add": (iv.add, np.add, lambda a, b: a + b),
    "sub": (iv.sub, np.subtract, lambda a, b: a - b),
    "mul": (iv.mul, np.multiply, lambda a, b: a * b),
    "div": (iv.div, np.divide, lambda a, b: a / b),
}


@pytest.mark.parametrize("name", list(UNARY))
def test_unary_contains_random_points(name: str) -> None:
    fn, f_np, f_arb = UNARY[name]
    lo, hi = random_intervals(N_POINTS, scale=12.0 if name in ("sin", "cos") else 4.0)
    x = interior(lo, hi)
    out_lo, out_hi = fn(lo, hi)
    assert np.all(iv.contains(out_lo, out_hi, f_np(x))), name
    for k in rng.choice(N_POINTS, N_EXACT, replace=False):
        assert arb_inside(f_arb(flint.arb(float(x[k]))), out_lo[k], out_hi[k]), (name, x[k])


@pytest.mark.parametrize("name", list(BINARY))
def test_binary_contains_random_points(name: str) -> None:
    fn, f_np, f_arb = BINARY[name]
    alo, ahi = random_intervals(N_POINTS)
    blo, bhi = random_intervals(N_POINTS)
    if name == "div":  # keep [b] away from 0 on most rows; the rest must give ±inf
        blo, bhi = np.where(rng.random(N_POINTS) < 0.9, (blo + 5, bhi + 5), (blo, bhi))
    a, b = interior(alo, ahi), interior(blo, bhi)
    out_lo, out_hi = fn(alo, ahi, blo, bhi)
    with np.errstate(divide="ignore", invalid="ignore"):
        val = f_np(a, b)
    ok = iv.contains(out_lo, out_hi, val) | ~np.isfinite(val)
    assert np.all(ok), name
    for k in rng.choice(N_POINTS, N_EXACT, replace=False):
        if name == "div" and b[k] == 0.0:
            continue
        exact = f_arb(flint.arb(float(a[k])), flint.arb(float(b[k])))
        assert arb_inside(exact, out_lo[k], out_hi[k]), (name, a[k], b[k])


def test_scale_and_shift_contain_random_points() -> None:
    lo, hi = random_intervals(N_POINTS)
    x = interior(lo, hi)
    for c in (-3.7, 0.0, 0.1, 1e-300, -2.0**60):
        s_lo, s_hi = iv.scale(c, lo, hi)
        assert np.all(iv.contains(s_lo, s_hi, c * x))
        t_lo, t_hi = iv.shift(c, lo, hi)
        assert np.all(iv.contains(t_lo, t_hi, c + x))


def test_round_to_nearest_would_be_wrong() -> None:
    """0.1 + 0.2 rounds to nearest *above* the exact sum of the two doubles."""
    a, b = 0.1, 0.2
    exact = Fraction(a) + Fraction(b)
    nearest = a + b
    assert Fraction(nearest) > exact  # [nearest, nearest] would not contain the sum
    lo, hi = iv.add(*iv.point(a), *iv.point(b))
    assert Fraction(float(lo)) <= exact <= Fraction(float(hi))
    # the same for a product: 0.1 * 3 rounds below the exact product
    exact = Fraction(0.1) * 3
    assert Fraction(0.1 * 3) != exact
    lo, hi = iv.mul(*iv.point(0.1), *iv.point(3.0))
    assert Fraction(float(lo)) <= exact <= Fraction(float(hi))


def exact_trig_range(f, lo: float, hi: float, offset: float):
    """(lower, upper) arb enclosure of the range of sin/cos over [lo, hi], independently."""
    pi = flint.arb.pi()
    vals = [f(flint.arb(lo)), f(flint.arb(hi))]
    a, b = flint.arb(lo) / pi - offset, flint.arb(hi) / pi - offset
    m = int(math.floor(float(a.mid()))) - 1
    while flint.arb(m) <= b + 1:
        t = (m + offset) * pi
        if bool(t >= flint.arb(lo)) and bool(t <= flint.arb(hi)):
            vals.append(flint.arb((-1) ** m))
        m += 1
    return min(float(v.lower()) for v in vals), max(float(v.upper()) for v in vals)


@pytest.mark.parametrize("offset,fn,f_arb", [(0.5, iv.sin, flint.arb.sin),
                                              (0.0, iv.cos, flint.arb.cos)])
def test_trig_straddling_critical_points(offset, fn, f_arb) -> None:
    """Intervals a few ulps wide around k·π/2 (k = −40..40), and ±0.3 rad around them."""
    lo_list, hi_list = [], []
    for k in range(-40, 41):
        c = k * math.pi / 2
        for ulps in (0, 1, 3):
            lo_list.append(c - ulps * math.ulp(c))
            hi_list.append(c + ulps * math.ulp(c))
        lo_list.append(c - 0.3)
        hi_list.append(c + 0.3)
        lo_list.append(c)
        hi_list.append(c + 1e-9)
    lo, hi = np.array(lo_list), np.array(hi_list)
    out_lo, out_hi = fn(lo, hi)
    for k in range(len(lo)):
        t_lo, t_hi = exact_trig_range(f_arb, lo[k], hi[k], offset)
        assert out_lo[k] <= t_lo and t_hi <= out_hi[k], (lo[k], hi[k])
        # tight: at most a few ulps (plus the doubtful critical point) wider
        assert t_lo - out_lo[k] <= 1e-14 or out_lo[k] == -1.0
        assert out_hi[k] - t_hi <= 1e-14 or out_hi[k] == 1.0


def test_trig_straddling_pi_half_exactly() -> None:
    """π/2 lies strictly between the floats around it: the range must reach 1."""
    a = math.pi / 2  # below π/2
    b = math.nextafter(a, math.inf)  # above π/2
    assert bool(flint.arb(a) < flint.arb.pi() / 2) and bool(flint.arb(b) > flint.arb.pi() / 2)
    _, hi = iv.sin(np.array([a]), np.array([b]))
    assert hi[0] == 1.0
    lo, _ = iv.cos(np.array([math.pi]), np.array([math.nextafter(math.pi, 4)]))
    assert lo[0] == -1.0


def test_trig_wide_and_huge_intervals_are_full() -> None:
    lo, hi = iv.sin(np.array([0.0, 1e7, -3.0]), np.array([6.3, 1e7 + 0.1, 3.2]))
    assert np.all(lo == -1.0) and np.all(hi == 1.0)


def c_libm_sin_cos() -> tuple:
    """The compiled interval VM's sin and cos (the C libm's), or skip without a compiler."""
    from rctcert.native import interval_vm

    if not interval_vm.available():
        pytest.skip("no C compiler: the interval VM is not built")
    return (lambda x: interval_vm.sincos(x)[0], lambda x: interval_vm.sincos(x)[1])


@pytest.mark.parametrize("source", ["numpy", "c"])
def test_libm_sin_cos_within_one_ulp(source: str) -> None:
    """The assumption behind TRIG_ULPS: the sin/cos whose end values the interval
    arithmetic widens err by at most 1 ulp here: numpy's (rctcert.prove.intervals) and the
    C libm's (the compiled VM, rctcert/native/intervals.c)."""
    x = np.concatenate([
        rng.uniform(-20, 20, 20_000),
        np.array([k * math.pi / 2 + d for k in range(-64, 65) for d in (-1e-9, 0, 1e-12)]),
        rng.uniform(-2.0**20, 2.0**20, 2_000),
    ])
    f_sin, f_cos = (np.sin, np.cos) if source == "numpy" else c_libm_sin_cos()
    for name, f, f_arb in (("sin", f_sin, flint.arb.sin), ("cos", f_cos, flint.arb.cos)):
        y = f(x)
        for xi, yi in zip(x, y, strict=True):
            err = abs(flint.arb(float(yi)) - f_arb(flint.arb(float(xi))))
            assert float(err.upper()) <= math.ulp(float(yi)), (source, name, xi)


def test_sqrt_inv_fmin_fmax() -> None:
    lo, hi = random_intervals(N_POINTS)
    x = interior(lo, hi)
    s_lo, s_hi = iv.sqrt(*iv.fabs(lo, hi))
    assert np.all(iv.contains(s_lo, s_hi, np.sqrt(np.abs(x))))
    i_lo, i_hi = iv.inv(lo, hi)
    with np.errstate(divide="ignore"):
        assert np.all(iv.contains(i_lo, i_hi, 1 / x) | (x == 0))
    y_lo, y_hi = random_intervals(N_POINTS)
    y = interior(y_lo, y_hi)
    for fn, f_np in ((iv.fmin, np.minimum), (iv.fmax, np.maximum)):
        o_lo, o_hi = fn(lo, hi, y_lo, y_hi)
        assert np.all(iv.contains(o_lo, o_hi, f_np(x, y)))


def test_mid_rad_encloses() -> None:
    lo, hi = random_intervals(N_POINTS, scale=1e300)
    mid, rad = iv.mid_rad(lo, hi)
    assert np.all((mid - rad <= lo) & (hi <= mid + rad))
    for m, r, a, b in zip(mid[:500], rad[:500], lo[:500], hi[:500], strict=True):
        assert Fraction(m) - Fraction(r) <= Fraction(a) and Fraction(b) <= Fraction(m) + Fraction(r)


def test_outward_step_is_at_least_one_ulp() -> None:
    """up/down (Rump et al.'s successor) vs nextafter, special values included."""
    with np.errstate(over="ignore"):  # ±realmax steps to ±inf on purpose
        x = np.concatenate([
            rng.normal(size=N_POINTS) * 10.0 ** rng.uniform(-320, 308, N_POINTS),
            2.0 ** np.arange(-1074, 1024, dtype=float),
            -(2.0 ** np.arange(-1074, 1024, dtype=float)),
            [0.0, -0.0, 5e-324, -5e-324, np.finfo(float).max, -np.finfo(float).max,
             np.finfo(float).tiny],
        ])
        x = x[np.isfinite(x)]
        u, d = iv.up(x), iv.down(x)
        assert np.all(u >= np.nextafter(x, np.inf)) and np.all(d <= np.nextafter(x, -np.inf))
        finite = np.isfinite(u)
        two_up = np.nextafter(np.nextafter(x, np.inf), np.inf)
        assert np.all(u[finite] <= two_up[finite])  # at most two ulps
    assert iv.up(np.array([-np.inf]))[0] == -np.inf and iv.down(np.array([np.inf]))[0] == np.inf
