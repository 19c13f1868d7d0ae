"""Per-cell bounds of the velocity-dependent constants: sup over q̇ of ‖C_c‖, ‖Ṁ_c‖, ‖ΔC‖.

Each constant is ``F(q) = max_v Σ_m w_m ‖A_m(q, v)‖₂`` over the velocity box's vertices v
(the norms are convex in q̇ and even, so the vertices up to sign are enough, as in the
sampled engine), with A_m linear in the first derivatives of a matrix function ``M_m(q)``
(:mod:`rctcert.prove.coriolis`) and weights w_m ≥ 0: one term of weight 1 for ‖C_c‖ and
‖Ṁ_c‖; for ‖ΔC‖ the triangle inequality over the parameter box, one term per body (weight
the mass-scale radius x) and one for the payload (:func:`rctcert.prove.targets`).

Over a cell ``c ± r`` (in the joints the terms depend on), each ``D_k = ∂M_m/∂q_k`` is
enclosed twice, and each entry of A_m(q, v) lies in the intersection of the two images:

* mean-value form: ``A(q) ∈ A(c) + Σ_l [−r_l, r_l] ∂_l A(ξ)``, with A(c) from M's
  derivatives at the centre (a point, outward rounded) and ``∂_l A`` from the interval
  Hessian of M over the cell (width O(r): this is what lets small cells converge);
* the interval hull of the D_k over the cell (better on large cells).

Then ``‖A‖ ≤ ‖mid‖ + ‖rad‖`` certified (:func:`rctcert.prove.coriolis.norm_upper`), per
vertex, and the weighted sum, rounded up. On small cells the vertices with the largest
bound also get the second-order corner bound of :mod:`rctcert.prove.vcorners` (the
smaller is kept). The enclosures of ∂M come from :mod:`rctcert.prove.derivs`. The value
at the centre (floating point, the best vertex) is a value of F reached at a real point.
Units: kg·m²/s.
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

from rctcert.bounds.vertices import sign_patterns
from rctcert.prove import coriolis as co
from rctcert.prove import intervals as iv
from rctcert.prove.cell import CellBounds
from rctcert.prove.derivs import Pieces, TermEnclosure
from rctcert.prove.family import MatrixSpec
from rctcert.prove.lift import half_turns
from rctcert.prove.model import MassModel
from rctcert.prove.symmetry import Symmetry, velocity_symmetries
from rctcert.prove.vcorners import CORNER_RADIUS, TOP_VERTICES, corner_bound


# eq=False: an array field has no truth value, so specs compare by fingerprint(), not ==.
@dataclass(frozen=True, eq=False)
class VelocitySpec:
    """A velocity-dependent constant as picklable functions: what a search is over.

    Attributes:
        name: What it is, for messages (e.g. ``"C_c nominal"``).
        kind: :data:`~rctcert.prove.coriolis.CORIOLIS`, ``MDOT`` or ``MDOT_DIAGONAL``.
        functions: Per term, a CasADi SX function q (n) → M_m(q) (n×n, symmetric).
        weights: Per term, its weight w_m ≥ 0 (a float; the bound uses it as given).
        vertices: The velocity vertices v (P × n, rad/s or m/s), a read-only array.
        revolute: Per joint, revolute (the terms are 2π-periodic in it: functions of M's
            graph, which depends on q_i through sin and cos of q_i and 2q_i).

    """

    name: str
    kind: str
    functions: tuple[ca.Function, ...]
    weights: tuple[float, ...]
    vertices: np.ndarray
    revolute: tuple[bool, ...]

    def __post_init__(self) -> None:
        # An array, read-only: 2^(n−1) rows (524 288 on 20 joints) were a tuple of tuples,
        # whose construction and repr (the fingerprint) took seconds and gigabytes.
        v = np.array(self.vertices, dtype=float)
        v.setflags(write=False)
        object.__setattr__(self, "vertices", v)

    @classmethod
    def of(cls, name: str, kind: str, q: ca.SX, exprs: Sequence[ca.SX],
           weights: Sequence[float], vertices: np.ndarray, revolute: Sequence[bool]
           ) -> VelocitySpec:
        """The spec of the SX expressions ``exprs`` of the symbol ``q``."""
        if kind not in co.KINDS:
            raise ValueError(f"kind must be one of {co.KINDS}, not {kind!r}")
        if len(exprs) != len(weights) or not exprs or min(weights) < 0:
            raise ValueError("one nonnegative weight per term, at least one term")
        tag = "_".join(re.findall(r"[A-Za-z0-9]+", name))
        fns = tuple(ca.Function(f"rct_{tag}_{k}", [q], [e]) for k, e in enumerate(exprs))
        return cls(name, kind, fns, tuple(float(w) for w in weights),
                   np.asarray(vertices, float), tuple(bool(r) for r in revolute))

    def fingerprint(self) -> bytes:
        """Everything the bound depends on, as bytes (for the proof's digest)."""
        h = hashlib.sha256()
        h.update(f"{self.name}|{self.kind}|{self.weights!r}|{self.vertices.shape!r}|"
                 f"{self.revolute!r}".encode())
        h.update(np.ascontiguousarray(self.vertices, dtype="<f8").tobytes())
        for f in self.functions:
            h.update(f.serialize().encode())
        return h.digest()

    def models(self) -> list[MassModel]:
        """Each term as a :class:`MassModel` (fresh symbol, structural dependencies)."""
        return [MatrixSpec(self.name, f, self.revolute).model() for f in self.functions]


class VelocityFamily:
    """Per-cell upper bounds of ``F(q) = max_v Σ_m w_m ‖A_m(q, v)‖`` (see module docstring).

    Has the interface of :class:`~rctcert.prove.family.Family` that the branch and bound,
    the re-check and the evaluators use (``n``, ``revolute``, ``active``, ``specs``,
    ``__call__``, ``eigenvalues``) for a search of a sup (``upper`` only).

    Args:
        spec: What to bound.

    """

    probe = False
    """The first-order form's shares choose well (:data:`rctcert.prove.bnb.PROBE`): on
    ‖ΔC‖'s worst ur5 leaves they named the best joint or one within 3 % of it."""

    def __init__(self, spec: VelocitySpec):
        self.spec = spec
        self.specs = (spec,)
        self.kind = spec.kind
        self.vertices = np.array(spec.vertices, dtype=float)
        models = spec.models()
        self.n = models[0].n
        # A term that depends on no joint (structurally) has ∂M = 0: A ≡ 0, no share.
        live = [k for k, m in enumerate(models) if m.active]
        self.terms = [TermEnclosure(models[k]) for k in live]
        self.weights = np.array([spec.weights[k] for k in live])
        self.revolute = spec.revolute
        self.active = tuple(sorted(set().union(*(m.model.active for m in self.terms))))
        if not self.active:
            raise ValueError(f"{spec.name}: no term depends on any joint: nothing to search")
        self._cols = [np.array([self.active.index(j) for j in t.active], dtype=int)
                      for t in self.terms]
        self._signs = [sign_patterns(t.d) for t in self.terms]
        # ∂M_m of a π-periodic M_m is π-periodic, and so is F.
        self.half_turn = half_turns(spec.functions, self.n)

    def __getstate__(self) -> dict[str, Any]:
        return {"spec": self.spec}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__init__(state["spec"])  # type: ignore[misc]

    @functools.cached_property
    def symmetries(self) -> tuple[Symmetry, ...]:
        """Maps of q under which F is unchanged, the velocities following.

        See :func:`~rctcert.prove.symmetry.velocity_symmetries`.
        """
        return velocity_symmetries(self.spec.functions, self.spec.weights, self.vertices,
                                   self.revolute, self.kind == co.CORIOLIS)

    def enclosure(self, term: int, centre: np.ndarray, radius: np.ndarray,
                  velocities: np.ndarray | None = None
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """First-order interval enclosure ``[lo, hi]`` of ``A_m(q, v)`` over each cell.

        Args:
            term: Which term m.
            centre: (N, d_m) cell centres in the term's active joints.
            radius: (N, d_m) their half-widths.
            velocities: (P, n) velocities (default: the spec's vertices).

        Returns:
            ``lo, hi`` (N, P, n, n), A at the centres in floating point (N, P, n, n), and
            each joint's share of the mean-value spread (N, d_m), for splitting.

        """
        pieces = self.terms[term].enclose(centre, radius)
        v = self.vertices if velocities is None else np.asarray(velocities, float)
        return self._first_order(pieces, radius, v)

    def _first_order(self, pieces: Pieces, radius: np.ndarray, v: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        kind = self.kind
        a_mid, a_rad = co.apply(*pieces.at_centre, v, kind)
        spread = np.zeros_like(a_mid)
        share = np.zeros(radius.shape)
        for col, (s_mid, s_rad) in enumerate(pieces.slopes):
            part = iv.up(radius[:, col, None, None, None] * co.mag_apply(s_mid, s_rad, v, kind))
            spread = iv.up(spread + part)
            share[:, col] = np.linalg.norm(part.max(axis=1), axis=(-1, -2))
        h_mid, h_rad = co.apply(*pieces.hull, v, kind)
        lo = np.maximum(iv.down(iv.down(a_mid - a_rad) - spread), iv.down(h_mid - h_rad))
        hi = np.minimum(iv.up(iv.up(a_mid + a_rad) + spread), iv.up(h_mid + h_rad))
        return lo, hi, a_mid, share

    def _second_order(self, term: int, pieces: Pieces, centre: np.ndarray,
                      radius: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Corner bound (N, K) at per-cell vertices ``v`` (N, K, n) (:mod:`vcorners`)."""
        kind = self.kind
        return corner_bound(
            co.apply(*pieces.at_centre, v, kind),
            [co.apply(*g, v, kind) for g in self.terms[term].centre_slopes(centre)],
            [co.apply(*s, v, kind) for s in pieces.slopes], radius, self._signs[term],
            symmetric=kind != co.CORIOLIS)

    def __call__(self, centre: np.ndarray, radius: np.ndarray, *, lower: bool = False,
                 upper: bool = True) -> CellBounds:
        """Bounds over the cells ``centre ± radius`` (N, d), d = |active|; sup only.

        Every vertex gets the first-order bound; on cells no wider than
        :data:`CORNER_RADIUS`, the :data:`TOP_VERTICES` with the largest (weighted sum over
        the terms) get the smaller of it and the corner bound.
        """
        if lower:
            raise ValueError("a velocity constant is a sup: no lower bound is computed")
        centre, radius = np.atleast_2d(centre), np.atleast_2d(radius)
        size, d = centre.shape
        total = np.zeros((size, len(self.vertices)))
        value = np.zeros_like(total)
        split = np.zeros((size, d))
        kept = []
        for m, (cols, w) in enumerate(zip(self._cols, self.weights, strict=True)):
            pieces = self.terms[m].enclose(centre[:, cols], radius[:, cols])
            lo, hi, mid, share = self._first_order(pieces, radius[:, cols], self.vertices)
            first = co.norm_upper(lo, hi, symmetric=self.kind != co.CORIOLIS)
            kept.append((pieces, first))
            total = iv.up(total + iv.up(w * first))
            value = value + w * co.float_norms(mid)
            split[:, cols] += w * share
        total = np.where(np.isnan(total), np.inf, total)
        bound = total.max(axis=1)
        near = np.flatnonzero(radius.max(axis=1) <= CORNER_RADIUS)
        if near.size:
            k = min(TOP_VERTICES, total.shape[1])
            top = np.argsort(-total[near], axis=1, kind="stable")[:, :k]  # (N', K)
            best = np.zeros((len(near), k))
            for m, (cols, w) in enumerate(zip(self._cols, self.weights, strict=True)):
                pieces, first = kept[m]
                second = self._second_order(m, pieces.rows(near), centre[near][:, cols],
                                            radius[near][:, cols], self.vertices[top])
                kept_first = np.take_along_axis(first[near], top, 1)
                best = iv.up(best + iv.up(w * np.minimum(kept_first, second)))
            rest = total[near].copy()
            np.put_along_axis(rest, top, -np.inf, axis=1)
            bound[near] = np.maximum(best.max(axis=1), rest.max(axis=1))
        return CellBounds(lam_min=np.full(size, -np.inf), lam_max=bound,
                          centre_min=np.full(size, -np.inf), centre_max=value.max(axis=1),
                          rho=np.full(size, np.inf), split=split)

    def value(self, q: np.ndarray) -> float:
        """F(q) in floating point (a value reached at q, at the best vertex)."""
        total = np.zeros(len(self.vertices))
        for term, w in zip(self.terms, self.weights, strict=True):
            d = term.derivs_at(np.asarray(q, float))
            a, _ = co.apply(d, np.zeros_like(d), self.vertices, self.kind)
            total = total + w * co.float_norms(a)[0]
        return float(total.max())

    def eigenvalues(self, q: np.ndarray) -> tuple[float, float]:
        """``(−inf, F(q))``: the family interface's (inf side, sup side) at q."""
        return -np.inf, self.value(q)


__all__ = ["VelocityFamily", "VelocitySpec"]
