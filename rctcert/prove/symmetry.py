"""Symmetries of a searched quantity over q, proven from its graph, and the domain they leave.

Many arms are symmetric: on ur5, ``M(−q₂, −q₃, π − q₄, −q₅, −q₆) = S M(q) S`` with S a
diagonal sign matrix, and so are q₂ ↦ q₂ + π and (q₅ + π, −q₆). Such a map T leaves every
eigenvalue and norm of M unchanged, so a search over q needs only one of q and Tq: each
map halves the box it has to cover. This module proves those maps from the graph and
builds the smaller box (the *fundamental domain*); :func:`rctcert.prove.bnb.search_box`
uses it, :mod:`rctcert.prove.recheck` redoes it.

**The maps.** Per revolute joint, one of four actions on q_j: ``id``, ``neg`` (−q_j),
``shift`` (q_j + π) and ``refl`` (π − q_j). Each multiplies the joint's features
``u_j = (cos q_j, sin q_j, cos 2q_j, sin 2q_j)`` by fixed signs (:data:`FEATURE_SIGNS`).

**The proof** (:func:`member_symmetries`). A lifted matrix function (:class:`Lift`) is
multi-affine in the feature blocks, ``A(u) = Σ_α c_α Π_j u_{j,α_j}`` with α_j ∈ {0..4}
(0: the block's constant term). Since 1, cos, sin, cos 2·, sin 2· are linearly
independent, the c_α are the function's trigonometric coefficients, unique. They are
enclosed exactly as the function is: on the grid of ``5^d`` points where each block is 0
or a unit vector, ``A(grid β) = Σ_{α ≤ β} c_α``, so one interval evaluation of the graph at
the grid (outward rounded) and a Möbius difference per axis enclose every c_α. Under a
map, ``A(Tu) = Σ_α π_α(T) c_α Π u`` with π_α(T) = ±1 the product of the features' signs;
so ``E(q) = A(Tu) − S A(u) S`` has the coefficients ``c_α,ik (π_α − S_i S_k)``: zero
where the parity agrees, ``±2 c_α,ik`` where not. Every |feature| ≤ 1, hence

    |E_ik(q)| ≤ Δ_ik = 2 Σ_{α : π_α(T) ≠ S_i S_k} |c_α,ik|   for every q,

rounded up. A map is *a symmetry* when every coefficient above :data:`SIGNIFICANT` of the
largest has the parity of its entry (the signs S_i then follow from the entries, and must
be consistent); its Δ is not zero in general (a URDF's rpy = π/2 is a float, and the
coefficients that vanish in exact arithmetic come out ~1e-17), and the bound pays it:
``|λ(M(q)) − λ(M(Tq))| ≤ ‖E(q)‖₂ ≤ ‖Δ‖`` for every eigenvalue (Weyl) and for the norm.
Which maps are tried is a search; what is claimed of a map rests only on the enclosure.

**The domain** (:func:`reduce`). Each joint of the searched box is a *period* (a full
turn, or half a turn where the graphs prove π-periodicity; :func:`~rctcert.prove.lift.half_turns`),
an *arc* of one, or a fixed interval. A step (T, j) halves joint j's arc [a, c], keeping
[a, m] (or [m, c]), when T maps the other half onto the kept one and every other joint's
set onto itself (mod the period). Then every q of the box, by induction over the steps,
has a word of the maps taking it into the last box, and

    sup_box F ≤ sup_domain F + Σ_steps ‖Δ_T‖       (the inf alike, with −).

The steps are chosen by a breadth-first search over the reachable boxes (the deepest
wins). ur5's M: the box of q₂..q₆ shrinks 8× (on top of the half turn of q₆).

Velocity constants (:func:`velocity_symmetries`): a map of M_m is one of the velocity
matrix if the velocities follow: ``∂_k M(Tq) = P_k (S D_k(q) S + ∂_k E)`` (P_k = −1 where T
negates q_k), so ``Ṁ(Tq, v) = S Ṁ(q, Pv) S + …``; for C (Christoffel symbols) that holds
with ``v ↦ c S v`` when ``P_j S_j = c`` on every joint the term depends on. The velocity
box must be closed under the map (it is a box centred at 0). Units: those of the
matrices; q in rad.
"""

from __future__ import annotations

import functools
import itertools
from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction

import casadi as ca
import numpy as np

from rctcert.prove import intervals as iv
from rctcert.prove.interpreter import IntervalFunction
from rctcert.prove.lift import depends, lift_function

ACTIONS = ("id", "neg", "shift", "refl")
"""What a map does to one joint: q, −q, q + π, π − q."""
_BITS = {"id": (0, 0), "neg": (1, 0), "shift": (0, 1), "refl": (1, 1)}  # (negates, adds π)
FEATURE_SIGNS = {a: (1 - 2 * b, 1 - 2 * ((n + b) % 2), 1, 1 - 2 * n)
                 for a, (n, b) in _BITS.items()}
"""Per action, the signs it puts on (cos q, sin q, cos 2q, sin 2q)."""
SIGNIFICANT = 1e-12
"""A coefficient below this fraction of the function's largest is not asked to match a
map's parity (it goes into the map's defect Δ instead, which the bound pays)."""
MAX_DEFECT = 1e-6
"""A map whose ‖Δ‖ exceeds this fraction of the function's largest coefficient is not
used (never a soundness matter: Δ is paid in full; a large Δ would only loosen)."""
BEAM = 256
"""Boxes kept per depth of :func:`reduce`'s breadth-first search (the first found): bounds
its cost for large groups (ur5's M reaches 8, 26 and 32 boxes at depths 1–3)."""
MAX_JOINTS = 7
"""Most joints a function may depend on for its symmetries to be searched: the grid has
5^d points (78 125 at 7) and the candidates 4^d. Beyond, no reduction (the search covers
the whole box, as it would without this module)."""


def _up(x: float) -> float:
    """A float ≥ the real result of the one operation that gave x (outward, one step)."""
    return float(iv.up(np.array(x)))


def _down(x: float) -> float:
    """A float ≤ the real result of the one operation that gave x."""
    return float(iv.down(np.array(x)))


def _derivative_signs(actions: Sequence[str]) -> np.ndarray:
    return np.array([-1.0 if _BITS[a][0] else 1.0 for a in actions])


@dataclass(frozen=True)
class Symmetry:
    """A proven symmetry of a searched quantity F.

    Attributes:
        actions: Per joint (all n), one of :data:`ACTIONS`.
        defect: ``|F(q) − F(Tq)| ≤ defect`` for every q (rounded up; often 0), or with
            ``relative``: ``F(q) ≤ (1 + relative) F(Tq) + defect`` both ways (a ratio of
            matrices, :func:`pencil_symmetries`).
        relative: See ``defect``; 0 for an additive defect.

    """

    actions: tuple[str, ...]
    defect: float
    relative: float = 0.0

    def widen(self, x: float) -> float:
        """An upper bound of F(q) from an upper bound x of F(Tq), rounded up.

        ``max(x, (1 + relative) x + defect)``: the larger of the two covers a point the
        step does not map as well as one it does.
        """
        if self.relative == 0.0:
            return x if self.defect == 0.0 else _up(x + self.defect)
        return max(x, _up(_up(x + _up(self.relative * x)) + self.defect))

    def apply(self, q: np.ndarray) -> np.ndarray:
        """T(q), all n joints (floating point)."""
        q = np.array(q, dtype=float)
        for j, a in enumerate(self.actions):
            neg, shift = _BITS[a]
            q[..., j] = (-q[..., j] if neg else q[..., j]) + (np.pi if shift else 0.0)
        return q

    def signs(self) -> np.ndarray:
        """P: −1 where the map negates q_j (its derivative), +1 elsewhere."""
        return _derivative_signs(self.actions)

    def describe(self) -> str:
        """E.g. ``"q2 → −q2, q4 → π − q4"`` (joints counted from 1)."""
        text = {"neg": "−q{0}", "shift": "q{0} + π", "refl": "π − q{0}"}
        return ", ".join(f"q{j + 1} → " + text[a].format(j + 1)
                         for j, a in enumerate(self.actions) if a != "id") or "identity"


@dataclass(frozen=True)
class MemberMap:
    """A map of one matrix function: ``A(Tq) = S A(q) S + E(q)``, ``|E| ≤ delta``.

    Attributes:
        actions: Per joint (all n).
        signs: S (n), ±1.
        delta: Δ (n, n), entrywise bounds of E over every q.

    """

    actions: tuple[str, ...]
    signs: tuple[float, ...]
    delta: np.ndarray


# --------------------------------------------------------------------------- coefficients

def coefficients(fn: ca.Function, joints: Sequence[int]) -> tuple[np.ndarray, np.ndarray]:
    """Enclosures ``(lo, hi)`` of the trigonometric coefficients of a lifted function.

    Args:
        fn: A lifted function ``(u (4n), q (n)) → A`` (:attr:`Lift.function`), affine in
            the feature block of every joint in ``joints`` and independent of the others.
        joints: Those joints (d of them).

    Returns:
        Arrays of shape ``(5,)*d + (m, m)`` (A is m × m): index α_k = 0 the constant of joint
        ``joints[k]``'s block, 1..4 the coefficient of its cos q, sin q, cos 2q, sin 2q.

    """
    n, m = int(fn.nnz_in(1)), int(fn.size1_out(0))
    d = len(joints)
    grid = np.indices((5,) * d).reshape(d, -1).T  # (5^d, d), C order
    u = np.zeros((len(grid), 4 * n))
    for k, j in enumerate(joints):
        on = grid[:, k] > 0
        u[np.flatnonzero(on), 4 * j + grid[on, k] - 1] = 1.0
    (lo, hi), = IntervalFunction(fn).points(u, np.zeros((len(grid), n)))
    shape = (5,) * d + (m, m)
    # CasADi's entries are column-major: entry (i, j) at i + m j
    lo = np.swapaxes(lo.reshape(len(grid), m, m), 1, 2).reshape(shape)
    hi = np.swapaxes(hi.reshape(len(grid), m, m), 1, 2).reshape(shape)
    # An entry that does not reach a feature (structurally) has no coefficient of it:
    # exactly 0, where the differences below would leave ± the values' widths.
    u_sym, q_sym = ca.SX.sym("u", 4 * n), ca.SX.sym("q", n)
    reach = np.zeros((m * m, 4 * n), dtype=bool)
    rows, cols = ca.jacobian(ca.vec(fn(u_sym, q_sym)), u_sym).sparsity().get_triplet()
    reach[rows, cols] = True
    reach = np.swapaxes(reach.reshape(m, m, 4 * n), 0, 1)  # [i, j] of the column-major e
    for axis in range(d):  # c[.., i, ..] = a[.., i, ..] − a[.., 0, ..] (i ≥ 1)
        lo, hi = np.moveaxis(lo, axis, 0), np.moveaxis(hi, axis, 0)
        base_lo, base_hi = lo[0], hi[0]
        d_lo, d_hi = _sub(lo[1:], hi[1:], base_lo[None], base_hi[None])
        lo = np.concatenate([base_lo[None], d_lo])
        hi = np.concatenate([base_hi[None], d_hi])
        lo, hi = np.moveaxis(lo, 0, axis), np.moveaxis(hi, 0, axis)
    for k, j in enumerate(joints):
        for f in range(4):
            away = ~reach[:, :, 4 * j + f]  # (m, m)
            index = (slice(None),) * k + (f + 1,)
            lo[index] = np.where(away, 0.0, lo[index])
            hi[index] = np.where(away, 0.0, hi[index])
    return lo, hi


def _exact_or(x: np.ndarray, y: np.ndarray, up: bool) -> np.ndarray:
    """The difference x − y, exact where the float one is (TwoSum's error 0), else outward.

    Keeps exact zeros (0 − 0, x − x) exact, so that a coefficient that is zero in the
    graph's arithmetic stays 0 rather than ±1 subnormal.
    """
    s = x - y
    bb = s - x
    err = (x - (s - bb)) + (-y - bb)
    with np.errstate(invalid="ignore"):
        exact = (err == 0) & np.isfinite(s)
    return np.where(exact, s, iv.up(s) if up else iv.down(s))


def _sub(alo: np.ndarray, ahi: np.ndarray, blo: np.ndarray, bhi: np.ndarray) -> iv.Pair:
    """[alo, ahi] − [blo, bhi], outward, exact where the float ends are."""
    return _exact_or(alo, bhi, False), _exact_or(ahi, blo, True)


def _parity_matrix(d: int) -> np.ndarray:
    """L (5^d, 2d) over GF(2): the parity of coefficient α under action bits x is L_α·x.

    x = (negates_1, adds_π_1, …): cos q flips with adding π, sin q with either alone,
    cos 2q never, sin 2q with negating (:data:`FEATURE_SIGNS`).
    """
    per = np.array([[0, 0], [0, 1], [1, 1], [0, 0], [1, 0]], dtype=np.int64)  # α_j → (a, b)
    grid = np.indices((5,) * d).reshape(d, -1).T
    return per[grid].reshape(len(grid), 2 * d)


def _signs_of(parity: np.ndarray, live: np.ndarray) -> np.ndarray | None:
    """S (n) in GF(2) with s_i + s_k = parity[i, k] on every live entry, or None."""
    n = parity.shape[0]
    s = np.full(n, -1, dtype=np.int64)
    for start in range(n):
        if s[start] >= 0:
            continue
        s[start] = 0
        stack = [start]
        while stack:
            i = stack.pop()
            for k in np.flatnonzero(live[i]):
                want = (s[i] + parity[i, k]) % 2
                if s[k] < 0:
                    s[k] = want
                    stack.append(int(k))
                elif s[k] != want:
                    return None
    return s


@dataclass(frozen=True)
class MemberInfo:
    """What :func:`member_symmetries` found of one matrix function.

    Attributes:
        reached: The joints it depends on (structurally).
        rows: Per index, whether row (and column) i is not identically zero (some
            coefficient's enclosure is not exactly [0, 0]); all True when not computed.
        maps: Its proven maps (not the identity), acting on ``reached`` only.

    """

    reached: tuple[int, ...]
    rows: tuple[bool, ...]
    maps: tuple[MemberMap, ...]


PARITY_CELLS = 4_000_000
"""Entries of the (significant coefficients × candidate maps) parity array made at once:
the candidates are tested in chunks of ``PARITY_CELLS // significant`` (32 MB)."""


@functools.lru_cache(maxsize=64)
def _member_symmetries(serialized: str, revolute: tuple[bool, ...]) -> MemberInfo:
    fn = ca.Function.deserialize(serialized)
    n = int(fn.nnz_in(0))
    reached = depends(fn)
    lift = lift_function(fn)
    none = MemberInfo(reached, (True,) * n, ())
    if not reached:  # a constant: A(Tq) = A(q); its nonzero rows from its enclosure
        (v_lo, v_hi), = IntervalFunction(fn).points(np.zeros((1, n)))
        size = int(fn.size1_out(0))
        if v_lo.size != size * size:  # a sparse output: no rows known
            return none
        entries: np.ndarray = ((v_lo != 0) | (v_hi != 0)).reshape(size, size)  # rows ∪ cols
        used = np.asarray(entries.any(axis=1) | entries.any(axis=0))
        return MemberInfo(reached, tuple(bool(x) for x in used), ())
    if (lift is None or len(reached) > MAX_JOINTS
            or not all(lift.lifted[j] and revolute[j] for j in reached)):
        return none
    d = len(reached)
    lo, hi = coefficients(lift.function, reached)
    m = lo.shape[-1]  # A is m × m (n × n for a mass matrix)
    mag = np.maximum(np.abs(lo), np.abs(hi)).reshape(5 ** d, m, m)
    top = float(mag.max())
    if not np.isfinite(top) or top == 0.0:
        return none
    nonzero = mag.any(axis=0)
    rows = tuple(bool(x) for x in nonzero.any(axis=1) | nonzero.any(axis=0))
    sig = mag > SIGNIFICANT * top  # (5^d, n, n)
    live = sig.any(axis=0)
    ell = _parity_matrix(d)
    alpha, ii, kk = np.nonzero(sig)
    entry = ii * m + kk
    # The first significant coefficient of each entry is its reference parity.
    first = np.unique(entry, return_index=True)[1]
    ref_of = np.searchsorted(entry[first], entry)
    bits = np.array(list(itertools.product((0, 1), repeat=2 * d))[1:], dtype=np.int64)
    maps = []
    chunk = max(1, PARITY_CELLS // max(1, len(alpha)))
    for start in range(0, len(bits), chunk):
        x = bits[start:start + chunk]
        par = (ell[alpha] @ x.T) % 2  # (significant, C)
        consistent = np.all(par == par[first][ref_of], axis=0)
        for c in np.flatnonzero(consistent):
            found = _member_map(x[c], ell, mag, live, par[first, c], entry[first], reached,
                                n, top)
            if found is not None:
                maps.append(found)
    return MemberInfo(reached, rows, tuple(maps))


def _member_map(x: np.ndarray, ell: np.ndarray, mag: np.ndarray, live: np.ndarray,
                ref: np.ndarray, entries: np.ndarray, reached: tuple[int, ...], n: int,
                top: float) -> MemberMap | None:
    """The map of action bits x, if S exists and its defect is small (else None)."""
    m = live.shape[0]
    parity = np.zeros((m, m), dtype=np.int64)
    parity.reshape(-1)[entries] = ref
    s = _signs_of(parity, live)
    if s is None:
        return None
    par = (ell @ x) % 2  # every coefficient's parity, (5^d,)
    mismatch = par[:, None, None] != (s[:, None] + s[None, :]) % 2
    # Δ = 2 Σ |c| over the mismatched coefficients, the float sum rounded up.
    gamma = 1.1 * len(par) * 2.0 ** -53
    raw = np.where(mismatch, mag, 0.0).sum(axis=0)
    delta = np.where(raw > 0, iv.up(iv.up(iv.up(2.0 * raw) * (1.0 + gamma)) + 2.0 ** -1074),
                     0.0)
    if _spectral_upper(delta) > MAX_DEFECT * top:
        return None
    actions = ["id"] * n
    for k, j in enumerate(reached):
        actions[j] = ACTIONS[int(x[2 * k]) + 2 * int(x[2 * k + 1])]  # (negates, adds π)
    return MemberMap(tuple(actions), tuple(1.0 - 2.0 * s), delta)


def _spectral_upper(delta: np.ndarray) -> float:
    """An upper bound of ‖E‖₂ over every E with |E| ≤ delta entrywise (Frobenius, up)."""
    if not np.any(delta):
        return 0.0  # exactly: every mismatched coefficient is exactly 0
    n = delta.shape[-1]
    total = iv.up(np.sum(iv.up(delta * delta)) * (1.0 + 1.1 * (n * n + 2) * 2.0 ** -53))
    return float(iv.up(np.sqrt(total)))


def member_symmetries(fn: ca.Function, revolute: Sequence[bool]) -> MemberInfo:
    """The joints ``fn`` (q → n×n) reaches, its nonzero rows, and its proven maps.

    Each map acts on the reached joints only (``id`` elsewhere). None are found for a
    function that does not lift, reaches a prismatic joint or more than
    :data:`MAX_JOINTS`; then the search covers the whole box.
    """
    return _member_symmetries(fn.serialize(), tuple(bool(r) for r in revolute))


def _restrict(actions: tuple[str, ...], joints: Sequence[int]) -> tuple[str, ...]:
    keep = set(joints)
    return tuple(a if j in keep else "id" for j, a in enumerate(actions))


def _candidates(n: int, joints: Sequence[int]) -> list[tuple[str, ...]]:
    out = []
    for combo in itertools.product(ACTIONS, repeat=len(joints)):
        if all(a == "id" for a in combo):
            continue
        actions = ["id"] * n
        for j, a in zip(joints, combo, strict=True):
            actions[j] = a
        out.append(tuple(actions))
    return out


_Tables = list[dict[tuple[str, ...], MemberMap]]


def closed_under(vertices: np.ndarray, signs: np.ndarray) -> bool:
    """Whether the vertex set (P × n), with its negatives, is closed under ``v ↦ S v``."""
    have = {tuple(v) for v in vertices} | {tuple(-v) for v in vertices}
    return all(tuple(signs * v) in have for v in vertices)


def _members(functions: Sequence[ca.Function], revolute: Sequence[bool]
             ) -> tuple[list[MemberInfo], list[int], _Tables] | None:
    """Each function's :class:`MemberInfo`, the joints they reach, its maps by actions.

    None when no map can come of them (none has one, or too many joints). A member
    without maps blocks only the maps that act on its joints.
    """
    found = [member_symmetries(f, revolute) for f in functions]
    joints = sorted(set().union(*(m.reached for m in found))) if found else []
    if not any(m.maps for m in found) or len(joints) > MAX_JOINTS:
        return None
    return found, joints, [{m.actions: m for m in info.maps} for info in found]


def matrix_symmetries(functions: Sequence[ca.Function], revolute: Sequence[bool]
                      ) -> tuple[Symmetry, ...]:
    """The maps of every member at once: F = the worst eigenvalue (or norm) over them.

    A map is kept when it is one of every member (each with its own S); its defect is
    the largest member's ‖Δ‖ (:func:`member_symmetries`).
    """
    members = _members(functions, revolute)
    if members is None:
        return ()
    found, joints, tables = members
    n = int(functions[0].nnz_in(0))
    out = []
    for actions in _candidates(n, joints):
        defect = 0.0
        for info, table in zip(found, tables, strict=True):
            own = _restrict(actions, info.reached)
            if all(a == "id" for a in own):
                continue  # the member does not see the map: unchanged
            m = table.get(own)
            if m is None:
                break
            defect = max(defect, _spectral_upper(m.delta))
        else:
            out.append(Symmetry(actions, defect))
    return tuple(out)


def velocity_symmetries(functions: Sequence[ca.Function], weights: Sequence[float],
                        vertices: np.ndarray, revolute: Sequence[bool], coriolis: bool
                        ) -> tuple[Symmetry, ...]:
    """The maps of ``F(q) = max_v Σ_m w_m ‖A_m(q, v)‖`` (A_m linear in ∂M_m, see module doc).

    Args:
        functions: The terms' M_m (q → n×n).
        weights: Their w_m ≥ 0.
        vertices: The velocity vertices (P, n); the set with its negatives must be closed
            under the velocity map.
        revolute: Per joint.
        coriolis: A is the Coriolis matrix (else Ṁ or its diagonal).

    A map is kept when it is one of every term, the velocities follow one sign map for
    all of them (on the velocities each term reads: the joints it depends on for Ṁ; for
    C also the indices of its nonzero rows), and the vertex set is closed under it. Its
    defect: with ``Δ_m`` the entry bounds of term m's E, ``|∂_k E_ij| ≤ 2 Δ_ij`` (a
    feature's derivative is at most 2 in size), so the velocity matrix moves by at most
    ``3 max Δ_m ‖v‖₁`` per entry (C has three D's, Ṁ one) and its norm by n times that;
    weighted and summed.

    """
    members = _members(functions, revolute)
    if members is None:
        return ()
    found, joints, tables = members
    n = int(functions[0].nnz_in(0))
    v = np.asarray(vertices, float)
    l1 = float(iv.up(np.abs(v).sum(axis=1)).max()) if len(v) else 0.0
    reads = []  # per term, the velocities it reads
    for info in found:
        support = np.zeros(n, dtype=bool)
        support[list(info.reached)] = True
        if coriolis:
            support |= np.array(info.rows)
        reads.append(np.flatnonzero(support))
    out = []
    for actions in _candidates(n, joints):
        p = _derivative_signs(actions)
        vmap = np.zeros(n)  # the velocity signs; 0 where no term reads that velocity yet
        defect = 0.0
        for info, table, w, on in zip(found, tables, weights, reads, strict=True):
            if not info.reached:
                continue  # a constant M_m: ∂M_m = 0, the term is 0 (the family drops it)
            own = _restrict(actions, info.reached)
            if all(a == "id" for a in own):
                mine = np.ones(n) if coriolis else p
            else:
                m = table.get(own)
                if m is None:
                    break
                s = np.array(m.signs)
                c = {float(p[j] * s[j]) for j in info.reached}
                if coriolis and len(c) != 1:
                    break
                mine = c.pop() * s if coriolis else p
                defect = _up(defect + _up(w * _up(3.0 * n * float(np.max(m.delta)) * l1)))
            seen = on[vmap[on] != 0]
            if seen.size:
                flip = vmap[seen] * mine[seen]
                if not np.all(flip == flip[0]):
                    break
                mine = mine * flip[0]  # a term's matrix at −v has the same norm
            vmap[on] = mine[on]
        else:
            vmap[vmap == 0] = 1.0
            if closed_under(v, vmap):
                out.append(Symmetry(actions, defect))
    return tuple(out)


@dataclass(frozen=True)
class SharedMap:
    """A map of several matrix functions with one S: ``A_k(Tq) = S A_k(q) S + E_k(q)``.

    Attributes:
        actions: Per joint (all n).
        signs: S (n), ±1 (up to a global sign, which no ``S A S`` sees).
        sizes: Per function, an upper bound of ``‖E_k(q)‖₂`` over every q (0 for one the
            map does not reach).

    """

    actions: tuple[str, ...]
    signs: tuple[float, ...]
    sizes: tuple[float, ...]


def shared_maps(functions: Sequence[ca.Function], revolute: Sequence[bool]
                ) -> tuple[SharedMap, ...]:
    """The maps every function has, with one S on the first n indices of each.

    n is the first function's joint count; a function may be larger than n × n (a vector
    g embedded as ``[[0, g], [gᵀ, 0]]``, whose last index carries the sign of g under the
    map). Each function's own S (:func:`member_symmetries`) counts on its nonzero rows
    only (a zero row and column takes any sign), up to a global sign; a function the map
    does not reach (``A(Tq) = A(q)``) needs S = ±1 on its nonzero rows. The first
    function's rows fix S (put one whose rows are all nonzero first).
    """
    members = _members(functions, revolute)
    if members is None:
        return ()
    found, joints, tables = members
    n = int(functions[0].nnz_in(0))
    nonzero = [np.array(info.rows[:n]) for info in found]
    out = []
    for actions in _candidates(n, joints):
        signs = np.zeros(n)  # 0: not fixed yet
        sizes = []
        for info, table, rows in zip(found, tables, nonzero, strict=True):
            own = _restrict(actions, info.reached)
            if all(a == "id" for a in own):
                mine, size = np.ones(n), 0.0
            else:
                m = table.get(own)
                if m is None:
                    break
                mine, size = np.array(m.signs[:n]), _spectral_upper(m.delta)
            both = rows & (signs != 0)
            if both.any():
                flip = signs[both] * mine[both]
                if not np.all(flip == flip[0]):
                    break
                mine = mine * flip[0]
            signs = np.where(rows & (signs == 0), mine, signs)
            sizes.append(size)
        else:
            out.append(SharedMap(actions, tuple(np.where(signs == 0, 1.0, signs)),
                                 tuple(sizes)))
    return tuple(out)


def pencil_symmetries(denominator: ca.Function, numerators: Sequence[ca.Function],
                      revolute: Sequence[bool], floor: float) -> tuple[Symmetry, ...]:
    """The maps of ``κ(q) = max_k λ_max(B(q)⁻¹ A_k(q))``, given ``floor ≤ λ_min(B)``.

    A map of B and of every A_k with one S (:func:`shared_maps`): with ``ε_B, ε_A`` the
    spectral bounds of their E's and x = S y,

        κ(Tq) ≤ max_y (yᵀA y + ε_A|y|²) / (yᵀB y − ε_B|y|²) ≤ (κ(q) + ε_A/f) / (1 − ε_B/f)

    since ``yᵀB y ≥ f |y|²`` (f = ``floor``, proven over the region), and the same from Tq
    to q. So ``relative = 1/(1 − ε_B/f) − 1`` and ``defect = (ε_A/f)/(1 − ε_B/f)``, rounded
    up. None without a positive floor.
    """
    if not floor > 0:
        return ()
    out = []
    for m in shared_maps((denominator, *numerators), revolute):
        symmetry = ratio_symmetry(m.actions, m.sizes[0] / floor,
                                   max(m.sizes[1:], default=0.0) / floor)
        if symmetry is not None:
            out.append(symmetry)
    return tuple(out)


def ratio_symmetry(actions: tuple[str, ...], b: float, a: float) -> Symmetry | None:
    """``F(q) ≤ (F(Tq) + a)/(1 − b)`` as a :class:`Symmetry` (b, a ≥ 0, rounded up here).

    None if b ≥ 1/2 (a map is not worth such a widening).
    """
    b = _up(b)
    if b >= 0.5:
        return None
    factor = _up(1.0 / _down(1.0 - b))
    return Symmetry(actions, _up(_up(a) * factor), _up(factor - 1.0))


# --------------------------------------------------------------------------- the domain

@dataclass(frozen=True)
class Step:
    """One halving: ``symmetry`` maps the dropped half of joint ``joint`` onto the kept.

    Attributes:
        symmetry: The map.
        joint: The joint halved (of all n).
        kept: The kept half ``(lo, hi)`` in rad (floating point, for :meth:`Reduction.fold`).
        period: The joint's period in rad, None for a fixed interval.

    """

    symmetry: Symmetry
    joint: int
    kept: tuple[float, float]
    period: float | None


@dataclass(frozen=True)
class Reduction:
    """The fundamental domain a chain of symmetries leaves of a box.

    Attributes:
        lo: The domain's lower corner, in the box's joints (floats, outward).
        hi: Its upper corner.
        steps: The halvings, in order.
        defect: Σ of the steps' defects, rounded up (for the record; a bound over the
            domain gives one over the box through :meth:`widen`).
        joints: The box's joints (of all n).
        periods: Per box joint, its period in rad (2π, or π for a half turn), None for a
            fixed interval.

    """

    lo: np.ndarray
    hi: np.ndarray
    steps: tuple[Step, ...]
    defect: float
    joints: tuple[int, ...] = ()
    periods: tuple[float | None, ...] = ()

    def widen(self, x: float) -> float:
        """An upper bound of F over the box from one, x, over the domain.

        The steps' :meth:`Symmetry.widen` from the last to the first: a point of the box
        reaches the domain through the steps in order (module docstring).
        """
        for st in reversed(self.steps):
            x = st.symmetry.widen(x)
        return x

    def fold(self, q: np.ndarray) -> np.ndarray:
        """Configurations (N, n) moved into the domain by the steps' maps and by periods.

        The induction of the module docstring, run on floats: per step, a point outside
        the kept half is mapped. For tests and plots; the proof does not use it.
        """
        q = np.array(q, dtype=float, ndmin=2)

        def wrap(x: np.ndarray, start: float, period: float | None) -> np.ndarray:
            return x if period is None else start + np.mod(x - start, period)

        for st in self.steps:
            x = wrap(q[:, st.joint], st.kept[0], st.period)
            out = (x < st.kept[0]) | (x > st.kept[1])
            q[out] = st.symmetry.apply(q[out])
        for k, (j, p) in enumerate(zip(self.joints, self.periods, strict=True)):
            q[:, j] = wrap(q[:, j], float(self.lo[k]), p)
        return q

    def describe(self) -> list[str]:
        """One line per step, e.g. ``"q3 halved by q2 → −q2, q3 → −q3 (defect 0)"``."""
        def cost(sym: Symmetry) -> str:
            return (f"defect {sym.defect:.3g}" if sym.relative == 0 else
                    f"F ≤ (1 + {sym.relative:.3g}) F∘T + {sym.defect:.3g}")

        return [f"q{s.joint + 1} halved by {s.symmetry.describe()} ({cost(s.symmetry)})"
                for s in self.steps]


# A joint's set: ("period", p, a, c) an arc [aπ, cπ] of a joint of period pπ (p = 2 a
# full turn, 1 half a turn), or ("fixed", lo, hi) an interval the maps may only negate.
_Set = tuple


def _preserves(action: str, s: _Set) -> bool:
    if action == "id":
        return True
    neg, shift = _BITS[action]
    if s[0] == "fixed":
        return action == "neg" and s[1] == -s[2]
    _, p, a, c = s
    if c - a == p:
        return True
    if neg:  # [b − c, b − a] ≡ [a, c] (mod p) iff a + c ≡ b
        return (a + c - shift) % p == 0
    return shift % p == 0  # a shift by π moves a shorter arc, unless π is a period


def _halve(action: str, s: _Set) -> _Set | None:
    """The kept half when ``action`` maps the other half of ``s`` onto it, else None."""
    if action == "id":
        return None
    neg, shift = _BITS[action]
    if s[0] == "fixed":
        if action == "neg" and s[1] == -s[2] and s[2] > 0:
            return ("fixed", 0.0, s[2])
        return None
    _, p, a, c = s
    half = Fraction(p, 2)
    if c - a == p:  # a whole period: choose where to cut it
        if neg:  # halves [m − p/2, m], [m, m + p/2] with 2m ≡ b: m = b/2
            m = Fraction(shift, 2)
            lo_, hi_ = m - half, m
            if lo_ < -half:
                lo_, hi_ = m, m + half
        elif (half - shift) % p == 0:  # a shift by π is half the period: keep the middle
            lo_, hi_ = -half / 2, half / 2
        else:
            return None
        return ("period", p, lo_, hi_)
    if neg and (a + c - shift) % p == 0:
        return ("period", p, a, (a + c) / 2)
    return None


def _float_set(s: _Set, lo: float, hi: float, start: _Set) -> tuple[float, float]:
    """The float box of a set, reusing the start's ends where they are the same."""
    if s[0] == "fixed":
        return float(s[1]), float(s[2])

    def end(x: Fraction, up: bool, same: float | None) -> float:
        if same is not None:
            return same
        if x == 0:
            return 0.0
        value = float(x) * iv.PI_HI if (x > 0) == up else float(x) * iv.PI_LO
        return _up(value) if up else _down(value)

    _, _, a0, c0 = start
    return (end(s[2], False, lo if s[2] == a0 else None),
            end(s[3], True, hi if s[3] == c0 else None))


def _step(sym: Symmetry, joint: int, kept: _Set) -> Step:
    if kept[0] == "fixed":
        return Step(sym, joint, (float(kept[1]), float(kept[2])), None)
    _, p, a, c = kept
    return Step(sym, joint, (float(a) * np.pi, float(c) * np.pi), float(p) * np.pi)


def reduce(symmetries: Sequence[Symmetry], joints: Sequence[int], lo: np.ndarray,
           hi: np.ndarray, periods: Sequence[int | None]) -> Reduction:
    """The fundamental domain of the box ``[lo, hi]`` (in ``joints``) under the maps.

    Args:
        symmetries: Proven maps of the quantity (all n joints each).
        joints: The box's joints (the search's active joints).
        lo: The box, already period-reduced (:func:`~rctcert.prove.bnb.search_box`).
        hi: Its upper corner.
        periods: Per box joint, 2 where it is one full turn ``[−π⁺, π⁺]``, 1 where half a
            turn ``[−π⁺/2, π⁺/2]``, None for a fixed interval.

    Maps acting on a joint outside ``joints`` are not used (the box has no such joint:
    an inactive joint, which the quantity does not depend on, is not searched at all and
    needs no map).

    """
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    where = {j: k for k, j in enumerate(joints)}
    start: list[_Set] = []
    for k, p in enumerate(periods):
        start.append(("fixed", float(lo[k]), float(hi[k])) if p is None
                     else ("period", p, Fraction(-p, 2), Fraction(p, 2)))
    usable = [s for s in symmetries
              if all(a == "id" or j in where for j, a in enumerate(s.actions))]
    best: tuple[tuple[_Set, ...], tuple[Step, ...]] = (tuple(start), ())
    frontier = [best]
    seen = {tuple(start)}
    while frontier:
        nxt = []
        for state, steps in frontier:
            for sym in usable:
                moved = [(where[j], a) for j, a in enumerate(sym.actions) if a != "id"]
                for k, a in moved:
                    kept = _halve(a, state[k])
                    if kept is None or not all(_preserves(b, state[i])
                                               for i, b in moved if i != k):
                        continue
                    new = state[:k] + (kept,) + state[k + 1:]
                    if new in seen:
                        continue
                    seen.add(new)
                    nxt.append((new, (*steps, _step(sym, joints[k], kept))))
        if nxt:
            best = nxt[0]
        frontier = nxt[:BEAM]
    state, steps = best
    d_lo, d_hi = lo.copy(), hi.copy()
    for k, s in enumerate(state):
        d_lo[k], d_hi[k] = _float_set(s, float(lo[k]), float(hi[k]), start[k])
    defect = 0.0
    for st in steps:
        defect = _up(defect + st.symmetry.defect)
    return Reduction(d_lo, d_hi, tuple(steps), defect, tuple(joints),
                     tuple(None if p is None else float(p) * np.pi for p in periods))


__all__ = ["ACTIONS", "FEATURE_SIGNS", "MAX_JOINTS", "MemberInfo", "MemberMap", "Reduction",
           "SharedMap", "Step", "Symmetry", "closed_under", "coefficients", "matrix_symmetries",
           "member_symmetries", "pencil_symmetries", "ratio_symmetry", "reduce", "shared_maps",
           "velocity_symmetries"]
