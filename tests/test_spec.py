from __future__ import annotations

import dataclasses
import hashlib
import json
import pickle
import re
import tomllib
from pathlib import Path

import numpy as np
import pytest

from rctcert.errors import InputError
from rctcert.spec import (
    ALL_KEYS,
    OVERRIDABLE,
    Controller,
    Proof,
    Region,
    Sampling,
    Spec,
    Trajectory,
    Uncertainty,
    default_spec,
    init_spec_text,
    load_spec,
    parse_spec,
    resolve_joint_values,
    schema,
)

FULL = """\
robot = "ur5"
lock_joints = []
strict_inertia = false
description = "full example"
armature = [0.3, 0.3, 0.2, 0.1, 0.1, 0.05]

[region]
q_min = [-3.0, -2.0, -1.0, -3.0, -3.0, -3.0]
q_max = [3.0, 2.0, 1.0, 3.0, 3.0, 3.0]
qdot_max = [3.15, 3.15, 3.15, 3.2, 3.2, 3.2]

[trajectory]
qdot_max = [1.0, 1.0, 1.0, 1.5, 1.5, 1.5]
qddot_max = [5.0, 5.0, 5.0, 8.0, 8.0, 8.0]

[uncertainty]
mass_scale = 0.1
payload_mass = [0.0, 2.0]
payload_frame = "tool0"
payload_offset = 0.0
viscous_friction = 0.0
coulomb_friction = 0.0
disturbance = 0.0

[controller]
inertia = "nominal"
coriolis = "nominal"
gravity = "nominal"
kv = 50.0
mu = 2.0
ultimate_bound = 0.2
theorem = "best"

[sampling]
samples = 4096
seed = 0
method = "sobol"

[proof]
gap = 0.1
seconds = 60.0
cells = 100000
"""

MINIMAL = """\
robot = "ur5"

[trajectory]
qddot_max = 5.0
"""

UR5_JOINTS = [
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
]


def write(tmp_path: Path, text: str, name: str = "spec.toml") -> Path:
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def load_text(tmp_path: Path, text: str, **kw) -> Spec:
    return load_spec(write(tmp_path, text), **kw)


def error_for(tmp_path: Path, text: str, **kw) -> InputError:
    with pytest.raises(InputError) as info:
        load_text(tmp_path, text, **kw)
    return info.value


def with_table_key(table: str, line: str, base: str = MINIMAL) -> str:
    """Add `line` under [table] of `base` (creating the table if needed)."""
    if f"[{table}]\n" in base:
        return base.replace(f"[{table}]\n", f"[{table}]\n{line}\n", 1)
    return base + f"\n[{table}]\n{line}\n"


# --------------------------------------------------------------------------------------
# Round trip and defaults
# --------------------------------------------------------------------------------------


def test_full_example_round_trips(tmp_path: Path) -> None:
    path = write(tmp_path, FULL)
    spec = load_spec(path)
    assert spec.source == str(path)
    assert spec.sha256 == hashlib.sha256(FULL.encode()).hexdigest()
    assert spec.base_dir == tmp_path.resolve()
    assert spec.robot == "ur5"
    assert spec.lock_joints == ()
    assert spec.description == "full example"
    assert spec.armature == (0.3, 0.3, 0.2, 0.1, 0.1, 0.05)
    assert spec.region == Region(
        q_min=(-3.0, -2.0, -1.0, -3.0, -3.0, -3.0),
        q_max=(3.0, 2.0, 1.0, 3.0, 3.0, 3.0),
        qdot_max=(3.15, 3.15, 3.15, 3.2, 3.2, 3.2),
    )
    assert spec.trajectory == Trajectory(
        qdot_max=(1.0, 1.0, 1.0, 1.5, 1.5, 1.5), qddot_max=(5.0, 5.0, 5.0, 8.0, 8.0, 8.0)
    )
    assert spec.uncertainty == Uncertainty(
        mass_scale=0.1,
        payload_mass=(0.0, 2.0),
        payload_frame="tool0",
        payload_offset=0.0,
        viscous_friction=0.0,
        coulomb_friction=0.0,
        disturbance=0.0,
    )
    assert spec.controller == Controller(
        inertia="nominal",
        coriolis="nominal",
        gravity="nominal",
        kv=50.0,
        mu=2.0,
        ultimate_bound=0.2,
        alpha=None,
        theorem="best",
    )
    assert spec.sampling == Sampling(samples=4096, seed=0, method="sobol")
    assert spec.proof == Proof(gap=0.1, seconds=60.0, cells=100000)
    # every key path is recorded; everything but alpha (absent) came from the file
    assert set(spec.sources) == set(ALL_KEYS)
    for key, src in spec.sources.items():
        assert src == ("default" if key == "controller.alpha" else "spec"), key


def test_full_example_with_alpha_every_source_spec(tmp_path: Path) -> None:
    text = FULL.replace("ultimate_bound = 0.2", "alpha = 1.5")
    spec = load_text(tmp_path, text)
    assert spec.controller.alpha == 1.5
    assert spec.controller.ultimate_bound is None
    assert spec.sources["controller.alpha"] == "spec"
    assert spec.sources["controller.ultimate_bound"] == "default"


def test_to_dict_is_json_and_stable(tmp_path: Path) -> None:
    spec = load_text(tmp_path, FULL)
    d = spec.to_dict()
    text = json.dumps(d)
    assert json.loads(text) == d
    assert list(d) == [
        "source", "sha256", "base_dir", "robot", "lock_joints", "strict_inertia", "description",
        "armature", "region", "trajectory", "uncertainty", "controller", "sampling", "proof",
        "sources",
    ]
    assert d["region"]["q_min"] == [-3.0, -2.0, -1.0, -3.0, -3.0, -3.0]
    assert d["uncertainty"]["payload_mass"] == [0.0, 2.0]
    assert list(d["controller"]) == [
        "inertia", "coriolis", "gravity", "kv", "mu", "ultimate_bound", "alpha", "theorem",
    ]
    assert d["sources"]["controller.kv"] == "spec"
    assert load_text(tmp_path, FULL).to_dict() == d


def test_defaults(tmp_path: Path) -> None:
    spec = load_text(tmp_path, MINIMAL)
    assert spec.lock_joints == ()
    assert spec.description == ""
    assert spec.region == Region(None, None, None)
    assert spec.trajectory == Trajectory(qdot_max=None, qddot_max=5.0)
    assert spec.uncertainty == Uncertainty(0.0, (0.0, 0.0), None, 0.0, 0.0, 0.0, 0.0)
    assert spec.controller == Controller(
        "nominal", "nominal", "nominal", None, 1.0, 0.2, None, "best"
    )
    assert spec.sampling == Sampling(4096, 0, "sobol")
    assert set(spec.sources) == set(ALL_KEYS)
    for key, src in spec.sources.items():
        expected = "spec" if key in ("robot", "trajectory.qddot_max") else "default"
        assert src == expected, key


def test_integers_accepted_as_floats_and_scalars_kept(tmp_path: Path) -> None:
    text = MINIMAL.replace("qddot_max = 5.0", "qddot_max = [5, 6]") + (
        "\n[region]\nq_min = -3\nq_max = [3, 2]\nqdot_max = 2\n"
        "\n[uncertainty]\npayload_mass = 3\nviscous_friction = [1, 0.5]\n"
        "\n[controller]\nkv = 40\n"
    )
    spec = load_text(tmp_path, text)
    assert spec.trajectory.qddot_max == (5.0, 6.0)
    assert all(type(x) is float for x in spec.trajectory.qddot_max)
    assert spec.region.q_min == -3.0 and type(spec.region.q_min) is float
    assert spec.region.q_max == (3.0, 2.0)
    assert spec.uncertainty.payload_mass == (0.0, 3.0)
    assert spec.uncertainty.viscous_friction == (1.0, 0.5)
    assert spec.controller.kv == 40.0 and type(spec.controller.kv) is float


def test_lock_joints_and_description(tmp_path: Path) -> None:
    text = 'lock_joints = ["wrist_3_joint", "wrist_2_joint"]\ndescription = "x"\n' + MINIMAL
    spec = load_text(tmp_path, text)
    assert spec.lock_joints == ("wrist_3_joint", "wrist_2_joint")
    assert spec.sources["lock_joints"] == "spec"


def test_robot_path(tmp_path: Path) -> None:
    spec = load_text(tmp_path, MINIMAL)
    assert not spec.robot_is_path()
    for robot in ("arm.urdf", "robots/arm", "../arm.URDF"):
        spec = load_text(tmp_path, MINIMAL.replace('"ur5"', f'"{robot}"'))
        assert spec.robot_is_path(), robot
    spec = load_text(tmp_path, MINIMAL.replace('"ur5"', '"robots/arm.urdf"'))
    assert spec.robot_path() == (tmp_path / "robots" / "arm.urdf").resolve()


def test_spec_is_frozen(tmp_path: Path) -> None:
    spec = load_text(tmp_path, FULL)
    with pytest.raises(dataclasses.FrozenInstanceError):
        spec.robot = "panda"  # type: ignore[misc]
    with pytest.raises(dataclasses.FrozenInstanceError):
        spec.controller.kv = 1.0  # type: ignore[misc]
    with pytest.raises(dataclasses.FrozenInstanceError):
        spec.region.q_min = None  # type: ignore[misc]
    with pytest.raises(TypeError):
        spec.sources["robot"] = "flag"  # type: ignore[index]
    assert isinstance(spec.region.q_min, tuple)


def test_spec_hashable_and_picklable(tmp_path: Path) -> None:
    spec = load_text(tmp_path, FULL)
    again = pickle.loads(pickle.dumps(spec))
    assert again == spec
    assert hash(again) == hash(spec)
    assert again.sources == spec.sources


def test_parse_spec_from_dict() -> None:
    spec = parse_spec(
        {"robot": "ur5", "trajectory": {"qddot_max": (1.0, 2.0)}},
        source="<dict>",
        base_dir=Path("/tmp"),
    )
    assert spec.source == "<dict>"
    assert spec.sha256 == ""
    assert spec.trajectory.qddot_max == (1.0, 2.0)


# --------------------------------------------------------------------------------------
# Unknown keys and tables
# --------------------------------------------------------------------------------------

TABLE_KEYS = {
    "region": ["q_min", "q_max", "qdot_max"],
    "trajectory": ["qdot_max", "qddot_max"],
    "uncertainty": [
        "mass_scale", "payload_mass", "payload_frame", "payload_offset",
        "viscous_friction", "coulomb_friction", "disturbance",
    ],
    "controller": [
        "inertia", "coriolis", "gravity", "kv", "mu", "ultimate_bound", "alpha", "theorem",
    ],
    "sampling": ["samples", "seed", "method"],
}


def test_unknown_top_level_key(tmp_path: Path) -> None:
    err = error_for(tmp_path, 'robott = "ur5"\n' + MINIMAL)
    assert err.where == "robott"
    msg = str(err)
    assert "robott" in msg
    assert "Did you mean 'robot'?" in msg
    for allowed in ("robot", "lock_joints", "description", "[region]", "[sampling]"):
        assert allowed in msg
    assert err.source == str(tmp_path / "spec.toml")
    assert str(tmp_path / "spec.toml") in msg


def test_table_key_at_top_level_names_its_table(tmp_path: Path) -> None:
    err = error_for(tmp_path, "kv = 50.0\n" + MINIMAL)
    assert "kv" in str(err)
    assert "[controller]" in str(err)


@pytest.mark.parametrize("table", list(TABLE_KEYS))
def test_unknown_key_in_each_table(tmp_path: Path, table: str) -> None:
    err = error_for(tmp_path, with_table_key(table, "bogus_key = 1.0"))
    assert err.where == f"[{table}].bogus_key"
    msg = str(err)
    assert f"[{table}].bogus_key" in msg
    for allowed in TABLE_KEYS[table]:
        assert allowed in msg


@pytest.mark.parametrize(
    ("table", "typo", "suggestion"),
    [
        ("region", "qdotmax", "qdot_max"),
        ("region", "qmin", "q_min"),
        ("trajectory", "qddotmax", "qddot_max"),
        ("uncertainty", "mass_scal", "mass_scale"),
        ("uncertainty", "payload_mas", "payload_mass"),
        ("controller", "ultimatebound", "ultimate_bound"),
        ("controller", "theorm", "theorem"),
        ("sampling", "sample", "samples"),
    ],
)
def test_unknown_key_suggests_close_match(
    tmp_path: Path, table: str, typo: str, suggestion: str
) -> None:
    err = error_for(tmp_path, with_table_key(table, f"{typo} = 1.0"))
    msg = str(err)
    assert f"[{table}].{typo}" in msg
    assert f"Did you mean '{suggestion}'?" in msg


def test_top_level_key_after_table_header(tmp_path: Path) -> None:
    text = '[trajectory]\nqddot_max = 5.0\nrobot = "ur5"\n'
    err = error_for(tmp_path, text)
    assert "[trajectory].robot" in str(err)
    assert "top-level" in str(err)


def test_key_in_wrong_table(tmp_path: Path) -> None:
    err = error_for(tmp_path, with_table_key("region", "kv = 3.0"))
    assert "[region].kv" in str(err)
    assert "[controller]" in str(err)


def test_unknown_table(tmp_path: Path) -> None:
    err = error_for(tmp_path, MINIMAL + "\n[controler]\nkv = 1.0\n")
    assert err.where == "[controler]"
    msg = str(err)
    assert "[controler]" in msg
    assert "Did you mean [controller]?" in msg
    for t in TABLE_KEYS:
        assert f"[{t}]" in msg
    err = error_for(tmp_path, MINIMAL + "\n[plotting]\ncolor = 1\n")
    assert "[plotting]" in str(err)


def test_nested_table_is_unknown_key(tmp_path: Path) -> None:
    err = error_for(tmp_path, MINIMAL + "\n[region.extra]\nx = 1\n")
    assert "[region].extra" in str(err)


def test_table_written_as_value(tmp_path: Path) -> None:
    err = error_for(tmp_path, "region = 3\n" + MINIMAL)
    assert "[region]" in str(err)
    assert "table" in str(err)


def test_top_level_key_written_as_table(tmp_path: Path) -> None:
    err = error_for(tmp_path, '[trajectory]\nqddot_max = 5.0\n[robot]\nname = "ur5"\n')
    assert "robot" in str(err)
    assert "top-level key" in str(err)


# --------------------------------------------------------------------------------------
# Wrong types
# --------------------------------------------------------------------------------------

NUMBER_KEYS = [
    ("uncertainty", "mass_scale", "dimensionless"),
    ("uncertainty", "payload_offset", "m"),
    ("uncertainty", "disturbance", "N m"),
    ("uncertainty", "payload_mass", "kg"),
    ("controller", "kv", "1/s"),
    ("controller", "mu", "1/s"),
    ("controller", "ultimate_bound", "rad/s"),
    ("controller", "alpha", "s/sqrt(kg m^2)"),
]
PER_JOINT_KEYS = [
    ("region", "q_min", "rad"),
    ("region", "q_max", "rad"),
    ("region", "qdot_max", "rad/s"),
    ("trajectory", "qdot_max", "rad/s"),
    ("trajectory", "qddot_max", "rad/s^2"),
    ("uncertainty", "viscous_friction", "N m s/rad"),
    ("uncertainty", "coulomb_friction", "N m"),
]


def set_key(table: str, key: str, rhs: str) -> str:
    if (table, key) == ("trajectory", "qddot_max"):
        return MINIMAL.replace("qddot_max = 5.0", f"qddot_max = {rhs}")
    return with_table_key(table, f"{key} = {rhs}")


@pytest.mark.parametrize(("table", "key", "unit"), NUMBER_KEYS + PER_JOINT_KEYS)
@pytest.mark.parametrize(
    ("rhs", "kind"), [('"fast"', "a string"), ("true", "a boolean"), ("{a = 1}", "a table")]
)
def test_wrong_type_for_numbers(
    tmp_path: Path, table: str, key: str, unit: str, rhs: str, kind: str
) -> None:
    err = error_for(tmp_path, set_key(table, key, rhs))
    assert err.where == f"[{table}].{key}"
    msg = str(err)
    assert f"[{table}].{key}" in msg
    assert kind in msg
    assert unit in msg
    assert "number" in msg


def test_quoted_number_hint(tmp_path: Path) -> None:
    err = error_for(tmp_path, set_key("controller", "kv", '"50"'))
    assert "remove the quotes" in str(err)


@pytest.mark.parametrize(("table", "key", "unit"), PER_JOINT_KEYS)
@pytest.mark.parametrize("rhs", ['["a", "b"]', "[1.0, true]", "[[1.0], [2.0]]", "[]"])
def test_wrong_list_for_per_joint(tmp_path: Path, table: str, key: str, unit: str,
                                  rhs: str) -> None:
    err = error_for(tmp_path, set_key(table, key, rhs))
    assert f"[{table}].{key}" in str(err)
    assert unit in str(err)


@pytest.mark.parametrize(("table", "key", "unit"), PER_JOINT_KEYS)
@pytest.mark.parametrize("rhs", ["nan", "inf", "[1.0, -inf]", "[nan, 1.0]"])
def test_non_finite_rejected(tmp_path: Path, table: str, key: str, unit: str,
                             rhs: str) -> None:
    err = error_for(tmp_path, set_key(table, key, rhs))
    assert f"[{table}].{key}" in str(err)
    assert "finite" in str(err)


@pytest.mark.parametrize(("table", "key", "unit"), NUMBER_KEYS)
def test_number_keys_reject_lists(tmp_path: Path, table: str, key: str, unit: str) -> None:
    rhs = "[1.0, 2.0, 3.0]" if key == "payload_mass" else "[0.5]"
    err = error_for(tmp_path, set_key(table, key, rhs))
    assert f"[{table}].{key}" in str(err)


@pytest.mark.parametrize(("key", "rhs"), [("samples", "4096.0"), ("samples", '"4096"'),
                                          ("seed", "true"), ("seed", "1.5")])
def test_integer_keys_reject_non_integers(tmp_path: Path, key: str, rhs: str) -> None:
    err = error_for(tmp_path, set_key("sampling", key, rhs))
    assert f"[sampling].{key}" in str(err)
    assert "integer" in str(err)


def test_integer_written_as_float_hint(tmp_path: Path) -> None:
    err = error_for(tmp_path, set_key("sampling", "samples", "4096.0"))
    assert "without the decimal point" in str(err)


@pytest.mark.parametrize(
    ("table", "key"),
    [("controller", "inertia"), ("controller", "coriolis"), ("controller", "gravity"),
     ("controller", "theorem"), ("sampling", "method"), ("uncertainty", "payload_frame")],
)
def test_string_keys_reject_numbers(tmp_path: Path, table: str, key: str) -> None:
    err = error_for(tmp_path, set_key(table, key, "1.0"))
    assert f"[{table}].{key}" in str(err)
    assert "string" in str(err)


@pytest.mark.parametrize(
    "text",
    ["robot = 5\n[trajectory]\nqddot_max = 1.0\n", 'robot = ""\n[trajectory]\nqddot_max = 1\n'],
)
def test_robot_wrong_type(tmp_path: Path, text: str) -> None:
    err = error_for(tmp_path, text)
    assert err.where == "robot"
    assert "robot" in str(err)


@pytest.mark.parametrize("rhs", ['"wrist_3_joint"', "[1, 2]", '["a", "a"]', '[""]'])
def test_lock_joints_invalid(tmp_path: Path, rhs: str) -> None:
    err = error_for(tmp_path, f"lock_joints = {rhs}\n" + MINIMAL)
    assert err.where == "lock_joints"
    assert "lock_joints" in str(err)


def test_lock_joints_duplicate_named(tmp_path: Path) -> None:
    err = error_for(tmp_path, 'lock_joints = ["elbow", "elbow"]\n' + MINIMAL)
    assert '"elbow"' in str(err)
    assert "twice" in str(err)


def test_description_wrong_type(tmp_path: Path) -> None:
    err = error_for(tmp_path, "description = 3\n" + MINIMAL)
    assert "description" in str(err)


def test_empty_payload_frame(tmp_path: Path) -> None:
    err = error_for(tmp_path, set_key("uncertainty", "payload_frame", '""'))
    assert "[uncertainty].payload_frame" in str(err)


# --------------------------------------------------------------------------------------
# Ranges
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("table", "key", "rhs"),
    [
        ("uncertainty", "mass_scale", "1.0"),
        ("uncertainty", "mass_scale", "1.5"),
        ("uncertainty", "mass_scale", "-0.1"),
        ("uncertainty", "disturbance", "-1.0"),
        ("uncertainty", "payload_offset", "-0.01"),
        ("uncertainty", "payload_mass", "[2.0, 1.0]"),
        ("uncertainty", "payload_mass", "[-1.0, 1.0]"),
        ("uncertainty", "payload_mass", "-2.0"),
        ("uncertainty", "viscous_friction", "-0.1"),
        ("uncertainty", "coulomb_friction", "[0.1, -0.1]"),
        ("controller", "kv", "0.0"),
        ("controller", "kv", "-5"),
        ("controller", "mu", "0"),
        ("controller", "ultimate_bound", "0.0"),
        ("controller", "alpha", "-1.0"),
        ("sampling", "samples", "1"),
        ("sampling", "samples", "0"),
        ("sampling", "seed", "-1"),
        ("region", "qdot_max", "-1.0"),
        ("trajectory", "qddot_max", "[1.0, -2.0]"),
        ("trajectory", "qdot_max", "-0.5"),
    ],
)
def test_out_of_range(tmp_path: Path, table: str, key: str, rhs: str) -> None:
    err = error_for(tmp_path, set_key(table, key, rhs))
    assert err.where == f"[{table}].{key}"
    assert f"[{table}].{key}" in str(err)


def test_mass_scale_message(tmp_path: Path) -> None:
    msg = str(error_for(tmp_path, set_key("uncertainty", "mass_scale", "1.0")))
    assert "1.0" in msg
    assert "< 1" in msg
    assert "[1-x, 1+x]" in msg


def test_payload_reversed_message(tmp_path: Path) -> None:
    msg = str(error_for(tmp_path, set_key("uncertainty", "payload_mass", "[2, 1]")))
    assert "[uncertainty].payload_mass" in msg
    assert "lo <= hi" in msg


def test_payload_equal_bounds_ok(tmp_path: Path) -> None:
    spec = load_text(tmp_path, set_key("uncertainty", "payload_mass", "[1.5, 1.5]"))
    assert spec.uncertainty.payload_mass == (1.5, 1.5)


def test_samples_message(tmp_path: Path) -> None:
    msg = str(error_for(tmp_path, set_key("sampling", "samples", "1")))
    assert ">= 2" in msg and "got 1" in msg


@pytest.mark.parametrize(
    ("q_min", "q_max"),
    [("[0.0, 1.0]", "[1.0, 0.5]"), ("1.0", "1.0"), ("2.0", "[3.0, 1.0]"), ("[0, 4]", "3")],
)
def test_region_q_min_below_q_max(tmp_path: Path, q_min: str, q_max: str) -> None:
    text = MINIMAL + f"\n[region]\nq_min = {q_min}\nq_max = {q_max}\n"
    err = error_for(tmp_path, text)
    assert "[region].q_min" in str(err)
    assert "[region].q_max" in str(err)


def test_region_mismatched_lengths_left_for_later(tmp_path: Path) -> None:
    text = MINIMAL + "\n[region]\nq_min = [5.0, 5.0, 5.0]\nq_max = [1.0, 2.0]\n"
    spec = load_text(tmp_path, text)
    assert spec.region.q_min == (5.0, 5.0, 5.0)


@pytest.mark.parametrize(
    ("table", "key", "bad", "allowed"),
    [
        ("controller", "inertia", '"full"', ["nominal", "diagonal", "constant"]),
        ("controller", "coriolis", '"yes"', ["nominal", "none"]),
        ("controller", "gravity", '"off"', ["nominal", "none"]),
        ("controller", "theorem", '"newest"', ["living", "relaxed", "original", "best"]),
        ("sampling", "method", '"halton"', ["sobol", "iid"]),
    ],
)
def test_bad_enum(tmp_path: Path, table: str, key: str, bad: str, allowed: list[str]) -> None:
    err = error_for(tmp_path, set_key(table, key, bad))
    msg = str(err)
    assert f"[{table}].{key}" in msg
    assert bad in msg
    for a in allowed:
        assert f'"{a}"' in msg


def test_bad_enum_suggests(tmp_path: Path) -> None:
    msg = str(error_for(tmp_path, set_key("sampling", "method", '"Sobol"')))
    assert 'did you mean "sobol"?' in msg
    msg = str(error_for(tmp_path, set_key("controller", "theorem", '"relax"')))
    assert 'did you mean "relaxed"?' in msg


@pytest.mark.parametrize(
    ("table", "key", "value"),
    [("controller", "inertia", "diagonal"), ("controller", "inertia", "constant"),
     ("controller", "coriolis", "none"), ("controller", "gravity", "none"),
     ("controller", "theorem", "living"), ("controller", "theorem", "relaxed"),
     ("controller", "theorem", "original"), ("sampling", "method", "iid")],
)
def test_every_enum_value_accepted(tmp_path: Path, table: str, key: str, value: str) -> None:
    spec = load_text(tmp_path, set_key(table, key, f'"{value}"'))
    assert getattr(getattr(spec, table), key) == value


def test_both_alpha_and_ultimate_bound(tmp_path: Path) -> None:
    text = with_table_key("controller", "alpha = 1.5\nultimate_bound = 0.3")
    err = error_for(tmp_path, text)
    msg = str(err)
    assert "[controller].alpha" in msg
    assert "[controller].ultimate_bound" in msg


# --------------------------------------------------------------------------------------
# TOML syntax, files, required keys
# --------------------------------------------------------------------------------------


def test_toml_syntax_error_names_line(tmp_path: Path) -> None:
    text = 'robot = "ur5"\n\n[trajectory]\nqddot_max = 5.0 oops\n'
    err = error_for(tmp_path, text)
    assert err.where is not None and err.where.startswith("line 4")
    msg = str(err)
    assert "line 4" in msg
    assert "column" in msg
    assert "TOML" in msg
    assert "oops" in msg  # the offending line is quoted


def test_toml_duplicate_key(tmp_path: Path) -> None:
    err = error_for(tmp_path, MINIMAL + "qddot_max = 6.0\n")
    assert "line 5" in str(err)


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(InputError) as info:
        load_spec(tmp_path / "nope.toml")
    assert "nope.toml" in str(info.value)


def test_not_utf8(tmp_path: Path) -> None:
    p = tmp_path / "spec.toml"
    p.write_bytes(b'robot = "\xff"\n')
    with pytest.raises(InputError) as info:
        load_spec(p)
    assert "UTF-8" in str(info.value)


def test_missing_robot(tmp_path: Path) -> None:
    err = error_for(tmp_path, "[trajectory]\nqddot_max = 5.0\n")
    assert err.where == "robot"
    assert "robot" in str(err)
    assert "ur5" in str(err)


def test_missing_qddot_max(tmp_path: Path) -> None:
    err = error_for(tmp_path, 'robot = "ur5"\n')
    assert err.where == "[trajectory].qddot_max"
    assert "[trajectory].qddot_max" in str(err)
    assert "rad/s^2" in str(err)
    err = error_for(tmp_path, 'robot = "ur5"\n[trajectory]\nqdot_max = 1.0\n')
    assert "[trajectory].qddot_max" in str(err)


# --------------------------------------------------------------------------------------
# Overrides
# --------------------------------------------------------------------------------------


def test_overrides_precedence_and_sources(tmp_path: Path) -> None:
    spec = load_text(
        tmp_path,
        FULL,
        overrides={"controller.kv": 40, "sampling.seed": 7, "controller.mu": None},
    )
    assert spec.controller.kv == 40.0
    assert spec.sampling.seed == 7
    assert spec.controller.mu == 2.0  # None means "not given"
    assert spec.sources["controller.kv"] == "flag"
    assert spec.sources["sampling.seed"] == "flag"
    assert spec.sources["controller.mu"] == "spec"
    # flag over default
    spec = load_text(tmp_path, MINIMAL, overrides={"sampling.samples": 64,
                                                   "controller.theorem": "relaxed"})
    assert spec.sampling.samples == 64
    assert spec.controller.theorem == "relaxed"
    assert spec.sources["sampling.samples"] == "flag"
    assert spec.sources["sampling.method"] == "default"


def test_every_overridable_key(tmp_path: Path) -> None:
    values = {
        "controller.kv": 10.0, "controller.mu": 3.0, "sampling.samples": 16,
        "sampling.seed": 3, "controller.theorem": "original",
        "controller.ultimate_bound": 0.5, "proof.gap": 0.2, "proof.seconds": 30.0,
    }
    assert set(values) | {"controller.alpha", "robot", "strict_inertia"} == set(OVERRIDABLE)
    spec = load_text(tmp_path, MINIMAL, overrides=values)
    for path, value in values.items():
        table, key = path.split(".")
        assert getattr(getattr(spec, table), key) == value
        assert spec.sources[path] == "flag"


def test_strict_inertia_from_file_and_flag(tmp_path: Path) -> None:
    assert load_text(tmp_path, MINIMAL).strict_inertia is False
    spec = load_text(tmp_path, "strict_inertia = true\n" + MINIMAL)
    assert spec.strict_inertia is True and spec.sources["strict_inertia"] == "spec"
    spec = load_text(tmp_path, MINIMAL, overrides={"strict_inertia": True})
    assert spec.strict_inertia is True and spec.sources["strict_inertia"] == "flag"
    with pytest.raises(InputError) as err:
        load_text(tmp_path, 'strict_inertia = "yes"\n' + MINIMAL)
    assert err.value.where == "strict_inertia" and "true or false" in str(err.value)


def test_robot_flag_overrides_and_replaces_a_missing_robot(tmp_path: Path) -> None:
    spec = load_text(tmp_path, MINIMAL, overrides={"robot": "panda"})
    assert spec.robot == "panda" and spec.sources["robot"] == "flag"
    without = "\n".join(line for line in MINIMAL.splitlines() if not line.startswith("robot"))
    spec = load_text(tmp_path, without, overrides={"robot": "/abs/arm.urdf"})
    assert spec.robot == "/abs/arm.urdf" and spec.sources["robot"] == "flag"


def test_alpha_flag_clears_spec_ultimate_bound(tmp_path: Path) -> None:
    spec = load_text(tmp_path, FULL, overrides={"controller.alpha": 2.5})
    assert spec.controller.alpha == 2.5
    assert spec.controller.ultimate_bound is None
    assert spec.sources["controller.alpha"] == "flag"
    assert spec.sources["controller.ultimate_bound"] == "flag"


def test_ultimate_bound_flag_clears_spec_alpha(tmp_path: Path) -> None:
    text = FULL.replace("ultimate_bound = 0.2", "alpha = 1.5")
    spec = load_text(tmp_path, text, overrides={"controller.ultimate_bound": 0.1})
    assert spec.controller.ultimate_bound == 0.1
    assert spec.controller.alpha is None
    assert spec.sources["controller.ultimate_bound"] == "flag"
    assert spec.sources["controller.alpha"] == "flag"


def test_both_alpha_and_ultimate_bound_flags(tmp_path: Path) -> None:
    err = error_for(
        tmp_path, MINIMAL,
        overrides={"controller.alpha": 1.0, "controller.ultimate_bound": 0.1},
    )
    assert "[controller].alpha" in str(err)
    assert "[controller].ultimate_bound" in str(err)


@pytest.mark.parametrize(
    ("path", "value"),
    [("controller.kv", -1.0), ("controller.kv", "fast"), ("sampling.samples", 1),
     ("sampling.seed", -1), ("controller.theorem", "newest"), ("controller.mu", True),
     ("sampling.samples", 10.0)],
)
def test_invalid_override_value(tmp_path: Path, path: str, value: object) -> None:
    err = error_for(tmp_path, MINIMAL, overrides={path: value})
    table, key = path.split(".")
    assert f"[{table}].{key}" in str(err)
    assert err.source == "<flags>"
    assert "command line" in str(err)


def test_override_not_allowed(tmp_path: Path) -> None:
    err = error_for(tmp_path, MINIMAL, overrides={"uncertainty.mass_scale": 0.1})
    msg = str(err)
    assert "uncertainty.mass_scale" in msg
    for path in OVERRIDABLE:
        assert path in msg
    err = error_for(tmp_path, MINIMAL, overrides={"controller.kvv": 1.0})
    assert "Did you mean 'controller.kv'?" in str(err)


def test_default_spec() -> None:
    spec = default_spec("ur5", base_dir=Path("/tmp"), qddot_max=5.0,
                        overrides={"controller.kv": 30.0})
    assert spec.source == "<flags>"
    assert spec.sha256 == ""
    assert spec.robot == "ur5"
    assert spec.trajectory.qddot_max == 5.0
    assert spec.controller.kv == 30.0
    assert spec.sources["robot"] == "flag"
    assert spec.sources["trajectory.qddot_max"] == "flag"
    assert spec.sources["controller.kv"] == "flag"
    assert spec.sources["region.q_min"] == "default"
    spec = default_spec("ur5", base_dir=Path("/tmp"), qddot_max=np.array([1.0, 2.0]))
    assert spec.trajectory.qddot_max == (1.0, 2.0)
    with pytest.raises(InputError) as info:
        default_spec("ur5", base_dir=Path("/tmp"), qddot_max=-1.0)
    assert "[trajectory].qddot_max" in str(info.value)


# --------------------------------------------------------------------------------------
# resolve_joint_values
# --------------------------------------------------------------------------------------


def test_resolve_broadcasts_scalar() -> None:
    arr, src = resolve_joint_values(2.0, key="region.qdot_max", joint_names=UR5_JOINTS,
                                    default=None, source="s.toml")
    assert src == "spec"
    assert arr.dtype == np.float64
    np.testing.assert_array_equal(arr, np.full(6, 2.0))


def test_resolve_list() -> None:
    vals = (1.0, 2.0, 3.0, 4.0, 5.0, 6.0)
    arr, src = resolve_joint_values(vals, key="region.q_max", joint_names=UR5_JOINTS,
                                    default=[0.0] * 6, source="s.toml")
    assert src == "spec"
    np.testing.assert_array_equal(arr, vals)


def test_resolve_wrong_length_message() -> None:
    with pytest.raises(InputError) as info:
        resolve_joint_values((1.0,) * 5, key="region.q_min", joint_names=UR5_JOINTS,
                             default=None, source="s.toml")
    err = info.value
    assert err.where == "[region].q_min"
    assert err.source == "s.toml"
    msg = str(err)
    assert "[region].q_min has 5 entries but the robot has 6 joints" in msg
    assert ", ".join(UR5_JOINTS) in msg
    assert "give one value per joint in that order, or a single number for all" in msg


def test_resolve_accepts_bracketed_key() -> None:
    with pytest.raises(InputError) as info:
        resolve_joint_values((1.0,), key="[trajectory].qddot_max",
                             joint_names=["a", "b"], default=None, source="s")
    assert "[trajectory].qddot_max has 1 entry but the robot has 2 joints (a, b)" in str(
        info.value)


def test_resolve_default() -> None:
    arr, src = resolve_joint_values(None, key="region.qdot_max", joint_names=["a", "b"],
                                    default=[1.5, 2.5], source="s")
    assert src == "urdf"
    np.testing.assert_array_equal(arr, [1.5, 2.5])


@pytest.mark.parametrize("missing", [None, float("nan"), float("inf")])
def test_resolve_default_missing_for_joint(missing: float | None) -> None:
    with pytest.raises(InputError) as info:
        resolve_joint_values(None, key="region.qdot_max", joint_names=["joint0", "joint1"],
                             default=[1.0, missing], source="s")
    msg = str(info.value)
    assert "joint 'joint1' has no velocity limit in the URDF: set [region].qdot_max" in msg
    assert "joint0'" not in msg


def test_resolve_no_default_at_all() -> None:
    with pytest.raises(InputError) as info:
        resolve_joint_values(None, key="region.q_min", joint_names=["a", "b"],
                             default=None, source="s")
    msg = str(info.value)
    assert "joints 'a', 'b' have no lower position limit in the URDF" in msg
    assert "[region].q_min" in msg
    assert "continuous" in msg


def test_resolve_default_wrong_length_is_a_bug() -> None:
    with pytest.raises(ValueError):
        resolve_joint_values(None, key="region.q_min", joint_names=["a", "b"],
                             default=[1.0], source="s")


def test_resolve_from_loaded_spec(tmp_path: Path) -> None:
    spec = load_text(tmp_path, FULL)
    arr, src = resolve_joint_values(spec.region.q_min, key="region.q_min",
                                    joint_names=UR5_JOINTS, default=None, source=spec.source)
    assert src == "spec"
    assert arr.shape == (6,)


# --------------------------------------------------------------------------------------
# init_spec_text
# --------------------------------------------------------------------------------------

PLANAR = [("shoulder", -3.14159265358979, 3.14159265358979, 2.0), ("elbow", -2.5, 2.5, 3.0)]


def test_init_round_trip(tmp_path: Path) -> None:
    text = init_spec_text("planar_2link", PLANAR)
    spec = parse_spec(tomllib.loads(text), source="<init>", base_dir=tmp_path)
    assert spec.robot == "planar_2link"
    assert spec.region.q_min == (-3.14159265358979, -2.5)
    assert spec.region.q_max == (3.14159265358979, 2.5)
    assert spec.region.qdot_max == (2.0, 3.0)
    assert spec.trajectory.qddot_max == (4.0, 6.0)
    assert spec.trajectory.qdot_max is None
    assert spec.controller.kv is None
    assert spec.controller.ultimate_bound == 0.2
    # and through a file
    spec2 = load_spec(write(tmp_path, text))
    assert spec2.region == spec.region


def test_init_mentions_every_key_and_joint() -> None:
    text = init_spec_text("planar_2link", PLANAR, payload_frame="tool0")
    for path in ALL_KEYS:
        key = path.split(".")[-1]
        assert f"{key} =" in text, key
    for table in TABLE_KEYS:
        assert f"[{table}]" in text
    for name, *_ in PLANAR:
        assert any(name in line and line.lstrip().startswith("#") for line in
                   text.splitlines())
    assert "edit: your trajectories' acceleration bound" in text
    for unit in ("rad/s", "rad/s^2", "kg", "N m", "1/s", "s/sqrt(kg m^2)"):
        assert unit in text
    spec = parse_spec(tomllib.loads(text), source="<init>", base_dir=Path("."))
    assert spec.uncertainty.payload_frame == "tool0"


def _template_keys(text: str) -> list[str]:
    """Key paths the template writes, set or commented out, in order."""
    table, out = "", []
    for line in text.splitlines():
        if line.startswith("["):
            table = line[1:line.index("]")]
            continue
        m = re.match(r"(?:# )?([a-z_]+) = ", line)
        if m:
            out.append(f"{table}.{m.group(1)}" if table else m.group(1))
    return out


def test_init_writes_every_schema_key_once_in_order_and_loads() -> None:
    text = init_spec_text("planar_2link", PLANAR)
    assert _template_keys(text) == list(ALL_KEYS)
    spec = parse_spec(tomllib.loads(text), source="<init>", base_dir=Path("."))
    written = {k for k, src in spec.sources.items() if src == "spec"}
    commented = {"trajectory.qdot_max", "uncertainty.payload_frame", "controller.kv",
                 "controller.alpha", "proof.cells"}
    assert written == set(ALL_KEYS) - commented
    for path in ALL_KEYS:  # the comment is the schema's doc line
        table, _, key = path.rpartition(".")
        meta = schema.SCHEMA[table][key] if table else schema.TOP_KEYS[key]
        assert any(line.split("  # ", 1)[-1].startswith(meta.doc) for line in
                   text.splitlines() if re.match(rf"(# )?{key} = ", line)), path


def test_init_starters_of_commented_keys_are_valid() -> None:
    text = init_spec_text("planar_2link", PLANAR)
    commented = [line for line in text.splitlines() if re.match(r"# [a-z_]+ = ", line)]
    assert len(commented) == 5
    for line in commented:
        edited = text.replace(line, line[2:], 1)
        if line.startswith("# alpha = "):  # alpha replaces ultimate_bound
            edited = re.sub(r"\nultimate_bound = .*", "", edited)
        key = line[2:].split(" = ")[0]
        spec = parse_spec(tomllib.loads(edited), source="<init>", base_dir=Path("."))
        assert [p for p, src in spec.sources.items() if p.endswith("." + key)
                and src == "spec"], line


def test_init_follows_a_key_added_to_the_schema(monkeypatch: pytest.MonkeyPatch) -> None:
    new = dataclasses.replace(schema.SCHEMA["sampling"]["seed"], default=7,
                              doc="integer >= 0: a key added to the schema")
    monkeypatch.setitem(schema.SCHEMA["sampling"], "extra_seed", new)
    text = init_spec_text("planar_2link", PLANAR)
    assert "extra_seed = 7  # integer >= 0: a key added to the schema" in text
    keys = _template_keys(text)
    assert keys[keys.index("sampling.method") + 1] == "sampling.extra_seed"


def test_schema_keys_are_the_frozen_fields() -> None:
    for table, cls in (("region", Region), ("trajectory", Trajectory),
                       ("uncertainty", Uncertainty), ("controller", Controller),
                       ("sampling", Sampling)):
        assert [f.name for f in dataclasses.fields(cls)] == list(schema.SCHEMA[table])
    assert set(schema.TOP_KEYS) <= {f.name for f in dataclasses.fields(Spec)}


def test_init_lock_joints_and_odd_names(tmp_path: Path) -> None:
    joints = [*PLANAR, ("wrist", -1.0, 1.0, 4.0)]
    text = init_spec_text('my "robot"\\x.urdf', joints, lock_joints=["wrist"])
    spec = parse_spec(tomllib.loads(text), source="<init>", base_dir=tmp_path)
    assert spec.robot == 'my "robot"\\x.urdf'
    assert spec.lock_joints == ("wrist",)
    assert spec.region.qdot_max == (2.0, 3.0)  # the locked joint is not in the lists
    assert "wrist" in text


def test_init_missing_urdf_values_are_marked() -> None:
    joints = [("a", None, None, 1.0), ("b", -1.0, 1.0, None)]
    text = init_spec_text("r", joints)
    assert "EDIT" in text
    assert "nan" in text
    data = tomllib.loads(text)  # still valid TOML
    with pytest.raises(InputError) as info:
        parse_spec(data, source="<init>", base_dir=Path("."))
    assert "[region].q_min" in str(info.value)
    assert "finite" in str(info.value)


def test_toml_error_at_end_of_file(tmp_path: Path) -> None:
    err = error_for(tmp_path, 'robot = "ur5"\n[trajectory]\nqddot_max = [1, 2\n')
    assert "end of file" in str(err)
    assert "line 3" in str(err)


def test_kv_range_message_offers_removal(tmp_path: Path) -> None:
    msg = str(error_for(tmp_path, set_key("controller", "kv", "0")))
    assert "kv = 50.0, or remove the key" in msg


# -- include: gains files written by `rctcert tune` ---------------------------------------


def _write(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path


def test_include_merges_gains_and_records_source_and_hash(tmp_path: Path) -> None:
    _write(tmp_path / "gains.toml", "[controller]\nkv = 123.0\nmu = 3.0\n")
    spec = load_spec(_write(tmp_path / "s.toml", 'include = "gains.toml"\n' + MINIMAL))
    assert spec.controller.kv == 123.0 and spec.controller.mu == 3.0
    assert spec.sources["controller.kv"] == "include:gains.toml"
    digest = hashlib.sha256((tmp_path / "gains.toml").read_bytes()).hexdigest()
    assert spec.includes == (("gains.toml", digest),)


def test_include_flag_still_wins(tmp_path: Path) -> None:
    _write(tmp_path / "gains.toml", "[controller]\nkv = 123.0\n")
    spec = load_spec(_write(tmp_path / "s.toml", 'include = ["gains.toml"]\n' + MINIMAL),
                     overrides={"controller.kv": 7.0})
    assert spec.controller.kv == 7.0 and spec.sources["controller.kv"] == "flag"


@pytest.mark.parametrize(("gains", "needle"), [
    ("[controller]\nkv = 1.0\n", "set both"),
    ("[region]\nq_min = 0.0\n", "only hold a [controller] table"),
    ("[controller]\ninertia = \"diagonal\"\n", "cannot come from an included file"),
    ("[controller\nkv = 1.0\n", "not valid TOML"),
])
def test_include_errors_name_the_file_and_key(tmp_path: Path, gains: str, needle: str) -> None:
    _write(tmp_path / "gains.toml", gains)
    text = 'include = "gains.toml"\n' + MINIMAL + "[controller]\nkv = 2.0\n"
    with pytest.raises(InputError) as err:
        load_spec(_write(tmp_path / "s.toml", text))
    assert needle in str(err.value) and "gains.toml" in str(err.value)


def test_include_missing_file_and_bad_type(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="cannot read the spec file"):
        load_spec(_write(tmp_path / "s.toml", 'include = "nope.toml"\n' + MINIMAL))
    with pytest.raises(InputError, match="include must be a file name"):
        load_spec(_write(tmp_path / "t.toml", "include = 3\n" + MINIMAL))
