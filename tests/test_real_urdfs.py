"""The URDFs robotics teams actually have (issue 9), from ``init`` to a certificate.

Each pattern found in vendor and simulator files is written here as a small URDF (a
two-joint arm, a wheeled base, a four-legged tree ...) and run through the command line
the way a new user would: ``rctcert init FILE`` and ``rctcert check FILE --spec SPEC``.
Accepted patterns must give a certificate that says what was accepted
(``certificate.warnings``, ``basis.assumptions``); refused ones exit 2 with one paragraph
naming the file, the element and the fix, never a traceback.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from pathlib import Path

import pytest
from cli_output import explain
from test_bad_input import assert_bad_input
from typer.testing import Result

INERTIA = 'ixx="0.02" ixy="0" ixz="0" iyy="0.17" iyz="0" izz="0.17"'
FAST = ("-q", "--no-sdp", "--no-riccati", "--scenarios", "0", "--no-refine",
        "--samples", "32")


def inertial(mass: str = "2.0", inertia: str = INERTIA) -> str:
    return (f'<inertial><origin xyz="0.3 0 0" rpy="0 0 0"/><mass value="{mass}"/>'
            f"<inertia {inertia}/></inertial>")


def link(name: str, body: str = "") -> str:
    return f'<link name="{name}">{body}</link>'


def joint(name: str, parent: str, child: str, jtype: str = "revolute",
          limit: str = '<limit lower="-2" upper="2" velocity="3" effort="50"/>',
          extra: str = "", xyz: str = "0.6 0 0") -> str:
    return (f'<joint name="{name}" type="{jtype}"><parent link="{parent}"/>'
            f'<child link="{child}"/><origin xyz="{xyz}" rpy="0 0 0"/>'
            f'<axis xyz="0 1 0"/>{limit}{extra}</joint>')


def robot(*parts: str, head: str = '<?xml version="1.0"?>\n') -> str:
    return head + '<robot name="pattern">\n' + "\n".join(parts) + "\n</robot>\n"


def arm(base: str = "", link1: str | None = None, link2: str | None = None,
        elbow_type: str = "revolute",
        elbow_limit: str = '<limit lower="-2" upper="2" velocity="3" effort="50"/>',
        elbow_extra: str = "", more: tuple[str, ...] = ()) -> str:
    """base_link -(shoulder)- link1 -(elbow)- link2, with each part replaceable."""
    return robot(
        link("base_link", base),
        link("link1", inertial() if link1 is None else link1),
        link("link2", inertial("1.5", 'ixx="0.01" ixy="0" ixz="0" iyy="0.08" iyz="0" '
                                      'izz="0.08"') if link2 is None else link2),
        joint("shoulder", "base_link", "link1", xyz="0 0 0"),
        joint("elbow", "link1", "link2", elbow_type, elbow_limit, elbow_extra),
        *more,
    )


SPEC = """\
robot = "robot.urdf"
{top}
[trajectory]
qddot_max = 2.0
"""


@pytest.fixture
def files(tmp_path: Path) -> Callable[..., Path]:
    """Write ``robot.urdf`` and a spec naming it; return the spec path."""

    def write(urdf_text: str, top: str = "", spec: str | None = None) -> Path:
        (tmp_path / "robot.urdf").write_text(urdf_text, encoding="utf-8")
        path = tmp_path / "spec.toml"
        path.write_text(spec if spec is not None else SPEC.format(top=top), encoding="utf-8")
        return path

    return write


def certified(cli: Callable[..., Result], spec: Path, *flags: str) -> dict:
    """Run ``check`` (exit 0 expected); return the certificate."""
    out = spec.parent / "out"
    result = cli("check", spec, *FAST, "--out", out, *flags)
    assert result.exit_code == 0, explain(result)
    assert "Traceback" not in result.output
    cert = json.loads((out / "certificate.json").read_text(encoding="utf-8"))
    cert["_output"] = result.output
    return cert


def fixed_base(cert: dict) -> bool:
    return any(a.startswith("The base is fixed to the world") for a in
               cert["basis"]["assumptions"])


# -- 1. a massless root link with an inertia (pybullet's static base) --------------------


def test_static_massless_base_with_inertia_is_certified_with_a_warning(
        cli: Callable[..., Result], files: Callable[..., Path]) -> None:
    spec = files(arm(base=inertial("0.0")))
    cert = certified(cli, spec)
    (warning,) = cert["warnings"]
    assert "'base_link'" in warning and "does not enter M(q)" in warning
    assert "warning:" in cert["_output"] and "static base" in cert["_output"]
    assert fixed_base(cert)


def test_massless_moving_link_with_inertia_is_refused(
        cli: Callable[..., Result], files: Callable[..., Path]) -> None:
    spec = files(arm(link2=inertial("0.0")))
    assert_bad_input(cli("check", spec, *FAST), "robot.urdf", "link 'link2' <inertial>/<mass>",
                     "joint 'elbow'", "M(q)", "massless frame")


# -- 2. the triangle inequality, every link, warning or error ----------------------------

BAD_TRIANGLE_1 = inertial("2.0", 'ixx="0.02" ixy="0" ixz="0" iyy="0.17" iyz="0" izz="0.2261"')
BAD_TRIANGLE_2 = inertial("1.5", 'ixx="0.01" ixy="0" ixz="0" iyy="0.08" iyz="0" izz="0.0906"')


def test_triangle_inequality_is_a_warning_naming_every_link(
        cli: Callable[..., Result], files: Callable[..., Path]) -> None:
    spec = files(arm(link1=BAD_TRIANGLE_1, link2=BAD_TRIANGLE_2))
    cert = certified(cli, spec)
    (warning,) = cert["warnings"]
    assert "link 'link1' by 19 %" in warning and "link 'link2' by 0.67 %" in warning
    assert "triangle inequality" in cert["_output"]


@pytest.mark.parametrize("how", ["flag", "spec"])
def test_triangle_inequality_strict_is_an_error(how: str, cli: Callable[..., Result],
                                               files: Callable[..., Path]) -> None:
    text = arm(link1=BAD_TRIANGLE_1, link2=BAD_TRIANGLE_2)
    if how == "flag":
        result = cli("check", files(text), *FAST, "--strict-inertia")
    else:
        result = cli("check", files(text, top="strict_inertia = true"), *FAST)
    assert_bad_input(result, "robot.urdf", "link 'link1' <inertial>/<inertia>", "'link2'",
                     "by 19 %", "by 0.67 %")


# -- 3. continuous joints: [-pi, pi] by default; init lists what it cannot fill ----------


def test_init_fills_continuous_joints_and_check_certifies_them(
        cli: Callable[..., Result], files: Callable[..., Path], tmp_path: Path) -> None:
    files(arm(elbow_type="continuous", elbow_limit='<limit velocity="3" effort="50"/>'))
    spec = tmp_path / "init.toml"
    result = cli("init", tmp_path / "robot.urdf", "--out", spec)
    assert result.exit_code == 0, explain(result)
    text = spec.read_text(encoding="utf-8")
    assert "nan" not in text and f"{-math.pi!r},  # elbow" in text and "2 pi-periodic" in text
    cert = certified(cli, spec)
    assert cert["spec"]["resolved"]["region.q_max"]["value"] == [2.0, math.pi]
    assert any("'elbow'" in a and "2 pi-periodic" in a for a in cert["basis"]["assumptions"])


def test_check_defaults_a_continuous_joint_to_a_full_turn(
        cli: Callable[..., Result], files: Callable[..., Path]) -> None:
    spec = files(arm(elbow_type="continuous", elbow_limit='<limit velocity="3" effort="50"/>'))
    cert = certified(cli, spec)
    assert cert["spec"]["resolved"]["region.q_min"]["value"] == [-2.0, -math.pi]


def test_init_without_velocity_limit_lists_the_values_and_exits_1(
        cli: Callable[..., Result], files: Callable[..., Path], tmp_path: Path) -> None:
    files(arm(elbow_type="continuous", elbow_limit=""))
    result = cli("init", tmp_path / "robot.urdf", "--out", tmp_path / "init.toml")
    assert result.exit_code == 1, explain(result)
    assert "[region].qdot_max of joint 'elbow'" in result.output
    assert "[trajectory].qddot_max of joint 'elbow'" in result.output
    assert "shoulder" not in result.output.split("incomplete:")[1]
    assert (tmp_path / "init.toml").read_text(encoding="utf-8").count("  nan,  # elbow") == 2


# -- 4. kinematic-only files --------------------------------------------------------------


def test_kinematic_only_urdf_is_named_at_init_and_check(
        cli: Callable[..., Result], files: Callable[..., Path], tmp_path: Path) -> None:
    spec = files(arm(link1="", link2=""))
    result = cli("init", tmp_path / "robot.urdf")
    assert result.exit_code == 1, explain(result)
    assert "no inertial data" in result.output and "'link1', 'link2'" in result.output
    assert_bad_input(cli("check", spec, *FAST), "robot.urdf", "<inertial>",
                     "no inertial data", "'link1', 'link2'", "vendor")


def test_joint_moving_no_mass_names_the_links(cli: Callable[..., Result],
                                              files: Callable[..., Path]) -> None:
    spec = files(arm(link2=""))
    assert_bad_input(cli("check", spec, *FAST), "robot.urdf", "joint 'elbow' moves no mass",
                     "'link2'", "lock")


# -- 5. placeholder inertias --------------------------------------------------------------


def test_identical_placeholder_inertias_are_warned(cli: Callable[..., Result],
                                                  files: Callable[..., Path]) -> None:
    same = inertial("2.0", 'ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"')
    cert = certified(cli, files(arm(link1=same, link2=same)))
    assert any("same mass (2 kg)" in w and "placeholders" in w for w in cert["warnings"])


def test_distinct_inertias_give_no_warning(cli: Callable[..., Result],
                                           files: Callable[..., Path]) -> None:
    cert = certified(cli, files(arm()))
    assert cert["warnings"] == [] and fixed_base(cert)


# -- 6. mobile and legged robots; init --lock and --tip -----------------------------------


def wheeled() -> str:
    wheel = inertial("0.5", 'ixx="0.001" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.001"')
    disc = '<collision><geometry><cylinder radius="0.1" length="0.04"/></geometry></collision>'
    return arm(more=(
        link("left_wheel_link", wheel), link("caster_r", disc + wheel),
        joint("left_wheel_joint", "base_link", "left_wheel_link", "continuous",
              '<limit velocity="10" effort="5"/>', xyz="0 0.2 0"),
        joint("right_roller", "base_link", "caster_r", "continuous",
              '<limit velocity="10" effort="5"/>', xyz="0 -0.2 0"),
    ))


def test_wheels_are_warned_and_init_lock_removes_them(
        cli: Callable[..., Result], files: Callable[..., Path], tmp_path: Path) -> None:
    spec = files(wheeled())
    cert = certified(cli, spec)
    assert any("'left_wheel_joint', 'right_roller' look like wheels" in w
               for w in cert["warnings"]) and fixed_base(cert)
    out = tmp_path / "locked.toml"
    result = cli("init", tmp_path / "robot.urdf", "--lock", "left_wheel_joint,right_roller",
                 "--out", out)
    assert result.exit_code == 0, explain(result)
    assert 'lock_joints = ["left_wheel_joint", "right_roller"]' in out.read_text()
    cert = certified(cli, out)
    assert cert["robot"]["joints"] == ["shoulder", "elbow"]
    assert not any("wheels" in w for w in cert["warnings"])


def legged() -> str:
    parts = [link("trunk", inertial("8.0", 'ixx="0.1" ixy="0" ixz="0" iyy="0.2" iyz="0" '
                                           'izz="0.25"'))]
    for leg in ("FL", "FR", "HL", "HR"):
        parts += [link(f"{leg}_thigh", inertial("1.0")), link(f"{leg}_calf", inertial("0.5")),
                  joint(f"{leg}_hip", "trunk", f"{leg}_thigh", xyz="0.2 0.1 0"),
                  joint(f"{leg}_knee", f"{leg}_thigh", f"{leg}_calf")]
    return robot(*parts)


def test_legged_tree_is_warned_and_init_tip_selects_one_leg(
        cli: Callable[..., Result], files: Callable[..., Path], tmp_path: Path) -> None:
    files(legged())
    out = tmp_path / "leg.toml"
    result = cli("init", tmp_path / "robot.urdf", "--tip", "FR_calf", "--out", out)
    assert result.exit_code == 0, explain(result)
    text = out.read_text(encoding="utf-8")
    assert ('lock_joints = ["FL_hip", "FL_knee", "HL_hip", "HL_knee", "HR_hip", "HR_knee"]'
            in text) and 'payload_frame = "FR_calf"' in text
    cert = certified(cli, out)
    assert cert["robot"]["joints"] == ["FR_hip", "FR_knee"]
    assert not any("legged" in w for w in cert["warnings"])
    whole = tmp_path / "whole.toml"
    result = cli("init", tmp_path / "robot.urdf", "--out", whole)
    assert result.exit_code == 0 and "looks legged" in result.output, explain(result)


def test_init_tip_unknown_link(cli: Callable[..., Result], files: Callable[..., Path],
                               tmp_path: Path) -> None:
    files(legged())
    assert_bad_input(cli("init", tmp_path / "robot.urdf", "--tip", "FR_calve"),
                     "robot.urdf", "--tip", "'FR_calve'", "Did you mean 'FR_calf'")


# -- 8. blank lines before <?xml ?> -------------------------------------------------------


def test_blank_lines_before_the_xml_declaration(cli: Callable[..., Result],
                                                files: Callable[..., Path]) -> None:
    cert = certified(cli, files(robot(link("base_link"), link("link1", inertial()),
                                      joint("shoulder", "base_link", "link1", xyz="0 0 0"),
                                      head='\n  \n<?xml version="1.0"?>\n')))
    assert cert["robot"]["joints"] == ["shoulder"]


def test_error_line_numbers_count_the_blank_lines(cli: Callable[..., Result],
                                                  files: Callable[..., Path]) -> None:
    spec = files('\n\n<?xml version="1.0"?>\n<robot name="x">\n<link name="a">\n</robot>\n')
    assert_bad_input(cli("check", spec, *FAST), "robot.urdf", "not well-formed", "line 6")


# -- 9. smaller: Bullet's unlimited, urdfdom's stderr, exact zeros -------------------------


def test_bullet_unlimited_revolute_is_read_as_unlimited(
        cli: Callable[..., Result], files: Callable[..., Path]) -> None:
    spec = files(arm(elbow_limit='<limit lower="1" upper="-1" velocity="3" effort="50"/>'))
    cert = certified(cli, spec)
    (warning,) = cert["warnings"]
    assert "Bullet" in warning and "'elbow'" in warning and "swap" not in warning
    assert cert["spec"]["resolved"]["region.q_min"]["value"] == [-2.0, -math.pi]


def test_urdfdom_stderr_does_not_leak(cli: Callable[..., Result], files: Callable[..., Path],
                                      capfd: pytest.CaptureFixture[str]) -> None:
    meshless = '<visual><geometry><mesh/></geometry></visual>' + inertial()
    spec = files(arm(link1=meshless))
    cert = certified(cli, spec)
    captured = capfd.readouterr()
    for text in (captured.out, captured.err, cert["_output"]):
        assert "Could not parse visual element" not in text
        assert "Mesh must contain a filename" not in text


def test_zero_uncertainty_gives_exact_zeros(cli: Callable[..., Result],
                                            files: Callable[..., Path]) -> None:
    # Three links and a skewed inertia, so that summing per-body Christoffel symbols would
    # round (the sum of the bodies' symbols differs from the symbols of the sum).
    skew = inertial("1.3", 'ixx="0.031" ixy="0.0017" ixz="-0.0023" iyy="0.047" iyz="0.0011" '
                           'izz="0.029"')
    text = arm(link2=skew, more=(link("link3", skew),
                                 joint("wrist", "link2", "link3", xyz="0.4 0.1 0.05")))
    cert = certified(cli, files(text), "--refine")
    assert cert["bounds"]["dC_max"]["value"] == 0.0
    assert cert["bounds"]["w_max"]["value"] == 0.0


# -- issue 8 section 5: deep XML and mimic joints -----------------------------------------


def test_deeply_nested_xml_is_refused(cli: Callable[..., Result],
                                      files: Callable[..., Path]) -> None:
    depth = 5000
    deep = "<visual>" + "<g>" * depth + "</g>" * depth + "</visual>"
    spec = files(arm(link1=deep + inertial()))
    assert_bad_input(cli("check", spec, *FAST), "robot.urdf", "levels deep", "<g>")


@pytest.mark.parametrize(("target", "needles"), [
    ("ghost", ("does not exist", "'shoulder', 'elbow'")),
    ("elbow", ("names the joint itself",)),
])
def test_bad_mimic_is_refused(target: str, needles: tuple[str, ...],
                              cli: Callable[..., Result], files: Callable[..., Path]) -> None:
    spec = files(arm(elbow_extra=f'<mimic joint="{target}" multiplier="1"/>'))
    assert_bad_input(cli("check", spec, *FAST), "robot.urdf", "joint 'elbow' <mimic>",
                     f'joint="{target}"', *needles)


def test_valid_mimic_is_certified_as_an_independent_joint(
        cli: Callable[..., Result], files: Callable[..., Path]) -> None:
    spec = files(arm(elbow_extra='<mimic joint="shoulder" multiplier="-2" offset="0.1"/>'))
    cert = certified(cli, spec)
    assert cert["robot"]["joints"] == ["shoulder", "elbow"]
    assert any("'elbow' follows 'shoulder'" in w for w in cert["warnings"])
    assert any("'elbow' (q = -2 q_shoulder + 0.1" in a and "independent" in a
               for a in cert["basis"]["assumptions"])


def test_too_many_moving_joints_is_bad_input_not_a_memory_error(
        cli: Callable[..., Result], files: Callable[..., Path]) -> None:
    """PR2's 30 joints used to allocate 120 GB of velocity vertices and die in numpy."""
    parts = [link("l0")]
    for i in range(22):
        parts += [link(f"l{i + 1}", inertial("0.5")),
                  joint(f"j{i}", f"l{i}", f"l{i + 1}", xyz="0.1 0 0")]
    assert_bad_input(cli("check", files(robot(*parts)), *FAST), "spec.toml", "lock_joints",
                     "22 unlocked joints", "--tip")


def test_triangle_inequality_on_the_static_base_is_ignored(
        cli: Callable[..., Result], files: Callable[..., Path]) -> None:
    rod = inertial("3.0", 'ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="3e-06"')
    cert = certified(cli, files(arm(base=rod)))
    assert cert["warnings"] == []


def test_a_locked_mimic_joint_gives_no_mimic_warning(cli: Callable[..., Result],
                                                     files: Callable[..., Path]) -> None:
    text = arm(elbow_extra='<mimic joint="shoulder"/>')
    cert = certified(cli, files(text, top='lock_joints = ["elbow"]'))
    assert not any("mimic" in w for w in cert["warnings"])
    assert not any("Mimic" in a for a in cert["basis"]["assumptions"])
