"""The shipped certificates are pinned: re-running their specs gives the same certificate.

This is the guard for behaviour-preserving changes (a restructure, a faster kernel): every
field of ``reports/<spec>/certificate.json`` must come out the same, apart from the
timestamp, the digest that covers it, the library versions and where the URDF sits on this
machine. A change that is meant to
move a number regenerates the reports (``python -m rctcert.report.shipped``) in the same
commit, and the diff of the certificates shows what moved.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import pytest

from rctcert.report.shipped import regenerate_one, shipped_specs

UNPINNED = ("created", "digest", "versions")
"""Top-level fields that change without the result changing."""


def pinned(cert: dict[str, Any]) -> dict[str, Any]:
    """The fields a behaviour-preserving change must reproduce.

    ``robot.urdf`` is where the file sits on this machine (a bundled robot lives in the
    virtual environment); ``robot.urdf_sha256`` pins its content.
    """
    out = {k: v for k, v in cert.items() if k not in UNPINNED}
    out["robot"] = {k: v for k, v in out["robot"].items() if k != "urdf"}
    return out


def _differences(a: Any, b: Any, where: str = "") -> list[str]:
    if isinstance(a, dict) and isinstance(b, dict):
        out = [f"{where}.{k}: only in one" for k in sorted(set(a) ^ set(b))]
        for k in sorted(set(a) & set(b)):
            out += _differences(a[k], b[k], f"{where}.{k}")
        return out
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return [f"{where}: {len(a)} items, was {len(b)}"]
        return [d for i, (x, y) in enumerate(zip(a, b, strict=True))
                for d in _differences(x, y, f"{where}[{i}]")]
    return [] if a == b else [f"{where}: {a!r}, was {b!r}"]


@pytest.mark.slow
@pytest.mark.parametrize("spec", [p.name for p in shipped_specs(
    Path(__file__).resolve().parents[1] / "specs")])
def test_shipped_certificate_is_reproduced(spec: str, repo_root: Path,
                                           monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(repo_root)
    stored = json.loads((repo_root / "reports" / Path(spec).stem / "certificate.json")
                        .read_text(encoding="utf-8"))
    fresh = regenerate_one(Path(os.path.relpath(repo_root / "specs" / spec)), write=False)
    diff = _differences(pinned(fresh), pinned(stored))
    assert not diff, "\n".join(diff[:20])
