"""Independent checks of the living-choice proof, reported beside the closed-form thresholds.

* :mod:`~rctcert.checks.states`: the worst states (q, q̇, real robot) to check at.
* :mod:`~rctcert.checks.lmi`: Corollary 2 at a state in numpy (two-sided bounds).
* :mod:`~rctcert.checks.sdp`: Corollary 2 by SDP (cvxpy + Clarabel), every solution re-checked.
* :mod:`~rctcert.checks.riccati`: Lemma 1's Riccati equation, frozen and along runs.
* :mod:`~rctcert.checks.models` / :mod:`~rctcert.checks.simulate`: closed-loop runs of a
  real robot from the uncertainty set; :mod:`~rctcert.checks.plot` draws one as SVG.
* :mod:`~rctcert.checks.empirical`: the empirical minimal gain.

Entry points: :func:`run_checks` on a :class:`~rctcert.checks.inputs.CheckInputs` (the
certificate's ``checks`` and ``thresholds.k_sdp`` / ``k_empirical``), :func:`simulate_result`
and :func:`write_trace` (``rctcert simulate``). They are imported on first use, so that the
pipeline can build the inputs without loading cvxpy and SciPy's integrators.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from rctcert.lazy import exports

_EXPORTS = {
    "plot_trace": "rctcert.checks.plot",
    "STATUSES": "rctcert.checks.run", "ChecksReport": "rctcert.checks.run",
    "run_checks": "rctcert.checks.run", "simulate_result": "rctcert.checks.run",
    "write_trace": "rctcert.checks.run",
    "ScenarioConfig": "rctcert.checks.simulate", "Trace": "rctcert.checks.simulate",
    "run_scenario": "rctcert.checks.simulate",
}

if TYPE_CHECKING:  # pragma: no cover
    from rctcert.checks.plot import plot_trace
    from rctcert.checks.run import (
        STATUSES,
        ChecksReport,
        run_checks,
        simulate_result,
        write_trace,
    )
    from rctcert.checks.simulate import ScenarioConfig, Trace, run_scenario


__getattr__ = exports(__name__, _EXPORTS)


__all__ = ["STATUSES", "ChecksReport", "ScenarioConfig", "Trace", "plot_trace", "run_checks",
           "run_scenario", "simulate_result", "write_trace"]
