"""NLP refinement from few samples against many plain samples, and what it costs.

    python benchmarks/bench_refine.py [--samples 256] [--plain 65536] [--check 4096] [robot ...]

For each robot (default: ur5 and panda, with the uncertainty of their shipped specs):

1. ``--samples`` scrambled Sobol points (seed 0), the bound engine on them, then
   :func:`rctcert.refine.refine` (4 starts per constant);
2. ``--plain`` scrambled Sobol points with another seed (1), the engine alone;
3. per constant: the sampled worst case of (1), the refined value, the plain worst case of
   (2), the gap ``(plain − refined)/|plain|`` for a sup (``(refined − plain)/|plain|`` for
   an inf; negative = refinement found a worse case than all the plain samples), and the
   refinement time. The issue's requirement is gap ≤ 0.5 % for every constant.
4. The overhead on the default check: :func:`rctcert.check.check` on the shipped spec
   (``--check`` samples), then refinement of its bounds on a fresh engine (NLPs built,
   both cores), ``--repeats`` times interleaved; medians. The issue allows at most a third
   on ur5.

It also prints the scenario ε at 99 % confidence for ``--check`` iid samples.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import time
from pathlib import Path

from rctcert.bounds.constants import CONSTANT_BY_NAME
from rctcert.bounds.engine import BoundEngine
from rctcert.bounds.scenario_bound import scenario_epsilon
from rctcert.check import check
from rctcert.dynamics.symbolic import Basis
from rctcert.problem import resolve
from rctcert.refine import refine
from rctcert.samples import sample_region
from rctcert.spec import load_spec

SPECS = Path(__file__).resolve().parent.parent / "specs"


def engine_for(name: str) -> BoundEngine:
    problem = resolve(load_spec(SPECS / f"{name}.toml"))
    robot = problem.robot
    return BoundEngine(problem, Basis(robot.model, robot.payload_joint, robot.payload_placement))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("robots", nargs="*", default=["ur5", "panda"])
    parser.add_argument("--samples", type=int, default=256)
    parser.add_argument("--plain", type=int, default=65536)
    parser.add_argument("--check", type=int, default=4096)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    eps = scenario_epsilon(args.check, 0.99)
    print(f"scenario ε at 99 % confidence over {args.check} iid samples: {eps:.6g} "
          f"({100 * eps:.4g} % of the region)")
    for name in args.robots:
        # --- 1: few samples + refinement (a fresh engine: NLP construction included)
        engine = engine_for(name)
        p = engine.p
        qs = sample_region(p.q_min, p.q_max, args.samples, seed=0)
        t0 = time.perf_counter()
        bounds = engine.run(qs)
        t_few = time.perf_counter() - t0
        t0 = time.perf_counter()
        refs = refine(engine, bounds, qs)
        t_refine = time.perf_counter() - t0
        # --- 2: many plain samples
        plain_qs = sample_region(p.q_min, p.q_max, args.plain, seed=1)
        t0 = time.perf_counter()
        plain = engine.run(plain_qs)
        t_plain = time.perf_counter() - t0
        print(f"\n{name}: {args.samples} samples {t_few:.2f} s + refinement {t_refine:.2f} s; "
              f"{args.plain} plain samples {t_plain:.1f} s")
        print(f"{'constant':12} {'kind':4} {'sampled-' + str(args.samples):>14} "
              f"{'refined':>14} {'plain-' + str(args.plain):>14} {'gap':>9} {'time':>7}  status")
        worst_gap = -1.0
        for key, r in refs.items():
            kind = CONSTANT_BY_NAME[key].kind
            ref = plain[key].value
            gap = (ref - r.value) / abs(ref) if kind == "sup" else (r.value - ref) / abs(ref)
            worst_gap = max(worst_gap, gap)
            print(f"{key:12} {kind:4} {r.sampled:14.7g} {r.value:14.7g} {ref:14.7g} "
                  f"{100 * gap:8.3f}% {r.seconds:6.3f}s  {r.status}")
        print(f"largest gap: {100 * worst_gap:.3f} % (requirement: ≤ 0.5 %)")
        # --- 4: overhead on the default check
        spec = load_spec(SPECS / f"{name}.toml")
        spec = dataclasses.replace(spec, sampling=dataclasses.replace(spec.sampling,
                                                                     samples=args.check))
        t_checks, t_refines = [], []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            result = check(spec)
            t_checks.append(time.perf_counter() - t0)
            engine = engine_for(name)
            t0 = time.perf_counter()
            refs = refine(engine, result.bounds, result.samples)
            t_refines.append(time.perf_counter() - t0)
        tc, tr = statistics.median(t_checks), statistics.median(t_refines)
        print(f"check at {args.check} samples: {tc:.2f} s; refinement {tr:.2f} s "
              f"(+{100 * tr / tc:.1f} %)  [check {', '.join(f'{t:.2f}' for t in t_checks)}; "
              f"refine {', '.join(f'{t:.2f}' for t in t_refines)}]")
        print(f"{'constant':12} {'sampled-' + str(args.check):>14} {'refined':>14} {'change':>9}")
        for key, r in refs.items():
            print(f"{key:12} {r.sampled:14.7g} {r.value:14.7g} {100 * r.gain:8.3f}%")


if __name__ == "__main__":
    main()
