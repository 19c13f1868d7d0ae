"""Anytime best-first branch and bound over q-cells for sup λ_max(M) and inf λ_min(M).

The search lives in the joints M depends on structurally (:attr:`MassModel.active`, read
from the graph by CasADi's ``which_depends``); a revolute joint whose range covers a full
turn is searched over one period only, since the model depends on it through sin and cos
of q and 2q alone. Everything else is the certified per-cell bound of
:mod:`rctcert.prove.cell`.

At any time the search holds a partition of the box into leaf cells, each with a proven
bound, and the value attained at a real configuration (a cell centre). For the sup,
``attained ≤ sup ≤ bound = max over leaves``; for the inf the same with signs swapped.
It splits the leaves with the worst bound first (in batches, vectorised), each along the
joint with the largest share of its Taylor remainder (halving the widest joint instead
left ur5's ‖M‖ at a 41 % gap after 60 s, against 13 %), and stops when the relative gap
reaches the target, or at the budget (seconds or cells), which still proves the looser
bound. Units: kg·m² for the bounds,
rad (or m) for q, seconds for time.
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


def search_box(model: MassModel | CellFamily, q_min: np.ndarray, q_max: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray]:
    """The box the search covers, in the active joints, with periods reduced.

    A revolute joint's range ``[lo, hi]`` with ``hi − lo ≥ 2π`` (checked with rounding
    against the float above π) becomes ``[−π⁺, π⁺]``, π⁺ the float above π: one full
    period, which M repeats.
    """
    act = list(model.active)
    lo = np.asarray(q_min, float)[act].copy()
    hi = np.asarray(q_max, float)[act].copy()
    for k, j in enumerate(act):
        if model.revolute[j] and float(iv.down(np.array(hi[k] - lo[k]))) >= 2 * iv.PI_HI:
            lo[k], hi[k] = -iv.PI_HI, iv.PI_HI
    return lo, hi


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
    if quantity not in (LAMBDA_MAX, LAMBDA_MIN):
        raise ValueError(f"quantity must be {LAMBDA_MAX!r} or {LAMBDA_MIN!r}, not {quantity!r}")
    start = time.perf_counter()
    family = as_family(model, bounder)

    def sequential(chunks: Sequence[tuple[np.ndarray, np.ndarray]], lower: bool,
                   upper: bool) -> list[CellBounds]:
        return [family(c, r, lower=lower, upper=upper) for c, r in chunks]

    run = mapper or sequential
    sign = 1.0 if quantity == LAMBDA_MAX else -1.0  # search an upper bound of f = sign·λ
    lo, hi = search_box(family, q_min, q_max)
    d = len(lo)
    cap = 1024
    lows, highs, score = np.empty((cap, d)), np.empty((cap, d)), np.empty(cap)
    share = np.empty((cap, d))
    alive = np.zeros(cap, dtype=bool)
    heap: list[tuple[float, int]] = []
    size = 0
    best, best_q = -np.inf, 0.5 * lo + 0.5 * hi
    cells = 0
    history: list[tuple[float, float, float, int]] = []

    def evaluate(c_lo: np.ndarray, c_hi: np.ndarray) -> None:
        nonlocal size, best, best_q, cells, lows, highs, score, alive, share
        c = 0.5 * c_lo + 0.5 * c_hi
        r = np.maximum(iv.up(c_hi - c), iv.up(c - c_lo))  # c ± r contains [c_lo, c_hi]
        b = concat_bounds(run(chunked(c, r), sign < 0, sign > 0))
        s = b.lam_max if sign > 0 else -b.lam_min
        f = b.centre_max if sign > 0 else -b.centre_min
        k = int(np.argmax(f))
        if f[k] > best:
            best, best_q = float(f[k]), c[k].copy()
        while size + len(c) > len(score):
            grow = len(score)
            lows = np.vstack([lows, np.empty((grow, d))])
            highs = np.vstack([highs, np.empty((grow, d))])
            share = np.vstack([share, np.empty((grow, d))])
            score = np.concatenate([score, np.empty(grow)])
            alive = np.concatenate([alive, np.zeros(grow, dtype=bool)])
        idx = np.arange(size, size + len(c))
        lows[idx], highs[idx], score[idx], alive[idx] = c_lo, c_hi, s, True
        share[idx] = b.split
        for i, v in zip(idx.tolist(), s.tolist(), strict=True):
            heapq.heappush(heap, (-v, i))
        size += len(c)
        cells += len(c)

    evaluate(lo[None], hi[None])
    status = BUDGET
    steps = 0
    while True:
        elapsed = time.perf_counter() - start
        if steps % POLISH_EVERY == 0:
            value, point = _polish(family, sign, best_q, lo, hi)
            if value > best:
                best, best_q = value, point
        steps += 1
        upper = -heap[0][0]
        history.append((elapsed, sign * upper, sign * best, cells))
        if upper - best <= gap * abs(best):
            status = PROVEN
            break
        if (seconds is not None and elapsed >= seconds) or (
                max_cells is not None and cells >= max_cells) or not np.isfinite(best):
            break
        take = [heapq.heappop(heap)[1] for _ in range(min(batch, len(heap)))]
        alive[take] = False
        p_lo, p_hi = lows[take], highs[take]
        rows, axis = np.arange(len(take)), np.argmax(share[take], axis=1)
        cut = 0.5 * p_lo[rows, axis] + 0.5 * p_hi[rows, axis]  # a float inside the cell
        left_hi, right_lo = p_hi.copy(), p_lo.copy()
        left_hi[rows, axis], right_lo[rows, axis] = cut, cut
        evaluate(np.vstack([p_lo, right_lo]), np.vstack([left_hi, p_hi]))

    upper = -heap[0][0]
    at = _into_region(family, best_q, q_min, q_max)
    best = _value(family, sign, at)  # the same point, up to the rounding of whole turns
    live = np.flatnonzero(alive[:size])
    return Proof(
        quantity=quantity, status=status, bound=sign * upper, attained=sign * best, at=at,
        gap=(upper - best) / abs(best) if best != 0 else np.inf, cells=cells,
        seconds=time.perf_counter() - start, joints=tuple(family.active), domain=(lo, hi),
        history=tuple(history),
        leaves=(lows[live].copy(), highs[live].copy(), sign * score[live]),
    )


def _value(family: CellFamily, sign: float, q: np.ndarray) -> float:
    """sign·λ_max or −λ_min of M(q) (the worst member), in floating point."""
    lam_min, lam_max = family.eigenvalues(q)
    return sign * (lam_max if sign > 0 else lam_min)


def _into_region(model: CellFamily, point: np.ndarray, q_min: np.ndarray, q_max: np.ndarray
                 ) -> np.ndarray:
    """The full configuration of an active-joint point, moved into [q_min, q_max]."""
    q = np.array(q_min, dtype=float)
    q[list(model.active)] = point
    turn = 2 * math.pi
    for j in model.active:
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
