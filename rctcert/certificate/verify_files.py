"""The files a certificate names (URDF, spec, included files), hashed again from disk.

:func:`check_files` resolves each stored path (relative ones against the directory
``rctcert check`` ran in, a bundled robot also at its installed place), hashes the file
and compares with the stored SHA-256; a file that cannot be found is a ``missing`` finding.
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from rctcert.certificate.findings import Mismatch, VerifyReport
from rctcert.errors import InputError
from rctcert.robot.catalog import BUNDLED


def check_files(cert: Mapping[str, Any], base: Path, rep: VerifyReport) -> None:
    """Hash the URDF, the spec and its includes again and record each comparison in ``rep``.

    Args:
        cert: The certificate.
        base: The directory relative paths are resolved against.
        rep: The report the findings are added to.

    """
    robot = cert["robot"]
    candidates = [_resolve(robot.get("urdf"), base)]
    if robot.get("name") in BUNDLED:  # moved since (another venv): hash the bundled file
        try:
            candidates.append(BUNDLED[robot["name"]].urdf_path())
        except InputError:  # example-robot-data absent: only the stored path remains
            pass
    _check_file(rep, "robot.urdf_sha256", robot.get("urdf_sha256"), candidates, "URDF")
    spec = cert.get("spec", {})
    if not spec.get("sha256") or str(spec.get("path", "")).startswith("<"):
        rep.notes.append(f"spec {spec.get('path')!r} is not a file: its hash is not checked")
        return
    spec_path = _resolve(spec.get("path"), base)
    _check_file(rep, "spec.sha256", spec["sha256"], [spec_path], "spec")
    for i, inc in enumerate(spec.get("includes") or []):
        inc_path = None if spec_path is None else spec_path.parent / str(inc.get("path"))
        _check_file(rep, f"spec.includes[{i}].sha256", inc.get("sha256"), [inc_path],
                    "included file")


def _resolve(p: Any, base: Path) -> Path | None:
    if not p:
        return None
    path = Path(str(p)).expanduser()
    return path if path.is_absolute() else base / path


def _check_file(rep: VerifyReport, where: str, stored: Any, candidates: list[Path | None],
                what: str) -> None:
    paths = [p for p in candidates if p is not None]
    found = next((p for p in paths if p.is_file()), None)
    if found is None:
        shown = ", ".join(str(p) for p in paths) or "no path recorded"
        rep.mismatches.append(Mismatch(where, stored, None, f"{what} file not found: {shown}; "
                                       "run verify from the directory `rctcert check` ran in, "
                                       "or pass base_dir", kind="missing"))
        return
    if paths and found != paths[0]:
        rep.notes.append(f"{what} not at the stored path {paths[0]}; hashed {found} instead")
    actual = hashlib.sha256(found.read_bytes()).hexdigest()
    rep._expect(where, stored, actual, f"{what} {found} changed since the certificate was "
                "written")



__all__ = ["check_files"]
