"""Independent checks of the living-choice proof, reported beside the closed-form thresholds.

* :mod:`~rctcert.checks.states`: the worst states (q, q̇, real robot) to check at.
* :mod:`~rctcert.checks.lmi`: Corollary 2 at a state in numpy (two-sided bounds).
* :mod:`~rctcert.checks.sdp`: Corollary 2 by SDP (cvxpy + Clarabel), every solution re-checked.
* :mod:`~rctcert.checks.riccati`: Lemma 1's Riccati equation, frozen and along runs.
* :mod:`~rctcert.checks.models` / :mod:`~rctcert.checks.simulate`: closed-loop runs of a
  real robot from the uncertainty set; :mod:`~rctcert.checks.plot` draws one as SVG.
* :mod:`~rctcert.checks.empirical`: the empirical minimal gain.

Entry points: :func:`run_checks` (the certificate's ``checks`` and ``thresholds.k_sdp`` /
``k_empirical``), :func:`simulate_result` and :func:`write_trace` (``rctcert simulate``).
"""

from rctcert.checks.plot import plot_trace
from rctcert.checks.run import STATUSES, ChecksReport, run_checks, simulate_result, write_trace
from rctcert.checks.simulate import ScenarioConfig, Trace, run_scenario

__all__ = ["STATUSES", "ChecksReport", "ScenarioConfig", "Trace", "plot_trace", "run_checks",
           "run_scenario", "simulate_result", "write_trace"]
