"""``run_checks``: the independent checks of the living-choice proof, beside the closed forms.

    worst states ──► Corollary 2 by SDP (per state, batch, margin at k_v)
                 └─► Riccati, frozen in time (the μI branch at each state)
    scenarios ────► closed-loop runs ──► Riccati along the runs, the three checks per run
                                     └─► empirical minimal gain (bisection in k_v)

Every check reports a status from :data:`STATUSES`, its margin and its inputs. A solver or
integrator failure, or a solution that does not survive its re-check, is ``solver-error``;
a check that needs a gain when none is given is ``inconclusive`` (its gain-free part, such
as the SDP gain, is still computed).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rctcert.bounds.blocks import independent_blocks
from rctcert.checks.adversarial import adversarial_scenarios
from rctcert.checks.empirical import minimal_gain, threshold_entry
from rctcert.checks.entries import (
    THEOREMS,
    corollary2_entry,
    k_sdp_entry,
    riccati_frozen_entry,
    simulation_entries,
)
from rctcert.checks.inputs import CheckInputs
from rctcert.checks.scenarios import ScenarioConfig
from rctcert.checks.simulate import run_scenario
from rctcert.checks.state_model import StateModel, States
from rctcert.checks.trace import Trace
from rctcert.checks.workers import map_runs
from rctcert.checks.worst_states import DEFAULT_STATES, select_states
from rctcert.status import CheckStatus

STATUSES = tuple(CheckStatus)
"""Every status a check may report (:class:`rctcert.status.CheckStatus`)."""


TREE_STATE_JOINTS = 21
"""Most moving joints of a tree whose state checks are run (its blocks' velocities are
chosen together; a chain's are chosen group by group at any size,
:mod:`rctcert.checks.worst_states`)."""


@dataclass
class ChecksReport:
    """What :func:`run_checks` found.

    Attributes:
        checks: Certificate entries by check name (``corollary2_sdp``, ``riccati_frozen``,
            ``riccati_trajectories``, ``simulation``); only the checks that ran.
        thresholds: ``k_sdp`` (and ``k_empirical`` when it ran), as threshold entries.
        timings: Seconds per stage (kept out of the certificate, which is deterministic).
        traces: The closed-loop runs at the given gain (not serialised).
        states: The states the SDP and the frozen Riccati ran at (not serialised).

    """

    checks: dict[str, dict[str, Any]] = field(default_factory=dict)
    thresholds: dict[str, dict[str, Any]] = field(default_factory=dict)
    timings: dict[str, float] = field(default_factory=dict)
    traces: list[Trace] = field(default_factory=list, repr=False)
    states: States | None = field(default=None, repr=False)

    def to_dict(self) -> dict[str, Any]:
        """The certificate's ``checks`` object."""
        return {name: dict(entry) for name, entry in self.checks.items()}

    @property
    def statuses(self) -> dict[str, str]:
        """Status per check."""
        return {name: entry["status"] for name, entry in self.checks.items()}


def run_checks(result: CheckInputs, *, kv: float | None, sdp: bool = True, riccati: bool = True,
               scenarios: int = 0, seed: int = 0, empirical: bool = False,
               states: int = DEFAULT_STATES, config: ScenarioConfig | None = None,
               workers: int | None = None) -> ChecksReport:
    """Run the independent checks on the pipeline's stage results.

    Args:
        result: The stage results the checks need (bounds, thresholds, the gating
            theorem's α, refined witnesses).
        kv: The gain to check (1/s); None computes the gain-free parts only.
        sdp: Corollary 2 by SDP at the worst states.
        riccati: The frozen-time Riccati solve at the same states.
        scenarios: Closed-loop runs (seeds ``seed, seed + 1, ...``); 0 for none. When
            positive, the adversarial scenarios through the bounds' witnesses (ids < 0,
            :mod:`rctcert.checks.adversarial`) run after them, in the runs and in the
            empirical bisection.
        seed: First scenario seed.
        empirical: Also bisect k_v for the empirical minimal gain (needs ``scenarios``).
        states: How many worst states the SDP and the frozen Riccati use.
        config: Scenario settings.
        workers: Worker processes the scenario runs (and the empirical bisection's runs
            at each gain; from 10 joints the per-state SDPs and the choice of the worst
            velocities) are spread over; default the usable cores
            (:func:`rctcert.checks.workers.usable_workers`). The results do not depend on it.

    """
    report = ChecksReport()
    problem = result.problem
    mu = float(problem.spec.controller.mu)
    gr = result.robustness
    names = problem.joint_names

    moving = int(np.count_nonzero(problem.qdot_max > 0))
    if ((sdp or riccati) and moving > TREE_STATE_JOINTS
            and len(independent_blocks(problem.robot.model)) >= 2):
        # A tree whose blocks the bounds took one by one (rctcert.bounds.blocks): Corollary 2's L
        # is a full matrix, so the state checks do not split per block, and the whole
        # velocity box has too many vertices to choose their states from.
        why = (f"not run: {moving} moving joints, so the states would be chosen over the "
               f"2^{moving - 1} vertices of the whole velocity box (at most "
               f"{TREE_STATE_JOINTS} joints for a tree); the bounds were computed per independent "
               "block, but this check couples the blocks (L is a full matrix)")
        for name, on in (("corollary2_sdp", sdp), ("riccati_frozen", riccati)):
            if on:
                report.checks[name] = {"status": CheckStatus.INCONCLUSIVE, "kv": kv,
                                       "samples": 0, "reason": why}
        sdp = riccati = False

    if sdp or riccati:
        t0 = time.perf_counter()
        model = StateModel(problem, result.basis)  # the check's own, when it carries one
        st, selection = select_states(model, result.bounds, result.samples, count=states,
                                      extra=dict(result.refined), workers=workers)
        report.states = st
        report.timings["states"] = time.perf_counter() - t0
        if sdp:
            t0 = time.perf_counter()
            entry, k_sdp = corollary2_entry(st, mu, kv, names, selection, workers)
            report.timings["corollary2_sdp"] = time.perf_counter() - t0
            report.checks["corollary2_sdp"] = entry
            report.thresholds["k_sdp"] = k_sdp_entry(k_sdp, entry, result)
        if riccati:
            t0 = time.perf_counter()
            entry = riccati_frozen_entry(st, mu, kv, names, result)
            report.timings["riccati_frozen"] = time.perf_counter() - t0
            report.checks["riccati_frozen"] = entry

    seeds = [seed + i for i in range(scenarios)]
    if scenarios > 0:
        t0 = time.perf_counter()
        adversarial = adversarial_scenarios(problem, result.bounds, result.refined, config)
        seeds += list(adversarial)
        report.timings["adversarial"] = time.perf_counter() - t0
        # A run checks the gating theorem's conclusion after T_b; both need a finite α and a
        # positive σ_P (a proof whose σ is not positive yet has neither: T_b is infinite).
        defined = math.isfinite(gr.alpha) and gr.alpha > 0 and gr.sigma > 0
        no_run: str | None = None if kv is None or defined else (
            f"not run: the gating theorem's α = {gr.alpha:g} and σ_P = {gr.sigma:g} leave "
            "its reaching time T_b and ultimate bound undefined (a σ that is not proven "
            "positive: every threshold is then infinite), so no run could check its "
            "conclusion")
        if kv is not None and defined:
            gain = kv

            def one(s: int) -> Trace:
                return run_scenario(problem, gain, mu, gr.alpha, s, sigma=gr.sigma,
                                    metric=gr.lyapunov.metric, config=config,
                                    scenario=adversarial.get(s))

            report.traces = map_runs(one, seeds, workers)  # in the order of the seeds
        sim, traj = simulation_entries(report.traces, seeds, kv, config or ScenarioConfig(), gr,
                                       reason=no_run)
        report.timings["simulation"] = time.perf_counter() - t0
        report.checks["riccati_trajectories"] = traj
        report.checks["simulation"] = sim
        if empirical and defined:
            start = min(result.thresholds[k].value for k in THEOREMS)
            emp = minimal_gain(problem, mu=mu, alpha=gr.alpha, sigma=gr.sigma,
                               metric=gr.lyapunov.metric, seeds=seeds, k_start=start,
                               config=config, workers=workers, scenarios=adversarial)
            others = {k: result.thresholds[k].value for k in THEOREMS}
            if "k_sdp" in report.thresholds and report.thresholds["k_sdp"]["value"]:
                others["k_sdp"] = report.thresholds["k_sdp"]["value"]
            report.thresholds["k_empirical"] = threshold_entry(emp, seeds, others)
            report.timings["empirical"] = emp.seconds
    return report


__all__ = ["STATUSES", "ChecksReport", "run_checks"]
