"""The closed-loop scenario check, one run after another against spread over worker processes.

    python benchmarks/bench_scenarios.py [--scenarios 4 8] [--repeat 3] [--workers N] [robot]

Certifies the robot's shipped spec (default ur5) once, then times
:func:`rctcert.checks.run_checks` with only the scenario runs (no SDP, no frozen Riccati,
no empirical gain) at the spec's k_v (else the lowest closed-form threshold), sequentially
(``workers=1``) and in parallel (``--workers``, default the usable cores or
``RCTCERT_WORKERS``), and prints the median wall time of ``--repeat`` runs of each. Each
parallel result is checked to equal the sequential one.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

from rctcert.bounds.engine import default_workers
from rctcert.check import check
from rctcert.checks import run_checks
from rctcert.spec import load_spec

SPECS = Path(__file__).resolve().parent.parent / "specs"
THEOREMS = ("k_life", "k_relax", "k_original")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("robot", nargs="?", default="ur5")
    parser.add_argument("--scenarios", type=int, nargs="+", default=[4, 8])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--workers", type=int, default=None)
    args = parser.parse_args()
    workers = args.workers or default_workers()
    result = check(load_spec(SPECS / f"{args.robot}.toml"))
    kv = result.problem.spec.controller.kv or min(result.thresholds[k].value for k in THEOREMS)
    print(f"== {args.robot}: k_v = {kv:.4g} 1/s, {workers} workers, "
          f"median of {args.repeat} runs")
    for n in args.scenarios:
        times: dict[int, list[float]] = {1: [], workers: []}
        reference = None
        for _ in range(args.repeat):
            for w in times:
                t0 = time.perf_counter()
                rep = run_checks(result.check_inputs, kv=kv, sdp=False, riccati=False,
                                 scenarios=n, workers=w)
                times[w].append(time.perf_counter() - t0)
                reference = reference or rep.to_dict()
                assert rep.to_dict() == reference, "the parallel runs differ"
        seq, par = statistics.median(times[1]), statistics.median(times[workers])
        print(f"  {n:2d} scenarios: sequential {seq:7.2f} s, {workers} workers {par:7.2f} s, "
              f"speed-up {seq / par:4.2f}x")


if __name__ == "__main__":
    main()
