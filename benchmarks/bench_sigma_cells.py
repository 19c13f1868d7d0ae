"""σ's per-cell lower bound against the cell centre's λ_min, per radius, and what a proof needs.

    python benchmarks/bench_sigma_cells.py [--cells 64] [--radii 0.4 0.2 0.1 0.05 0.025]
                                           [robot]

For the robot's σ search (default panda, its shipped spec: ``nominal_min``, inf λ_min of
M over the q-box), on ``--cells`` random cells per radius (every active joint that
half-width, centres uniform in the region, seed 0): the median, 10th percentile and
smallest ratio of the cell's certified lower bound to λ_min at the centre (1 would be
exact; ≤ 0 proves nothing, and every cell of a proof must be positive), the
milliseconds per cell (one process, one BLAS thread), and the cells a uniform partition
of the box into cells of that half-width would have: what a proof with cells no wider
than that costs at most, since σ varies by a few percent over the box (every cell must be
fine, not only those near the inf).
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from rctcert.problem import resolve  # noqa: E402
from rctcert.prove.families import build_family  # noqa: E402
from rctcert.prove.proofset import plan  # noqa: E402
from rctcert.prove.targets import Models  # noqa: E402
from rctcert.spec import load_spec  # noqa: E402

SPECS = Path(__file__).resolve().parent.parent / "specs"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("robot", nargs="?", default="panda")
    ap.add_argument("--cells", type=int, default=64)
    ap.add_argument("--radii", type=float, nargs="*", default=[0.4, 0.2, 0.1, 0.05, 0.025])
    args = ap.parse_args()
    problem = resolve(load_spec(SPECS / f"{args.robot}.toml"))
    fam = build_family(plan(Models(problem))["nominal_min"].specs)
    act = list(fam.active)
    lo, hi = problem.q_min[act], problem.q_max[act]
    domain = np.prod(hi - lo)
    rng = np.random.default_rng(0)
    print(f"{args.robot}: σ's cell bound / λ_min at the centre, {args.cells} cells per radius, "
          f"joints {[j + 1 for j in act]}")
    print(f"  {'radius':>6} {'median':>8} {'p10':>8} {'min':>8} {'ms/cell':>8} "
          f"{'cells to tile the box':>22}")
    fam(lo[None] + 0.1, np.full((1, len(act)), 0.05), lower=True, upper=False)  # warm up
    for r in args.radii:
        centres = lo + (hi - lo) * rng.random((args.cells, len(act)))
        radii = np.full_like(centres, r)
        start = time.perf_counter()
        b = fam(centres, radii, lower=True, upper=False)
        ms = 1e3 * (time.perf_counter() - start) / args.cells
        ratio = b.lam_min / b.centre_min
        print(f"  {r:6.3g} {np.median(ratio):8.3f} {np.percentile(ratio, 10):8.3f} "
              f"{ratio.min():8.3f} {ms:8.2f} {domain / (2 * r) ** len(act):22.3g}")


if __name__ == "__main__":
    main()
