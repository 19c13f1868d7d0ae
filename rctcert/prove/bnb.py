"""Anytime best-first branch and bound over q-cells for sup λ_max(M) and inf λ_min(M).

The search lives in the joints M depends on structurally (:attr:`MassModel.active`, read
from the graph by CasADi's ``which_depends``); a revolute joint whose range covers a full
turn is searched over one period only, since the model depends on it through sin and cos
of q and 2q alone, and over half a turn where the graphs reach it through cos 2q and
sin 2q only (:func:`~rctcert.prove.lift.half_turns`: ur5's last joint, whose link has its
centre of mass on the axis; half the cells of every ur5 search, σ's to 5 % in 26 s
instead of 47 s). Everything else is the certified per-cell bound of
:mod:`rctcert.prove.cell`.

At any time the search holds a partition of the box into leaf cells, each with a proven
bound, and the value attained at a real configuration (a cell centre). For the sup,
``attained ≤ sup ≤ bound = max over leaves``; for the inf the same with signs swapped.
It splits the leaves with the worst bound first (in batches, vectorised), each along the
joint with the largest share of its Taylor remainder (halving the widest joint instead
left ur5's ‖M‖ at a 41 % gap after 60 s, against 13 %); a family whose shares measure how
its quantity varies rather than how loose its bound is (``probe``: κ_relax's pencil) also
has each such leaf halved along its widest joint, and the better pair of children is kept
(:data:`PROBE`). It stops when the relative gap
reaches the target, or at the budget (seconds or cells), which still proves the looser
bound. A child whose own bound is looser than its parent's keeps the parent's (it holds
on the child too) and names the parent as its witness: about 8 % of ur5's children are
looser than their parent while cells are wider than the arc polytopes reach, which made
‖M_c‖'s bound rise from 10.0 to 56 between 63 and 1 023 cells (above 10 until about
7 000); now it never rises. Units: kg·m² for
the bounds, rad (or m) for q, seconds for time.
"""

from __future__ import annotations

import heapq
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

from rctcert.prove import intervals as iv
from rctcert.prove.cell import CellBounder, CellBounds
from rctcert.prove.family import CellFamily, Family
from rctcert.prove.model import MassModel
from rctcert.prove.symmetry import Reduction, Symmetry, matrix_symmetries, reduce

LAMBDA_MAX = "lambda_max"
"""sup over the box of the largest eigenvalue of M (= ‖M‖, kg·m²)."""
LAMBDA_MIN = "lambda_min"
"""inf over the box of the smallest eigenvalue of M (σ, kg·m²)."""
PROVEN, BUDGET = "proven", "budget"
"""Closed set of statuses: the gap target was reached, or the budget ran out first."""
POLISH_EVERY = 4
"""Batches between local searches (L-BFGS-B) from the best centre, to raise the attained
value. Counted in batches, not seconds, so that the search does not depend on timing."""
CHUNK = 256
"""Cells per evaluation job. A batch is cut into chunks of this size whatever evaluates
them, so every cell is evaluated in the same company and the proof is the same bit for
bit on one process, many, or a cluster."""
PROBE: bool | None = None
"""Whether a leaf whose family's split joint is not its widest joint is also halved along
the widest, the better pair kept (:meth:`BranchAndBound._split`). None: as the family
says (its ``probe``); True or False for every family (an A/B in ``benchmarks/``)."""
PROBE_MARGIN = 0.1
"""Share of a leaf's excess over the attained value by which the widest joint's children
must beat the family's choice. κ_relax on ur5 (``bench_prove.py --only relax_max --floor
0.0154532 --budget 60 --workers 2``): 50 % at 0.1, 55 % at 0.25, 71 % at 0.5, 56 % for
the better pair whatever the margin."""

def relative_gap(sign: float, ceiling: float | None, bound: float, attained: float) -> float:
    """``(sign·bound − sign·attained)/|attained|``, the bound first lowered to the ceiling.

    ``sign`` +1 for a sup, −1 for an inf; inf if the attained value is 0 or not finite.
    """
    if attained == 0 or not np.isfinite(attained):
        return np.inf
    upper = sign * bound
    if ceiling is not None:
        upper = min(upper, sign * ceiling)
    return (upper - sign * attained) / abs(attained)


Mapper = Callable[[Sequence[tuple[np.ndarray, np.ndarray]], bool, bool], list[CellBounds]]
"""Evaluates chunks ``(centre, radius)`` of cells with ``(lower, upper)``, results in order."""


@dataclass(frozen=True)
class Proof:
    """The result of a search, a proof of ``bound`` in either status.

    Attributes:
        quantity: :data:`LAMBDA_MAX` (``sup ≤ bound``) or :data:`LAMBDA_MIN`
            (``inf ≥ bound``).
        status: :data:`PROVEN` (gap ≤ target) or :data:`BUDGET`.
        bound: The proven bound, kg·m².
        attained: λ(M(at)) in floating point, a value reached at a real point, kg·m².
        at: That configuration, all n joints (rad or m), inside the given box (a joint
            searched over one period is moved back by whole turns); inactive joints at
            their lower end (M does not depend on them).
        gap: ``|bound − attained| / |attained|``.
        cells: Cells evaluated.
        seconds: Wall time of the search.
        joints: The active joints the cells live in.
        domain: ``(lo, hi)`` of the searched box in those joints, after period reduction.
        history: ``(seconds, bound, attained, cells)`` after every batch.
        leaves: ``(lo, hi, bounds)`` of the final partition's cells, in the active joints.
            Cells are closed float boxes split at a float inside them, so the children
            cover the parent exactly (no rounding of centres).
        witnesses: ``(lo, hi)`` per leaf of the cell whose evaluated bound the leaf
            keeps: the leaf itself, or the ancestor whose bound was tighter (a bound over
            a box holds on every box inside it); None for leaves that are all their own.
        symmetry: The halvings of the box by proven symmetries, one line each
            (:meth:`~rctcert.prove.symmetry.Reduction.describe`); empty when none.
        defect: What they cost (≥ 0, kg·m²): ``bound`` is the leaves' worst moved by it
            to the safe side (up for a sup, down for an inf), a bound over the whole box.

    """

    quantity: str
    status: str
    bound: float
    attained: float
    at: np.ndarray
    gap: float
    cells: int
    seconds: float
    joints: tuple[int, ...]
    domain: tuple[np.ndarray, np.ndarray]
    history: tuple[tuple[float, float, float, int], ...]
    leaves: tuple[np.ndarray, np.ndarray, np.ndarray]
    witnesses: tuple[np.ndarray, np.ndarray] | None = None
    symmetry: tuple[str, ...] = ()
    defect: float = 0.0


def search_box(model: MassModel | CellFamily, q_min: np.ndarray, q_max: np.ndarray, *,
               half_turns: bool = True, symmetries: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """The box the search covers, in the active joints: :func:`search_domain`'s."""
    red = search_domain(model, q_min, q_max, half_turns=half_turns, symmetries=symmetries)
    return red.lo, red.hi


def search_domain(model: MassModel | CellFamily, q_min: np.ndarray, q_max: np.ndarray, *,
                  half_turns: bool = True, symmetries: bool = True) -> Reduction:
    """The box the search covers, in the active joints, with periods and symmetries reduced.

    A revolute joint's range ``[lo, hi]`` with ``hi − lo ≥ 2π`` (checked with rounding
    against the float above π) becomes ``[−π⁺, π⁺]``, π⁺ the float above π: one full
    period, which M repeats. Where the searched functions are π-periodic in the joint
    (``model.half_turn``, read from their graphs: :func:`~rctcert.prove.lift.half_turns`),
    a range ``hi − lo ≥ π`` becomes ``[−π⁺/2, π⁺/2]``: half a turn, its period
    (``half_turns`` False: not, the box of proofs written before rctcert used it). Then
    the family's proven symmetries (``model.symmetries``,
    :mod:`rctcert.prove.symmetry`; ``symmetries`` False: none, the box of proofs written
    before) halve it where they can; the result's ``defect`` is what the bound over the
    domain must add to hold over the box.
    """
    act = list(model.active)
    lo = np.asarray(q_min, float)[act].copy()
    hi = np.asarray(q_max, float)[act].copy()
    half = model.half_turn if half_turns else (False,) * len(model.revolute)
    periods: list[int | None] = []
    for k, j in enumerate(act):
        width = float(iv.down(np.array(hi[k] - lo[k])))
        if model.revolute[j] and half[j] and width >= iv.PI_HI:
            lo[k], hi[k] = -0.5 * iv.PI_HI, 0.5 * iv.PI_HI  # halving is exact
            periods.append(1)
        elif model.revolute[j] and width >= 2 * iv.PI_HI:
            lo[k], hi[k] = -iv.PI_HI, iv.PI_HI
            periods.append(2)
        else:
            periods.append(None)
    maps = (model_symmetries(model) if symmetries else ())
    return reduce(maps, act, lo, hi, periods)


def model_symmetries(model: MassModel | CellFamily) -> tuple[Symmetry, ...]:
    """The proven symmetries of what a search bounds (:mod:`rctcert.prove.symmetry`)."""
    if isinstance(model, MassModel):
        return matrix_symmetries([model.function()], model.revolute)
    return tuple(model.symmetries)


def as_family(model: MassModel | CellFamily, bounder: CellBounder | None = None
              ) -> CellFamily:
    """``model`` itself if it is a family, else the :class:`Family` of that one model."""
    if not isinstance(model, MassModel):
        return model
    return Family([model], bounders=None if bounder is None else [bounder])


def concat_bounds(parts: Sequence[CellBounds]) -> CellBounds:
    """The chunks' bounds as one batch, in order."""
    if len(parts) == 1:
        return parts[0]
    return CellBounds(*(np.concatenate([getattr(p, f) for p in parts])
                        for f in ("lam_min", "lam_max", "centre_min", "centre_max", "rho",
                                  "split")))


def chunked(c: np.ndarray, r: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """Cut a batch of cells into :data:`CHUNK`-sized pieces, in order."""
    return [(c[k:k + CHUNK], r[k:k + CHUNK]) for k in range(0, len(c), CHUNK)]


class BranchAndBound:
    """A resumable best-first search: :func:`prove` in steps, for a scheduler to interleave.

    The constructor evaluates the root cell; :meth:`run` continues the search until the gap
    target, a limit of its own (seconds spent in this search, cells, batches) or a batch
    count, and can be called again; :meth:`result` is the proof at any time. The steps
    are the same whatever the calls' limits are, so a search run in slices is the same
    search, bit for bit, as one run in one go (with a cell budget; a time budget stops it
    where the clock says).

    Args: as :func:`prove` (its budget goes to :meth:`run`), and ``ceiling``: a bound of
    the quantity known from elsewhere (above the sup, below the inf), which caps
    :attr:`gap` for a scheduler (what this search can still win), never the proof.
    """

    def __init__(self, model: MassModel | CellFamily, q_min: np.ndarray, q_max: np.ndarray,
                 quantity: str, *, gap: float = 0.05, batch: int = 512,
                 bounder: CellBounder | None = None, mapper: Mapper | None = None,
                 ceiling: float | None = None):
        if quantity not in (LAMBDA_MAX, LAMBDA_MIN):
            raise ValueError(
                f"quantity must be {LAMBDA_MAX!r} or {LAMBDA_MIN!r}, not {quantity!r}")
        t0 = time.perf_counter()
        self.family = family = as_family(model, bounder)
        self.quantity, self.target, self.batch = quantity, gap, batch
        self.ceiling = ceiling
        self.q_min, self.q_max = np.asarray(q_min, float), np.asarray(q_max, float)

        def sequential(chunks: Sequence[tuple[np.ndarray, np.ndarray]], lower: bool,
                       upper: bool) -> list[CellBounds]:
            return [family(c, r, lower=lower, upper=upper) for c, r in chunks]

        self._run = mapper or sequential
        self.probe = family.probe if PROBE is None else PROBE
        self.sign = 1.0 if quantity == LAMBDA_MAX else -1.0  # an upper bound of f = sign·λ
        self.reduction = search_domain(family, q_min, q_max)
        self.lo, self.hi = self.reduction.lo, self.reduction.hi
        d, cap = len(self.lo), 1024
        self._lows, self._highs = np.empty((cap, d)), np.empty((cap, d))
        self._score, self._share = np.empty(cap), np.empty((cap, d))
        self._alive = np.zeros(cap, dtype=bool)
        self._witness = np.empty(cap, dtype=np.intp)  # the cell whose bound a leaf keeps
        self._heap: list[tuple[float, int]] = []
        self._size = 0
        self.best, self.best_q = -np.inf, 0.5 * self.lo + 0.5 * self.hi
        self.cells = 0
        self.status = BUDGET
        self.seconds = 0.0
        self.clock = 0.0
        """Seconds added to the history's times: 0 for a search's own seconds, the other
        blocks' for a block search run by :class:`~rctcert.prove.blocks.Blocks` (which
        sets it before every slice), so that its rows log its group's seconds."""
        self._steps = 0
        self._checked = False  # the current partition has its history entry
        self._history: list[tuple[float, float, float, int]] = []
        self._evaluate(self.lo[None], self.hi[None])
        self.seconds += time.perf_counter() - t0

    @property
    def upper(self) -> float:
        """The proven upper bound of sign·λ over the box.

        The max over the leaves (which tile the symmetry-reduced domain) plus the
        symmetries' defect, rounded up.
        """
        return self.reduction.widen(-self._heap[0][0])

    @property
    def gap(self) -> float:
        """The relative gap under the ceiling; inf while the attained value is 0 or inf."""
        return self.gap_of(self.sign * self.upper, self.sign * self.best)

    def gap_of(self, bound: float, attained: float) -> float:
        """The relative gap of a bound and an attained value of λ (a history row's).

        Under the ceiling; inf if the attained value is 0 or not finite.
        """
        return relative_gap(self.sign, self.ceiling, bound, attained)

    @property
    def history(self) -> list[tuple[float, float, float, int]]:
        """``(own seconds + clock, bound, attained, cells)`` after every batch so far."""
        return self._history

    @property
    def open(self) -> bool:
        """Whether more work can narrow the gap: not proven, and a value was attained."""
        return self.status != PROVEN and bool(np.isfinite(self.best))

    def run(self, *, seconds: float | None = None, max_cells: int | None = None,
            batches: int | None = None) -> None:
        """Search on, until the gap target or one of the limits (None: no limit).

        The limits are this search's own seconds and cells, counted from its start, and
        ``batches`` more splits from now.
        """
        t0 = time.perf_counter()
        split = 0
        while True:
            if not self._checked:
                self._check(self.seconds + time.perf_counter() - t0)
            if not self.open or (batches is not None and split >= batches):
                break
            if (seconds is not None and self.seconds + time.perf_counter() - t0 >= seconds) or (
                    max_cells is not None and self.cells >= max_cells):
                break
            self._split()
            split += 1
        self.seconds += time.perf_counter() - t0

    def result(self) -> Proof:
        """The proof of the current partition's bound."""
        t0 = time.perf_counter()
        if not self._checked:
            self._check(self.seconds)
        sign, upper, top = self.sign, self.upper, -self._heap[0][0]
        at = _into_region(self.family, self.best_q, self.q_min, self.q_max)
        best = _value(self.family, sign, at)  # the same point, up to rounding whole turns
        live = np.flatnonzero(self._alive[:self._size])
        wit = self._witness[live]
        self.seconds += time.perf_counter() - t0
        return Proof(
            quantity=self.quantity, status=self.status, bound=sign * upper,
            attained=sign * best, at=at,
            gap=(upper - best) / abs(best) if best != 0 else np.inf, cells=self.cells,
            seconds=self.seconds, joints=tuple(self.family.active), domain=(self.lo, self.hi),
            history=tuple(self._history),
            leaves=(self._lows[live].copy(), self._highs[live].copy(),
                    sign * self._score[live]),
            witnesses=(self._lows[wit], self._highs[wit]),
            symmetry=tuple(self.reduction.describe()),
            defect=float(upper - top) if np.isfinite(upper) else 0.0)

    def _check(self, elapsed: float) -> None:
        """Polish the attained value (every POLISH_EVERY checks), log, test the target."""
        if self._steps % POLISH_EVERY == 0:
            value, point = _polish(self.family, self.sign, self.best_q, self.lo, self.hi)
            if value > self.best:
                self.best, self.best_q = value, point
        self._steps += 1
        self._history.append((elapsed + self.clock, self.sign * self.upper,
                              self.sign * self.best, self.cells))
        if self.upper - self.best <= self.target * abs(self.best):
            self.status = PROVEN
        self._checked = True

    def _split(self) -> None:
        """Halve the ``batch`` worst leaves, each along its own split joint.

        The joint is the family's choice (the largest share), unless probing
        (:data:`PROBE`) finds the widest joint clearly better (:meth:`_widest_wins`).
        """
        take = np.array([heapq.heappop(self._heap)[1]
                         for _ in range(min(self.batch, len(self._heap)))])
        self._alive[take] = False
        p_lo, p_hi = self._lows[take], self._highs[take]
        axis = np.argmax(self._share[take], axis=1)
        n = len(take)
        if self.probe:  # the leaves whose widest joint is not the family's choice
            widest = np.argmax(p_hi - p_lo, axis=1)
            probe = np.flatnonzero(widest != axis)
            axis = np.concatenate([axis, widest[probe]])
        else:
            probe = np.zeros(0, dtype=int)
        m, rows = len(probe), np.concatenate([np.arange(n), probe])
        c_lo, c_hi = _halves(p_lo[rows], p_hi[rows], axis)
        s, split = self._bounds(c_lo, c_hi)
        lefts, rights = np.arange(n + m), np.arange(n + m, 2 * (n + m))  # probes' pairs last
        keep = np.concatenate([lefts[:n], rights[:n]])
        if m:
            pair = np.maximum(s[lefts], s[rights])
            wins = self._widest_wins(self._score[take[probe]], pair[:n][probe], pair[n:])
            keep[probe[wins]] = lefts[n:][wins]
            keep[n + probe[wins]] = rights[n:][wins]
            self.cells += 2 * m  # the probes' children are evaluated cells too
        self._insert(c_lo[keep], c_hi[keep], s[keep], split[keep], np.concatenate([take, take]))
        self._checked = False

    def _widest_wins(self, parent: np.ndarray, default: np.ndarray, widest: np.ndarray
                     ) -> np.ndarray:
        """Where halving the widest joint beats the family's choice (bool per probed leaf).

        Each choice is scored by the share of the leaf's excess over the attained value
        that its worse child removes, ``(parent − child)/(parent − attained)``; the
        widest joint wins by at least :data:`PROBE_MARGIN` of it. A leaf with an
        unbounded parent takes the widest joint only where it alone gives finite children.
        """
        excess = parent - self.best
        with np.errstate(invalid="ignore", divide="ignore"):
            gain = (default - widest) / excess
        finite = np.isfinite(parent) & (excess > 0)
        return np.where(finite, gain >= PROBE_MARGIN,
                        ~np.isfinite(parent) & np.isfinite(widest) & ~np.isfinite(default))

    def _evaluate(self, c_lo: np.ndarray, c_hi: np.ndarray,
                  parents: np.ndarray | None = None) -> None:
        s, split = self._bounds(c_lo, c_hi)
        self._insert(c_lo, c_hi, s, split, parents)

    def _bounds(self, c_lo: np.ndarray, c_hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The cells' bounds of sign·λ and split shares; the attained value raised on the way."""
        c = 0.5 * c_lo + 0.5 * c_hi
        r = np.maximum(iv.up(c_hi - c), iv.up(c - c_lo))  # c ± r contains [c_lo, c_hi]
        sign = self.sign
        b = concat_bounds(self._run(chunked(c, r), sign < 0, sign > 0))
        s = b.lam_max if sign > 0 else -b.lam_min
        f = b.centre_max if sign > 0 else -b.centre_min
        k = int(np.argmax(f))
        if f[k] > self.best:
            self.best, self.best_q = float(f[k]), c[k].copy()
        return s, b.split

    def _insert(self, c_lo: np.ndarray, c_hi: np.ndarray, s: np.ndarray, split: np.ndarray,
                parents: np.ndarray | None) -> None:
        """Add the cells as leaves, with their bounds (a parent's where it is tighter)."""
        d = len(self.lo)
        while self._size + len(c_lo) > len(self._score):
            grow = len(self._score)
            self._lows = np.vstack([self._lows, np.empty((grow, d))])
            self._highs = np.vstack([self._highs, np.empty((grow, d))])
            self._share = np.vstack([self._share, np.empty((grow, d))])
            self._score = np.concatenate([self._score, np.empty(grow)])
            self._alive = np.concatenate([self._alive, np.zeros(grow, dtype=bool)])
            self._witness = np.concatenate([self._witness, np.empty(grow, dtype=np.intp)])
        idx = np.arange(self._size, self._size + len(c_lo))
        witness = idx.copy()
        if parents is not None:
            # A parent's bound holds on its children: keep it where theirs is looser.
            looser = self._score[parents] < s
            s = np.where(looser, self._score[parents], s)
            witness[looser] = self._witness[parents[looser]]
        self._lows[idx], self._highs[idx], self._score[idx] = c_lo, c_hi, s
        self._witness[idx] = witness
        self._alive[idx] = True
        self._share[idx] = split
        for i, v in zip(idx.tolist(), s.tolist(), strict=True):
            heapq.heappush(self._heap, (-v, i))
        self._size += len(c_lo)
        self.cells += len(c_lo)


def _halves(lo: np.ndarray, hi: np.ndarray, axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The two halves of each cell ``[lo, hi]`` along its ``axis``: (lows, highs), lefts first."""
    rows = np.arange(len(lo))
    cut = 0.5 * lo[rows, axis] + 0.5 * hi[rows, axis]  # a float inside the cell
    left_hi, right_lo = hi.copy(), lo.copy()
    left_hi[rows, axis], right_lo[rows, axis] = cut, cut
    return np.vstack([lo, right_lo]), np.vstack([left_hi, hi])


def prove(model: MassModel | CellFamily, q_min: np.ndarray, q_max: np.ndarray, quantity: str, *,
          gap: float = 0.05, seconds: float | None = None, max_cells: int | None = None,
          batch: int = 512, bounder: CellBounder | None = None,
          mapper: Mapper | None = None) -> Proof:
    """Bound sup λ_max(M) or inf λ_min(M) over the box ``q_min ≤ q ≤ q_max``.

    Args:
        model: The CRBA model of the robot (nominal, or a parameter vertex of it), or a
            :class:`Family` of matrix functions (the bound is then for their worst).
        q_min: Lower corner of the box, all n joints (rad or m).
        q_max: Upper corner.
        quantity: :data:`LAMBDA_MAX` or :data:`LAMBDA_MIN`.
        gap: Target relative gap between the proven bound and the attained value.
        seconds: Wall-time budget (s); None for none.
        max_cells: Budget in evaluated cells; None for none.
        batch: Leaves split per step (2·batch cells evaluated at once).
        bounder: A :class:`CellBounder` of ``model`` to reuse (its set-up builds the
            Hessian graph).
        mapper: Evaluates the chunks of a batch (e.g. on worker processes); default: here,
            in order. It must return what the family would, chunk by chunk.

    """
    search = BranchAndBound(model, q_min, q_max, quantity, gap=gap, batch=batch,
                            bounder=bounder, mapper=mapper)
    search.run(seconds=seconds, max_cells=max_cells)
    return search.result()


def _value(family: CellFamily, sign: float, q: np.ndarray) -> float:
    """sign·λ_max or −λ_min of M(q) (the worst member), in floating point."""
    lam_min, lam_max = family.eigenvalues(q)
    return sign * (lam_max if sign > 0 else lam_min)


def _into_region(model: CellFamily, point: np.ndarray, q_min: np.ndarray, q_max: np.ndarray
                 ) -> np.ndarray:
    """The full configuration of an active-joint point, moved into [q_min, q_max].

    By whole turns (half turns in a joint the functions are π-periodic in), which leave
    the value the same.
    """
    q = np.array(q_min, dtype=float)
    q[list(model.active)] = point
    for j in model.active:
        turn = math.pi if model.half_turn[j] else 2 * math.pi
        while q[j] < q_min[j]:
            q[j] += turn
        while q[j] > q_max[j]:
            q[j] -= turn
        q[j] = min(max(q[j], q_min[j]), q_max[j])
    return q


def _polish(model: CellFamily, sign: float, start: np.ndarray,
            lo: np.ndarray, hi: np.ndarray) -> tuple[float, np.ndarray]:
    """A local maximum of sign·λ(M(q)) near ``start``, in floating point, inside the box."""
    act = list(model.active)
    q = np.zeros(model.n)

    def negative(x: np.ndarray) -> float:
        q[act] = np.clip(x, lo, hi)
        return -_value(model, sign, q)

    res = minimize(negative, start, method="L-BFGS-B", bounds=list(zip(lo, hi, strict=True)),
                   options={"maxfun": 40 * (len(act) + 1)})
    point = np.clip(res.x, lo, hi)
    return -negative(point), point
