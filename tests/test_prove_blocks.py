"""Proofs of a tree robot block by block (rctcert.prove.blocks) against independent references.

The robot is test_blocks.py's: a fixed base carrying a heavy and a light two-joint branch,
with mass uncertainty and a payload on the light branch. The references:

* the partition read from the graphs against the one read from the URDF's tree
  (:func:`rctcert.bounds.blocks.independent_blocks`, pinocchio's parents);
* the block searches against the whole-robot search of the same quantity (the same sup
  or inf, found in 4-D instead of 2 × 2-D): each one's attained value is below the
  other's bound;
* the proven constants against the sampled engine's exact per-configuration values
  (pinocchio, every vertex enumerated) at random configurations: never beyond;
* ``verify --proof``: a fresh artefact passes, an altered block leaf or block fails.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from test_blocks import SPEC, TREE, tree_problem

from rctcert.bounds.blocks import independent_blocks
from rctcert.bounds.engine import BoundEngine
from rctcert.dynamics.symbolic import Basis
from rctcert.problem import resolve
from rctcert.prove.artefact import recheck
from rctcert.prove.blocks import Blocks, partition, restrict, signless
from rctcert.prove.bnb import LAMBDA_MAX, BranchAndBound, prove
from rctcert.prove.constants import prove_constants
from rctcert.prove.families import build_family
from rctcert.prove.proofset import ProofSet, members, plan, view, whole_plan
from rctcert.prove.targets import Models
from rctcert.spec import load_spec

CELLS = 3000
"""Cell budget of the tree's proof: every block search reaches 5 % within a few dozen cells
(the whole-robot ‖w‖ search, which does not split, takes the rest)."""


@pytest.fixture(scope="module")
def tree(tmp_path_factory: pytest.TempPathFactory):
    problem = tree_problem(tmp_path_factory)
    return problem, Models(problem)


@pytest.fixture(scope="module")
def proof(tree) -> ProofSet:
    problem, _ = tree
    return prove_constants(problem, gap=0.05, cells=CELLS, workers=1)


def test_the_graphs_partition_is_the_trees(tree) -> None:
    problem, models = tree
    fn = ca.Function("m", [models.q], [models.nominal])
    assert [list(b) for b in partition([fn])] == independent_blocks(problem.robot.model)
    keys = plan(models)
    for key in whole_plan(models):
        assert members(keys, key) == [f"{key}[0]", f"{key}[1]"], key
        assert [keys[k].block for k in members(keys, key)] == [(0, 1), (2, 3)]


def test_a_chain_does_not_split() -> None:
    problem = resolve(load_spec(Path("specs/ur5.toml")))
    models = Models(problem)
    assert list(plan(models)) == list(whole_plan(models))


def test_branches_on_a_moving_torso_do_not_split(tmp_path) -> None:
    """Both branches hang from one revolute torso joint: its row of M couples them (the
    entries between the branches are zero, but both depend on the torso's joint)."""
    torso = TREE.replace('<parent link="trunk"/><child link="a1"/>',
                         '<parent link="torso"/><child link="a1"/>').replace(
        '<parent link="mount"/><child link="b1"/>', '<parent link="torso"/><child link="b1"/>')
    torso = torso.replace('<link name="mount"/>', '<link name="mount"/><link name="torso">'
                          '<inertial><origin xyz="0 0 0.1" rpy="0 0 0"/><mass value="3"/>'
                          '<inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.05"/>'
                          '</inertial></link><joint name="waist" type="revolute"><parent '
                          'link="trunk"/><child link="torso"/><origin xyz="0 0 0.3" rpy="0 0 0"/>'
                          '<axis xyz="0 0 1"/><limit lower="-2" upper="2" velocity="2" '
                          'effort="50"/></joint>')
    (tmp_path / "tree.urdf").write_text(torso, encoding="utf-8")
    (tmp_path / "spec.toml").write_text(SPEC.replace("[2.0, 3.0, 1.5, 2.5]",
                                                     "[1.0, 2.0, 3.0, 1.5, 2.5]"),
                                        encoding="utf-8")
    problem = resolve(load_spec(tmp_path / "spec.toml"))
    assert problem.robot.joint_names[0] == "waist"
    models = Models(problem)
    assert independent_blocks(problem.robot.model) == [[0, 1, 2, 3, 4]]
    assert list(plan(models)) == list(whole_plan(models))


def test_partition_follows_dependencies_and_merges_constant_blocks() -> None:
    q = ca.SX.sym("q", 4)
    a = ca.SX.zeros(4, 4)
    a[0, 0] = 2 + ca.cos(q[1])  # block {0, 1}: entry (0, 0) depends on q1
    a[1, 1] = 1.0
    a[2, 2] = 3.0  # {2}: constant, merged into the first block that depends on a joint
    a[3, 3] = 2 + ca.sin(q[3])  # {3}
    fn = ca.Function("a", [q], [a])
    assert partition([fn]) == ((0, 1, 2), (3,))
    b = ca.SX(a)
    b[0, 3] = b[3, 0] = 0.1  # an entry between blocks joins them
    assert partition([fn, ca.Function("b", [q], [b])]) == ((0, 1, 2, 3),)
    only = ca.SX.zeros(4, 4)
    for i in range(4):
        only[i, i] = 1.0 + i  # no entry depends on a joint: nothing to split
    assert partition([ca.Function("c", [q], [only])]) == ((0, 1, 2, 3),)
    sub = restrict(fn, (0, 1, 2))
    assert sub.nnz_in(0) == 3
    x = np.array([0.3, -0.7, 1.1])
    full = np.array(fn(np.array([0.3, -0.7, 1.1, 0.0])))[:3, :3]
    np.testing.assert_array_equal(np.array(sub(x)), full)


def test_signless_keeps_each_vertex_once_up_to_sign() -> None:
    v = np.array([[1.0, 2.0, 3.0], [1.0, -2.0, 3.0], [1.0, 2.0, -3.0], [1.0, -2.0, -3.0]])
    np.testing.assert_array_equal(signless(v[:, 1:]), [[2.0, 3.0], [2.0, -3.0]])
    np.testing.assert_array_equal(signless(v[:, :1]), [[1.0]])


def test_signless_matches_a_loop_over_rows() -> None:
    """The vectorised form against the obvious loop (a set of sign-normalised tuples), on rows
    with repeats, zero rows and zeros of both signs."""
    rng = np.random.default_rng(7)
    v = rng.choice([-2.0, -0.0, 0.0, 1.5, 3.0], size=(400, 5))
    v[::50] = 0.0
    seen: dict[tuple[float, ...], None] = {}
    for row in v:
        nz = np.flatnonzero(row)
        w = (-row if len(nz) and row[nz[0]] < 0 else row) + 0.0
        seen.setdefault(tuple(w.tolist()))
    got = signless(v)
    np.testing.assert_array_equal(got, np.array(list(seen)))
    assert not np.signbit(got[got == 0]).any()
    assert signless(np.zeros((0, 3))).shape == (0, 3)


@pytest.mark.parametrize("key", ["nominal_max", "nominal_min", "coriolis_max", "dc_max"])
def test_block_searches_agree_with_the_whole_search(tree, key: str) -> None:
    """The same quantity, searched in 4-D and per block (to a 1 % gap): each one's attained
    value is within the other's bound. ΔC's per-block triangle bound drops the terms that do not
    reach a block, so it is at most the whole one's (its attained value below the whole
    bound, not the other way round)."""
    problem, models = tree
    whole, split = whole_plan(models)[key], plan(models)
    w = prove(build_family(whole.specs), problem.q_min, problem.q_max, whole.quantity,
              gap=0.01, max_cells=20000)
    group = Blocks([BranchAndBound(build_family(split[k].specs),
                                   *split[k].box(problem.q_min, problem.q_max),
                                   split[k].quantity, gap=0.01) for k in members(split, key)])
    while group.open and group.cells < 20000:
        group.run(batches=1)
    parts = group.results()
    sign = 1.0 if whole.quantity == LAMBDA_MAX else -1.0
    bound = max(sign * p.bound for p in parts)
    attained = max(sign * p.attained for p in parts)
    assert w.status == "proven" and all(p.status == "proven" for p in parts)
    assert attained <= sign * w.bound
    if key != "dc_max":
        assert sign * w.attained <= bound
        assert bound == pytest.approx(sign * w.bound, rel=0.02)
    else:
        assert bound <= sign * w.bound * (1 + 1e-12)


def test_proven_constants_are_never_beyond_the_sampled_engines_exact_values(tree, proof
                                                                           ) -> None:
    problem, _ = tree
    robot = problem.robot
    engine = BoundEngine(problem, Basis(robot.model, robot.payload_joint,
                                        robot.payload_placement))
    qs = np.random.default_rng(3).uniform(problem.q_min, problem.q_max, size=(4000, 4))
    values = engine.evaluate(qs).values
    for name, c in proof.constants.items():
        if name == "w_max":  # the engine's w_max is an upper bound too: brute force below
            continue
        v = values[name]
        worst = v.max() if c.kind == "sup" else v.min()
        assert (worst <= c.bound) if c.kind == "sup" else (worst >= c.bound), name
        if c.searches and c.searches[0].endswith("]"):
            assert c.status == "proven", name


def test_w_in_blocks_is_never_below_brute_force(tree, proof) -> None:
    """‖w‖ per block, combined by the root of the sum of squares, against w = M(θ)⁻¹r found
    by brute force (random and vertex parameters, velocities, accelerations, friction and
    disturbances) at its attaining point and where the sampled engine's norm bound is
    largest."""
    from test_w_bound import brute_force_w

    problem, _ = tree
    c = proof.constants["w_max"]
    assert c.searches == ("w_norm_max[0]", "w_norm_max[1]") and c.status == "proven"
    assert "root of the sum" in c.basis
    robot = problem.robot
    engine = BoundEngine(problem, Basis(robot.model, robot.payload_joint,
                                        robot.payload_placement))
    qs = np.random.default_rng(4).uniform(problem.q_min, problem.q_max, size=(512, 4))
    norm = engine.evaluate(qs).values["_w_norm"]
    at = np.array([c.at[j] for j in problem.joint_names])
    for k, q in enumerate([at, *qs[np.argsort(-norm)[:2]]]):
        assert brute_force_w(problem, q, 120, seed=k) <= c.bound


def test_joined_constants_name_their_blocks_and_attain_at_a_real_point(tree, proof) -> None:
    problem, models = tree
    c = proof.constants["M_max"]
    assert c.searches == ("upper_max[0]", "upper_max[1]")
    assert "block-diagonal" in c.basis and "a_hip, a_knee; b_hip, b_knee" in c.basis
    at = np.array([c.at[j] for j in problem.joint_names])
    m = np.array(ca.Function("u", [models.q], [models.upper()[0]])(at))
    assert c.attained == pytest.approx((1 + models.x) * np.linalg.eigvalsh(m)[-1], rel=1e-12)
    s = view(proof.searches, "nominal_min", problem.q_min)
    rows = s.result.history
    assert [r[0] for r in rows] == sorted(r[0] for r in rows)
    assert rows[-1][1] == s.result.bound and rows[-1][2] == s.result.attained
    assert rows[-1][3] == s.result.cells


def test_the_group_refines_only_the_block_that_holds_its_bound(tree, proof) -> None:
    """‖M‖ is the heavy branch's; the light branch's root bound is far below it, so the
    light block is never split (its one cell is its root)."""
    assert proof.searches["nominal_max[1]"].result.cells == 1
    assert proof.searches["nominal_max[0]"].result.cells > 1
    problem, models = tree
    split = plan(models)
    runs = [BranchAndBound(build_family(split[k].specs),
                           *split[k].box(problem.q_min, problem.q_max), split[k].quantity,
                           gap=1e-4) for k in members(split, "nominal_max")]
    group = Blocks(runs)
    for _ in range(3):
        group.run(batches=1)
    assert runs[1].cells == 1 and runs[0].cells > 1
    assert group.upper == max(r.upper for r in runs) and group.cells == sum(r.cells for r in runs)
    assert group.history[-1][0] == pytest.approx(group.seconds)


def test_verify_rechecks_every_block(tree, proof, tmp_path) -> None:
    problem, _ = tree
    path = tmp_path / "proof.npz"
    proof.write(path)
    back = ProofSet.read(path)
    assert back.searches["dc_max[1]"].block == (2, 3)
    assert recheck(back, problem, workers=1) == []

    key = "nominal_min[1]"  # σ's block: several leaves
    s = back.searches[key]
    lo, hi, b = s.result.leaves
    assert len(b) > 3
    raised = b.copy()
    raised[2] += 1e-4  # a leaf's λmin bound raised above what the leaf proves
    tampered = dataclasses.replace(s, proof=dataclasses.replace(s.result,
                                                                leaves=(lo, hi, raised)))
    msgs = recheck(dataclasses.replace(back, searches={**back.searches, key: tampered}),
                   problem, workers=1)
    assert any("leaf 2" in m and key in m for m in msgs), msgs
    moved = dataclasses.replace(s, block=(0, 1))
    msgs = recheck(dataclasses.replace(back, searches={**back.searches, key: moved}),
                   problem, workers=1)
    assert any("block of joints [0, 1]" in m and key in m for m in msgs), msgs
    dropped = {k: v for k, v in back.searches.items() if k != "coriolis_max[1]"}
    msgs = recheck(dataclasses.replace(back, searches=dropped), problem, workers=1)
    assert any(m.startswith("searches:") for m in msgs), msgs


def test_a_quadruped_splits_into_its_legs(tmp_path) -> None:
    """solo12 (example-robot-data), fixed trunk: four 3-joint legs, each searched alone; its
    ‖M‖ and σ proven within 5 % and on the safe side of pinocchio at random points, ‖w‖
    proven (it is not searched over all 12 joints at once) and above brute force."""
    from prove_support import pinocchio_eigs

    from rctcert.robot.catalog import _erd_robots_dir

    urdf = _erd_robots_dir() / "solo_description" / "robots" / "solo12.urdf"
    spec = tmp_path / "solo.toml"
    spec.write_text(f"""robot = "{urdf}"
armature = 0.00036
[region]
q_min = {[-math.pi] * 12}
q_max = {[math.pi] * 12}
qdot_max = 10.0
[trajectory]
qddot_max = 20.0
[uncertainty]
mass_scale = 0.1
""", encoding="utf-8")
    problem = resolve(load_spec(spec))
    split = plan(Models(problem))
    legs = [split[k].block for k in members(split, "nominal_max")]
    assert legs == [(0, 1, 2), (3, 4, 5), (6, 7, 8), (9, 10, 11)]
    proofs = prove_constants(problem, gap=0.05, cells=60000, workers=1)
    qs = np.random.default_rng(5).uniform(problem.q_min, problem.q_max, size=(2000, 12))
    ev = pinocchio_eigs(problem.robot, qs)
    m, sigma = proofs.constants["M_max"], proofs.constants["sigma"]
    assert (1 + 0.1) * ev[:, -1].max() <= m.bound and m.gap <= 0.05
    assert (1 - 0.1) * ev[:, 0].min() >= sigma.bound and sigma.gap <= 0.05
    from test_w_bound import brute_force_w

    w = proofs.constants["w_max"]  # 4 legs of 4 q̈_d vertices (2 048 for the whole robot)
    assert w.searches == tuple(f"w_norm_max[{b}]" for b in range(4))
    at = np.array([w.at[j] for j in problem.joint_names])
    assert brute_force_w(problem, at, 60, seed=0) <= w.bound
