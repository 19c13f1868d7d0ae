"""Per-joint values resolved against the robot: broadcast, checked, URDF defaults.

Also the one rule that relates two per-joint values, ``q_min < q_max`` for every joint
(:func:`check_region`): checked at load when the spec gives both, and again once the URDF
has filled in what the spec left out.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np

from rctcert.errors import InputError
from rctcert.spec.messages import bracketed, show
from rctcert.spec.model import PerJoint
from rctcert.spec.schema import KEYS_BY_WHERE
from rctcert.status import Source

_URDF_WHAT = {
    "region.q_min": "lower position limit",
    "region.q_max": "upper position limit",
    "region.qdot_max": "velocity limit",
}


def resolve_joint_values(
    value: PerJoint,
    *,
    key: str,
    joint_names: Sequence[str],
    default: Sequence[float | None] | None,
    source: str,
) -> tuple[np.ndarray, str]:
    """Turn a per-joint spec value into one number per joint.

    A scalar is broadcast to every joint, a list must have one entry per joint, and an
    absent value (``None``) takes ``default`` (usually the URDF limits).

    Args:
        value: The value as stored in the spec (scalar, tuple/list, or ``None``).
        key: Its key path, ``"region.q_min"`` or ``"[region].q_min"``.
        joint_names: The joints, in the order the values refer to.
        default: One default per joint, used when ``value`` is ``None``; an entry that is
            ``None`` or not finite means the URDF has no value for that joint. ``None``
            means there is no default at all.
        source: The spec file, for error messages.

    Returns:
        A float64 array with one value per joint, and ``"spec"`` if it came from
        ``value`` or ``"urdf"`` if it came from ``default``.

    Raises:
        InputError: If a list has the wrong length, or ``value`` is ``None`` and a joint
            has no default.
        ValueError: If ``default`` has the wrong length (a programming error).

    """
    where = bracketed(key)
    path = key if not key.startswith("[") else key[1:].replace("]", "", 1)
    n = len(joint_names)
    names = ", ".join(joint_names)
    s = "" if n == 1 else "s"
    if value is None:
        if default is None:
            arr = np.full(n, np.nan)
        else:
            if len(default) != n:
                raise ValueError(
                    f"default for {where} has {len(default)} entries for {n} joints"
                )
            arr = np.array([np.nan if d is None else float(d) for d in default],
                           dtype=np.float64)
        missing = [nm for nm, x in zip(joint_names, arr, strict=True) if not np.isfinite(x)]
        if missing:
            what = _URDF_WHAT.get(path)
            who = ("joint " if len(missing) == 1 else "joints ") + ", ".join(
                f"'{m}'" for m in missing)
            has = "has" if len(missing) == 1 else "have"
            unit = KEYS_BY_WHERE[where].unit if where in KEYS_BY_WHERE else ""
            if what:
                head = f"{who} {has} no {what} in the URDF"
            else:
                head = f"{who} {has} no default for {where}"
            extra = ""
            if path in ("region.q_min", "region.q_max"):
                extra = (" (a continuous joint has no position limits: give the range the "
                         "certificate should cover, e.g. q_min = -3.14, q_max = 3.14)")
            raise InputError(
                f"{head}: set {where}{f' ({unit})' if unit else ''}, one value per joint in "
                f"the order {names}, or a single number for all{extra}.",
                source=source,
                where=where,
            )
        return arr, Source.URDF
    if isinstance(value, (tuple, list, np.ndarray)):
        if len(value) != n:
            m = len(value)
            raise InputError(
                f"{where} has {m} entr{'y' if m == 1 else 'ies'} but the robot has {n} "
                f"joint{s} ({names}): give one value per joint in that order, or a single "
                "number for all.",
                source=source,
                where=where,
            )
        return np.array(value, dtype=np.float64), Source.SPEC
    return np.full(n, float(value), dtype=np.float64), Source.SPEC


def check_region(
    q_min: Iterable[float],
    q_max: Iterable[float],
    *,
    source: str,
    joint_names: Sequence[str] | None = None,
    numbered: bool = True,
) -> None:
    """Raise unless ``q_min < q_max`` for every joint: the region is a non-empty box.

    Args:
        q_min: Lower position bound per joint, rad (m for prismatic joints).
        q_max: Upper position bound per joint, same units and length.
        source: The spec file, for the error.
        joint_names: The joints, to name the first bad one; ``None`` names its entry
            instead (at load, before the robot is known).
        numbered: Without ``joint_names``: name the entry (false for a single value that
            applies to every joint).

    Raises:
        InputError: At ``[region].q_min``, for the first joint whose range is empty.

    """
    for i, (a, b) in enumerate(zip(q_min, q_max, strict=True)):
        if not a < b:
            entry = (f" for joint {joint_names[i]!r}" if joint_names is not None
                     else f" at entry {i + 1}" if numbered else "")
            raise InputError(
                f"[region].q_min must be below [region].q_max for every joint, but{entry} "
                f"q_min = {show(float(a))} is not below q_max = {show(float(b))}; swap or "
                "correct the bounds so that each joint's range [q_min, q_max] is non-empty.",
                source=source,
                where="[region].q_min",
            )
