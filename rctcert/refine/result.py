"""The outcome of refining one constant (:class:`Refinement`), and the labels it carries."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from rctcert.bounds.constants import CONSTANT_BY_NAME

IPOPT_OK = ("Solve_Succeeded", "Solved_To_Acceptable_Level")
"""IPOPT return statuses that mean a local optimum was found."""

NOT_REFINED = "not refined"
"""Prefix of the status of a constant that refinement leaves as sampled."""

DERIVED = {"Minv_max": "sigma", "Mcinv_max": "sigma_c"}
"""Constants that are the reciprocal of another one, at the same configuration."""

REFINED_BY: Mapping[str, str] = {
    "M_max": "IPOPT: max xᵀM(q)x over ‖x‖ = 1 and q in the region, M at the all-upper "
             "vertex and the start's worst payload position.",
    "sigma": "IPOPT: min xᵀM(q)x over ‖x‖ = 1 and q in the region, M at the all-lower "
             "vertex.",
    "Mc_max": "IPOPT: max xᵀM_c(q)x over ‖x‖ = 1 and q in the region.",
    "sigma_c": "IPOPT: min xᵀM_c(q)x over ‖x‖ = 1 and q in the region.",
    "Minv_max": "1/σ at the refined σ's configuration.",
    "Mcinv_max": "1/σ_c at the refined σ_c's configuration.",
    "Cc_max": "IPOPT: max xᵀC_c(q, q̇*)y over ‖x‖ = ‖y‖ = 1 and q, q̇* the start's worst "
              "velocity vertex.",
    "dC_max": "IPOPT over q at the start's worst velocity vertex (and parameter vertex when "
              "the engine enumerates them; else the triangle bound ‖B‖ + Σ r_k‖C_k‖ with one "
              "unit pair (x_k, y_k) per term).",
    "w_max": "Compass search over q on the engine's own per-configuration ‖w‖ bound (the "
             "smaller of the Neumann split and the norm inequality), every point re-evaluated "
             "by the engine (rctcert.refine.direct); the NLP writes only the norm inequality.",
    "Mcdot_max": "IPOPT: max xᵀ(Σ_k q̇*_k ∂M_c/∂q_k)y over ‖x‖ = ‖y‖ = 1 and q, q̇* the "
                 "start's worst velocity vertex.",
    "kappa_life": "IPOPT: max (xᵀMx)/(yᵀM_c y) over ‖x‖ = ‖y‖ = 1 and q (‖M‖/λmin(M_c) at "
                  "the same q).",
    "kappa_relax": "IPOPT: max xᵀMx over xᵀM_c x = 1 and q (generalised λmax).",
}


@dataclass(frozen=True)
class Refinement:
    """The refined worst case of one bound constant.

    Attributes:
        name: Key of the constant (``M_max``, ``sigma``, ...).
        sampled: The sampled worst case (``Bound.value``).
        refined: The engine's own value at the best configuration the NLP reached (over
            every start and round). Equal to ``sampled`` when the constant was not refined
            or every solve failed.
        value: The worse of the two (sup: the larger; inf: the smaller): what the
            thresholds use.
        q: Where ``value`` is attained, by joint.
        status: IPOPT's return status at the start that gave ``refined`` (e.g.
            ``"Solve_Succeeded"``), or a sentence beginning with ``"not refined"``, or
            ``"derived from sigma: ..."``, or ``"failed: ..."``.
        starts_tried: Starts from which an NLP was solved.
        seconds: Wall time spent on this constant (NLP construction included).
        at: Where ``value`` is attained, in the format of ``Bound.at`` (``q``, and
            ``qdot`` / ``payload_offset`` where the constant has that witness). Holds
            ``sample`` only when the sampled value was kept.
        nlp_value: The NLP's own optimum at ``refined``'s solve (a diagnostic: ``refined``
            is at least this up to IPOPT's tolerance, since the engine also maximises over
            the vertices the NLP held fixed). ``None`` when no NLP was solved.
        start_statuses: IPOPT's status from each start (last round).
        details: Extra values at ``value``'s configuration: ``attained`` for a sound
            ``dC_max``; ``w_terms`` (the four parts of the ‖w‖ bound, N·m) for ``w_max``.
        refined_at: Where ``refined`` is attained, in the format of ``Bound.at`` (``None``
            if nothing was solved); ``refined_at["q"]`` is the configuration by joint.
        refined_by: How ``refined`` was obtained, when not :data:`REFINED_BY`'s text (the
            block-wise combination of :func:`rctcert.refine.blocks.refine_blocks`).

    """

    name: str
    sampled: float
    refined: float
    value: float
    q: dict[str, float]
    status: str
    starts_tried: int
    seconds: float
    at: dict[str, Any] = field(default_factory=dict)
    nlp_value: float | None = None
    start_statuses: tuple[str, ...] = ()
    details: dict[str, Any] = field(default_factory=dict)
    refined_at: dict[str, Any] | None = None
    refined_by: str | None = None

    @property
    def refined_q(self) -> dict[str, float] | None:
        """Where ``refined`` is attained, by joint (``None`` if nothing was solved)."""
        return None if self.refined_at is None else self.refined_at["q"]

    @property
    def improved(self) -> bool:
        """Whether refinement found a worse case than the samples."""
        kind = CONSTANT_BY_NAME[self.name].kind
        return self.refined > self.sampled if kind == "sup" else self.refined < self.sampled

    @property
    def gain(self) -> float:
        """Relative change of the bound from sampled to ``value`` (≥ 0; 0.01 = 1 % worse)."""
        if self.sampled == 0:
            return 0.0
        return abs(self.value - self.sampled) / abs(self.sampled)

    def entry(self) -> dict[str, Any]:
        """The fields the certificate records beside ``value`` and ``method``.

        ``value`` and ``at`` (where the value is attained) are left to the caller, who
        replaces the bound's own with :attr:`value` and :attr:`at`.
        """
        out: dict[str, Any] = {
            "sampled": self.sampled,
            "refined": self.refined,
            "refined_at": self.refined_at,
            "refined_by": (self.refined_by if self.refined_by is not None
                           else REFINED_BY.get(self.name, "")),
            "refine_status": self.status,
            "refine_starts": self.starts_tried,
        }
        out.update(self.details)
        return out


def refined_values(refinements: Mapping[str, Refinement]) -> dict[str, float]:
    """``{name: value}``: the worse of sampled and refined, for the thresholds."""
    return {name: r.value for name, r in refinements.items()}
