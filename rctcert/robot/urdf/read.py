"""Read a URDF file: from a path to a bounded, well-formed XML tree, then validated.

pinocchio is not safe on bad input: a kinematic cycle or a chain of a few thousand links
crashes it, a FIFO hangs it, a few hundred degrees of freedom exhaust memory in
``createData()``, and it silently accepts negative or unparseable masses, reversed or
zero-width limits, zero axes and xacro leftovers. :func:`read_urdf` reads the file itself
(a regular file of bounded size, UTF-8, strict XML without a DTD, bounded nesting) with the
standard library, hands the tree to :func:`rctcert.robot.urdf.validate.validate` for the
rest, and raises :class:`~rctcert.errors.InputError` with a message that names the element,
the bad value and the fix.
"""

from __future__ import annotations

import hashlib
import os
import stat
import xml.etree.ElementTree as ET

from rctcert.errors import InputError
from rctcert.robot.urdf.info import UrdfInfo
from rctcert.robot.urdf.validate import validate

MAX_FILE_BYTES = 20 * 1024 * 1024
"""Largest URDF file read (bytes). Real arm descriptions are well below 1 MB."""

MAX_XML_DEPTH = 64
"""Deepest element nesting accepted. A URDF needs six levels (robot, link, visual,
geometry, mesh, plus a vendor extension or two); a far deeper file is not a URDF, and would
exhaust the recursion of the XML serialiser."""


def read_urdf(path: str | os.PathLike[str], *, strict_inertia: bool = False) -> UrdfInfo:
    """Read and validate a URDF file.

    Checks the file itself (exists, regular file, at most :data:`MAX_FILE_BYTES`, UTF-8),
    strict XML (leading blank lines allowed, at most :data:`MAX_XML_DEPTH` levels deep), no
    xacro leftovers, unique names, a tree of at most
    :data:`~rctcert.robot.urdf.validate.MAX_LINKS` links and
    :data:`~rctcert.robot.urdf.validate.MAX_MOVABLE_JOINTS` movable joints, joint types,
    axes, origins, limits, mimic references and inertias.

    An inertia that breaks the triangle inequality (a principal moment above the sum of the
    other two) is positive semi-definite, so every bound of the certificate stays valid for
    it, but no physical body has it: it is reported in
    :attr:`~rctcert.robot.urdf.info.UrdfInfo.warnings`, or refused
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
    return validate(root, source, text=text, sha256=hashlib.sha256(data).hexdigest(),
                    strict_inertia=strict_inertia)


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
