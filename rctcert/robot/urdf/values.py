"""The context every URDF check runs in: strict reading of an element's values, one error type.

The checks of :mod:`rctcert.robot.urdf.validate` and its helpers never read an attribute
directly: :meth:`Context.number` and :meth:`Context.vector` accept plain finite decimals
only (not Python's ``1_000`` or ``inf``), :meth:`Context.children` refuses a repeated
element pinocchio would silently ignore, and every refusal is the
:class:`~rctcert.errors.InputError` of :meth:`Context.fail`, which names the file.
:func:`quoted` and :func:`plural` word the lists of names in the messages.
"""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET
from collections.abc import Collection
from dataclasses import dataclass

from rctcert.errors import InputError

_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?|[+-]?(?:nan|inf|infinity)", re.I)


@dataclass(frozen=True)
class Context:
    """The file being checked, and the strict readers of its elements' values.

    Attributes:
        source: The path as given, as a string: every message names it.

    """

    source: str

    def fail(self, message: str, where: str | None = None) -> InputError:
        """The error to raise for a bad element.

        Args:
            message: What is wrong and the fix.
            where: The element, e.g. ``"joint 'elbow' <limit>"``.

        Returns:
            The error (the caller raises it, so that type checkers see the raise).

        """
        return InputError(message, source=self.source, where=where)

    def children(self, elem: ET.Element, tag: str, where: str, *,
                 at_most_one: bool) -> list[ET.Element]:
        """The ``<tag>`` children of ``elem``.

        Args:
            elem: The parent element.
            tag: The child tag.
            where: ``elem`` for messages.
            at_most_one: Refuse more than one such child.

        Returns:
            The children, in file order.

        Raises:
            InputError: ``at_most_one`` and there are several.

        """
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
        """The attribute ``key`` of ``elem`` as a finite number.

        Args:
            elem: The element.
            key: The attribute name.
            where: ``elem`` for messages.
            default: The value when the attribute is absent; ``None`` makes it required.
            fix: How to fix a missing or bad value, for the message.

        Returns:
            The value, in the unit of the attribute.

        Raises:
            InputError: The attribute is required and missing, or not a finite number.

        """
        raw = elem.get(key)
        if raw is None:
            if default is not None:
                return default
            raise self.fail(f"the attribute {key}=\"...\" is missing; add it"
                            + (f": {fix}" if fix else ""), where=where)
        value = parse_float(raw)
        if value is None or not math.isfinite(value):
            raise self.fail(
                f"{key}=\"{raw}\" is not a finite number; "
                + (fix if fix else "give a plain decimal number such as 0.25"),
                where=where,
            )
        return value

    def vector(self, elem: ET.Element, key: str, where: str) -> tuple[float, float, float]:
        """The attribute ``key`` of ``elem`` as three finite numbers.

        Args:
            elem: The element.
            key: The attribute name (``xyz``, ``rpy``).
            where: ``elem`` for messages.

        Returns:
            The three values, in the unit of the attribute (m, rad, or none for an axis).

        Raises:
            InputError: The attribute is missing or not three finite numbers.

        """
        raw = elem.get(key, "")
        parts = raw.split()
        values = [parse_float(p) for p in parts]
        if len(parts) != 3 or any(v is None or not math.isfinite(v) for v in values):
            raise self.fail(
                f"{key}=\"{raw}\" is not three finite numbers; give three numbers separated "
                "by spaces, e.g. \"0 0 1\"",
                where=where,
            )
        x, y, z = (float(v) for v in values if v is not None)
        return (x, y, z)

    def origin(self, elem: ET.Element, where: str) -> None:
        """Check an ``<origin>``: its ``xyz`` (m) and ``rpy`` (rad), when given, are 3-vectors.

        Raises:
            InputError: One of them is not three finite numbers.

        """
        for key in ("xyz", "rpy"):
            if elem.get(key) is not None:
                self.vector(elem, key, where)


def parse_float(raw: str) -> float | None:
    """Parse a strict decimal number (no Python-only forms like ``1_000``); None if not one."""
    raw = raw.strip()
    if not _NUMBER.fullmatch(raw):
        return None
    return float(raw)


def plural(items: Collection[object], one: str, many: str) -> str:
    """``one`` for a single item, else ``many``."""
    return one if len(items) == 1 else many


def quoted(names: Collection[str]) -> str:
    """Names as ``'a', 'b'`` for a message; ``(none)`` for none."""
    return ", ".join(f"'{n}'" for n in names) or "(none)"
