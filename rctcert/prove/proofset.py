"""What a proof of the constants is: the searches' leaves, the constants, a ``proof.npz``.

A :class:`ProofSet` keeps every search's final partition (leaf boxes and per-leaf bounds,
in the search's active joints), the digest of the matrix functions it was proven for,
the spec values used, and the derived :class:`ConstantProof` s. :meth:`ProofSet.write`
stores it as plain numpy arrays plus one JSON string (``np.load(allow_pickle=False)``
reads it), with a SHA-256 of the content (every array's name, dtype, shape and bytes, in
name order) stored beside it and checked by :meth:`ProofSet.read`.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import StrEnum
from pathlib import Path
from typing import Any

import numpy as np

from rctcert.prove.blocks import block_key, group_of, joined, split_specs
from rctcert.prove.bnb import LAMBDA_MAX, LAMBDA_MIN, Proof
from rctcert.prove.ctargets import DC_KEY, velocity_specs
from rctcert.prove.family import MatrixSpec
from rctcert.prove.pencil import PencilSpec
from rctcert.prove.targets import Models, digest, relative
from rctcert.prove.velocity import VelocitySpec
from rctcert.prove.wbound import WSpec
from rctcert.prove.wtargets import W_KEY, w_blocks, w_provable, w_spec

RELAX_MAX_DOF = 3
"""Where the generalised-eigenvalue bound of κ_relax (:mod:`rctcert.prove.pencil`) does not
apply (no lifted joint), the largest dof for which κ_relax of a nominal controller with
a payload is searched per cell as L⁻¹ M L⁻ᵀ with a symbolic Cholesky factor; beyond, its
Hessian graph (52k instructions on ur5, 20 ms per cell) and the wide enclosures of L⁻¹
over large cells made no progress in 30 s, and the product bound is used."""
RELAX_KEY = "relax_max"
"""κ_relax's search."""
HISTORY_POINTS = 60
"""History points a certificate entry keeps (evenly thinned, last one kept)."""


class ProofStatus(StrEnum):
    """Closed set: the gap target was reached by every search a constant rests on, or not."""

    PROVEN = "proven"
    BUDGET = "budget"


@dataclass(frozen=True)
class ConstantProof:
    """A proven bound of one constant.

    Attributes:
        name: The constant (``M_max``, ``sigma``, ...).
        kind: ``"sup"`` (the bound is an upper bound) or ``"inf"`` (a lower bound).
        status: :class:`ProofStatus`.
        bound: The proven bound, on the safe side (kg·m², 1/(kg·m²) or 1).
        attained: A value reached at a real point (floating point), the other side.
        at: That configuration by joint name (rad or m); empty when none applies.
        gap: ``|bound − attained| / |attained|``.
        cells: Cells evaluated by the searches it rests on.
        seconds: Their wall time (s).
        history: ``(seconds, bound, attained, cells)`` of its main search.
        basis: One sentence saying what proves it.
        searches: Keys of the searches it rests on.

    """

    name: str
    kind: str
    status: ProofStatus
    bound: float
    attained: float
    at: Mapping[str, float]
    gap: float
    cells: int
    seconds: float
    history: tuple[tuple[float, float, float, int], ...]
    basis: str
    searches: tuple[str, ...] = ()

    def entry(self) -> dict[str, Any]:
        """JSON-ready ``bounds.<name>.proof`` of the certificate."""
        step = max(1, -(-len(self.history) // HISTORY_POINTS))
        hist = list(self.history[::step])
        if self.history and hist[-1] != self.history[-1]:
            hist.append(self.history[-1])
        return {"status": str(self.status), "kind": self.kind, "bound": _num(self.bound),
                "attained": _num(self.attained), "gap": _num(self.gap), "cells": self.cells,
                "seconds": round(self.seconds, 3), "at": dict(self.at), "basis": self.basis,
                "searches": list(self.searches),
                "history": [[round(t, 3), _num(b), _num(a), c] for t, b, a, c in hist]}


def _num(x: float) -> float | None:
    return float(x) if np.isfinite(x) else None


def sigma_key(searches: Mapping[str, Any]) -> str:
    """The search whose members are ‖w‖'s σ (``lower_min`` if there is one)."""
    return "lower_min" if has(searches, "lower_min") else "nominal_min"


def controller_min_key(searches: Mapping[str, Any]) -> str:
    """The search whose bound is σ_c (``controller_min`` for a diagonal controller)."""
    return "controller_min" if has(searches, "controller_min") else "nominal_min"


def members(searches: Mapping[str, Any], key: str) -> list[str]:
    """The stored searches of the search ``key``: itself, or its blocks in order."""
    if key in searches:
        return [key]
    blocks = [k for k in searches if group_of(k) == key]
    return sorted(blocks, key=lambda k: int(k[len(key) + 1:-1]))


def has(searches: Mapping[str, Any], key: str) -> bool:
    """Whether the search ``key`` is there, whole or as blocks."""
    return bool(members(searches, key))


def groups(searches: Mapping[str, Any]) -> dict[str, list[str]]:
    """``{search: its stored keys}`` in the order of ``searches``."""
    out: dict[str, list[str]] = {}
    for k in searches:
        out.setdefault(group_of(k), []).append(k)
    return out


def view(searches: Mapping[str, Search], key: str, q_min: np.ndarray) -> Search:
    """The search ``key`` as one: itself, or its blocks joined (:func:`.blocks.joined`).

    ``q_min``: the region's lower corner (the joined attaining point's joints outside
    every block). A joined view has no digest and lists its blocks in ``parts``.
    """
    keys = members(searches, key)
    if keys == [key]:
        return searches[key]
    if not keys:
        raise KeyError(key)
    parts = [searches[k] for k in keys]
    proof = joined([(s.block, s.result) for s in parts], q_min,  # type: ignore[misc]
                   rss=key == W_KEY)
    return Search(key, parts[0].quantity, tuple(sp for s in parts for sp in s.specs), "",
                  proof, parts=tuple(parts))


FLOOR_FIELDS: dict[type, str] = {WSpec: "sigma_floor", PencilSpec: "floor"}
"""The field of each spec kind that carries a floor proven by another search."""


def with_floor(search: Search, floor: float) -> Search:
    """The ‖w‖ search with σ, or κ_relax's with M_c, floored at ``floor`` (> 0).

    The floor is a proven lower bound of inf λ_min over the whole region (σ's search for
    ‖w‖, σ_c's for κ_relax), so it holds on every cell, and each cell may use the larger
    of its own certified λ_min and it. It is part of the spec, hence of the digest, and a
    re-check takes it from the search it re-checks (:func:`with_floors`). A floor that is
    not positive is none (0).
    """
    (spec,) = search.specs
    field = FLOOR_FIELDS.get(type(spec))
    if field is None:
        raise TypeError(f"search {search.key} takes no floor")
    floor = float(floor) if np.isfinite(floor) and floor > 0 else 0.0
    floored = dataclasses.replace(spec, **{field: floor})  # type: ignore[arg-type]
    return Search(search.key, search.quantity, (floored,), digest([floored]), block=search.block)


def with_floors(searches: Mapping[str, Search], proven: Mapping[str, Search]
                ) -> dict[str, Search]:
    """``searches`` with ‖w‖'s and κ_relax's floors from σ's and σ_c's searches.

    The floors are the bounds of those searches in ``proven`` that have a proof; the
    other searches, and those without a floor field, are unchanged.
    """
    out = dict(searches)
    for key, source in ((W_KEY, sigma_key(searches)), (RELAX_KEY, controller_min_key(searches))):
        sources = members(proven, source)
        if not sources or any(proven[k].proof is None for k in sources):
            continue
        floor = min(proven[k].result.bound for k in sources)  # the blocks' inf is the min
        own = {proven[k].block: proven[k].result.bound for k in sources}
        for k in members(out, key):
            if type(out[k].specs[0]) in FLOOR_FIELDS:
                # a block's own λmin bound where the source has that block (a principal
                # block's λmin is at least the whole matrix's), else the whole one's
                out[k] = with_floor(out[k], own.get(out[k].block, floor))
    return out


@dataclass(frozen=True)
class Search:
    """One branch and bound: its quantity over the worst of its members, and its proof.

    Attributes:
        key: Its name in the artefact (``group[b]`` for a block, :mod:`rctcert.prove.blocks`).
        quantity: ``LAMBDA_MAX`` (a sup) or ``LAMBDA_MIN`` (an inf).
        specs: Its members (functions of all joints, or of the block's).
        digest: :func:`~rctcert.prove.targets.digest` of the members.
        proof: Its proof once it has run.
        block: The joints of the problem a block search is over (its members are
            functions of these, in this order); None for all joints.
        parts: The block searches a joined view (:func:`view`) stands for; empty else.

    """

    key: str
    quantity: str
    specs: tuple[MatrixSpec | VelocitySpec | WSpec | PencilSpec, ...]
    digest: str
    proof: Proof | None = None
    block: tuple[int, ...] | None = None
    parts: tuple[Search, ...] = ()

    def box(self, q_min: np.ndarray, q_max: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The region's box in the search's joints (all of them, or its block's)."""
        lo, hi = np.asarray(q_min, float), np.asarray(q_max, float)
        if self.block is None:
            return lo, hi
        return lo[list(self.block)], hi[list(self.block)]

    @property
    def result(self) -> Proof:
        """The proof of a search that has run."""
        if self.proof is None:
            raise ValueError(f"search {self.key} has not run")
        return self.proof


def plan(models: Models, *, blocks: bool = True) -> dict[str, Search]:
    """The searches a Problem needs (see :mod:`rctcert.prove.constants`), not yet run.

    The M family's first, then the velocity constants' (sups: run before the inf ones).
    A search whose functions are block-diagonal is replaced by one search per block
    (:func:`split`; ``blocks`` False: not, for an A/B in benchmarks/bench_prove.py; such a
    proof does not verify, since ``verify`` plans the blocks).
    """
    whole = whole_plan(models)
    return split(whole, models) if blocks else whole


def split(searches: Mapping[str, Search], models: Models) -> dict[str, Search]:
    """``searches`` with each that splits into blocks replaced by its blocks' searches.

    :func:`~rctcert.prove.blocks.split_specs` decides; block b of ``key`` is ``key[b]``, in
    the blocks' order. ‖w‖'s blocks are :func:`~rctcert.prove.wtargets.w_blocks`' (combined
    by the root of the sum of squares, :func:`view`); they are searched even where the
    whole robot's ‖w‖ is not (too many q̈_d vertices in all joints together).
    """
    names = models.problem.joint_names
    out: dict[str, Search] = {}
    for key, s in searches.items():
        parts = None if key == W_KEY else split_specs(s.specs, names)  # type: ignore[arg-type]
        if parts is None:
            if key != W_KEY:
                out[key] = s
            continue
        for b, (joints, specs) in enumerate(parts):
            out[block_key(key, b)] = Search(block_key(key, b), s.quantity, specs,
                                            digest(list(specs)), block=joints)
    sigma = [m for m in searches[sigma_key(searches)].specs if isinstance(m, MatrixSpec)]
    dc = searches[DC_KEY].specs[0] if DC_KEY in searches else None
    w = w_blocks(models, sigma, dc if isinstance(dc, VelocitySpec) else None)
    if w is not None:
        for b, (joints, ws) in enumerate(w):
            out[block_key(W_KEY, b)] = Search(block_key(W_KEY, b), LAMBDA_MAX, (ws,),
                                              digest([ws]), block=joints)
    elif W_KEY in searches:
        out[W_KEY] = searches[W_KEY]
    return out


def whole_plan(models: Models) -> dict[str, Search]:
    """The searches over all joints, before any is split into blocks."""
    out: dict[str, Search] = {}

    def add(key: str, quantity: str, names_exprs: list[tuple[str, Any]]) -> None:
        floor = models.floor if quantity == LAMBDA_MIN else -np.inf
        specs = tuple(models.spec(n, e, floor) for n, e in names_exprs)
        out[key] = Search(key, quantity, specs, digest(list(specs)))

    nominal = [("M nominal", models.nominal)]
    inertia = models.problem.spec.controller.inertia
    if models.m_plus > 0:
        add("upper_max", LAMBDA_MAX, [(f"M nominal + m+ M_p, corner {k}", e)
                                      for k, e in enumerate(models.upper())])
    if models.m_plus == 0 or inertia == "nominal":
        add("nominal_max", LAMBDA_MAX, nominal)
    if models.m_minus > 0:
        add("lower_min", LAMBDA_MIN, [("M nominal + m- M_p", models.lower())])
    if models.m_minus == 0 or inertia == "nominal":
        add("nominal_min", LAMBDA_MIN, nominal)
    mc = models.controller()
    if inertia == "diagonal" and mc is not None:
        add("controller_max", LAMBDA_MAX, [("M_c diagonal", mc)])
        add("controller_min", LAMBDA_MIN, [("M_c diagonal", mc)])
    if mc is not None and (inertia == "diagonal" or models.m_plus > 0):
        pencil = models.pencil
        if pencil is not None:  # the generalised eigenvalue at lifted vertices
            out[RELAX_KEY] = Search(RELAX_KEY, LAMBDA_MAX, (pencil,), digest([pencil]))
        elif inertia == "diagonal" or models.problem.robot.dof <= RELAX_MAX_DOF:
            add(RELAX_KEY, LAMBDA_MAX, [(f"L^-1 (M nominal + m+ M_p) L^-T, corner {k}",
                                           relative(mc, e)) for k, e in enumerate(models.upper())])
    velocity = velocity_specs(models)
    for key, vs in velocity.items():  # the C family (rctcert.prove.ctargets)
        out[key] = Search(key, LAMBDA_MAX, (vs,), digest([vs]))
    if w_provable(models):  # ‖w‖ by the norm inequality, per cell (rctcert.prove.wtargets)
        sigma = out[sigma_key(out)].specs
        ws = w_spec(models, [s for s in sigma if isinstance(s, MatrixSpec)],
                    velocity.get(DC_KEY))
        out[W_KEY] = Search(W_KEY, LAMBDA_MAX, (ws,), digest([ws]))
    return out


@dataclass(frozen=True)
class ProofSet:
    """Every constant's proof, the searches behind them, and what they were proven for."""

    constants: Mapping[str, ConstantProof]
    searches: Mapping[str, Search]
    meta: Mapping[str, Any] = field(default_factory=dict)

    def entries(self) -> dict[str, dict[str, Any]]:
        """``{constant: entry()}`` for the certificate."""
        return {k: c.entry() for k, c in self.constants.items()}

    def arrays(self) -> dict[str, np.ndarray]:
        """The artefact's content (without its hash)."""
        arrays: dict[str, np.ndarray] = {}
        searches = {}
        for key, s in self.searches.items():
            p = s.proof
            assert p is not None
            lo, hi, b = p.leaves
            arrays |= {f"{key}.lo": lo, f"{key}.hi": hi, f"{key}.leaf_bound": b,
                       f"{key}.domain_lo": p.domain[0], f"{key}.domain_hi": p.domain[1],
                       f"{key}.joints": np.array(p.joints, dtype=np.int64),
                       f"{key}.at": p.at, f"{key}.history": np.array(p.history, float)}
            if p.witnesses is not None:
                arrays |= {f"{key}.witness_lo": p.witnesses[0],
                           f"{key}.witness_hi": p.witnesses[1]}
            searches[key] = {"quantity": s.quantity, "digest": s.digest,
                             "members": [m.name for m in s.specs], "status": p.status,
                             "bound": p.bound, "attained": p.attained, "gap": p.gap,
                             "cells": p.cells, "seconds": p.seconds,
                             "symmetry": list(p.symmetry), "defect": p.defect,
                             "block": None if s.block is None else list(s.block)}
        doc = {"meta": dict(self.meta), "searches": searches,
               "constants": {k: c.entry() for k, c in self.constants.items()}}
        arrays["meta.json"] = np.array(json.dumps(doc, sort_keys=True))
        return arrays

    def write(self, path: str | Path) -> str:
        """Write ``proof.npz``; returns the content SHA-256 (hex) also stored inside."""
        arrays = self.arrays()
        sha = content_sha256(arrays)
        np.savez_compressed(Path(path), **arrays, sha256=np.array(sha))  # type: ignore[arg-type]
        return sha

    @classmethod
    def read(cls, path: str | Path, *, sha256: str | None = None) -> ProofSet:
        """Read an artefact written by :meth:`write`.

        Raises:
            ValueError: The content does not match its stored SHA-256 (or ``sha256``).

        """
        with np.load(Path(path), allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
        stored = str(arrays.pop("sha256"))
        actual = content_sha256(arrays)
        for label, want in (("stored", stored), ("expected", sha256)):
            if want is not None and want != actual:
                raise ValueError(f"{path}: content SHA-256 {actual} differs from the {label} "
                                 f"{want}: the artefact was altered")
        doc = json.loads(str(arrays["meta.json"]))
        searches = {}
        for key, info in doc["searches"].items():
            proof = Proof(
                quantity=info["quantity"], status=info["status"], bound=info["bound"],
                attained=info["attained"], at=arrays[f"{key}.at"], gap=info["gap"],
                cells=info["cells"], seconds=info["seconds"],
                joints=tuple(int(j) for j in arrays[f"{key}.joints"]),
                domain=(arrays[f"{key}.domain_lo"], arrays[f"{key}.domain_hi"]),
                history=tuple(tuple(r) for r in arrays[f"{key}.history"].tolist()),
                leaves=(arrays[f"{key}.lo"], arrays[f"{key}.hi"], arrays[f"{key}.leaf_bound"]),
                witnesses=((arrays[f"{key}.witness_lo"], arrays[f"{key}.witness_hi"])
                           if f"{key}.witness_lo" in arrays else None),
                symmetry=tuple(info.get("symmetry", ())),
                defect=float(info.get("defect", 0.0)))
            block = info.get("block")
            searches[key] = Search(key, info["quantity"], (), info["digest"], proof,
                                   block=None if block is None else tuple(int(j) for j in block))
        constants = {k: ConstantProof(
            name=k, kind=e["kind"], status=ProofStatus(e["status"]),
            bound=_float(e["bound"], e["kind"] == "sup"), attained=_float(e["attained"], True),
            at=e["at"], gap=_float(e["gap"], True), cells=e["cells"], seconds=e["seconds"],
            history=tuple((t, _float(b, True), _float(a, True), c) for t, b, a, c in e["history"]),
            basis=e["basis"], searches=tuple(e["searches"])) for k, e in doc["constants"].items()}
        return cls(constants=constants, searches=searches, meta=doc["meta"])


def _float(x: float | None, up: bool) -> float:
    return float(x) if x is not None else (np.inf if up else -np.inf)


def content_sha256(arrays: Mapping[str, np.ndarray]) -> str:
    """SHA-256 over every array's name, dtype, shape and bytes, in name order."""
    h = hashlib.sha256()
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(f"{name}|{a.dtype.str}|{a.shape}|".encode())
        h.update(a.tobytes())
    return h.hexdigest()


__all__ = ["LAMBDA_MAX", "LAMBDA_MIN", "ConstantProof", "ProofSet", "ProofStatus", "Search",
           "content_sha256", "groups", "has", "members", "plan", "split", "view", "whole_plan"]
