"""Sealing a certificate: a digest over its canonical JSON, so that any edit shows.

The digest is tamper-evident, not a signature: whoever edits a certificate can re-seal it.
:func:`rctcert.certificate.verify.verify` recomputes it, and everything else it can.
"""

from __future__ import annotations

import copy
import hashlib
import json
from collections.abc import Mapping
from typing import Any

from rctcert.certificate.document import Certificate

DIGEST_EXCLUDES = ("created", "digest")
"""Fields outside the digest: the timestamp (a re-run changes nothing else) and itself."""


def certificate_digest(cert: Mapping[str, Any]) -> str:
    """``"sha256:<hex>"`` of the canonical JSON of ``cert`` without ``created`` and ``digest``.

    Canonical JSON: the certificate's own JSON cleaning (non-finite floats as strings),
    keys sorted, no whitespace, UTF-8.
    """
    body = {k: v for k, v in cert.items() if k not in DIGEST_EXCLUDES}
    plain = json.loads(Certificate(body).to_json())
    text = json.dumps(plain, sort_keys=True, separators=(",", ":"), ensure_ascii=False)
    return "sha256:" + hashlib.sha256(text.encode("utf-8")).hexdigest()


def seal(cert: Mapping[str, Any]) -> dict[str, Any]:
    """A (deep) copy of ``cert`` with ``digest`` set, as its last key; call it before writing."""
    out = {k: copy.deepcopy(v) for k, v in cert.items() if k != "digest"}
    out["digest"] = certificate_digest(out)
    return out


__all__ = ["DIGEST_EXCLUDES", "certificate_digest", "seal"]
