"""``verify``: re-check a certificate against its files and its own numbers.

A certificate claims: these files (URDF, spec) with these hashes gave these bound
constants, from which these thresholds follow, so this gain passes or fails. ``verify``
re-derives everything that can be re-derived without re-running the sampling:

- the SHA-256 of the URDF and of the spec file, read again from disk;
- α per theorem from the resolved ultimate bound (or α) and the stored σ, σ_c
  (:func:`rctcert.theorems.robustness`), and every threshold from the stored bound values,
  μ, those α and n (:func:`rctcert.theorems.thresholds`);
- K_p = μ k_v, the gating theorem, the verdict and the margin;
- the comparison, the derivation audit and the reaching-time table;
- each bound's value against the last entry of its running worst case (``history``);
- the integrity digest (:func:`certificate_digest`), when the certificate carries one.

So a hand-edited bound changes the recomputed thresholds, a hand-edited threshold or
verdict disagrees with its recomputation, and with a digest any other edit is caught too.
The digest is tamper-evident, not a signature: whoever edits a certificate can re-seal it.
What verify cannot redo is the sampling itself (run ``rctcert check`` again for that).

The files are checked by :mod:`rctcert.certificate.verify_files`, the numbers by
:mod:`rctcert.certificate.verify_numbers` (from :mod:`rctcert.certificate.recompute`), the
proof artefact by :mod:`rctcert.certificate.verify_proof`.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from rctcert.certificate.document import SCHEMA
from rctcert.certificate.findings import Mismatch, VerifyReport
from rctcert.certificate.seal import certificate_digest
from rctcert.certificate.verify_files import check_files
from rctcert.certificate.verify_numbers import check_numbers
from rctcert.errors import InputError


def read_certificate(path: str | Path) -> dict[str, Any]:
    """Load a ``certificate.json``.

    Raises:
        InputError: The file cannot be read or is not JSON (exit code 2).

    """
    p = Path(path)
    try:
        return json.loads(p.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as err:
        raise InputError(f"cannot read the certificate ({err}); give the path of a "
                         "certificate.json written by `rctcert check`", source=str(p)) from None
    except json.JSONDecodeError as err:
        raise InputError(f"not JSON: {err.msg} at line {err.lineno} column {err.colno}; a "
                         "certificate is the certificate.json that `rctcert check` writes",
                         source=str(p)) from None


def verify(cert_path: str | Path, *, base_dir: str | Path | None = None,
           proof: bool = False) -> VerifyReport:
    """Re-check the certificate at ``cert_path``.

    Args:
        cert_path: A ``certificate.json``.
        base_dir: Directory that relative file paths in the certificate (``spec.path``) are
            resolved against; default: the working directory, as ``rctcert check`` does.
        proof: Also re-evaluate every leaf of the proof artefact beside the certificate
            (:mod:`rctcert.certificate.verify_proof`).

    Raises:
        InputError: The file cannot be read or is not a certificate (exit code 2); a
            certificate that does not hold is a result (``exit_code`` 1), not an error.

    """
    data = read_certificate(cert_path)
    rep = verify_data(data, base_dir=base_dir, path=str(cert_path))
    if proof:
        from rctcert.certificate.verify_proof import check_proof

        check_proof(data, Path(cert_path).parent,
                    Path.cwd() if base_dir is None else Path(base_dir), rep)
    return rep


def verify_data(cert: Mapping[str, Any], *, base_dir: str | Path | None = None,
                path: str = "<dict>") -> VerifyReport:
    """:func:`verify` on a certificate already loaded (see there)."""
    if not isinstance(cert, Mapping) or not {"bounds", "gains", "robot"} <= set(cert):
        raise InputError("not an rctcert certificate (no bounds, gains and robot fields); "
                         "give the certificate.json that `rctcert check` writes", source=path)
    rep = VerifyReport(path)
    base = Path.cwd() if base_dir is None else Path(base_dir)
    rep._expect("schema", cert.get("schema"), SCHEMA, "written by another rctcert version")
    _check_digest(cert, rep)
    check_files(cert, base, rep)
    try:
        check_numbers(cert, rep)
    except (KeyError, TypeError, ValueError) as err:
        rep.mismatches.append(Mismatch(f"{err}", None, None, "a field the recomputation needs "
                                       "is absent or not a number", kind="missing"))
    return rep


# ------------------------------------------------------------------------------------------


def _check_digest(cert: Mapping[str, Any], rep: VerifyReport) -> None:
    if "digest" not in cert:
        rep.notes.append("no digest (unsealed certificate): fields that nothing recomputes, "
                         "such as the robot's name or the versions, are not protected")
        return
    rep._expect("digest", cert["digest"], certificate_digest(cert),
                "the certificate was edited after it was written")


__all__ = ["read_certificate", "verify", "verify_data"]
