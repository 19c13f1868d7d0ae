"""What rctcert knows of a URDF file once it is validated: its joints, links and inertias.

:class:`UrdfInfo` is what :func:`rctcert.robot.urdf.read.read_urdf` returns and every later
step reads (:class:`JointInfo` for each ``<joint>``, :class:`LinkInertial` for each
``<inertial>``); its two tree walks give the links that never move and the movable joints
in pinocchio's order.

Units are SI throughout: metres, radians, kilograms, kg m^2, seconds, newtons and N m.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class JointInfo:
    """One ``<joint>`` of the URDF, after validation.

    Attributes:
        name: The joint name.
        type: ``"revolute"``, ``"continuous"``, ``"prismatic"`` or ``"fixed"``.
        parent: Name of the parent link.
        child: Name of the child link.
        axis: The ``<axis xyz>`` as given in the file (not normalised; default
            ``(1, 0, 0)`` when absent, as the URDF specification says); ``None`` for a
            fixed joint.
        lower: Lower position limit in rad (revolute) or m (prismatic); ``None`` when the
            URDF gives no usable range (a continuous joint, a fixed joint, or the
            ``lower == upper == 0`` placeholder).
        upper: Upper position limit in rad or m; ``None`` exactly when ``lower`` is.
        velocity: Velocity limit in rad/s or m/s; ``None`` when absent or 0 (a
            placeholder: the spec must then give ``region.qdot_max``).
        effort: Effort limit in N m (revolute, continuous) or N (prismatic); ``None`` when
            absent or 0 (a placeholder, like a zero velocity).
        unlimited: The ``<limit>`` has lower > upper, Bullet's idiom for "no limit" (then
            ``lower`` and ``upper`` are ``None``).
        mimic: ``(joint, multiplier, offset)`` of a ``<mimic>`` element (q = m q_joint + o),
            ``None`` without one. rctcert treats a mimic joint as an independent joint.

    """

    name: str
    type: str
    parent: str
    child: str
    axis: tuple[float, float, float] | None
    lower: float | None
    upper: float | None
    velocity: float | None
    effort: float | None
    unlimited: bool = False
    mimic: tuple[str, float, float] | None = None


@dataclass(frozen=True)
class LinkInertial:
    """The ``<inertial>`` of one link, as given in the file.

    Attributes:
        link: The link name.
        mass: Mass in kg (>= 0).
        inertia: ``(ixx, ixy, ixz, iyy, iyz, izz)`` in kg m^2, about the centre of mass.

    """

    link: str
    mass: float
    inertia: tuple[float, float, float, float, float, float]


@dataclass(frozen=True)
class UrdfInfo:
    """A validated URDF file.

    Attributes:
        path: The path as given, as a string, for messages.
        name: The ``<robot name>``.
        sha256: Hex SHA-256 of the file bytes.
        text: The file text (UTF-8 decoded).
        root_link: The one link that is the child of no joint.
        links: All ``<link>`` names, in file order.
        joints: All ``<joint>`` children of ``<robot>``, in file order.
        inertials: The links that have an ``<inertial>``, in file order.
        warnings: Sentences about what was accepted but deserves attention (an inertia
            that breaks the triangle inequality, a static base with inertia, Bullet's
            "unlimited" joint limits, mimic joints).

    """

    path: str
    name: str
    sha256: str
    text: str
    root_link: str
    links: tuple[str, ...]
    joints: tuple[JointInfo, ...]
    inertials: tuple[LinkInertial, ...] = ()
    warnings: tuple[str, ...] = ()
    round_links: tuple[str, ...] = ()
    """Links with a ``<cylinder>`` or ``<sphere>`` visual or collision geometry (wheel-shaped)."""

    def static_links(self) -> tuple[str, ...]:
        """The root link and every link welded to it by fixed joints: they never move.

        Returns:
            Their names, root first.

        """
        children: dict[str, list[JointInfo]] = {}
        for joint in self.joints:
            children.setdefault(joint.parent, []).append(joint)
        static = [self.root_link]
        stack = [self.root_link]
        while stack:
            for joint in children.get(stack.pop(), ()):
                if joint.type == "fixed":
                    static.append(joint.child)
                    stack.append(joint.child)
        return tuple(static)

    def movable(self) -> tuple[JointInfo, ...]:
        """Return the movable joints in pinocchio's order.

        That is a depth-first, pre-order walk of the kinematic tree from the root link.
        The child joints of a link are visited in ascending order of joint name (not file
        order): urdfdom, which pinocchio parses with, keeps joints in a ``std::map`` keyed
        by name. For a serial chain both orders coincide.

        Returns:
            The non-fixed joints, in the order of pinocchio's ``model.names[1:]``.

        """
        children: dict[str, list[JointInfo]] = {}
        for joint in self.joints:
            children.setdefault(joint.parent, []).append(joint)
        order: list[JointInfo] = []
        stack = sorted(children.get(self.root_link, []), key=lambda j: j.name, reverse=True)
        while stack:
            joint = stack.pop()
            if joint.type != "fixed":
                order.append(joint)
            stack.extend(sorted(children.get(joint.child, []), key=lambda j: j.name, reverse=True))
        return tuple(order)
