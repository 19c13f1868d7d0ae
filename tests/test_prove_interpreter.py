"""The batched interval interpreter against CasADi's own numeric evaluation."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from rctcert.prove import intervals as iv
from rctcert.prove.interpreter import IntervalFunction, supported_operations

rng = np.random.default_rng(12)


@pytest.fixture(autouse=True, params=["numpy", "auto"])
def backend(request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch) -> str:
    """Every test on both backends: numpy, and the compiled VM where it can be built."""
    if request.param == "numpy":
        monkeypatch.setenv("RCTCERT_INTERVALS", "numpy")
    return str(request.param)
N_BOXES = 2_000
N_POINTS_PER_BOX = 50  # 10⁵ points in all


def every_operation() -> ca.Function:
    """A function touching every supported operation, with reused and constant slots."""
    x = ca.SX.sym("x", 3)
    p = ca.SX.sym("p", 2)
    s, c = ca.sin(x[0]), ca.cos(x[1] - 0.3)
    y = ca.vertcat(
        s * c + 2.5 * x[2] - x[0] / (3.0 + x[1] ** 2),
        s * s + ca.cos(x[0]) * ca.cos(x[0]),  # = 1 exactly; intervals only enclose it
        ca.sqrt(1.0 + x[2] ** 2) - ca.fabs(x[0] - p[0]),
        ca.fmin(x[0], p[1]) * ca.fmax(x[1], -p[1]) + 1 / (4.0 + p[0]),
        2 * x[0] * p[1] - (x[1] - 7.0) - (7.0 - x[2]) + ca.cos(2 * x[2]),
    )
    z = ca.SX.zeros(2, 2)
    z[0, 0], z[1, 0] = y[0] * y[1], -y[2]  # a sparse matrix output (structural zeros)
    return ca.Function("every", [x, p], [y, z])


def random_boxes(n: int, dim: int, radius: float) -> tuple[np.ndarray, np.ndarray]:
    c = rng.uniform(-2, 2, (n, dim))
    r = rng.uniform(0, radius, (n, dim))
    return c - r, c + r


def numeric(fn: ca.Function, *xs: np.ndarray) -> list[np.ndarray]:
    """CasADi's evaluation at each row, outputs flattened column-major."""
    batch = fn.map(xs[0].shape[0])
    res = batch(*[x.T for x in xs])
    res = res if isinstance(res, (list, tuple)) else [res]
    return [np.asarray(r.full()).reshape(fn.size1_out(i), fn.size2_out(i), -1, order="F")
            .transpose(2, 1, 0).reshape(xs[0].shape[0], -1) for i, r in enumerate(res)]


def test_points_reproduce_casadi() -> None:
    fn = every_operation()
    ifn = IntervalFunction(fn)
    x, p = rng.uniform(-2, 2, (N_BOXES, 3)), rng.uniform(-1, 1, (N_BOXES, 2))
    for (lo, hi), ref in zip(ifn.points(x, p), numeric(fn, x, p), strict=True):
        assert np.all((lo <= ref) & (ref <= hi))
        assert np.all(hi - lo <= 1e-13 * np.maximum(1.0, np.abs(ref)))
    assert np.all(ifn.points(x, p)[1][0][:, [2, 3]] == 0.0)  # structural zeros


@pytest.mark.parametrize("radius", [1e-8, 0.05, 0.5])
def test_random_interior_points_stay_inside(radius: float) -> None:
    fn = every_operation()
    ifn = IntervalFunction(fn)
    xlo, xhi = random_boxes(N_BOXES, 3, radius)
    plo, phi = random_boxes(N_BOXES, 2, radius)
    outs = ifn((xlo, xhi), (plo, phi))
    t = rng.random((N_POINTS_PER_BOX, N_BOXES, 5))
    t[0], t[1] = 0.0, 1.0  # the corners lo and hi themselves
    for k in range(N_POINTS_PER_BOX):
        x = xlo + t[k, :, :3] * (xhi - xlo)
        p = plo + t[k, :, 3:] * (phi - plo)
        for (lo, hi), ref in zip(outs, numeric(fn, x, p), strict=True):
            assert np.all((lo <= ref) & (ref <= hi)), radius


def test_sin2_plus_cos2_encloses_one() -> None:
    fn = every_operation()
    lo, hi = IntervalFunction(fn)(*[random_boxes(100, d, 0.1) for d in (3, 2)])[0]
    assert np.all((lo[:, 1] <= 1.0) & (hi[:, 1] >= 1.0))


def test_rewrites_are_used() -> None:
    """x·x becomes sqr (range [0, 1] on [-1, 1], not [-1, 1]); constants scale."""
    x = ca.SX.sym("x")
    y = ca.sin(x)
    fn = ca.Function("f", [x], [y * y, 3.0 * x, x - 2.0])
    (sq_lo, sq_hi), (s_lo, s_hi), (d_lo, d_hi) = IntervalFunction(fn)(
        (np.array([[-2.0]]), np.array([[2.0]])))
    assert sq_lo[0, 0] == 0.0 and 0.8 < sq_hi[0, 0] <= 1.0 + 1e-15
    assert s_lo[0, 0] <= -6.0 <= s_lo[0, 0] + 1e-14 and s_hi[0, 0] >= 6.0
    assert d_lo[0, 0] <= -4.0 and d_hi[0, 0] >= 0.0


def test_unsupported_operation_is_refused() -> None:
    x = ca.SX.sym("x")
    with pytest.raises(ValueError, match="OP_EXP"):
        IntervalFunction(ca.Function("f", [x], [ca.exp(x)]))
    assert "OP_SIN" in supported_operations()
    mx = ca.MX.sym("x")
    with pytest.raises(ValueError, match="not an SX function"):
        IntervalFunction(ca.Function("g", [mx], [2 * mx]))


def test_interval_lengths_are_checked() -> None:
    ifn = IntervalFunction(every_operation())
    with pytest.raises(ValueError, match="expected shape"):
        ifn((np.zeros((2, 3)), np.zeros((2, 3))), (np.zeros((2, 3)), np.zeros((2, 3))))
    assert iv.point(1.0)[0] == 1.0
