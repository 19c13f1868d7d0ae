"""Local NLP refinement of the sampled worst cases over q (issue 3).

A sampled maximum is a lower estimate of the sup over the region. For each constant whose
worst case depends on q, :func:`refine` starts from the best sampled configurations
(several, spread out over the region) and solves a local NLP with IPOPT (through CasADi)
over q in the region box, the other sets held at the vertex that was worst at the start.
Every eigenvalue and norm is written smoothly through its variational form:

* ``λmax(A) = max xᵀAx`` and ``λmin(A) = min xᵀAx`` over ``‖x‖ = 1``;
* ``‖A‖₂ = max xᵀAy`` over ``‖x‖ = ‖y‖ = 1`` (one pair per norm), ``‖u‖ = max xᵀu``;
* ``λmax(M_c^-½ M M_c^-½) = max xᵀMx`` over ``xᵀM_c x = 1``;
* ``‖M‖/λmin(M_c) = max (xᵀMx)/(yᵀM_c y)`` over ``‖x‖ = ‖y‖ = 1``.

The NLP value is never reported as such. The configuration IPOPT returns is clipped to
the region and handed back to the engine (:meth:`rctcert.bounds.BoundEngine.evaluate`),
which computes the constant there exactly as it does at a sample (every vertex, every
payload position, the sound bound where the engine uses it). That re-evaluated value is
``refined``: it is the engine's value at an actual configuration of the region, so it is
a valid worst-case estimate whatever IPOPT's status, and a mis-specified NLP can only
make refinement useless, never make a bound smaller. When the worst vertex at the new
configuration differs from the one the NLP held fixed, the NLP is solved again from there
with the new vertex (at most ``rounds`` times).

What is refined, per constant (``REFINED_BY`` holds the same text, for the certificate):

* ``M_max``, ``sigma``, ``Mc_max``, ``sigma_c``, ``kappa_life``, ``kappa_relax``: the
  Rayleigh-quotient forms above, at the engine's parameter vertex (all-upper / all-lower)
  and at the payload position that was worst at the start.
* ``Cc_max``, ``Mcdot_max``: ``max xᵀA(q, q̇*)y`` at the velocity vertex q̇* worst at the
  start.
* ``dC_max``: where the engine enumerates the parameter vertices, ``max xᵀΔC(q, q̇*, θ*)y``
  at the worst velocity and parameter vertex of the start. Where the engine uses the
  sound triangle bound ``‖B‖ + Σ r_k‖C_k‖``, the NLP maximises that same expression's
  q-dependence, ``x₀ᵀBy₀ + Σ r_k x_kᵀC_k y_k`` with one unit pair per term.
* ``w_max``: the engine's per-configuration bound is the smaller of the Neumann split of
  :mod:`rctcert.bounds.residual` and the norm inequality; it is not written as an NLP
  (the ``w_max`` problem of :mod:`rctcert.refine.problems` smooths only the norm
  inequality, a different quantity, and is no longer used by :func:`refine`). It is
  refined by a batched compass search over q on the engine's value itself
  (:mod:`rctcert.refine.direct`), never below the sampled value.
* ``Minv_max = 1/σ`` and ``Mcinv_max = 1/σ_c`` follow from the refined ``sigma`` and
  ``sigma_c`` (same configuration).
* A constant that does not depend on q (``M_c`` constant, no Coriolis in the controller)
  is not refined; its status says so.

Cost. Each NLP is built once (the vertex choice, and for the eigenvalue
family the constant itself, are NLP parameters) and cached on the engine; solves are a
few milliseconds to a few tens. The constants are spread over forked worker processes
(``workers``; as the engine's chunks). Starts per constant: :data:`STARTS`.

Usage::

    bounds = engine.run(qs)
    refinements = refine(engine, bounds, qs)
    values = refined_values(refinements)               # what the thresholds use
"""

from rctcert.refine.driver import STARTS, refine, spread_starts
from rctcert.refine.result import (
    DERIVED,
    IPOPT_OK,
    NOT_REFINED,
    REFINED_BY,
    Refinement,
    refined_values,
)

__all__ = ["DERIVED", "IPOPT_OK", "NOT_REFINED", "REFINED_BY", "STARTS", "Refinement",
           "refine", "refined_values", "spread_starts"]
