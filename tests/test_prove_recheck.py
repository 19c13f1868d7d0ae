"""Re-checking a proof from its leaves: a fresh proof passes, every alteration fails."""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pytest
from prove_support import loaded

from rctcert.prove.bnb import LAMBDA_MAX, LAMBDA_MIN, Proof, as_family, prove
from rctcert.prove.recheck import recheck


@pytest.fixture(scope="module")
def ur5_proofs() -> tuple[Proof, Proof, np.ndarray, np.ndarray]:
    _, mm, _, _ = loaded("ur5")
    centre = np.array([0.0, -1.0, 1.2, -0.5, 1.0, 0.3])
    lo, hi = centre - 0.6, centre + 0.6  # wide enough for dozens of leaves at 1 %
    sup = prove(mm, lo, hi, LAMBDA_MAX, gap=0.01, max_cells=1500)
    inf = prove(mm, lo, hi, LAMBDA_MIN, gap=0.01, max_cells=1500)
    return sup, inf, lo, hi


def test_fresh_proofs_pass(ur5_proofs) -> None:
    _, mm, _, _ = loaded("ur5")
    sup, inf, lo, hi = ur5_proofs
    for p in (sup, inf):
        r = recheck(mm, p, lo, hi)
        assert r.ok, r.problems
        assert r.leaves == len(p.leaves[0]) > 30
        assert r.bound == p.bound  # same leaves, same deterministic bound
    _, planar, p_lo, p_hi = loaded("planar_2link")
    p = prove(planar, p_lo, p_hi, LAMBDA_MIN, gap=0.001)
    assert recheck(planar, p, p_lo, p_hi).ok


def altered_leaves(p: Proof, lo: np.ndarray, hi: np.ndarray) -> Proof:
    return dataclasses.replace(p, leaves=(lo, hi, p.leaves[2][: len(lo)]))


def test_alterations_fail(ur5_proofs) -> None:
    _, mm, _, _ = loaded("ur5")
    sup, inf, lo, hi = ur5_proofs
    leaf_lo, leaf_hi, _ = sup.leaves
    k = int(np.argmax(sup.leaves[2]))  # the leaf that sets the bound
    cases = {
        "bound": dataclasses.replace(sup, bound=sup.bound * 0.999),
        "inf bound": dataclasses.replace(inf, bound=inf.bound * 1.001),
        "leaf removed": altered_leaves(sup, np.delete(leaf_lo, 7, 0), np.delete(leaf_hi, 7, 0)),
        "leaf duplicated": altered_leaves(sup, np.vstack([leaf_lo, leaf_lo[7:8]]),
                                          np.vstack([leaf_hi, leaf_hi[7:8]])),
        "leaf shrunk": altered_leaves(sup, leaf_lo, np.where(
            np.arange(len(leaf_hi))[:, None] == 7, leaf_hi - 1e-9, leaf_hi)),
        "worst leaf removed": altered_leaves(sup, np.delete(leaf_lo, k, 0),
                                             np.delete(leaf_hi, k, 0)),
        "domain": dataclasses.replace(sup, domain=(sup.domain[0] + 0.01, sup.domain[1])),
        "joints": dataclasses.replace(sup, joints=(1, 2, 3, 4)),
    }
    for what, p in cases.items():
        r = recheck(mm, p, lo, hi)
        assert not r.ok, what
        assert r.problems, what
    # the region is part of the claim: a proof over a smaller box does not cover a larger
    assert not recheck(mm, sup, lo - 0.1, hi).ok
    messages = " ".join(recheck(mm, cases["leaf removed"], lo, hi).problems)
    assert "do not tile" in messages
    assert "beyond the proven" in " ".join(recheck(mm, cases["bound"], lo, hi).problems)


def test_inherited_bounds_are_rechecked_through_their_witness() -> None:
    """Over ur5's whole box, wide children are often looser than their parent and keep the
    parent's bound: the recheck evaluates the parent, and a leaf cannot swap it away."""
    _, model, lo, hi = loaded("ur5")
    mm = as_family(model)
    mm.__dict__["symmetries"] = ()  # the whole box (the symmetric domain's cells are smaller)
    p = prove(mm, lo, hi, LAMBDA_MAX, gap=1e-3, max_cells=700, batch=32)
    leaf_lo, leaf_hi, bound = p.leaves
    assert p.witnesses is not None
    w_lo, w_hi = p.witnesses
    inherited = np.flatnonzero(np.any(w_lo != leaf_lo, axis=1) | np.any(w_hi != leaf_hi, axis=1))
    assert len(inherited) > 10
    assert np.all(w_lo <= leaf_lo) and np.all(leaf_hi <= w_hi)
    r = recheck(mm, p, lo, hi)
    assert r.ok, r.problems
    assert np.allclose(r.fresh, bound, rtol=1e-12, atol=0)
    bounds = np.array([b for _, b, _, _ in p.history])
    assert np.all(np.diff(bounds) <= 0)  # inherited: the bound never rises
    own = recheck(mm, dataclasses.replace(p, witnesses=None), lo, hi)  # every leaf alone
    assert not own.ok and own.bound > p.bound
    k = int(inherited[0])
    shrunk = w_hi.copy()
    shrunk[k] = leaf_hi[k] - 1e-6 * (leaf_hi[k] - leaf_lo[k])
    bad = recheck(mm, dataclasses.replace(p, witnesses=(w_lo, shrunk)), lo, hi)
    assert not bad.ok and f"leaf {k}: its witness cell" in " ".join(bad.problems)


def test_a_proof_over_a_whole_turn_of_a_half_turn_joint_still_passes() -> None:
    """ur5's M is π-periodic in q6: the search covers half a turn of it. A proof over the
    whole turn (as written before that reduction) passes too; the half box with the
    leaves of the whole one, or the whole box with the leaves of the half, does not."""
    from rctcert.prove.model import mass_model

    robot, mm, lo, hi = loaded("ur5")
    reduced = prove(mm, lo, hi, LAMBDA_MAX, gap=1e-3, max_cells=300, batch=32)
    assert reduced.symmetry and reduced.defect > 0  # ur5's symmetries (test_prove_symmetry)
    plain = as_family(mass_model(robot.model))
    plain.__dict__["symmetries"] = ()  # a family that does not know them
    half = prove(plain, lo, hi, LAMBDA_MAX, gap=1e-3, max_cells=300, batch=32)
    assert half.domain[1][-1] < 1.6  # q6 over half a turn
    assert not half.symmetry and half.defect == 0
    old = mass_model(robot.model)
    old.__dict__["half_turn"] = (False,) * old.n  # nor the half turn
    old_family = as_family(old)
    old_family.__dict__["symmetries"] = ()
    whole = prove(old_family, lo, hi, LAMBDA_MAX, gap=1e-3, max_cells=300, batch=32)
    assert whole.domain[1][-1] > 3.1
    for p in (reduced, half, whole):
        r = recheck(mm, p, lo, hi)
        assert r.ok, r.problems
    for a, b in itertools.permutations((reduced, half, whole), 2):
        assert not recheck(mm, dataclasses.replace(a, domain=b.domain), lo, hi).ok
    # the symmetries' defect is part of the bound: a proof that drops it fails
    dropped = dataclasses.replace(reduced, bound=float(reduced.leaves[2].max()))
    problems = recheck(mm, dropped, lo, hi).problems
    assert any("defect" in m for m in problems), problems
