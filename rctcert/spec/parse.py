"""Parsing a spec: a TOML mapping checked against the schema into the frozen :class:`Spec`.

Every key is checked by its schema entry, absent keys take their defaults, the rules that
tie keys together (``alpha`` or ``ultimate_bound``, ``q_min < q_max``) are applied, and
command-line overrides are checked and applied last. :attr:`Spec.sources` records where
each value came from.
"""

from __future__ import annotations

import difflib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from rctcert.errors import InputError
from rctcert.spec.joints import check_region
from rctcert.spec.messages import Ctx, bracketed, kind, show
from rctcert.spec.model import (
    DEFAULT_ULTIMATE_BOUND,
    OVERRIDABLE,
    Controller,
    Proof,
    Region,
    Sampling,
    Spec,
    Trajectory,
    Uncertainty,
    _ReadOnlyMap,
)
from rctcert.spec.schema import ALL_KEYS, SCHEMA, TOP_KEYS, Key
from rctcert.status import Source

_TABLE_TYPES: dict[str, type] = {"region": Region, "trajectory": Trajectory,
                                 "uncertainty": Uncertainty, "controller": Controller,
                                 "sampling": Sampling, "proof": Proof}
"""The frozen object of each table; its fields are the table's keys."""


def parse_spec(
    data: Mapping[str, object],
    *,
    source: str,
    base_dir: Path,
    sha256: str = "",
    overrides: Mapping[str, object] | None = None,
) -> Spec:
    """Validate spec data (as parsed from TOML) into a :class:`Spec`.

    Args:
        data: The parsed TOML document (top-level keys and tables).
        source: Where the data came from, for error messages and :attr:`Spec.source`:
            the spec file path, or ``"<dict>"`` / ``"<flags>"``.
        base_dir: Directory relative paths are resolved against.
        sha256: Hex SHA-256 of the spec file bytes, ``""`` when there is no file.
        overrides: Values from command-line flags, keyed by key paths from
            :data:`OVERRIDABLE`; ``None`` values are ignored.

    Returns:
        The validated, frozen spec.

    Raises:
        InputError: For any unknown key or table, wrong type, out-of-range value,
            missing required key, or invalid override.

    """
    ctx = Ctx(source)
    if not isinstance(data, Mapping):
        raise ctx.error("", f"the spec must be a table of keys, got {kind(data)}.")

    tables: dict[str, Mapping[str, object]] = {}
    for key, value in data.items():
        if key in SCHEMA:
            if not isinstance(value, Mapping):
                raise ctx.error(
                    f"[{key}]",
                    f"'{key}' must be a table: write a [{key}] header followed by its keys "
                    f"(got {key} = {show(value)}, {kind(value)}). Its allowed keys are "
                    + ", ".join(SCHEMA[key]) + ".",
                )
            tables[key] = value
        elif key in TOP_KEYS:
            if isinstance(value, Mapping):
                raise ctx.error(
                    key,
                    f"'{key}' is a top-level key, not a table: write {key} = "
                    f"{TOP_KEYS[key].example} above the first table header instead of "
                    f"[{key}].",
                )
        else:
            raise _unknown_key(str(key), None, ctx, value)
    for table, tdata in tables.items():
        for key, value in tdata.items():
            if key not in SCHEMA[table]:
                raise _unknown_key(str(key), table, ctx, value)

    values: dict[str, Any] = {}
    sources: dict[str, str] = {}
    given: set[str] = set()

    def take(path: str, meta: Key, present: bool, raw: object) -> None:
        where = bracketed(path)
        if present:
            values[path] = meta.validate(raw, where, ctx)
            sources[path] = Source.SPEC
            given.add(path)
        elif meta.required:
            raise ctx.error(where, _missing_message(path))
        else:
            values[path] = _copy_default(meta.default)
            sources[path] = Source.DEFAULT

    for key, meta in TOP_KEYS.items():
        # The robot may come from the command line (`rctcert check ROBOT --spec FILE`).
        flagged = key == "robot" and (overrides or {}).get("robot") is not None
        take(key, meta, key in data or flagged, data.get(key, (overrides or {}).get(key)))
    for table, keys in SCHEMA.items():
        tdata = tables.get(table, {})
        for key, meta in keys.items():
            take(f"{table}.{key}", meta, key in tdata, tdata.get(key))

    # Both alpha and ultimate_bound in the file: ambiguous, whatever the flags say.
    if "controller.alpha" in given and "controller.ultimate_bound" in given:
        raise ctx.error(
            "[controller].alpha",
            "[controller].alpha and [controller].ultimate_bound are both given, but they "
            "are two ways to set the same robust gain: keep one of them and delete the "
            "other (without either, ultimate_bound defaults to "
            f"{DEFAULT_ULTIMATE_BOUND} rad/s).",
        )
    if "controller.alpha" in given:
        values["controller.ultimate_bound"] = None

    _check_region(values, given, ctx)

    flags = _apply_overrides(overrides, values, sources)
    if "controller.alpha" in flags:
        values["controller.ultimate_bound"] = None
        sources["controller.ultimate_bound"] = Source.FLAG
    elif "controller.ultimate_bound" in flags:
        values["controller.alpha"] = None
        sources["controller.alpha"] = Source.FLAG

    return Spec(
        source=source,
        sha256=sha256,
        base_dir=Path(base_dir),
        **{key: values[key] for key in TOP_KEYS},
        **{table: cls(**{key: values[f"{table}.{key}"] for key in SCHEMA[table]})
           for table, cls in _TABLE_TYPES.items()},
        sources=_ReadOnlyMap({k: sources[k] for k in ALL_KEYS}),
    )


def _unknown_key(key: str, table: str | None, ctx: Ctx, value: object) -> InputError:
    """The error for a key or table the schema does not have: a close match, or its home."""
    if table is None:
        allowed_keys = list(TOP_KEYS)
        allowed_tables = list(SCHEMA)
        is_table = isinstance(value, Mapping)
        pool = allowed_tables if is_table else allowed_keys + allowed_tables
        close = difflib.get_close_matches(key, pool, n=1, cutoff=0.6)
        what = f"unknown table [{key}]" if is_table else f"unknown top-level key '{key}'"
        where = f"[{key}]" if is_table else key
        msg = f"{what}."
        if close:
            shown = f"[{close[0]}]" if close[0] in SCHEMA else f"'{close[0]}'"
            msg += f" Did you mean {shown}?"
        else:
            homes = [t for t, keys in SCHEMA.items() if key in keys]
            if homes:
                msg += (f" '{key}' belongs in " + " or ".join(f"[{t}]" for t in homes)
                        + ": move it below that table header.")
        msg += (
            " The allowed top-level keys are " + ", ".join(allowed_keys)
            + " and the allowed tables are " + ", ".join(f"[{t}]" for t in allowed_tables)
            + "."
        )
        return ctx.error(where, msg)
    allowed = list(SCHEMA[table])
    where = f"[{table}].{key}"
    msg = f"unknown key '{key}' in [{table}]."
    close = difflib.get_close_matches(key, allowed, n=1, cutoff=0.6)
    if close:
        msg += f" Did you mean '{close[0]}'?"
    elif key in TOP_KEYS:
        msg += (f" '{key}' is a top-level key: in TOML every key after a [table] header "
                f"belongs to that table, so move '{key}' above the first table header.")
    else:
        homes = [t for t, keys in SCHEMA.items() if key in keys and t != table]
        if homes:
            msg += f" '{key}' belongs in " + " or ".join(f"[{t}]" for t in homes) + "."
    msg += f" The allowed keys in [{table}] are " + ", ".join(allowed) + "."
    return ctx.error(where, msg)


def _copy_default(value: object) -> object:
    return tuple(value) if isinstance(value, list) else value


def _missing_message(path: str) -> str:
    if path == "robot":
        return (
            'the spec has no robot: add robot = "ur5" (a bundled robot name) or '
            'robot = "path/to/robot.urdf" (relative to the spec file) at the top of the '
            "file, above the first [table] header."
        )
    if path == "trajectory.qddot_max":
        return (
            "[trajectory].qddot_max is required: it bounds the desired trajectories' joint "
            "accelerations |q̈_d,i| (rad/s^2), as one number for all joints or one per "
            "joint; add e.g. qddot_max = 5.0 under a [trajectory] header (`rctcert init "
            "ROBOT` writes a starter spec)."
        )
    return f"{bracketed(path)} is required."  # pragma: no cover - every required key is above



def _check_region(values: Mapping[str, Any], given: set[str], ctx: Ctx) -> None:
    """Check ``q_min < q_max`` when the spec gives both (broadcasting a single number)."""
    if not {"region.q_min", "region.q_max"} <= given:
        return
    lo, hi = values["region.q_min"], values["region.q_max"]
    lo_t = lo if isinstance(lo, tuple) else None
    hi_t = hi if isinstance(hi, tuple) else None
    if lo_t is not None and hi_t is not None and len(lo_t) != len(hi_t):
        return  # the length check against the joints reports this later
    n = len(lo_t) if lo_t is not None else len(hi_t) if hi_t is not None else 1
    check_region(lo_t if lo_t is not None else (lo,) * n,
                 hi_t if hi_t is not None else (hi,) * n,
                 source=ctx.source, numbered=n > 1 or lo_t is not None)


def _apply_overrides(
    overrides: Mapping[str, object] | None,
    values: dict[str, Any],
    sources: dict[str, str],
) -> set[str]:
    """Validate and apply flag overrides in place; return the key paths that were set."""
    if not overrides:
        return set()
    ctx = Ctx("<flags>", flags=True)
    applied: set[str] = set()
    for path, value in overrides.items():
        if path not in OVERRIDABLE:
            close = difflib.get_close_matches(str(path), OVERRIDABLE, n=1, cutoff=0.6)
            hint = f" Did you mean '{close[0]}'?" if close else ""
            raise InputError(
                f"'{path}' cannot be set from the command line.{hint} Only these keys can: "
                + ", ".join(OVERRIDABLE) + "; set anything else in the spec file.",
                source="<flags>",
                where=str(path),
            )
        if value is None:
            continue
        table, _, key = path.partition(".")
        meta = TOP_KEYS[table] if not key else SCHEMA[table][key]
        values[path] = meta.validate(value, bracketed(path), ctx)
        sources[path] = Source.FLAG
        applied.add(path)
    if {"controller.alpha", "controller.ultimate_bound"} <= applied:
        raise ctx.error(
            "[controller].alpha",
            "[controller].alpha and [controller].ultimate_bound were both set, but they are "
            "two ways to set the same robust gain: give only one of the two flags.",
        )
    return applied

