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
* ``naive``: a plain Python loop doing the engine's own work the obvious way, on a
  subsample: per configuration and per inertial body a pinocchio model holding only that
  body, ``crba`` and ``computeCoriolisMatrix`` at every velocity vertex, and one numpy
  ``eigvalsh``/``norm(·, 2)`` call per matrix the engine takes a norm of.

It prints medians over the repeats and the ratios engine/loop and engine/naive. All three
run with one BLAS thread, as ``rctcert`` itself does (:mod:`rctcert.threads`).
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

from rctcert.bounds.engine import BoundEngine
from rctcert.dynamics.symbolic import Basis
from rctcert.problem import resolve
from rctcert.samples import sample_region
from rctcert.spec import load_spec
from rctcert.threads import one_blas_thread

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


def naive_same_work(engine: BoundEngine, qs: np.ndarray) -> float:
    """Seconds for the engine's per-configuration work done in a naive Python loop."""
    robot = engine.p.robot
    models = []
    for joint in engine.basis.body_joints:  # one model per body, other bodies massless
        m = robot.model.copy()
        for j in range(1, m.njoints):
            if j != joint:
                m.inertias[j] = pin.Inertia.Zero()
        models.append((m, m.createData()))
    full, full_data = robot.model, robot.model.createData()
    v_all = engine.velocity_vertices
    n_norms = engine.eigenproblems_per_configuration()
    t0 = time.perf_counter()
    for q in qs:
        mats = []
        for m, d in models:
            mats.append(pin.crba(m, d, q))
            mats.extend(pin.computeCoriolisMatrix(m, d, q, v) for v in v_all)
        pin.computeGeneralizedGravity(full, full_data, q)
        for i in range(n_norms):
            np.linalg.norm(mats[i % len(mats)], 2)
    return time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("robots", nargs="*", default=["ur5", "panda"])
    parser.add_argument("--samples", type=int, default=4096)
    parser.add_argument("--loop-samples", type=int, default=2048)
    parser.add_argument("--naive-samples", type=int, default=64)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    print(f"{'robot':8} {'engine cfg/s':>13} {'loop cfg/s':>11} {'naive cfg/s':>12} "
          f"{'eng/loop':>9} {'eng/naive':>10}  (medians of {args.repeats}; N = "
          f"{args.samples} / {args.loop_samples} / {args.naive_samples})")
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
        eng, loop, naive = [], [], []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            engine.run(qs)
            eng.append(args.samples / (time.perf_counter() - t0))
            loop.append(args.loop_samples / bare_loop(robot.model, qs[: args.loop_samples], v))
            sub = qs[: args.naive_samples]
            naive.append(args.naive_samples / naive_same_work(engine, sub))
        e, b, nv = (statistics.median(x) for x in (eng, loop, naive))
        print(f"{name:8} {e:13.0f} {b:11.0f} {nv:12.0f} {e / b:9.3f} {e / nv:10.1f}  "
              f"({engine.eigenproblems_per_configuration()} eigenproblems/config, "
              f"{1e6 / e / engine.eigenproblems_per_configuration():.2f} us each; "
              f"set-up {setup:.1f} s, compiled={basis.compiled}, "
              f"dC {'vertex' if engine.params_exact else 'sound'})")


if __name__ == "__main__":
    with one_blas_thread():  # as the command line runs (rctcert/threads.py), for all three
        main()
