"""Per-cell bounds of a generalised eigenvalue, sup λ_max(B(q)⁻¹ A(q)), by lifting.

κ_relax is ``sup_q λ_max(M_c^-½ M M_c^-½) = sup_q λ_max(M_c⁻¹ M)``: the largest t with
``t M_c − M`` singular. Where B = M_c and every A_k (M's upper models, one per payload
corner) are CRBA graphs, all are multi-affine in the per-joint trigonometric features u
(:mod:`rctcert.prove.lift`), and so is ``F_t(u) = t B(u) − A_k(u)`` for a fixed t. Its
λ_min is concave in each joint's feature block, so over a product of polytopes around
the arcs it is smallest at a vertex combination, and

    F_t(v) ⪰ 0 at every combination v  ⇒  t B(q) − A_k(q) ⪰ 0 on the cell
                                        ⇒  λ_max(B(q)⁻¹ A_k(q)) ≤ t  (B(q) ≻ 0).

B(q) ≻ 0 on the cell is part of the claim: its λ_min is bounded below at the same
combinations, and a cell where that bound is not positive gets +inf. Per cell, t starts
at the largest floating-point generalised eigenvalue over the combinations' midpoints,
plus the margin the enclosures' radii need (``charge / λ_min(B)``), and is certified by
the certified λ_min of the interval matrix ``t[B] − [A_k]`` (outward-rounded, the
joint-coordinate Gershgorin charge of :func:`rctcert.prove.lift.charged`); a t that
fails is raised (:data:`RAISES` times) before the cell gets +inf. This replaces the SX
Cholesky factor ``L⁻¹ M L⁻ᵀ`` of :mod:`rctcert.prove.targets`, whose enclosures over
wide cells made no progress beyond three joints, and the product bound ‖M‖ ‖M_c⁻¹‖ it
left for a nominal controller with a payload (551 against 1.86 attained on ur5).

Where B is not certified ≻ 0 at a cell's combinations (wide cells), the cell gets
``max_v λ_max(A_v)⁺ / floor`` if the spec carries a proven ``floor ≤ λ_min(B(q))`` over
the region (σ_c's search: the product bound ‖M‖/σ_c, per cell), else +inf: without the
floor, ur5's search spent 80 s making every leaf's B positive definite before its bound
was finite. With a floor, such a cell, and one whose certified t the difference bound
can beat (:data:`DIFFERENCE`), also gets ``1 + max_v λ_max(A_v − B_v)⁺ / floor``
(:func:`_difference_bound`), the smaller kept: A − B is only the payload's term for a
nominal controller.

Joints that some member does not reach affinely through its features enter as the
interval hull of their features, for every member alike. Units: 1 (a ratio of inertias).
"""

from __future__ import annotations

import functools
import hashlib
import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
import scipy.linalg

from rctcert.prove import intervals as iv
from rctcert.prove.cell import CellBounds
from rctcert.prove.corners import diagonal_charge
from rctcert.prove.eig import certified_psd, lambda_min_lower
from rctcert.prove.family import MatrixSpec
from rctcert.prove.lift import (
    LOWER_ALPHAS,
    UPPER_ALPHAS,
    LiftBounder,
    charged,
    lift_function,
)
from rctcert.prove.model import MassModel
from rctcert.prove.symmetry import Symmetry, pencil_symmetries

TOP = 8
"""Combinations per cell whose generalised eigenvalue is computed exactly at first."""
RAISES = (1.0, 4.0, 16.0, 64.0)
"""Multiples of the estimated margin tried for t, the first one certified kept."""
MARGIN = 3.0
"""Safety factor on the first-order margin estimate of the first t tried. With 1.5, 155 of
256 ur5 cells (0.1 and 0.2 rad) failed their first t and were certified twice; 3 halves
the time per cell (with :data:`TOP`) for 0.07 % of bound at 0.2 rad
(``benchmarks/bench_pencil.py``)."""
DIFFERENCE = True
"""Whether loose cells also get :func:`_difference_bound` (where the spec has a floor).
Only where it can win: a cell whose t is at most ``1 + λ_max(A − B)⁺/floor`` at its
centre (a value the bound cannot go below) keeps its t, so a small floor costs nothing
(ur5's σ_c, 0.015, against its payload's term) and a large one pays off (panda with
armature, 0.1). κ_relax's search alone, 120 s (``bench_prove.py panda_armature --only
relax_max --floor 0.099995 --budget 120 --workers 2``): 64.0 against 97.9 without; 32
cells of 0.5 rad: the worst 24.5 against 87.4. False: off, for benchmarks."""
EIGENBASIS_ALPHAS = (1.0,)
"""Exponents of the eigenbasis weights ``|λ_i|^{-α}``: α = 1 charges the near-singular
direction almost only its own radius."""


@dataclass(frozen=True)
class PencilSpec:
    """A generalised eigenvalue problem ``sup λ_max(B⁻¹ A_k)`` over members k, picklable.

    Attributes:
        name: What it is, for messages.
        denominator: CasADi SX function q (n) → B(q) (n×n, symmetric positive definite
            on the region: the controller's M_c).
        numerators: Per member, q → A_k(q) (n×n, symmetric).
        revolute: Per joint, revolute.
        floor: A proven lower bound of λ_min(B(q)) over the whole region (0: none), from
            another search (σ_c's): every cell then also has the bound
            ``max λ_max(A)⁺ / floor``, finite from the first cell on.

    """

    name: str
    denominator: ca.Function
    numerators: tuple[ca.Function, ...]
    revolute: tuple[bool, ...]
    floor: float = 0.0

    @classmethod
    def of(cls, name: str, q: ca.SX, denominator: ca.SX, numerators: Sequence[ca.SX],
           revolute: Sequence[bool]) -> PencilSpec:
        """The spec of SX expressions of the symbol ``q``."""
        if not numerators:
            raise ValueError("a pencil needs at least one numerator")
        tag = "_".join(re.findall(r"[A-Za-z0-9]+", name))
        return cls(name, ca.Function(f"rct_{tag}_den", [q], [denominator]),
                   tuple(ca.Function(f"rct_{tag}_{k}", [q], [a])
                         for k, a in enumerate(numerators)),
                   tuple(bool(r) for r in revolute))

    def fingerprint(self) -> bytes:
        """Everything the bound depends on, as bytes (for the proof's digest)."""
        h = hashlib.sha256()
        h.update(f"{self.name}|pencil|{self.revolute!r}|{self.floor!r}".encode())
        for f in (self.denominator, *self.numerators):
            h.update(f.serialize().encode())
        return h.digest()

    def models(self) -> list[MassModel]:
        """B, then each A_k, as :class:`MassModel` s (fresh symbols)."""
        return [MatrixSpec(self.name, f, self.revolute).model()
                for f in (self.denominator, *self.numerators)]


def liftable(spec: PencilSpec) -> bool:
    """Whether every member lifts (the only form :class:`PencilFamily` bounds)."""
    return all(lift_function(m.function()) is not None for m in spec.models())


class PencilFamily:
    """Per-cell upper bounds of ``max_k λ_max(B⁻¹ A_k)`` (module docstring).

    The interface of :class:`~rctcert.prove.family.Family` that the branch and bound, the
    re-check and the evaluators use, for a search of a sup.

    Args:
        spec: What to bound; every member's graph must lift (:func:`liftable`).

    """

    probe = True
    """The shares (the spread of the combinations' t along each joint's options) measure
    how t varies, not how loose the bound is: on ur5's worst leaves at 60 s they named q6
    (children's worse bound 3.77) where halving q2, as wide, gave 1.62 (the centre 1.52).
    With probing (:data:`rctcert.prove.bnb.PROBE`) ur5's κ_relax search alone reaches
    50 % at 60 s instead of 127 %."""

    def __init__(self, spec: PencilSpec):
        self.spec = spec
        self.specs = (spec,)
        models = spec.models()
        self.n = models[0].n
        self.revolute = spec.revolute
        self.active = tuple(sorted(set().union(*(m.active for m in models))))
        if not self.active:
            raise ValueError("no member depends on any joint: nothing to search")
        lifts = [lift_function(m.function()) for m in models]
        if any(lf is None for lf in lifts):
            raise ValueError(f"{spec.name}: a member's graph is not multi-affine in the "
                             "trigonometric features; the pencil bound needs it")
        # A joint gets vertices only where every member is affine in its block.
        vertex = tuple(self.revolute[j] and all(lf.lifted[j] or j not in m.active
                                                for lf, m in zip(lifts, models, strict=True)
                                                if lf is not None)
                       for j in self.active)
        self._bounders = [LiftBounder(lf, self.active, self.revolute, vertex=vertex)
                          for lf in lifts if lf is not None]
        self._fns = [m.function() for m in models]
        self.half_turn = tuple(all(lf.half_turn[j] for lf in lifts if lf is not None)
                               for j in range(self.n))

    def __getstate__(self) -> dict[str, Any]:
        return {"spec": self.spec}

    @functools.cached_property
    def symmetries(self) -> tuple[Symmetry, ...]:
        """Maps of B and of every A_k with one S, priced through the floor of λ_min(B).

        See :func:`~rctcert.prove.symmetry.pencil_symmetries`; none without a floor.
        """
        return pencil_symmetries(self.spec.denominator, self.spec.numerators, self.revolute,
                                 self.spec.floor)

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__init__(state["spec"])  # type: ignore[misc]

    def __call__(self, centre: np.ndarray, radius: np.ndarray, *, lower: bool = True,
                 upper: bool = True) -> CellBounds:
        """Bounds over the cells ``centre ± radius`` (N, d); only the sup side is bounded."""
        centre, radius = np.atleast_2d(centre), np.atleast_2d(radius)
        size = centre.shape[0]
        first = self._bounders[0]
        opts = first.options(centre, radius)
        at_centre = self._centre(centre)
        with np.errstate(invalid="ignore", over="ignore"):  # inf − inf in the shares
            den = first.matrices(opts, centre, radius)
            b_mid, b_rad = iv.mid_rad(*den)
            finite = np.isfinite(den[0]).all(axis=(-1, -2)) & np.isfinite(den[1]).all(
                axis=(-1, -2))
            b_mid, b_rad = np.nan_to_num(b_mid), np.nan_to_num(b_rad)
            # B ≻ 0 on the cell, certified at the same combinations (concave λ_min).
            b_ok = finite & charged_psd(b_mid, b_rad, LOWER_ALPHAS, strict=True)
            pd = b_ok.all(axis=1)
            bound = np.full(size, np.inf)  # where B is not certified positive definite
            split = np.zeros(radius.shape)
            rows, other = np.flatnonzero(pd), np.flatnonzero(~pd)
            if other.size:  # there: split for B's λ_min
                b_low = charged(b_mid[other], b_rad[other], 1.0, LOWER_ALPHAS)
                split[other] = first.shares([b_low], _rows(opts, other), radius[other])
                if self.spec.floor > 0:  # λ_min(B(q)) ≥ floor on the region: the ratios
                    sub = _rows(opts, other)
                    floor = np.full((other.size, 1), self.spec.floor)
                    d_other = (den[0][other], den[1][other])
                    bound[other] = np.max([
                        np.minimum(_ratio_bound(num, floor),
                                   _difference_bound(d_other, num, self.spec.floor)
                                   if DIFFERENCE else np.inf)
                        for num in (b.matrices(sub, centre[other], radius[other])
                                    for b in self._bounders[1:])], axis=0)
            if rows.size:
                sub = _rows(opts, rows)
                c, r = centre[rows], radius[rows]
                d_sub = (den[0][rows], den[1][rows])
                worst, values = np.full(rows.size, -np.inf), []
                for k, bounder in enumerate(self._bounders[1:]):
                    num = bounder.matrices(sub, c, r)
                    t_cell, per = _certified_t(d_sub, num)
                    lost = np.flatnonzero(np.isinf(t_cell))  # no t certified: the ratio
                    if lost.size:
                        low = charged(b_mid[rows[lost]], b_rad[rows[lost]], 1.0, LOWER_ALPHAS)
                        low = np.maximum(low, self.spec.floor)
                        t_cell[lost] = _ratio_bound((num[0][lost], num[1][lost]), low)
                    loose = (np.flatnonzero(t_cell > self._difference_at(k, centre[rows]))
                             if DIFFERENCE and self.spec.floor > 0 else np.zeros(0, int))
                    if loose.size:  # both are sound: the smaller
                        t_cell[loose] = np.minimum(t_cell[loose], _difference_bound(
                            (d_sub[0][loose], d_sub[1][loose]),
                            (num[0][loose], num[1][loose]), self.spec.floor))
                    worst = np.maximum(worst, t_cell)
                    values.append(-per)
                bound[rows] = worst
                split[rows] = first.shares(values, sub, r)
        lam_max = bound if upper else np.full(size, np.inf)
        return CellBounds(lam_min=np.full(size, -np.inf), lam_max=lam_max,
                          centre_min=np.full(size, -np.inf), centre_max=at_centre,
                          rho=np.full(size, np.inf), split=split)

    def _difference_at(self, k: int, centre: np.ndarray) -> np.ndarray:
        """``1 + λ_max(A_k − B)⁺/floor`` at each centre, in floating point.

        No cell's :func:`_difference_bound` is below it (the centre is in the cell).
        """
        diff = self._bounders[k + 1].at(centre) - self._bounders[0].at(centre)
        high = np.linalg.eigvalsh(0.5 * (diff + np.swapaxes(diff, -1, -2)))[:, -1]
        return 1.0 + np.maximum(high, 0.0) / self.spec.floor

    def _centre(self, centre: np.ndarray) -> np.ndarray:
        """max_k λ_max(B⁻¹A_k) at each centre, floating point (a value at a real point)."""
        pts = [b.at(centre) for b in self._bounders]
        out = np.full(len(centre), -np.inf)
        w, v = np.linalg.eigh(0.5 * (pts[0] + np.swapaxes(pts[0], -1, -2)))
        scale = v / np.sqrt(np.maximum(w, 1e-300))[..., None, :]
        for a in pts[1:]:
            k = np.swapaxes(scale, -1, -2) @ a @ scale
            out = np.maximum(out, np.linalg.eigvalsh(0.5 * (k + np.swapaxes(k, -1, -2)))[:, -1])
        return np.where(w[:, 0] > 0, out, -np.inf)

    def eigenvalues(self, q: np.ndarray) -> tuple[float, float]:
        """(min_k λ_min, max_k λ_max) of B⁻¹A_k at q (n), floating point."""
        b = np.asarray(self._fns[0](q).full())
        lo, hi = np.inf, -np.inf
        for fn in self._fns[1:]:
            ev = scipy.linalg.eigh(np.asarray(fn(q).full()), b, eigvals_only=True)
            lo, hi = min(lo, float(ev[0])), max(hi, float(ev[-1]))
        return lo, hi


def _rows(options: list[tuple[iv.Pair, np.ndarray]], rows: np.ndarray
          ) -> list[tuple[iv.Pair, np.ndarray]]:
    """The joints' feature options of the cells ``rows`` only."""
    return [((lo[rows], hi[rows]), hull[rows]) for (lo, hi), hull in options]


def _ratio_bound(num: iv.Pair, b_low: np.ndarray) -> np.ndarray:
    """``max_v λ_max(A_v)⁺ / min b_low`` per cell, rounded up.

    ``xᵀAx / xᵀBx ≤ λ_max(A)⁺ / λ_min(B)`` where B ≻ 0, with λ_max convex in each
    feature block (its max over the cell is at a vertex combination); ``b_low`` (N, ·) > 0
    lower bounds of λ_min(B) on the cell (at its combinations, or the region's floor). A
    sound bound where the pencil's t was not certified, and a loose one.
    """
    high = _lambda_max_upper(num)
    return np.asarray(iv.up(np.maximum(high, 0.0) / b_low.min(axis=1)))


def _lambda_max_upper(mats: iv.Pair) -> np.ndarray:
    """Per cell, a certified upper bound of max_v λ_max over its combinations.

    ``mats``: interval matrices (N, C, n, n); +inf for a cell with a combination that is
    not finite.
    """
    mid, rad = iv.mid_rad(*mats)
    ok = np.asarray(np.isfinite(mats[0]).all(axis=(-1, -2))
                    & np.isfinite(mats[1]).all(axis=(-1, -2)))
    high = -charged(np.where(ok[..., None, None], mid, 0.0),
                    np.where(ok[..., None, None], rad, 0.0), -1.0, UPPER_ALPHAS)
    return np.where(ok, high, np.inf).max(axis=1)


def _difference_bound(den: iv.Pair, num: iv.Pair, floor: float) -> np.ndarray:
    """``1 + max_v λ_max(A_v − B_v)⁺ / floor`` per cell, rounded up.

    ``B⁻¹A`` is similar to ``I + B^-½ (A − B) B^-½``, so ``λ_max(B⁻¹A) ≤ 1 + λ_max(A −
    B)⁺ / λ_min(B)``; A − B is multi-affine in the features like A and B, so its λ_max
    (convex in each block) is at most its largest at the cell's combinations, and
    ``λ_min(B(q)) ≥ floor`` at every real q of the region (σ_c's proven bound). Where A is
    B plus a small term (κ_relax with a nominal controller: A − B = m⁺ M_p, the payload)
    this is far below :func:`_ratio_bound`'s ``λ_max(A)/floor``: on panda with armature,
    whose σ_c floor is the drives' 0.1 kg·m², about 1 + m⁺ ‖J_p‖²/0.1 on every cell, where
    the certified t of a wide cell is spoilt by the vertex matrices of B far off the arcs.
    """
    high = _lambda_max_upper(iv.sub(num[0], num[1], den[0], den[1]))
    return np.asarray(iv.up(1.0 + iv.up(np.maximum(high, 0.0) / floor)))


def _certified_t(den: iv.Pair, num: iv.Pair) -> tuple[np.ndarray, np.ndarray]:
    """Per cell the smallest tried t with ``t[B] − [A] ⪰ 0`` certified at every combination.

    ``den``, ``num``: interval matrices (N, C, n, n), B certified ≻ 0 at every one.
    The first t tried is ``max_v (t_v + MARGIN·m_v)``: t_v the floating-point generalised
    eigenvalue at combination v's midpoints, y_v its eigenvector (yᵀB y = 1) and
    ``m_v = |y|ᵀ(t_v rad B + rad A)|y|``, the first-order growth of t_v over the
    enclosures. t_v is computed exactly only at the :data:`TOP` combinations with the
    largest Rayleigh quotient under the cell's mean eigenvector, elsewhere estimated by
    that quotient (a lower estimate); a cell whose first t fails is redone with every t_v
    exact and :data:`RAISES`. Only the certification decides what is proven. Returns t
    (N,; +inf where none was certified) and t_v (N, C), for the splitting heuristic.
    """
    n = den[0].shape[-1]
    ok = np.asarray(np.isfinite(num[0]).all(axis=(-1, -2))
                    & np.isfinite(num[1]).all(axis=(-1, -2)))
    b_mid, b_rad = iv.mid_rad(*den)
    a_mid, a_rad = iv.mid_rad(*num)
    safe = ok[..., None, None]
    b_mid = np.where(safe, b_mid, np.eye(n))
    a_mid, a_rad, b_rad = (np.where(safe, x, 0.0) for x in (a_mid, a_rad, b_rad))
    cells_ok = ok.all(axis=1)
    est, grow = _estimates(b_mid, b_rad, a_mid, a_rad, top=TOP)
    t_out = _try_t(est, grow, ok, den, num, np.flatnonzero(cells_ok), RAISES[:1])
    redo = np.flatnonzero(cells_ok & np.isinf(t_out))
    if redo.size:
        e, g = _estimates(b_mid[redo], b_rad[redo], a_mid[redo], a_rad[redo], top=None)
        est[redo], grow[redo] = e, g
        sub = (den[0][redo], den[1][redo]), (num[0][redo], num[1][redo])
        t_out[redo] = _try_t(e, g, ok[redo], *sub, np.arange(redo.size), RAISES)
    return t_out, np.where(ok, est, np.inf)


def _estimates(b_mid: np.ndarray, b_rad: np.ndarray, a_mid: np.ndarray, a_rad: np.ndarray,
               *, top: int | None) -> tuple[np.ndarray, np.ndarray]:
    """Floating-point t_v and m_v (N, C) of :func:`_certified_t`; exact at ``top`` only."""
    size, c_n, n = b_mid.shape[0], b_mid.shape[1], b_mid.shape[-1]

    def exact(b: np.ndarray, a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        w, v = np.linalg.eigh(b)
        scale = v / np.sqrt(np.maximum(w, 1e-300))[..., None, :]  # Sᵀ B S = I
        k = np.swapaxes(scale, -1, -2) @ a @ scale
        kw, kv = np.linalg.eigh(0.5 * (k + np.swapaxes(k, -1, -2)))
        return kw[..., -1], np.einsum("...ij,...j->...i", scale, kv[..., -1])

    if top is None or top >= c_n:
        est, y = exact(b_mid, a_mid)
    else:  # the cell's mean pencil's eigenvector, its Rayleigh quotient at every v
        _, y_c = exact(b_mid.mean(axis=1), a_mid.mean(axis=1))
        y = np.broadcast_to(y_c[:, None, :], (size, c_n, n)).copy()
        num = np.einsum("ni,ncij,nj->nc", y_c, a_mid, y_c)
        den = np.einsum("ni,ncij,nj->nc", y_c, b_mid, y_c)
        est = num / np.maximum(den, 1e-300)
        pick = np.argpartition(-est, top - 1, axis=1)[:, :top]  # (N, top)
        rows = np.arange(size)[:, None]
        e, yy = exact(b_mid[rows, pick], a_mid[rows, pick])
        est[rows, pick], y[rows, pick] = e, yy
    ay = np.abs(y)
    scale_b = np.einsum("nci,ncij,ncj->nc", y, b_mid, y)  # 1 where y is exact
    grow = np.einsum("nci,ncij,ncj->nc", ay, np.abs(est)[..., None, None] * b_rad + a_rad, ay)
    return est, grow / np.maximum(scale_b, 1e-300)


def _try_t(est: np.ndarray, grow: np.ndarray, ok: np.ndarray, den: iv.Pair, num: iv.Pair,
           todo: np.ndarray, factors: tuple[float, ...]) -> np.ndarray:
    """T per cell (inf where none certified) over ``todo``, trying ``t0 + factor·margin``."""
    size = est.shape[0]
    per = np.where(ok, est, np.inf)
    cells_ok = ok.all(axis=1)
    t0 = np.where(cells_ok, per.max(axis=1), np.inf)
    margin = np.where(cells_ok, (np.where(ok, est + MARGIN * grow, np.inf)).max(axis=1) - t0,
                      np.inf)
    margin = np.maximum(margin, 0.0) + 1e-12 * np.abs(np.where(cells_ok, t0, 0.0)) + 1e-300
    t_out = np.full(size, np.inf)
    for factor in factors:
        if not todo.size:
            break
        t = np.maximum(iv.up(t0[todo] + factor * margin[todo]), 0.0)  # a larger t is valid
        tt = t[:, None, None, None]
        # t ≥ 0: t[B] − [A] ⊆ [t B_lo − A_hi, t B_hi − A_lo], each operation rounded outward
        f_lo = iv.down(iv.down(tt * den[0][todo]) - num[1][todo])
        f_hi = iv.up(iv.up(tt * den[1][todo]) - num[0][todo])
        good = _positive(f_lo, f_hi)
        t_out[todo[good]] = t[good]
        todo = todo[~good]
    return t_out


def _positive(f_lo: np.ndarray, f_hi: np.ndarray) -> np.ndarray:
    """Per cell (m,): every symmetric matrix in the (m, C) interval matrices is ⪰ 0.

    First the joint-coordinate charge (:func:`~rctcert.prove.lift.charged`); where it
    fails, the same in the eigenbasis V of the midpoint (a near-singular direction is
    then charged its own radius, ``|V|ᵀ rad |V|``, instead of its joints' row sums):
    ``VᵀFV ⪰ 0`` with V certified invertible (λ_min(VᵀV) > 0) gives ``F ⪰ 0``.
    """
    mid, rad = iv.mid_rad(f_lo, f_hi)
    good = charged_psd(mid, rad, LOWER_ALPHAS)  # (m, C)
    redo = np.argwhere(~good)
    if len(redo):
        rows, cols = redo[:, 0], redo[:, 1]
        good[rows, cols] = _positive_eigenbasis(mid[rows, cols], rad[rows, cols])
    return np.asarray(good.all(axis=1))


def _positive_eigenbasis(mid: np.ndarray, rad: np.ndarray) -> np.ndarray:
    """(K,) whether every matrix in ``mid ± rad`` (K, n, n) is ⪰ 0, via VᵀFV (above)."""
    _, vecs = np.linalg.eigh(mid)
    vt = np.swapaxes(vecs, -1, -2)
    m_lo, m_hi = iv.matmul(*iv.matmul(vt, vt, mid, mid), vecs, vecs)
    av = np.abs(vecs)
    avt = np.swapaxes(av, -1, -2)
    _, q = iv.matmul(*iv.matmul(avt, avt, rad, rad), av, av)
    lo, hi = iv.down(m_lo - q), iv.up(m_hi + q)
    lo, hi = np.maximum(lo, np.swapaxes(lo, -1, -2)), np.minimum(hi, np.swapaxes(hi, -1, -2))
    r_mid, r_rad = iv.mid_rad(lo, hi)
    gram_min = lambda_min_lower(*iv.matmul(vt, vt, vecs, vecs))
    return charged_psd(r_mid, r_rad, EIGENBASIS_ALPHAS) & (gram_min > 0)


def charged_psd(mid: np.ndarray, rad: np.ndarray, alphas: tuple[float, ...], *,
                strict: bool = False) -> np.ndarray:
    """Whether every symmetric matrix in ``mid ± rad`` (..., n, n) is certified ⪰ 0 (≻ 0).

    :func:`~rctcert.prove.lift.charged`'s bound ``mid − D ⪯ A`` (scaled diagonal
    dominance, weights ``|mid_ii|^{-α}``), tested by :func:`certified_psd` instead of
    bounding its λ_min: one Cholesky per α, no eigenvalues.
    """
    n = mid.shape[-1]
    ii = np.arange(n)
    flat_mid, flat_rad = mid.reshape(-1, n, n), rad.reshape(-1, n, n)
    diag = np.maximum(np.abs(flat_mid[:, ii, ii]), 1e-300)
    good = np.zeros(flat_mid.shape[0], dtype=bool)
    for alpha in alphas:
        todo = np.flatnonzero(~good)
        if not todo.size:
            break
        w = diag[todo] ** -alpha
        b = flat_mid[todo].copy()
        b[:, ii, ii] = iv.down(b[:, ii, ii] - diagonal_charge(flat_rad[todo], w))
        good[todo] = certified_psd(b, strict=strict)
    return good.reshape(mid.shape[:-2])


__all__ = ["PencilFamily", "PencilSpec", "liftable"]
