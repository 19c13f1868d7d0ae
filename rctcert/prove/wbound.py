"""Per-cell bounds of ‖w‖: the smallest of three sound forms, every factor on the same q-cell.

w = M(θ)⁻¹ r with r = ΔM q̈_d + ΔC q̇_d + Δg + f + u (theory.md, "Closed loop"). The
search bounds, over the q-box, the true sup of ‖w‖; each cell's bound is the smallest of
three forms that bound it, and the value at a real configuration is
W(q) = min(W_N, W_E, W_S) there:

**Norm inequality** (the form the sampled engine also computes)::

    W_N(q) = ( A(q) + D(q)·‖q̇_d‖_max + B(q) + φ ) / σ(q)

* ``σ(q) = (1 − x) λ_min(P(q))``, P the all-lower parameter vertex's model (M is
  Loewner-monotone in the parameters), so ``1/σ(q) ≥ ‖M(θ)⁻¹‖`` for every admissible θ;
* ``A(q) = max_a Σ_m w_m ‖M_m(q) a‖`` over the q̈_d box's vertices a (up to sign): the
  triangle inequality of ``ΔM = M − M_c`` over the parameter box, one term per body
  (weight x), the payload, and what the controller's model leaves (e.g. M_nom − diag M_nom);
  a sum of seminorms of a is convex, so the vertices give its sup over the box;
* ``D(q)``: the triangle bound of sup‖ΔC‖ over the velocity box
  (:mod:`rctcert.prove.velocity`, the ``dC_max`` search's function);
* ``B(q) = Σ_m w_m ‖g_m(q)‖``: the triangle inequality of ``Δg = g − g_c`` over the
  parameter box (gravity of the body-frame recursion, :func:`rctcert.prove.model.gravity`);
* ``φ = ‖viscous ∘ q̇_max‖ + ‖coulomb‖ + d``, friction and the disturbance bound.

**Energy form** (the half split of :mod:`rctcert.bounds.residual`, in P's energy norm
``‖v‖_P = (vᵀP⁻¹v)^½``): since ``M(θ) ⪰ (1 − x) P``, ``‖M⁻¹r‖ ≤ ‖M^-½‖ ‖M^-½ r‖ ≤
σ^-½ (1 − x)^-½ ‖r‖_P``, so with ``λ = λ_min(P(q))``::

    W_E(q) = λ^-½ ( A_P + min(λ^-½ D, D_P) ‖q̇_d‖_max + B_P + F_P + λ^-½ d ) / (1 − x)

with A_P, B_P the same triangle sums measured in ‖·‖_P, ``D_P = max_v Σ_m w_m
‖P^-½ C_m(q, v)‖₂`` the ΔC triangle with P^-½ inside the norm (any T with TᵀT = P⁻¹ gives
the same value), and ``F_P`` the max of ‖f‖_P over the friction box's vertices
(|f_i| ≤ viscous_i q̇_max,i + coulomb_i). It keeps the light
wrist's M⁻¹ with the small torques it meets; 4x below W_N on planar_2link.

**Split form** (the Neumann split of :mod:`rctcert.bounds.residual` around a reference
fixed on the cell): for any ``R = L Lᵀ ≻ 0``, ``M⁻¹ = R⁻¹ − M⁻¹(M − R)R⁻¹`` exactly, and
``M⁻¹(M − R)R⁻¹ = L⁻ᵀ (I + Ẽ)⁻¹Ẽ L⁻¹`` with the eigenvalues of ``I + Ẽ = L⁻¹ M L⁻ᵀ`` in
``[λ_lo, λ_hi]``, so ``‖w‖ ≤ ‖R⁻¹ r‖ + η ‖L⁻ᵀ‖ ‖L⁻¹ r‖``, ``η = max |1 − 1/λ|`` over
that range. On a cell, ``L⁻¹ = T/√s`` with the energy form's T: since ``(1 − x) P ⪯ M(θ)
⪯ (1 + x) U`` (U the all-upper vertex, ``WSpec.upper``), ``λ ∈ [(1 − x) μ, (1 + x) ν]/s``
with ``ν ≥ λmax(T U(q) Tᵀ)`` certified over the cell, s their harmonic mean, and::

    W_S ≤ ( sup‖TᵀT r‖ + η ‖T‖ sup‖T r‖ ) / s

``sup‖T r‖`` is the energy form's numerator; ``sup‖TᵀT r‖`` the same triangle sums with
``Tᵀ(T y)`` (two float-by-interval products), or ``‖T‖ sup‖T r‖``, the smaller. It keeps
M⁻¹ and r together where the energy form pairs ‖M^-½‖ with ‖M^-½ r‖: 0.63–0.77 of the
other two forms at ur5's configurations, 0.69–0.85 on panda_armature. Its cells bound the
true ‖w‖, not a fixed function of q (R is the cell's), which is why its symmetries are
proven for the true ‖w‖ (:func:`w_symmetries`).

**Over a cell** ``c ± r``: every vector ``y(q)`` (the columns ``M_m(q) a``, ``g_m(q)``, and
vec P) is enclosed by the mean-value form ``y(c) + Σ_k [−r_k, r_k] ∂_k y(ξ)`` (``∂_k y``
by interval evaluation of the graph's Jacobian over the cell) ∩ the interval hull, and
``‖y‖ ≤ √(Σ_i |y_i|²)`` with magnitudes, rounded up. σ's lower bound on the cell is the M
family's (:class:`~rctcert.prove.cell.CellBounder`, Taylor model with exact corners),
D's the velocity family's. For W_E a float matrix T per cell (T P(c) Tᵀ ≈ I, from the
centre's eigendecomposition) and a certified ``μ ≤ λ_min(T P(q) Tᵀ)`` over the cell give
``P(q)⁻¹ ⪯ TᵀT/μ``, so ``‖v‖_P ≤ ‖T v‖/√μ`` and ``λ^-½ ≤ ‖T‖₂/√μ``, and with σ_cell ≤ (1 − x)λ::

    W_E ≤ ( ΣA‖T·‖ + min(‖T‖ D, D_T) ‖q̇_d‖ + ΣB‖T·‖ + max_f ‖T f‖ + ‖T‖ d ) / √(σ_cell f⁻ μ)

(D_T from T times the ΔC family's first-order enclosures of C_m over the cell)

(f⁻ ≤ 1 − x). Every sum, product, root and quotient is rounded outward; a form whose
σ_cell or μ is not positive is +inf. The value at the centre (floating point, T with
TᵀT = P(c)⁻¹) is W at a real configuration.

**Symmetries** (:func:`w_symmetries`): a map T of q that P, every M_m, every g_m (up to a
global sign) and every ΔC term follow with one sign matrix S, with the q̈_d, velocity and
friction vertex sets closed under it, moves W by a widening priced through σ's proven
floor. On ur5 gravity and the payload keep 7 of M's 15 maps, so q2 is searched over a
quarter turn. Units: rad/s² (w), N·m (torques), kg·m² (σ).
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

from rctcert.bounds.vertices import box_vertices
from rctcert.prove import coriolis as co
from rctcert.prove import intervals as iv
from rctcert.prove.cell import CellBounds
from rctcert.prove.eig import lambda_max_upper, lambda_min_lower
from rctcert.prove.family import Family, MatrixSpec
from rctcert.prove.interpreter import IntervalFunction
from rctcert.prove.lift import R_MAX, depends, half_turns
from rctcert.prove.symmetry import Symmetry, closed_under, ratio_symmetry, shared_maps
from rctcert.prove.velocity import VelocityFamily, VelocitySpec
from rctcert.prove.wlift import Lifted, LiftedTerms, float_times, times_float


def norm_upper(lo: np.ndarray, hi: np.ndarray, axis: int) -> np.ndarray:
    """A float ≥ the largest Euclidean norm of a vector in the box ``[lo, hi]`` (along axis)."""
    m = iv.mag(lo, hi)
    sq = iv.up(m * m)
    acc = np.take(sq, 0, axis=axis)
    for k in range(1, sq.shape[axis]):
        acc = iv.up(acc + np.take(sq, k, axis=axis))
    return iv.up(np.sqrt(acc))


def vector_norm_upper(x: np.ndarray) -> float:
    """A float ≥ ‖x‖₂ of a float vector."""
    x = np.asarray(x, float).reshape(1, -1)
    return float(norm_upper(x, x, axis=1)[0])


def sum_up(values: Sequence[float]) -> float:
    """A float ≥ the sum of ``values`` (each partial sum rounded up)."""
    acc = np.array(0.0)
    for v in values:
        acc = iv.up(acc + float(v))
    return float(acc)


@dataclass(frozen=True)
class WSpec:
    """What the ‖w‖ search is over, as picklable functions and numbers.

    Attributes:
        name: For messages.
        sigma: The M-family members whose worst λ_min, times ``sigma_factor``, is σ.
        sigma_factor: A float ≤ 1 − x (applied to the certified λ_min, rounded down).
        mass_scale: x, for the floating-point value at a point (``(1 − x) λ_min``).
        dc: The ΔC search's spec, or None when ΔC = 0.
        accel: Per term, q → M_m(q) (n×n SX function) of the ΔM triangle bound.
        accel_weights: Their weights (≥ 0).
        accel_vertices: The q̈_d box's vertices up to sign (P × n, rad/s²).
        gravity: Per term, q → g_m(q) (n×1) of the Δg triangle bound.
        gravity_weights: Their weights (≥ 0).
        qd_dot_norm: A float ≥ ‖q̇_d,max‖ (rad/s).
        friction: A float ≥ φ (N·m).
        friction_box: h, the friction box |f_i| ≤ h_i = viscous_i q̇_max,i + coulomb_i (N·m).
        disturbance: d, the disturbance bound ‖u‖ ≤ d (N·m).
        revolute: Per joint, revolute (every term is 2π-periodic in it).
        sigma_floor: A proven lower bound of the sigma members' worst λ_min over the whole
            region (kg·m², before ``sigma_factor``; 0 for none): each cell's certified
            λ_min is raised to it. The σ search's bound, once it has run
            (:func:`rctcert.prove.proofset.with_floor`), so that the cells of ‖w‖
            need not each be small enough to prove σ positive on their own.
        upper: q → U(q) (n×n) per payload corner, with ``M(θ, q) ⪯ upper_factor · U(q)``
            for every admissible θ (the all-upper vertex); the split form's λ_hi. Empty:
            no split form.
        upper_factor: A float ≥ 1 + x.
        mass: q → N_j(q) (n×n), terms of M itself: ``M(θ, q) = Σ_j c_j(θ) N_j(q)`` with
            ``|c_j| ≤ mass_weights[j]`` (M_nom, the payload's M_p, each body's M_k). The
            symmetries' widening of the true ‖w‖ needs M's own defect (:func:`w_symmetries`);
            the split form is used only with them.
        mass_weights: Their weights (≥ 0).

    """

    name: str
    sigma: tuple[MatrixSpec, ...]
    sigma_factor: float
    mass_scale: float
    dc: VelocitySpec | None
    accel: tuple[ca.Function, ...]
    accel_weights: tuple[float, ...]
    accel_vertices: tuple[tuple[float, ...], ...]
    gravity: tuple[ca.Function, ...]
    gravity_weights: tuple[float, ...]
    qd_dot_norm: float
    friction: float
    friction_box: tuple[float, ...]
    disturbance: float
    revolute: tuple[bool, ...]
    sigma_floor: float = 0.0
    upper: tuple[ca.Function, ...] = ()
    upper_factor: float = 0.0
    mass: tuple[ca.Function, ...] = ()
    mass_weights: tuple[float, ...] = ()

    @classmethod
    def of(cls, name: str, q: ca.SX, *, sigma: Sequence[MatrixSpec], sigma_factor: float,
           mass_scale: float, dc: VelocitySpec | None,
           accel: Sequence[tuple[str, ca.SX, float]], accel_vertices: np.ndarray,
           gravity: Sequence[tuple[str, ca.SX, float]], qd_dot_norm: float,
           friction: float, friction_box: np.ndarray, disturbance: float,
           revolute: Sequence[bool], upper: Sequence[ca.SX] = (), upper_factor: float = 0.0,
           mass: Sequence[tuple[str, ca.SX, float]] = ()) -> WSpec:
        """The spec of SX terms ``(label, expression of q, weight)``."""
        def fns(prefix: str, terms: Sequence[tuple[str, ca.SX, float]]) -> tuple[ca.Function, ...]:
            return tuple(ca.Function(f"rct_{prefix}_{k}_" + "_".join(
                re.findall(r"[A-Za-z0-9]+", label)), [q], [e])
                for k, (label, e, _) in enumerate(terms))

        if min([w for *_, w in (*accel, *gravity, *mass)] or [0.0]) < 0:
            raise ValueError("the weights of the triangle bounds must be nonnegative")
        return cls(name, tuple(sigma), float(sigma_factor), float(mass_scale), dc,
                   fns("dm", accel), tuple(float(w) for *_, w in accel),
                   tuple(tuple(float(v) for v in row) for row in np.asarray(accel_vertices)),
                   fns("dg", gravity), tuple(float(w) for *_, w in gravity),
                   float(qd_dot_norm), float(friction),
                   tuple(float(h) for h in np.asarray(friction_box, float)), float(disturbance),
                   tuple(bool(r) for r in revolute), upper=fns(
                       "up", [("corner", e, 1.0) for e in upper]),
                   upper_factor=float(upper_factor), mass=fns("mass", mass),
                   mass_weights=tuple(float(w) for *_, w in mass))

    def fingerprint(self) -> bytes:
        """Everything the bound depends on, as bytes (for the proof's digest)."""
        h = hashlib.sha256()
        h.update(f"{self.name}|{self.sigma_factor!r}|{self.mass_scale!r}|"
                 f"{self.accel_weights!r}|{self.accel_vertices!r}|{self.gravity_weights!r}|"
                 f"{self.qd_dot_norm!r}|{self.friction!r}|{self.friction_box!r}|"
                 f"{self.disturbance!r}|{self.revolute!r}|floor {self.sigma_floor!r}".encode())
        for s in self.sigma:
            h.update(s.name.encode())
            h.update(s.function.serialize().encode())
        h.update(b"dc:" + (self.dc.fingerprint() if self.dc is not None else b"none"))
        for f in (*self.accel, *self.gravity):
            h.update(f.serialize().encode())
        if self.upper or self.mass:  # the split form's (proofs before it: neither)
            h.update(f"split|{self.upper_factor!r}|{self.mass_weights!r}".encode())
            for f in (*self.upper, *self.mass):
                h.update(f.serialize().encode())
        return h.digest()


class VectorEnclosure:
    """Enclosures over cells of a vector function y(q) (mean-value form ∩ hull)."""

    def __init__(self, fn: ca.Function):
        n = int(fn.nnz_in(0))
        q = ca.SX.sym("q", n)
        y = ca.reshape(fn(q), -1, 1)
        self.active = depends(fn)
        self.n, self.size = n, int(y.shape[0])
        qa = ca.vertcat(*[q[i] for i in self.active]) if self.active else ca.SX(0, 1)
        value = ca.Function("rct_vec", [q], [y, ca.jacobian(y, qa)])
        self._value = IntervalFunction(value)
        self._float = ca.Function("rct_vec_float", [q], [y])

    def _full(self, x: np.ndarray) -> np.ndarray:
        out = np.zeros((x.shape[0], self.n))
        out[:, list(self.active)] = x
        return out

    def enclose(self, centre: np.ndarray, radius: np.ndarray
                ) -> tuple[iv.Pair, iv.Pair, iv.Pair]:
        """Enclose y at the centres, y over the cells, and ∂y/∂q_A over the cells (lo, hi).

        ``centre``, ``radius``: (N, d) in this function's active joints. Shapes (N, m) and
        (N, m, d) (column-major jacobian unpacked).
        """
        lo, hi = iv.down(centre - radius), iv.up(centre + radius)
        (yc_lo, yc_hi), _ = self._value.points(self._full(centre))
        (yb_lo, yb_hi), (jb_lo, jb_hi) = self._value((self._full(lo), self._full(hi)))
        size, d = centre.shape[0], len(self.active)
        jac = (jb_lo.reshape(size, d, self.size).transpose(0, 2, 1),
               jb_hi.reshape(size, d, self.size).transpose(0, 2, 1))
        return (yc_lo, yc_hi), (yb_lo, yb_hi), jac

    def at(self, q: np.ndarray) -> np.ndarray:
        """The value y(q) in floating point."""
        return np.asarray(self._float(np.asarray(q, float)).full()).ravel()


def _bounds(mid: np.ndarray, rad: np.ndarray) -> iv.Pair:
    """``(lo, hi)`` floats with ``[mid − rad, mid + rad] ⊆ [lo, hi]`` (±inf where NaN)."""
    with np.errstate(invalid="ignore"):
        lo, hi = iv.down(mid - rad), iv.up(mid + rad)
    return np.where(np.isnan(lo), -np.inf, lo), np.where(np.isnan(hi), np.inf, hi)


def _matvec(lo: np.ndarray, hi: np.ndarray, a: np.ndarray) -> iv.Pair:
    """[A]·a for interval matrices (N, ..., n, n) and float columns a (n, P): (N, ..., n, P).

    In midpoint-radius form with BLAS products (:func:`~rctcert.prove.wlift.times_float`:
    exact for a float factor up to the bounded rounding), not term by term.
    """
    return _bounds(*times_float(*iv.mid_rad(lo, hi), a))


def _float_matmul(a: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> iv.Pair:
    """a·[B] for float matrices a (…, n, k) and interval matrices [B] (…, k, m).

    As :func:`_matvec`, with :func:`~rctcert.prove.wlift.float_times`.
    """
    return _bounds(*float_times(a, *iv.mid_rad(lo, hi)))


WIDE = 0.5
"""Cell half-width (rad) above which a revolute joint is split first, the widest first;
below it the factors' looseness decides. W's leaves are flat (the norm inequality at σ's
floor wherever the energy form fails), and the energy form needs every joint narrow:
what the looseness shares pick (ur5: q2, q3) leaves the wrist at 0.8–1.6 rad, where μ is
lost. ur5's ‖w‖ alone (σ floor 0.0154532, the quarter-turn q2 of its symmetries, 2
workers), against the shares alone: 20 s 11 205 / 10 209, 60 s 4 299 / 7 489, 150 s
1 775 / 5 334; every joint widest first (no threshold) 2 299 at 150 s, 0.3 rad 2 359
(cells within LIFT_DC_RADIUS cost 6×). Without the symmetries' quarter turn (one more
level to split) it was 9 462 against 9 287 at 60 s."""
LIFT_DC_RADIUS = 0.5
"""Widest cell half-width (rad) on which ΔC's norms are lifted too (the mean-value form of
D is kept on wider cells). On ur5's flat frontier of 0.39 rad cells (200 s, one process)
ΔC's mean-value part is half of the energy form's bound (948 of 1 858), and lifting it
gives 1 021–1 130 at 61 ms a cell against 38. So the search is slower early and better
once the frontier is there: ur5's ‖w‖ alone (``bench_prove.py --w-only --floor
0.0154532 --workers 2 --lift-dc R``) after 150 s 2 118 at 0.5 against 1 720 at 0.3
(4 427 at 0.8), after 300 s 1 206 against 1 453 (its share of a 600 s proof is about
300 s); panda_armature's (``--floor 0.089995``, its 600 s share about 110 s) 3 331
against 3 528. Keeping 0.3 and lifting ΔC only once, on each leaf up to 0.4 rad about to
be split, left 1 605 after 300 s (CHANGELOG, "tried and not kept")."""


class WFamily:
    """Per-cell upper bounds of W(q) (see the module docstring); the CellFamily interface.

    Args:
        spec: What to bound.

    """

    probe = False
    """Not worth its cost here (:data:`rctcert.prove.bnb.PROBE`): ur5's ‖w‖ at 60 s, 4 449
    with probing against 4 299 without (``bench_prove.py --w-only --floor 0.0154532
    --probe on|off``); its worst leaves wait for μ, which one halving rarely gives."""

    def __init__(self, spec: WSpec):
        self.spec = spec
        self.specs = (spec,)
        self.sigma = Family.of(list(spec.sigma))
        self.dc = VelocityFamily(spec.dc) if spec.dc is not None else None
        self.accel = [VectorEnclosure(f) for f in spec.accel]
        self.gravity = [VectorEnclosure(f) for f in spec.gravity]
        self.vertices = np.array(spec.accel_vertices, dtype=float).T  # (n, P)
        self.friction_vertices = box_vertices(np.array(spec.friction_box)).T  # (n, F)
        # The energy form needs the one σ member P(q) as a vector function (vec P).
        self.energy = VectorEnclosure(spec.sigma[0].function) if len(spec.sigma) == 1 else None
        # The split form needs U(q) (its λ_hi) and M's own terms (its symmetries' widening).
        self.upper = (tuple(VectorEnclosure(u) for u in spec.upper)
                      if self.energy is not None and spec.mass else ())
        self.n = self.sigma.n
        self.revolute = spec.revolute
        parts: list[tuple[int, ...]] = [self.sigma.active]
        parts += [self.dc.active] if self.dc is not None else []
        parts += [t.active for t in (*self.accel, *self.gravity)]
        parts += [self.energy.active] if self.energy is not None else []
        parts += [u.active for u in self.upper]
        self.active = tuple(sorted(set().union(*parts)))
        self._revolute_active = np.array([self.revolute[j] for j in self.active], dtype=bool)
        self._cols = [np.array([self.active.index(j) for j in p], dtype=int) for p in parts]
        # W(q) reaches q only through these graphs (and ∂M_m of the ΔC terms).
        halves = [self.sigma.half_turn,
                  half_turns([*spec.accel, *spec.gravity, *spec.upper, *spec.mass], self.n)]
        halves += [self.dc.half_turn] if self.dc is not None else []
        self.half_turn = tuple(all(h[j] for h in halves) for j in range(self.n))
        # The torque sums, ΔC's sum and P's energy metric at lifted vertex combinations,
        # where every graph lifts (the mean-value forms stay, the smaller of each kept).
        self.lifted = (LiftedTerms.build(spec.sigma[0].function, spec.accel,
                                         spec.accel_weights, spec.gravity,
                                         spec.gravity_weights, self.vertices, self.active,
                                         self.revolute, dc=spec.dc,
                                         qd_dot_norm=spec.qd_dot_norm)
                       if self.energy is not None else None)

    def __getstate__(self) -> dict[str, Any]:
        return {"spec": self.spec}

    @functools.cached_property
    def symmetries(self) -> tuple[Symmetry, ...]:
        """Maps of q that move W by at most their widening (:func:`w_symmetries`)."""
        return w_symmetries(self.spec, self.dc.symmetries if self.dc is not None else None)

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__init__(state["spec"])  # type: ignore[misc]

    def _accel(self, t: VectorEnclosure, w: float, centre: np.ndarray, radius: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, iv.Pair, np.ndarray]:
        """Per cell and vertex: bound and centre value of w‖M_m a‖, and more.

        Also each joint's share, the enclosure of M_m a (N, n, P) and its centre value.
        """
        n, size = self.n, centre.shape[0]
        (c_lo, c_hi), (b_lo, b_hi), (j_lo, j_hi) = t.enclose(centre, radius)
        shape = (size, n, n)  # column-major vec(M) -> M[i, j] = y[j·n + i]
        a = self.vertices
        yc = _matvec(c_lo.reshape(shape).transpose(0, 2, 1),
                     c_hi.reshape(shape).transpose(0, 2, 1), a)  # (N, n, P)
        yb = _matvec(b_lo.reshape(shape).transpose(0, 2, 1),
                     b_hi.reshape(shape).transpose(0, 2, 1), a)
        spread = np.zeros_like(yc[0])
        share = np.zeros((size, len(t.active)))
        for k in range(len(t.active)):
            jk_lo = j_lo[:, :, k].reshape(shape).transpose(0, 2, 1)
            jk_hi = j_hi[:, :, k].reshape(shape).transpose(0, 2, 1)
            d_lo, d_hi = _matvec(jk_lo, jk_hi, a)
            part = iv.up(radius[:, k, None, None] * iv.mag(d_lo, d_hi))
            spread = iv.up(spread + part)
            share[:, k] = w * np.linalg.norm(part, axis=1).max(axis=1)
        lo = np.maximum(iv.down(yc[0] - spread), yb[0])
        hi = np.minimum(iv.up(yc[1] + spread), yb[1])
        bound = iv.up(w * norm_upper(lo, hi, axis=1))  # (N, P)
        mid = 0.5 * yc[0] + 0.5 * yc[1]
        return bound, w * np.linalg.norm(mid, axis=1), share, (lo, hi), mid

    def _gravity(self, t: VectorEnclosure, w: float, centre: np.ndarray, radius: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, iv.Pair, np.ndarray]:
        """Per cell: bound and centre value of w‖g_m‖, and more.

        Also each joint's share, the enclosure of g_m (N, n) and its centre value.
        """
        (c_lo, c_hi), (b_lo, b_hi), (j_lo, j_hi) = t.enclose(centre, radius)
        part = iv.up(radius[:, None, :] * iv.mag(j_lo, j_hi))  # (N, n, d)
        spread = np.zeros_like(c_lo)
        for k in range(part.shape[2]):
            spread = iv.up(spread + part[:, :, k])
        lo = np.maximum(iv.down(c_lo - spread), b_lo)
        hi = np.minimum(iv.up(c_hi + spread), b_hi)
        bound = iv.up(w * norm_upper(lo, hi, axis=1))
        mid = 0.5 * c_lo + 0.5 * c_hi
        return bound, w * np.linalg.norm(mid, axis=1), w * np.linalg.norm(part, axis=1), \
            (lo, hi), mid

    def __call__(self, centre: np.ndarray, radius: np.ndarray, *, lower: bool = False,
                 upper: bool = True) -> CellBounds:
        """Upper bounds of W over the cells ``centre ± radius`` (N, d), d = |active|."""
        if lower:
            raise ValueError("‖w‖ is a sup: no lower bound is computed")
        centre, radius = np.atleast_2d(centre), np.atleast_2d(radius)
        size, d = centre.shape
        cols = iter(self._cols)
        cs = next(cols)
        with np.errstate(invalid="ignore", over="ignore"):
            sb = self.sigma(centre[:, cs], radius[:, cs], lower=True, upper=False)
        lam = np.where(np.isnan(sb.lam_min), -np.inf, sb.lam_min)
        lam = np.maximum(lam, self.spec.sigma_floor)  # proven over the region, so per cell
        sigma = np.where(lam > 0, iv.down(self.spec.sigma_factor * np.maximum(lam, 0.0)), 0.0)
        sigma_c = (1.0 - self.spec.mass_scale) * sb.centre_min
        split = np.zeros((size, d))
        shares: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []  # (cols, loss, share)
        dc_b, dc_v = np.zeros(size), np.zeros(size)
        dc_encs: list[tuple[float, np.ndarray, np.ndarray, np.ndarray]] = []
        if self.dc is not None:
            cd = next(cols)
            dc_b, dc_v, dc_split, dc_encs = self._dc(centre[:, cd], radius[:, cd])
            shares.append((cd, self.spec.qd_dot_norm * (dc_b - dc_v), dc_split))
        qn = self.spec.qd_dot_norm
        n_vertices = self.vertices.shape[1]
        a_b, a_v = np.zeros((size, n_vertices)), np.zeros((size, n_vertices))
        a_share = []
        vecs: list[tuple[float, iv.Pair, np.ndarray]] = []  # accel terms: (w, M_m a, centre)
        for t, w in zip(self.accel, self.spec.accel_weights, strict=True):
            ct = next(cols)
            b, v, s, enc, mid = self._accel(t, w, centre[:, ct], radius[:, ct])
            a_b, a_v = iv.up(a_b + b), a_v + v
            a_share.append((ct, s))
            vecs.append((w, enc, mid))
        acc_b, acc_v = a_b.max(axis=1), a_v.max(axis=1)
        for ct, s in a_share:
            shares.append((ct, acc_b - acc_v, s))
        g_b, g_v = np.zeros(size), np.zeros(size)
        gvecs: list[tuple[float, iv.Pair, np.ndarray]] = []
        for t, w in zip(self.gravity, self.spec.gravity_weights, strict=True):
            ct = next(cols)
            b, v, s, enc, mid = self._gravity(t, w, centre[:, ct], radius[:, ct])
            g_b, g_v = iv.up(g_b + b), g_v + v
            shares.append((ct, b - v, s))
            gvecs.append((w, enc, mid))
        lifted: tuple[Lifted, np.ndarray] | None = None
        torque = iv.up(acc_b + g_b)
        sums = iv.up(torque + iv.up(dc_b * qn))  # S + ‖q̇_d‖ D
        if self.lifted is not None:  # each piece the smaller of the two sound forms
            lf, tm = self._lifted(centre, radius)
            lifted = (lf, tm)
            sums = np.minimum(lf.total, iv.up(np.minimum(torque, lf.torque) + iv.up(
                np.minimum(dc_b, lf.coriolis) * qn)))
        num = iv.up(sums + self.spec.friction)
        num_v = acc_v + dc_v * qn + g_v + self.spec.friction
        with np.errstate(divide="ignore", invalid="ignore"):
            bound = np.where(sigma > 0, iv.up(num / np.where(sigma > 0, sigma, 1.0)), np.inf)
            bound = np.where(np.isnan(bound), np.inf, bound)
            value = np.where(sigma_c > 0, num_v / sigma_c, -np.inf)
        if self.energy is not None:
            ce = next(cols)
            cu = [next(cols) for _ in self.upper]
            e_bound, e_value = self._energy(ce, centre, radius, sigma, dc_b, dc_v,
                                            vecs, gvecs, dc_encs, lifted, cu)
            bound, value = np.minimum(bound, e_bound), np.minimum(value, e_value)
        # Split heuristic: each factor's relative looseness spread over its joints' shares.
        loss_sigma = np.where(sigma > 0, (sigma_c - sigma) / np.maximum(sigma_c, 1e-300), 1.0)
        split[:, cs] += loss_sigma[:, None] * _normalised(sb.split)
        for ct, loss, s in shares:
            split[:, ct] += (np.maximum(loss, 0.0) / np.maximum(num_v, 1e-300))[:, None] \
                * _normalised(s)
        split = np.where(np.isfinite(split), split, 0.0)
        split = np.where(split.sum(axis=1, keepdims=True) > 0, split, radius)
        # Until every revolute joint is within WIDE, the widest is split first.
        wide = self._revolute_active[None, :] & (radius > WIDE)
        split = np.where(wide.any(axis=1, keepdims=True), np.where(wide, radius, 0.0), split)
        return CellBounds(lam_min=np.full(size, -np.inf), lam_max=bound,
                          centre_min=np.full(size, -np.inf), centre_max=value,
                          rho=np.full(size, np.inf), split=split)

    def _lifted(self, centre: np.ndarray, radius: np.ndarray) -> tuple[Lifted, np.ndarray]:
        """The lifted bounds on the cells where they can pay, and the cells' T.

        Cells whose every joint is wider than :data:`~rctcert.prove.lift.R_MAX` (no arc
        gets a polytope, only its features' hull) get none (+inf / −inf: the mean-value
        forms decide there); ΔC is lifted only on cells no wider than
        :data:`LIFT_DC_RADIUS`.
        """
        assert self.lifted is not None
        size = centre.shape[0]
        tm = _congruence(self.lifted.energy.bounder.at(centre[:, self.lifted.energy.cols]))
        inf = np.full(size, np.inf)
        out = Lifted(inf, inf.copy(), inf.copy(), inf.copy(), inf.copy(), inf.copy(), -inf)
        widest = radius.max(axis=1)
        some = radius.min(axis=1) <= R_MAX  # at least one arc gets a polytope
        for rows, dc in ((np.flatnonzero(widest <= LIFT_DC_RADIUS), True),
                         (np.flatnonzero((widest > LIFT_DC_RADIUS) & some), False)):
            if rows.size:
                part = self.lifted(centre[rows], radius[rows], tm[rows], coriolis=dc)
                for f in Lifted.__dataclass_fields__:
                    getattr(out, f)[rows] = getattr(part, f)
        return out, tm

    def _matrix(self, enc: VectorEnclosure, cols: np.ndarray, centre: np.ndarray,
                radius: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """A matrix function over each cell: its enclosure and its centre value.

        The mean-value form ∩ the interval hull, (N, n, n) each; the centre in floating point.
        """
        n, size = self.n, centre.shape[0]
        (c_lo, c_hi), (b_lo, b_hi), (j_lo, j_hi) = enc.enclose(centre[:, cols], radius[:, cols])

        def mat(x: np.ndarray) -> np.ndarray:
            return x.reshape(size, n, n).transpose(0, 2, 1)

        part = iv.up(radius[:, cols][:, None, :] * iv.mag(j_lo, j_hi))  # (N, n², d)
        spread = np.zeros_like(c_lo)
        for k in range(part.shape[2]):
            spread = iv.up(spread + part[:, :, k])
        return (mat(np.maximum(iv.down(c_lo - spread), b_lo)),
                mat(np.minimum(iv.up(c_hi + spread), b_hi)), mat(0.5 * c_lo + 0.5 * c_hi))

    def _energy(self, ce: np.ndarray, centre: np.ndarray, radius: np.ndarray,
                sigma: np.ndarray, dc_b: np.ndarray, dc_v: np.ndarray,
                vecs: Sequence[tuple[float, iv.Pair, np.ndarray]],
                gvecs: Sequence[tuple[float, iv.Pair, np.ndarray]],
                dc_encs: Sequence[tuple[float, np.ndarray, np.ndarray, np.ndarray]],
                lifted: tuple[Lifted, np.ndarray] | None = None,
                cu: Sequence[np.ndarray] = ()) -> tuple[np.ndarray, np.ndarray]:
        """The energy and split forms' smaller bound and centre value per cell.

        ``sigma`` is the cell's certified σ (≤ f λmin P), ``dc_b``/``dc_v`` D's bound and
        centre value, ``vecs``/``gvecs`` per ΔM/Δg term its weight, enclosure and centre
        value (from :meth:`_accel`, :meth:`_gravity`), ``dc_encs`` ΔC's (:meth:`_dc`),
        ``lifted`` the :class:`~rctcert.prove.wlift.LiftedTerms` bounds and their T (then
        the same T is used here, and of the two forms the smaller sums and the larger μ
        are kept), ``cu`` the upper members' joints (the split form, when :attr:`upper`).
        """
        assert self.energy is not None
        size, f_down = centre.shape[0], self.spec.sigma_factor
        p_lo, p_hi, p_c = self._matrix(self.energy, ce, centre, radius)
        lam, vec = np.linalg.eigh(_symmetric(p_c))
        ok = lam[:, 0] > 0
        tm = (np.swapaxes(vec, 1, 2) / np.sqrt(np.where(lam > 0, lam, 1.0))[:, :, None]
              if lifted is None else lifted[1])
        tt = np.ascontiguousarray(np.swapaxes(tm, 1, 2))
        # μ ≤ λmin(T P(q) Tᵀ) over the cell, ‖T‖₂ ≤ tn (both certified).
        tp = _float_matmul(tm, p_lo, p_hi)
        mu = lambda_min_lower(*_matvec(*tp, tt))
        if lifted is not None:
            mu = np.maximum(np.where(np.isnan(mu), -np.inf, mu), lifted[0].mu)
        tn = iv.up(np.sqrt(np.maximum(lambda_max_upper(*_float_matmul(tt, tm, tm)), 0.0)))
        split = bool(self.upper)

        def tnorm(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            """``(‖T y‖, ‖TᵀT y‖)`` over [y] (the second +inf without the split form)."""
            ty = _float_matmul(tm, lo, hi)
            g = (norm_upper(*_float_matmul(tt, *ty), axis=1) if split
                 else np.full(ty[0].shape[:1] + ty[0].shape[2:], np.inf))
            return norm_upper(*ty, axis=1), g

        def tval(a: np.ndarray, y: np.ndarray) -> np.ndarray:
            return np.linalg.norm(np.einsum("nij,nj...->ni...", a, y), axis=1)

        gm = np.einsum("nji,njk->nik", tm, tm)  # TᵀT in floating point (centre values)
        a_b = np.zeros((size, self.vertices.shape[1]))
        a_v, ag_b, ag_v = np.zeros_like(a_b), np.zeros_like(a_b), np.zeros_like(a_b)
        for w, (lo, hi), mid in vecs:
            t_b, g_b_ = tnorm(lo, hi)
            a_b, a_v = iv.up(a_b + iv.up(w * t_b)), a_v + w * tval(tm, mid)
            ag_b, ag_v = iv.up(ag_b + iv.up(w * g_b_)), ag_v + w * tval(gm, mid)
        g_b, g_v, gg_b, gg_v = np.zeros(size), np.zeros(size), np.zeros(size), np.zeros(size)
        for w, (lo, hi), mid in gvecs:
            t_b, g_b_ = tnorm(lo[:, :, None], hi[:, :, None])
            g_b, g_v = iv.up(g_b + iv.up(w * t_b[:, 0])), g_v + w * tval(tm, mid)
            gg_b, gg_v = iv.up(gg_b + iv.up(w * g_b_[:, 0])), gg_v + w * tval(gm, mid)
        dp_b, dp_v = self._dc_energy(tm, dc_encs, size)
        fv = self.friction_vertices
        f_b, fg_b = (x.max(axis=1) for x in tnorm(fv, fv))
        f_v = np.linalg.norm(np.einsum("nij,jf->nif", tm, fv), axis=1).max(axis=1)
        fg_v = np.linalg.norm(np.einsum("nij,jf->nif", gm, fv), axis=1).max(axis=1)
        qn, d = self.spec.qd_dot_norm, self.spec.disturbance
        dq = np.minimum(iv.up(tn * dc_b), dp_b)  # ≥ √μ sup‖ΔC‖ in P's energy norm
        torque = iv.up(a_b.max(axis=1) + g_b)
        sums = iv.up(torque + iv.up(dq * qn))  # S_T + ‖q̇_d‖ min(‖T‖ D, D_T)
        if lifted is not None:
            lf = lifted[0]
            dq = np.minimum.reduce([dq, iv.up(tn * lf.coriolis), lf.coriolis_t])
            sums = np.minimum.reduce([sums, lf.total_t,
                                      iv.up(np.minimum(torque, lf.torque_t) + iv.up(dq * qn))])
        total = iv.up(sums + iv.up(f_b + iv.up(tn * d)))  # ≥ sup ‖T r‖ over the cell
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
            good = ok & (sigma > 0) & (mu > 0)
            prod = iv.down(iv.down(sigma * f_down) * np.where(good, mu, 1.0))
            root = iv.down(np.sqrt(np.where(good, prod, 1.0)))
            bound = np.where(good & (prod > 0), iv.up(total / root), np.inf)
            bound = np.where(np.isnan(bound), np.inf, bound)
            inv_root = 1.0 / np.sqrt(np.where(ok, lam[:, 0], np.nan))
            t_value = (a_v.max(axis=1) + np.minimum(inv_root * dc_v, dp_v) * qn + g_v + f_v
                       + inv_root * d)  # ‖T r‖'s sums at the centre
            value = inv_root * t_value / (1.0 - self.spec.mass_scale)
        value = np.where(ok, value, np.inf)
        if not split:
            return bound, value
        # The split form: ‖TᵀT r‖ by its own sums and by ‖Tᵀ‖ sup‖T r‖, the smaller.
        nu, nu_c = self._nu(cu, centre, radius, tm, tt)
        g_total = np.minimum(iv.up(iv.up(iv.up(ag_b.max(axis=1) + gg_b) + iv.up(
            iv.up(tn * dq) * qn)) + iv.up(fg_b + iv.up(iv.up(tn * tn) * d))), iv.up(tn * total))
        s_bound = split_bound(g_total, iv.up(tn * total), mu, nu, f_down, self.spec.upper_factor)
        g_value = np.minimum(ag_v.max(axis=1) + gg_v + inv_root * np.minimum(
            inv_root * dc_v, dp_v) * qn + fg_v + inv_root ** 2 * d, inv_root * t_value)
        s_value = split_value(g_value, inv_root * t_value, nu_c, self.spec.mass_scale)
        return np.minimum(bound, s_bound), np.where(ok, np.minimum(value, s_value), np.inf)

    def _nu(self, cu: Sequence[np.ndarray], centre: np.ndarray, radius: np.ndarray,
            tm: np.ndarray, tt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """A float ≥ max λmax(T U(q) Tᵀ) over each cell and the upper members.

        Also its value at the centre (floating point).
        """
        nu, nu_c = np.full(centre.shape[0], -np.inf), np.full(centre.shape[0], -np.inf)
        for enc, cols in zip(self.upper, cu, strict=True):
            u_lo, u_hi, u_c = self._matrix(enc, cols, centre, radius)
            top = lambda_max_upper(*_matvec(*_float_matmul(tm, u_lo, u_hi), tt))
            nu = np.maximum(nu, np.where(np.isnan(top), np.inf, top))
            tu = np.einsum("nij,njk,nlk->nil", tm, u_c, tm)
            nu_c = np.maximum(nu_c, np.linalg.eigvalsh(_symmetric(tu))[:, -1])
        return nu, nu_c

    def _dc(self, centre: np.ndarray, radius: np.ndarray
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                       list[tuple[float, np.ndarray, np.ndarray, np.ndarray]]]:
        """D over each cell: bound, centre value, joint shares, and the terms' enclosures.

        ``centre``, ``radius`` in the ΔC family's active joints. The first-order bound of
        :class:`~rctcert.prove.velocity.VelocityFamily` (``‖mid‖ + ‖rad‖`` of the
        mean-value ∩ hull enclosure of each term C_m(q, v), weighted, max over the velocity
        vertices), without its corner form on small cells: the enclosures are kept for the
        energy form's ‖T C_m‖ (:meth:`_dc_energy`), which is what binds.
        """
        assert self.dc is not None
        dc = self.dc
        size = centre.shape[0]
        bound = np.zeros((size, len(dc.vertices)))
        value = np.zeros_like(bound)
        split = np.zeros((size, len(dc.active)))
        encs = []
        for m, (tcols, w) in enumerate(zip(dc._cols, dc.weights, strict=True)):
            lo, hi, mid, share = dc.enclosure(m, centre[:, tcols], radius[:, tcols])
            b = co.norm_upper(lo, hi, symmetric=dc.kind != co.CORIOLIS)
            bound = iv.up(bound + iv.up(w * b))
            value = value + w * co.float_norms(mid)
            split[:, tcols] += w * share
            encs.append((float(w), lo, hi, mid))
        bound = np.where(np.isnan(bound), np.inf, bound)
        return bound.max(axis=1), value.max(axis=1), split, encs

    @staticmethod
    def _dc_energy(tm: np.ndarray, encs: Sequence[tuple[float, np.ndarray, np.ndarray,
                                                        np.ndarray]], size: int
                   ) -> tuple[np.ndarray, np.ndarray]:
        """Bound and centre value of max_v Σ_m w_m ‖T C_m(q, v)‖₂ over each cell.

        ``encs`` the ΔC terms' enclosures from :meth:`_dc`, T (N, n, n) the cell's
        congruence: ‖ΔC‖ measured from P's energy norm, ≥ √μ ‖P^-½ ΔC‖₂ on the cell.
        Zero when ΔC = 0 (no terms).
        """
        if not encs:
            return np.zeros(size), np.zeros(size)
        t4 = tm[:, None]
        bound: np.ndarray | None = None
        value: np.ndarray | None = None
        for w, lo, hi, mid in encs:
            b = iv.up(w * co.norm_upper(*_float_matmul(t4, lo, hi), symmetric=False))
            v = w * co.float_norms(np.einsum("nij,npjk->npik", tm, mid))
            bound = b if bound is None else iv.up(bound + b)
            value = v if value is None else value + v
        assert bound is not None and value is not None
        bound = np.where(np.isnan(bound), np.inf, bound)
        return bound.max(axis=1), value.max(axis=1)

    def parts(self, q: np.ndarray) -> dict[str, float]:
        """W's factors at q (n) in floating point: σ, A, D, B, φ and W itself."""
        q = np.asarray(q, float)
        lam = self.sigma.eigenvalues(q)[0]
        sigma = (1.0 - self.spec.mass_scale) * lam
        a = np.zeros(self.vertices.shape[1])
        for t, w in zip(self.accel, self.spec.accel_weights, strict=True):
            m = t.at(q).reshape(self.n, self.n).T
            a = a + w * np.linalg.norm(m @ self.vertices, axis=0)
        b = sum((w * float(np.linalg.norm(t.at(q)))
                 for t, w in zip(self.gravity, self.spec.gravity_weights, strict=True)), 0.0)
        dc = self.dc.value(q) if self.dc is not None else 0.0
        num = float(a.max()) + dc * self.spec.qd_dot_norm + b + self.spec.friction
        w_norm = num / sigma if sigma > 0 else np.inf
        out = {"sigma": sigma, "accel": float(a.max()), "dC": dc, "gravity": b,
               "friction": self.spec.friction, "w_norm": w_norm, "w": w_norm}
        if self.energy is not None:
            out["w_energy"], out["w_split"] = self._energy_at(q, dc)
            out["w"] = min(w_norm, out["w_energy"], out["w_split"])
        return out

    def _energy_at(self, q: np.ndarray, dc: float) -> tuple[float, float]:
        """The energy and split forms at q in floating point (T with TᵀT = P(q)⁻¹)."""
        assert self.energy is not None
        p = self.energy.at(q).reshape(self.n, self.n).T
        lam, vec = np.linalg.eigh(_symmetric(p))
        if lam[0] <= 0:
            return np.inf, np.inf
        tm = vec.T / np.sqrt(lam)[:, None]
        gm = tm.T @ tm
        a, ag = np.zeros(self.vertices.shape[1]), np.zeros(self.vertices.shape[1])
        for t, w in zip(self.accel, self.spec.accel_weights, strict=True):
            m = t.at(q).reshape(self.n, self.n).T
            a = a + w * np.linalg.norm(tm @ m @ self.vertices, axis=0)
            ag = ag + w * np.linalg.norm(gm @ m @ self.vertices, axis=0)
        b = bg = 0.0
        for t, w in zip(self.gravity, self.spec.gravity_weights, strict=True):
            g = t.at(q)
            b, bg = b + w * float(np.linalg.norm(tm @ g)), bg + w * float(np.linalg.norm(gm @ g))
        f = float(np.linalg.norm(tm @ self.friction_vertices, axis=0).max())
        fg = float(np.linalg.norm(gm @ self.friction_vertices, axis=0).max())
        inv_root = 1.0 / np.sqrt(lam[0])
        dp = inv_root * dc
        if self.dc is not None:
            total = np.zeros(len(self.dc.vertices))
            for term, w in zip(self.dc.terms, self.dc.weights, strict=True):
                d = term.derivs_at(q)
                a_m, _ = co.apply(d, np.zeros_like(d), self.dc.vertices, self.dc.kind)
                total = total + w * co.float_norms(np.einsum("ij,npjk->npik", tm, a_m))[0]
            dp = min(dp, float(total.max()))
        qn, dist = self.spec.qd_dot_norm, self.spec.disturbance
        t_sum = float(a.max() + dp * qn + b + f + inv_root * dist)
        energy = inv_root * t_sum / (1.0 - self.spec.mass_scale)
        if not self.upper:
            return energy, np.inf
        nu = max(float(np.linalg.eigvalsh(tm @ _symmetric(u.at(q).reshape(self.n, self.n).T)
                                          @ tm.T)[-1]) for u in self.upper)
        g_sum = min(float(ag.max() + bg + inv_root * dp * qn + fg + inv_root ** 2 * dist),
                    inv_root * t_sum)
        split = float(split_value(np.array(g_sum), np.array(inv_root * t_sum), np.array(nu),
                                  self.spec.mass_scale))
        return energy, split

    def value(self, q: np.ndarray) -> float:
        """W(q) in floating point."""
        return self.parts(q)["w"]

    def eigenvalues(self, q: np.ndarray) -> tuple[float, float]:
        """``(−inf, W(q))``: the family interface's (inf side, sup side) at q."""
        return -np.inf, self.value(q)


def w_symmetries(spec: WSpec, dc: Sequence[Symmetry] | None) -> tuple[Symmetry, ...]:
    """The maps T of q with ``W(q) ≤ (1 + relative) W(Tq) + defect`` (module docstring's W).

    ``dc``: the ΔC family's maps (:func:`~rctcert.prove.symmetry.velocity_symmetries`),
    None when ΔC = 0. A map must be one of every σ member P, every ΔM term M_m, every Δg
    term g_m (as ``[[0, g], [gᵀ, 0]]``: ``g(Tq) = ±S g(q) + e``) and every ΔC term, all
    with one S (:func:`~rctcert.prove.symmetry.shared_maps`), of ΔC with its velocities
    (defect δ_D), and the q̈_d vertices (up to sign) and the friction box's vertices must
    be closed under S. With primes at Tq, ``ε`` the spectral bounds of the E's, f the σ
    floor (``λ_min(P) ≥ f`` over the region), ρ = ε_P/f and x the mass scale:

    * ``λ(q) ≥ λ' − ε_P ≥ (1 − ρ) λ'`` and ``P(q) ⪰ (1 − ρ) S P' S``, so every
      ``‖y‖_P(q) ≤ (1 − ρ)^-½ ‖S y‖_P'``, and ``‖e‖_P' ≤ ‖e‖/√f``;
    * ``‖M_m(q) a‖ ≤ ‖M_m' S a‖ + ε_m‖a‖``, ``‖g_m(q)‖ ≤ ‖g_m'‖ + ε_g``, D by δ_D, in
      either norm (S a runs over the vertices when a does); so the numerator moves by
      ``δ_N = Σ w_m ε_m max‖a‖ + ‖q̇_d‖ δ_D + Σ w_g ε_g``;
    * hence both forms, and their min: ``W(q) ≤ (W' + δ_N/((1 − x) f)) / (1 − ρ)``.

    The split form's cells bound the true ‖w‖ but not W (their R is the cell's, not q's),
    so with ``spec.mass`` the map must also hold for the true sup Φ(q) of ‖M(θ, q)⁻¹ r‖.
    It does, with every mass term N_j among the functions: ``M = S M' S + E``, ``‖E‖ ≤ ε_M
    = Σ_j w_j ε_j``, and ``r = ±S r' + e``, ``‖e‖ ≤ δ_N`` (r' at ``±S a``, the velocities'
    map, ``±S q̇_d``, ``±S f``, ``±S u``, all in their boxes, which are symmetric about
    0), so ``w = ±S M'⁻¹ r' + S M'⁻¹ S (e − E w)`` and, with ``λmin(M') ≥ (1 − x) f``,
    ``Φ(q) ≤ (Φ(Tq) + δ_N/((1 − x) f)) / (1 − ε_M/((1 − x) f))``. The relative widening
    is the larger of ρ and ε_M/((1 − x) f), so both hold.

    None without a positive floor, or with ρ ≥ ½.
    """
    floor = spec.sigma_floor
    if not floor > 0:
        return ()
    n = int(spec.sigma[0].function.nnz_in(0))
    q = ca.SX.sym("q", n)
    embedded = []
    for k, fn in enumerate(spec.gravity):
        g = ca.reshape(fn(q), n, 1)
        block = ca.vertcat(ca.horzcat(ca.SX.zeros(n, n), g), ca.horzcat(g.T, ca.SX.zeros(1, 1)))
        embedded.append(ca.Function(f"rct_gvec_{k}", [q], [ca.densify(block)]))
    dc_terms = [f for f in spec.dc.functions if depends(f)] if spec.dc is not None else []
    functions = ([s.function for s in spec.sigma] + list(spec.accel) + embedded + dc_terms
                 + list(spec.mass))
    dc_defect = {m.actions: m.defect for m in dc} if dc is not None else {}
    accel = np.array(spec.accel_vertices, dtype=float)
    friction = box_vertices(np.array(spec.friction_box))
    a_max = max((vector_norm_upper(a) for a in accel), default=0.0)
    n_s, n_a, n_g = len(spec.sigma), len(spec.accel), len(spec.gravity)
    out = []
    for m in shared_maps(functions, spec.revolute):
        sign = np.array(m.signs)
        if dc is not None and m.actions not in dc_defect:
            continue
        if not (closed_under(accel, sign) and closed_under(friction, sign)):
            continue
        sizes = m.sizes
        parts = [iv.up(np.array(spec.qd_dot_norm * dc_defect.get(m.actions, 0.0)))]
        for w, e in zip(spec.accel_weights, sizes[n_s:n_s + n_a], strict=True):
            parts.append(iv.up(w * iv.up(np.array(e * a_max))))
        for w, e in zip(spec.gravity_weights, sizes[n_s + n_a:n_s + n_a + n_g], strict=True):
            parts.append(iv.up(np.array(w * e)))
        numerator = sum_up([float(x) for x in parts])
        scale = float(iv.down(np.array(floor * spec.sigma_factor)))
        relative = float(iv.up(np.array(max(sizes[:n_s]) / floor)))
        if spec.mass:  # the true ‖w‖'s: M(θ) moves by ε_M ≤ Σ_j w_j ε_j
            eps_m = sum_up([float(iv.up(np.array(w * e))) for w, e in zip(
                spec.mass_weights, sizes[len(sizes) - len(spec.mass):], strict=True)])
            relative = max(relative, float(iv.up(np.array(eps_m / scale))))
        found = ratio_symmetry(m.actions, relative, numerator / scale)
        if found is not None:
            out.append(found)
    return tuple(out)


def split_bound(a_sup: np.ndarray, b_sup: np.ndarray, mu: np.ndarray, nu: np.ndarray,
                f_down: float, f_up: float) -> np.ndarray:
    """The split form over cells, rounded up: ``(A + η B)/s`` (module docstring, form 3).

    ``a_sup ≥ sup‖TᵀT r‖``, ``b_sup ≥ ‖T‖ sup‖T r‖``, ``0 < μ ≤ λmin(T P(q) Tᵀ)`` and
    ``ν ≥ λmax(T U(q) Tᵀ)`` over the cell, ``f_down ≤ 1 − x``, ``f_up ≥ 1 + x``. With
    ``R = s T⁻¹T⁻ᵀ`` (L⁻¹ = T/√s) the eigenvalues of ``L⁻¹ M(θ, q) L⁻ᵀ`` lie in
    ``[f_down μ, f_up ν]/s``; s is their harmonic mean, any positive float being sound.
    +inf where μ is not positive or ν not finite.
    """
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        good = (mu > 0) & np.isfinite(nu) & np.isfinite(a_sup) & np.isfinite(b_sup)
        lo = iv.down(f_down * np.where(good, mu, 1.0))
        hi = iv.up(f_up * np.where(good, nu, 1.0))
        good &= (lo > 0) & (hi > 0)
        lo, hi = np.where(good, lo, 1.0), np.where(good, hi, 1.0)
        s = 2.0 / (1.0 / lo + 1.0 / hi)
        good &= s > 0
        s = np.where(good, s, 1.0)
        eta = np.maximum.reduce([iv.up(iv.up(s / lo) - 1.0), iv.up(1.0 - iv.down(s / lo)),
                                 iv.up(iv.up(s / hi) - 1.0), iv.up(1.0 - iv.down(s / hi)),
                                 np.zeros_like(s)])  # ≥ max |1 − 1/λ| over the range
        out = iv.up(iv.up(a_sup + iv.up(eta * b_sup)) / s)
    return np.where(good & ~np.isnan(out), out, np.inf)


def split_value(a: np.ndarray, b: np.ndarray, nu: np.ndarray, mass_scale: float) -> np.ndarray:
    """The split form at a point in floating point: ``(A + η B)/s``.

    T with TᵀT = P(q)⁻¹ (μ = 1, ν = λmax of T U Tᵀ); A = sup‖P⁻¹r‖'s sums, B = ‖P^-½‖
    sup‖P^-½ r‖'s.
    """
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        lo, hi = 1.0 - mass_scale, (1.0 + mass_scale) * nu
        s = 2.0 / (1.0 / lo + 1.0 / hi)
        eta = np.maximum(np.abs(1.0 - s / lo), np.abs(1.0 - s / hi))
        out = (a + eta * b) / s
    return np.where(np.isfinite(nu) & (nu > 0) & np.isfinite(out), out, np.inf)


def _congruence(p: np.ndarray) -> np.ndarray:
    """A float T (N, n, n) with T P Tᵀ ≈ I for symmetric P (N, n, n) (any T is sound).

    From P's eigendecomposition where P ≻ 0 in floating point, eigenvalues below a
    positive floor raised to it (the identity where P is not positive).
    """
    lam, vec = np.linalg.eigh(_symmetric(p))
    ok = lam[:, :1] > 0
    lam = np.where(ok, np.maximum(lam, 1e-300), 1.0)
    tm = np.swapaxes(vec, -1, -2) / np.sqrt(lam)[:, :, None]
    return np.where(ok[:, :, None], tm, np.eye(p.shape[-1]))


def _symmetric(a: np.ndarray) -> np.ndarray:
    """The symmetric part of square matrices (…, n, n), for their eigendecompositions."""
    return 0.5 * (a + np.swapaxes(a, -1, -2))


def _normalised(s: np.ndarray) -> np.ndarray:
    total = s.sum(axis=1, keepdims=True)
    return np.where(total > 0, s / np.where(total > 0, total, 1.0), 0.0)


__all__ = ["VectorEnclosure", "WFamily", "WSpec", "norm_upper", "split_bound", "split_value",
           "sum_up", "vector_norm_upper", "w_symmetries"]
