"""Per-cell eigenvalue bounds of M: closed form (planar_2link) and pinocchio samples (ur5).

Each soundness test runs both bounds of :class:`CellBounder`: trigonometric lifting (the
default where the graph allows it, :mod:`rctcert.prove.lift`) and the Taylor form.
"""

from __future__ import annotations

import math

import closed_form as cf
import numpy as np
import pytest
from prove_support import loaded, pinocchio_eigs, planar_exact

from rctcert.prove.cell import CellBounder

rng = np.random.default_rng(14)


@pytest.mark.parametrize("lift", [True, False], ids=["lift", "taylor"])
@pytest.mark.parametrize("radius", [0.01, 0.05, 0.2, 0.5])
def test_planar_bounds_against_closed_form(radius: float, lift: bool) -> None:
    _, mm, lo, hi = loaded("planar_2link")
    bounder = CellBounder(mm, lift=lift)
    assert bounder.active.tolist() == [1]
    centres = np.concatenate([rng.uniform(lo[1] + radius, hi[1] - radius, 60),
                              [0.0, math.pi - radius / 3, -math.pi + radius / 2, 1e-9]])
    centres = centres[(centres - radius >= lo[1]) & (centres + radius <= hi[1])]
    b = bounder(centres[:, None], np.full((len(centres), 1), radius))
    for k, c in enumerate(centres):
        exact_min, exact_max = planar_exact(c - radius, c + radius)
        assert b.lam_min[k] <= exact_min and exact_max <= b.lam_max[k]
        dense = np.linalg.eigvalsh(cf.robot(np.column_stack(
            [np.zeros(2001), np.linspace(c - radius, c + radius, 2001)])).M)
        assert b.lam_min[k] <= dense[:, 0].min() and dense[:, -1].max() <= b.lam_max[k]
        # tightness (measured: λ_min within 0.9 %, λ_max within 0.1 % of exact at 0.05 rad)
        if radius <= 0.05:
            assert b.lam_min[k] >= exact_min - 0.05 * exact_min
            assert b.lam_max[k] <= exact_max + 0.05 * exact_max


@pytest.mark.parametrize("lift", [True, False], ids=["lift", "taylor"])
@pytest.mark.parametrize("name,radius", [("ur5", 0.05), ("ur5", 0.2), ("ur5", 0.5),
                                         ("panda", 0.03), ("panda", 0.3)])
def test_cell_bounds_contain_pinocchio_samples(name: str, radius: float, lift: bool) -> None:
    """10⁵ configurations (100 cells x 1000, corners included) evaluated by pinocchio."""
    robot, mm, lo, hi = loaded(name)
    bounder = CellBounder(mm, lift=lift)
    act = bounder.active
    n_cells, per_cell = 100, 1000
    centres = rng.uniform(lo[act] + radius, hi[act] - radius, (n_cells, len(act)))
    b = bounder(centres, np.full_like(centres, radius))
    signs = np.array(np.meshgrid(*[[-1.0, 1.0]] * len(act))).reshape(len(act), -1).T
    for k in range(n_cells):
        qs = rng.uniform(lo, hi, (per_cell, robot.dof))  # inactive joints anywhere
        qs[:, act] = centres[k] + rng.uniform(-radius, radius, (per_cell, len(act)))
        qs[: len(signs), act] = centres[k] + radius * signs
        ev = pinocchio_eigs(robot, qs)
        assert b.lam_min[k] <= ev[:, 0].min(), (name, k)
        assert ev[:, -1].max() <= b.lam_max[k], (name, k)


@pytest.mark.parametrize("lift,table", [
    (False, ((0.1, 0.98, 1.08), (0.05, 0.99, 1.03), (0.01, 0.999, 1.01))),
    (True, ((0.4, 0.94, 1.25), (0.2, 0.98, 1.11), (0.1, 0.99, 1.05), (0.01, 0.999, 1.01))),
], ids=["taylor", "lift"])
def test_ur5_certified_fraction_regression(lift: bool, table: tuple) -> None:
    """proof.md's table: fraction of the centre's λ_min certified over the cell.

    Measured, Taylor form (200 cells): λ_min median 0.990 at 0.1 rad, 0.996 at 0.05,
    0.9993 at 0.01 (the isotropic energy-norm form: 0.93, 0.985, 0.999; the prototype
    0.948 at 0.05 and 0.9987 at 0.01), −150 at 0.4; λ_max median 1.06, 1.025, 1.004 of
    the centre's. Lifted: λ_min 0.960 at 0.4 rad, 0.986 at 0.2, 0.993 at 0.1, 0.9993 at
    0.01; λ_max 1.22, 1.094, 1.045, 1.0045 (these include M's true variation over the
    cell, which the centre does not see).
    """
    _, mm, lo, hi = loaded("ur5")
    bounder = CellBounder(mm, lift=lift)
    act = bounder.active
    for radius, floor, ceiling in table:
        centres = rng.uniform(lo[act] + radius, hi[act] - radius, (200, len(act)))
        b = bounder(centres, np.full_like(centres, radius))
        assert np.median(b.lam_min / b.centre_min) >= floor
        assert np.median(b.lam_max / b.centre_max) <= ceiling


@pytest.mark.parametrize("name,radius", [("ur5", 0.1), ("panda", 0.05), ("planar_2link", 0.4)])
def test_remainder_encloses_taylor_error(name: str, radius: float) -> None:
    """M(q) − M(c) − Σ δ_k ∂_k M(c) lies in E_mid ± E_rad at random points of each cell.

    M(c) and ∂M(c) from CasADi in floating point: their rounding (~1e-15 ‖M‖) is the
    tolerance, far below the remainders tested (~1e-4 to 1e-1 ‖M‖).
    """
    import casadi as ca

    robot, mm, lo, hi = loaded(name)
    bounder = CellBounder(mm)
    act = bounder.active
    fns = mm.taylor_functions()
    centres = rng.uniform(lo[act] + radius, hi[act] - radius, (20, len(act)))
    radii = np.full_like(centres, radius)
    e_mid, e_rad, _ = bounder.remainder(centres - radius, centres + radius, radii)
    n, iu = mm.n, np.triu_indices(mm.n)
    for k, c in enumerate(centres):
        q0 = np.zeros(n)
        q0[act] = c
        m0, grad = (np.asarray(v.full()) for v in fns["value"](q0))
        deltas = rng.uniform(-radius, radius, (300, len(act)))
        qs = np.tile(q0, (300, 1))
        qs[:, act] += deltas
        vals = np.asarray(ca.Function("u", [mm.q], [mm.upper()]).map(300)(qs.T).full()).T
        err = vals - m0[:, 0] - deltas @ grad.T
        tol = 1e-13 * np.abs(m0).max()
        assert np.all(np.abs(err - e_mid[k][iu]) <= e_rad[k][iu] + tol), (name, k)
