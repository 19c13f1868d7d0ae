"""What the engine can afford, decided from the URDF before anything is loaded.

Per configuration the engine enumerates the vertices of the joint-velocity box, 2^(n−1)
up to sign, within a budget, and above it takes the grouped bound of
:mod:`rctcert.bounds.velocity` (sound, linear in the number of joints), so the velocity box
no longer limits the robot's size. What still does is the rest of the run:
:data:`MAX_VELOCITY_JOINTS` is the most moving joints a robot may have before it is refused
before loading, naming what to lock. A tree robot
whose branches share no moving ancestor (M block-diagonal) is enumerated block by block
(:mod:`rctcert.bounds.blocks`), so there the limit applies to each block (:func:`tree_blocks`).
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from rctcert.errors import InputError

MAX_VELOCITY_JOINTS = 21
"""Most moving joints certified (per block for a tree). Not the velocity box any more (the
grouped bound is linear in n) but the model: compiling a 22-joint chain's generated C took
over ten minutes on this 2-core machine (issue 13), and chains beyond 12 joints have not
been run end to end. Raise it with a measured end-to-end run."""


NO_BLOCKS_ENV = "RCTCERT_NO_BLOCKS"
"""Set (to anything but "" or "0") to compute a tree robot as one chain (benchmarks)."""


def use_blocks() -> bool:
    """Whether tree robots are computed per block (not when RCTCERT_NO_BLOCKS is set)."""
    return os.environ.get(NO_BLOCKS_ENV, "") in ("", "0")


def check_vertex_budget(qdot_max: np.ndarray, source: str,
                        blocks: list[list[int]] | None = None,
                        names: list[str] | tuple[str, ...] | None = None) -> None:
    """Refuse more than :data:`MAX_VELOCITY_JOINTS` moving joints (an InputError).

    With ``blocks`` (velocity indices of the dynamically independent blocks of a tree,
    :func:`tree_blocks`; more than one), the limit applies to each block, whose velocity
    box is enumerated on its own (:mod:`rctcert.bounds.blocks`), and the message names the block.
    """
    qdot_max = np.asarray(qdot_max)
    if blocks is not None and len(blocks) > 1:
        for idx in blocks:
            moving = int(np.count_nonzero(qdot_max[idx] > 0))
            if moving > MAX_VELOCITY_JOINTS:
                joints = ", ".join(repr(names[i]) for i in idx) if names else str(idx)
                raise InputError(
                    f"a dynamically independent block of the tree (joints {joints}) has "
                    f"{moving} moving joints (qdot_max > 0), more than this engine certifies "
                    f"(at most {MAX_VELOCITY_JOINTS} joints per block): "
                    "certify a part of that block, locking the other joints (lock_joints "
                    "in the spec, or `rctcert init FILE --lock JOINT`)",
                    source=source, where="lock_joints")
        return
    moving = int(np.count_nonzero(qdot_max > 0))
    if moving > MAX_VELOCITY_JOINTS:
        raise InputError(
            f"{moving} unlocked joints move (qdot_max > 0), more than this engine "
            f"certifies (at most {MAX_VELOCITY_JOINTS} joints): certify a part of "
            "the robot, locking the other joints (lock_joints in the spec, or `rctcert "
            "init FILE --tip LINK` for one chain, `--lock JOINT` for others)",
            source=source, where="lock_joints")


def tree_blocks(joints: Any, movable: list[str]) -> list[list[int]]:
    """The dynamically independent blocks of a URDF's tree, before it is loaded.

    Args:
        joints: The URDF's joints (``name``, ``type``, ``parent``, ``child``; locked joints
            are those not in ``movable``, and count as fixed).
        movable: The unlocked movable joints, in model order.

    Returns:
        Indices into ``movable`` per block, as :func:`rctcert.bounds.blocks.independent_blocks`
        finds them in the loaded model: joints share a block when one moving joint is an
        ancestor of both.

    """
    by_child = {j.child: j for j in joints}
    index = {n: i for i, n in enumerate(movable)}
    top: dict[str, str] = {}
    for name in movable:
        joint = next(j for j in joints if j.name == name)
        root = name
        link = joint.parent
        seen = 0
        while link in by_child and seen <= len(by_child):
            above = by_child[link]
            if above.name in index:
                root = above.name
            link = above.parent
            seen += 1
        top[name] = root
    out: dict[str, list[int]] = {}
    for name in movable:
        out.setdefault(top[name], []).append(index[name])
    return [sorted(b) for b in out.values()]


__all__ = ["MAX_VELOCITY_JOINTS", "NO_BLOCKS_ENV", "check_vertex_budget", "tree_blocks",
           "use_blocks"]
