"""Validate a URDF file ourselves, before pinocchio ever sees it.

pinocchio is not safe on bad input: a kinematic cycle or a chain of a few thousand links
crashes it, a FIFO hangs it, a few hundred degrees of freedom exhaust memory in
``createData()``, and it silently accepts negative or unparseable masses, reversed or
zero-width limits, zero axes and xacro leftovers. :func:`read_urdf` checks all of that
with the standard library XML parser and raises :class:`~rctcert.errors.InputError` with
a message that names the element, the bad value and the fix.

:func:`normalized_urdf` then writes the certified joint ranges into the URDF text and
turns continuous joints into revolute ones, so that the pinocchio model has ``nq == nv``
and carries the certified region.

Units are SI throughout: metres, radians, kilograms, kg m^2, seconds, newtons and N m.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import os
import re
import stat
import xml.etree.ElementTree as ET
from collections.abc import Collection, Mapping
from dataclasses import dataclass

import numpy as np

from rctcert.errors import InputError

MAX_FILE_BYTES = 20 * 1024 * 1024
"""Largest URDF file read (bytes). Real arm descriptions are well below 1 MB."""

MAX_LINKS = 1000
"""Most ``<link>`` elements accepted."""

MAX_MOVABLE_JOINTS = 32
"""Most movable (non-fixed) joints accepted: the certificate enumerates the 2^n vertices
of the joint-velocity box, so n must stay small."""

INERTIA_RTOL = 1e-9
"""Relative tolerance of the inertia checks: a principal moment may be negative by, and
may exceed the sum of the other two by, at most ``INERTIA_RTOL * trace``."""

MAX_XML_DEPTH = 64
"""Deepest element nesting accepted. A URDF needs six levels (robot, link, visual,
geometry, mesh, plus a vendor extension or two); a far deeper file is not a URDF, and would
exhaust the recursion of the XML serialiser."""

AXIS_MIN_NORM = 1e-9
"""An ``<axis xyz>`` with a Euclidean norm below this is treated as zero."""

ACCEPTED_JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed")
"""URDF joint types rctcert accepts."""

_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?|[+-]?(?:nan|inf|infinity)", re.I)
_XACRO_SUBST = re.compile(r"\$\{|\$\(")
_INERTIA_KEYS = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")


@dataclass(frozen=True)
class JointInfo:
    """One ``<joint>`` of the URDF, after validation.

    Attributes:
        name: The joint name.
        type: ``"revolute"``, ``"continuous"``, ``"prismatic"`` or ``"fixed"``.
        parent: Name of the parent link.
        child: Name of the child link.
        axis: The ``<axis xyz>`` as given in the file (not normalised; default
            ``(1, 0, 0)`` when absent, as the URDF specification says); ``None`` for a
            fixed joint.
        lower: Lower position limit in rad (revolute) or m (prismatic); ``None`` when the
            URDF gives no usable range (a continuous joint, a fixed joint, or the
            ``lower == upper == 0`` placeholder).
        upper: Upper position limit in rad or m; ``None`` exactly when ``lower`` is.
        velocity: Velocity limit in rad/s or m/s; ``None`` when absent or 0 (a
            placeholder: the spec must then give ``region.qdot_max``).
        effort: Effort limit in N m (revolute, continuous) or N (prismatic); ``None`` when
            absent or 0 (a placeholder, like a zero velocity).
        unlimited: The ``<limit>`` has lower > upper, Bullet's idiom for "no limit" (then
            ``lower`` and ``upper`` are ``None``).
        mimic: ``(joint, multiplier, offset)`` of a ``<mimic>`` element (q = m q_joint + o),
            ``None`` without one. rctcert treats a mimic joint as an independent joint.

    """

    name: str
    type: str
    parent: str
    child: str
    axis: tuple[float, float, float] | None
    lower: float | None
    upper: float | None
    velocity: float | None
    effort: float | None
    unlimited: bool = False
    mimic: tuple[str, float, float] | None = None


@dataclass(frozen=True)
class LinkInertial:
    """The ``<inertial>`` of one link, as given in the file.

    Attributes:
        link: The link name.
        mass: Mass in kg (>= 0).
        inertia: ``(ixx, ixy, ixz, iyy, iyz, izz)`` in kg m^2, about the centre of mass.

    """

    link: str
    mass: float
    inertia: tuple[float, float, float, float, float, float]


@dataclass(frozen=True)
class UrdfInfo:
    """A validated URDF file.

    Attributes:
        path: The path as given, as a string, for messages.
        name: The ``<robot name>``.
        sha256: Hex SHA-256 of the file bytes.
        text: The file text (UTF-8 decoded).
        root_link: The one link that is the child of no joint.
        links: All ``<link>`` names, in file order.
        joints: All ``<joint>`` children of ``<robot>``, in file order.
        inertials: The links that have an ``<inertial>``, in file order.
        warnings: Sentences about what was accepted but deserves attention (an inertia
            that breaks the triangle inequality, a static base with inertia, Bullet's
            "unlimited" joint limits, mimic joints).

    """

    path: str
    name: str
    sha256: str
    text: str
    root_link: str
    links: tuple[str, ...]
    joints: tuple[JointInfo, ...]
    inertials: tuple[LinkInertial, ...] = ()
    warnings: tuple[str, ...] = ()
    round_links: tuple[str, ...] = ()
    """Links with a ``<cylinder>`` or ``<sphere>`` visual or collision geometry (wheel-shaped)."""

    def static_links(self) -> tuple[str, ...]:
        """The root link and every link welded to it by fixed joints: they never move.

        Returns:
            Their names, root first.

        """
        children: dict[str, list[JointInfo]] = {}
        for joint in self.joints:
            children.setdefault(joint.parent, []).append(joint)
        static = [self.root_link]
        stack = [self.root_link]
        while stack:
            for joint in children.get(stack.pop(), ()):
                if joint.type == "fixed":
                    static.append(joint.child)
                    stack.append(joint.child)
        return tuple(static)

    def movable(self) -> tuple[JointInfo, ...]:
        """Return the movable joints in pinocchio's order.

        That is a depth-first, pre-order walk of the kinematic tree from the root link.
        The child joints of a link are visited in ascending order of joint name (not file
        order): urdfdom, which pinocchio parses with, keeps joints in a ``std::map`` keyed
        by name. For a serial chain both orders coincide.

        Returns:
            The non-fixed joints, in the order of pinocchio's ``model.names[1:]``.

        """
        children: dict[str, list[JointInfo]] = {}
        for joint in self.joints:
            children.setdefault(joint.parent, []).append(joint)
        order: list[JointInfo] = []
        stack = sorted(children.get(self.root_link, []), key=lambda j: j.name, reverse=True)
        while stack:
            joint = stack.pop()
            if joint.type != "fixed":
                order.append(joint)
            stack.extend(sorted(children.get(joint.child, []), key=lambda j: j.name, reverse=True))
        return tuple(order)


def read_urdf(path: str | os.PathLike[str], *, strict_inertia: bool = False) -> UrdfInfo:
    """Read and validate a URDF file.

    Checks the file itself (exists, regular file, at most :data:`MAX_FILE_BYTES`, UTF-8),
    strict XML (leading blank lines allowed, at most :data:`MAX_XML_DEPTH` levels deep), no
    xacro leftovers, unique names, a tree of at most :data:`MAX_LINKS` links and
    :data:`MAX_MOVABLE_JOINTS` movable joints, joint types, axes, origins, limits, mimic
    references and inertias.

    An inertia that breaks the triangle inequality (a principal moment above the sum of the
    other two) is positive semi-definite, so every bound of the certificate stays valid for
    it, but no physical body has it: it is reported in :attr:`UrdfInfo.warnings`, or refused
    with ``strict_inertia``.

    Args:
        path: The URDF file.
        strict_inertia: Refuse inertias that break the triangle inequality instead of
            warning about them.

    Returns:
        The validated file contents.

    Raises:
        InputError: The file is missing, unreadable or not a URDF rctcert can use; the
            message names the element, the bad value and the fix.

    """
    source = os.fspath(path)
    data = _read_bytes(source)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(
            f"the file is not UTF-8 text (byte {exc.start} is {data[exc.start:exc.start + 1]!r}); "
            "save the URDF as UTF-8",
            source=source,
        ) from None
    root = _parse_xml(data, text, source)
    _check_depth(root, source)
    return _Validator(root, source, strict_inertia=strict_inertia).run(
        text=text, sha256=hashlib.sha256(data).hexdigest())


def normalized_urdf(info: UrdfInfo, ranges: Mapping[str, tuple[float, float]],
                    fixed: Collection[str] = ()) -> str:
    """URDF text for pinocchio with the certified joint ranges written in.

    Joints named in ``fixed`` (the locked joints) become ``type="fixed"`` at their zero
    position, which is pinocchio's neutral configuration for revolute and prismatic joints:
    the same model as ``pin.buildReducedModel`` at neutral, without its frame look-ups,
    which fail when a link and a joint share a name (so100's "gripper").

    ``<mimic>`` elements are dropped: every mimic joint is an independent joint of the model,
    as the certificate states (see :func:`rctcert.robot.robot_notes`).

    Every continuous joint becomes a revolute joint whose ``<limit>`` holds the range
    from ``ranges`` (and the velocity and effort limits from the file, 0 when absent), so
    that pinocchio models it with one coordinate (``nq == nv``) instead of (cos, sin).
    The ``lower``/``upper`` of every other joint named in ``ranges`` are overwritten.

    Args:
        info: A file validated by :func:`read_urdf`.
        ranges: Joint name to ``(lower, upper)`` in rad or m. Must cover every continuous
            joint that is not in ``fixed``; may name only movable joints.
        fixed: Movable joints to lock (write as fixed).

    Returns:
        The rewritten URDF text (comments dropped).

    Raises:
        InputError: A continuous joint has no range, a range names an unknown or fixed
            joint, or a range is not finite with ``lower < upper``.

    """
    by_name = {j.name: j for j in info.joints}
    for name, rng in ranges.items():
        where = f"[region].q_min / q_max for joint '{name}'"
        joint = by_name.get(name)
        if joint is None:
            raise InputError(
                f"{info.path} has no joint '{name}'; the movable joints are "
                f"{_names(info.movable())}: fix the joint name",
                source=info.path,
                where=where,
            )
        if joint.type == "fixed":
            raise InputError(
                f"joint '{name}' is fixed and has no range; remove it from the region",
                source=info.path,
                where=where,
            )
        try:
            lo, hi = (float(v) for v in rng)
        except (TypeError, ValueError):
            raise InputError(
                f"range {rng!r} is not a pair of numbers; give [lower, upper] in rad or m",
                source=info.path,
                where=where,
            ) from None
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise InputError(
                f"range ({lo!r}, {hi!r}) must be finite with lower < upper; give "
                "q_min < q_max in rad or m",
                source=info.path,
                where=where,
            )
    for joint in info.joints:
        if joint.type == "continuous" and joint.name not in ranges and joint.name not in fixed:
            raise InputError(
                f"joint '{joint.name}' is continuous and has no position range in the "
                "URDF; give its range in the spec with [region].q_min / q_max",
                source=info.path,
                where="[region].q_min / q_max",
            )

    root = ET.fromstring(info.text.lstrip("\ufeff \t\r\n").encode("utf-8"))
    for elem in root.findall("joint"):
        name = elem.get("name", "")
        for child in elem.findall("mimic"):  # mimic joints are modelled as independent
            elem.remove(child)
        if name in fixed:
            elem.set("type", "fixed")
            continue
        if name not in ranges:
            continue
        lo, hi = (float(v) for v in ranges[name])
        joint = by_name[name]
        if joint.type == "continuous":
            elem.set("type", "revolute")
        limit = elem.find("limit")
        if limit is None:
            limit = ET.SubElement(elem, "limit")
        limit.set("lower", repr(lo))
        limit.set("upper", repr(hi))
        limit.set("velocity", repr(joint.velocity if joint.velocity is not None else 0.0))
        limit.set("effort", repr(joint.effort if joint.effort is not None else 0.0))
    return '<?xml version="1.0"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def _names(joints: tuple[JointInfo, ...]) -> str:
    return ", ".join(repr(j.name) for j in joints) or "(none)"


def _read_bytes(source: str) -> bytes:
    """Read a regular file of bounded size, without ever blocking on a FIFO or device."""
    try:
        st = os.stat(source)
    except FileNotFoundError:
        raise InputError(
            "no such file; check the path",
            source=source,
        ) from None
    except OSError as exc:
        raise InputError(f"cannot access the file ({exc.strerror}); check the path and its "
                         "permissions", source=source) from None
    if stat.S_ISDIR(st.st_mode):
        raise InputError("is a directory, not a file; give the path of the .urdf file inside it",
                         source=source)
    if not stat.S_ISREG(st.st_mode):
        raise InputError("is not a regular file (a FIFO, socket or device); give the path of "
                         "an ordinary .urdf file", source=source)
    if st.st_size > MAX_FILE_BYTES:
        raise InputError(
            f"the file is {st.st_size} bytes, more than the {MAX_FILE_BYTES} byte limit; a "
            "robot arm description is far smaller: remove embedded meshes or give the "
            "arm's own URDF",
            source=source,
        )
    try:
        # O_NONBLOCK: should the path be swapped for a FIFO after the stat, open() does
        # not wait for a writer; the fstat below then refuses it.
        fd = os.open(source, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except OSError as exc:
        raise InputError(f"cannot open the file ({exc.strerror}); check its permissions",
                         source=source) from None
    with os.fdopen(fd, "rb") as f:
        if not stat.S_ISREG(os.fstat(f.fileno()).st_mode):
            raise InputError("is not a regular file; give the path of an ordinary .urdf file",
                             source=source)
        data = f.read(MAX_FILE_BYTES + 1)
    if len(data) > MAX_FILE_BYTES:
        raise InputError(f"the file is larger than the {MAX_FILE_BYTES} byte limit",
                         source=source)
    return data


class _NoDoctypeBuilder(ET.TreeBuilder):
    """An ElementTree builder that refuses a ``<!DOCTYPE>`` (and so entity declarations)."""

    def __init__(self, source: str) -> None:
        super().__init__()
        self._source = source

    def doctype(self, name: str, pubid: str | None, system: str | None) -> None:
        """Refuse the document type declaration."""
        raise InputError(
            f"the file has a <!DOCTYPE {name}> declaration; URDF does not use a DTD or XML "
            "entities: remove the <!DOCTYPE ...> and write the values out",
            source=self._source,
            where="<!DOCTYPE>",
        )


def _parse_xml(data: bytes, text: str, source: str) -> ET.Element:
    """Parse strictly; a DTD (and with it entity expansion) is refused.

    Whitespace before the ``<?xml ...?>`` declaration, which XML forbids but urdfdom and
    pinocchio accept, is skipped (line numbers in messages still count it).
    """
    body = data[3:] if data.startswith(b"\xef\xbb\xbf") else data
    body = body.lstrip(b" \t\r\n")
    skipped_lines = data[:len(data) - len(body)].count(b"\n")
    parser = ET.XMLParser(target=_NoDoctypeBuilder(source))
    try:
        parser.feed(body)
        root = parser.close()
    except ET.ParseError as exc:
        line, col = exc.position
        line += skipped_lines
        reason = str(exc).split(":")[0]
        if "unbound prefix" in reason and "xacro:" in text:
            raise InputError(
                f"the file uses xacro tags (XML error at line {line}, column {col + 1}: "
                f"{reason}); this is a xacro source, not a URDF: run xacro first: "
                "`xacro robot.urdf.xacro > robot.urdf`",
                source=source,
                where=f"line {line}",
            ) from None
        if "junk after document element" in reason:
            hint = ("the file has more than one root element (two <robot> elements?): "
                    "a URDF has exactly one <robot>")
        else:
            hint = "fix the XML syntax"
        raise InputError(
            f"not well-formed XML ({reason}); {hint}",
            source=source,
            where=f"line {line}, column {col + 1}",
        ) from None
    return root


def _check_depth(root: ET.Element, source: str) -> None:
    """Refuse elements nested deeper than :data:`MAX_XML_DEPTH`, without recursion."""
    stack: list[tuple[ET.Element, int]] = [(root, 1)]
    while stack:
        elem, depth = stack.pop()
        if depth > MAX_XML_DEPTH:
            raise InputError(
                f"the XML nests elements more than {MAX_XML_DEPTH} levels deep (a <{elem.tag}> "
                f"at level {depth}); a URDF needs about six levels (robot, link, visual, "
                "geometry, mesh): remove the deeply nested elements, which no URDF reader "
                "uses",
                source=source,
                where=f"<{elem.tag}> at depth {depth}",
            )
        stack.extend((child, depth + 1) for child in elem)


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


class _Validator:
    """The checks of :func:`read_urdf`, on a parsed tree."""

    def __init__(self, root: ET.Element, source: str, *, strict_inertia: bool = False) -> None:
        self.root = root
        self.source = source
        self.strict_inertia = strict_inertia
        self.warnings: list[str] = []
        self.inertials: list[LinkInertial] = []
        self.triangle: list[tuple[str, str]] = []  # (link, what was measured)
        self.round_links: list[str] = []

    def fail(self, message: str, where: str | None = None) -> InputError:
        return InputError(message, source=self.source, where=where)

    def run(self, *, text: str, sha256: str) -> UrdfInfo:
        root = self.root
        if root.tag != "robot":
            raise self.fail(
                f"the root element is <{root.tag}>, not <robot>; this is not a URDF file: "
                "give a URDF whose top element is <robot name=\"...\">",
                where=f"<{root.tag}>",
            )
        self.check_xacro()
        robot_name = root.get("name", "")
        if not robot_name.strip():
            raise self.fail("the <robot> element has no name; add name=\"...\"",
                            where="<robot>")

        link_elems = root.findall("link")
        joint_elems = root.findall("joint")
        if not link_elems:
            raise self.fail("the <robot> has no <link> elements; add the robot's links",
                            where="<robot>")
        if len(link_elems) > MAX_LINKS:
            raise self.fail(
                f"the robot has {len(link_elems)} links, more than the {MAX_LINKS} rctcert "
                "accepts; give the URDF of the arm alone (a smaller model)",
                where="<robot>",
            )
        links = self.link_names(link_elems)
        link_set = set(links)
        joints = [self.joint(i, e, link_set) for i, e in enumerate(joint_elems, start=1)]
        self.unique_joint_names(joints)
        root_link = self.check_tree(links, joints)
        movable = [j for j in joints if j.type != "fixed"]
        if not movable:
            raise self.fail(
                "the robot has no movable joint (every joint is fixed); give a URDF with "
                "at least one revolute, continuous or prismatic joint",
                where="<robot>",
            )
        if len(movable) > MAX_MOVABLE_JOINTS:
            raise self.fail(
                f"the robot has {len(movable)} movable joints, more than the "
                f"{MAX_MOVABLE_JOINTS} rctcert accepts: the certificate enumerates the 2^n "
                "vertices of the joint-velocity box. Use a smaller model (the arm alone), "
                "or lock the joints you do not need by setting type=\"fixed\" on them in "
                "the URDF (lock_joints in the spec cannot help here: this limit applies to "
                "the file)",
                where="<robot>",
            )
        self.check_mimics(joints)
        info = UrdfInfo(path=self.source, name=robot_name, sha256=sha256, text=text,
                        root_link=root_link, links=tuple(links), joints=tuple(joints))
        static = set(info.static_links())
        moved_by = _moving_joint(joints)
        for elem in link_elems:
            self.check_link(elem, static=static, moved_by=moved_by)
        self.report_triangle()
        unlimited = [j.name for j in joints if j.unlimited]
        if unlimited:
            self.warnings.append(
                f"{_plural(unlimited, 'Joint', 'Joints')} {_quoted(unlimited)} "
                f"{'has' if len(unlimited) == 1 else 'have'} lower > upper in "
                "<limit>, Bullet's way of writing \"no limit\": rctcert reads "
                f"{'it' if len(unlimited) == 1 else 'them'} as unlimited, so the certified "
                "range is [region].q_min / q_max of the spec (for a revolute joint, "
                "[-pi, pi] by default, which covers every angle).")
        return dataclasses.replace(info, inertials=tuple(self.inertials),
                                   warnings=tuple(self.warnings),
                                   round_links=tuple(self.round_links))

    # -- whole-document checks -------------------------------------------------------

    def check_xacro(self) -> None:
        run_xacro = "this is a xacro source, not a URDF: run xacro first: " \
                    "`xacro robot.urdf.xacro > robot.urdf`"
        parents = {child: parent for parent in self.root.iter() for child in parent}
        for elem in self.root.iter():
            if not isinstance(elem.tag, str):
                continue
            if _is_xacro_name(elem.tag):
                local = elem.tag.split("}", 1)[1]
                raise self.fail(f"found the xacro element <xacro:{local}>; {run_xacro}",
                                where=f"<xacro:{local}>")
            for key, value in elem.attrib.items():
                if _is_xacro_name(key):
                    local = key.split("}", 1)[1]
                    where = _describe(elem, parents)
                    raise self.fail(
                        f"found the xacro attribute xacro:{local}=\"{value}\"; {run_xacro}",
                        where=where,
                    )
                if _XACRO_SUBST.search(value):
                    raise self.fail(
                        f"the attribute {key}=\"{value}\" holds an unexpanded xacro "
                        f"expression; {run_xacro}",
                        where=_describe(elem, parents),
                    )

    def link_names(self, link_elems: list[ET.Element]) -> list[str]:
        names: list[str] = []
        seen: set[str] = set()
        for i, elem in enumerate(link_elems, start=1):
            name = elem.get("name")
            if name is None or not name.strip():
                raise self.fail(f"<link> number {i} in the file has no name; add name=\"...\"",
                                where=f"<link> #{i}")
            if name in seen:
                raise self.fail(
                    f"two links are called '{name}'; link names must be unique: rename one",
                    where=f"link '{name}'",
                )
            seen.add(name)
            names.append(name)
        return names

    def unique_joint_names(self, joints: list[JointInfo]) -> None:
        seen: set[str] = set()
        for joint in joints:
            if joint.name in seen:
                raise self.fail(
                    f"two joints are called '{joint.name}'; joint names must be unique: "
                    "rename one",
                    where=f"joint '{joint.name}'",
                )
            seen.add(joint.name)

    def check_tree(self, links: list[str], joints: list[JointInfo]) -> str:
        """Check the links form one tree, iteratively; return the root link."""
        parent_joint: dict[str, JointInfo] = {}
        for joint in joints:
            if joint.parent == joint.child:
                raise self.fail(
                    f"joint '{joint.name}' has link '{joint.child}' as both parent and "
                    "child; remove the cycle: a joint connects two different links",
                    where=f"joint '{joint.name}'",
                )
            other = parent_joint.get(joint.child)
            if other is not None:
                raise self.fail(
                    f"link '{joint.child}' is the child of two joints, '{other.name}' "
                    f"(parent '{other.parent}') and '{joint.name}' (parent '{joint.parent}'), "
                    "which closes a kinematic loop that URDF (a tree) cannot describe: remove "
                    f"the cycle: link '{joint.child}' is the child of both '{other.name}' and "
                    f"'{joint.name}', so delete one of the two joints",
                    where=f"link '{joint.child}'",
                )
            parent_joint[joint.child] = joint
        roots = [name for name in links if name not in parent_joint]
        if len(roots) > 1:
            shown = ", ".join(repr(r) for r in roots[:10]) + (" ..." if len(roots) > 10 else "")
            raise self.fail(
                f"{len(roots)} links are the child of no joint ({shown}); a URDF has exactly "
                "one root link: connect the others to the tree with joints or remove them",
                where=f"link '{roots[1]}'",
            )
        children: dict[str, list[str]] = {}
        for joint in joints:
            children.setdefault(joint.parent, []).append(joint.child)
        reached: set[str] = set()
        if roots:
            stack = [roots[0]]
            while stack:
                link = stack.pop()
                reached.add(link)
                stack.extend(children.get(link, ()))
        if len(reached) == len(links):
            return roots[0]
        # Every unreached link has exactly one parent, so walking up from one must repeat.
        start = next(name for name in links if name not in reached)
        path = [start]
        on_path = {start: 0}
        while True:
            up = parent_joint[path[-1]].parent
            if up in on_path:
                cycle = path[on_path[up]:][::-1]
                break
            on_path[up] = len(path)
            path.append(up)
        loop = " -> ".join(repr(c) for c in [*cycle, cycle[0]])
        cycle_joints = ", ".join(repr(parent_joint[c].name) for c in cycle)
        raise self.fail(
            f"the joints {cycle_joints} form a kinematic cycle ({loop}); a URDF is a tree: "
            f"remove the cycle by deleting one of these joints"
            + ("" if roots else ", and keep one link (the base) that is the child of no joint"),
            where=f"link '{cycle[0]}'",
        )

    # -- joints ------------------------------------------------------------------------

    def joint(self, index: int, elem: ET.Element, links: set[str]) -> JointInfo:
        name = elem.get("name")
        if name is None or not name.strip():
            raise self.fail(f"<joint> number {index} in the file has no name; add name=\"...\"",
                            where=f"<joint> #{index}")
        where = f"joint '{name}'"
        jtype = elem.get("type")
        if jtype is None:
            raise self.fail(
                "the joint has no type; add type=\"revolute\", \"continuous\", "
                "\"prismatic\" or \"fixed\"",
                where=where,
            )
        if jtype in ("floating", "planar"):
            raise self.fail(
                f"the joint has type=\"{jtype}\"; rctcert certifies fixed-base arms: remove "
                "that joint (and the world link it hangs from), or fix it with "
                "type=\"fixed\"",
                where=where,
            )
        if jtype not in ACCEPTED_JOINT_TYPES:
            raise self.fail(
                f"unknown joint type=\"{jtype}\"; use one of "
                f"{', '.join(ACCEPTED_JOINT_TYPES)}",
                where=where,
            )
        parent = self.link_ref(elem, "parent", where, links)
        child = self.link_ref(elem, "child", where, links)
        for origin in self.children(elem, "origin", where, at_most_one=True):
            self.origin(origin, f"{where} <origin>")

        axis: tuple[float, float, float] | None = None
        if jtype != "fixed":
            axis = (1.0, 0.0, 0.0)
            raw_axis = "1 0 0"
            for axis_elem in self.children(elem, "axis", where, at_most_one=True):
                if axis_elem.get("xyz") is not None:
                    raw_axis = axis_elem.get("xyz", "")
                    axis = self.vector(axis_elem, "xyz", f"{where} <axis>")
            if math.hypot(*axis) < AXIS_MIN_NORM:
                raise self.fail(
                    f"the axis xyz=\"{raw_axis}\" is zero; give a nonzero "
                    "direction, e.g. xyz=\"0 0 1\"",
                    where=f"{where} <axis>",
                )

        lower = upper = velocity = effort = None
        unlimited = False
        limits = self.children(elem, "limit", where, at_most_one=True)
        if not limits and jtype in ("revolute", "prismatic"):
            unit = "rad" if jtype == "revolute" else "m"
            raise self.fail(
                f"the {jtype} joint has no <limit>, which the URDF specification requires; "
                f"add <limit lower=\"...\" upper=\"...\" velocity=\"...\" effort=\"...\"/> "
                f"(lower/upper in {unit})",
                where=where,
            )
        if limits and jtype != "fixed":
            lwhere = f"{where} <limit>"
            limit = limits[0]
            lo = self.number(limit, "lower", lwhere, default=0.0)
            hi = self.number(limit, "upper", lwhere, default=0.0)
            vel = self.number(limit, "velocity", lwhere)
            eff = self.number(limit, "effort", lwhere)
            if vel < 0:
                raise self.fail(
                    f"velocity=\"{limit.get('velocity')}\" is negative; give the velocity "
                    "limit as a positive number (rad/s or m/s)",
                    where=lwhere,
                )
            if eff < 0:
                raise self.fail(
                    f"effort=\"{limit.get('effort')}\" is negative; give the effort limit "
                    "as a positive number (N m or N)",
                    where=lwhere,
                )
            velocity = vel if vel > 0 else None
            effort = eff if eff > 0 else None
            if jtype != "continuous":
                if lo > hi:  # Bullet's "unlimited"; UrdfInfo.warnings says so
                    unlimited = True
                elif lo == hi and lo != 0.0:
                    raise self.fail(
                        f"lower = upper = {limit.get('lower')} is a zero-width range; if the "
                        "joint does not move, lock it (lock_joints in the spec, or "
                        "type=\"fixed\"), else give lower < upper",
                        where=lwhere,
                    )
                if lo < hi:
                    lower, upper = lo, hi
        mimic: tuple[str, float, float] | None = None
        for mimic_elem in self.children(elem, "mimic", where, at_most_one=True):
            mwhere = f"{where} <mimic>"
            target = mimic_elem.get("joint")
            if target is None or not target.strip():
                raise self.fail("the <mimic> has no joint attribute; add joint=\"...\" (the "
                                "joint this one follows) or remove the <mimic>", where=mwhere)
            if jtype != "fixed":
                mimic = (target,
                         self.number(mimic_elem, "multiplier", mwhere, default=1.0),
                         self.number(mimic_elem, "offset", mwhere, default=0.0))
        return JointInfo(name=name, type=jtype, parent=parent, child=child, axis=axis,
                         lower=lower, upper=upper, velocity=velocity, effort=effort,
                         unlimited=unlimited, mimic=mimic)

    def check_mimics(self, joints: list[JointInfo]) -> None:
        """A mimic must follow another, existing, movable joint, and mimics must not loop."""
        by_name = {j.name: j for j in joints}
        movable = [j.name for j in joints if j.type != "fixed"]
        for joint in joints:
            if joint.mimic is None:
                continue
            target = joint.mimic[0]
            where = f"joint '{joint.name}' <mimic>"
            if target == joint.name:
                raise self.fail(
                    f"<mimic joint=\"{target}\"> names the joint itself; a joint cannot "
                    "follow itself: name the joint it follows, or remove the <mimic>",
                    where=where)
            followed = by_name.get(target)
            if followed is None:
                raise self.fail(
                    f"<mimic joint=\"{target}\"> names a joint that does not exist; the "
                    f"movable joints are {_quoted(movable)}: fix the name, or remove the "
                    "<mimic>", where=where)
            if followed.type == "fixed":
                raise self.fail(
                    f"<mimic joint=\"{target}\"> names a fixed joint, which does not move; "
                    "name the movable joint this one follows, or remove the <mimic>",
                    where=where)
            seen = [joint.name]
            while followed is not None and followed.mimic is not None:
                if followed.name in seen:
                    loop = " -> ".join(repr(n) for n in [*seen, followed.name])
                    raise self.fail(
                        f"the mimic joints follow each other in a loop ({loop}); at least "
                        "one of them must follow a joint that is not a mimic: remove one "
                        "<mimic>", where=where)
                seen.append(followed.name)
                followed = by_name.get(followed.mimic[0])

    def link_ref(self, elem: ET.Element, tag: str, where: str, links: set[str]) -> str:
        found = self.children(elem, tag, where, at_most_one=True)
        if not found:
            raise self.fail(f"the joint has no <{tag} link=\"...\"/>; add it", where=where)
        name = found[0].get("link")
        if name is None or not name.strip():
            raise self.fail(f"<{tag}> has no link attribute; add link=\"...\"",
                            where=f"{where} <{tag}>")
        if name not in links:
            raise self.fail(
                f"<{tag} link=\"{name}\"> names a link that does not exist; add "
                f"<link name=\"{name}\"/> or fix the name",
                where=f"{where} <{tag}>",
            )
        return name

    # -- links -------------------------------------------------------------------------

    def check_link(self, elem: ET.Element, *, static: set[str],
                   moved_by: Mapping[str, str]) -> None:
        """Check one link's origins and inertial; record its mass and inertia.

        Args:
            elem: The ``<link>``.
            static: Links that never move (the root and links welded to it).
            moved_by: For every other link, the nearest movable joint above it.

        """
        name = elem.get("name", "")
        where = f"link '{name}'"
        for sub in ("visual", "collision"):
            for part in elem.findall(sub):
                for origin in part.findall("origin"):
                    self.origin(origin, f"{where} <{sub}>/<origin>")
                if part.find("geometry/cylinder") is not None or \
                        part.find("geometry/sphere") is not None:
                    if name not in self.round_links:
                        self.round_links.append(name)
        inertials = self.children(elem, "inertial", where, at_most_one=True)
        if not inertials:
            return
        inertial = inertials[0]
        iwhere = f"{where} <inertial>"
        for origin in self.children(inertial, "origin", iwhere, at_most_one=True):
            self.origin(origin, f"{iwhere}/<origin>")
        masses = self.children(inertial, "mass", iwhere, at_most_one=True)
        if not masses:
            raise self.fail(
                "the <inertial> has no <mass>; add <mass value=\"...\"/> in kilograms "
                "(or remove the <inertial> of a massless frame)",
                where=iwhere,
            )
        mwhere = f"{iwhere}/<mass>"
        raw_mass = masses[0].get("value")
        mass = self.number(masses[0], "value", mwhere, fix="give a positive mass in kilograms")
        if mass < 0:
            raise self.fail(f"the mass value=\"{raw_mass}\" is negative; give a positive mass "
                            "in kilograms", where=mwhere)
        inertias = self.children(inertial, "inertia", iwhere, at_most_one=True)
        if not inertias:
            raise self.fail(
                "the <inertial> has no <inertia>; add <inertia ixx=\"...\" ixy=\"...\" "
                "ixz=\"...\" iyy=\"...\" iyz=\"...\" izz=\"...\"/> in kg m^2",
                where=iwhere,
            )
        iner = inertias[0]
        vwhere = f"{iwhere}/<inertia>"
        ixx, ixy, ixz, iyy, iyz, izz = (
            self.number(iner, k, vwhere, fix="give the inertia about the centre of mass in "
                        "kg m^2") for k in _INERTIA_KEYS
        )
        shown = " ".join(f"{k}={iner.get(k)}" for k in _INERTIA_KEYS)
        if mass == 0 and any(v != 0 for v in (ixx, ixy, ixz, iyy, iyz, izz)):
            if name not in static:
                raise self.fail(
                    f"the mass is 0 but the inertia is not ({shown}); the link moves with "
                    f"joint '{moved_by.get(name, '?')}', so this inertia would enter M(q), and "
                    "a body with rotational inertia but no mass is not physical: give the "
                    "link's positive mass in kilograms, or set all six inertia values to 0 "
                    "for a massless frame",
                    where=mwhere,
                )
            self.warnings.append(
                f"Link '{name}' has mass 0 but a nonzero inertia ({shown}), the way pybullet "
                "marks a static base; it never moves (it is the root link or welded to it), "
                "so it does not enter M(q) and is ignored.")
            return
        self.inertials.append(LinkInertial(name, mass, (ixx, ixy, ixz, iyy, iyz, izz)))
        if mass == 0:
            return
        matrix = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
        moments = np.linalg.eigvalsh(matrix)
        tol = INERTIA_RTOL * max(abs(ixx + iyy + izz), 0.0)
        moments_txt = ", ".join(f"{m:.6g}" for m in moments)
        if moments[0] < -tol:
            raise self.fail(
                f"the inertia ({shown}) is not positive semi-definite: its principal "
                f"moments are {moments_txt} kg m^2; give the inertia tensor about the "
                "centre of mass in kg m^2 (check the diagonal is positive and the "
                "products ixy, ixz, iyz are not too large)",
                where=vwhere,
            )
        largest, others = float(moments[2]), float(moments[0] + moments[1])
        if largest > others + tol and name not in static:  # a static link never enters M(q)
            excess = largest - others
            share = (_percent(100 * excess / others) if others > tol
                     else "the whole moment (the other two are 0)")
            self.triangle.append((name, (
                f"link '{name}' by {share} (principal moments {moments_txt} kg m^2: the "
                f"largest exceeds the sum of the other two, {others:.6g}, by {excess:.3g})")))

    def report_triangle(self) -> None:
        """Warn about (or, strict, refuse) every inertia breaking the triangle inequality."""
        if not self.triangle:
            return
        links = [link for link, _ in self.triangle]
        measured = "; ".join(text for _, text in self.triangle)
        rule = ("a principal moment of inertia about the centre of mass is at most the sum of "
                "the other two for every physical body")
        if self.strict_inertia:
            raise self.fail(
                f"{_plural(links, 'the inertia of', 'the inertias of')} "
                f"{_plural(links, 'link', 'links')} {_quoted(links)} "
                f"{_plural(links, 'breaks', 'break')} the triangle inequality ({rule}): "
                f"{measured}. Correct the <inertia> values (the "
                "vendor's or a CAD tool's values about the centre of mass), or drop "
                "strict_inertia to accept them with a warning",
                where=f"link '{links[0]}' <inertial>/<inertia>",
            )
        self.warnings.append(
            f"{_plural(links, 'The inertia of', 'The inertias of')} "
            f"{len(links)} {_plural(links, 'link', 'links')} {_plural(links, 'breaks', 'break')} "
            f"the triangle inequality ({rule}): {measured}. The bounds stay valid for these "
            "values (the inertias are positive semi-definite, as the bounds need), but no "
            "real body has them, so the model is doubtful: check them with the vendor "
            "(strict_inertia = true in the spec, or --strict-inertia, refuses such a file).")

    # -- small parsers -----------------------------------------------------------------

    def children(self, elem: ET.Element, tag: str, where: str, *,
                 at_most_one: bool) -> list[ET.Element]:
        found = elem.findall(tag)
        if at_most_one and len(found) > 1:
            raise self.fail(
                f"has {len(found)} <{tag}> elements; keep exactly one (pinocchio would "
                "silently use the first)",
                where=where,
            )
        return found

    def number(self, elem: ET.Element, key: str, where: str, *,
               default: float | None = None, fix: str | None = None) -> float:
        raw = elem.get(key)
        if raw is None:
            if default is not None:
                return default
            raise self.fail(f"the attribute {key}=\"...\" is missing; add it"
                            + (f": {fix}" if fix else ""), where=where)
        value = _parse_float(raw)
        if value is None or not math.isfinite(value):
            raise self.fail(
                f"{key}=\"{raw}\" is not a finite number; "
                + (fix if fix else "give a plain decimal number such as 0.25"),
                where=where,
            )
        return value

    def vector(self, elem: ET.Element, key: str, where: str) -> tuple[float, float, float]:
        raw = elem.get(key, "")
        parts = raw.split()
        values = [_parse_float(p) for p in parts]
        if len(parts) != 3 or any(v is None or not math.isfinite(v) for v in values):
            raise self.fail(
                f"{key}=\"{raw}\" is not three finite numbers; give three numbers separated "
                "by spaces, e.g. \"0 0 1\"",
                where=where,
            )
        x, y, z = (float(v) for v in values if v is not None)
        return (x, y, z)

    def origin(self, elem: ET.Element, where: str) -> None:
        for key in ("xyz", "rpy"):
            if elem.get(key) is not None:
                self.vector(elem, key, where)


def _parse_float(raw: str) -> float | None:
    """Parse a strict decimal number (no Python-only forms like ``1_000``); None if not one."""
    raw = raw.strip()
    if not _NUMBER.fullmatch(raw):
        return None
    return float(raw)


def _moving_joint(joints: list[JointInfo]) -> dict[str, str]:
    """For each link below a movable joint, the nearest movable joint above it."""
    parent_joint = {j.child: j for j in joints}
    out: dict[str, str] = {}
    for link in parent_joint:
        path = []
        node: str | None = link
        found = None
        while node is not None and node in parent_joint:
            if node in out:
                found = out[node]
                break
            path.append(node)
            joint = parent_joint[node]
            if joint.type != "fixed":
                found = joint.name
                break
            node = joint.parent
        if found is not None:
            for n in path:
                out[n] = found
    return out


def _plural(items: Collection[object], one: str, many: str) -> str:
    return one if len(items) == 1 else many


def _quoted(names: Collection[str]) -> str:
    return ", ".join(f"'{n}'" for n in names) or "(none)"


def _percent(p: float) -> str:
    return f"{p:.2g} %" if p < 100 else f"{p:.0f} %"
