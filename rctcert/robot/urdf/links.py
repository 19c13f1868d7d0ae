"""Check the links of a URDF: origins of their visuals and collisions, and their inertias.

:func:`check_link` reads one ``<link>``: its mass and inertia (a positive semi-definite
tensor about the centre of mass, in kg and kg m^2), whether its shape is round (a wheel?),
and what deserves a warning; :func:`triangle_warning` then words, or with ``strict_inertia``
refuses, the inertias that break the triangle inequality, which no physical body has.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from rctcert.robot.urdf.info import LinkInertial
from rctcert.robot.urdf.values import Context, plural, quoted

INERTIA_RTOL = 1e-9
"""Relative tolerance of the inertia checks: a principal moment may be negative by, and
may exceed the sum of the other two by, at most ``INERTIA_RTOL * trace``."""

_INERTIA_KEYS = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")


@dataclass(frozen=True)
class LinkCheck:
    """What :func:`check_link` found in one valid ``<link>``.

    Attributes:
        name: The link name.
        round: It has a ``<cylinder>`` or ``<sphere>`` visual or collision geometry.
        inertial: Its mass and inertia; ``None`` without an ``<inertial>``, or when that
            inertial is ignored (see ``warning``).
        warning: Why its inertia is ignored (mass 0 with a nonzero inertia on a link that
            never moves, pybullet's static base), or ``None``.
        triangle: How its inertia breaks the triangle inequality, for
            :func:`triangle_warning`, or ``None``.

    """

    name: str
    round: bool
    inertial: LinkInertial | None = None
    warning: str | None = None
    triangle: str | None = None


def check_link(ctx: Context, elem: ET.Element, *, static: set[str],
               moved_by: Mapping[str, str]) -> LinkCheck:
    """Check one link's origins and inertial; read its mass and inertia.

    Args:
        ctx: The file.
        elem: The ``<link>``.
        static: Links that never move (the root and links welded to it).
        moved_by: For every other link, the nearest movable joint above it.

    Returns:
        What the link holds.

    Raises:
        InputError: An origin, mass or inertia is missing, unparseable or not physical.

    """
    name = elem.get("name", "")
    where = f"link '{name}'"
    round_shape = False
    for sub in ("visual", "collision"):
        for part in elem.findall(sub):
            for origin in part.findall("origin"):
                ctx.origin(origin, f"{where} <{sub}>/<origin>")
            if part.find("geometry/cylinder") is not None or \
                    part.find("geometry/sphere") is not None:
                round_shape = True
    inertials = ctx.children(elem, "inertial", where, at_most_one=True)
    if not inertials:
        return LinkCheck(name, round_shape)
    inertial = inertials[0]
    iwhere = f"{where} <inertial>"
    for origin in ctx.children(inertial, "origin", iwhere, at_most_one=True):
        ctx.origin(origin, f"{iwhere}/<origin>")
    masses = ctx.children(inertial, "mass", iwhere, at_most_one=True)
    if not masses:
        raise ctx.fail(
            "the <inertial> has no <mass>; add <mass value=\"...\"/> in kilograms "
            "(or remove the <inertial> of a massless frame)",
            where=iwhere,
        )
    mwhere = f"{iwhere}/<mass>"
    raw_mass = masses[0].get("value")
    mass = ctx.number(masses[0], "value", mwhere, fix="give a positive mass in kilograms")
    if mass < 0:
        raise ctx.fail(f"the mass value=\"{raw_mass}\" is negative; give a positive mass "
                       "in kilograms", where=mwhere)
    inertias = ctx.children(inertial, "inertia", iwhere, at_most_one=True)
    if not inertias:
        raise ctx.fail(
            "the <inertial> has no <inertia>; add <inertia ixx=\"...\" ixy=\"...\" "
            "ixz=\"...\" iyy=\"...\" iyz=\"...\" izz=\"...\"/> in kg m^2",
            where=iwhere,
        )
    iner = inertias[0]
    vwhere = f"{iwhere}/<inertia>"
    ixx, ixy, ixz, iyy, iyz, izz = (
        ctx.number(iner, k, vwhere, fix="give the inertia about the centre of mass in "
                   "kg m^2") for k in _INERTIA_KEYS
    )
    shown = " ".join(f"{k}={iner.get(k)}" for k in _INERTIA_KEYS)
    if mass == 0 and any(v != 0 for v in (ixx, ixy, ixz, iyy, iyz, izz)):
        if name not in static:
            raise ctx.fail(
                f"the mass is 0 but the inertia is not ({shown}); the link moves with "
                f"joint '{moved_by.get(name, '?')}', so this inertia would enter M(q), and "
                "a body with rotational inertia but no mass is not physical: give the "
                "link's positive mass in kilograms, or set all six inertia values to 0 "
                "for a massless frame",
                where=mwhere,
            )
        return LinkCheck(name, round_shape, warning=(
            f"Link '{name}' has mass 0 but a nonzero inertia ({shown}), the way pybullet "
            "marks a static base; it never moves (it is the root link or welded to it), "
            "so it does not enter M(q) and is ignored."))
    inertial_data = LinkInertial(name, mass, (ixx, ixy, ixz, iyy, iyz, izz))
    if mass == 0:
        return LinkCheck(name, round_shape, inertial_data)
    matrix = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    moments = np.linalg.eigvalsh(matrix)
    tol = INERTIA_RTOL * max(abs(ixx + iyy + izz), 0.0)
    moments_txt = ", ".join(f"{m:.6g}" for m in moments)
    if moments[0] < -tol:
        raise ctx.fail(
            f"the inertia ({shown}) is not positive semi-definite: its principal "
            f"moments are {moments_txt} kg m^2; give the inertia tensor about the "
            "centre of mass in kg m^2 (check the diagonal is positive and the "
            "products ixy, ixz, iyz are not too large)",
            where=vwhere,
        )
    largest, others = float(moments[2]), float(moments[0] + moments[1])
    if largest > others + tol and name not in static:  # a static link never enters M(q)
        excess = largest - others
        share = (_percent(100 * excess / others) if others > tol
                 else "the whole moment (the other two are 0)")
        return LinkCheck(name, round_shape, inertial_data, triangle=(
            f"link '{name}' by {share} (principal moments {moments_txt} kg m^2: the "
            f"largest exceeds the sum of the other two, {others:.6g}, by {excess:.3g})"))
    return LinkCheck(name, round_shape, inertial_data)


def triangle_warning(ctx: Context, triangle: Sequence[tuple[str, str]], *,
                     strict: bool) -> str | None:
    """Warn about (or, strict, refuse) every inertia breaking the triangle inequality.

    Args:
        ctx: The file.
        triangle: ``(link, measurement)`` of each such link, from :attr:`LinkCheck.triangle`.
        strict: Refuse them (``strict_inertia``) instead of warning.

    Returns:
        The warning sentence, or ``None`` when ``triangle`` is empty.

    Raises:
        InputError: ``strict`` and ``triangle`` is not empty.

    """
    if not triangle:
        return None
    links = [link for link, _ in triangle]
    measured = "; ".join(text for _, text in triangle)
    rule = ("a principal moment of inertia about the centre of mass is at most the sum of "
            "the other two for every physical body")
    if strict:
        raise ctx.fail(
            f"{plural(links, 'the inertia of', 'the inertias of')} "
            f"{plural(links, 'link', 'links')} {quoted(links)} "
            f"{plural(links, 'breaks', 'break')} the triangle inequality ({rule}): "
            f"{measured}. Correct the <inertia> values (the "
            "vendor's or a CAD tool's values about the centre of mass), or drop "
            "strict_inertia to accept them with a warning",
            where=f"link '{links[0]}' <inertial>/<inertia>",
        )
    return (
        f"{plural(links, 'The inertia of', 'The inertias of')} "
        f"{len(links)} {plural(links, 'link', 'links')} {plural(links, 'breaks', 'break')} "
        f"the triangle inequality ({rule}): {measured}. The bounds stay valid for these "
        "values (the inertias are positive semi-definite, as the bounds need), but no "
        "real body has them, so the model is doubtful: check them with the vendor "
        "(strict_inertia = true in the spec, or --strict-inertia, refuses such a file).")


def _percent(p: float) -> str:
    return f"{p:.2g} %" if p < 100 else f"{p:.0f} %"
