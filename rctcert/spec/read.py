"""Reading spec files: TOML text to a mapping, with the gains files it ``include``s merged in.

Nothing here knows the schema beyond :data:`INCLUDABLE`: the merged mapping is checked by
:func:`rctcert.spec.parse.parse_spec`.
"""

from __future__ import annotations

import hashlib
import os
import re
import tomllib
from pathlib import Path
from typing import Any

from rctcert.errors import InputError
from rctcert.spec.messages import show

_TOML_POS = re.compile(r"\(at line (\d+), column (\d+)\)")


def read_toml(source: str) -> tuple[bytes, dict[str, Any]]:
    """The bytes of a TOML file and its parsed content.

    Args:
        source: The file's path, as given (relative to the current directory).

    Returns:
        The file's bytes (for its SHA-256) and the parsed document.

    Raises:
        InputError: The file cannot be read, is not UTF-8, or is not valid TOML (the
            message names the line and column and quotes the line).

    """
    try:
        raw = Path(source).read_bytes()
    except OSError as exc:
        raise InputError(
            f"cannot read the spec file: {exc.strerror or exc}; check the path (it is "
            "taken relative to the current directory).",
            source=source,
        ) from exc
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(
            f"the spec file is not valid UTF-8 (byte {exc.start}); save it as UTF-8 text.",
            source=source,
        ) from exc
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        detail = str(exc)
        m = _TOML_POS.search(detail)
        where = None
        line_text = ""
        if "at end of document" in detail:
            where = f"line {max(len(text.splitlines()), 1)} (end of file)"
            line_text = " Something opened earlier (a list, string or table) is not closed."
        elif m:
            lineno, col = int(m.group(1)), int(m.group(2))
            where = f"line {lineno}, column {col}"
            lines = text.splitlines()
            if 1 <= lineno <= len(lines):
                line_text = f" The line reads: {lines[lineno - 1].strip()!r}."
        raise InputError(
            f"the spec file is not valid TOML: {detail}.{line_text} Fix the syntax there "
            '(strings need double quotes, lists are written [1.0, 2.0], tables start with a '
            "[name] header, and each key may appear only once per table).",
            source=source,
            where=where,
        ) from exc
    return raw, data


INCLUDABLE = ("kv", "mu", "ultimate_bound", "alpha", "theorem")
"""[controller] keys an included file may set: the gains that ``rctcert tune`` writes."""


def merge_includes(data: dict[str, Any], base_dir: Path, source: str
                    ) -> tuple[dict[str, Any], dict[str, str], tuple[tuple[str, str], ...]]:
    """Merge the files named by the top-level ``include`` key into the spec's data.

    An included file (a gains file from ``rctcert tune``) may hold only a ``[controller]``
    table with the keys of :data:`INCLUDABLE`; a key set both in the spec and in an include
    is an error, so that no value silently shadows another.

    Args:
        data: The spec's parsed TOML.
        base_dir: The spec's directory; included names are relative to it.
        source: The spec file, for error messages.

    Returns:
        The merged data (without ``include``), key path -> included file for each merged
        key, and ``(path, sha256)`` of every included file.

    Raises:
        InputError: ``include`` is not a name or a list of names, an included file cannot
            be read or holds anything but :data:`INCLUDABLE` gains, or a gain is set twice.

    """
    if "include" not in data:
        return data, {}, ()
    data = {k: (dict(v) if isinstance(v, dict) else v) for k, v in data.items()}
    names = data.pop("include")
    if isinstance(names, str):
        names = [names]
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
        raise InputError(
            f"include must be a file name or a list of file names, not {show(names)}; "
            'e.g. include = "gains.toml" (relative to this spec).', source=source,
            where="include")
    merged: dict[str, str] = {}
    hashes: list[tuple[str, str]] = []
    for name in names:
        inc_source = os.fspath(base_dir / name)
        raw, inc = read_toml(inc_source)
        hashes.append((name, hashlib.sha256(raw).hexdigest()))
        for table, values in inc.items():
            if table != "controller" or not isinstance(values, dict):
                raise InputError(
                    f"an included file may only hold a [controller] table with gains "
                    f"({', '.join(INCLUDABLE)}), not {table!r}; move it into the spec.",
                    source=inc_source, where=str(table))
            for key, value in values.items():
                if key not in INCLUDABLE:
                    raise InputError(
                        f"[controller].{key} cannot come from an included file; only "
                        f"{', '.join(INCLUDABLE)} can. Set it in the spec.",
                        source=inc_source, where=f"[controller].{key}")
                path = f"controller.{key}"
                controller = data.setdefault("controller", {})
                if key in controller:
                    where = merged.get(path, source)
                    raise InputError(
                        f"[controller].{key} is set both in {where} and in {inc_source}; "
                        "keep it in one place.", source=inc_source, where=f"[controller].{key}")
                controller[key] = value
                merged[path] = name
    return data, merged, tuple(hashes)
