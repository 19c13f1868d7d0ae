"""Branch and bound over q-cells: closed-form truth (planar_2link), structure, soundness."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from prove_support import loaded, pinocchio_eigs, planar_exact

from rctcert.prove import bnb
from rctcert.prove import intervals as iv
from rctcert.prove.bnb import (
    BUDGET,
    LAMBDA_MAX,
    LAMBDA_MIN,
    PROVEN,
    BranchAndBound,
    prove,
    search_box,
)
from rctcert.prove.cell import CellBounds

FLOAT_TOL = 1e-12  # relative: attained values are floating-point evaluations at points


@pytest.mark.parametrize("target", [0.05, 0.01, 0.001])
def test_planar_against_closed_form(target: float) -> None:
    _, mm, lo, hi = loaded("planar_2link")
    exact_min, exact_max = planar_exact(lo[1], hi[1])
    sup = prove(mm, lo, hi, LAMBDA_MAX, gap=target)
    inf = prove(mm, lo, hi, LAMBDA_MIN, gap=target)
    for p in (sup, inf):
        assert p.status == PROVEN and p.gap <= target and p.joints == (1,)
    assert exact_max <= sup.bound <= exact_max * (1 + target)
    assert sup.attained <= exact_max * (1 + FLOAT_TOL)
    assert exact_min * (1 - target) <= inf.bound <= exact_min
    assert inf.attained >= exact_min * (1 - FLOAT_TOL)


def test_planar_off_centre_box() -> None:
    """A box whose extremes are at an interior critical point (q2 = 0) and at an edge."""
    _, mm, _, _ = loaded("planar_2link")
    lo, hi = np.array([0.0, -0.3]), np.array([1.0, 1.7])
    exact_min, exact_max = planar_exact(-0.3, 1.7)
    sup = prove(mm, lo, hi, LAMBDA_MAX, gap=0.002)
    inf = prove(mm, lo, hi, LAMBDA_MIN, gap=0.002)
    assert exact_max <= sup.bound <= exact_max * 1.002
    assert exact_min * 0.998 <= inf.bound <= exact_min


def test_budget_is_still_a_proof() -> None:
    _, mm, lo, hi = loaded("planar_2link")
    exact_min, exact_max = planar_exact(lo[1], hi[1])
    p = prove(mm, lo, hi, LAMBDA_MIN, gap=1e-6, max_cells=40)
    assert p.status == BUDGET and p.cells >= 40 and p.gap > 1e-6
    assert p.bound <= exact_min
    assert p.history[-1][1] == p.bound and p.history[0][3] == 1


def test_a_search_in_slices_is_the_search_in_one_go() -> None:
    """The scheduler runs searches a batch at a time: the same partition, bit for bit."""
    _, mm, lo, hi = loaded("ur5")
    whole = prove(mm, lo, hi, LAMBDA_MAX, gap=1e-9, max_cells=800, batch=8)
    search = BranchAndBound(mm, lo, hi, LAMBDA_MAX, gap=1e-9, batch=8)
    slices = 0
    while search.open and search.cells < 800:
        search.run(batches=1)
        slices += 1
    sliced = search.result()
    assert slices > 40 and sliced.cells == whole.cells
    assert sliced.bound == whole.bound and sliced.attained == whole.attained
    assert [h[1:] for h in sliced.history] == [h[1:] for h in whole.history]
    for a, b in zip(sliced.leaves, whole.leaves, strict=True):
        assert np.array_equal(a, b)
    assert search.result().history == sliced.history  # asking again does not step


def test_structural_reduction_and_periods() -> None:
    """ur5's M does not depend on q1 (structurally; pinocchio agrees) and does on the rest."""
    robot, mm, lo, hi = loaded("ur5")
    assert mm.active == (1, 2, 3, 4, 5)
    rng = np.random.default_rng(15)
    data = robot.model.createData()
    for q in rng.uniform(lo, hi, (5, 6)):
        base = pin.crba(robot.model, data, q).copy()
        for j in range(6):
            moved = q.copy()
            moved[j] += 0.7
            change = np.abs(pin.crba(robot.model, data, moved) - base).max()
            assert (change > 1e-6) if j in mm.active else (change < 1e-12)
    # Half a turn: pinocchio's M repeats after π in the last joint only (its link's centre
    # of mass is on the axis), and the graph says so (structurally).
    for q in rng.uniform(lo, hi, (5, 6)):
        base = pin.crba(robot.model, data, q).copy()
        for j in mm.active:
            moved = q.copy()
            moved[j] += np.pi
            change = np.abs(pin.crba(robot.model, data, moved) - base).max()
            assert (change < 1e-12) if mm.half_turn[j] else (change > 1e-3)
    assert [j for j in mm.active if mm.half_turn[j]] == [5]
    box_lo, box_hi = search_box(mm, lo, hi, symmetries=False)
    whole = search_box(mm, lo, hi, half_turns=False, symmetries=False)
    flint = pytest.importorskip("flint")
    full = [j for j in mm.active  # the range covers a full turn, decided exactly
            if bool(flint.arb(float(hi[j])) - flint.arb(float(lo[j])) >= 2 * flint.arb.pi())]
    for k, j in enumerate(mm.active):
        if j in full:
            assert (whole[0][k], whole[1][k]) == (-iv.PI_HI, iv.PI_HI)
            half = (-iv.PI_HI / 2, iv.PI_HI / 2)
            assert (box_lo[k], box_hi[k]) == (half if mm.half_turn[j] else (-iv.PI_HI, iv.PI_HI))
            assert flint.arb(float(half[1])) - flint.arb(float(half[0])) >= flint.arb.pi()
        else:
            assert (box_lo[k], box_hi[k]) == (lo[j], hi[j]) == (whole[0][k], whole[1][k])
    assert full  # ur5's wrists turn ±2π
    _, planar, p_lo, p_hi = loaded("planar_2link")
    assert np.array_equal(search_box(planar, p_lo, p_hi, symmetries=False)[0], p_lo[[1]])
    # M depends on q2 through cos q2 alone, and the range is ±2.5: q2 ↦ −q2 halves it
    assert p_lo[1] == -p_hi[1]
    assert np.array_equal(search_box(planar, p_lo, p_hi), (np.array([0.0]), p_hi[[1]]))


def test_ur5_partial_proof_is_sound_and_leaves_cover() -> None:
    """A budget-limited proof on a ±0.4 rad box: 10⁴ pinocchio samples stay on the safe side,
    and the leaves tile the box (volumes add up, all inside)."""
    robot, mm, lo, hi = loaded("ur5")
    centre = np.array([0.0, -1.0, 1.2, -0.5, 1.0, 0.3])
    box_lo, box_hi = centre - 0.4, centre + 0.4
    rng = np.random.default_rng(16)
    qs = rng.uniform(box_lo, box_hi, (10_000, 6))
    ev = pinocchio_eigs(robot, qs)
    for quantity in (LAMBDA_MAX, LAMBDA_MIN):
        p = prove(mm, box_lo, box_hi, quantity, gap=0.01, max_cells=3000)
        if quantity == LAMBDA_MAX:
            assert ev[:, -1].max() <= p.bound and p.attained <= p.bound
        else:
            assert p.bound <= ev[:, 0].min() and p.bound <= p.attained
        leaf_lo, leaf_hi, bounds = p.leaves
        d_lo, d_hi = p.domain
        assert np.all((leaf_lo >= d_lo) & (leaf_hi <= d_hi))
        volume = np.prod(leaf_hi - leaf_lo, axis=1).sum()
        assert volume == pytest.approx(np.prod(d_hi - d_lo), rel=1e-12)
        assert (bounds.max() if quantity == LAMBDA_MAX else bounds.min()) == p.bound


def test_bad_quantity() -> None:
    _, mm, lo, hi = loaded("planar_2link")
    with pytest.raises(ValueError, match="lambda_max"):
        prove(mm, lo, hi, "norm")


def test_attained_point_is_inside_the_region() -> None:
    """With period reduction the witness is moved back into the given box and re-evaluated."""
    robot, mm, _, _ = loaded("ur5")
    lo = np.array([0.0, 0.5, -3.0, 0.0, 0.0, 0.0])
    hi = lo + np.array([1.0, 7.0, 6.3, 7.0, 6.5, 7.0])  # q2, q3 (and on) cover full turns
    p = prove(mm, lo, hi, LAMBDA_MAX, gap=0.5, max_cells=200)
    assert np.all((lo <= p.at) & (p.at <= hi))
    assert p.attained == pytest.approx(np.linalg.eigvalsh(robot.mass_matrix(p.at))[-1],
                                       rel=1e-12)
    assert p.attained <= p.bound


class _Misled:
    """sup of f(q) = 1 − q₀² − 0.1 q₁² over cells, with shares that always name q₁.

    The bound ``f(c) + 2 r₀ + 0.2 r₁`` is sound on [−1, 1]² (|∂f/∂q₀| ≤ 2, |∂f/∂q₁| ≤ 0.2),
    and loose in q₀ alone: a search that follows the shares never narrows it.
    """

    n = 2
    revolute = (False, False)
    active = (0, 1)
    half_turn = (False, False)
    symmetries = ()

    def __init__(self, probe: bool):
        self.probe = probe

    @staticmethod
    def f(q: np.ndarray) -> np.ndarray:
        return 1.0 - q[..., 0] ** 2 - 0.1 * q[..., 1] ** 2

    def __call__(self, centre: np.ndarray, radius: np.ndarray, *, lower: bool = True,
                 upper: bool = True) -> CellBounds:
        value = self.f(centre)
        bound = iv.up(iv.up(value + 2.0 * radius[:, 0]) + iv.up(0.2 * radius[:, 1]))
        size = len(centre)
        return CellBounds(lam_min=np.full(size, -np.inf), lam_max=bound,
                          centre_min=np.full(size, -np.inf), centre_max=value,
                          rho=np.full(size, np.inf), split=np.tile([0.0, 1.0], (size, 1)))

    def eigenvalues(self, q: np.ndarray) -> tuple[float, float]:
        return -np.inf, float(self.f(q))


@pytest.mark.parametrize("setting", [None, False, True])
def test_probing_the_widest_joint(setting: bool | None, monkeypatch: pytest.MonkeyPatch) -> None:
    """A family that asks for probing gets its loose joint split; the proof stays a proof.

    bnb.PROBE None: as the family says; False or True: for every family. Without probing
    the shares keep halving q₁ and the bound stays above 1 + 2 r₀ = 3; with it q₀ is
    halved where that removes the excess, and the search reaches its 5 % target.
    """
    monkeypatch.setattr(bnb, "PROBE", setting)
    lo, hi = np.array([-1.0, -1.0]), np.array([1.0, 1.0])
    runs = {probe: BranchAndBound(_Misled(probe), lo, hi, LAMBDA_MAX, gap=0.05, batch=4)
            for probe in (False, True)}
    for probe, run in runs.items():
        run.run(max_cells=2000)
        p = run.result()
        probing = probe if setting is None else setting
        assert run.probe is probing
        assert p.bound >= 1.0 >= p.attained  # the true sup is 1, at q = 0
        leaf_lo, leaf_hi, bounds = p.leaves
        assert np.all((leaf_lo >= lo) & (leaf_hi <= hi))
        assert np.prod(leaf_hi - leaf_lo, axis=1).sum() == pytest.approx(4.0, rel=1e-12)
        assert bounds.max() == p.bound
        splits = len(bounds) - 1  # each split adds one leaf; probes' children count too
        if probing:
            assert p.status == PROVEN and p.bound <= 1.05
            assert p.cells > 1 + 2 * splits
            assert (leaf_hi - leaf_lo)[:, 0].min() < 2.0
        else:
            assert p.status == BUDGET and p.bound >= 3.0
            assert p.cells == 1 + 2 * splits
            assert np.all(leaf_hi[:, 0] - leaf_lo[:, 0] == 2.0)
