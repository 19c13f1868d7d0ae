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
import math
import os
from pathlib import Path
from typing import Any

import pytest

from rctcert.report.shipped import regenerate_one, shipped_specs

UNPINNED = ("created", "digest", "versions")
"""Top-level fields that change without the result changing."""

WITNESSES = ("at", "refined_at", "worst", "traces", "recheck_max_eig", "agreement_max")
"""Where a worst case was attained. Between two machines, numpy's SIMD paths round the last
bit differently, and where two samples tie to ~1e-16 (a symmetric robot: C_c is as large at
q1 as at −q1) the argmax can move (rctcert.ties makes it rare); the value it attains does
not, and is compared. Also left out: the runs' plotted traces (integrator noise, ~1e-5 at
single points), and two solver diagnostics, the SDP re-check's largest eigenvalue (a
residual near zero) and the per-state agreement (a difference of near-equal gains), whose
thresholds the checks' own statuses enforce."""

REL_TOL = 1e-9
"""Numbers agree to this relative tolerance: the same arithmetic on another CPU differs in
the last bits (observed ≤ 1e-14 relative across two machines, NLP optima included), while
a behaviour change moves them by far more."""

ABS_TOL = 1e-9
"""Numbers that are differences of near-equal values (a bound's ``last_change``, a
configuration at 0 rad) agree to this absolute tolerance instead."""

CHECKS_REL_TOL = 1e-5
"""Under ``checks`` (SDP gains, solver re-checks, closed-loop runs) numbers come out of
iterative solvers whose own tolerances are 1e-8 (Clarabel) and rtol = 1e-7 (the
integrators), so last-bit differences grow to ~1e-7 relative across machines (observed:
1.6e-8 on k_min, 1.2e-7 on a run's s_ratio); 1e-5 still catches any change of state,
theorem or gain."""


def pinned(cert: dict[str, Any]) -> dict[str, Any]:
    """The fields a behaviour-preserving change must reproduce.

    ``robot.urdf`` is where the file sits on this machine (a bundled robot lives in the
    virtual environment); ``robot.urdf_sha256`` pins its content.
    """
    out = {k: v for k, v in cert.items() if k not in UNPINNED}
    out["robot"] = {k: v for k, v in out["robot"].items() if k != "urdf"}
    return _without_witnesses(out)


def _without_witnesses(x: Any) -> Any:
    if isinstance(x, dict):
        return {k: _without_witnesses(v) for k, v in x.items() if k not in WITNESSES}
    if isinstance(x, list):
        return [_without_witnesses(v) for v in x]
    return x


def _differences(a: Any, b: Any, where: str = "", tol: float = REL_TOL) -> list[str]:
    if isinstance(a, dict) and isinstance(b, dict):
        out = [f"{where}.{k}: only in one" for k in sorted(set(a) ^ set(b))]
        for k in sorted(set(a) & set(b)):
            here = f"{where}.{k}"
            loose = here.startswith((".checks", ".thresholds.k_sdp", ".thresholds.k_empirical"))
            out += _differences(a[k], b[k], here, CHECKS_REL_TOL if loose else tol)
        return out
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return [f"{where}: {len(a)} items, was {len(b)}"]
        return [d for i, (x, y) in enumerate(zip(a, b, strict=True))
                for d in _differences(x, y, f"{where}[{i}]", tol)]
    if (isinstance(a, float) and isinstance(b, float | int) and not isinstance(b, bool)
            and math.isclose(a, b, rel_tol=tol, abs_tol=ABS_TOL)):
        return []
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
