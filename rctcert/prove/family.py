"""One search over several symmetric matrix functions of q: the worst of them, per cell.

A bound constant is often an extreme over a finite set of models, not of one: sup λ_max
over the payload offset cube's corners (λ_max is convex in the payload position, so the
corners are enough), or one model alone. :class:`Family` runs a
:class:`~rctcert.prove.cell.CellBounder` per member on the same cells and keeps, per
cell, the largest λ_max bound and the smallest λ_min bound (both sound for the extreme
over the members, since each member's is sound for it).

Members are :class:`MatrixSpec` s: a CasADi function ``q → A(q)`` (n×n, symmetric), which
pickles, so the same family can be rebuilt in a worker process or on a Dask worker.
Every member is rebuilt from its function (``A = f(q)`` on a fresh SX symbol), here and
in a worker alike, so the evaluated graph is the same wherever it runs. The search lives
in the union of the members' structurally active joints; a member ignores the others.
Units are those of the matrices (kg·m² for M; 1 for a ratio).
"""

from __future__ import annotations

import functools
import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import casadi as ca
import numpy as np

from rctcert.prove.cell import CellBounder, CellBounds
from rctcert.prove.model import MassModel
from rctcert.prove.symmetry import Symmetry, matrix_symmetries


class CellFamily(Protocol):
    """What the branch and bound, the re-check and the evaluators need of a family.

    :class:`Family` (eigenvalues of matrix functions) and
    :class:`~rctcert.prove.velocity.VelocityFamily` (norms of velocity-linear matrices)
    implement it.
    """

    n: int
    revolute: tuple[bool, ...]
    active: tuple[int, ...]
    half_turn: tuple[bool, ...]
    """Per joint, the quantity is π-periodic in it (:func:`~rctcert.prove.lift.half_turns`)."""
    probe: bool
    """Whether the search should also try halving a leaf's widest joint where the family's
    split share names another (:data:`rctcert.prove.bnb.PROBE`): where the shares measure
    how the quantity varies rather than how loose the bound is."""

    @property
    def symmetries(self) -> tuple[Symmetry, ...]:
        """Maps of q that leave the quantity unchanged, up to a proven defect.

        See :mod:`rctcert.prove.symmetry`; empty where none is proven.
        """
        ...

    def __call__(self, centre: np.ndarray, radius: np.ndarray, *, lower: bool = True,
                 upper: bool = True) -> CellBounds:
        """Per-cell bounds over the cells ``centre ± radius`` (N, d) in the active joints."""
        ...

    def eigenvalues(self, q: np.ndarray) -> tuple[float, float]:
        """(inf side, sup side) of the bounded quantity at q (n), floating point."""
        ...


@dataclass(frozen=True)
class MatrixSpec:
    """A symmetric matrix function of the joint coordinates, picklable.

    Attributes:
        name: What it is, for messages (e.g. ``"M upper, payload corner 3"``).
        function: CasADi SX function of one input, q (n), and one output (n×n).
        revolute: Per joint, revolute: the matrix is a function of M's graph, so it depends
            on a revolute q_i only through sin and cos of q_i and 2q_i (2π-periodic).
        floor: A lower bound of its λ_min at every q, proven from the model's structure
            (:func:`~rctcert.prove.model.structural_floor`), or −∞. Every cell's λ_min bound
            is raised to it: both are sound, so their maximum is.

    """

    name: str
    function: ca.Function
    revolute: tuple[bool, ...]
    floor: float = -np.inf

    @classmethod
    def of(cls, name: str, q: ca.SX, expr: ca.SX, revolute: Sequence[bool], *,
           floor: float = -np.inf) -> MatrixSpec:
        """The spec of the SX expression ``expr`` of the symbol ``q``."""
        fn = ca.Function("rct_" + "_".join(re.findall(r"[A-Za-z0-9]+", name)), [q], [expr])
        return cls(name, fn, tuple(bool(r) for r in revolute), float(floor))

    def model(self) -> MassModel:
        """The member as a :class:`MassModel` (fresh symbol, structural dependencies)."""
        n = int(self.function.nnz_in(0))
        q = ca.SX.sym("q", n)
        expr = self.function(q)
        fn = ca.Function("rct_member", [q], [expr], ["q"], ["A"])
        depends = tuple(bool(d) for d in fn.which_depends("q", ["A"], 1, False))
        return MassModel(n=n, q=q, M=expr, depends=depends, revolute=self.revolute)


class Family:
    """Per-cell bounds of the worst member of a set of matrix functions.

    Args:
        models: The members' models (all of the same n and joint kinds).
        specs: Their picklable specs, when the family must travel to other processes.
        bounders: Prebuilt :class:`CellBounder` s of ``models`` (default: built here).

    Each member's λ_min bound is raised to its spec's :attr:`MatrixSpec.floor`.

    """

    probe = False
    """The Taylor remainder's shares choose well (:data:`rctcert.prove.bnb.PROBE`)."""

    def __init__(self, models: Sequence[MassModel], *, specs: Sequence[MatrixSpec] = (),
                 bounders: Sequence[CellBounder] | None = None):
        if not models:
            raise ValueError("a family needs at least one member")
        self.models = tuple(models)
        self.specs = tuple(specs)
        self.floors = (np.array([s.floor for s in specs], dtype=float) if specs
                       else np.full(len(models), -np.inf))
        self.n = models[0].n
        self.revolute = models[0].revolute
        self.active = tuple(sorted(set().union(*(m.active for m in models))))
        if not self.active:
            raise ValueError("no member depends on any joint: nothing to search")
        self.bounders = tuple(bounders) if bounders else tuple(CellBounder(m) for m in models)
        self._cols = [np.array([self.active.index(j) for j in m.active], dtype=int)
                      for m in models]
        self._fns = [m.function() for m in models]
        self.half_turn = tuple(all(m.half_turn[j] for m in models) for j in range(self.n))

    @classmethod
    def of(cls, specs: Sequence[MatrixSpec]) -> Family:
        """The family of the given members, each rebuilt from its function."""
        return cls([s.model() for s in specs], specs=specs)

    def __getstate__(self) -> dict[str, Any]:
        if not self.specs:
            raise TypeError("a Family built from models without specs cannot be pickled")
        return {"specs": self.specs}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__init__([s.model() for s in state["specs"]], specs=state["specs"])  # type: ignore[misc]

    @functools.cached_property
    def symmetries(self) -> tuple[Symmetry, ...]:
        """The maps every member is symmetric under (:func:`matrix_symmetries`)."""
        return matrix_symmetries(self._fns, self.revolute)

    def __call__(self, centre: np.ndarray, radius: np.ndarray, *, lower: bool = True,
                 upper: bool = True) -> CellBounds:
        """Bounds of the worst member over the cells ``centre ± radius`` (N, d), d = |active|."""
        centre, radius = np.atleast_2d(centre), np.atleast_2d(radius)
        size, d = centre.shape
        with np.errstate(invalid="ignore", over="ignore"):  # unbounded enclosures: see below
            parts = [b(centre[:, cols], radius[:, cols], lower=lower, upper=upper)
                     for b, cols in zip(self.bounders, self._cols, strict=True)]
        # NaN (an enclosure that overflowed, a square root of an interval reaching below 0)
        # certifies nothing: it counts as the worst bound.
        lam_min = np.stack([np.maximum(np.where(np.isnan(p.lam_min), -np.inf, p.lam_min), f)
                            for p, f in zip(parts, self.floors, strict=True)])
        lam_max = np.stack([np.where(np.isnan(p.lam_max), np.inf, p.lam_max) for p in parts])
        worst = np.argmax(lam_max, axis=0) if upper and not lower else np.argmin(lam_min, axis=0)
        rows = np.arange(size)
        split = np.zeros((size, d))
        for k, (p, cols) in enumerate(zip(parts, self._cols, strict=True)):
            mine = worst == k
            split[np.ix_(mine, cols)] = p.split[mine]
        return CellBounds(
            lam_min=lam_min.min(axis=0), lam_max=lam_max.max(axis=0),
            centre_min=np.stack([p.centre_min for p in parts]).min(axis=0),
            centre_max=np.stack([p.centre_max for p in parts]).max(axis=0),
            rho=np.stack([p.rho for p in parts])[worst, rows], split=split)

    def eigenvalues(self, q: np.ndarray) -> tuple[float, float]:
        """The smallest λ_min and largest λ_max of the members at q (n), floating point."""
        lo, hi = np.inf, -np.inf
        for fn in self._fns:
            ev = np.linalg.eigvalsh(np.asarray(fn(q).full()))
            lo, hi = min(lo, float(ev[0])), max(hi, float(ev[-1]))
        return lo, hi
