"""One scenario for ``rctcert simulate``: run with the certificate's settings, written out.

:func:`simulate_result` runs one seed's closed-loop scenario with the certificate's μ and
the gating theorem's α; :func:`write_trace` writes its traces (CSV or npz), its checks
(JSON) and an SVG plot.
"""

from __future__ import annotations

import json
from pathlib import Path

from rctcert.certificate.document import _clean
from rctcert.checks.adversarial import ADVERSARIAL, adversarial_scenarios
from rctcert.checks.entries import THEOREMS
from rctcert.checks.inputs import CheckInputs
from rctcert.checks.plot import plot_trace
from rctcert.checks.scenarios import ScenarioConfig
from rctcert.checks.simulate import run_scenario
from rctcert.checks.trace import Trace


def simulate_result(result: CheckInputs, seed: int, *, kv: float | None = None,
                    duration: float | None = None, config: ScenarioConfig | None = None
                    ) -> Trace:
    """Run the scenario ``seed`` with the certificate's μ and the gating theorem's α.

    The gain is ``kv`` if given, else the spec's, else the lowest closed-form threshold
    (so that a spec without gains still shows a certified run). A negative ``seed`` is
    an adversarial scenario (:data:`~rctcert.checks.adversarial.ADVERSARIAL`), rebuilt
    from the bounds' witnesses as the checks build it.

    Raises:
        ValueError: A negative ``seed`` that names no adversarial scenario.

    """
    spec_kv = result.problem.spec.controller.kv
    gain = kv if kv is not None else spec_kv
    if gain is None:
        gain = min(result.thresholds[k].value for k in THEOREMS)
    gr = result.robustness
    scenario = None
    if seed < 0:
        if seed not in ADVERSARIAL:
            raise ValueError(f"seed {seed}: negative seeds are the adversarial scenarios "
                             f"{sorted(ADVERSARIAL)}")
        scenario = adversarial_scenarios(result.problem, result.bounds, result.refined,
                                         config)[seed]
    return run_scenario(result.problem, float(gain), float(result.problem.spec.controller.mu),
                        gr.alpha, seed, duration, sigma=gr.sigma, metric=gr.lyapunov.metric,
                        config=config, scenario=scenario)


def write_trace(trace: Trace, folder: str | Path, *, fmt: str = "csv",
                joint_names: tuple[str, ...] | None = None) -> dict[str, Path]:
    """Write a run's traces (``fmt`` csv | npz), its checks (JSON) and an SVG plot.

    Files are named ``scenario-<seed>.{csv,npz,json,svg}`` in ``folder`` (created).
    """
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    stem = out / f"scenario-{trace.scenario.get('seed')}"
    if fmt == "csv":
        data = trace.save_csv(stem.with_suffix(".csv"))
    elif fmt == "npz":
        data = trace.save_npz(stem.with_suffix(".npz"))
    else:
        raise ValueError(f"unknown trace format {fmt!r}; use csv or npz")
    meta = stem.with_suffix(".json")
    meta.write_text(json.dumps(_clean({"checks": trace.checks, "scenario": trace.scenario}),
                               indent=2, ensure_ascii=False) + "\n", encoding="utf-8")
    plot = plot_trace(trace, stem.with_suffix(".svg"), joint_names)
    return {"traces": data, "checks": meta, "plot": plot}


__all__ = ["simulate_result", "write_trace"]
