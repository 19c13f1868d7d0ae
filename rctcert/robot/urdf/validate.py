"""Validate a parsed URDF: the order of the checks, and the checks of the document as a whole.

:func:`validate` turns the XML tree of :func:`rctcert.robot.urdf.read.read_urdf` into a
:class:`~rctcert.robot.urdf.info.UrdfInfo`, or refuses it. It checks the document itself
here (a named ``<robot>``, no xacro leftovers, unique names, at most :data:`MAX_LINKS` links
and :data:`MAX_MOVABLE_JOINTS` movable joints) and hands each element family to its module:
joints to :mod:`~rctcert.robot.urdf.joints`, the tree to :mod:`~rctcert.robot.urdf.tree`,
links and inertias to :mod:`~rctcert.robot.urdf.links`.
"""

from __future__ import annotations

import dataclasses
import re
import xml.etree.ElementTree as ET
from collections.abc import Mapping

from rctcert.robot.urdf.info import JointInfo, LinkInertial, UrdfInfo
from rctcert.robot.urdf.joints import check_joint, check_mimics
from rctcert.robot.urdf.links import check_link, triangle_warning
from rctcert.robot.urdf.tree import check_tree, moving_joint
from rctcert.robot.urdf.values import Context, plural, quoted

MAX_LINKS = 1000
"""Most ``<link>`` elements accepted."""

MAX_MOVABLE_JOINTS = 32
"""Most movable (non-fixed) joints accepted: the certificate enumerates the 2^n vertices
of the joint-velocity box, so n must stay small."""

_XACRO_SUBST = re.compile(r"\$\{|\$\(")


def validate(root: ET.Element, source: str, *, text: str, sha256: str,
             strict_inertia: bool = False) -> UrdfInfo:
    """Check a parsed URDF, element by element, in the order a reader would.

    First the document (a ``<robot>`` with a name, no xacro leftovers, links with unique
    names), then each joint, the tree, the counts and the mimics, then each link and its
    inertia.

    Args:
        root: The document element of the file.
        source: The path as given, for messages.
        text: The file text (UTF-8 decoded), kept in the result.
        sha256: Hex SHA-256 of the file bytes, kept in the result.
        strict_inertia: Refuse inertias that break the triangle inequality instead of
            warning about them.

    Returns:
        The validated file contents.

    Raises:
        InputError: The first problem found; the message names the element, the bad value
            and the fix.

    """
    ctx = Context(source)
    if root.tag != "robot":
        raise ctx.fail(
            f"the root element is <{root.tag}>, not <robot>; this is not a URDF file: "
            "give a URDF whose top element is <robot name=\"...\">",
            where=f"<{root.tag}>",
        )
    _check_xacro(ctx, root)
    robot_name = root.get("name", "")
    if not robot_name.strip():
        raise ctx.fail("the <robot> element has no name; add name=\"...\"",
                       where="<robot>")

    link_elems = root.findall("link")
    joint_elems = root.findall("joint")
    if not link_elems:
        raise ctx.fail("the <robot> has no <link> elements; add the robot's links",
                       where="<robot>")
    if len(link_elems) > MAX_LINKS:
        raise ctx.fail(
            f"the robot has {len(link_elems)} links, more than the {MAX_LINKS} rctcert "
            "accepts; give the URDF of the arm alone (a smaller model)",
            where="<robot>",
        )
    links = _link_names(ctx, link_elems)
    link_set = set(links)
    joints = [check_joint(ctx, i, e, link_set) for i, e in enumerate(joint_elems, start=1)]
    _unique_joint_names(ctx, joints)
    root_link = check_tree(ctx, links, joints)
    movable = [j for j in joints if j.type != "fixed"]
    if not movable:
        raise ctx.fail(
            "the robot has no movable joint (every joint is fixed); give a URDF with "
            "at least one revolute, continuous or prismatic joint",
            where="<robot>",
        )
    if len(movable) > MAX_MOVABLE_JOINTS:
        raise ctx.fail(
            f"the robot has {len(movable)} movable joints, more than the "
            f"{MAX_MOVABLE_JOINTS} rctcert accepts: the certificate enumerates the 2^n "
            "vertices of the joint-velocity box. Use a smaller model (the arm alone), "
            "or lock the joints you do not need by setting type=\"fixed\" on them in "
            "the URDF (lock_joints in the spec cannot help here: this limit applies to "
            "the file)",
            where="<robot>",
        )
    check_mimics(ctx, joints)
    info = UrdfInfo(path=source, name=robot_name, sha256=sha256, text=text,
                    root_link=root_link, links=tuple(links), joints=tuple(joints))
    static = set(info.static_links())
    moved_by = moving_joint(joints)
    warnings: list[str] = []
    inertials: list[LinkInertial] = []
    triangle: list[tuple[str, str]] = []  # (link, what was measured)
    round_links: list[str] = []
    for elem in link_elems:
        link = check_link(ctx, elem, static=static, moved_by=moved_by)
        if link.round:
            round_links.append(link.name)
        if link.warning is not None:
            warnings.append(link.warning)
        if link.inertial is not None:
            inertials.append(link.inertial)
        if link.triangle is not None:
            triangle.append((link.name, link.triangle))
    triangle_text = triangle_warning(ctx, triangle, strict=strict_inertia)
    if triangle_text is not None:
        warnings.append(triangle_text)
    unlimited = [j.name for j in joints if j.unlimited]
    if unlimited:
        warnings.append(
            f"{plural(unlimited, 'Joint', 'Joints')} {quoted(unlimited)} "
            f"{'has' if len(unlimited) == 1 else 'have'} lower > upper in "
            "<limit>, Bullet's way of writing \"no limit\": rctcert reads "
            f"{'it' if len(unlimited) == 1 else 'them'} as unlimited, so the certified "
            "range is [region].q_min / q_max of the spec (for a revolute joint, "
            "[-pi, pi] by default, which covers every angle).")
    return dataclasses.replace(info, inertials=tuple(inertials), warnings=tuple(warnings),
                               round_links=tuple(round_links))


def _check_xacro(ctx: Context, root: ET.Element) -> None:
    """Refuse xacro elements, attributes and ``${...}`` / ``$(...)`` substitutions."""
    run_xacro = "this is a xacro source, not a URDF: run xacro first: " \
                "`xacro robot.urdf.xacro > robot.urdf`"
    parents = {child: parent for parent in root.iter() for child in parent}
    for elem in root.iter():
        if not isinstance(elem.tag, str):
            continue
        if _is_xacro_name(elem.tag):
            local = elem.tag.split("}", 1)[1]
            raise ctx.fail(f"found the xacro element <xacro:{local}>; {run_xacro}",
                           where=f"<xacro:{local}>")
        for key, value in elem.attrib.items():
            if _is_xacro_name(key):
                local = key.split("}", 1)[1]
                where = _describe(elem, parents)
                raise ctx.fail(
                    f"found the xacro attribute xacro:{local}=\"{value}\"; {run_xacro}",
                    where=where,
                )
            if _XACRO_SUBST.search(value):
                raise ctx.fail(
                    f"the attribute {key}=\"{value}\" holds an unexpanded xacro "
                    f"expression; {run_xacro}",
                    where=_describe(elem, parents),
                )


def _link_names(ctx: Context, link_elems: list[ET.Element]) -> list[str]:
    """The names of the links, in file order; each must be given and unique."""
    names: list[str] = []
    seen: set[str] = set()
    for i, elem in enumerate(link_elems, start=1):
        name = elem.get("name")
        if name is None or not name.strip():
            raise ctx.fail(f"<link> number {i} in the file has no name; add name=\"...\"",
                           where=f"<link> #{i}")
        if name in seen:
            raise ctx.fail(
                f"two links are called '{name}'; link names must be unique: rename one",
                where=f"link '{name}'",
            )
        seen.add(name)
        names.append(name)
    return names


def _unique_joint_names(ctx: Context, joints: list[JointInfo]) -> None:
    """Refuse two joints of the same name."""
    seen: set[str] = set()
    for joint in joints:
        if joint.name in seen:
            raise ctx.fail(
                f"two joints are called '{joint.name}'; joint names must be unique: "
                "rename one",
                where=f"joint '{joint.name}'",
            )
        seen.add(joint.name)


def _describe(elem: ET.Element, parents: Mapping[ET.Element, ET.Element]) -> str:
    """Name an element for messages, e.g. ``joint 'elbow' <axis>``."""
    path: list[str] = []
    node: ET.Element | None = elem
    while node is not None:
        tag = str(node.tag)
        name = node.get("name")
        if tag in ("link", "joint") and name is not None:
            return " ".join([f"{tag} '{name}'", "/".join(reversed(path))]).strip()
        path.append(f"<{tag}>")
        node = parents.get(node)
    return path[0]


def _is_xacro_name(name: str) -> bool:
    """Whether an ElementTree tag or attribute name is in a xacro namespace."""
    return name.startswith("{") and "xacro" in name[1:name.find("}")].lower()
