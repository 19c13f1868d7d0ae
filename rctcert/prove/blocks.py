"""Block-diagonal searches: the independent branches of a tree proven one at a time.

The legs of a quadruped on a fixed trunk, or two arms on a fixed torso, are dynamically
decoupled (:mod:`rctcert.bounds.blocks` uses this for the sampled engine). Where every
matrix function of a search is block-diagonal over a partition of the joints, and each
block is a function of its own joints only, the search splits into one search per
block, over the block's own box:

* The spectrum of a block-diagonal matrix is the union of its blocks' spectra. So its
  λ_max is the largest block's, its λ_min the smallest block's, and its spectral norm the
  largest block's. The region is the product of the blocks' boxes, so
  ``sup_q max_b f_b(q_b) = max_b sup f_b`` (and the same for the inf).
* C(q, q̇) and Ṁ(q, q̇) are then block-diagonal too, and block b is a function of q_b and
  q̇_b alone. For i, j in b, every Christoffel term ∂_k M_ij, ∂_j M_ik, ∂_i M_kj vanishes
  unless k is in b; between blocks all three vanish. The velocity box is the product of
  the blocks' boxes, so each velocity constant is the largest block's, each block over
  its own velocity vertices (2^(n_b − 1) instead of 2^(n − 1)).
* ‖ΔC‖'s triangle bound keeps, per block, the terms that reach the block. ΔC_b =
  Σ_k δ_k C_k,b, so ``‖ΔC‖ = max_b ‖ΔC_b‖ ≤ max_b Σ_{k reaches b} w_k ‖C_k,b‖``. That is
  sound and at most the whole robot's triangle bound.
* A pencil λ_max(B⁻¹A) with A and B block-diagonal is the largest block's.

The partition is read from the graphs, never from the URDF's tree or from numbers
(:func:`partition`). It is the finest partition in which every entry between two blocks
is an exact zero of the SX graph (``is_zero``), and every entry inside a block depends
structurally (``jacobian_sparsity``) only on the block's joints. Blocks that depend on
no joint are merged into the first block that does: they add no joint to its search,
and their constant eigenvalues are evaluated with it on every cell.

A block search is an ordinary search of functions of the block's joints (``q_b``), with
the key ``group[b]`` (:func:`block_key`). ``rctcert verify --proof`` recomputes the
partition from the problem (:func:`rctcert.prove.proofset.plan`) and re-checks every
block's leaves like any other search's. :class:`Blocks` runs one group's searches for
the scheduler, always refining the block that holds the group's bound.
:func:`joined` gives the group's bound, attained value and history for the constants.
"""

from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Sequence

import casadi as ca
import numpy as np

from rctcert.prove.bnb import LAMBDA_MAX, PROVEN, BranchAndBound, Proof, relative_gap
from rctcert.prove.family import MatrixSpec
from rctcert.prove.pencil import PencilSpec, liftable
from rctcert.prove.velocity import VelocitySpec
from rctcert.prove.wbound import vector_norm_upper

Spec = MatrixSpec | VelocitySpec | PencilSpec

_BLOCK = re.compile(r"^(?P<group>.+)\[(?P<index>\d+)\]$")


def block_key(group: str, index: int) -> str:
    """The key of block ``index`` of the search ``group``: ``group[index]``."""
    return f"{group}[{index}]"


def group_of(key: str) -> str:
    """The search a key belongs to: ``group`` for ``group[b]``, else the key itself."""
    m = _BLOCK.match(key)
    return m["group"] if m else key


def functions_of(spec: Spec) -> list[ca.Function]:
    """The matrix functions of q a spec is built from (each n×n)."""
    if isinstance(spec, MatrixSpec):
        return [spec.function]
    if isinstance(spec, VelocitySpec):
        return list(spec.functions)
    return [spec.denominator, *spec.numerators]


def partition(functions: Sequence[ca.Function]) -> tuple[tuple[int, ...], ...]:
    """The finest partition of the joints that every function is block-diagonal over.

    Joints i and j are in one block when some function's entry (i, j) is not an exact
    zero of its graph, or when an entry (i, ·) depends structurally on q_j. Blocks whose
    entries depend on no joint are merged into the first block that depends on one. One
    block (all joints) means the search does not split.

    Args:
        functions: CasADi SX functions of one input q (n) with one n×n output (a matrix)
            or n×1 (a vector, such as g(q), whose entry i must depend on i's block only).

    Returns:
        The blocks, each a tuple of ascending joint indices, ordered by their first joint.

    """
    n = int(functions[0].nnz_in(0))
    root = list(range(n))

    def find(i: int) -> int:
        while root[i] != i:
            root[i] = root[root[i]]
            i = root[i]
        return i

    def union(i: int, j: int) -> None:
        a, b = find(i), find(j)
        if a != b:
            root[max(a, b)] = min(a, b)

    q = ca.SX.sym("q", n)
    reached = [False] * n
    for fn in functions:
        a = fn(q)
        if a.shape not in ((n, n), (n, 1)):
            raise ValueError(f"{fn.name()}: a {a.shape} output, not {n}×{n} or {n}×1")
        for i in range(n):
            for j in range(a.shape[1] if a.shape[1] > 1 else 0):
                if not a[i, j].is_zero():
                    union(i, j)
        entries, joints = ca.jacobian_sparsity(ca.vec(a), q).get_triplet()
        for e, k in zip(entries, joints, strict=True):
            union(e % n, k)  # vec is column-major: entry e is (e mod n, e div n)
            reached[k] = True
    parts: dict[int, list[int]] = {}
    for i in range(n):
        parts.setdefault(find(i), []).append(i)
    blocks = sorted(parts.values(), key=min)
    live = [b for b in blocks if any(reached[k] for k in b)]
    if len(live) <= 1:
        return (tuple(range(n)),)
    still = [k for b in blocks if not any(reached[k] for k in b) for k in b]
    live[0] = sorted(live[0] + still)
    return tuple(tuple(b) for b in live)


def restrict(fn: ca.Function, joints: Sequence[int]) -> ca.Function:
    """Block ``joints`` of ``fn`` as a function of those joints alone (q_b → A_bb, or y_b).

    The other joints are set to 0 in the graph; the block does not depend on them
    (structurally, :func:`partition`), so this only drops the rest of the graph.
    """
    n = int(fn.nnz_in(0))
    qb = ca.SX.sym("q", len(joints))
    full: list[ca.SX] = [ca.SX(0.0)] * n
    for k, j in enumerate(joints):
        full[j] = qb[k]
    a = fn(ca.vertcat(*full))
    idx = list(joints)
    return ca.Function("rct_block", [qb], [a[idx, idx] if a.shape[1] > 1 else a[idx, 0]])


def vanishes(fn: ca.Function) -> bool:
    """Every entry of the function's output is an exact zero of its graph."""
    a = fn(ca.SX.sym("q", int(fn.nnz_in(0))))
    return all(a[i, j].is_zero() for i in range(a.shape[0]) for j in range(a.shape[1]))


def _distinct(fns: Sequence[ca.Function]) -> list[int]:
    """Indices of the first of each group of identical graphs, in order."""
    seen: set[str] = set()
    keep = []
    for k, f in enumerate(fns):
        text = f.serialize()
        if text not in seen:
            seen.add(text)
            keep.append(k)
    return keep


def signless(vertices: np.ndarray) -> np.ndarray:
    """The rows of ``vertices`` up to sign (first nonzero entry positive), each once, in order."""
    v = np.asarray(vertices, float)
    if not len(v):
        return v.reshape(0, v.shape[1] if v.ndim == 2 else 0)
    nonzero = v != 0
    first = np.where(nonzero.any(axis=1), nonzero.argmax(axis=1), 0)
    flip = v[np.arange(len(v)), first] < 0
    w = np.where(flip[:, None], -v, v) + 0.0  # + 0.0: −0.0 and 0.0 are one vertex
    # One integer per row (each column's distinct values numbered, mixed radix): a 1-D
    # unique, where np.unique(axis=0) sorted 524 288 rows of a 20-joint tree in seconds.
    columns = [np.unique(col, return_inverse=True) for col in w.T]
    big = math.prod(len(values) for values, _ in columns) > 2 ** 62
    code = np.zeros(len(w), dtype=object if big else np.int64)
    for values, inverse in columns:
        code = code * len(values) + inverse
    _, index = np.unique(code, return_index=True)
    return w[np.sort(index)]


def block_spec(spec: Spec, joints: Sequence[int], label: str) -> Spec | None:
    """The part of ``spec`` on the block ``joints`` (named with ``label``).

    None when the block's part of the quantity is identically 0 (a velocity spec none of
    whose terms reaches the block), or where the block's pencil does not lift.
    """
    idx = list(joints)
    rev = tuple(spec.revolute[j] for j in idx)
    name = f"{spec.name}, {label}"
    if isinstance(spec, MatrixSpec):
        return MatrixSpec(name, restrict(spec.function, idx), rev, spec.floor)
    if isinstance(spec, VelocitySpec):
        terms = [(restrict(f, idx), w) for f, w in zip(spec.functions, spec.weights,
                                                       strict=True)]
        terms = [(f, w) for f, w in terms if not vanishes(f)]
        if not terms:
            return None
        vertices = signless(spec.vertices[:, idx])
        if len(terms) < len(spec.functions):
            name += f" ({len(terms)} of its {len(spec.functions)} terms reach it)"
        return VelocitySpec(name, spec.kind, tuple(f for f, _ in terms),
                            tuple(w for _, w in terms), vertices, rev)
    nums = [restrict(f, idx) for f in spec.numerators]
    pencil = PencilSpec(name, restrict(spec.denominator, idx),
                        tuple(nums[k] for k in _distinct(nums)), rev, spec.floor)
    return pencil if liftable(pencil) else None


def split_specs(specs: Sequence[Spec], names: Sequence[str]
                ) -> list[tuple[tuple[int, ...], tuple[Spec, ...]]] | None:
    """``(joints, specs)`` per block of a search, or None when it does not split.

    Matrix members identical on a block (payload corners on a branch without the payload)
    are kept once. A block where the quantity vanishes has no search (its part is 0, at
    most every other block's). ``names``: the joints' names, for the members' labels.
    """
    blocks = partition([f for s in specs for f in functions_of(s)])
    if len(blocks) == 1:
        return None
    out = []
    for joints in blocks:
        label = "joints " + ", ".join(names[j] for j in joints)
        parts = [block_spec(s, joints, label) for s in specs]
        if any(p is None for p in parts) and any(isinstance(s, PencilSpec) for s in specs):
            return None  # a pencil block that does not lift: the whole search instead
        kept = [p for p in parts if p is not None]
        if not kept:
            continue
        if all(isinstance(p, MatrixSpec) for p in kept):
            kept = [kept[k] for k in _distinct([p.function for p in kept])  # type: ignore[union-attr]
                    ]
        out.append((joints, tuple(kept)))
    return out if out else None


class Blocks:
    """The block searches of one group as one search, for the scheduler.

    The group's bound is the worst block's, its attained value the worst block's attained
    value, and its gap theirs. :meth:`run` refines the block that holds the bound (the
    first of equals), so blocks far below the group's attained value are not refined.
    The group is proven when its gap reaches the target, and each block's proof then has
    that status. The blocks' histories log the group's own seconds
    (:attr:`BranchAndBound.clock`), so :func:`joined` can merge them in time order.

    With ``rss`` (‖w‖'s blocks, a sup) the group's bound is instead the root of the sum of
    the blocks' squared bounds (rounded up), its attained value that of the attained
    values, and :meth:`run` refines the block with the largest ``bound² − attained²``.

    Args:
        runs: The blocks' searches (same quantity and target).
        ceiling: As for :class:`BranchAndBound`, for the group.
        rss: Combine by the root of the sum of squares, not the worst block.

    """

    def __init__(self, runs: Sequence[BranchAndBound], *, ceiling: float | None = None,
                 rss: bool = False):
        self.runs = list(runs)
        first = self.runs[0]
        self.quantity, self.target, self.sign = first.quantity, first.target, first.sign
        if rss and first.sign < 0:
            raise ValueError("a root-sum-square group is of a sup")
        self.ceiling, self.rss = ceiling, rss
        self._history: list[tuple[float, float, float, int]] = []
        for r in self.runs:  # every block's first row (its root, polished)
            r.clock = self.seconds - r.seconds
            r.run(batches=0)
        self._log()

    @property
    def seconds(self) -> float:
        """The blocks' own seconds, together (they run one at a time)."""
        return sum(r.seconds for r in self.runs)

    @property
    def cells(self) -> int:
        """Cells evaluated by the blocks."""
        return sum(r.cells for r in self.runs)

    @property
    def upper(self) -> float:
        """The proven upper bound of sign·λ over the whole box: the worst block's (or rss)."""
        if self.rss:
            return root_sum_square_up([r.upper for r in self.runs])
        return max(r.upper for r in self.runs)

    @property
    def best(self) -> float:
        """The largest sign·λ attained at a real point: the worst block's (or rss)."""
        if self.rss:
            return float(np.sqrt(sum(r.best ** 2 for r in self.runs)))
        return max(r.best for r in self.runs)

    def gap_of(self, bound: float, attained: float) -> float:
        """As :meth:`BranchAndBound.gap_of`, under the group's ceiling."""
        return relative_gap(self.sign, self.ceiling, bound, attained)

    @property
    def gap(self) -> float:
        """The group's relative gap under the ceiling."""
        return self.gap_of(self.sign * self.upper, self.sign * self.best)

    @property
    def proven(self) -> bool:
        """The group's gap (without the ceiling) is within the target."""
        return bool(self.upper - self.best <= self.target * abs(self.best))

    @property
    def history(self) -> list[tuple[float, float, float, int]]:
        """``(own seconds, bound, attained, cells)`` of the group after every slice."""
        return self._history

    def _worst(self) -> BranchAndBound:
        """The block to refine (max keeps the first of equals)."""
        if self.rss:
            live = [r for r in self.runs if r.open] or self.runs
            return max(live, key=lambda r: r.upper ** 2 - r.best ** 2)
        return max(self.runs, key=lambda r: r.upper)

    @property
    def open(self) -> bool:
        """Not proven, and the block that holds the bound can still narrow it."""
        return not self.proven and self._worst().open

    def run(self, *, batches: int | None = None) -> None:
        """Refine the worst block by ``batches`` batches (None: to its own target)."""
        r = self._worst()
        r.clock = self.seconds - r.seconds
        r.run(batches=batches)
        self._log()

    def _log(self) -> None:
        self._history.append((self.seconds, self.sign * self.upper, self.sign * self.best,
                              self.cells))

    def results(self) -> list[Proof]:
        """Each block's proof, with the group's status."""
        status = PROVEN if self.proven else None
        out = []
        for r in self.runs:
            p = r.result()
            out.append(p if status is None else dataclasses.replace(p, status=status))
        return out


def root_sum_square_up(values: Sequence[float]) -> float:
    """A float ≥ (Σ v²)^½ (each step rounded up; inf if any value is)."""
    if not all(np.isfinite(v) for v in values):
        return np.inf
    return vector_norm_upper(np.array(values, dtype=float))


def joined(parts: Sequence[tuple[Sequence[int], Proof]], q_min: np.ndarray, *,
           rss: bool = False) -> Proof:
    """The proof of the whole search from its blocks' ``(joints, proof)``.

    Bound and attained value are the worst block's (``rss``: the root of the sum of their
    squares, the bound rounded up; ``‖w‖² = Σ_b ‖w_b‖²``); ``at`` puts every block's attaining
    configuration on its joints (the others at ``q_min``), where the whole matrix attains
    the worst block's value; cells and seconds add up; the history merges the blocks'
    rows in time order (they log the group's seconds, :class:`Blocks`). Proven when
    every block is. Its leaves are empty: it is a view for deriving the constants, and
    the blocks' proofs are what is stored and re-checked.
    """
    proofs = [p for _, p in parts]
    quantity = proofs[0].quantity
    sign = 1.0 if quantity == LAMBDA_MAX else -1.0

    def worst(values: Sequence[float], up: bool) -> float:
        if rss:
            return (root_sum_square_up(values) if up
                    else float(np.sqrt(sum(v * v for v in values))))
        return sign * max(sign * v for v in values)

    bound = worst([p.bound for p in proofs], True)
    attained = worst([p.attained for p in proofs], False)
    at = np.array(q_min, dtype=float)
    joints: list[int] = []
    for idx, p in parts:
        at[list(idx)] = p.at
        joints += [int(idx[j]) for j in p.joints]
    rows = sorted((row[0], k, row) for k, p in enumerate(proofs) for row in p.history)
    latest: dict[int, tuple[float, float, float, int]] = {}
    history = []
    for t, k, row in rows:
        latest[k] = row
        if len(latest) == len(proofs):
            history.append((t, worst([r[1] for r in latest.values()], True),
                            worst([r[2] for r in latest.values()], False),
                            sum(r[3] for r in latest.values())))
    empty = np.empty((0, len(joints)))
    return Proof(
        quantity=quantity,
        status=next((p.status for p in proofs if p.status != PROVEN), PROVEN),
        bound=bound, attained=attained, at=at,
        gap=abs(bound - attained) / abs(attained) if attained != 0 else np.inf,
        cells=sum(p.cells for p in proofs), seconds=sum(p.seconds for p in proofs),
        joints=tuple(sorted(joints)), domain=(np.empty(0), np.empty(0)),
        history=tuple(history), leaves=(empty, empty.copy(), np.empty(0)),
        symmetry=tuple(s for p in proofs for s in p.symmetry),
        defect=max(p.defect for p in proofs))


__all__ = ["Blocks", "block_key", "block_spec", "functions_of", "group_of", "joined",
           "partition", "restrict", "root_sum_square_up", "signless", "split_specs", "vanishes"]
