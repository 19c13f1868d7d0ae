"""Configurations per second of the bound engine, against a bare pinocchio loop.

    python benchmarks/bench_bounds.py [--samples 4096] [--repeats 5] [robot ...]

For each robot (default: ur5 and panda, with the uncertainty of their shipped specs) it
times, in the same process and interleaved so that machine noise hits both alike:

* ``engine``: :class:`rctcert.bounds.BoundEngine` on N configurations, the full workload of
  ``rctcert check`` (all twelve constants, every velocity, acceleration and parameter
  vertex, two models).
* ``loop``: a plain Python loop of pinocchio calls doing much less: per configuration one
  ``crba``, one ``computeCoriolisMatrix`` at one velocity, one ``computeGeneralizedGravity``,
  ``eigvalsh(M)`` and ``norm(C, 2)`` (the "MIN" workload of shared/design/performance.md).

It prints medians over the repeats and the ratio engine/loop in configurations per second.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

from rctcert.bounds import BoundEngine
from rctcert.problem import resolve
from rctcert.samples import sample_region
from rctcert.spec import load_spec
from rctcert.symbolic import Basis

SPECS = Path(__file__).resolve().parent.parent / "specs"


def bare_loop(model: pin.Model, qs: np.ndarray, v: np.ndarray) -> float:
    """Seconds for the MIN workload in a Python loop of pinocchio + numpy calls."""
    data = model.createData()
    t0 = time.perf_counter()
    for q in qs:
        m = pin.crba(model, data, q)
        c = pin.computeCoriolisMatrix(model, data, q, v)
        pin.computeGeneralizedGravity(model, data, q)
        np.linalg.eigvalsh(m)
        np.linalg.norm(c, 2)
    return time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("robots", nargs="*", default=["ur5", "panda"])
    parser.add_argument("--samples", type=int, default=4096)
    parser.add_argument("--loop-samples", type=int, default=2048)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    print(f"{'robot':8} {'engine cfg/s':>14} {'loop cfg/s':>12} {'ratio':>7}  "
          f"(medians of {args.repeats}; engine N={args.samples}, loop N={args.loop_samples})")
    for name in args.robots:
        problem = resolve(load_spec(SPECS / f"{name}.toml"))
        robot = problem.robot
        t0 = time.perf_counter()
        basis = Basis(robot.model, robot.payload_joint, robot.payload_placement)
        setup = time.perf_counter() - t0
        engine = BoundEngine(problem, basis)
        qs = sample_region(problem.q_min, problem.q_max, args.samples, seed=0)
        v = problem.qdot_max.copy()
        engine.run(qs[:256])  # warm up caches and the compiled library
        eng, loop = [], []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            engine.run(qs)
            eng.append(args.samples / (time.perf_counter() - t0))
            loop.append(args.loop_samples / bare_loop(robot.model, qs[: args.loop_samples], v))
        e, b = statistics.median(eng), statistics.median(loop)
        print(f"{name:8} {e:14.0f} {b:12.0f} {e / b:7.2f}  "
              f"(basis set-up {setup:.1f} s, compiled={basis.compiled}, "
              f"dC {'vertex' if engine.params_exact else 'sound'}, "
              f"{len(engine.velocity_vertices)} velocity vertices)")


if __name__ == "__main__":
    main()
