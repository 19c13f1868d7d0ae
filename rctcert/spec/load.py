"""Reading a spec: TOML, includes and overrides, validated once against the schema."""

from __future__ import annotations

import dataclasses
import difflib
import hashlib
import os
import re
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import fields
from pathlib import Path
from typing import Any

import numpy as np

from rctcert.errors import InputError
from rctcert.spec.model import (
    DEFAULT_ULTIMATE_BOUND,
    OVERRIDABLE,
    Controller,
    Region,
    Sampling,
    Spec,
    Trajectory,
    Uncertainty,
    _ReadOnlyMap,
)
from rctcert.spec.schema import (
    _SCHEMA,
    _TABLES,
    _TOP_KEYS,
    ALL_KEYS,
    _Ctx,
    _Key,
    _kind,
    _show,
    _where,
)

# --------------------------------------------------------------------------------------
# Parsing
# --------------------------------------------------------------------------------------


def _unknown_key(key: str, table: str | None, ctx: _Ctx, value: object) -> InputError:
    if table is None:
        allowed_keys = list(_TOP_KEYS)
        allowed_tables = list(_TABLES)
        is_table = isinstance(value, Mapping)
        pool = allowed_tables if is_table else allowed_keys + allowed_tables
        close = difflib.get_close_matches(key, pool, n=1, cutoff=0.6)
        what = f"unknown table [{key}]" if is_table else f"unknown top-level key '{key}'"
        where = f"[{key}]" if is_table else key
        msg = f"{what}."
        if close:
            shown = f"[{close[0]}]" if close[0] in _SCHEMA else f"'{close[0]}'"
            msg += f" Did you mean {shown}?"
        else:
            homes = [t for t, keys in _SCHEMA.items() if key in keys]
            if homes:
                msg += (f" '{key}' belongs in " + " or ".join(f"[{t}]" for t in homes)
                        + ": move it below that table header.")
        msg += (
            " The allowed top-level keys are " + ", ".join(allowed_keys)
            + " and the allowed tables are " + ", ".join(f"[{t}]" for t in allowed_tables)
            + "."
        )
        return ctx.error(where, msg)
    allowed = list(_SCHEMA[table])
    where = f"[{table}].{key}"
    msg = f"unknown key '{key}' in [{table}]."
    close = difflib.get_close_matches(key, allowed, n=1, cutoff=0.6)
    if close:
        msg += f" Did you mean '{close[0]}'?"
    elif key in _TOP_KEYS:
        msg += (f" '{key}' is a top-level key: in TOML every key after a [table] header "
                f"belongs to that table, so move '{key}' above the first table header.")
    else:
        homes = [t for t, keys in _SCHEMA.items() if key in keys and t != table]
        if homes:
            msg += f" '{key}' belongs in " + " or ".join(f"[{t}]" for t in homes) + "."
    msg += f" The allowed keys in [{table}] are " + ", ".join(allowed) + "."
    return ctx.error(where, msg)


def _copy_default(value: object) -> object:
    return tuple(value) if isinstance(value, list) else value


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
    ctx = _Ctx(source)
    if not isinstance(data, Mapping):
        raise ctx.error("", f"the spec must be a table of keys, got {_kind(data)}.")

    tables: dict[str, Mapping[str, object]] = {}
    for key, value in data.items():
        if key in _SCHEMA:
            if not isinstance(value, Mapping):
                raise ctx.error(
                    f"[{key}]",
                    f"'{key}' must be a table: write a [{key}] header followed by its keys "
                    f"(got {key} = {_show(value)}, {_kind(value)}). Its allowed keys are "
                    + ", ".join(_SCHEMA[key]) + ".",
                )
            tables[key] = value
        elif key in _TOP_KEYS:
            if isinstance(value, Mapping):
                raise ctx.error(
                    key,
                    f"'{key}' is a top-level key, not a table: write {key} = "
                    f"{_TOP_KEYS[key].example} above the first table header instead of "
                    f"[{key}].",
                )
        else:
            raise _unknown_key(str(key), None, ctx, value)
    for table, tdata in tables.items():
        for key, value in tdata.items():
            if key not in _SCHEMA[table]:
                raise _unknown_key(str(key), table, ctx, value)

    values: dict[str, object] = {}
    sources: dict[str, str] = {}
    given: set[str] = set()

    def take(path: str, meta: _Key, present: bool, raw: object) -> None:
        where = _where(path)
        if present:
            values[path] = meta.validate(raw, where, ctx)
            sources[path] = "spec"
            given.add(path)
        elif meta.required:
            raise ctx.error(where, _missing_message(path))
        else:
            values[path] = _copy_default(meta.default)
            sources[path] = "default"

    for key, meta in _TOP_KEYS.items():
        # The robot may come from the command line (`rctcert check ROBOT --spec FILE`).
        flagged = key == "robot" and (overrides or {}).get("robot") is not None
        take(key, meta, key in data or flagged, data.get(key, (overrides or {}).get(key)))
    for table, keys in _SCHEMA.items():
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
        sources["controller.ultimate_bound"] = "flag"
    elif "controller.ultimate_bound" in flags:
        values["controller.alpha"] = None
        sources["controller.alpha"] = "flag"

    v = values
    return Spec(
        source=source,
        sha256=sha256,
        base_dir=Path(base_dir),
        robot=v["robot"],  # type: ignore[arg-type]
        lock_joints=v["lock_joints"],  # type: ignore[arg-type]
        strict_inertia=v["strict_inertia"],  # type: ignore[arg-type]
        description=v["description"],  # type: ignore[arg-type]
        region=Region(
            q_min=v["region.q_min"],  # type: ignore[arg-type]
            q_max=v["region.q_max"],  # type: ignore[arg-type]
            qdot_max=v["region.qdot_max"],  # type: ignore[arg-type]
        ),
        trajectory=Trajectory(
            qdot_max=v["trajectory.qdot_max"],  # type: ignore[arg-type]
            qddot_max=v["trajectory.qddot_max"],  # type: ignore[arg-type]
        ),
        uncertainty=Uncertainty(
            mass_scale=v["uncertainty.mass_scale"],  # type: ignore[arg-type]
            payload_mass=v["uncertainty.payload_mass"],  # type: ignore[arg-type]
            payload_frame=v["uncertainty.payload_frame"],  # type: ignore[arg-type]
            payload_offset=v["uncertainty.payload_offset"],  # type: ignore[arg-type]
            viscous_friction=v["uncertainty.viscous_friction"],  # type: ignore[arg-type]
            coulomb_friction=v["uncertainty.coulomb_friction"],  # type: ignore[arg-type]
            disturbance=v["uncertainty.disturbance"],  # type: ignore[arg-type]
        ),
        controller=Controller(
            inertia=v["controller.inertia"],  # type: ignore[arg-type]
            coriolis=v["controller.coriolis"],  # type: ignore[arg-type]
            gravity=v["controller.gravity"],  # type: ignore[arg-type]
            kv=v["controller.kv"],  # type: ignore[arg-type]
            mu=v["controller.mu"],  # type: ignore[arg-type]
            ultimate_bound=v["controller.ultimate_bound"],  # type: ignore[arg-type]
            alpha=v["controller.alpha"],  # type: ignore[arg-type]
            theorem=v["controller.theorem"],  # type: ignore[arg-type]
        ),
        sampling=Sampling(
            samples=v["sampling.samples"],  # type: ignore[arg-type]
            seed=v["sampling.seed"],  # type: ignore[arg-type]
            method=v["sampling.method"],  # type: ignore[arg-type]
        ),
        sources=_ReadOnlyMap({k: sources[k] for k in ALL_KEYS}),
    )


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
    return f"{_where(path)} is required."  # pragma: no cover - every required key is above


def _check_region(values: Mapping[str, object], given: set[str], ctx: _Ctx) -> None:
    if not {"region.q_min", "region.q_max"} <= given:
        return
    lo, hi = values["region.q_min"], values["region.q_max"]
    lo_t = lo if isinstance(lo, tuple) else None
    hi_t = hi if isinstance(hi, tuple) else None
    if lo_t is not None and hi_t is not None and len(lo_t) != len(hi_t):
        return  # the length check against the joints reports this later
    n = len(lo_t) if lo_t is not None else len(hi_t) if hi_t is not None else 1
    lows = lo_t if lo_t is not None else (lo,) * n
    highs = hi_t if hi_t is not None else (hi,) * n
    for i, (a, b) in enumerate(zip(lows, highs, strict=True)):
        if not a < b:  # type: ignore[operator]
            entry = f" at entry {i + 1}" if n > 1 or lo_t is not None else ""
            raise ctx.error(
                "[region].q_min",
                f"[region].q_min must be below [region].q_max for every joint, but{entry} "
                f"q_min = {_show(a)} is not below q_max = {_show(b)}; swap or correct the "
                "bounds so that each joint's range [q_min, q_max] is non-empty.",
            )


def _apply_overrides(
    overrides: Mapping[str, object] | None,
    values: dict[str, object],
    sources: dict[str, str],
) -> set[str]:
    """Validate and apply flag overrides in place; return the key paths that were set."""
    if not overrides:
        return set()
    ctx = _Ctx("<flags>", flags=True)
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
        meta = _TOP_KEYS[table] if not key else _SCHEMA[table][key]
        values[path] = meta.validate(value, _where(path), ctx)
        sources[path] = "flag"
        applied.add(path)
    if {"controller.alpha", "controller.ultimate_bound"} <= applied:
        raise ctx.error(
            "[controller].alpha",
            "[controller].alpha and [controller].ultimate_bound were both set, but they are "
            "two ways to set the same robust gain: give only one of the two flags.",
        )
    return applied


_TOML_POS = re.compile(r"\(at line (\d+), column (\d+)\)")


def _read_toml(source: str) -> tuple[bytes, dict[str, Any]]:
    """The bytes of a TOML file and its parsed content; every failure an InputError."""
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


def load_spec(path: str | os.PathLike[str], overrides: Mapping[str, object] | None = None
              ) -> Spec:
    """Read a spec file, validate it completely, and apply command-line overrides.

    Args:
        path: The spec TOML file. Relative paths inside it (the robot URDF) are resolved
            against its directory.
        overrides: Values from command-line flags, keyed by key paths from
            :data:`OVERRIDABLE` (e.g. ``{"controller.kv": 40.0}``); ``None`` values are
            ignored. Flags win over the file, which wins over defaults.

    Returns:
        The validated, frozen spec, with :attr:`Spec.sha256` of the file bytes.

    Raises:
        InputError: If the file cannot be read, is not valid TOML (the message names the
            line and column), or fails validation.

    """
    source = os.fspath(path)
    raw, data = _read_toml(source)
    base_dir = Path(os.path.abspath(source)).parent
    data, included, includes = _merge_includes(data, base_dir, source)
    spec = parse_spec(
        data,
        source=source,
        base_dir=base_dir,
        sha256=hashlib.sha256(raw).hexdigest(),
        overrides=overrides,
    )
    if not includes:
        return spec
    sources = dict(spec.sources)
    for key, origin in included.items():
        if sources.get(key) == "spec":
            sources[key] = f"include:{origin}"
    return dataclasses.replace(spec, sources=_ReadOnlyMap(sources), includes=includes)


INCLUDABLE = ("kv", "mu", "ultimate_bound", "alpha", "theorem")
"""[controller] keys an included file may set: the gains that ``rctcert tune`` writes."""


def _merge_includes(data: dict[str, Any], base_dir: Path, source: str
                    ) -> tuple[dict[str, Any], dict[str, str], tuple[tuple[str, str], ...]]:
    """Merge the files named by the top-level ``include`` key into the spec's data.

    An included file (a gains file from ``rctcert tune``) may hold only a ``[controller]``
    table with the keys of :data:`INCLUDABLE`; a key set both in the spec and in an include
    is an error, so that no value silently shadows another.

    Returns:
        The merged data (without ``include``), key path -> included file for each merged
        key, and ``(path, sha256)`` of every included file.

    """
    if "include" not in data:
        return data, {}, ()
    data = {k: (dict(v) if isinstance(v, dict) else v) for k, v in data.items()}
    names = data.pop("include")
    if isinstance(names, str):
        names = [names]
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
        raise InputError(
            f"include must be a file name or a list of file names, not {_show(names)}; "
            'e.g. include = "gains.toml" (relative to this spec).', source=source,
            where="include")
    merged: dict[str, str] = {}
    hashes: list[tuple[str, str]] = []
    for name in names:
        inc_source = os.fspath(base_dir / name)
        raw, inc = _read_toml(inc_source)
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




def default_spec(
    robot: str,
    *,
    base_dir: Path,
    qddot_max: float | Sequence[float],
    overrides: Mapping[str, object] | None = None,
) -> Spec:
    """Build a spec from command-line values only (``rctcert check ROBOT`` without --spec).

    Every value is its default except ``robot`` and ``trajectory.qddot_max``, which are
    recorded with source ``"flag"``.

    Args:
        robot: Bundled robot name or URDF path (relative to ``base_dir``).
        base_dir: Directory a relative robot path is resolved against (usually the
            current directory).
        qddot_max: Bound on the desired joint accelerations, rad/s², one number or one
            per joint. Required: there is no sensible default.
        overrides: As for :func:`load_spec`.

    Returns:
        The validated spec, with :attr:`Spec.source` ``"<flags>"``.

    Raises:
        InputError: If a value is invalid.

    """
    qdd: object = list(qddot_max) if isinstance(qddot_max, (list, tuple, np.ndarray)) \
        else qddot_max
    if isinstance(qdd, list):
        qdd = [x.item() if isinstance(x, np.generic) else x for x in qdd]
    elif isinstance(qdd, np.generic):
        qdd = qdd.item()
    data = {"robot": robot, "trajectory": {"qddot_max": qdd}}
    spec = parse_spec(data, source="<flags>", base_dir=base_dir, overrides=overrides)
    sources = dict(spec.sources)
    sources["robot"] = "flag"
    sources["trajectory.qddot_max"] = "flag"
    return Spec(
        **{f.name: getattr(spec, f.name) for f in fields(spec) if f.name != "sources"},
        sources=_ReadOnlyMap(sources),
    )
