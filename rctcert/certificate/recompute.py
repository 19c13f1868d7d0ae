"""The numbers a certificate's stored bound constants imply: α per theorem, the thresholds.

The bound constants do not depend on μ or α, so everything downstream of them can be
recomputed from the stored values alone: :func:`recompute_robustness` (α per theorem from
the resolved ``controller.alpha`` or ``ultimate_bound``) and :func:`recompute_thresholds`.
``verify`` compares them with what the certificate states; ``tune`` and the report's
figures evaluate them at other μ and s̄.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from rctcert.spec import DEFAULT_ULTIMATE_BOUND
from rctcert.theorems import Robustness, robustness, thresholds


def bound_values(cert: Mapping[str, Any]) -> dict[str, float]:
    """The bound constants the thresholds used, by name (non-finite values stored as text).

    A pointwise product that the thresholds did not use (``used`` false: with a proof over
    q, docs/pointwise-products.md) is left out.
    """
    return {name: as_float(b["value"]) for name, b in cert["bounds"].items()
            if b.get("used", True)}


def recompute_robustness(cert: Mapping[str, Any]) -> dict[str, Robustness]:
    """α per theorem from the resolved ``controller.alpha`` or ``ultimate_bound`` and the bounds."""
    resolved = cert.get("spec", {}).get("resolved", {})
    alpha = resolved.get("controller.alpha", {}).get("value")
    if alpha is not None:
        return robustness(bound_values(cert), alpha=as_float(alpha))
    ubar = resolved.get("controller.ultimate_bound", {}).get("value")
    return robustness(bound_values(cert), ultimate_bound=as_float(
        DEFAULT_ULTIMATE_BOUND if ubar is None else ubar))


def recompute_thresholds(cert: Mapping[str, Any]) -> dict[str, Any]:
    """The thresholds that follow from the stored bounds, μ, each theorem's α and n."""
    rob = recompute_robustness(cert)
    return thresholds(bound_values(cert), mu=as_float(cert["gains"]["mu"]),
                      alpha={k: r.alpha for k, r in rob.items()}, n=int(cert["robot"]["dof"]))


def as_float(v: Any) -> float:
    """A stored number: JSON numbers as they are, ``"inf"``/``"nan"`` text as floats."""
    if isinstance(v, bool):
        raise TypeError(f"{v!r} is not a number")
    return float(v)


def floats(d: Mapping[str, Any]) -> dict[str, float]:
    """:func:`as_float` of every value of ``d``."""
    return {k: as_float(v) for k, v in d.items()}



__all__ = ["as_float", "bound_values", "floats", "recompute_robustness", "recompute_thresholds"]
