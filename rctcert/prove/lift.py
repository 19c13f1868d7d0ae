"""Trigonometric lifting: M as a multi-affine function of per-joint features, bounded at vertices.

The body-frame CRBA (:mod:`rctcert.prove.model`) reaches a revolute joint's coordinate
only through ``u_i = (cos q_i, sin q_i, cos 2q_i, sin 2q_i)``, and each entry of M is
*affine in each* ``u_i`` *separately* (a joint's rotation enters a composite inertia once,
as ``Rz Ī Rzᵀ`` written with the double angle, and a column of ``I^c S`` once on its way
up). So ``M(q) = A(u_1, …, u_n)`` with A multi-affine, and

* λ_min(A) is concave in each ``u_i`` (the others fixed), λ_max convex;
* over a product of polytopes ``P_1 × … × P_d`` a function concave in each block alone
  takes its minimum at a product of vertices (fix all blocks but one: the minimum over
  that block is at a vertex; repeat for every block).

Hence, if each joint's arc ``{u_i(q) : q ∈ cell}`` lies in ``conv(V_i1, …, V_iL)``,

    min_cell λ_min(M) ≥ min over the L^d vertex combinations of λ_min(A(V_1j₁, …, V_djd)),

with no Taylor remainder at all: the only loss is the polytope's excess over the arc, of
order r² in the features, and every vertex matrix is evaluated as a point (up to tiny
interval widths). On ur5 this certifies a median 0.96 of the centre's λ_min on 0.4 rad
cells (200 cells) where the second-order Taylor bound (:mod:`rctcert.prove.cell`) gives
−150×; the Taylor form's cross terms ``δ_k δ_l ∂²_kl M``, bounded with absolute values,
are what it loses.

**The arc polytope** (:func:`arc_polytope`, in the local frame of a cell centred at 0 and
rotated by ``R(c) = diag(rot c, rot 2c)`` onto the cell, an exact identity
``u(c + τ) = R(c) γ(τ)``, ``γ(τ) = (cos τ, sin τ, cos 2τ, sin 2τ)``): γ(τ) is written as
``o + Pᵀ y(τ) + ρ(τ)`` with P a plane fitted to the arc (:func:`plane`, floats) and
``y = P(γ − o)``.
The planar curve y is enclosed by the polygon of its tangent lines at K points and its
chord, each pushed outward by ε; ``ρ = (I − PᵀP)(γ − o)`` (of order τ³) by a box B.
Both containments are *verified* rather than assumed: on 2048 subintervals of [−r, r],
y's barycentric coordinates in one of the polygon's vertex triangles and ρ are enclosed
by the mean-value form with outward rounding (the coordinate that vanishes on a tangent
edge has a derivative that vanishes there, so ε of order κh² suffices). A polygon that
fails the check is not used (the joint then enters as the interval hull of its features
over the cell). The local polytopes depend on r only and are cached on a grid of radii
rounded up (a polytope for a larger r covers the smaller arc).

Joints a member reaches otherwise (a prismatic joint's q itself, a revolute q outside
a cos/sin) enter as interval boxes, and M needs no concavity in them: interval
evaluation covers the whole box. Units are the matrices' (kg·m² for M); q in rad or m.
"""

from __future__ import annotations

import functools
import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import casadi as ca
import numpy as np

from rctcert.prove import intervals as iv
from rctcert.prove.corners import diagonal_charge
from rctcert.prove.eig import lambda_min_point
from rctcert.prove.interpreter import IntervalFunction

TANGENTS = 2
"""Tangent points per arc (the polygon has TANGENTS + 1 vertices; 3^d combinations per
cell on d joints). Three tangents (4 vertices, median of 60 cells): ur5 0.969 of the
centre's λ_min on 0.4 rad cells instead of 0.965, panda 0.92 on 0.2 rad cells instead of
0.51, at (4/3)^d more combinations (4.2x on ur5, 5.6x on panda)."""
R_MAX = 1.0
"""Largest cell half-width (rad) given an arc polytope; wider cells take the hull (with
two tangents the check fails from about 0.9 rad: the hull then too)."""
R_MIN = 1e-9
"""Smallest: below, the hull of the features is as tight, and the polygon's floats
would underflow."""
SUBINTERVALS = 2048
"""Subintervals of [−r, r] on which an arc polytope's containment is verified."""
GRID = 2.0 ** (1.0 / 16.0)
"""Ratio of the grid of radii the cached polytopes are built for (r rounded up to it)."""
LOWER_ALPHAS = (0.75,)
"""Exponents of the joint-coordinate Gershgorin weights ``w_i = |A_ii|^{-α}`` for λ_min
(each certified, the best kept). On ur5's 0.2 rad cells 0.75 alone certified as much of
λ_min as 0.25, 0.5 and 0.75 together (median 0.9976) at a third of the eigenvalue work;
α = 0 (plain row sums) certified 0.986."""
UPPER_ALPHAS = (0.0,)
"""The same for λ_max: plain row sums of the radii were the best there (ur5, 0.4 rad
cells: 90th percentile of the bound over the true sup 1.087 against 1.17 for α = 0.75)."""
_O = np.array([1.0, 0.0, 1.0, 0.0])  # γ(0)


def plane(r: float) -> np.ndarray:
    """The plane P (2, 4) of an arc of half-width r: minimax fits of its odd and even parts.

    γ − o splits into an odd part (0, sin τ, 0, sin 2τ) and an even one
    (cos τ − 1, 0, cos 2τ − 1, 0). Each lies close to a line through 0 in its coordinate
    plane; P's rows are the directions that minimise the largest distance of the part
    from that line over [−r, r] (found on a grid of angles, in floating point: any rows
    will do for soundness, everything after is verified). Near the tangent γ'(0) the
    odd residual is of order r³/√5; the minimax direction cuts it about four times
    (Chebyshev: the best line through a cubic), which is what panda's σ needed (its
    vertex matrices' radii came mostly from this box).
    """
    tau = np.linspace(0.0, r, 513)
    odd = np.stack([np.sin(tau), np.sin(2 * tau)], -1)
    even = np.stack([np.cos(tau) - 1.0, np.cos(2 * tau) - 1.0], -1)
    rows = []
    for part, start in ((odd, math.atan2(2.0, 1.0)), (even, math.atan2(-4.0, -1.0))):
        best, best_phi = np.inf, start
        for width in (0.5, 0.05, 0.005, 0.0005):
            phis = best_phi + np.linspace(-width, width, 101)
            normals = np.stack([-np.sin(phis), np.cos(phis)], -1)  # ⊥ (cos φ, sin φ)
            worst = np.abs(part @ normals.T).max(axis=0)
            k = int(np.argmin(worst))
            if worst[k] < best:
                best, best_phi = float(worst[k]), float(phis[k])
        rows.append((math.cos(best_phi), math.sin(best_phi)))
    (t1, t2), (n1, n2) = rows
    return np.array([[0.0, t1, 0.0, t2], [n1, 0.0, n2, 0.0]])


# --------------------------------------------------------------------------- the lift

@dataclass(frozen=True)
class Lift:
    """A matrix function of q rewritten on the features of its revolute joints.

    Attributes:
        function: SX function ``(u (4n), q (n)) → A`` with ``A(u(q), q) = f(q)`` for
            ``u(q)`` the features of q (structurally the same graph as f's otherwise).
        lifted: Per joint, A is affine in its feature block, which it reaches (and
            does not reach q_j itself): the joints whose arcs get a polytope.
        raw: Per joint, A reaches q_j itself (enters as an interval box).
        half_turn: Per joint, A reaches neither q_j itself nor ``cos q_j, sin q_j``
            (only ``cos 2q_j, sin 2q_j``, or nothing of joint j): then f is π-periodic in
            q_j, exactly, since ``u_j(q_j + π)`` has the same double-angle entries.

    """

    function: ca.Function
    lifted: tuple[bool, ...]
    raw: tuple[bool, ...]
    half_turn: tuple[bool, ...]


_SX_UNARY: dict[int, Callable[[ca.SX], ca.SX]] = {
    ca.OP_NEG: lambda a: -a, ca.OP_SQ: lambda a: a * a, ca.OP_TWICE: lambda a: 2 * a,
    ca.OP_SIN: ca.sin, ca.OP_COS: ca.cos, ca.OP_SQRT: ca.sqrt, ca.OP_INV: lambda a: 1 / a,
    ca.OP_FABS: ca.fabs,
}
_SX_BINARY: dict[int, Callable[[ca.SX, ca.SX], ca.SX]] = {
    ca.OP_ADD: lambda a, b: a + b, ca.OP_SUB: lambda a, b: a - b,
    ca.OP_MUL: lambda a, b: a * b, ca.OP_DIV: lambda a, b: a / b, ca.OP_FMIN: ca.fmin,
    ca.OP_FMAX: ca.fmax,
}


def lift_function(fn: ca.Function) -> Lift | None:
    """Rewrite ``fn`` (one input q, one output) on per-joint trig features, if it pays.

    The SX program is replayed on fresh symbols, with ``cos q_j, sin q_j, cos 2q_j,
    sin 2q_j`` (2q_j as ``twice``, ``2·q_j`` or ``q_j + q_j``) replaced by feature symbols.
    A joint is *lifted* when the result reaches its features, not q_j itself, and the
    Hessian of A in its feature block is structurally zero (affine in the block: the
    soundness of the vertex argument rests on it). None when no joint is lifted or an
    operation is not one the interval interpreter evaluates.
    """
    if not fn.is_a("SXFunction") or fn.n_in() != 1 or fn.n_out() != 1:
        return None
    n = int(fn.nnz_in(0))
    q, u = ca.SX.sym("q", n), ca.SX.sym("u", 4 * n)
    work: dict[int, ca.SX] = {}
    tag: dict[int, tuple[int, int]] = {}  # slot -> (joint, multiple of q_j it holds)
    const: dict[int, float] = {}
    out = ca.SX(fn.sparsity_out(0))
    for k in range(fn.n_instructions()):
        op = fn.instruction_id(k)
        ins, outs = fn.instruction_input(k), fn.instruction_output(k)
        if op == ca.OP_OUTPUT:
            out.nz[outs[1]] = work[ins[0]]
            continue
        slot = outs[0]
        value: ca.SX | None = None
        t: tuple[int, int] | None = None
        c: float | None = None
        if op == ca.OP_CONST:
            c = float(fn.instruction_constant(k))
            value = ca.SX(c)
        elif op == ca.OP_INPUT:
            value, t = q[ins[1]], (int(ins[1]), 1)
        elif op == ca.OP_ASSIGN:
            value, t, c = work[ins[0]], tag.get(ins[0]), const.get(ins[0])
        elif op in (ca.OP_COS, ca.OP_SIN) and tag.get(ins[0], (0, 0))[1] in (1, 2):
            j, mult = tag[ins[0]]
            value = u[4 * j + (0 if op == ca.OP_COS else 1) + (2 if mult == 2 else 0)]
        elif op in _SX_UNARY:
            value = _SX_UNARY[op](work[ins[0]])
            if op == ca.OP_TWICE and tag.get(ins[0], (0, 0))[1] == 1:
                t = (tag[ins[0]][0], 2)
        elif op in _SX_BINARY:
            a, b = ins[0], ins[1]
            value = _SX_BINARY[op](work[a], work[b])
            if op == ca.OP_ADD and a == b and tag.get(a, (0, 0))[1] == 1:
                t = (tag[a][0], 2)
            elif op == ca.OP_MUL and (const.get(a) == 2.0 or const.get(b) == 2.0):
                x = b if const.get(a) == 2.0 else a
                if tag.get(x, (0, 0))[1] == 1:
                    t = (tag[x][0], 2)
        else:
            return None
        work[slot] = value
        if t is None:
            tag.pop(slot, None)
        else:
            tag[slot] = t
        if c is None:
            const.pop(slot, None)
        else:
            const[slot] = c
    flat = ca.vec(out)
    raw = tuple(bool(x) for x in ca.which_depends(flat, q, 1, False))
    feat = [bool(x) for x in ca.which_depends(flat, u, 1, False)]
    lifted = []
    for j in range(n):
        block = u[4 * j:4 * j + 4]
        uses = any(feat[4 * j:4 * j + 4])
        affine = uses and not raw[j] and ca.jacobian(ca.jacobian(flat, block), block).nnz() == 0
        lifted.append(bool(affine))
    if not any(lifted):
        return None
    half = tuple(not (raw[j] or feat[4 * j] or feat[4 * j + 1]) for j in range(n))
    return Lift(ca.Function(fn.name() + "_lifted", [u, q], [out], {"cse": True}),
                tuple(lifted), raw, half)


def depends(fn: ca.Function) -> tuple[int, ...]:
    """The joints a function of q (one input, one output) structurally depends on."""
    reached = fn.which_depends(fn.name_in(0), [fn.name_out(0)], 1, False)
    return tuple(i for i, d in enumerate(reached) if d)


def half_turns(functions: Sequence[ca.Function], n: int) -> tuple[bool, ...]:
    """Per joint, whether every function of q (n) is π-periodic in it, read from its graph.

    A function π-periodic in q_j: its lifted graph reaches q_j only through ``cos 2q_j,
    sin 2q_j`` (:attr:`Lift.half_turn`: a body whose centre of mass is on the joint axis
    and whose inertia is rotated by it enters M so, e.g. ur5's last link), or not at
    all. A structural fact of the graph, never a numerical one; a function that does not
    lift is π-periodic only in the joints it does not reach. The search covers half a
    turn of such a joint (:func:`~rctcert.prove.bnb.search_box`); so do the velocity
    constants (linear in ∂M, π-periodic with M) and ‖w‖ (its pieces each are).
    """
    out = (True,) * n
    for fn in functions:
        lf = lift_function(fn)
        if lf is not None:
            half = lf.half_turn
        else:  # π-periodic where it does not reach the joint at all
            reached = depends(fn)
            half = tuple(j not in reached for j in range(n))
        out = tuple(a and b for a, b in zip(out, half, strict=True))
    return out


def features(q: np.ndarray) -> np.ndarray:
    """``(cos q, sin q, cos 2q, sin 2q)`` per joint, flattened (…, 4n), floating point."""
    q = np.asarray(q, float)
    f = np.stack([np.cos(q), np.sin(q), np.cos(2 * q), np.sin(2 * q)], axis=-1)
    return f.reshape(*q.shape[:-1], 4 * q.shape[-1])


# --------------------------------------------------------------------------- the arcs

def _gamma(tlo: np.ndarray, thi: np.ndarray) -> tuple[iv.Pair, iv.Pair]:
    """Enclosures of γ and γ' over [tlo, thi] (each (…, 4) lo/hi)."""
    c, s = iv.cos(tlo, thi), iv.sin(tlo, thi)
    c2, s2 = iv.cos(2 * tlo, 2 * thi), iv.sin(2 * tlo, 2 * thi)  # 2t exact
    g = (np.stack([c[0], s[0], c2[0], s2[0]], -1), np.stack([c[1], s[1], c2[1], s2[1]], -1))
    d = (np.stack([-s[1], c[0], -2 * s2[1], 2 * c2[0]], -1),
         np.stack([-s[0], c[1], -2 * s2[0], 2 * c2[1]], -1))
    return g, d


def _dot(a: iv.Pair, b: iv.Pair) -> iv.Pair:
    """Σ a_k b_k over the last axis, outward rounded."""
    lo, hi = iv.mul(a[0][..., 0], a[1][..., 0], b[0][..., 0], b[1][..., 0])
    for k in range(1, a[0].shape[-1]):
        plo, phi = iv.mul(a[0][..., k], a[1][..., k], b[0][..., k], b[1][..., k])
        lo, hi = iv.add(lo, hi, plo, phi)
    return lo, hi


def _mean_value(fun: iv.Pair, const: iv.Pair, g_mid: iv.Pair, d_box: iv.Pair, half: float
                ) -> iv.Pair:
    """Enclosure of ``fun·γ(τ) + const`` over each subinterval, by the mean-value form.

    ``g_mid``: γ at the subintervals' midpoints, ``d_box``: γ' over them (S, 4) each;
    ``half``: an upper bound of their half-widths. ``fun`` (4,), ``const`` scalar.
    """
    f = (np.broadcast_to(fun[0], g_mid[0].shape), np.broadcast_to(fun[1], g_mid[0].shape))
    lo, hi = iv.add(*_dot(f, g_mid), *const)
    slo, shi = _dot(f, d_box)
    w = iv.up(np.maximum(np.abs(slo), np.abs(shi)) * half)
    return iv.add(lo, hi, -w, w)


def _polygon(r: float, tangents: int, eps: float, p_rows: np.ndarray) -> np.ndarray:
    """Floating-point vertices (L, 2) of y's tangent-and-chord polygon pushed out by eps."""
    taus = np.linspace(-r, r, tangents)
    g = np.stack([np.cos(taus), np.sin(taus), np.cos(2 * taus), np.sin(2 * taus)], -1)
    d = np.stack([-np.sin(taus), np.cos(taus), -2 * np.sin(2 * taus), 2 * np.cos(2 * taus)], -1)
    y, dy = (g - _O) @ p_rows.T, d @ p_rows.T
    y_end = (np.array([[np.cos(r), -np.sin(r), np.cos(2 * r), -np.sin(2 * r)],
                       [np.cos(r), np.sin(r), np.cos(2 * r), np.sin(2 * r)]]) - _O) @ p_rows.T
    inner = 0.5 * (y_end[0] + y_end[1])  # the chord's midpoint: inside every tangent
    lines = []  # (normal n, offset e): inside is n·y ≥ e
    for p, t in zip(y, dy, strict=True):
        nrm = np.array([-t[1], t[0]])
        nrm = nrm if nrm @ (inner - p) > 0 else -nrm
        lines.append((nrm / np.linalg.norm(nrm), p))
    chord = y_end[1] - y_end[0]
    nrm = np.array([-chord[1], chord[0]])
    nrm = nrm if nrm @ (0.0 - y_end[0]) > 0 else -nrm  # towards y(0) = 0, off the chord
    chord_line = (nrm / np.linalg.norm(nrm), y_end[0])
    ring = [chord_line, *lines, chord_line]
    verts = []
    for (n1, p1), (n2, p2) in itertools.pairwise(ring):
        a = np.array([n1, n2])
        verts.append(np.linalg.solve(a, [n1 @ p1 - eps, n2 @ p2 - eps]))
    return np.array(verts)


def _interval(x: float) -> iv.Pair:
    return np.array(x), np.array(x)


def _barycentric(tri: np.ndarray, p_rows: np.ndarray) -> tuple[iv.Pair, iv.Pair]:
    """Interval functionals (3, 4) and constants (3,) with λ_a(τ) = ℓ_a·γ(τ) + κ_a exactly.

    λ are the barycentric coordinates of y = P(γ − o) in the float triangle ``tri``
    (3, 2), by Cramer's rule: for the vertices (a, b, c) cycled,
    ``λ_a = (b − y) × (c − y) / D`` with ``D = (b − a) × (c − a)`` (the same for every
    cycle), and ``(b − y) × (c − y) = b × c + y_x (b_y − c_y) + y_y (c_x − b_x)``, linear
    in y, hence in γ. Every difference and product is an outward-rounded interval.

    Raises:
        ValueError: The triangle is degenerate (D's enclosure contains 0).

    """
    x, y = tri[:, 0], tri[:, 1]

    def cross(a: int, b: int, c: int) -> iv.Pair:  # (b − a) × (c − a)
        bx, by = iv.sub(*_interval(x[b]), *_interval(x[a])), iv.sub(*_interval(y[b]),
                                                                    *_interval(y[a]))
        cx, cy = iv.sub(*_interval(x[c]), *_interval(x[a])), iv.sub(*_interval(y[c]),
                                                                    *_interval(y[a]))
        return iv.sub(*iv.mul(*bx, *cy), *iv.mul(*cx, *by))

    det = cross(0, 1, 2)
    if det[0] <= 0 <= det[1]:
        raise ValueError("degenerate triangle")
    po = iv.matmul(p_rows, p_rows, _O[:, None], _O[:, None])  # P o, (2, 1)
    f_lo, f_hi, c_lo, c_hi = np.empty((3, 4)), np.empty((3, 4)), np.empty(3), np.empty(3)
    for a in range(3):
        b, c = (a + 1) % 3, (a + 2) % 3
        coef_x = iv.sub(*_interval(y[b]), *_interval(y[c]))
        coef_y = iv.sub(*_interval(x[c]), *_interval(x[b]))
        bxc = iv.sub(*iv.mul(*_interval(x[b]), *_interval(y[c])),
                     *iv.mul(*_interval(x[c]), *_interval(y[b])))
        for k in range(4):  # coef·P e_k
            f_lo[a, k], f_hi[a, k] = iv.add(*iv.mul(*coef_x, *_interval(p_rows[0, k])),
                                            *iv.mul(*coef_y, *_interval(p_rows[1, k])))
        cpo = iv.add(*iv.mul(*coef_x, po[0][0, 0], po[1][0, 0]),
                     *iv.mul(*coef_y, po[0][1, 0], po[1][1, 0]))
        c_lo[a], c_hi[a] = iv.div(*iv.sub(*bxc, *cpo), *det)
        f_lo[a], f_hi[a] = iv.div(f_lo[a], f_hi[a], np.full(4, det[0]), np.full(4, det[1]))
    return (f_lo, f_hi), (c_lo, c_hi)


@functools.lru_cache(maxsize=256)
def arc_polytope(r: float, tangents: int = TANGENTS) -> tuple[np.ndarray, np.ndarray] | None:
    """Vertex boxes (lo, hi), each (L, 4), whose convex hull contains γ([−r, r]).

    Verified as the module docstring says; None if the check fails (too wide an arc).
    """
    if not R_MIN <= r <= R_MAX:
        return None
    s = SUBINTERVALS
    edges = np.linspace(-r, r, s + 1)  # the ends exactly ±r
    tlo, thi = edges[:-1], edges[1:]
    mid = 0.5 * tlo + 0.5 * thi
    half = float(iv.up(np.max(np.maximum(thi - mid, mid - tlo))))
    g_mid, _ = _gamma(mid, mid)
    _, d_box = _gamma(tlo, thi)
    # the residual ρ = Π(γ − o), Π = I − PᵀP as an interval matrix
    p_rows = plane(r)
    ptp = iv.matmul(p_rows.T.copy(), p_rows.T.copy(), p_rows, p_rows)
    pi_lo, pi_hi = iv.sub(np.eye(4), np.eye(4), *ptp)
    res_lo, res_hi = np.empty(4), np.empty(4)
    for k in range(4):
        row = (pi_lo[k], pi_hi[k])
        lo, hi = _mean_value(row, iv.neg(*_dot(row, (_O, _O))), g_mid, d_box, half)
        res_lo[k], res_hi[k] = lo.min(), hi.max()
    kappa = 4.2  # ≥ |y''| = |P γ''| ≤ |γ''| = √17 (orthonormal rows); sizes ε only
    eps = 4.0 * kappa * (2 * half) ** 2 + 1e-13
    for _ in range(6):
        verts = _polygon(r, tangents, eps, p_rows)
        ok = np.zeros(s, dtype=bool)
        for tri in itertools.combinations(range(len(verts)), 3):
            try:
                fun, con = _barycentric(verts[list(tri)], p_rows)
            except ValueError:
                continue
            inside = np.ones(s, dtype=bool)
            for a in range(3):
                lo, _ = _mean_value((fun[0][a], fun[1][a]), (con[0][a], con[1][a]),
                                    g_mid, d_box, half)
                inside &= lo >= 0
            ok |= inside
        if ok.all():
            break
        eps *= 4.0
    else:
        return None
    # V_j = o + Pᵀ Q_j (interval) + B
    v_lo, v_hi = iv.matmul(verts, verts, p_rows, p_rows)
    v_lo, v_hi = iv.add(v_lo, v_hi, _O[None], _O[None])
    return iv.add(v_lo, v_hi, res_lo[None], res_hi[None])


# --------------------------------------------------------------------------- the bound

def grid_radius(r: float) -> float:
    """The smallest radius of the cache grid (powers of :data:`GRID`) that is ≥ r."""
    k = math.ceil(math.log(r) / math.log(GRID))
    while GRID ** k < r:
        k += 1
    return float(GRID ** k)


def _rotate(c: np.ndarray, box: iv.Pair) -> iv.Pair:
    """``R(c)·[v]`` for N centres c and local boxes (N, L, 4): ``u(c + τ) = R(c) γ(τ)``."""
    cc, sc = iv.cos(c, c), iv.sin(c, c)
    c2, s2 = iv.cos(2 * c, 2 * c), iv.sin(2 * c, 2 * c)  # 2c is exact
    lo, hi = box
    out_lo, out_hi = np.empty_like(lo), np.empty_like(hi)
    for (co, si), (a, b) in (((cc, sc), (0, 1)), ((c2, s2), (2, 3))):
        co = (co[0][:, None], co[1][:, None])
        si = (si[0][:, None], si[1][:, None])
        xa, xb = (lo[..., a], hi[..., a]), (lo[..., b], hi[..., b])
        out_lo[..., a], out_hi[..., a] = iv.sub(*iv.mul(*co, *xa), *iv.mul(*si, *xb))
        out_lo[..., b], out_hi[..., b] = iv.add(*iv.mul(*si, *xa), *iv.mul(*co, *xb))
    return out_lo, out_hi


def _hull(lo: np.ndarray, hi: np.ndarray) -> iv.Pair:
    """Interval hull (N, 4) of the features over [lo, hi] (N,)."""
    c, s = iv.cos(lo, hi), iv.sin(lo, hi)
    c2, s2 = iv.cos(iv.down(2 * lo), iv.up(2 * hi)), iv.sin(iv.down(2 * lo), iv.up(2 * hi))
    return (np.stack([c[0], s[0], c2[0], s2[0]], -1), np.stack([c[1], s[1], c2[1], s2[1]], -1))


def charged(mid: np.ndarray, rad: np.ndarray, sign: float, alphas: tuple[float, ...]
             ) -> np.ndarray:
    """Certified bound of sign·λ_min(sign·A) over ``|A − mid| ≤ rad`` (…, n, n).

    ``A ⪰ mid − D`` (``⪯ mid + D``) with ``D = diag((rad·w)_i / w_i)`` for any w > 0
    (scaled diagonal dominance), ``w_i = |mid_ii|^{-α}`` for each α in ``alphas``, the
    best kept; the diagonal of ``mid ∓ D`` is rounded outward before the point bound.
    """
    n = mid.shape[-1]
    diag = np.maximum(np.abs(np.diagonal(mid, axis1=-2, axis2=-1)), 1e-300)
    best = np.full(mid.shape[:-2], -np.inf)
    ii = np.arange(n)
    flat_mid = (sign * mid).reshape(-1, n, n)
    flat_rad = rad.reshape(-1, n, n)
    flat_diag = diag.reshape(-1, n)
    for alpha in alphas:
        w = flat_diag ** -alpha
        dd = diagonal_charge(flat_rad, w)
        b = flat_mid.copy()
        b[:, ii, ii] = iv.down(b[:, ii, ii] - dd)
        best = np.maximum(best, lambda_min_point(b).reshape(best.shape))
    return best


class LiftBounder:
    """Per-cell eigenvalue bounds of one matrix function by trigonometric lifting.

    Args:
        lift: The function's :class:`Lift`.
        active: The joints the cells live in (their order is the cells' columns).
        revolute: Per joint, revolute.
        tangents: Tangent points per arc polytope (:data:`TANGENTS`).
        vertex: Per active joint, whether its arc gets a polytope (default: lifted and
            revolute). Several functions evaluated on one set of vertex combinations
            (:mod:`rctcert.prove.pencil`) share one, which must be within each one's
            default: a function is affine in those blocks only.

    """

    def __init__(self, lift: Lift, active: tuple[int, ...], revolute: tuple[bool, ...],
                 tangents: int = TANGENTS, vertex: tuple[bool, ...] | None = None):
        self.lift = lift
        self.active = tuple(active)
        self.n = len(lift.lifted)
        self.tangents = tangents
        self.vertex = (tuple(lift.lifted[j] and revolute[j] for j in self.active)
                       if vertex is None else tuple(vertex))
        self._fn = IntervalFunction(lift.function)

    def _joint(self, k: int, c: np.ndarray, r: np.ndarray) -> tuple[iv.Pair, np.ndarray]:
        """The options (N, L, 4) of active joint k's features, and where they are a hull.

        A joint without vertices (not lifted) has one option, its features' interval
        hull; a lifted joint whose arc got no polytope (wider than :data:`R_MAX`) has its
        hull as every option.
        """
        size = len(c)
        lo, hi = iv.down(c - r), iv.up(c + r)
        if not self.vertex[k]:
            h = _hull(lo, hi)
            return (h[0][:, None], h[1][:, None]), np.ones(size, dtype=bool)
        ell = self.tangents + 1
        out_lo, out_hi = np.empty((size, ell, 4)), np.empty((size, ell, 4))
        grid = np.array([grid_radius(float(x)) if x > 0 else 0.0 for x in r])
        done = np.zeros(size, dtype=bool)
        local_lo, local_hi = np.empty((size, ell, 4)), np.empty((size, ell, 4))
        for rg in np.unique(grid):  # each cell's local polytope, then one rotation for all
            rows = grid == rg
            poly = arc_polytope(float(rg), self.tangents) if rg > 0 else None
            if poly is None:
                continue
            local_lo[rows], local_hi[rows] = poly
            done[rows] = True
        if done.any():
            out_lo[done], out_hi[done] = _rotate(c[done], (local_lo[done], local_hi[done]))
        if not done.all():  # too wide an arc: the hull, as every option
            h = _hull(lo[~done], hi[~done])
            out_lo[~done], out_hi[~done] = h[0][:, None], h[1][:, None]
        return (out_lo, out_hi), ~done

    def options(self, centre: np.ndarray, radius: np.ndarray) -> list[tuple[iv.Pair, np.ndarray]]:
        """Per active joint, its feature options over the cells and where they are a hull."""
        return [self._joint(k, centre[:, k], radius[:, k]) for k in range(len(self.active))]

    def matrices(self, options: list[tuple[iv.Pair, np.ndarray]], centre: np.ndarray,
                 radius: np.ndarray) -> iv.Pair:
        """The function's interval matrices (N, C, n, n) at every vertex combination.

        The combinations are ``np.indices`` of the options' counts in C order; each matrix
        is enclosed with the joints' feature options and the raw joints' boxes, and
        intersected with its transpose (the exact matrix is symmetric).
        """
        size, n = centre.shape[0], self.n
        a_lo, a_hi = self.values(options, centre, radius)
        a_lo = a_lo.reshape(size, -1, n, n)
        a_hi = a_hi.reshape(size, -1, n, n)
        return (np.maximum(a_lo, np.swapaxes(a_lo, -1, -2)),
                np.minimum(a_hi, np.swapaxes(a_hi, -1, -2)))

    def values(self, options: list[tuple[iv.Pair, np.ndarray]], centre: np.ndarray,
               radius: np.ndarray) -> iv.Pair:
        """The function's output enclosures (N, C, m) at every vertex combination.

        m the output's size (column-major, as :class:`IntervalFunction` gives it); the
        combinations as in :meth:`matrices`. Any output shape (a vector: gravity).
        """
        size, n = centre.shape[0], self.n
        counts = [o[0][0].shape[1] for o in options]
        combos = np.indices(counts).reshape(len(counts), -1).T  # (C, d)
        c_n = len(combos)
        u_lo = np.tile(features(np.zeros(n)), (size, c_n, 1))
        u_hi = u_lo.copy()
        q_lo, q_hi = np.zeros((size, c_n, n)), np.zeros((size, c_n, n))
        for k, j in enumerate(self.active):
            (o_lo, o_hi), _ = options[k]
            u_lo[:, :, 4 * j:4 * j + 4] = o_lo[:, combos[:, k]]
            u_hi[:, :, 4 * j:4 * j + 4] = o_hi[:, combos[:, k]]
            q_lo[:, :, j] = iv.down(centre[:, k] - radius[:, k])[:, None]
            q_hi[:, :, j] = iv.up(centre[:, k] + radius[:, k])[:, None]
        [(a_lo, a_hi)] = self._fn((u_lo.reshape(-1, 4 * n), u_hi.reshape(-1, 4 * n)),
                                  (q_lo.reshape(-1, n), q_hi.reshape(-1, n)))
        return a_lo.reshape(size, c_n, -1), a_hi.reshape(size, c_n, -1)

    def at(self, centre: np.ndarray) -> np.ndarray:
        """The function at the points ``centre`` (N, d; other joints at 0), floating point."""
        q = np.zeros((centre.shape[0], self.n))
        q[:, list(self.active)] = centre
        u = features(q)
        [(a_lo, a_hi)] = self._fn((u, u), (q, q))
        return (0.5 * a_lo + 0.5 * a_hi).reshape(-1, self.n, self.n)

    def shares(self, values: list[np.ndarray], options: list[tuple[iv.Pair, np.ndarray]],
               radius: np.ndarray) -> np.ndarray:
        """Per cell and joint, how much its vertex choice moves the bound (N, d).

        ``values`` (N, C each): per-combination quantities whose minimum is the bound.
        A joint taken as its hull: a lifted one (an arc too wide for a polytope) is split
        first, the widest first; one that is not lifted by its width relative to the
        widest joint, times the largest spread (any positive share would be sound).
        """
        size, d = radius.shape
        counts = [o[0][0].shape[1] for o in options]
        split = np.zeros((size, d))
        for v in values:  # per joint: the best minus the worst of its options' minima
            t = v.reshape(size, *counts)
            for k in range(d):
                axes = tuple(a + 1 for a in range(d) if a != k)
                per = t.min(axis=axes) if axes else t
                spread = per.max(axis=1) - per.min(axis=1)
                split[:, k] = np.maximum(split[:, k], np.nan_to_num(spread, posinf=1e300))
        top = np.maximum(split.max(axis=1), 1e-300)
        widest = np.maximum(radius.max(axis=1), 1e-300)
        for k in range(d):
            hull = options[k][1]
            if self.vertex[k]:
                split[hull, k] = 1e300 * radius[hull, k] / widest[hull]
            else:
                split[:, k] = np.maximum(split[:, k], top * radius[:, k] / widest)
        return np.where(radius > 0, split, 0.0)

    def __call__(self, centre: np.ndarray, radius: np.ndarray, *, lower: bool = True,
                 upper: bool = True) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(lam_min, lam_max, split)`` over the cells ``centre ± radius`` (N, d).

        lam_min: certified lower bounds of λ_min (−inf if ``lower`` is False); lam_max:
        upper bounds of λ_max (+inf if ``upper`` is False); split (N, d): per joint, how
        much its vertex choice moves the bound (for the search only).
        """
        centre, radius = np.atleast_2d(centre), np.atleast_2d(radius)
        size = centre.shape[0]
        opts = self.options(centre, radius)
        a_lo, a_hi = self.matrices(opts, centre, radius)
        mid, rad = iv.mid_rad(a_lo, a_hi)
        bad = np.asarray(~(np.isfinite(a_lo) & np.isfinite(a_hi)).all(axis=(-1, -2)))
        mid = np.where(bad[..., None, None], 0.0, mid)  # certifies nothing: see below
        rad = np.where(bad[..., None, None], 0.0, rad)
        lam_min, lam_max = np.full(size, -np.inf), np.full(size, np.inf)
        values = []
        if lower:
            low = np.where(bad, -np.inf, charged(mid, rad, 1.0, LOWER_ALPHAS))  # (N, C)
            lam_min = low.min(axis=1)
            values.append(low)
        if upper:
            high = np.where(bad, np.inf, -charged(mid, rad, -1.0, UPPER_ALPHAS))
            lam_max = high.max(axis=1)
            values.append(-high)
        return lam_min, lam_max, self.shares(values, opts, radius)
