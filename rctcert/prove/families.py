"""Which cell family evaluates a search: the one place that knows every kind of search."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from rctcert.prove.family import Family, MatrixSpec
from rctcert.prove.pencil import PencilFamily, PencilSpec
from rctcert.prove.velocity import VelocityFamily, VelocitySpec
from rctcert.prove.wbound import WFamily, WSpec


def build_family(specs: Sequence[Any]) -> Any:
    """The family that evaluates a search's members.

    Matrix functions (a :class:`~rctcert.prove.family.Family`), one velocity spec (a
    :class:`~rctcert.prove.velocity.VelocityFamily`), or one
    :class:`~rctcert.prove.wbound.WSpec` (its :class:`~rctcert.prove.wbound.WFamily`), or
    one :class:`~rctcert.prove.pencil.PencilSpec` (a
    :class:`~rctcert.prove.pencil.PencilFamily`).
    """
    if len(specs) == 1 and isinstance(specs[0], VelocitySpec):
        return VelocityFamily(specs[0])
    if len(specs) == 1 and isinstance(specs[0], WSpec):
        return WFamily(specs[0])
    if len(specs) == 1 and isinstance(specs[0], PencilSpec):
        return PencilFamily(specs[0])
    if all(isinstance(s, MatrixSpec) for s in specs):
        return Family.of([s for s in specs if isinstance(s, MatrixSpec)])
    raise ValueError("a search is over matrix functions, or one velocity, w or pencil spec")


__all__ = ["build_family"]
