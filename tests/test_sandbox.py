"""Tests of rctcert.robot.sandbox: pinocchio failures in the child become InputError."""

from __future__ import annotations

import pytest

from rctcert.errors import InputError
from rctcert.robot.catalog import bundled
from rctcert.robot.sandbox import probe_load

INERTIA = 'ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"'
LIMIT = '<limit lower="-1.5" upper="1.5" velocity="2.0" effort="10"/>'


def link(name: str, mass: str = "1.0", inertia: str = INERTIA) -> str:
    return (f'<link name="{name}"><inertial><origin xyz="0 0 0.1"/><mass value="{mass}"/>'
            f"<inertia {inertia}/></inertial></link>")


def joint(name: str, parent: str, child: str) -> str:
    return (f'<joint name="{name}" type="revolute"><parent link="{parent}"/>'
            f'<child link="{child}"/><origin xyz="0 0 0.2"/><axis xyz="0 1 0"/>{LIMIT}</joint>')


def robot(*parts: str) -> str:
    return '<?xml version="1.0"?>\n<robot name="t">\n' + "\n".join(parts) + "\n</robot>\n"


def valid_parts() -> list[str]:
    return ['<link name="base_link"/>', link("link1"), link("link2", mass="0.5"),
            joint("shoulder", "base_link", "link1"), joint("elbow", "link1", "link2")]


def chain(n: int) -> str:
    links = ['<link name="l0"/>'] + [link(f"l{i}") for i in range(1, n + 1)]
    return robot(*links, *(joint(f"j{i}", f"l{i}", f"l{i + 1}") for i in range(n)))


def test_probe_ur5():
    result = probe_load(bundled("ur5").urdf_path().read_text(), source="ur5.urdf")
    assert (result.nq, result.nv) == (6, 6)
    assert result.joint_names[0] == "shoulder_pan_joint"
    assert result.joint_kinds == ("JointModelRZ", "JointModelRY", "JointModelRY",
                                  "JointModelRY", "JointModelRZ", "JointModelRY")


def test_signal_path_with_test_hook():
    code = "import os, signal; os.kill(os.getpid(), signal.SIGSEGV)"
    with pytest.raises(InputError) as exc:
        probe_load(robot(*valid_parts()), source="x.urdf", _child_code=code)
    assert "SIGSEGV" in str(exc.value) and exc.value.source == "x.urdf"


def test_timeout():
    code = "import sys, time; sys.stderr.write('still thinking\\n'); sys.stderr.flush(); " \
           "time.sleep(30)"
    with pytest.raises(InputError) as exc:
        probe_load(robot(*valid_parts()), source="x.urdf", timeout_s=1.0, _child_code=code)
    assert "did not finish within 1 s" in str(exc.value)
    assert "still thinking" in str(exc.value)


def test_memory_limit():
    with pytest.raises(InputError) as exc:
        probe_load(chain(300), source="big.urdf", memory_mb=450)
    assert "out of memory" in str(exc.value) and "450 MiB" in str(exc.value)


def test_pinocchio_exception_carries_its_stderr():
    # No <limit> on a revolute joint: urdfdom prints why on the C-level stderr.
    text = robot('<link name="a"/>', link("b"),
                 '<joint name="j" type="revolute"><parent link="a"/><child link="b"/></joint>')
    with pytest.raises(InputError) as exc:
        probe_load(text, source="nolimit.urdf")
    msg = str(exc.value)
    assert "pinocchio refused the file" in msg and "does not specify limits" in msg


def test_continuous_without_normalisation_is_nq_ne_nv():
    path = bundled("double_pendulum").urdf_path().with_name("double_pendulum_continuous.urdf")
    with pytest.raises(InputError) as exc:
        probe_load(path.read_text(), source=str(path))
    assert "nq=4, nv=2" in str(exc.value) and "'joint1'" in str(exc.value)


def test_mass_matrix_not_positive_definite():
    zeros = 'ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"'
    parts = valid_parts()
    parts[2] = link("link2", mass="0", inertia=zeros)  # the elbow moves nothing
    with pytest.raises(InputError) as exc:
        probe_load(robot(*parts), source="x.urdf")
    assert "not positive definite" in str(exc.value) and "'elbow'" in str(exc.value)
