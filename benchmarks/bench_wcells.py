"""‖w‖'s per-cell bound with and without the lifted terms (rctcert.prove.wlift), per radius.

    python benchmarks/bench_wcells.py [--cells 32] [--points 32] [--floor 0.0125]
                                      [--radii 0.4 0.2 0.1 0.05] [robot]

For the robot's ‖w‖ search (default ur5, its shipped spec), with σ floored at
``--floor`` kg·m² (what the σ search proves first in a full proof; ur5's 600 s proof gives
0.0127), on ``--cells`` random cells per radius (every active joint that half-width,
centres uniform in the region, seed 0): the median, 90th percentile and largest ratio of
the cell's bound to the best of ``--points`` random configurations inside it, and the
milliseconds per cell (one process, one BLAS thread), for

* ``mean-value``: the forms of rctcert.prove.wbound alone (WFamily without lifted terms);
* ``lifted``: the smaller of those and the lifted ones, as the search uses them
  (ΔC lifted on cells no wider than wbound.LIFT_DC_RADIUS);
* ``lifted, ΔC too``: ΔC lifted whatever the radius (LIFT_DC_RADIUS raised to 10);
* ``lifted + split``: with the Neumann split form as well (the search's default; the
  others are without it, ``WSpec.mass = ()``).

The points are valued by W without the split form (the smaller of the norm and energy
forms at the point, a function of q those forms' cells bound): for the first three rows a
ratio is ≥ 1 (else the bound would be refuted) and the looseness the search must split
away. The split form's cells bound the true ‖w‖, not that W (their reference is the
cell's), so below 1 its ratio is what it gains.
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
from rctcert.prove import wbound  # noqa: E402
from rctcert.prove.proofset import plan, with_floor  # noqa: E402
from rctcert.prove.targets import Models  # noqa: E402
from rctcert.prove.wtargets import W_KEY  # noqa: E402
from rctcert.spec import load_spec  # noqa: E402

SPECS = Path(__file__).resolve().parent.parent / "specs"


def ratios(fam: wbound.WFamily, ref: wbound.WFamily, problem, radius: float, cells: int,
           points: int, dc_radius: float) -> tuple[np.ndarray, float]:
    """Bound / best random point per cell (valued by ``ref``), and ms per cell."""
    act = list(fam.active)
    rng = np.random.default_rng(0)
    lo, hi = problem.q_min[act], problem.q_max[act]
    centres = lo + (hi - lo) * rng.random((cells, len(act)))
    radii = np.full_like(centres, radius)
    saved = wbound.LIFT_DC_RADIUS
    wbound.LIFT_DC_RADIUS = dc_radius
    try:
        fam(centres[:1], radii[:1])  # warm the caches (arc polytopes, compiled programs)
        start = time.perf_counter()
        bound = fam(centres, radii).lam_max
        ms = 1e3 * (time.perf_counter() - start) / cells
    finally:
        wbound.LIFT_DC_RADIUS = saved
    best = np.full(cells, -np.inf)
    q = np.zeros(problem.robot.dof)
    for _ in range(points):
        pts = centres + radii * rng.uniform(-1.0, 1.0, centres.shape)
        for k, pt in enumerate(pts):
            q[act] = pt
            best[k] = max(best[k], ref.value(q))
    return bound / best, ms


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("robot", nargs="?", default="ur5")
    ap.add_argument("--cells", type=int, default=32)
    ap.add_argument("--points", type=int, default=32)
    ap.add_argument("--floor", type=float, default=0.0125)
    ap.add_argument("--radii", type=float, nargs="*", default=[0.4, 0.2, 0.1, 0.05])
    args = ap.parse_args()
    problem = resolve(load_spec(SPECS / f"{args.robot}.toml"))
    search = plan(Models(problem))[W_KEY]
    if args.floor > 0:
        search = with_floor(search, args.floor)
    split = wbound.WFamily(search.specs[0])  # type: ignore[arg-type]
    older = dataclasses.replace(search.specs[0], mass=())  # no split form
    lifted = wbound.WFamily(older)  # type: ignore[arg-type]
    plain = wbound.WFamily(older)  # type: ignore[arg-type]
    plain.lifted = None
    print(f"{args.robot}: ‖w‖ bound / best of {args.points} random points, {args.cells} cells "
          f"per radius, σ floor {args.floor:g} kg·m²")
    print(f"  {'radius':>6}  {'form':<16} {'median':>7} {'p90':>7} {'max':>7} {'ms/cell':>8}")
    for r in args.radii:
        for name, fam, dc in (("mean-value", plain, wbound.LIFT_DC_RADIUS),
                              ("lifted", lifted, wbound.LIFT_DC_RADIUS),
                              ("lifted, ΔC too", lifted, 10.0),
                              ("lifted + split", split, wbound.LIFT_DC_RADIUS)):
            if fam.lifted is None and name != "mean-value":
                continue
            rat, ms = ratios(fam, lifted, problem, r, args.cells, args.points, dc)
            print(f"  {r:6.3g}  {name:<16} {np.median(rat):7.3f} {np.percentile(rat, 90):7.3f} "
                  f"{rat.max():7.3f} {ms:8.1f}")


if __name__ == "__main__":
    main()
