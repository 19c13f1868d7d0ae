"""Enclosures of ∂M/∂q and ∂²M/∂q² of one matrix function over q-cells, outward rounded.

The velocity constants (:mod:`rctcert.prove.velocity`) are linear in the first
derivatives ``D_k = ∂M/∂q_k``. Per batch of cells ``c ± r`` (in the function's active
joints), :class:`TermEnclosure` evaluates, with the interval interpreter on the CRBA
graph's Taylor functions (:meth:`rctcert.prove.model.MassModel.taylor_functions`): D at
the centres (points, outward rounded), D over the cells (the interval hull), ∂_l D over
the cells (the interval Hessian, its two enclosures of ∂²_kl = ∂²_lk intersected) and, on
request, ∂_l D at the centres. Each is a midpoint and a radius, (N, n, n, n) with axis 1
the joint differentiated (all n; zero for joints the function does not depend on).
Units: those of M per rad (or m), and per rad² for ∂_l D.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rctcert.prove import intervals as iv
from rctcert.prove.interpreter import IntervalFunction
from rctcert.prove.model import MassModel, unpack_upper


@dataclass(frozen=True)
class Pieces:
    """Enclosures of one term's D_k over a batch of cells (midpoint, radius each)."""

    at_centre: iv.Pair
    hull: iv.Pair
    slopes: list[iv.Pair]

    def rows(self, idx: np.ndarray) -> Pieces:
        """The pieces of the cells ``idx`` only."""
        def take(p: iv.Pair) -> iv.Pair:
            return p[0][idx], p[1][idx]

        return Pieces(take(self.at_centre), take(self.hull), [take(s) for s in self.slopes])


class TermEnclosure:
    """Enclosures of the D_k of one matrix function over cells in its active joints.

    Args:
        model: The function as a :class:`MassModel` (its graph and active joints).

    """

    def __init__(self, model: MassModel):
        self.model = model
        self.n = model.n
        self.active = np.array(model.active, dtype=int)
        self.d = len(self.active)
        fns = model.taylor_functions()
        self._value_fn = fns["value"]
        self._value = IntervalFunction(fns["value"])
        self._hessian = IntervalFunction(fns["hessian"])

    def _full(self, x: np.ndarray) -> np.ndarray:
        out = np.zeros((x.shape[0], self.n))
        out[:, self.active] = x
        return out

    def _derivs(self, flat: np.ndarray) -> np.ndarray:
        """(N, t·d) column-major ∂M_u/∂q_A → (N, n, n, n), axis 1 the joint (all n)."""
        size, t = flat.shape[0], self.n * (self.n + 1) // 2
        out = np.zeros((size, self.n, self.n, self.n))
        out[:, self.active] = unpack_upper(flat.reshape(size, self.d, t), self.n)
        return out

    def enclose(self, centre: np.ndarray, radius: np.ndarray) -> Pieces:
        """D at the centres, D over the cells, ∂_l D over the cells (active l).

        Each as midpoint and radius, (N, n, n, n); ``centre``, ``radius`` (N, d).
        """
        lo, hi = iv.down(centre - radius), iv.up(centre + radius)
        _, (gc_lo, gc_hi) = self._value.points(self._full(centre))
        _, (gb_lo, gb_hi) = self._value((self._full(lo), self._full(hi)))
        at_c = iv.mid_rad(self._derivs(gc_lo), self._derivs(gc_hi))
        box = iv.mid_rad(self._derivs(gb_lo), self._derivs(gb_hi))
        size, t, d = centre.shape[0], self.n * (self.n + 1) // 2, self.d
        [box_h] = self._hessian((self._full(lo), self._full(hi)))
        return Pieces(at_c, box, self._slopes(*box_h, size, t, d))

    def centre_slopes(self, centre: np.ndarray) -> list[iv.Pair]:
        """∂_l D at the centres (points, outward rounded), per active l."""
        [h] = self._hessian.points(self._full(centre))
        return self._slopes(*h, centre.shape[0], self.n * (self.n + 1) // 2, self.d)

    def _slopes(self, h_lo: np.ndarray, h_hi: np.ndarray, size: int, t: int, d: int
                ) -> list[iv.Pair]:
        """∂_l D (midpoint, radius; (N, n, n, n)) per active l from the Hessian's output."""
        h_lo = h_lo.reshape(size, d, t, d).transpose(0, 2, 3, 1)  # (N, t, k, l)
        h_hi = h_hi.reshape(size, d, t, d).transpose(0, 2, 3, 1)
        h_lo = np.maximum(h_lo, np.swapaxes(h_lo, -1, -2))  # ∂²_kl = ∂²_lk: intersect
        h_hi = np.minimum(h_hi, np.swapaxes(h_hi, -1, -2))
        out = []
        for col in range(d):
            s_lo = np.ascontiguousarray(np.swapaxes(h_lo[..., col], 1, 2)).reshape(size, -1)
            s_hi = np.ascontiguousarray(np.swapaxes(h_hi[..., col], 1, 2)).reshape(size, -1)
            out.append(iv.mid_rad(self._derivs(s_lo), self._derivs(s_hi)))
        return out

    def derivs_at(self, q: np.ndarray) -> np.ndarray:
        """D_k at one configuration q (n), floating point, (1, n, n, n)."""
        grad = np.asarray(self._value_fn(q)[1].full())  # (t, d)
        return self._derivs(grad.T.reshape(1, -1))


__all__ = ["Pieces", "TermEnclosure"]
