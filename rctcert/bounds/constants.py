"""What the bound constants are, and what one bound over the region carries.

The twelve constants of the theorems (``‖M‖``, σ, ``‖M⁻¹‖``, ``‖M_c‖``, σ_c, ``‖M_c⁻¹‖``,
``‖C_c‖``, ``‖ΔC‖``, ``‖w‖``, ``‖Ṁ_c‖``, κ_life, κ_relax) with symbol, unit, direction
(sup or inf) and meaning; and :class:`Bound`, the result data of one constant: its value,
how the sets other than q were handled, and where it was attained. The engines that
compute them are :mod:`rctcert.bounds.engine` and :mod:`rctcert.bounds.blocks`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from rctcert.status import Method


@dataclass(frozen=True)
class ConstantDef:
    """What a bound constant is: its symbol, unit, direction and how the sets are handled."""

    name: str
    symbol: str
    unit: str
    kind: str  # "sup" or "inf"
    meaning: str


CONSTANTS: tuple[ConstantDef, ...] = (
    ConstantDef("M_max", "‖M‖", "kg·m²", "sup", "largest eigenvalue of the real robot's M"),
    ConstantDef("sigma", "σ", "kg·m²", "inf", "smallest eigenvalue of the real robot's M"),
    ConstantDef("Minv_max", "‖M⁻¹‖", "1/(kg·m²)", "sup", "1/σ"),
    ConstantDef("Mc_max", "‖M_c‖", "kg·m²", "sup", "largest eigenvalue of the controller's M_c"),
    ConstantDef("sigma_c", "σ_c", "kg·m²", "inf", "smallest eigenvalue of M_c"),
    ConstantDef("Mcinv_max", "‖M_c⁻¹‖", "1/(kg·m²)", "sup", "1/σ_c"),
    ConstantDef("Cc_max", "‖C_c‖", "kg·m²/s", "sup", "controller's Coriolis matrix, over q̇"),
    ConstantDef("dC_max", "‖ΔC‖", "kg·m²/s", "sup", "C − C_c over q̇ and the parameters"),
    ConstantDef("w_max", "‖w‖", "rad/s²", "sup", "residual of eq. (11)"),
    ConstantDef("Mcdot_max", "‖Ṁ_c‖", "kg·m²/s", "sup", "Σ_k q̇_k ∂M_c/∂q_k over q̇"),
    ConstantDef("kappa_life", "κ_life", "1", "sup", "‖M_c⁻¹‖‖M‖ at the same q"),
    ConstantDef("kappa_relax", "κ_relax", "1", "sup", "‖M_c^-½ M M_c^-½‖"),
)


@dataclass(frozen=True)
class ProductDef(ConstantDef):
    """A pointwise product: one per-configuration quantity, the product of constants' values.

    ``factors`` are ``(constant, power)``; the per-configuration value is
    ``Π per_sample[constant] ** power`` (every factor non-negative). docs/pointwise-products.md
    says at which step of which proof all the factors are evaluated at one instant.
    """

    factors: tuple[tuple[str, float], ...] = ()
    used_in: tuple[str, ...] = ()


PRODUCTS: tuple[ProductDef, ...] = (
    ProductDef("life_CcMinv", "κ_life‖C_c‖‖M⁻¹‖", "1/s", "sup",
               "κ_life‖C_c‖‖M⁻¹‖ at the same state (Lemma 1, eq. 49 at t_c)",
               (("kappa_life", 1), ("Cc_max", 1), ("Minv_max", 1)), ("k_1", "k_life")),
    ProductDef("life_dCMinvh", "κ_life‖ΔC‖‖M^-½‖", "√(kg·m²)/s", "sup",
               "κ_life‖ΔC‖‖M⁻¹‖^½ at the same state (Lemma 1, eq. 49 at t_c)",
               (("kappa_life", 1), ("dC_max", 1), ("Minv_max", 0.5)), ("k_1", "k_life")),
    ProductDef("life_sqrtM", "κ_life√‖M‖", "√(kg·m²)", "sup",
               "κ_life√‖M‖ at the same state (Lemma 1, eq. 49 at t_c)",
               (("kappa_life", 1), ("M_max", 0.5)), ("k_1", "k_life")),
    ProductDef("life_sqrtMw", "κ_life√‖M‖‖w‖", "√(kg·m²)·rad/s²", "sup",
               "κ_life√‖M‖‖w‖ at the same state (Lemma 2, eqs. 67-68)",
               (("kappa_life", 1), ("M_max", 0.5), ("w_max", 1)), ("k_life",)),
    ProductDef("relax_sqrtMc_dCMinv", "κ_relax√‖M_c‖‖ΔC‖‖M⁻¹‖", "√(kg·m²)/s", "sup",
               "κ_relax√‖M_c‖‖ΔC‖‖M⁻¹‖ at the same state (relaxed Lemma 1 analogue at t_c)",
               (("kappa_relax", 1), ("Mc_max", 0.5), ("dC_max", 1), ("Minv_max", 1)),
               ("k_relax",)),
    ProductDef("relax_sqrtMc", "κ_relax√‖M_c‖", "√(kg·m²)", "sup",
               "κ_relax√‖M_c‖ at the same state (relaxed Lemma 1 analogue at t_c)",
               (("kappa_relax", 1), ("Mc_max", 0.5)), ("k_relax",)),
    ProductDef("relax_sqrtMc_w", "κ_relax√‖M_c‖‖w‖", "√(kg·m²)·rad/s²", "sup",
               "κ_relax√‖M_c‖‖w‖ at the same state (relaxed Lemma 2 analogue)",
               (("kappa_relax", 1), ("Mc_max", 0.5), ("w_max", 1)), ("k_relax",)),
    ProductDef("relax_McdotMcinv", "κ_relax‖Ṁ_c‖‖M_c⁻¹‖", "1/s", "sup",
               "κ_relax‖Ṁ_c‖‖M_c⁻¹‖ at the same state (relaxed Lemma 1 analogue at t_c)",
               (("kappa_relax", 1), ("Mcdot_max", 1), ("Mcinv_max", 1)), ("k_relax",)),
)
"""The pointwise products of docs/pointwise-products.md: the thresholds k_1, k_life and
k_relax use them in place of the product of the factors' sups when they are given
(:func:`rctcert.theorems.thresholds`). Not computed by the engine's per-constant loop: by
:mod:`rctcert.bounds.products` from its per-sample values."""
PRODUCT_BY_NAME = {c.name: c for c in PRODUCTS}

CONSTANT_BY_NAME: dict[str, ConstantDef] = {c.name: c for c in (*CONSTANTS, *PRODUCTS)}

W_KEYS = ("sup‖ΔM q̈_d‖", "‖ΔC‖‖q̇_d‖", "sup‖Δg‖", "‖F_v q̇‖ + ‖f_c‖ + d")
"""The four parts of the ‖w‖ norm-inequality bound, before the factor ‖M⁻¹‖ (N·m), in
:attr:`Bound.terms` (the Neumann split's parts are in :attr:`Bound.split`)."""


@dataclass(frozen=True)
class Witness:
    """Where a bound's worst case was attained: a sampled configuration and the vertex there.

    Attributes:
        sample: Index of the configuration in the samples.
        q: The configuration by joint name (rad, or m for prismatic joints).
        block: For a tree robot computed per block, the joints of the block that attained
            it; None for one block.
        qdot: The velocity vertex by joint (rad/s), for the constants that depend on q̇.
        payload_offset: The payload position in its offset cube (m, payload frame).
        payload_mass: The payload mass of the vertex (kg).
        mass_scale: The links' scale at the vertex (1 ± x).

    """

    sample: int
    q: Mapping[str, float]
    block: tuple[str, ...] | None = None
    qdot: Mapping[str, float] | None = None
    payload_offset: tuple[float, ...] | None = None
    payload_mass: float | None = None
    mass_scale: float | None = None

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Witness:
        """From the certificate's ``bounds.<k>.at`` form (the keys of :meth:`to_dict`)."""
        unknown = set(d) - {f.name for f in fields(cls)}
        if unknown:
            raise ValueError(f"not fields of a witness: {sorted(unknown)}")

        def maybe_tuple(v: Any) -> tuple[Any, ...] | None:
            return None if v is None else tuple(v)

        return cls(sample=int(d["sample"]), q=dict(d["q"]), block=maybe_tuple(d.get("block")),
                   qdot=None if d.get("qdot") is None else dict(d["qdot"]),
                   payload_offset=maybe_tuple(d.get("payload_offset")),
                   payload_mass=d.get("payload_mass"), mass_scale=d.get("mass_scale"))

    def to_dict(self) -> dict[str, Any]:
        """The certificate's ``bounds.<k>.at``: the fields that apply, lists for tuples."""
        out: dict[str, Any] = {}
        for f in fields(self):
            v = getattr(self, f.name)
            if v is None:
                continue
            out[f.name] = (list(v) if isinstance(v, tuple) else
                           dict(v) if isinstance(v, Mapping) else v)
        return out

    def configuration(self, joint_names: Sequence[str]) -> np.ndarray:
        """Q as an array in ``joint_names`` order."""
        return np.array([self.q[j] for j in joint_names], dtype=float)


@dataclass(frozen=True)
class Bound:
    """One bound constant over the region.

    Attributes:
        name: Key in the certificate (``M_max``, ``sigma``, ...).
        value: The value the thresholds use (sup: largest found; inf: smallest found).
        method: How the sets other than q were handled: ``"exact"`` (nothing but q enters),
            ``"vertex"`` (exact vertex enumeration), ``"sound"`` (a proven upper bound for a
            sup, lower bound for an inf), or ``"sampled"`` (some set, the payload position
            inside its offset cube, is only enumerated at points). Over q the value is
            always sampled.
        basis: One sentence saying what the method rests on.
        at: Where the worst case was found (:class:`Witness`).
        per_sample: The per-configuration values, in sample order (not serialised).
        attained: For ``sound`` bounds, the value reached at an actual vertex at the same q.
        terms: The parts of the bound at its worst configuration, by name: for ``w_max``
            the four terms of :data:`W_KEYS` (N·m); None for the other constants.
        split: For ``w_max``, at its worst configuration (rad/s²): the norm inequality's
            value (``norm inequality``), the Neumann split's (``Neumann split``, bound (iii)
            of :mod:`rctcert.bounds.residual`) and the split's parts; ``value`` is the
            smaller of the two at each configuration. None for the other constants.
        product_of_sups: For a pointwise product (:data:`PRODUCTS`), the product of its
            factors' sampled sups, for comparison; None for the other constants.

    """

    name: str
    value: float
    method: Method
    basis: str
    at: Witness
    per_sample: np.ndarray = field(repr=False)
    attained: float | None = None
    terms: dict[str, float] | None = None
    split: dict[str, float] | None = None
    product_of_sups: float | None = None

    @property
    def definition(self) -> ConstantDef:
        """Symbol, unit and meaning."""
        return CONSTANT_BY_NAME[self.name]
