"""A tree robot through the command line, per block and as one robot (issue 9, point 7).

A fixed trunk carrying three two-joint legs of different sizes, written here, is checked
with the default checks (refinement, SDP, Riccati, closed-loop scenarios) by
``rctcert check SPEC --no-cache``, once per block (the default) and once as one robot
(``RCTCERT_NO_BLOCKS=1``); both certificates must verify, and every constant must agree
(‖w‖: the per-block value is an upper combination, at least the whole robot's).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from cli_output import explain
from typer.testing import Result

from rctcert.bounds.budget import check_vertex_budget
from rctcert.bounds.constants import PRODUCT_BY_NAME
from rctcert.errors import InputError


def leg(prefix: str, mass: float, axis: str, at: str, n: int = 2) -> list[str]:
    parts, parent = [], "trunk"
    for k in range(n):
        name = f"{prefix}{k}"
        m = mass * (0.6 ** k)
        parts.append(f'<link name="{name}"><inertial><origin xyz="0 0 -0.15"/>'
                     f'<mass value="{m}"/><inertia ixx="{0.01 * m}" ixy="0" ixz="0" '
                     f'iyy="{0.012 * m}" iyz="0" izz="{0.004 * m}"/></inertial></link>')
        origin = at if k == 0 else "0 0 -0.3"
        ax = axis if k % 3 == 0 else ("0 1 0" if k % 3 == 1 else "1 0 0")
        parts.append(f'<joint name="{name}_j" type="revolute"><parent link="{parent}"/>'
                     f'<child link="{name}"/><origin xyz="{origin}" rpy="0 0 0"/>'
                     f'<axis xyz="{ax}"/><limit lower="-1.2" upper="1.2" velocity="3" '
                     'effort="20"/></joint>')
        parent = name
    return parts


def tree(legs: list[tuple[str, float, str, str, int]]) -> str:
    parts = ['<?xml version="1.0"?>', '<robot name="tree">', '<link name="trunk"/>']
    for spec in legs:
        parts += leg(*spec)
    return "\n".join([*parts, "</robot>", ""])


THREE_LEGS = [("a", 2.0, "1 0 0", "0.2 0.1 0", 2), ("b", 1.0, "0 1 0", "0.2 -0.1 0", 2),
              ("c", 0.3, "0 0 1", "-0.2 0 0", 2)]

SPEC = """\
robot = "tree.urdf"
[trajectory]
qddot_max = 3.0
[uncertainty]
mass_scale = 0.1
payload_mass = [0.0, 0.2]
payload_frame = "b1"
viscous_friction = 0.05
coulomb_friction = 0.05
disturbance = 0.1
[controller]
kv = 80.0
mu = 2.0
[sampling]
samples = {samples}
"""


def write(folder: Path, urdf: str, samples: int = 128) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "tree.urdf").write_text(urdf, encoding="utf-8")
    spec = folder / "spec.toml"
    spec.write_text(SPEC.format(samples=samples), encoding="utf-8")
    return spec


@pytest.fixture(scope="module")
def both(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict, dict, Path]:
    from typer.testing import CliRunner

    from rctcert.cli import app

    folder = tmp_path_factory.mktemp("tree_cli")
    spec = write(folder, tree(THREE_LEGS))
    runner = CliRunner()
    certs = []
    mp = pytest.MonkeyPatch()
    try:
        for mode in ("blocks", "whole"):
            if mode == "whole":
                mp.setenv("RCTCERT_NO_BLOCKS", "1")
            out = folder / mode
            res = runner.invoke(app, ["check", str(spec), "--no-cache", "-q", "--out",
                                      str(out)])
            assert res.exit_code in (0, 1), explain(res)
            verified = runner.invoke(app, ["verify", str(out / "certificate.json")])
            assert verified.exit_code == 0, explain(verified)
            certs.append(json.loads((out / "certificate.json").read_text(encoding="utf-8")))
    finally:
        mp.undo()
    return certs[0], certs[1], folder


def test_the_tree_is_three_blocks(both) -> None:
    blocks, whole, _ = both
    assert blocks["basis"]["blocks"]["joints"] == [["a0_j", "a1_j"], ["b0_j", "b1_j"],
                                                   ["c0_j", "c1_j"]]
    assert "blocks" not in whole["basis"]


STRENGTH = {"exact": 0, "vertex": 1, "sound": 2, "sampled": 3}


def test_every_constant_agrees_with_the_whole_robot(both) -> None:
    """Equal where both handle the sets alike; per block, ‖ΔC‖'s parameter box is small
    enough to enumerate (2^3 vertices per leg, not 2^7), so its value is exact there and
    at most the whole robot's triangle bound."""
    blocks, whole, _ = both
    for name, b in whole["bounds"].items():
        if name in PRODUCT_BY_NAME:
            # Per block there are no pointwise products (the blocks' per-sample values do
            # not line up): the tree's thresholds keep the product of sups.
            assert name not in blocks["bounds"], name
            continue
        got = blocks["bounds"][name]
        assert STRENGTH[got["method"]] <= STRENGTH[b["method"]], name
        if name == "w_max":
            assert got["refined_at"] is None and "upper combination" in got["refined_by"]
            assert got["value"] >= got["w_at_witnesses"]["value"]
            assert got["value"] >= got["sampled"]
            assert "combining separate worst cases" in got["over_q"]
        elif got["method"] == b["method"]:
            assert got["sampled"] == pytest.approx(b["sampled"], rel=1e-9), name
            assert got["value"] == pytest.approx(b["value"], rel=1e-5), name
        else:
            assert got["value"] <= b["value"] * (1 + 1e-9), name
        if got["refined_at"] is not None:
            assert set(got["refined_at"]["q"]) == set(b["at"]["q"]), name
    assert blocks["bounds"]["dC_max"]["method"] == "vertex"
    assert whole["bounds"]["dC_max"]["method"] == "sound"


def test_the_checks_ran_on_the_tree(both) -> None:
    blocks, whole, _ = both
    for cert in (blocks, whole):
        assert set(cert["checks"]) >= {"corollary2_sdp", "riccati_frozen", "simulation",
                                       "riccati_trajectories"}
        for name, entry in cert["checks"].items():
            assert entry["status"] != "solver-error", (name, entry)
    assert blocks["checks"]["corollary2_sdp"]["k_min"] == pytest.approx(
        whole["checks"]["corollary2_sdp"]["k_min"], rel=1e-3)


def test_more_than_21_joints_in_small_blocks(cli: Callable[..., Result],
                                             tmp_path: Path) -> None:
    """24 joints in four 6-joint legs: certified per block; the state checks say why not."""
    legs = [(f"l{i}", 1.0, "1 0 0", f"{0.2 * (i % 2)} {0.1 * (i // 2)} 0", 6)
            for i in range(4)]
    spec = write(tmp_path, tree(legs), samples=32)
    spec.write_text(spec.read_text().replace('payload_frame = "b1"', 'payload_frame = "l15"'))
    res = cli("check", spec, "--no-cache", "-q", "--scenarios", "0", "--no-refine",
              "--out", tmp_path / "out")
    assert res.exit_code in (0, 1), explain(res)
    cert = json.loads((tmp_path / "out" / "certificate.json").read_text(encoding="utf-8"))
    assert cert["robot"]["dof"] == 24 and len(cert["basis"]["blocks"]["joints"]) == 4
    for name in ("corollary2_sdp", "riccati_frozen"):
        assert cert["checks"][name]["status"] == "inconclusive"
        assert "2^23" in cert["checks"][name]["reason"]
    assert cli("verify", tmp_path / "out" / "certificate.json").exit_code == 0


def test_a_block_over_the_joint_limit_is_refused_by_name() -> None:
    """Above the velocity budget a block takes the grouped bound (issue 13); what limits a
    block is MAX_VELOCITY_JOINTS (the model's cost), and the message names the block."""
    names = [f"big{i}_j" for i in range(22)] + ["small0_j", "small1_j"]
    blocks = [list(range(22)), [22, 23]]
    with pytest.raises(InputError, match="22 moving joints") as err:
        check_vertex_budget(np.ones(24), "<test>", blocks, names)
    assert "'big0_j'" in str(err.value) and "'small0_j'" not in str(err.value)
    check_vertex_budget(np.ones(23), "<test>", [list(range(21)), [21, 22]], names[:23])
