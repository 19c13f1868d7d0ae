"""Tightness and cost of the grouped velocity bound against exact vertex enumeration.

    python benchmarks/bench_velocity.py [--dofs 4 6 8 10] [--samples 64]
                                        [--budgets 16 64 256 1024] [--seed 0]

On ``bench_dof.py``'s generated chains, the engine is run on the same random
configurations with the velocity budget large enough for exact enumeration (every vertex
of the velocity box) and with smaller budgets (the grouped bound of
``rctcert/bounds/velocity.py`` wherever a constant's vertices times its norms per vertex
exceed it). Per DoF and budget it prints, for each velocity constant, the tightness
``sound / exact`` per configuration (median and max; 1 = exact; it can never be below 1,
which the script asserts) and the engine's wall time per configuration (one process, the
median of ``--repeats`` runs; the machine may be loaded, the timings say so only
relatively).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_dof import write_chain_spec  # noqa: E402  (a sibling script, not a package)

from rctcert.bounds.engine import BoundEngine  # noqa: E402
from rctcert.dynamics.symbolic import Basis  # noqa: E402
from rctcert.problem import resolve  # noqa: E402
from rctcert.spec import load_spec  # noqa: E402

CONSTANTS = ("Cc_max", "Mcdot_max", "dC_max", "w_max")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dofs", type=int, nargs="+", default=[4, 6, 8, 10])
    parser.add_argument("--samples", type=int, default=64)
    parser.add_argument("--budgets", type=int, nargs="+", default=[16, 64, 256, 1024])
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    print("DoF budget  ms/config  " + "  ".join(f"{c + ' med/max':>20}" for c in CONSTANTS))
    with tempfile.TemporaryDirectory() as tmp:
        for n in args.dofs:
            folder = Path(tmp)
            spec = write_chain_spec(folder, n, 64)
            p = resolve(load_spec(spec))
            basis = Basis(p.robot.model, p.robot.payload_joint, p.robot.payload_placement)
            qs = np.random.default_rng(args.seed).uniform(p.q_min, p.q_max,
                                                          size=(args.samples, n))
            exact_budget = 2 ** n * (2 ** (n + 1) + n + 2)  # every constant exact
            rows: dict[int, tuple[float, dict[str, np.ndarray]]] = {}
            for budget in [exact_budget, *sorted(args.budgets, reverse=True)]:
                e = BoundEngine(p, basis, velocity_budget=budget)
                times, bounds = [], None
                for _ in range(args.repeats):
                    t0 = time.perf_counter()
                    bounds = e.run(qs, workers=1)
                    times.append(time.perf_counter() - t0)
                assert bounds is not None
                rows[budget] = (statistics.median(times) / len(qs) * 1e3,
                                {c: bounds[c].per_sample for c in CONSTANTS})
                ratio = {c: rows[budget][1][c] / rows[exact_budget][1][c] for c in CONSTANTS}
                for c in CONSTANTS:
                    assert np.all(ratio[c] >= 1 - 1e-12), (n, budget, c)
                label = "exact" if budget == exact_budget else str(budget)
                cells = "  ".join(f"{np.median(ratio[c]):9.4f}/{ratio[c].max():<10.4f}"
                                  for c in CONSTANTS)
                print(f"{n:>3} {label:>6} {rows[budget][0]:10.2f}  {cells}", flush=True)


if __name__ == "__main__":
    main()
