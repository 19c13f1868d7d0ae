"""Tree robots computed block by block (rctcert.bounds.blocks) against the whole-robot engine.

The tree is written here: a fixed base carrying two two-joint branches, one heavy and one
light, so that the largest ‖M‖ and the smallest σ_c sit in different blocks, with mass
uncertainty, a payload on one branch, friction and a disturbance. Both engines enumerate
every vertex exactly at this size, so the recombined per-configuration values must equal
the whole robot's to rounding (rtol 1e-9: a few eigenvalue solves of 2×2 against 4×4).
"""

from __future__ import annotations

import numpy as np
import pytest

from rctcert.bounds.blocks import BlockEngine, independent_blocks
from rctcert.bounds.constants import CONSTANTS
from rctcert.bounds.engine import BoundEngine
from rctcert.dynamics.symbolic import Basis
from rctcert.problem import Problem, resolve
from rctcert.spec import load_spec

RTOL = 1e-9


def body(name: str, mass: float, i: tuple[float, float, float]) -> str:
    return (f'<link name="{name}"><inertial><origin xyz="0.25 0.01 0" rpy="0 0 0"/>'
            f'<mass value="{mass}"/><inertia ixx="{i[0]}" ixy="0" ixz="0" iyy="{i[1]}" '
            f'iyz="0" izz="{i[2]}"/></inertial></link>')


def joint(name: str, parent: str, child: str, xyz: str, axis: str) -> str:
    return (f'<joint name="{name}" type="revolute"><parent link="{parent}"/>'
            f'<child link="{child}"/><origin xyz="{xyz}" rpy="0 0 0"/><axis xyz="{axis}"/>'
            '<limit lower="-2" upper="2" velocity="2" effort="50"/></joint>')


TREE = "\n".join([
    '<?xml version="1.0"?>', '<robot name="tree">', '<link name="trunk"/>',
    '<link name="mount"/>',
    '<joint name="weld" type="fixed"><parent link="trunk"/><child link="mount"/></joint>',
    body("a1", 9.0, (0.05, 0.4, 0.42)), body("a2", 6.0, (0.03, 0.2, 0.21)),
    body("b1", 0.3, (0.001, 0.004, 0.0045)), body("b2", 0.2, (0.0008, 0.002, 0.0024)),
    joint("a_hip", "trunk", "a1", "0 0.2 0", "0 1 0"),
    joint("a_knee", "a1", "a2", "0.5 0 0", "0 1 0"),
    joint("b_hip", "mount", "b1", "0 -0.2 0", "1 0 0"),
    joint("b_knee", "b1", "b2", "0.5 0 0", "0 0 1"),
    "</robot>", ""])

SPEC = """\
robot = "tree.urdf"
[trajectory]
qdot_max = 1.0
qddot_max = [2.0, 3.0, 1.5, 2.5]
[uncertainty]
mass_scale = 0.1
payload_mass = [0.0, 1.0]
payload_frame = "b2"
viscous_friction = 0.2
coulomb_friction = 0.1
disturbance = 0.3
"""


def tree_problem(tmp_path_factory: pytest.TempPathFactory) -> Problem:
    """The tree and its spec written to a fresh folder, resolved."""
    folder = tmp_path_factory.mktemp("tree")
    (folder / "tree.urdf").write_text(TREE, encoding="utf-8")
    (folder / "spec.toml").write_text(SPEC, encoding="utf-8")
    return resolve(load_spec(folder / "spec.toml"))


@pytest.fixture(scope="module")
def tree(tmp_path_factory: pytest.TempPathFactory):
    problem = tree_problem(tmp_path_factory)
    robot = problem.robot
    whole = BoundEngine(problem, Basis(robot.model, robot.payload_joint,
                                       robot.payload_placement))
    qs = np.random.default_rng(7).uniform(problem.q_min, problem.q_max, size=(96, 4))
    return problem, whole, BlockEngine(problem), qs


def test_blocks_of_the_tree(tree) -> None:
    problem, _, blocks, _ = tree
    assert problem.robot.joint_names == ("a_hip", "a_knee", "b_hip", "b_knee")
    assert independent_blocks(problem.robot.model) == [[0, 1], [2, 3]]
    assert blocks.payload_block == 1


def test_a_chain_is_one_block(tree) -> None:
    import pinocchio as pin

    chain = pin.buildModelFromXML(TREE.replace('<parent link="mount"/>',
                                               '<parent link="a2"/>'))
    assert independent_blocks(chain) == [[0, 1, 2, 3]]


def test_the_whole_engine_enumerates_exactly_here(tree) -> None:
    _, whole, _, _ = tree
    assert whole.params_exact and whole.accel_exact and whole.gravity_exact


def test_per_configuration_values_equal_the_whole_robots(tree) -> None:
    _, whole, blocks, qs = tree
    expected = whole.evaluate(qs).values
    got, _ = blocks.evaluate(qs)
    for c in CONSTANTS:
        if c.name == "w_max":  # the Neumann split per block is not the whole robot's
            continue
        np.testing.assert_allclose(got[c.name], expected[c.name], rtol=RTOL, atol=1e-12,
                                   err_msg=c.name)
    np.testing.assert_allclose(got["_w_terms"], expected["_w_terms"], rtol=RTOL, atol=1e-12)
    np.testing.assert_allclose(got["_w_norm"], expected["_w_norm"], rtol=RTOL, atol=1e-12)
    assert np.all(got["w_max"] <= got["_w_norm"] * (1 + 1e-12))


def test_block_split_is_above_brute_force(tree) -> None:
    """Each block's own reference (its own η) makes the split smaller than the whole
    robot's; it must still lie above w = M(θ)⁻¹ r found by brute force (issue 12)."""
    from test_w_bound import brute_force_w

    problem, _, blocks, qs = tree
    got, _ = blocks.evaluate(qs)
    for i in np.argsort(-got["w_max"])[:2]:
        assert brute_force_w(problem, qs[i], 200, seed=int(i)) <= got["w_max"][i]


def test_bounds_equal_the_whole_robots_and_say_where(tree) -> None:
    _, whole, blocks, qs = tree
    expected = whole.run(qs, workers=1)
    got = blocks.run(qs, chunk=40)  # chunks that do not divide N
    for name, bound in expected.items():
        if name == "w_max":
            assert got[name].split is not None
            assert got[name].value <= got[name].split["norm inequality"] * (1 + 1e-12)
            continue
        assert got[name].value == pytest.approx(bound.value, rel=RTOL), name
        assert got[name].at.sample == bound.at.sample, name
    assert got["M_max"].at.block == ("a_hip", "a_knee")
    assert got["sigma_c"].at.block == ("b_hip", "b_knee")
    assert "block" in got["dC_max"].basis and got["dC_max"].method == expected["dC_max"].method
    qdot = got["Cc_max"].at.qdot
    assert set(qdot) == {"a_hip", "a_knee", "b_hip", "b_knee"}


def test_kappa_life_is_not_the_largest_blocks(tree) -> None:
    """‖M‖ from the heavy branch over σ_c of the light one: far above either block's κ."""
    _, _, blocks, qs = tree
    got, _ = blocks.evaluate(qs)
    per_block = max(float(e.evaluate(qs[:, idx]).values["kappa_life"].max())
                    for e, idx in zip(blocks.engines, blocks.blocks, strict=True))
    assert got["kappa_life"].max() > 10 * per_block


# -- refinement per block, against the whole robot and brute force --------------------------
@pytest.fixture(scope="module")
def refined(tree):
    from rctcert.refine import refine
    from rctcert.refine.blocks import refine_blocks

    problem, whole, blocks, qs = tree
    whole_bounds = whole.run(qs, workers=1)
    block_bounds = blocks.run(qs)
    return (refine(whole, whole_bounds, qs, workers=1),
            refine_blocks(blocks, block_bounds, qs, workers=1), block_bounds)


def test_refined_constants_equal_the_whole_robots(tree, refined) -> None:
    """Every constant combined exactly is the whole robot's refined value (local NLPs
    from the same samples reach the same optimum here); ‖w‖'s combination is above it."""
    whole, got, _ = refined
    for c in CONSTANTS:
        if c.name == "w_max":  # per-block split: its own upper combination
            assert got[c.name].value >= got[c.name].sampled
            continue
        assert got[c.name].value == pytest.approx(whole[c.name].value, rel=1e-6), c.name


def test_refined_witnesses_attain_the_values(tree, refined) -> None:
    """refined_at is a configuration of the region where the engine gives ``refined``."""
    problem, _, blocks, _ = tree
    _, got, _ = refined
    names = problem.joint_names
    for name, r in got.items():
        if r.refined_at is None:
            assert name == "w_max"
            continue
        q = np.array([r.refined_at["q"][j] for j in names])
        assert np.all(q >= problem.q_min) and np.all(q <= problem.q_max)
        vals, _ = blocks.evaluate(q[None])
        assert vals[name][0] == pytest.approx(r.refined, rel=1e-9), name
        worse = max if CONSTANTS[[c.name for c in CONSTANTS].index(name)].kind == "sup" else min
        assert r.value == worse(r.sampled, r.refined), name


def test_w_combination_is_above_dense_sampling(tree, refined) -> None:
    """The ‖w‖ upper combination is never exceeded by the per-configuration bound."""
    problem, _, blocks, _ = tree
    _, got, _ = refined
    rng = np.random.default_rng(11)
    dense = rng.uniform(problem.q_min, problem.q_max, size=(20000, 4))
    # and the corners of the box, where inertia extremes often sit
    ends = zip(problem.q_min, problem.q_max, strict=True)
    corners = np.array(np.meshgrid(*ends)).reshape(4, -1).T
    worst = 0.0
    for lo in range(0, len(dense), 2000):
        worst = max(worst, float(blocks.evaluate(dense[lo:lo + 2000])[0]["w_max"].max()))
    worst = max(worst, float(blocks.evaluate(corners)[0]["w_max"].max()))
    w = got["w_max"]
    assert w.value >= worst
    assert w.refined_at is None and "upper combination" in w.entry()["refined_by"]
    assert w.details["w_at_witnesses"]["value"] <= w.value


def test_kappa_life_combination_beats_every_block_pair(tree, refined) -> None:
    """κ_life ≥ sup λmax of one block over inf σ_c of the other, both refined."""
    _, got, _ = refined
    kl = got["kappa_life"].value
    assert kl >= got["M_max"].value / got["sigma_c"].value * (1 - 1e-9)


def test_tree_blocks_from_the_urdf_match_the_model(tree) -> None:
    from rctcert.bounds.budget import tree_blocks
    from rctcert.robot.urdf.read import read_urdf

    problem, _, _, _ = tree
    info = read_urdf(problem.robot.urdf.path)
    movable = [j.name for j in info.movable()]
    assert tree_blocks(info.joints, movable) == independent_blocks(problem.robot.model)
    # a locked hip leaves its knee a block of its own
    assert tree_blocks(info.joints, ["a_knee", "b_hip", "b_knee"]) == [[0], [1, 2]]


def test_block_wise_velocity_choice_finds_the_exhaustive_worst(tree) -> None:
    """On the small tree, the block-by-block search reaches the worst screening score of
    every vertex of the whole velocity box, at every configuration screened."""
    from rctcert.checks import worst_states as st
    from rctcert.checks.lmi import screen_gain
    from rctcert.checks.state_model import StateModel

    problem, _, blocks, qs = tree
    model = StateModel(problem)
    bounds = blocks.run(qs)
    picks = {}
    for label, value in (("whole", None), ("blocks", blocks.blocks)):
        model.blocks = value
        _, info = st.select_states(model, bounds, qs, count=16)
        picks[label] = info
        cands, _ = st.candidate_configurations(model, bounds, qs, 16)
        up = model.upper_vertex(cands)
        if value is None:
            vel = model.velocity_vertices()
            c2 = model.cor2(np.repeat(cands, len(vel), axis=0), np.tile(vel, (len(cands), 1)),
                            *(np.repeat(u, len(vel), axis=0) for u in up))
            exhaustive = screen_gain(c2).reshape(len(cands), len(vel)).max(axis=1)
        else:
            _, by_block, scored = st._velocity_by_block(model, cands, *up)
    np.testing.assert_allclose(by_block, exhaustive, rtol=1e-9)
    assert scored <= 1 + st.BLOCK_SWEEPS * (4 + 4)  # a 2-joint block: 4 vertices
    assert "block by block" in picks["blocks"]["velocity"]


def test_block_wise_velocity_choice_in_chunks_and_workers_is_the_whole_batch(tree,
                                                                            monkeypatch) -> None:
    """In chunks of STATE_CHUNK configurations, in one process or spread over two workers,
    the block-wise choice gives the whole batch's vertices and scores bit for bit (each
    configuration's ascent is its own)."""
    from rctcert.checks import worst_states as st
    from rctcert.checks.state_model import StateModel

    problem, _, blocks, qs = tree
    model = StateModel(problem)
    model.blocks = blocks.blocks
    cands, _ = st.candidate_configurations(model, blocks.run(qs), qs, 16)
    up = model.upper_vertex(cands)
    whole = st._ascent(model, cands, *up)
    monkeypatch.setattr(st, "PARALLEL_FROM", 1)
    monkeypatch.setattr(st, "STATE_CHUNK", 5)
    assert len(cands) > 2 * st.STATE_CHUNK
    for workers in (1, 2):
        got = st._velocity_by_block(model, cands, *up, workers)
        np.testing.assert_array_equal(got[0], whole[0])
        np.testing.assert_array_equal(got[1], whole[1])
        assert got[2] <= whole[2]
