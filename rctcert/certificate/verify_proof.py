"""``rctcert verify CERT --proof``: re-check the proof over q from its artefact's leaves.

The certificate names its artefact (``proof.artifact``, beside ``certificate.json``) and
the artefact's content SHA-256. Verifying it means, in order:

1. the file is there and its content hashes to what the certificate recorded (an edited
   leaf changes the hash; a matching hash still says nothing about soundness);
2. the problem the proof was made for is rebuilt from the spec file and the URDF the
   certificate names (their hashes are checked by ``verify`` itself), with the values the
   command line gave (``spec.resolved`` entries whose source is ``flag``);
3. :func:`rctcert.prove.artefact.recheck` re-evaluates every leaf with a freshly built
   interval model, checks that the leaves tile the search box, and that every recorded
   bound is on the safe side of what the leaves prove;
4. each proven bound in the certificate (``bounds.<k>.value`` and ``bounds.<k>.proof``)
   is the artefact's.

Re-evaluating the leaves costs one cell evaluation per leaf, far less than the search that
found them (which also evaluated every cell it split).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from rctcert.certificate.findings import Mismatch, VerifyReport
from rctcert.errors import InputError
from rctcert.spec.model import OVERRIDABLE
from rctcert.status import Source


def check_proof(cert: Mapping[str, Any], folder: Path, base: Path, rep: VerifyReport) -> None:
    """Add the proof's re-check to ``rep`` (see the module docstring).

    Args:
        cert: The certificate.
        folder: The certificate's folder (where its artefact is).
        base: What relative paths in the certificate are resolved against.
        rep: The report to add agreements and differences to.

    """
    entry = cert.get("proof")
    if not isinstance(entry, Mapping):
        rep.mismatches.append(Mismatch("proof", None, None, "this certificate holds no proof "
                                       "over q; make one with `rctcert check SPEC --prove`",
                                       kind="missing"))
        return
    from rctcert.prove.proofset import ProofSet

    path = folder / str(entry.get("artifact", "proof.npz"))
    if not path.is_file():
        rep.mismatches.append(Mismatch("proof.artifact", str(path), None,
                                       "the proof artefact is not beside the certificate",
                                       kind="missing"))
        return
    try:
        artefact = ProofSet.read(path, sha256=str(entry.get("sha256")))
    except (ValueError, KeyError, OSError) as err:
        rep.mismatches.append(Mismatch("proof.sha256", entry.get("sha256"), None, str(err)))
        return
    rep.checked.append("proof.sha256")
    try:
        problem = _problem(cert, base)
    except InputError as err:
        rep.mismatches.append(Mismatch("proof", None, None, "cannot rebuild the problem the "
                                       f"proof was made for: {err}", kind="missing"))
        return
    from rctcert.prove.artefact import recheck

    differences = recheck(artefact, problem)
    for d in differences:
        rep.mismatches.append(Mismatch("proof.artifact", None, None, d))
    if not differences:
        rep.checked.append(f"proof.artifact: {_leaves(artefact)} leaves re-evaluated")
    for name, c in artefact.constants.items():
        b = cert.get("bounds", {}).get(name, {})
        stored = (b.get("proof") or {}).get("bound")
        for where, value in ((f"bounds.{name}.proof.bound", stored),
                             (f"bounds.{name}.value", b.get("value"))):
            if _same(value, c.bound):
                rep.checked.append(where)
            else:
                rep.mismatches.append(Mismatch(where, value, c.bound,
                                               "the bound the proof artefact records"))


def _same(stored: Any, bound: float) -> bool:
    """True when a stored number is exactly the artefact's.

    JSON keeps floats exactly; None or text stands for a non-finite bound.
    """
    if not math.isfinite(bound):
        return stored is None or str(stored) in ("inf", "-inf", "Infinity", "-Infinity")
    return isinstance(stored, int | float) and float(stored) == bound


def _leaves(artefact: Any) -> int:
    return sum(len(s.result.leaves[0]) for s in artefact.searches.values())


def _problem(cert: Mapping[str, Any], base: Path) -> Any:
    """The Problem of the certificate's run: its spec file, with the flags it was run with."""
    from rctcert.problem import resolve
    from rctcert.spec import load_spec

    spec = cert.get("spec", {})
    path = spec.get("path")
    if not isinstance(path, str) or path.startswith("<"):
        raise InputError("the certificate's spec was not a file (spec.path), so the proof's "
                         "problem cannot be rebuilt", where="spec.path")
    resolved = spec.get("resolved", {})
    overrides = {k: v.get("value") for k, v in resolved.items()
                 if k in OVERRIDABLE and isinstance(v, Mapping) and v.get("source") == Source.FLAG}
    spec_path = Path(path) if Path(path).is_absolute() else base / path
    return resolve(load_spec(spec_path, overrides))


__all__ = ["check_proof"]
