"""The closed sets of the certificate: check statuses, verdicts, bound methods, sources.

Each is a :class:`enum.StrEnum`, so a member is its own JSON string (``"pass"``) and the
certificate reads the same as before; code compares members, never loose spellings, and
a value outside the set is an error where it is read (:func:`check_status`).
"""

from __future__ import annotations

from enum import StrEnum


class CheckStatus(StrEnum):
    """The outcome of one independent check."""

    PASS = "pass"
    """It holds where it was tested."""
    FAIL = "fail"
    """It does not hold: a counterexample was found."""
    INCONCLUSIVE = "inconclusive"
    """It needed something it was not given (a gain), or predicts nothing here."""
    SOLVER_ERROR = "solver-error"
    """A solver or integrator failed, or its answer did not survive the re-check."""


class Verdict(StrEnum):
    """The certificate's verdict on the configured gain."""

    PASS = "pass"
    FAIL = "fail"
    NO_GAINS = "no-gains"


class Method(StrEnum):
    """How a bound constant handles the sets other than q at each configuration."""

    EXACT = "exact"
    """Nothing but q enters: the value at each q is exact."""
    VERTEX = "vertex"
    """Exact vertex enumeration (convexity or monotonicity makes the vertices enough)."""
    SOUND = "sound"
    """A proven upper bound of a sup (lower bound of an inf), not attained in general."""
    SAMPLED = "sampled"
    """Some set is enumerated at finitely many points only (e.g. the payload position)."""


class Source(StrEnum):
    """Where a resolved spec value came from (``spec.resolved.<key>.source``).

    A value read from an included gains file is recorded as ``include:<file>``
    (:meth:`included`), so that the certificate names the file.
    """

    SPEC = "spec"
    """Written in the spec file."""
    FLAG = "flag"
    """Given on the command line (or as a library override); it wins over the file."""
    DEFAULT = "default"
    """Absent: the documented default."""
    URDF = "urdf"
    """Absent from the spec: read from the URDF (joint limits)."""
    INCLUDE = "include"
    """From a file the spec includes; recorded with the file, see :meth:`included`."""

    @staticmethod
    def included(origin: str) -> str:
        """The source of a value read from the included file ``origin``."""
        return f"{Source.INCLUDE}:{origin}"


def check_status(value: object) -> CheckStatus:
    """``value`` as a :class:`CheckStatus`.

    Raises:
        ValueError: It is not one of the four statuses (a solver's "optimal" is not a pass).

    """
    try:
        return CheckStatus(str(value))
    except ValueError:
        allowed = ", ".join(s.value for s in CheckStatus)
        raise ValueError(f"check status {value!r} is not one of {allowed}") from None


__all__ = ["CheckStatus", "Method", "Verdict", "check_status"]
