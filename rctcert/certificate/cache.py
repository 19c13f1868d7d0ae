"""A cache of certificates, keyed by what a certificate depends on.

A certificate is deterministic: the URDF bytes, the spec bytes, the command-line
overrides and the rctcert version (with its certificate schema) fix every number in it,
apart from ``created`` and ``command``. So an unchanged ``rctcert check`` in CI can return
the stored certificate instead of sampling again: hashing two files and reading one JSON
file costs milliseconds.

Entries live in ``$RCTCERT_CACHE/certificates`` (the same root as the compiled models of
:mod:`rctcert.native.build`), default ``~/.cache/rctcert/certificates``, one ``<key>.json``
per key, written atomically. A missing, unreadable or foreign entry is a miss, never an
error. Delete the folder to empty the cache.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from rctcert import __version__
from rctcert.certificate.document import SCHEMA, Certificate
from rctcert.errors import InputError
from rctcert.files import cache_root, write_atomic
from rctcert.robot.catalog import locate
from rctcert.spec import Spec


def cache_dir() -> Path:
    """Where certificates are cached.

    ``$RCTCERT_CERT_CACHE``, else ``$RCTCERT_CACHE/certificates``, else
    ``~/.cache/rctcert/certificates``.
    """
    if os.environ.get("RCTCERT_CERT_CACHE"):
        return Path(os.environ["RCTCERT_CERT_CACHE"])
    return cache_root() / "certificates"


PACKAGE = Path(__file__).resolve().parents[1]
"""The rctcert package folder (this module lives in its ``certificate/``)."""

SOURCE_SUFFIXES = (".py", ".j2", ".urdf", ".html", ".c", ".in")


def source_files() -> list[Path]:
    """Every file of rctcert whose change may change a certificate, sorted."""
    return sorted(p for p in PACKAGE.rglob("*") if p.suffix in SOURCE_SUFFIXES and p.is_file())


@functools.cache
def code_digest() -> str:
    """SHA-256 over rctcert's own source files: a changed engine never hits an old entry.

    The version string alone would not do during development, when the code changes
    under one version number.
    """
    h = hashlib.sha256(__version__.encode())
    for path in source_files():
        h.update(str(path.relative_to(PACKAGE)).encode() + b"\0" + path.read_bytes())
    return h.hexdigest()


def file_sha256(path: str | Path) -> str:
    """Hex SHA-256 of a file's bytes (the hash the certificate records)."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def cache_key(urdf_sha: str, spec_sha: str, overrides: Mapping[str, Any] | None = None,
              version: str | None = None) -> str:
    """The key of a run: hex SHA-256 over the inputs that fix its certificate.

    Args:
        urdf_sha: SHA-256 of the URDF file.
        spec_sha: SHA-256 of the spec file.
        overrides: Command-line overrides (``{"controller.kv": 5e6, ...}``); entries
            that are None (flag not given) are ignored, so they do not split the cache.
        version: rctcert's version and source digest (default :func:`code_digest`); the
            certificate schema is part of the key too.

    """
    given = {str(k): v for k, v in (overrides or {}).items() if v is not None}
    material = {"urdf": urdf_sha, "spec": spec_sha, "overrides": given,
                "version": code_digest() if version is None else version, "schema": SCHEMA}
    text = json.dumps(material, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def spec_cache_key(spec: Spec, extra: Mapping[str, Any] | None = None) -> str:
    """:func:`cache_key` of a loaded spec: every resolved value, its sources and its URDF.

    The key covers :meth:`Spec.to_dict` (every value after flags and includes, where each
    came from, the spec's path as given), the hashes of the spec file, its includes and
    the URDF file, and ``extra`` (the run options). Costs two file reads, no robot load.
    """
    try:
        urdf_sha = file_sha256(locate(spec.robot, spec.base_dir))
    except (OSError, InputError):  # let check() report a bad robot the usual way
        urdf_sha = f"unreadable:{spec.robot}"
    given = {**(extra or {}), "spec.values": spec.to_dict(),
             "spec.includes": [list(pair) for pair in spec.includes]}
    return cache_key(urdf_sha, spec.sha256, given)


def _path(key: str) -> Path:
    if not key or any(c not in "0123456789abcdef" for c in key):
        raise ValueError(f"not a cache key: {key!r} (expected the hex digest of cache_key)")
    return cache_dir() / f"{key}.json"


def lookup(key: str) -> dict[str, Any] | None:
    """The certificate stored under ``key``, or None (absent, unreadable, other schema)."""
    path = _path(key)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(data, dict) or data.get("schema") != SCHEMA:
        return None
    return data


def store(key: str, cert: Mapping[str, Any]) -> Path:
    """Store ``cert`` under ``key`` (atomically: readers never see half a file)."""
    path = _path(key)
    path.parent.mkdir(parents=True, exist_ok=True)
    return write_atomic(path, Certificate(dict(cert)).to_json())


__all__ = ["cache_dir", "cache_key", "file_sha256", "lookup", "spec_cache_key", "store"]
