"""The compiled interval VM (rctcert/native/intervals.c) against the numpy interpreter.

Bit for bit on every operation and on random expressions over awkward boxes (zeros of
both signs, subnormal, huge and infinite ends, ends around k·π/2), and on the proof's real
graphs (ur5 and panda: M, its Hessian, the velocity terms and the w vectors) on random
cells. sin/cos end values come from the C libm, the numpy path's from numpy: where those
agree (glibc, both call it) the enclosures are bit-equal; everywhere the VM's enclosures
must contain the sampled true values and have the numpy path's widths to 1e-12.
"""

from __future__ import annotations

import functools
import math
import pickle
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from rctcert.native import interval_vm
from rctcert.prove import intervals as iv
from rctcert.prove.interpreter import IntervalFunction

pytestmark = pytest.mark.skipif(not interval_vm.available(), reason="no C compiler")

rng = np.random.default_rng(2026)


@functools.cache
def libm_is_numpys() -> bool:
    """Whether the C libm's sin/cos give numpy's bits (then trig enclosures are bit-equal)."""
    x = np.concatenate([rng.uniform(-10, 10, 100_000), rng.uniform(-2.0**20, 2.0**20, 10_000),
                        np.arange(-64, 65) * (math.pi / 2)])
    s, c = interval_vm.sincos(x)
    return bool(np.array_equal(s, np.sin(x)) and np.array_equal(c, np.cos(x)))


def same_bits(x: np.ndarray, y: np.ndarray) -> bool:
    """Equal as bit patterns (so 0.0 ≠ -0.0), any NaN equal to any NaN."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    nan = np.isnan(x)
    return bool(x.shape == y.shape and np.array_equal(nan, np.isnan(y))
                and np.array_equal(x.view(np.int64)[~nan], y.view(np.int64)[~nan]))


def awkward_ends(n: int) -> np.ndarray:
    """Floats from everywhere: signed zeros, subnormals, tiny, huge, ±inf, near k·π/2."""
    tiny = np.finfo(float).tiny
    special = np.array([0.0, -0.0, 5e-324, -5e-324, 1e-310, -1e-310, tiny, -tiny, 1e-300,
                        1.0, -1.0, 2.0, 0.5, 1e300, -1e300, np.finfo(float).max,
                        -np.finfo(float).max, np.inf, -np.inf, 2.0**20, -(2.0**20), 6.25])
    half_pi = np.arange(-8, 9) * (math.pi / 2)
    near = np.concatenate([half_pi, np.nextafter(half_pi, np.inf), np.nextafter(half_pi, -np.inf),
                           half_pi + 1e-12, half_pi - 1e-9])
    pool = np.concatenate([special, near])
    kind = rng.integers(0, 4, n)
    with np.errstate(over="ignore"):
        return np.where(kind == 0, rng.choice(pool, n),
                        np.where(kind == 1, rng.normal(size=n) * 10.0 ** rng.uniform(-320, 308, n),
                                 np.where(kind == 2, rng.uniform(-8, 8, n), rng.normal(size=n))))


def awkward_boxes(n: int, dim: int) -> iv.Pair:
    a, b = awkward_ends(n * dim).reshape(n, dim), awkward_ends(n * dim).reshape(n, dim)
    small = rng.random((n, dim)) < 0.3  # also narrow boxes around the first end
    with np.errstate(over="ignore", invalid="ignore"):
        b = np.where(small, a + rng.uniform(0, 1e-3, (n, dim)) * np.abs(a), b)
    b = np.where(np.isnan(b), a, b)
    return np.minimum(a, b), np.maximum(a, b)


def both(fn: ca.Function, *boxes: iv.Pair) -> tuple[list[iv.Pair], list[iv.Pair]]:
    with np.errstate(all="ignore"):
        ref = IntervalFunction(fn, backend="numpy")(*boxes)
    return ref, IntervalFunction(fn, backend="c")(*boxes)


def assert_same_bits(ref: list[iv.Pair], got: list[iv.Pair]) -> None:
    for (rl, rh), (gl, gh) in zip(ref, got, strict=True):
        assert same_bits(rl, gl) and same_bits(rh, gh)


def opcodes(fn: ca.Function) -> set[int]:
    return {fn.instruction_id(k) for k in range(fn.n_instructions())}


X = ca.SX.sym("x")
Y = ca.SX.sym("y")
UNARY = {
    "neg": (-X, ca.OP_NEG), "sq": (X * X, ca.OP_SQ), "pow2": (X**2, ca.OP_SQ),
    "twice": (2 * X, ca.OP_TWICE), "sin": (ca.sin(X), ca.OP_SIN), "cos": (ca.cos(X), ca.OP_COS),
    "sqrt": (ca.sqrt(X), ca.OP_SQRT), "inv": (1 / X, ca.OP_INV), "fabs": (ca.fabs(X), ca.OP_FABS),
    "scale_pos": (2.5 * X, ca.OP_MUL), "scale_neg": (-0.3 * X, ca.OP_MUL),
    "shift": (X + 0.7, ca.OP_ADD),
    "shift_sub": (X - 1e-3, ca.OP_SUB), "const_minus": (7.0 - X, ca.OP_SUB),
}
BINARY = {
    "add": (X + Y, ca.OP_ADD), "sub": (X - Y, ca.OP_SUB), "mul": (X * Y, ca.OP_MUL),
    "div": (X / Y, ca.OP_DIV), "fmin": (ca.fmin(X, Y), ca.OP_FMIN),
    "fmax": (ca.fmax(X, Y), ca.OP_FMAX),
}


@pytest.mark.parametrize("name", sorted(UNARY))
def test_unary_operations_bit_equal(name: str) -> None:
    expr, op = UNARY[name]
    fn = ca.Function(name, [X], [expr])
    assert op in opcodes(fn)
    boxes = awkward_boxes(20_000, 1)
    ref, got = both(fn, boxes)
    if name in ("sin", "cos") and not libm_is_numpys():
        pytest.skip("this libm's sin/cos differ from numpy's (containment: test below)")
    assert_same_bits(ref, got)


@pytest.mark.parametrize("name", sorted(BINARY))
def test_binary_operations_bit_equal(name: str) -> None:
    expr, op = BINARY[name]
    fn = ca.Function(name, [ca.vertcat(X, Y)], [expr])
    assert op in opcodes(fn)
    assert_same_bits(*both(fn, awkward_boxes(20_000, 2)))


SPECIAL = np.array([-np.inf, -np.finfo(float).max, -1e300, -7.0, -math.pi / 2, -1.0, -0.5,
                    -1e-300, -np.finfo(float).tiny, -1e-310, -5e-324, -0.0, 0.0, 5e-324, 1e-310,
                    np.finfo(float).tiny, 1e-300, 0.5, 1.0, math.pi / 2, math.pi, 7.0, 1e300,
                    np.finfo(float).max, np.inf])


def special_grid_boxes() -> iv.Pair:
    """Every box [a, b] with a ≤ b from SPECIAL (degenerate ones and both zeros included)."""
    a, b = np.meshgrid(SPECIAL, SPECIAL, indexing="ij")
    keep = a <= b
    return a[keep], b[keep]


@pytest.mark.parametrize("name", sorted(UNARY) + sorted(BINARY))
def test_every_operation_on_the_grid_of_special_values(name: str) -> None:
    """All boxes from signed zeros, subnormals, huge and infinite ends (pairs of them for the
    binary operations): numpy's min/max order on -0.0 vs 0.0 and on NaN, inf − inf, 0·inf."""
    lo, hi = special_grid_boxes()
    if name in UNARY:
        fn = ca.Function(name, [X], [UNARY[name][0]])
        boxes = (lo[:, None], hi[:, None])
    else:
        fn = ca.Function(name, [ca.vertcat(X, Y)], [BINARY[name][0]])
        i, j = (g.ravel() for g in np.meshgrid(np.arange(lo.size), np.arange(lo.size)))
        boxes = (np.stack([lo[i], lo[j]], axis=1), np.stack([hi[i], hi[j]], axis=1))
    ref, got = both(fn, boxes)
    if name in ("sin", "cos") and not libm_is_numpys():
        pytest.skip("this libm's sin/cos differ from numpy's")
    assert_same_bits(ref, got)


@pytest.mark.parametrize("name", ["sin", "cos"])
def test_trig_contains_arb_and_matches_widths(name: str) -> None:
    """Whatever the libm: the VM's sin/cos enclose arb's exact range ends, as wide as numpy's."""
    flint = pytest.importorskip("flint")
    fn = ca.Function(name, [X], [UNARY[name][0]])
    c = np.concatenate([rng.uniform(-20, 20, 1500), np.arange(-12, 13) * (math.pi / 2)])
    r = np.concatenate([10.0 ** rng.uniform(-15, 0, 1500), np.full(25, 1e-9)])
    lo, hi = c - r, c + r
    ref, got = both(fn, (lo[:, None], hi[:, None]))
    (glo, ghi), (rlo, rhi) = got[0], ref[0]
    f = flint.arb.sin if name == "sin" else flint.arb.cos
    prec, flint.ctx.prec = flint.ctx.prec, 200  # balls far narrower than an ulp
    try:
        for k in range(len(lo)):
            for x in (lo[k], hi[k]):
                y = f(flint.arb(float(x)))
                assert bool(flint.arb(float(glo[k, 0])) <= y), (x, glo[k, 0])
                assert bool(y <= flint.arb(float(ghi[k, 0]))), (x, ghi[k, 0])
    finally:
        flint.ctx.prec = prec
    np.testing.assert_allclose(ghi - glo, rhi - rlo, rtol=1e-12, atol=1e-300)


def random_expression(seed: int, with_trig: bool) -> ca.Function:
    """A random straight-line program over 3 inputs using every operation, reusing nodes."""
    r = np.random.default_rng(seed)
    x = ca.SX.sym("x", 3)
    nodes = [x[0], x[1], x[2], ca.SX(1.5), ca.SX(-0.25)]
    unary = [lambda a: -a, lambda a: a * a, lambda a: 2 * a, ca.sqrt, lambda a: 1 / a,
             ca.fabs, lambda a: 0.75 * a, lambda a: a + 3.0, lambda a: a - 0.5,
             lambda a: -1.25 * a]
    if with_trig:
        unary += [ca.sin, ca.cos]
    binary = [lambda a, b: a + b, lambda a, b: a - b, lambda a, b: a * b,
              lambda a, b: a / b, ca.fmin, ca.fmax]
    for _ in range(120):
        if r.random() < 0.45:
            nodes.append(unary[r.integers(len(unary))](nodes[r.integers(len(nodes))]))
        else:
            a, b = nodes[r.integers(len(nodes))], nodes[r.integers(len(nodes))]
            nodes.append(binary[r.integers(len(binary))](a, b))
    outs = ca.vertcat(*[nodes[i] for i in r.choice(len(nodes), 12, replace=False)])
    return ca.Function(f"rand{seed}", [x], [outs, ca.vertcat(nodes[-1], x[0])])


@pytest.mark.parametrize("seed", range(12))
def test_random_expressions_bit_equal(seed: int) -> None:
    fn = random_expression(seed, with_trig=False)
    assert_same_bits(*both(fn, awkward_boxes(2_000, 3)))
    c = rng.uniform(-3, 3, (2_000, 3))
    r = rng.uniform(0, 0.5, (2_000, 3))
    assert_same_bits(*both(fn, (c - r, c + r)))


@pytest.mark.parametrize("seed", range(12, 20))
def test_random_expressions_with_trig(seed: int) -> None:
    fn = random_expression(seed, with_trig=True)
    ref, got = both(fn, awkward_boxes(2_000, 3))
    if libm_is_numpys():
        assert_same_bits(ref, got)
    c = rng.uniform(-3, 3, (500, 3))
    r = rng.uniform(0, 0.3, (500, 3))
    ref, got = both(fn, (c - r, c + r))
    if libm_is_numpys():
        assert_same_bits(ref, got)
    assert_contains_samples(fn, c - r, c + r, got)
    assert_close_widths(ref, got)


def assert_contains_samples(fn: ca.Function, lo: np.ndarray, hi: np.ndarray,
                            got: list[iv.Pair], n_points: int = 8) -> None:
    """casadi's float values at random points of each box lie in the VM's enclosures.

    A NaN end (inf − inf, 0·inf, sqrt of a negative box: the numpy path's too) or a NaN
    value is not checked.
    """
    batch = fn.map(lo.shape[0])
    for k in range(n_points):
        t = rng.random(lo.shape) if k > 1 else np.full(lo.shape, float(k))
        x = np.clip(lo + t * (hi - lo), lo, hi)  # lo + (hi − lo) may round above hi
        res = batch(x.T)
        res = res if isinstance(res, (list, tuple)) else [res]
        for i, ((glo, ghi), val) in enumerate(zip(got, res, strict=True)):
            if glo.shape[1] == 0:
                continue
            v = np.asarray(val.full()).reshape(fn.size1_out(i), fn.size2_out(i), -1, order="F")
            v = v.transpose(2, 1, 0).reshape(lo.shape[0], -1)
            # NaN (an end of inf − inf, 0·inf, or sqrt of a negative box) claims nothing
            ok = ~(glo > v) & ~(v > ghi)
            bad = np.argwhere(~ok)[:1]
            assert np.all(ok), (fn.name(), i, bad, [(x[k], v[k, j], glo[k, j], ghi[k, j])
                                                   for k, j in bad])


def assert_close_widths(ref: list[iv.Pair], got: list[iv.Pair]) -> None:
    for (rl, rh), (gl, gh) in zip(ref, got, strict=True):
        with np.errstate(invalid="ignore"):
            rw, gw = rh - rl, gh - gl
        finite = np.isfinite(rw) & np.isfinite(gw)
        assert same_bits(np.isfinite(rw), np.isfinite(gw))
        np.testing.assert_allclose(gw[finite], rw[finite], rtol=1e-12, atol=1e-300)


def proof_graphs(robot: str) -> list[IntervalFunction]:
    """Every interval function of the robot's proof families (M, Hessians, velocity, w)."""
    from rctcert.problem import resolve
    from rctcert.prove.families import build_family
    from rctcert.prove.proofset import plan
    from rctcert.prove.targets import Models
    from rctcert.spec import load_spec

    problem = resolve(load_spec(Path(f"specs/{robot}.toml")))
    found: dict[str, IntervalFunction] = {}
    seen: set[int] = set()

    def walk(obj: object) -> None:
        if id(obj) in seen:
            return
        seen.add(id(obj))
        if isinstance(obj, IntervalFunction):
            found.setdefault(obj.function.serialize(), obj)
        elif isinstance(obj, (list, tuple)):
            for x in obj:
                walk(x)
        elif isinstance(obj, dict):
            for x in obj.values():
                walk(x)
        elif hasattr(obj, "__dict__") and type(obj).__module__.startswith("rctcert"):
            for x in vars(obj).values():
                walk(x)

    families = [build_family(t.specs) for t in plan(Models(problem)).values()]  # alive: ids
    for family in families:
        walk(family)
    return list(found.values())


def single_input(fn: ca.Function) -> IntervalFunction:
    """``fn`` with its inputs stacked into one (the lifted M takes features and q)."""
    if fn.n_in() == 1:
        return IntervalFunction(fn)
    syms = [ca.SX.sym(f"x{i}", fn.nnz_in(i)) for i in range(fn.n_in())]
    outs = fn(*syms)
    outs = list(outs) if isinstance(outs, (list, tuple)) else [outs]
    return IntervalFunction(ca.Function(fn.name(), [ca.vertcat(*syms)], outs))


@pytest.mark.parametrize("robot", ["ur5", "panda"])
def test_proof_graphs_on_random_cells(robot: str, repo_root: Path,
                                      monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(repo_root)
    graphs = [single_input(g.function) for g in proof_graphs(robot)]
    names = {g.function.name() for g in graphs}
    assert {"rct_crba_value", "rct_crba_hessian", "rct_vec", "rct_crba_lifted"} <= names
    for g in graphs:
        [n] = g.in_nnz
        c = rng.uniform(-math.pi, math.pi, (64, n))
        r = rng.choice([1e-9, 1e-3, 0.05, 0.4], (64, 1)) * rng.random((64, n))
        lo, hi = c - r, c + r
        ref, got = both(g.function, (lo, hi))
        pts_ref, pts_got = (IntervalFunction(g.function, backend=b).points(c)
                            for b in ("numpy", "c"))
        if libm_is_numpys():
            assert_same_bits(ref, got)
            assert_same_bits(pts_ref, pts_got)
        assert_close_widths(ref, got)
        assert_contains_samples(g.function, lo, hi, got, n_points=4)


def test_baseline_build_without_the_avx2_clone(monkeypatch: pytest.MonkeyPatch) -> None:
    """The plain (SSE2 / RCT_PORTABLE) routine, which the CPU here may not pick: the same bits."""
    from rctcert.native.build import shared_library

    lib = shared_library(interval_vm._SOURCE, "rct_intervals_portable",
                         (*interval_vm.FLAGS, "-DRCT_PORTABLE"))
    assert lib is not None
    cases = [(random_expression(s, with_trig=True), awkward_boxes(500, 3)) for s in (1, 14)]
    lo, hi = special_grid_boxes()
    i, j = (g.ravel() for g in np.meshgrid(np.arange(lo.size), np.arange(lo.size)))
    for name in UNARY:
        cases.append((ca.Function(name, [X], [UNARY[name][0]]), (lo[:, None], hi[:, None])))
    for name in BINARY:
        cases.append((ca.Function(name, [ca.vertcat(X, Y)], [BINARY[name][0]]),
                      (np.stack([lo[i], lo[j]], axis=1), np.stack([hi[i], hi[j]], axis=1))))
    refs = [IntervalFunction(fn, backend="c")(box) for fn, box in cases]
    monkeypatch.setattr(interval_vm.library, "lib", interval_vm.declare(lib))
    for (fn, box), ref in zip(cases, refs, strict=True):
        assert_same_bits(ref, IntervalFunction(fn, backend="c")(box))


@pytest.mark.parametrize("pad", [0, 3, 64])
def test_work_row_padding_changes_no_bit(pad: int, monkeypatch: pytest.MonkeyPatch) -> None:
    fn = random_expression(13, with_trig=True)
    box = awkward_boxes(256, 3)
    ref = IntervalFunction(fn, backend="c")(box)
    monkeypatch.setattr(interval_vm, "ROW_PAD", pad)
    assert_same_bits(ref, IntervalFunction(fn, backend="c")(box))


def test_threads_share_no_work_rows() -> None:
    """Each thread has its own scratch rows: concurrent calls give the sequential bits."""
    from concurrent.futures import ThreadPoolExecutor

    fns = [IntervalFunction(random_expression(s, with_trig=True), backend="c") for s in (2, 3)]
    boxes = [awkward_boxes(256, 3) for _ in range(8)]
    ref = [fns[k % 2](b) for k, b in enumerate(boxes)]
    with ThreadPoolExecutor(4) as pool:
        got = list(pool.map(lambda kb: fns[kb[0] % 2](kb[1]), enumerate(boxes)))
    for r, g in zip(ref, got, strict=True):
        assert_same_bits(r, g)


def test_unwritten_slots_read_as_zero() -> None:
    """A program reading a slot before writing it (CasADi's never do) gets numpy's 0 there."""
    from rctcert.prove import interpreter as ip

    assert ip.IntervalFunction._reads_before_writes([(ip._UN, 1, iv.neg, 0)])
    assert not ip.IntervalFunction._reads_before_writes(
        [(ip._CONST, 0, 1.0), (ip._UN, 1, iv.neg, 0), (ip._OUTPUT, 0, 0, 1)])
    wlo, whi = interval_vm.work_rows(3, 5)
    wlo.fill(7.0)
    wlo, whi = interval_vm.work_rows(3, 5, zero=True)
    assert not wlo.any() and not whi.any()


def test_backend_selection(monkeypatch: pytest.MonkeyPatch) -> None:
    fn = random_expression(0, with_trig=True)
    box = awkward_boxes(50, 3)
    with pytest.raises(ValueError, match="backend"):
        IntervalFunction(fn, backend="fortran")  # type: ignore[arg-type]
    assert interval_vm.select("auto") and interval_vm.select("c")
    monkeypatch.setenv(interval_vm.ENV, "numpy")
    assert not interval_vm.select("auto") and interval_vm.select("c")
    monkeypatch.delenv(interval_vm.ENV)
    monkeypatch.setenv("RCTCERT_NO_COMPILE", "1")
    assert not interval_vm.select("auto")
    with pytest.raises(RuntimeError, match="unavailable"):
        interval_vm.select("c")
    with np.errstate(all="ignore"):
        without = IntervalFunction(fn)(box)  # auto: numpy, same values
    monkeypatch.delenv("RCTCERT_NO_COMPILE")
    assert_same_bits(without, IntervalFunction(fn)(box))


def test_pickles_and_runs_after_unpickling() -> None:
    fn = random_expression(3, with_trig=True)
    box = awkward_boxes(100, 3)
    ifn = IntervalFunction(fn)
    copy = pickle.loads(pickle.dumps(ifn))
    assert copy.backend == "auto"
    assert_same_bits(ifn(box), copy(box))


def test_empty_batch_and_input_layouts() -> None:
    fn = random_expression(5, with_trig=True)
    ifn = IntervalFunction(fn, backend="c")
    outs = ifn((np.zeros((0, 3)), np.zeros((0, 3))))
    assert [lo.shape for lo, _ in outs] == [(0, 12), (0, 2)]
    lo, hi = awkward_boxes(30, 3)
    a = ifn((np.asfortranarray(lo), hi[:, :]))  # any memory layout in
    assert_same_bits(a, ifn((lo.copy(), hi.copy())))


def test_libm_sin_cos_source_is_the_vms() -> None:
    """sincos is the VM's own sin/cos: a one-instruction function's point enclosure is the
    widened sincos value (what test_prove_intervals measures against arb)."""
    x = rng.uniform(-5, 5, 200)
    s, _ = interval_vm.sincos(x)
    lo, hi = IntervalFunction(ca.Function("s", [X], [ca.sin(X)]), backend="c").points(x[:, None])[0]
    wlo, whi = iv._widen_trig(s)
    assert same_bits(np.maximum(wlo, -1.0), lo[:, 0]) and same_bits(np.minimum(whi, 1.0), hi[:, 0])
