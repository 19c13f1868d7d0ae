"""‖w‖'s torque sums, ΔC norms and energy metric over a q-cell by trigonometric lifting.

The per-configuration function W(q) of :mod:`rctcert.prove.wbound` is built from

* the torque sum ``S(q) = max_a Σ_m w_m ‖M_m(q) a‖ + Σ_m w_m ‖g_m(q)‖`` (the ΔM and Δg
  triangle bounds; a the q̈_d box's vertices), and its twin ``S_T(q)`` with every
  vector measured through a fixed float matrix T (the energy form's ``‖T·‖``);
* ``D(q) = max_v Σ_m w_m ‖C_m(q, v)‖₂`` (the ΔC triangle bound over the velocity
  vertices v), and ``D_T`` with ``‖T C_m‖₂``;
* ``μ(q) = λ_min(T P(q) Tᵀ)``, P the all-lower parameter vertex's inertia.

Every M_m, g_m, P and ∂M_m/∂q (of which C_m is linear) is a body-frame CRBA / RNEA graph
or its derivative, multi-affine in the per-joint features ``u_j = (cos q_j, sin q_j,
cos 2q_j, sin 2q_j)`` (:mod:`rctcert.prove.lift`; the derivative of an affine function
of u_j is affine in u_j). So for fixed features of the other joints, ``‖M_m(u) a‖``,
``‖T g_m(u)‖`` and ``‖C_m(u, v)‖`` are convex in u_j (a norm of an affine function), and
so are their weighted sums, the max over a or v, and ``S + ‖q̇_d‖ D``; ``μ(u)`` is concave
in u_j (λ_min of an affine matrix function). Over a product of polytopes that contain
the joints' arcs, the sup of a function convex in each block alone is at a vertex
combination (and the inf of a concave one), hence on a cell

    sup S ≤ max_c S̄(c),   sup (S + ‖q̇_d‖D) ≤ max_c (S̄ + ‖q̇_d‖D̄)(c),   inf μ ≥ min_c μ̲(c)

over the vertex combinations c, the bars evaluated on the combinations' interval
enclosures: no Taylor remainder, and no interval hull of P or of ∂M. Each member is
evaluated at the combinations of its own joints only (a body's term reaches the joints up
to it). On ur5's 0.2 rad cells (floor 0.0125 kg·m²) this brings the W bound from 8.4× to
1.27× the best of 32 random points (median; 1.73× with ΔC's mean-value form), at about 60
ms a cell instead of 10 (ΔC's norms are most of it; 92 ms before ΔC went through T as
below); on 0.1 rad cells from 3.4× to 1.11×. The arc polytopes and their verification
are :mod:`rctcert.prove.lift`'s.

Rounding: the enclosures come from the outward-rounded interval VM; a float matrix times
an interval ``m ± r`` is ``fl(A m) ± (|A|(r + γ_k|m|))(1 + 2γ_k)`` (γ_k = k u/(1 − k u),
the bound of a k-term dot product's rounding error in any order, with or without FMA;
the factor covers the radius product's own rounding), every sum and root rounded up
(:func:`_up`); spectral norms of point matrices by
:func:`~rctcert.prove.coriolis.gram_norm_upper`. ΔC's matrices through T are formed as
``T C_m(v) = h Σ_k v_k (T T_k)`` with the tensor slices T_k of
:func:`~rctcert.prove.coriolis.combine`: T acts on n matrices, not on one per velocity
vertex (32 on ur5), and the vertices, which share |v|, share one radius.
Units: N·m (S, S_T up to T's scale), kg·m²/s (D), kg·m² (μ, up to T's).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from rctcert.prove import coriolis as co
from rctcert.prove import intervals as iv
from rctcert.prove.eig import U
from rctcert.prove.lift import (
    LOWER_ALPHAS,
    Lift,
    LiftBounder,
    charged,
    depends,
    lift_function,
)
from rctcert.prove.velocity import VelocitySpec

CHUNK_VALUES = 2_000_000
"""Floats per intermediate array (cells × combinations × n × vertices) at most: cells
are bounded in chunks this size or smaller."""
STEPS = 1
"""Power steps of the floating-point lower estimates of ‖A‖₂ that choose which ΔC norms are
certified (ur5, 0.2 rad cells: one step leaves 5 % of the norms to certify, two 3.6 %,
the largest column alone 35 %)."""
_ETA = 2.0 ** -1074


_STEP = 1.0 + 2.0 ** -51  # 1 + 4u, exact


def _up(x: np.ndarray) -> np.ndarray:
    """A float ≥ the exact value of a just-rounded nonnegative ``x`` (cheaper than ulps).

    The exact value is at most fl(x)(1 + u) + η/2 (η the smallest subnormal); fl(x(1 + 4u))
    is at least x(1 + 4u)(1 − u) > x(1 + 2u) for normal x, and 2η covers the subnormal
    range. Only for nonnegative quantities (norms, radii, sums of them).
    """
    out = np.multiply(x, _STEP)
    out += 2.0 * _ETA
    return out


def _gamma(k: int) -> float:
    """A float ≥ γ_k = k u / (1 − k u), with margin."""
    return 1.01 * k * U / (1.0 - k * U)


def _radius_product(x: np.ndarray, a: np.ndarray, k: int) -> np.ndarray:
    """An upper bound of the exact product of nonnegative x and a (matmul of k terms)."""
    return _up(_up(x @ a) * (1.0 + 2.0 * _gamma(k)) + k * _ETA)


def times_float(mid: np.ndarray, rad: np.ndarray, a: np.ndarray) -> iv.Pair:
    """``[X] a`` for an interval matrix ``mid ± rad`` (…, n, k) and a float a (…, k, p).

    Returns ``(mid', rad')`` with ``[X] a ⊆ mid' ± rad'`` (module docstring).
    """
    k = mid.shape[-1]
    inner = _up(rad + _up(_gamma(k) * np.abs(mid)))
    return mid @ a, _radius_product(inner, np.abs(a), k)


def float_times(a: np.ndarray, mid: np.ndarray, rad: np.ndarray) -> iv.Pair:
    """``a [X]`` for a float a (…, m, k) and an interval ``mid ± rad`` (…, k, p)."""
    k = a.shape[-1]
    inner = _up(rad + _up(_gamma(k) * np.abs(mid)))
    return a @ mid, _radius_product(np.abs(a), inner, k)


def _root_sum_squares_up(z: np.ndarray, axis: int | tuple[int, ...]) -> np.ndarray:
    """A float ≥ ``sqrt(Σ z²)`` over ``axis`` for nonnegative z (every operation rounded up)."""
    k = int(np.prod([z.shape[a] for a in np.atleast_1d(axis)]))
    total = _up(np.sum(_up(z * z), axis=axis) * (1.0 + 2.0 * _gamma(k)) + k * _ETA)
    return _up(np.sqrt(total))


def norm_up(mid: np.ndarray, rad: np.ndarray, axis: int) -> np.ndarray:
    """A float ≥ the largest Euclidean norm (along ``axis``) of a vector in ``mid ± rad``."""
    return _root_sum_squares_up(_up(np.abs(mid) + rad), axis)


def _lift(fn: ca.Function) -> Lift | None:
    """:func:`lift_function`, or for a graph of no joint (a constant term) itself on (u, q)."""
    lf = lift_function(fn)
    if lf is not None or depends(fn) or not fn.is_a("SXFunction"):
        return lf
    n = int(fn.nnz_in(0))
    q, u = ca.SX.sym("q", n), ca.SX.sym("u", 4 * n)
    return Lift(ca.Function(fn.name() + "_lifted", [u, q], [fn(q)]), (False,) * n, (False,) * n,
                (True,) * n)


@dataclass(frozen=True)
class Lifted:
    """The lifted bounds over a batch of cells (each (N,); +inf / −inf where unbounded).

    Attributes:
        torque: ≥ sup S; ``torque_t`` ≥ sup S_T.
        coriolis: ≥ sup D (the ΔC triangle sum, max over the velocity vertices; 0 without
            ΔC); ``coriolis_t`` ≥ sup D_T (the same through T).
        total: ≥ sup (S + ‖q̇_d‖ D), by combination (tighter than the sum of the sups);
            ``total_t`` ≥ sup (S_T + ‖q̇_d‖ D_T).
        mu: ≤ inf μ.

    The search splits by the mean-value forms' shares (:class:`~rctcert.prove.wbound.WFamily`):
    the combinations' spreads (of the totals, or of μ alone where μ's bound is poor) made
    ur5's search slower (180 s: 11 128 against 9 410; they split first the joints whose
    arcs are too wide for a polytope).

    """

    torque: np.ndarray
    torque_t: np.ndarray
    coriolis: np.ndarray
    coriolis_t: np.ndarray
    total: np.ndarray
    total_t: np.ndarray
    mu: np.ndarray


@dataclass
class _Member:
    """One graph at its own joints' vertex combinations."""

    bounder: LiftBounder
    cols: np.ndarray  # its joints' columns among the cells'
    index: np.ndarray  # per combination of all joints, the combination of its joints
    weight: float
    counts: tuple[int, ...]  # the options per joint, of all joints (C is their product)

    def any_of(self, flags: np.ndarray) -> np.ndarray:
        """Booleans (N, C, …) at all combinations → (N, C_m, …) at this member's own.

        Each of its combinations is true where one of the combinations of all joints
        that ``index`` maps to it is: the combinations are in C order over the joints, so
        that is ``any`` over the axes of the joints that are not its own.
        """
        size, rest = flags.shape[0], flags.shape[2:]
        own = set(self.cols.tolist())
        others = tuple(1 + a for a in range(len(self.counts)) if a not in own)
        if not others:
            return flags
        grid = flags.reshape(size, *self.counts, *rest)
        return grid.any(axis=others).reshape(size, -1, *rest)


class LiftedTerms:
    """Per-cell bounds of S, S_T, D, D_T and μ (module docstring) at vertex combinations.

    Every member is evaluated at the combinations of its own joints only (a body's term
    reaches the joints up to it), then the sums are formed at every combination of all
    joints, where each member's value is that of its joints' sub-combination.

    Args:
        energy: q → P(q) (n×n), the all-lower vertex's inertia.
        accel: Per ΔM term, q → M_m(q) (n×n), and ``accel_weights`` theirs (≥ 0).
        gravity: Per Δg term, q → g_m(q) (n), and ``gravity_weights``.
        vertices: The q̈_d vertices (n, P) the torque sum maximises over.
        active: The joints of the cells' columns; ``revolute``: per joint.
        dc: The ΔC triangle's spec (its terms q → M_m, weights, velocity vertices), or
            None for ΔC = 0.
        qd_dot_norm: A float ≥ ‖q̇_d,max‖ (rad/s), D's factor in the totals.

    Raises:
        ValueError: A graph is not multi-affine in its features (:meth:`build` instead
            returns None).

    """

    def __init__(self, energy: ca.Function, accel: Sequence[ca.Function],
                 accel_weights: Sequence[float], gravity: Sequence[ca.Function],
                 gravity_weights: Sequence[float], vertices: np.ndarray,
                 active: tuple[int, ...], revolute: tuple[bool, ...],
                 dc: VelocitySpec | None = None, qd_dot_norm: float = 0.0):
        n = int(energy.nnz_in(0))
        dc_fns = [m.function() for m in dc.models()] if dc is not None else []
        dc_w = list(dc.weights) if dc is not None else []
        live = [k for k, f in enumerate(dc_fns) if depends(f)]  # a constant M_m: ΔC_m = 0
        fns = [energy, *accel, *gravity, *(_derivatives(dc_fns[k], n) for k in live)]
        lifts = [_lift(f) for f in fns]
        if any(lf is None for lf in lifts):
            raise ValueError("a member of the ‖w‖ bound does not lift")
        deps = [depends(f) for f in fns]
        # A joint gets vertices only where every member that reaches it is affine in it.
        vertex = tuple(revolute[j] and all(lf.lifted[j] or j not in dep
                                           for lf, dep in zip(lifts, deps, strict=True)
                                           if lf is not None)
                       for j in active)
        self.n, self.active = n, tuple(active)
        self._root = LiftBounder(lifts[0], active, revolute, vertex=vertex)  # type: ignore[arg-type]
        ell = self._root.tangents + 1
        counts = [ell if v else 1 for v in vertex]
        self.combinations = int(np.prod(counts))
        combos = np.indices(counts).reshape(len(counts), -1).T  # (C, d), C order

        def member(k: int, weight: float) -> _Member:
            cols = np.array([c for c, j in enumerate(active) if j in deps[k]] or [0])
            lf = lifts[k]
            assert lf is not None
            b = LiftBounder(lf, tuple(active[c] for c in cols), revolute,
                            vertex=tuple(vertex[c] for c in cols))
            index = np.ravel_multi_index(tuple(combos[:, cols].T), [counts[c] for c in cols])
            return _Member(b, cols, np.asarray(index), float(weight), tuple(counts))

        self.energy = member(0, 1.0)
        na, ng = len(accel), len(gravity)
        self.accel = [member(1 + k, w) for k, w in enumerate(accel_weights)]
        self.gravity = [member(1 + na + k, w) for k, w in enumerate(gravity_weights)]
        self.dc = [member(1 + na + ng + i, dc_w[k]) for i, k in enumerate(live)]
        self.kind = dc.kind if dc is not None else co.CORIOLIS
        self.velocities = (np.array(dc.vertices, dtype=float) if dc is not None
                           else np.zeros((1, n)))
        self.vertices = np.asarray(vertices, float)
        self.qd_dot_norm = float(qd_dot_norm)

    @classmethod
    def build(cls, *args: Any, **kwargs: Any) -> LiftedTerms | None:
        """The lifted terms, or None where a member's graph does not lift."""
        try:
            return cls(*args, **kwargs)
        except ValueError:
            return None

    def __call__(self, centre: np.ndarray, radius: np.ndarray, tm: np.ndarray, *,
                 coriolis: bool = True) -> Lifted:
        """The bounds over the cells ``centre ± radius`` (N, d), T ``tm`` (N, n, n).

        ``coriolis`` False leaves ΔC out (D, D_T and the totals +inf): ~6× cheaper on ur5.
        """
        size = centre.shape[0]
        width = max(self.vertices.shape[1], len(self.velocities) * self.n)
        per = max(1, self.combinations * self.n * width)
        chunk = max(1, CHUNK_VALUES // per)
        parts = [self._chunk(centre[i:i + chunk], radius[i:i + chunk], tm[i:i + chunk],
                             coriolis)
                 for i in range(0, size, chunk)]
        return Lifted(*(np.concatenate([getattr(p, f) for p in parts])
                        for f in Lifted.__dataclass_fields__))

    def _values(self, m: _Member, opts: list[tuple[iv.Pair, np.ndarray]], centre: np.ndarray,
                radius: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Member m's enclosures at its combinations: midpoint, radius (N, C_m, k), finite."""
        lo, hi = m.bounder.values([opts[c] for c in m.cols], centre[:, m.cols],
                                  radius[:, m.cols])
        finite = np.asarray(np.isfinite(lo).all(axis=-1) & np.isfinite(hi).all(axis=-1))
        mid, rad = iv.mid_rad(lo, hi)
        keep = finite[..., None]
        return np.where(keep, mid, 0.0), np.where(keep, rad, 0.0), finite

    def _chunk(self, centre: np.ndarray, radius: np.ndarray, tm: np.ndarray,
               coriolis: bool) -> Lifted:
        n, size = self.n, centre.shape[0]
        opts = self._root.options(centre, radius)
        t4 = tm[:, None]  # (N, 1, n, n): the same T at every combination
        c_all = self.combinations
        bad = np.zeros((size, c_all), dtype=bool)
        with np.errstate(invalid="ignore", over="ignore"):
            p_mid, p_rad, ok = self._values(self.energy, opts, centre, radius)
            bad |= ~ok[:, self.energy.index]
            p_mid, p_rad = _square(p_mid, n), _square(p_rad, n)
            y_mid, y_rad = float_times(t4, p_mid, p_rad)
            z_mid, z_rad = times_float(y_mid, y_rad, np.swapaxes(t4, -1, -2))
            # T P Tᵀ is symmetric: centre the enclosure on the symmetric part.
            s_mid = 0.5 * (z_mid + np.swapaxes(z_mid, -1, -2))
            s_rad = _up(_up(np.maximum(z_rad, np.swapaxes(z_rad, -1, -2))
                                + np.abs(z_mid - s_mid)) + np.spacing(np.abs(s_mid)))
            mu_v = charged(s_mid, s_rad, 1.0, LOWER_ALPHAS)[:, self.energy.index]  # (N, C)
            zero = np.zeros((size, c_all))
            acc = np.zeros((size, c_all, self.vertices.shape[1]))
            acc_t = acc.copy()
            for m in self.accel:
                mid, rad, ok = self._values(m, opts, centre, radius)
                bad |= ~ok[:, m.index]
                a_mid, a_rad = times_float(_square(mid, n), _square(rad, n), self.vertices)
                b_mid, b_rad = float_times(t4, a_mid, a_rad)  # (N, C_m, n, P)
                acc = _up(acc + _up(m.weight * norm_up(a_mid, a_rad, -2))[:, m.index])
                acc_t = _up(acc_t + _up(m.weight * norm_up(b_mid, b_rad, -2))[:, m.index])
            grav, grav_t = zero.copy(), zero.copy()
            for m in self.gravity:
                mid, rad, ok = self._values(m, opts, centre, radius)  # (N, C_m, n)
                bad |= ~ok[:, m.index]
                h_mid, h_rad = float_times(t4, mid[..., None], rad[..., None])
                grav = _up(grav + _up(m.weight * norm_up(mid, rad, -1))[:, m.index])
                grav_t = _up(grav_t + _up(m.weight * norm_up(h_mid, h_rad, -2)[..., 0]
                                               )[:, m.index])
            mats, mats_t = [], []
            for m in self.dc if coriolis else []:
                mid, rad, ok = self._values(m, opts, centre, radius)  # (N, C_m, n³)
                bad |= ~ok[:, m.index]
                c_m = mid.shape[1]
                d_mid = np.swapaxes(mid.reshape(size * c_m, n, n, n), -1, -2)  # [k, i, j]
                d_rad = np.swapaxes(rad.reshape(size * c_m, n, n, n), -1, -2)
                t_mid, t_rad = co.combine(d_mid, d_rad, self.kind)  # [i, j, k]
                mats.append(self._at_vertices(t_mid, t_rad, size, c_m))
                # T A(v) = h Σ_k v_k (T T_k): T acts on the n_k matrices T_k, not on the P
                # matrices A(v) (the enclosure of each product as in float_times).
                tk_mid, tk_rad = np.moveaxis(t_mid, -1, -3), np.moveaxis(t_rad, -1, -3)
                tt = np.repeat(tm, c_m, axis=0)[:, None]  # (N·C_m, 1, n, n)
                u_mid, u_rad = float_times(tt, tk_mid, tk_rad)  # (N·C_m, n_k, n, n)
                mats_t.append(self._at_vertices(np.moveaxis(u_mid, -3, -1),
                                                np.moveaxis(u_rad, -3, -1), size, c_m))
            qn = self.qd_dot_norm
            s_v = _up(acc.max(axis=-1) + grav)
            st_v = _up(acc_t.max(axis=-1) + grav_t)
            dcv = self._coriolis_sums(mats, size, s_v)
            dcv_t = self._coriolis_sums(mats_t, size, st_v)
            d_v, dt_v = dcv.max(axis=-1), dcv_t.max(axis=-1)
            if self.dc and not coriolis:  # ΔC ≠ 0 left out: unbounded here
                d_v, dt_v = np.full_like(d_v, np.inf), np.full_like(dt_v, np.inf)
            tot_v = _up(s_v + _up(qn * d_v))
            tott_v = _up(st_v + _up(qn * dt_v))
            sups = [np.where(bad | np.isnan(x), np.inf, x).max(axis=1)
                    for x in (s_v, st_v, d_v, dt_v, tot_v, tott_v)]
            mu_v = np.where(bad | np.isnan(mu_v), -np.inf, mu_v)
        torque, torque_t, cor, cor_t, total, total_t = sups
        return Lifted(torque, torque_t, cor, cor_t, total, total_t, mu_v.min(axis=1))


    def _at_vertices(self, t_mid: np.ndarray, t_rad: np.ndarray, size: int, c_m: int
                     ) -> iv.Pair:
        """A_m(v) at the velocity vertices from its tensor ``t_mid ± t_rad`` [i, j, k].

        By :func:`~rctcert.prove.coriolis.contract`: midpoints (N, C_m, P, n, n), radii
        (N, C_m, 1 or P, n, n).
        """
        n = self.n
        a_mid, a_rad = co.contract(np.ascontiguousarray(t_mid), np.ascontiguousarray(t_rad),
                                   self.velocities, self.kind)
        return (a_mid.reshape(size, c_m, -1, n, n), a_rad.reshape(size, c_m, -1, n, n))

    def _coriolis_sums(self, mats: list[iv.Pair], size: int, offset: np.ndarray
                       ) -> np.ndarray:
        """Upper bounds (N, C, P) of Σ_m w_m ‖A_m‖₂ at every combination and velocity.

        ``mats``: per ΔC member its interval matrices ``mid ± rad``, midpoints
        (N, C_m, P, n, n) and radii (N, C_m, P or 1, n, n) (one for every vertex);
        ``offset`` (N, C): the torque sum the total adds at each combination. Each norm is
        first bounded cheaply, ``‖mid‖_F + ‖rad‖`` (rounded up); the certified spectral
        bound (:func:`~rctcert.prove.coriolis.gram_norm_upper`) is computed only where it
        can matter: at the (combination, velocity) pairs whose total ``offset + ‖q̇_d‖·sum``
        with the cheap sum reaches the cell's largest total with lower estimates of the
        norms (``‖mid x‖/‖x‖`` after :data:`STEPS` power steps, ≤ ‖mid‖₂: floating point, it only
        chooses). A pair left out keeps its cheap sum, a valid bound, whose total is below
        that estimate: the cell's largest total is the same as if every norm were
        certified.
        """
        c_all, p_n = self.combinations, len(self.velocities)
        if not mats:
            return np.zeros((size, c_all, p_n))
        cheap: list[np.ndarray] = []
        cheap_sum, low_sum = np.zeros((size, c_all, p_n)), np.zeros((size, c_all, p_n))
        for m, (mid, rad) in zip(self.dc, mats, strict=True):
            c = _up(_frobenius_up(mid) + _frobenius_up(rad))  # (N, C_m, P)
            lo = _norm_estimate(mid)
            cheap.append(c)
            cheap_sum = _up(cheap_sum + _up(m.weight * c)[:, m.index])
            low_sum = low_sum + m.weight * lo[:, m.index]
        qn = max(self.qd_dot_norm, 1e-300)
        tau = (offset[:, :, None] + qn * low_sum).reshape(size, -1).max(axis=1)
        need = offset[:, :, None] + qn * cheap_sum >= tau[:, None, None]  # (N, C, P)
        total = np.zeros((size, c_all, p_n))
        for m, (mid, rad), c in zip(self.dc, mats, cheap, strict=True):
            sub = m.any_of(need)  # (N, C_m, P)
            tight = c.copy()
            if sub.any():
                t = _up(co.gram_norm_upper(mid[sub])
                    + _frobenius_up(np.broadcast_to(rad, mid.shape)[sub]))
                tight[sub] = np.minimum(c[sub], t)
            total = _up(total + _up(m.weight * tight)[:, m.index])
        return total


def _frobenius_up(a: np.ndarray) -> np.ndarray:
    """A float ≥ ‖A‖_F ≥ ‖A‖₂ of matrices (…, n, k) (a radius: the cheap bound suffices)."""
    return _root_sum_squares_up(np.abs(a), (-1, -2))


def _norm_estimate(a: np.ndarray) -> np.ndarray:
    """‖A x‖/‖x‖ ≤ ‖A‖₂ (floating point), x :data:`STEPS` power steps from A's largest column."""
    cols = np.einsum("...ij,...ij->...j", a, a)
    j = np.argmax(cols, axis=-1)
    x = np.take_along_axis(a, j[..., None, None], axis=-1)[..., 0]  # (…, n) = A e_j
    for _ in range(STEPS):
        x = np.einsum("...ji,...j->...i", a, np.einsum("...ij,...j->...i", a, x))
        x = x / np.maximum(np.abs(x).max(axis=-1, keepdims=True), 1e-300)
    ax = np.einsum("...ij,...j->...i", a, x)
    return np.sqrt(np.einsum("...i,...i->...", ax, ax)
                   / np.maximum(np.einsum("...i,...i->...", x, x), 1e-300))


def _derivatives(fn: ca.Function, n: int) -> ca.Function:
    """Q → (∂M/∂q_k)_k stacked: n blocks of vec(∂M/∂q_k) (column-major), n³ entries."""
    q = ca.SX.sym("q", n)
    m = ca.vec(fn(q))
    blocks = [ca.jacobian(m, q[k]) for k in range(n)]
    return ca.Function(fn.name() + "_d", [q], [ca.vertcat(*blocks)], {"cse": True})


def _square(flat: np.ndarray, n: int) -> np.ndarray:
    """(…, n²) column-major → (…, n, n) matrices."""
    return np.swapaxes(flat.reshape(*flat.shape[:-1], n, n), -1, -2)


__all__ = ["Lifted", "LiftedTerms", "float_times", "norm_up", "times_float"]
