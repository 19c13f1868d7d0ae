"""Per-cell bounds of κ_relax's generalised eigenvalue (rctcert.prove.pencil) on a robot.

    python benchmarks/bench_pencil.py [--cells 256] [--points 30] [--floor F] [robot]

For each cell half-width (0.4, 0.2, 0.1, 0.05 rad) it draws ``--cells`` random cells of
the shipped spec's robot (default ur5, full turns), bounds sup λ_max(M_c⁻¹ M_up) on each
(one process, one BLAS thread), and prints the time per cell (median of 3 runs), the
median of bound / value at the centre, the cells left unbounded (+inf: M_c not certified
positive definite at their vertices) and whether the bound held at ``--points`` random
configurations per cell (the family's own floating-point generalised eigenvalues; the
tests compare with pinocchio). ``--floor F`` gives M_c the floor F ≤ σ_c (kg·m²): the
unbounded cells then take max λ_max(M_up) / F.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from rctcert.problem import resolve  # noqa: E402
from rctcert.prove.pencil import PencilFamily, PencilSpec  # noqa: E402
from rctcert.prove.targets import Models  # noqa: E402
from rctcert.spec import load_spec  # noqa: E402

SPECS = Path(__file__).resolve().parent.parent / "specs"
RADII = (0.4, 0.2, 0.1, 0.05)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("robot", nargs="?", default="ur5")
    ap.add_argument("--cells", type=int, default=256)
    ap.add_argument("--points", type=int, default=30)
    ap.add_argument("--floor", type=float, default=0.0)
    args = ap.parse_args()
    problem = resolve(load_spec(SPECS / f"{args.robot}.toml"))
    models = Models(problem)
    spec = PencilSpec.of("kappa relax", models.q, models.controller(), models.upper(),
                         models.revolute)
    family = PencilFamily(dataclasses.replace(spec, floor=args.floor))
    d, rng = len(family.active), np.random.default_rng(0)
    print(f"{args.robot}: {d} active joints, {3 ** d} vertex combinations per cell, "
          f"floor {args.floor:g}")
    print(f"  {'radius':>6} {'ms/cell':>8} {'bound/centre':>13} {'unbounded':>10} {'sound':>6}")
    for r in RADII:
        centre = rng.uniform(-np.pi, np.pi, (args.cells, d))
        radius = np.full((args.cells, d), r)
        family(centre[:4], radius[:4])  # warm the polytope cache
        times = []
        for _ in range(3):
            t0 = time.perf_counter()
            b = family(centre, radius, lower=False)
            times.append(time.perf_counter() - t0)
        sound = True
        for k in range(args.cells):
            for _ in range(args.points):
                q = np.zeros(problem.robot.dof)
                q[list(family.active)] = centre[k] + rng.uniform(-r, r, d)
                sound &= family.eigenvalues(q)[1] <= b.lam_max[k]
        finite = np.isfinite(b.lam_max)
        ratio = np.median(b.lam_max[finite] / b.centre_max[finite]) if finite.any() else np.inf
        print(f"  {r:6.2f} {1e3 * np.median(times) / args.cells:8.2f} {ratio:13.4f} "
              f"{int((~finite).sum()):>10} {sound!s:>6}")


if __name__ == "__main__":
    main()
