"""The shape of a URDF: its links form one tree, hung from one root link.

:func:`check_tree` refuses what pinocchio would crash on or misread (a link that is the
child of two joints, several roots, a kinematic cycle) without recursion, so that a chain of
any length is checked; :func:`moving_joint` names, for the messages about a link, the joint
that moves it.
"""

from __future__ import annotations

from rctcert.robot.urdf.info import JointInfo
from rctcert.robot.urdf.values import Context


def check_tree(ctx: Context, links: list[str], joints: list[JointInfo]) -> str:
    """Check the links form one tree with one root, iteratively (no recursion limit).

    Args:
        ctx: The file.
        links: All link names, in file order.
        joints: All joints, in file order.

    Returns:
        The root link: the one that is the child of no joint.

    Raises:
        InputError: A joint connects a link to itself, a link is the child of two joints,
            several links are the child of none, or the joints form a cycle.

    """
    parent_joint: dict[str, JointInfo] = {}
    for joint in joints:
        if joint.parent == joint.child:
            raise ctx.fail(
                f"joint '{joint.name}' has link '{joint.child}' as both parent and "
                "child; remove the cycle: a joint connects two different links",
                where=f"joint '{joint.name}'",
            )
        other = parent_joint.get(joint.child)
        if other is not None:
            raise ctx.fail(
                f"link '{joint.child}' is the child of two joints, '{other.name}' "
                f"(parent '{other.parent}') and '{joint.name}' (parent '{joint.parent}'), "
                "which closes a kinematic loop that URDF (a tree) cannot describe: remove "
                f"the cycle: link '{joint.child}' is the child of both '{other.name}' and "
                f"'{joint.name}', so delete one of the two joints",
                where=f"link '{joint.child}'",
            )
        parent_joint[joint.child] = joint
    roots = [name for name in links if name not in parent_joint]
    if len(roots) > 1:
        shown = ", ".join(repr(r) for r in roots[:10]) + (" ..." if len(roots) > 10 else "")
        raise ctx.fail(
            f"{len(roots)} links are the child of no joint ({shown}); a URDF has exactly "
            "one root link: connect the others to the tree with joints or remove them",
            where=f"link '{roots[1]}'",
        )
    children: dict[str, list[str]] = {}
    for joint in joints:
        children.setdefault(joint.parent, []).append(joint.child)
    reached: set[str] = set()
    if roots:
        stack = [roots[0]]
        while stack:
            link = stack.pop()
            reached.add(link)
            stack.extend(children.get(link, ()))
    if len(reached) == len(links):
        return roots[0]
    # Every unreached link has exactly one parent, so walking up from one must repeat.
    start = next(name for name in links if name not in reached)
    path = [start]
    on_path = {start: 0}
    while True:
        up = parent_joint[path[-1]].parent
        if up in on_path:
            cycle = path[on_path[up]:][::-1]
            break
        on_path[up] = len(path)
        path.append(up)
    loop = " -> ".join(repr(c) for c in [*cycle, cycle[0]])
    cycle_joints = ", ".join(repr(parent_joint[c].name) for c in cycle)
    raise ctx.fail(
        f"the joints {cycle_joints} form a kinematic cycle ({loop}); a URDF is a tree: "
        f"remove the cycle by deleting one of these joints"
        + ("" if roots else ", and keep one link (the base) that is the child of no joint"),
        where=f"link '{cycle[0]}'",
    )


def moving_joint(joints: list[JointInfo]) -> dict[str, str]:
    """For each link below a movable joint, the nearest movable joint above it.

    Args:
        joints: All joints of a file that passed :func:`check_tree`.

    Returns:
        Link name -> joint name; links that never move are absent.

    """
    parent_joint = {j.child: j for j in joints}
    out: dict[str, str] = {}
    for link in parent_joint:
        path = []
        node: str | None = link
        found = None
        while node is not None and node in parent_joint:
            if node in out:
                found = out[node]
                break
            path.append(node)
            joint = parent_joint[node]
            if joint.type != "fixed":
                found = joint.name
                break
            node = joint.parent
        if found is not None:
            for n in path:
                out[n] = found
    return out
