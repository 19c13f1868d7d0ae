"""How spec errors are worded: where a value came from, what a check quotes, values as TOML."""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping
from typing import Protocol

from rctcert.errors import InputError


class Ctx:
    """Where the values being checked come from, for error messages.

    Attributes:
        source: The spec file, or ``"<dict>"`` / ``"<flags>"``.
        flags: The values were given on the command line (the message says so).

    """

    def __init__(self, source: str, *, flags: bool = False):
        self.source = source
        self.flags = flags

    def error(self, where: str, message: str) -> InputError:
        """The :class:`InputError` for ``message`` about the key path ``where``."""
        if self.flags:
            message = f"(given on the command line) {message}"
        return InputError(message, source=self.source, where=where)


class Described(Protocol):
    """What a check quotes from its key's description."""

    @property
    def unit(self) -> str:
        """The key's unit, e.g. ``"rad/s"``."""
        ...

    @property
    def example(self) -> str:
        """A valid value to quote, e.g. ``"kv = 50.0"``."""
        ...


Check = Callable[[object, str, Ctx, Described], object]
"""``check(value, where, ctx, key) -> stored value``; raises :class:`InputError`."""


def kind(value: object) -> str:
    """A value's TOML type, with its article: ``"an integer"``, ``"a table"``."""
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, int):
        return "an integer"
    if isinstance(value, float):
        return "a float"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, (list, tuple)):
        return "a list"
    if isinstance(value, Mapping):
        return "a table"
    return f"a {type(value).__name__}"


def show(value: object, limit: int | None = 60) -> str:
    """Render a value the way it would be written in TOML, shortened to ``limit`` chars.

    Args:
        value: A TOML value (tuples are written as lists).
        limit: The longest text returned (longer text ends in ``...``); ``None``: no limit.

    """
    if isinstance(value, bool):
        text = "true" if value else "false"
    elif isinstance(value, str):
        text = json.dumps(value, ensure_ascii=False)
    elif isinstance(value, float):
        text = repr(value)
    elif isinstance(value, (list, tuple)):
        text = "[" + ", ".join(show(v, limit) for v in value) + "]"
    elif isinstance(value, Mapping):
        text = "{" + ", ".join(f"{k} = {show(v, limit)}" for k, v in value.items()) + "}"
    else:
        text = str(value)
    if limit is not None and len(text) > limit:
        text = text[: limit - 3] + "..."
    return text


def fmt(x: float) -> str:
    """A number as short as ``%g`` writes it."""
    return f"{x:g}"


def bracketed(path: str) -> str:
    """The key path as messages write it: ``"region.q_min"`` -> ``"[region].q_min"``.

    Top-level keys stay bare, and a path already written with brackets is returned as is.
    """
    if path.startswith("["):
        return path
    table, dot, key = path.partition(".")
    return f"[{table}].{key}" if dot else path
