"""Every class of bad input, through the command line: exit 2, one paragraph, no traceback.

Each case asserts that the message names the file (or the key path) and the offending
element or key. The URDFs are mutations of one small valid two-link template, referenced
from a spec with ``robot = "arm.urdf"``.
"""

from __future__ import annotations

import contextlib
import os
import signal
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
from cli_output import explain
from typer.testing import Result

# --------------------------------------------------------------------------------------
# Helpers
# --------------------------------------------------------------------------------------


def assert_bad_input(result: Result, *needles: str, out: Path | None = None) -> None:
    """Exit 2, a single ``error:`` paragraph naming every needle, no traceback."""
    report = explain(result)
    exc = result.exception
    assert exc is None or isinstance(exc, SystemExit), report
    assert result.exit_code == 2, report
    text = result.output
    assert "Traceback" not in text, report
    assert text.startswith("error:"), report
    assert "\n\n" not in text.strip(), "more than one paragraph:\n" + report
    for needle in needles:
        assert needle in text, f"{needle!r} is not in the message\n{report}"
    if out is not None:
        assert not (out / "certificate.json").exists(), "a certificate was written"


@contextlib.contextmanager
def deadline(seconds: int) -> Iterator[None]:
    """Fail (instead of hanging the suite) if the body blocks, e.g. opening a FIFO."""

    def on_alarm(signum: int, frame: object) -> None:
        raise TimeoutError(f"rctcert blocked for more than {seconds} s")

    old = signal.signal(signal.SIGALRM, on_alarm)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


# --------------------------------------------------------------------------------------
# The URDF template and the spec that uses it
# --------------------------------------------------------------------------------------

URDF_TEMPLATE = """\
<?xml version="1.0"?>
<robot name="arm"{robot_attrs}>
  <link name="base_link"/>
  <link name="link1">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="{m1}"/>
      <inertia {i1}/>
    </inertial>
  </link>
  <link name="link2">
    {link2_inertial}
  </link>
  <link name="tool0"/>
  <joint name="shoulder" type="{shoulder_type}">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.0" upper="3.0" velocity="2.0" effort="100"/>
  </joint>
  <joint name="elbow" type="{elbow_type}">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="1.0 0 0" rpy="0 0 0"/>
    <axis xyz="{elbow_axis}"/>
    {elbow_limit}
  </joint>
  <joint name="tool_joint" type="fixed">
    <parent link="link2"/>
    <child link="tool0"/>
    <origin xyz="0.8 0 0" rpy="0 0 0"/>
  </joint>
{extra}</robot>
{after}"""

URDF_DEFAULTS = {
    "robot_attrs": "",
    "m1": "2.0",
    "i1": 'ixx="0.001" ixy="0" ixz="0" iyy="0.17" iyz="0" izz="0.17"',
    "link2_inertial": (
        '<inertial><origin xyz="0.4 0 0" rpy="0 0 0"/><mass value="1.5"/>'
        '<inertia ixx="0.001" ixy="0" ixz="0" iyy="0.08" iyz="0" izz="0.08"/></inertial>'),
    "shoulder_type": "revolute",
    "elbow_type": "revolute",
    "elbow_axis": "0 1 0",
    "elbow_limit": '<limit lower="-2.5" upper="2.5" velocity="3.0" effort="50"/>',
    "extra": "",
    "after": "",
}


def urdf(**changes: str) -> str:
    """The template with some fields changed."""
    unknown = set(changes) - set(URDF_DEFAULTS)
    assert not unknown, unknown
    return URDF_TEMPLATE.format(**{**URDF_DEFAULTS, **changes})


URDF_SPEC = """\
robot = "arm.urdf"

[trajectory]
qddot_max = 2.0

[sampling]
samples = 64
"""


@pytest.fixture
def arm(tmp_path: Path) -> Callable[..., Path]:
    """Write ``arm.urdf`` (the template with changes) and a spec using it; return the spec."""

    def write(urdf_text: str | None = None, spec_text: str = URDF_SPEC) -> Path:
        if urdf_text is not None:
            (tmp_path / "arm.urdf").write_text(urdf_text, encoding="utf-8")
        spec = tmp_path / "spec.toml"
        spec.write_text(spec_text, encoding="utf-8")
        return spec

    return write


def test_template_is_valid(cli: Callable[..., Result], arm: Callable[..., Path],
                           tmp_path: Path) -> None:
    spec = arm(urdf())
    result = cli("check", spec, "-q", "--out", tmp_path / "out")
    assert result.exit_code == 0, explain(result)
    assert (tmp_path / "out" / "certificate.json").is_file()


# --------------------------------------------------------------------------------------
# Bad URDFs
# --------------------------------------------------------------------------------------

XACRO_NS = ' xmlns:xacro="http://www.ros.org/wiki/xacro"'

BAD_URDFS = {
    # id: (changes, needles besides the file name)
    "broken-xml": ({"extra": '  <link name="oops"\n'}, ("not well-formed XML", "line 35")),
    "unclosed-tag": ({"extra": "  <link name=\"dangling\">\n"}, ("XML", "line ")),
    "cycle": ({"extra": '  <joint name="loop" type="fixed"><parent link="tool0"/>'
                        '<child link="base_link"/></joint>\n'},
              ("cycle", "'loop'")),
    "two-parents": ({"extra": '  <joint name="again" type="fixed"><parent link="base_link"/>'
                              '<child link="link2"/></joint>\n'},
                    ("link 'link2'", "'again'", "cycle")),
    "negative-mass": ({"m1": "-2.0"}, ("link 'link1'", "<mass>", "-2.0", "negative")),
    "unparseable-mass": ({"m1": "heavy"}, ("link 'link1'", "<mass>", '"heavy"')),
    "nan-mass": ({"m1": "nan"}, ("link 'link1'", "<mass>", '"nan"')),
    "revolute-without-limit": ({"elbow_limit": ""}, ("joint 'elbow'", "<limit>")),
    "zero-axis": ({"elbow_axis": "0 0 0"}, ("joint 'elbow' <axis>", "0 0 0")),
    "bad-axis": ({"elbow_axis": "0 1"}, ("joint 'elbow' <axis>", '"0 1"')),
    "floating-joint": ({"shoulder_type": "floating"}, ("joint 'shoulder'", "floating")),
    "planar-joint": ({"shoulder_type": "planar"}, ("joint 'shoulder'", "planar")),
    "unknown-joint-type": ({"elbow_type": "hinge"}, ("joint 'elbow'", "hinge")),
    "xacro-expression": ({"m1": "${m1}"}, ("link 'link1'", "${m1}", "xacro")),
    "xacro-element": ({"robot_attrs": XACRO_NS,
                       "extra": '  <xacro:property name="l1" value="1.0"/>\n'},
                      ("<xacro:property>", "xacro")),
    "xacro-no-namespace": ({"extra": '  <xacro:property name="l1" value="1.0"/>\n'},
                           ("xacro", "line ")),
    "two-robot-elements": ({"after": '<robot name="second"><link name="a"/></robot>\n'},
                           ("<robot>", "line ")),
    "two-root-links": ({"extra": '  <link name="orphan"/>\n'},
                       ("link 'orphan'", "'base_link'", "root")),
    "non-psd-inertia": ({"i1": 'ixx="-0.1" ixy="0" ixz="0" iyy="0.17" iyz="0" izz="0.17"'},
                        ("link 'link1' <inertial>/<inertia>", "positive semi-definite",
                         'ixx=-0.1')),
    "missing-inertia-attribute": ({"i1": 'ixx="0.001" ixy="0" ixz="0" iyy="0.17" iyz="0"'},
                                  ("link 'link1' <inertial>/<inertia>", "izz")),
    "massless-subtree": ({"link2_inertial": ""}, ("positive definite", "'elbow'", "<inertial>")),
    "duplicate-joint": ({"extra": '  <link name="extra_link"/>\n  <joint name="elbow" '
                                  'type="fixed"><parent link="tool0"/>'
                                  '<child link="extra_link"/></joint>\n'},
                        ("joint 'elbow'", "unique")),
    "missing-child-link": ({"extra": '  <joint name="ghost_joint" type="fixed">'
                                     '<parent link="tool0"/><child link="ghost"/></joint>\n'},
                           ("joint 'ghost_joint' <child>", '"ghost"')),
    "doctype": ({"after": ""}, ()),  # replaced below: a DOCTYPE must come first
    "markup-in-link-name": ({"extra": '  <link name="[/x]"/>\n  <link name="[/x]"/>\n'},
                            ("link '[/x]'",)),
}


def _bad_urdf_text(case: str) -> str:
    changes, _ = BAD_URDFS[case]
    text = urdf(**changes)
    if case == "doctype":
        text = text.replace('<?xml version="1.0"?>\n',
                            '<?xml version="1.0"?>\n<!DOCTYPE robot [<!ENTITY m "2.0">]>\n')
    return text


@pytest.mark.parametrize("case", list(BAD_URDFS))
def test_bad_urdf(case: str, cli: Callable[..., Result], arm: Callable[..., Path],
                  tmp_path: Path) -> None:
    spec = arm(_bad_urdf_text(case))
    needles = BAD_URDFS[case][1] + (("<!DOCTYPE",) if case == "doctype" else ())
    out = tmp_path / "out"
    result = cli("check", spec, "-q", "--out", out)
    assert_bad_input(result, "arm.urdf", *needles, out=out)


def test_urdf_missing_file(cli: Callable[..., Result], arm: Callable[..., Path],
                           tmp_path: Path) -> None:
    spec = arm(None, URDF_SPEC.replace("arm.urdf", "missing.urdf"))
    out = tmp_path / "out"
    assert_bad_input(cli("check", spec, "-q", "--out", out), "missing.urdf", "no such file",
                     out=out)


def test_urdf_is_a_directory(cli: Callable[..., Result], arm: Callable[..., Path],
                             tmp_path: Path) -> None:
    (tmp_path / "arm.urdf").mkdir()
    spec = arm(None)
    assert_bad_input(cli("check", spec, "-q", "--out", tmp_path / "out"), "arm.urdf",
                     "directory")


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs POSIX FIFOs")
def test_urdf_is_a_fifo(cli: Callable[..., Result], arm: Callable[..., Path],
                        tmp_path: Path) -> None:
    os.mkfifo(tmp_path / "arm.urdf")
    spec = arm(None)
    with deadline(30):
        result = cli("check", spec, "-q", "--out", tmp_path / "out")
    assert_bad_input(result, "arm.urdf", "not a regular file")


def test_urdf_not_utf8(cli: Callable[..., Result], arm: Callable[..., Path],
                       tmp_path: Path) -> None:
    (tmp_path / "arm.urdf").write_bytes(urdf(m1="2.0").encode("utf-8").replace(
        b'name="arm"', b'name="arm\xff"'))
    spec = arm(None)
    assert_bad_input(cli("check", spec, "-q", "--out", tmp_path / "out"), "arm.urdf",
                     "UTF-8")


def test_urdf_not_a_robot(cli: Callable[..., Result], arm: Callable[..., Path],
                          tmp_path: Path) -> None:
    spec = arm('<?xml version="1.0"?>\n<sdf version="1.6"><model name="m"/></sdf>\n')
    assert_bad_input(cli("check", spec, "-q", "--out", tmp_path / "out"), "arm.urdf",
                     "<sdf>")


# --------------------------------------------------------------------------------------
# Bad specs
# --------------------------------------------------------------------------------------

HEAD = 'robot = "arm.urdf"\n'
TRAJ = "[trajectory]\nqddot_max = 2.0\n"
SAMP = "[sampling]\nsamples = 64\n"

BAD_SPECS = {
    # id: (spec text, needles besides the spec file name)
    "unknown-top-level-key": (HEAD + 'colour = "red"\n' + TRAJ,
                              ("colour", "top-level")),
    "top-level-key-misplaced": (HEAD + TRAJ + "mass_scale = 0.1\n",
                                ("[trajectory].mass_scale", "[uncertainty]")),
    "unknown-table": (HEAD + TRAJ + "[extras]\nx = 1\n", ("[extras]",)),
    "table-as-scalar": (HEAD + "region = 3\n" + TRAJ, ("[region]",)),
    "top-level-key-as-table": (TRAJ + "[robot]\nname = \"arm.urdf\"\n", ("robot",)),
    "missing-robot": (TRAJ, ("robot",)),
    "kv-string": (HEAD + TRAJ + '[controller]\nkv = "fast"\n',
                  ("[controller].kv", '"fast"')),
    "kv-quoted-number": (HEAD + TRAJ + '[controller]\nkv = "50"\n',
                         ("[controller].kv", '"50"', "quotes")),
    "kv-zero": (HEAD + TRAJ + "[controller]\nkv = 0.0\n", ("[controller].kv", "> 0")),
    "kv-inf": (HEAD + TRAJ + "[controller]\nkv = inf\n", ("[controller].kv", "finite")),
    "samples-float": (HEAD + TRAJ + "[sampling]\nsamples = 64.0\n",
                      ("[sampling].samples", "integer")),
    "samples-too-few": (HEAD + TRAJ + "[sampling]\nsamples = 1\n",
                        ("[sampling].samples", ">= 2")),
    "seed-negative": (HEAD + TRAJ + "[sampling]\nseed = -1\n", ("[sampling].seed",)),
    "samples-bool": (HEAD + TRAJ + "[sampling]\nsamples = true\n",
                     ("[sampling].samples", "boolean")),
    "lock-joints-string": ('robot = "arm.urdf"\nlock_joints = "elbow"\n' + TRAJ,
                           ("lock_joints", '"elbow"')),
    "description-number": (HEAD + "description = 3\n" + TRAJ, ("description",)),
    "mass-scale-negative": (HEAD + TRAJ + "[uncertainty]\nmass_scale = -0.1\n",
                            ("[uncertainty].mass_scale", "-0.1")),
    "mass-scale-one": (HEAD + TRAJ + "[uncertainty]\nmass_scale = 1.0\n",
                       ("[uncertainty].mass_scale", "< 1")),
    "payload-mass-reversed": (HEAD + TRAJ + "[uncertainty]\npayload_mass = [2.0, 1.0]\n",
                              ("[uncertainty].payload_mass", "lo > hi")),
    "payload-mass-three": (HEAD + TRAJ + "[uncertainty]\npayload_mass = [0.0, 1.0, 2.0]\n",
                           ("[uncertainty].payload_mass", "3 entries")),
    "friction-negative-entry": (HEAD + TRAJ + "[uncertainty]\nviscous_friction = [0.1, -1]\n",
                                ("[uncertainty].viscous_friction", "entry 2")),
    "armature-negative-entry": (HEAD + "armature = [0.1, -0.1]\n" + TRAJ,
                                ("armature", "entry 2", ">= 0")),
    "armature-wrong-length": (HEAD + "armature = [0.1, 0.1, 0.1]\n" + TRAJ,
                              ("armature", "3 entries", "2 joints")),
    "armature-in-a-table": (HEAD + TRAJ + "[uncertainty]\narmature = 0.1\n",
                            ("[uncertainty].armature", "top-level")),
    "qdot-max-wrong-length": (HEAD + "[region]\nqdot_max = [1.0, 1.5, 2.0]\n" + TRAJ,
                              ("[region].qdot_max", "3 entries", "2 joints", "shoulder",
                               "elbow")),
    "qddot-max-wrong-length": (HEAD + "[trajectory]\nqddot_max = [2.0]\n",
                               ("[trajectory].qddot_max", "1 entry", "2 joints")),
    "qdot-max-empty-list": (HEAD + "[region]\nqdot_max = []\n" + TRAJ,
                            ("[region].qdot_max", "empty")),
    "qdot-max-nan-entry": (HEAD + "[region]\nqdot_max = [1.0, nan]\n" + TRAJ,
                           ("[region].qdot_max", "entry 2")),
    "q-min-above-q-max": (HEAD + "[region]\nq_min = 1.0\nq_max = -1.0\n" + TRAJ,
                          ("[region].q_min", "q_max")),
    "q-min-above-urdf-upper": (HEAD + "[region]\nq_min = 2.8\n" + TRAJ,
                               ("[region].q_min", "joint 'elbow'", "q_max = 2.5")),
    "missing-qddot-max": (HEAD + "[trajectory]\nqdot_max = 1.0\n",
                          ("[trajectory].qddot_max", "required")),
    "missing-trajectory-table": (HEAD + SAMP, ("[trajectory].qddot_max", "required")),
    "bad-enum-inertia": (HEAD + TRAJ + '[controller]\ninertia = "exact"\n',
                         ("[controller].inertia", '"exact"', '"nominal"')),
    "bad-enum-theorem": (HEAD + TRAJ + '[controller]\ntheorem = "livng"\n',
                         ("[controller].theorem", '"livng"', '"living"')),
    "bad-enum-method": (HEAD + TRAJ + '[sampling]\nmethod = "halton"\n',
                        ("[sampling].method", '"halton"', '"sobol"')),
    "alpha-and-ultimate-bound": (HEAD + TRAJ + "[controller]\nalpha = 1.5\n"
                                 "ultimate_bound = 0.2\n",
                                 ("[controller].alpha", "ultimate_bound")),
    "toml-syntax-error": (HEAD + TRAJ + "[controller]\nkv = = 3\n",
                          ("TOML", "line 5", "kv = = 3")),
    "toml-unclosed-list": (HEAD + "[trajectory]\nqddot_max = [2.0, 2.0\n",
                           ("TOML", "line ")),
    "toml-duplicate-key": (HEAD + TRAJ + "[controller]\nkv = 3.0\nkv = 4.0\n",
                           ("TOML", "line ")),
    "lock-unknown-joint": ('robot = "arm.urdf"\nlock_joints = ["wrist"]\n' + TRAJ,
                           ("lock_joints", "'wrist'", "shoulder", "elbow")),
    "lock-every-joint": ('robot = "arm.urdf"\nlock_joints = ["shoulder", "elbow"]\n' + TRAJ,
                         ("lock_joints",)),
    "lock-joint-twice": ('robot = "arm.urdf"\nlock_joints = ["elbow", "elbow"]\n' + TRAJ,
                         ("lock_joints", '"elbow"', "twice")),
    "payload-frame-unknown": (HEAD + TRAJ + '[uncertainty]\npayload_frame = "gripper"\n',
                              ("[uncertainty].payload_frame", "'gripper'", "tool0")),
    "payload-frame-empty": (HEAD + TRAJ + '[uncertainty]\npayload_frame = ""\n',
                            ("[uncertainty].payload_frame", "empty")),
    "unknown-robot-name": ('robot = "ur55"\n' + TRAJ, ("robot", "'ur55'", "ur5")),
    "markup-in-key": (HEAD + '"[/bold]" = 1\n' + TRAJ, ("[/bold]",)),
}

UNKNOWN_KEY_TABLES = ("region", "trajectory", "uncertainty", "controller", "sampling", "proof")


@pytest.mark.parametrize("case", list(BAD_SPECS))
def test_bad_spec(case: str, cli: Callable[..., Result], arm: Callable[..., Path],
                  tmp_path: Path) -> None:
    text, needles = BAD_SPECS[case]
    spec = arm(urdf(), text)
    out = tmp_path / "out"
    assert_bad_input(cli("check", spec, "-q", "--out", out), "spec.toml", *needles, out=out)


@pytest.mark.parametrize("table", UNKNOWN_KEY_TABLES)
def test_unknown_key_in_each_table(table: str, cli: Callable[..., Result],
                                   arm: Callable[..., Path], tmp_path: Path) -> None:
    text = HEAD + TRAJ + f"[{table}]\nbogus_key = 1\n"
    if table == "trajectory":
        text = HEAD + "[trajectory]\nqddot_max = 2.0\nbogus_key = 1\n"
    spec = arm(urdf(), text)
    out = tmp_path / "out"
    assert_bad_input(cli("check", spec, "-q", "--out", out), "spec.toml",
                     f"[{table}].bogus_key", "'bogus_key'", out=out)


def test_spec_not_utf8(cli: Callable[..., Result], arm: Callable[..., Path],
                       tmp_path: Path) -> None:
    spec = arm(urdf())
    spec.write_bytes(HEAD.encode() + b'description = "caf\xe9"\n' + TRAJ.encode())
    assert_bad_input(cli("check", spec, "-q", "--out", tmp_path / "out"), "spec.toml",
                     "UTF-8")


def test_spec_file_name_with_brackets_is_shown_verbatim(cli: Callable[..., Result],
                                                        arm: Callable[..., Path],
                                                        tmp_path: Path) -> None:
    arm(urdf())
    spec = tmp_path / "arm[v2].toml"
    spec.write_text(HEAD + TRAJ + "[controller]\nkv = -1.0\n", encoding="utf-8")
    assert_bad_input(cli("check", spec, "-q", "--out", tmp_path / "out"), "arm[v2].toml",
                     "kv")


# --------------------------------------------------------------------------------------
# Values the URDF cannot supply
# --------------------------------------------------------------------------------------


def test_unlimited_prismatic_joint_without_region_range(cli: Callable[..., Result],
                                                        arm: Callable[..., Path],
                                                        tmp_path: Path) -> None:
    """Bullet's lower > upper on a prismatic joint: no periodic default, the spec must say."""
    spec = arm(urdf(elbow_type="prismatic", elbow_axis="1 0 0",
                    elbow_limit='<limit lower="1" upper="-1" velocity="3.0" effort="50"/>'))
    out = tmp_path / "out"
    assert_bad_input(cli("check", spec, "-q", "--out", out), "spec.toml", "'elbow'",
                     "[region].q_min", out=out)


def test_continuous_joint_with_region_range_is_accepted(cli: Callable[..., Result],
                                                        arm: Callable[..., Path],
                                                        tmp_path: Path) -> None:
    text = HEAD + "[region]\nq_min = [-3.0, -3.1]\nq_max = [3.0, 3.1]\n" + TRAJ + SAMP
    spec = arm(urdf(elbow_type="continuous",
                    elbow_limit='<limit velocity="3.0" effort="50"/>'), text)
    result = cli("check", spec, "-q", "--out", tmp_path / "out")
    assert result.exit_code == 0, explain(result)


def test_zero_velocity_limit_without_region_qdot_max(cli: Callable[..., Result],
                                                     arm: Callable[..., Path],
                                                     tmp_path: Path) -> None:
    spec = arm(urdf(elbow_limit='<limit lower="-2.5" upper="2.5" velocity="0" effort="50"/>'))
    out = tmp_path / "out"
    assert_bad_input(cli("check", spec, "-q", "--out", out), "spec.toml", "'elbow'",
                     "velocity", "[region].qdot_max", out=out)


def test_zero_velocity_limit_with_region_qdot_max_is_accepted(
        cli: Callable[..., Result], arm: Callable[..., Path], tmp_path: Path) -> None:
    text = HEAD + "[region]\nqdot_max = 1.0\n" + TRAJ + SAMP
    spec = arm(urdf(elbow_limit='<limit lower="-2.5" upper="2.5" velocity="0" effort="50"/>'),
               text)
    result = cli("check", spec, "-q", "--out", tmp_path / "out")
    assert result.exit_code == 0, explain(result)


# --------------------------------------------------------------------------------------
# The command line itself
# --------------------------------------------------------------------------------------


def test_target_not_a_spec(cli: Callable[..., Result], tmp_path: Path) -> None:
    out = tmp_path / "out"
    assert_bad_input(cli("check", "notatoml", "--out", out), "'notatoml'", "--spec",
                     out=out)


def test_spec_file_does_not_exist(cli: Callable[..., Result], tmp_path: Path) -> None:
    missing = tmp_path / "nope.toml"
    assert_bad_input(cli("check", missing, "-q", "--out", tmp_path / "out"), "nope.toml",
                     "cannot read")


def test_spec_option_does_not_exist(cli: Callable[..., Result], tmp_path: Path) -> None:
    missing = tmp_path / "nope.toml"
    out = tmp_path / "out"
    assert_bad_input(cli("check", "planar_2link", "--spec", missing, "-q", "--out", out),
                     "nope.toml", "cannot read", out=out)


def test_spec_option_is_a_directory(cli: Callable[..., Result], tmp_path: Path) -> None:
    assert_bad_input(cli("check", "planar_2link", "--spec", tmp_path, "-q", "--out",
                         tmp_path / "out"), str(tmp_path), "cannot read")


def test_robot_argument_unknown(cli: Callable[..., Result], arm: Callable[..., Path],
                                tmp_path: Path) -> None:
    spec = arm(None, TRAJ)
    assert_bad_input(cli("check", "nosuchrobot", "--spec", spec, "-q", "--out",
                         tmp_path / "out"), "'nosuchrobot'", "planar_2link")


def test_robot_argument_missing_urdf(cli: Callable[..., Result], arm: Callable[..., Path],
                                     tmp_path: Path) -> None:
    spec = arm(None, TRAJ)
    assert_bad_input(cli("check", tmp_path / "gone.urdf", "--spec", spec, "-q", "--out",
                         tmp_path / "out"), "gone.urdf", "no such file")


def test_out_is_an_existing_file(cli: Callable[..., Result], arm: Callable[..., Path],
                                 tmp_path: Path) -> None:
    spec = arm(urdf())
    out = tmp_path / "taken"
    out.write_text("not a folder\n", encoding="utf-8")
    assert_bad_input(cli("check", spec, "-q", "--out", out), "taken")


def test_init_out_in_missing_folder(cli: Callable[..., Result], tmp_path: Path) -> None:
    out = tmp_path / "no" / "such" / "folder" / "f.toml"
    assert_bad_input(cli("init", "planar_2link", "--out", out), "f.toml")


def test_init_bad_urdf(cli: Callable[..., Result], tmp_path: Path) -> None:
    path = tmp_path / "arm.urdf"
    path.write_text(urdf(m1="-2.0"), encoding="utf-8")
    assert_bad_input(cli("init", path, "--out", tmp_path / "f.toml"), "arm.urdf",
                     "link 'link1'", "<mass>")
    assert not (tmp_path / "f.toml").exists()


def test_unparseable_flag_is_a_usage_error(cli: Callable[..., Result], arm: Callable[..., Path],
                                           tmp_path: Path) -> None:
    spec = arm(urdf())
    result = cli("check", spec, "--samples", "many", "-q", "--out", tmp_path / "out")
    assert result.exit_code == 2, explain(result)
    assert "--samples" in result.output and "Traceback" not in result.output, explain(result)


BAD_FLAGS = {
    "samples-one": (("--samples", "1"), ("[sampling].samples", "command line")),
    "seed-negative": (("--seed", "-1"), ("[sampling].seed", "command line")),
    "kv-negative": (("--kv", "-5"), ("[controller].kv", "command line")),
    "kv-nan": (("--kv", "nan"), ("[controller].kv", "command line")),
    "mu-zero": (("--mu", "0"), ("[controller].mu", "command line")),
    "theorem-unknown": (("--theorem", "newest"), ("[controller].theorem", '"newest"')),
}


@pytest.mark.parametrize("case", list(BAD_FLAGS))
def test_bad_flag_value(case: str, cli: Callable[..., Result], arm: Callable[..., Path],
                        tmp_path: Path) -> None:
    flags, needles = BAD_FLAGS[case]
    spec = arm(urdf(), URDF_SPEC)
    out = tmp_path / "out"
    assert_bad_input(cli("check", spec, *flags, "-q", "--out", out), *needles, out=out)
