"""Tests of rctcert.robot.urdf: every class of bad URDF is refused with a useful message."""

from __future__ import annotations

import os
from pathlib import Path

import pinocchio as pin
import pytest

from rctcert.errors import InputError
from rctcert.robot.catalog import BUNDLED, bundled
from rctcert.robot.sandbox import probe_load
from rctcert.robot.urdf.normalize import normalized_urdf
from rctcert.robot.urdf.read import read_urdf
from rctcert.robot.urdf.validate import MAX_LINKS, MAX_MOVABLE_JOINTS

INERTIA = 'ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"'
LIMIT = '<limit lower="-1.5" upper="1.5" velocity="2.0" effort="10"/>'


def link(name: str, mass: str = "1.0", inertia: str = INERTIA) -> str:
    return (f'<link name="{name}"><inertial><origin xyz="0 0 0.1" rpy="0 0 0"/>'
            f'<mass value="{mass}"/><inertia {inertia}/></inertial></link>')


def joint(name: str, parent: str, child: str, jtype: str = "revolute",
          axis: str = '<axis xyz="0 0 1"/>', limit: str = LIMIT) -> str:
    return (f'<joint name="{name}" type="{jtype}"><parent link="{parent}"/>'
            f'<child link="{child}"/><origin xyz="0 0 0.2" rpy="0 0 0"/>{axis}{limit}</joint>')


def robot(*parts: str, name: str = "test_arm") -> str:
    return f'<?xml version="1.0"?>\n<robot name="{name}">\n' + "\n".join(parts) + "\n</robot>\n"


def valid_parts() -> list[str]:
    """A small valid arm: base -> shoulder -> link1 -> elbow -> link2 -> (fixed) tool0."""
    return [
        '<link name="base_link"/>',
        link("link1"),
        link("link2", mass="0.5"),
        '<link name="tool0"/>',
        joint("shoulder", "base_link", "link1"),
        joint("elbow", "link1", "link2", axis='<axis xyz="0 1 0"/>'),
        '<joint name="tool_joint" type="fixed"><parent link="link2"/><child link="tool0"/>'
        "</joint>",
    ]


def chain(n: int, jtype: str = "revolute") -> str:
    links = ['<link name="l0"/>'] + [link(f"l{i}") for i in range(1, n + 1)]
    joints = [joint(f"j{i}", f"l{i}", f"l{i + 1}", jtype) for i in range(n)]
    return robot(*links, *joints)


@pytest.fixture
def write(tmp_path: Path):
    def _write(text: str, name: str = "robot.urdf") -> Path:
        path = tmp_path / name
        path.write_text(text, encoding="utf-8")
        return path

    return _write


def refused(path: Path | str) -> InputError:
    with pytest.raises(InputError) as info:
        read_urdf(path)
    err = info.value
    assert err.source == str(path)
    return err


def with_link1(**kw: str) -> str:
    parts = valid_parts()
    parts[1] = link("link1", **kw)
    return robot(*parts)


def with_elbow(**kw: str) -> str:
    parts = valid_parts()
    parts[5] = joint("elbow", "link1", "link2", **kw)
    return robot(*parts)


# -- the valid template --------------------------------------------------------------


def test_template_is_valid(write):
    info = read_urdf(write(robot(*valid_parts())))
    assert info.name == "test_arm"
    assert info.root_link == "base_link"
    assert info.links == ("base_link", "link1", "link2", "tool0")
    assert [j.name for j in info.joints] == ["shoulder", "elbow", "tool_joint"]
    assert [j.name for j in info.movable()] == ["shoulder", "elbow"]
    elbow = info.joints[1]
    assert (elbow.axis, elbow.lower, elbow.upper, elbow.velocity, elbow.effort) == (
        (0.0, 1.0, 0.0), -1.5, 1.5, 2.0, 10.0)
    assert info.joints[2].axis is None
    assert len(info.sha256) == 64


# -- the file itself -----------------------------------------------------------------


def test_missing_file(tmp_path):
    err = refused(tmp_path / "nope.urdf")
    assert "no such file" in str(err)


def test_directory_instead_of_file(tmp_path):
    err = refused(tmp_path)
    assert "directory" in str(err)


def test_fifo_does_not_hang(tmp_path):
    path = tmp_path / "robot.urdf"
    os.mkfifo(path)
    err = refused(path)
    assert "not a regular file" in str(err)


def test_not_xml(write):
    err = refused(write("this is not <xml at all"))
    assert "line 1, column" in str(err) and "not well-formed XML" in str(err)


def test_root_not_robot(write):
    err = refused(write('<?xml version="1.0"?><sdf version="1.6"><model name="x"/></sdf>'))
    assert err.where == "<sdf>" and "<robot>" in str(err)


def test_two_robot_roots(write):
    text = robot(*valid_parts()) + '<robot name="second"><link name="a"/></robot>\n'
    err = refused(write(text))
    assert "more than one root element" in str(err) and "line 11" in str(err)


def test_doctype_refused(write):
    text = ('<?xml version="1.0"?><!DOCTYPE robot [<!ENTITY m "1.0">]>'
            + robot(*valid_parts()).split("?>", 1)[1].replace('value="1.0"', 'value="&m;"'))
    err = refused(write(text))
    assert "DOCTYPE" in str(err)


# -- xacro -----------------------------------------------------------------------------


def test_xacro_substitution_in_attribute(write):
    err = refused(write(with_elbow(axis='<axis xyz="0 ${y} 0"/>')))
    assert "${y}" in str(err) and "run xacro first" in str(err) and "<axis>" in err.where


def test_xacro_element(write):
    parts = valid_parts() + ['<xacro:property name="pi" value="3.14"/>']
    text = robot(*parts).replace("<robot ", '<robot xmlns:xacro="http://www.ros.org/wiki/xacro" ')
    err = refused(write(text))
    assert "<xacro:property>" in str(err) and "xacro robot.urdf.xacro > robot.urdf" in str(err)


def test_xacro_undeclared_prefix(write):
    err = refused(write(robot(*valid_parts(), '<xacro:include filename="arm.xacro"/>')))
    assert "xacro" in str(err) and "run xacro first" in str(err)


def test_xacro_dollar_paren(write):
    parts = valid_parts()
    parts[1] = parts[1].replace('<inertial>', '<visual><geometry><mesh filename='
                                '"$(find arm)/mesh.stl"/></geometry></visual><inertial>')
    err = refused(write(robot(*parts)))
    assert "$(find arm)" in str(err) and "xacro" in str(err)


# -- names and topology --------------------------------------------------------------


def test_duplicate_link_name(write):
    err = refused(write(robot(*valid_parts(), '<link name="link2"/>')))
    assert err.where == "link 'link2'" and "unique" in str(err)


def test_dangling_parent_link(write):
    parts = valid_parts()
    parts[5] = joint("elbow", "link_missing", "link2")
    err = refused(write(robot(*parts)))
    assert err.where == "joint 'elbow' <parent>" and "link_missing" in str(err)


def test_link_child_of_two_joints(write):
    parts = valid_parts() + [joint("extra", "base_link", "link2")]
    err = refused(write(robot(*parts)))
    assert err.where == "link 'link2'"
    assert "'elbow'" in str(err) and "'extra'" in str(err) and "child of two joints" in str(err)


def test_cycle(write):
    parts = [*valid_parts(), link("a"), link("b"), link("c"),
             joint("ja", "c", "a"), joint("jb", "a", "b"), joint("jc", "b", "c")]
    err = refused(write(robot(*parts)))
    msg = str(err)
    assert "cycle" in msg and "remove the cycle" in msg
    assert "'ja'" in msg and "'jb'" in msg and "'jc'" in msg


def test_cycle_through_every_link(write):
    parts = [link("a"), link("b"), joint("ab", "a", "b"), joint("ba", "b", "a")]
    err = refused(write(robot(*parts)))
    assert "cycle" in str(err) and "'ab'" in str(err) and "'ba'" in str(err)


def test_two_root_links(write):
    err = refused(write(robot(*valid_parts(), '<link name="stray"/>')))
    assert "'stray'" in str(err) and "one root link" in str(err)


def test_4000_link_chain(write):
    err = refused(write(chain(3999)))
    assert "4000 links" in str(err) and str(MAX_LINKS) in str(err)


def test_200_dof_chain(write):
    err = refused(write(chain(200)))
    msg = str(err)
    assert "200 movable joints" in msg and str(MAX_MOVABLE_JOINTS) in msg and "2^n" in msg


def test_no_movable_joint(write):
    parts = ['<link name="a"/>', '<link name="b"/>',
             '<joint name="f" type="fixed"><parent link="a"/><child link="b"/></joint>']
    err = refused(write(robot(*parts)))
    assert "no movable joint" in str(err)


# -- joints ------------------------------------------------------------------------------


@pytest.mark.parametrize("jtype", ["floating", "planar"])
def test_floating_and_planar_refused(write, jtype):
    err = refused(write(with_elbow(jtype=jtype)))
    assert err.where == "joint 'elbow'"
    assert f'type="{jtype}"' in str(err) and "fixed-base" in str(err)


def test_unknown_joint_type(write):
    err = refused(write(with_elbow(jtype="ball")))
    assert err.where == "joint 'elbow'" and 'type="ball"' in str(err)


def test_zero_axis(write):
    err = refused(write(with_elbow(axis='<axis xyz="0 0 0"/>')))
    assert err.where == "joint 'elbow' <axis>" and 'xyz="0 0 0"' in str(err)


def test_axis_not_three_numbers(write):
    err = refused(write(with_elbow(axis='<axis xyz="0 1"/>')))
    assert err.where == "joint 'elbow' <axis>" and 'xyz="0 1"' in str(err)


def test_origin_not_finite(write):
    parts = valid_parts()
    parts[4] = parts[4].replace('xyz="0 0 0.2"', 'xyz="0 nan 0.2"')
    err = refused(write(robot(*parts)))
    assert err.where == "joint 'shoulder' <origin>" and "0 nan 0.2" in str(err)


def test_missing_limit_on_revolute(write):
    err = refused(write(with_elbow(limit="")))
    assert err.where == "joint 'elbow'" and "<limit>" in str(err)


def test_lower_greater_than_upper_is_bullets_unlimited(write):
    info = read_urdf(write(with_elbow(
        limit='<limit lower="1.0" upper="-1.0" velocity="2" effort="10"/>')))
    elbow = info.joints[1]
    assert (elbow.lower, elbow.upper, elbow.unlimited) == (None, None, True)
    (warning,) = info.warnings
    assert "'elbow'" in warning and "Bullet" in warning and "unlimited" in warning
    assert "swap" not in warning


def test_zero_width_range(write):
    err = refused(write(with_elbow(
        limit='<limit lower="0.5" upper="0.5" velocity="2" effort="10"/>')))
    assert err.where == "joint 'elbow' <limit>" and "0.5" in str(err) and "lock" in str(err)


def test_negative_velocity(write):
    err = refused(write(with_elbow(
        limit='<limit lower="-1" upper="1" velocity="-2" effort="10"/>')))
    assert err.where == "joint 'elbow' <limit>" and 'velocity="-2"' in str(err)


def test_unparseable_limit(write):
    err = refused(write(with_elbow(
        limit='<limit lower="-1" upper="1_0" velocity="2" effort="10"/>')))
    assert err.where == "joint 'elbow' <limit>" and 'upper="1_0"' in str(err)


def test_zero_placeholders_become_none(write):
    info = read_urdf(write(with_elbow(
        limit='<limit lower="0" upper="0" velocity="0" effort="0"/>')))
    elbow = info.joints[1]
    assert (elbow.lower, elbow.upper, elbow.velocity, elbow.effort) == (None, None, None, None)


def test_continuous_has_no_range_and_default_axis(write):
    info = read_urdf(write(with_elbow(jtype="continuous", axis="", limit="")))
    elbow = info.joints[1]
    assert (elbow.type, elbow.axis, elbow.lower, elbow.upper) == (
        "continuous", (1.0, 0.0, 0.0), None, None)


# -- inertials --------------------------------------------------------------------------


def test_negative_mass(write):
    err = refused(write(with_link1(mass="-1.0")))
    assert err.where == "link 'link1' <inertial>/<mass>"
    assert 'value="-1.0"' in str(err) and "positive mass in kilograms" in str(err)


def test_unparseable_mass(write):
    err = refused(write(with_link1(mass="heavy")))
    assert err.where == "link 'link1' <inertial>/<mass>"
    assert 'value="heavy"' in str(err) and "positive mass in kilograms" in str(err)


def test_non_psd_inertia(write):
    err = refused(write(with_link1(
        inertia='ixx="0.01" ixy="0.05" ixz="0" iyy="0.01" iyz="0" izz="0.01"')))
    assert err.where == "link 'link1' <inertial>/<inertia>"
    assert "ixy=0.05" in str(err) and "positive semi-definite" in str(err)


def two_bad_triangles() -> str:
    """link1 breaks the triangle inequality by 50 %, link2 by 1 % (vendor-file sizes)."""
    parts = valid_parts()
    parts[1] = link("link1", inertia='ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.03"')
    parts[2] = link("link2", mass="0.5",
                    inertia='ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.0202"')
    return robot(*parts)


def test_triangle_inequality_warns_for_every_link(write):
    info = read_urdf(write(two_bad_triangles()))
    (warning,) = info.warnings
    assert "triangle inequality" in warning
    assert "link 'link1' by 50 %" in warning and "link 'link2' by 1 %" in warning
    assert "0.03" in warning and "0.0202" in warning  # what was measured
    assert "about the joint" not in warning  # no guess at the cause
    assert {i.link for i in info.inertials} == {"link1", "link2"}


def test_triangle_inequality_strict_refuses_every_link(write):
    path = write(two_bad_triangles())
    with pytest.raises(InputError) as exc:
        read_urdf(path, strict_inertia=True)
    err = exc.value
    assert err.where == "link 'link1' <inertial>/<inertia>"
    assert "'link1', 'link2'" in str(err) and "by 50 %" in str(err) and "by 1 %" in str(err)


def test_triangle_inequality_at_rounding_level_is_silent(write):
    info = read_urdf(write(with_link1(
        inertia='ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.02000000000001"')))
    assert info.warnings == ()


def test_zero_mass_positive_inertia_on_a_moving_link(write):
    err = refused(write(with_link1(mass="0")))
    assert err.where == "link 'link1' <inertial>/<mass>" and "ixx=0.01" in str(err)
    assert "joint 'shoulder'" in str(err) and "M(q)" in str(err)


def test_zero_mass_positive_inertia_on_a_static_base_is_accepted(write):
    """pybullet's static base: mass 0 with an inertia, on the root and a link welded to it."""
    parts = valid_parts()
    parts[0] = link("base_link", mass="0")
    parts.append(link("pedestal", mass="0"))
    parts.append('<joint name="weld" type="fixed"><parent link="base_link"/>'
                 '<child link="pedestal"/></joint>')
    info = read_urdf(write(robot(*parts)))
    assert len(info.warnings) == 2
    assert "'base_link'" in info.warnings[0] and "'pedestal'" in info.warnings[1]
    assert "static base" in info.warnings[0] and "does not enter M(q)" in info.warnings[0]
    assert info.static_links() == ("base_link", "pedestal")


def test_massless_frame_is_fine(write):
    zeros = 'ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"'
    parts = valid_parts()
    parts[3] = link("tool0", mass="0", inertia=zeros)
    assert read_urdf(write(robot(*parts))).links[3] == "tool0"


# -- bundled robots and pinocchio's joint order -------------------------------------------


@pytest.mark.parametrize("name", sorted(BUNDLED))
def test_bundled_robot_passes(name):
    robot_ = bundled(name)
    info = read_urdf(robot_.urdf_path())
    movable = {j.name for j in info.movable()}
    assert set(robot_.lock_joints) <= movable
    assert robot_.payload_frame is None or robot_.payload_frame in info.links


def test_missing_example_robot_data(monkeypatch):
    import importlib.metadata
    import sys

    from rctcert.robot import catalog

    def no_dist(name):
        raise importlib.metadata.PackageNotFoundError(name)

    monkeypatch.setattr(importlib.metadata, "distribution", no_dist)
    monkeypatch.setattr(sys, "path", [])
    catalog._erd_robots_dir.cache_clear()
    try:
        with pytest.raises(InputError) as info:
            bundled("ur5").urdf_path()
        assert "pip install example-robot-data" in str(info.value)
        assert bundled("planar_2link").urdf_path().is_file()
    finally:
        catalog._erd_robots_dir.cache_clear()


def test_unknown_bundled_name():
    with pytest.raises(InputError) as info:
        bundled("ur7")
    assert "ur5" in str(info.value) and ".urdf" in str(info.value)


@pytest.mark.parametrize("name", ["ur5", "panda", "planar_2link"])
def test_movable_order_is_pinocchios(name):
    path = bundled(name).urdf_path()
    model = pin.buildModelFromUrdf(str(path))
    assert [j.name for j in read_urdf(path).movable()] == list(model.names[1:])


def test_movable_order_on_a_branching_tree(write):
    """urdfdom orders the child joints of a link by name, not by file position."""
    parts = ['<link name="base"/>', link("a"), link("b"), link("c"), link("d"),
             joint("zeta", "base", "a"), joint("alpha", "base", "b"),
             joint("mid", "a", "c"), joint("beta", "b", "d")]
    path = write(robot(*parts))
    model = pin.buildModelFromUrdf(str(path))
    order = [j.name for j in read_urdf(path).movable()]
    assert order == list(model.names[1:]) == ["alpha", "beta", "zeta", "mid"]


# -- normalisation ----------------------------------------------------------------------


def continuous_pendulum() -> Path:
    return bundled("double_pendulum").urdf_path().with_name("double_pendulum_continuous.urdf")


def test_normalized_continuous_pendulum_has_nq_equal_nv():
    info = read_urdf(continuous_pendulum())
    assert [j.type for j in info.movable()] == ["continuous", "continuous"]
    text = normalized_urdf(info, {"joint1": (-3.0, 3.0), "joint2": (-2.0, 2.0)})
    result = probe_load(text, source=info.path)
    assert (result.nq, result.nv) == (2, 2)
    assert result.joint_names == ("joint1", "joint2")
    model = pin.buildModelFromXML(text)
    assert list(model.lowerPositionLimit) == [-3.0, -2.0]
    assert list(model.upperPositionLimit) == [3.0, 2.0]


def test_normalized_needs_a_range_for_every_continuous_joint():
    info = read_urdf(continuous_pendulum())
    with pytest.raises(InputError) as exc:
        normalized_urdf(info, {"joint1": (-3.0, 3.0)})
    assert "'joint2'" in str(exc.value) and "[region].q_min / q_max" in str(exc.value)


def test_normalized_writes_ranges_of_revolute_joints(write):
    info = read_urdf(write(robot(*valid_parts())))
    model = pin.buildModelFromXML(normalized_urdf(info, {"elbow": (-0.5, 0.25)}))
    assert list(model.lowerPositionLimit) == [-1.5, -0.5]
    assert list(model.upperPositionLimit) == [1.5, 0.25]
    assert list(model.velocityLimit) == [2.0, 2.0]


@pytest.mark.parametrize("ranges, needle", [
    ({"wrist": (-1.0, 1.0)}, "no joint 'wrist'"),
    ({"tool_joint": (-1.0, 1.0)}, "fixed"),
    ({"elbow": (1.0, -1.0)}, "lower < upper"),
    ({"elbow": (0.0, float("inf"))}, "finite"),
])
def test_normalized_refuses_bad_ranges(write, ranges, needle):
    info = read_urdf(write(robot(*valid_parts())))
    with pytest.raises(InputError) as exc:
        normalized_urdf(info, ranges)
    assert needle in str(exc.value)


# -- the sandbox on what would crash pinocchio ------------------------------------------------


def test_probe_survives_a_pinocchio_segfault():
    """A 4000-link chain, bypassing read_urdf, segfaults pinocchio 4.1 in the child."""
    with pytest.raises(InputError) as exc:
        probe_load(chain(3999), source="chain.urdf")
    assert exc.value.source == "chain.urdf"
    assert "crashed" in str(exc.value) and "SIGSEGV" in str(exc.value)
