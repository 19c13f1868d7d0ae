"""Loading a spec: from a file (with its includes) or from command-line values alone."""

from __future__ import annotations

import dataclasses
import hashlib
import os
from collections.abc import Mapping, Sequence
from dataclasses import fields
from pathlib import Path

import numpy as np

from rctcert.spec.model import Spec, _ReadOnlyMap
from rctcert.spec.parse import parse_spec
from rctcert.spec.read import merge_includes, read_toml
from rctcert.status import Source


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
    raw, data = read_toml(source)
    base_dir = Path(os.path.abspath(source)).parent
    data, included, includes = merge_includes(data, base_dir, source)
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
        if sources.get(key) == Source.SPEC:
            sources[key] = Source.included(origin)
    return dataclasses.replace(spec, sources=_ReadOnlyMap(sources), includes=includes)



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
    sources["robot"] = Source.FLAG
    sources["trajectory.qddot_max"] = Source.FLAG
    return Spec(
        **{f.name: getattr(spec, f.name) for f in fields(spec) if f.name != "sources"},
        sources=_ReadOnlyMap(sources),
    )
