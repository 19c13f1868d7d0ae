"""The certificate: one JSON document, the single source of truth of a run.

Everything a report shows is read from it. It is deterministic: the same inputs and seed
give the same bytes, apart from the ``created`` timestamp.
"""

from __future__ import annotations

import json
import math
import platform
from collections.abc import Mapping
from dataclasses import dataclass
from datetime import UTC, datetime
from importlib import metadata
from pathlib import Path
from typing import Any

from rctcert.files import write_atomic
from rctcert.status import Verdict

SCHEMA = "rctcert.certificate/2"
VERDICTS = tuple(Verdict)


def versions() -> dict[str, str]:
    """Versions of rctcert and of the libraries whose numbers it relies on."""
    out = {"python": platform.python_version()}
    for dist, key in (("rctcert", "rctcert"), ("pin", "pinocchio"), ("numpy", "numpy"),
                      ("scipy", "scipy"), ("casadi", "casadi")):
        try:
            out[key] = metadata.version(dist)
        except metadata.PackageNotFoundError:  # pragma: no cover
            out[key] = "not installed"
    return out


def _clean(value: Any) -> Any:
    """JSON-safe: non-finite floats become strings, tuples lists, numpy scalars floats."""
    if isinstance(value, Mapping):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if hasattr(value, "item") and not isinstance(value, (str, bytes)):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    return value


@dataclass(frozen=True)
class Certificate:
    """A certificate document and what the command line needs from it."""

    data: dict[str, Any]

    @property
    def verdict(self) -> str:
        """``pass``, ``fail`` or ``no-gains``."""
        return str(self.data["verdict"])

    @property
    def exit_code(self) -> int:
        """0 for pass and no-gains (thresholds computed), 1 for fail."""
        return 1 if self.verdict == Verdict.FAIL else 0

    def to_json(self) -> str:
        """The document as JSON text (stable key order, two-space indent)."""
        return json.dumps(_clean(self.data), indent=2, ensure_ascii=False) + "\n"

    def write(self, out_dir: str | Path) -> Path:
        """Write ``certificate.json`` into ``out_dir`` (created if needed); return its path."""
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        path = out / "certificate.json"
        return write_atomic(path, self.to_json())

    @classmethod
    def read(cls, path: str | Path) -> Certificate:
        """Load a certificate written by :meth:`write`."""
        return cls(json.loads(Path(path).read_text(encoding="utf-8")))


def timestamp() -> str:
    """Current UTC time, ISO 8601, seconds."""
    return datetime.now(UTC).replace(microsecond=0).isoformat().replace("+00:00", "Z")
