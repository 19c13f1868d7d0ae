"""What ``verify`` finds: each difference, and the report that collects them.

A :class:`Mismatch` is one field whose stored value differs from what was recomputed (or
one that should be there and is not); a :class:`VerifyReport` holds every mismatch, what
agreed, and notes on what could not be checked. :mod:`rctcert.certificate.verify` and
:mod:`rctcert.certificate.verify_proof` add to the same report.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

REL_TOL = 1e-12
"""Relative tolerance of a recomputed number. The recomputation runs the same float
operations on the same (JSON round-tripped, hence bit-identical) inputs, so agreement is
exact in practice; the tolerance only absorbs a different summation order."""

@dataclass(frozen=True)
class Mismatch:
    """One thing that differs.

    Attributes:
        where: Key path in the certificate, e.g. ``thresholds.k_relax.value``.
        stored: What the certificate says.
        expected: What was recomputed or read from disk.
        note: What it means, or how it was recomputed.
        kind: ``mismatch``, or ``missing`` (a file or a field that should be there is not).

    """

    where: str
    stored: Any
    expected: Any
    note: str = ""
    kind: str = "mismatch"

    def __str__(self) -> str:
        if self.kind == "missing":
            return f"{self.where}: missing ({self.note})"
        return (f"{self.where}: stored {show(self.stored)}, expected {show(self.expected)}"
                + (f" ({self.note})" if self.note else ""))


@dataclass
class VerifyReport:
    """What :func:`verify` found.

    Attributes:
        path: The certificate file ("<dict>" for :func:`verify_data`).
        mismatches: Everything that differs; empty when the certificate holds.
        checked: What was re-derived and agreed, one line each.
        notes: What could not be checked, and why (not a failure).

    """

    path: str
    mismatches: list[Mismatch] = field(default_factory=list)
    checked: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        """True when nothing differs."""
        return not self.mismatches

    @property
    def exit_code(self) -> int:
        """0 when the certificate holds, 1 on any mismatch."""
        return 0 if self.ok else 1

    def render(self) -> str:
        """Plain text for the terminal: the verdict line, then what differs, then notes."""
        if self.ok:
            lines = [f"OK {self.path}: {len(self.checked)} checks agree"]
        else:
            lines = [f"MISMATCH {self.path}: {len(self.mismatches)} difference(s)"]
            lines += [f"  - {m}" for m in self.mismatches]
        lines += [f"  note: {n}" for n in self.notes]
        return "\n".join(lines)

    def _expect(self, where: str, stored: Any, expected: Any, note: str = "") -> None:
        if same(stored, expected):
            self.checked.append(where)
        elif isinstance(stored, Mapping) and isinstance(expected, Mapping):
            for k in [*stored, *(k for k in expected if k not in stored)]:
                a, b = stored.get(k), expected.get(k)
                if not same(a, b):
                    self.mismatches.append(Mismatch(f"{where}[{k}]", a, b, note))
        else:
            self.mismatches.append(Mismatch(where, stored, expected, note))


def same(a: Any, b: Any) -> bool:
    """Equal, numbers within :data:`REL_TOL` (NaN equals NaN), mappings key by key."""
    a, b = _number(a), _number(b)
    if isinstance(a, Mapping) and isinstance(b, Mapping):
        return set(a) == set(b) and all(same(a[k], b[k]) for k in a)
    if isinstance(a, (int, float)) and isinstance(b, (int, float)) \
            and not isinstance(a, bool) and not isinstance(b, bool):
        if math.isnan(a) or math.isnan(b):
            return math.isnan(a) and math.isnan(b)
        return math.isclose(a, b, rel_tol=REL_TOL, abs_tol=0.0)
    return bool(a == b)


def _number(v: Any) -> Any:
    """Non-finite numbers are stored as text ("inf", "-inf", "nan"); read them back."""
    if isinstance(v, str) and v in ("inf", "-inf", "nan"):
        return float(v)
    return v


def show(v: Any) -> str:
    """A value as a mismatch line shows it (floats to 12 digits)."""
    if isinstance(v, float):
        return f"{v:.12g}"
    if isinstance(v, Mapping):
        return "{" + ", ".join(f"{k}: {show(x)}" for k, x in v.items()) + "}"
    return repr(v)


__all__ = ["REL_TOL", "Mismatch", "VerifyReport", "same", "show"]
