"""Independent checks of the living-choice proof, reported beside the closed-form thresholds.

* :mod:`~rctcert.checks.inputs`: what the checks take from the pipeline (typed results).
* :mod:`~rctcert.checks.state_model`: the states (q, q̇, real robot) and their matrices.
* :mod:`~rctcert.checks.worst_states`: how the worst states to check at are chosen.
* :mod:`~rctcert.checks.lmi`: Corollary 2 at a state in numpy (two-sided bounds).
* :mod:`~rctcert.checks.sdp`: Corollary 2 by SDP (cvxpy + Clarabel), every solution re-checked.
* :mod:`~rctcert.checks.riccati`: Lemma 1's Riccati equation, frozen and along runs.
* :mod:`~rctcert.checks.models`: the real robot drawn from the uncertainty set, the controller's.
* :mod:`~rctcert.checks.scenarios`: a closed-loop scenario drawn from a seed.
* :mod:`~rctcert.checks.simulate`: one closed-loop run of a scenario, and its checks.
* :mod:`~rctcert.checks.trace`: a run's record and its files; :mod:`~rctcert.checks.plot`
  draws one as SVG.
* :mod:`~rctcert.checks.workers`: independent runs in parallel worker processes, in order.
* :mod:`~rctcert.checks.empirical`: the empirical minimal gain.
* :mod:`~rctcert.checks.entries`: the certificate entry of each check.
* :mod:`~rctcert.checks.run`: :func:`run_checks`, which runs them all.
* :mod:`~rctcert.checks.single_run`: one scenario for ``rctcert simulate``, written to files.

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
    "run_checks": "rctcert.checks.run",
    "simulate_result": "rctcert.checks.single_run", "write_trace": "rctcert.checks.single_run",
    "ScenarioConfig": "rctcert.checks.scenarios", "Trace": "rctcert.checks.trace",
    "run_scenario": "rctcert.checks.simulate",
}

if TYPE_CHECKING:  # pragma: no cover
    from rctcert.checks.plot import plot_trace
    from rctcert.checks.run import STATUSES, ChecksReport, run_checks
    from rctcert.checks.scenarios import ScenarioConfig
    from rctcert.checks.simulate import run_scenario
    from rctcert.checks.single_run import simulate_result, write_trace
    from rctcert.checks.trace import Trace


__getattr__ = exports(__name__, _EXPORTS)


__all__ = ["STATUSES", "ChecksReport", "ScenarioConfig", "Trace", "plot_trace", "run_checks",
           "run_scenario", "simulate_result", "write_trace"]
