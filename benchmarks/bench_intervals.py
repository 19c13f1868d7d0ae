"""Per-cell time of the interval evaluation: numpy interpreter vs the compiled VM.

    python benchmarks/bench_intervals.py [--cells 256] [--repeats 5] [--velocity] [robot ...]

Per graph of the proof (the robot's M and its Hessian from the σ family, the largest
velocity-term Hessian (ΔC, dc_max) and, for each robot given, the M Hessian) it times
one call of :class:`rctcert.prove.interpreter.IntervalFunction` on N random cells of
radius 0.05 (uniform centres in (−π, π)) with ``backend="numpy"`` and ``backend="c"``,
the median of ``--repeats`` runs, and prints µs per cell and the ratio. Then a whole σ
cell (``build_family(plan(Models(problem))["nominal_min"].specs)``, λ_min only, as
/tmp/sigma_cells.py and the search do) with ``RCTCERT_INTERVALS=numpy`` and without, alternately.
``--velocity``: also per cell of the first robot's velocity and ‖w‖
families. The two backends run alternately in one process, so load from other processes shifts
both; compare the ratios.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from pathlib import Path

import numpy as np

from rctcert.native import interval_vm
from rctcert.problem import resolve
from rctcert.prove.families import build_family
from rctcert.prove.interpreter import IntervalFunction
from rctcert.prove.proofset import plan
from rctcert.prove.targets import Models
from rctcert.spec import load_spec

SPECS = Path(__file__).resolve().parent.parent / "specs"


def median_time(fn, repeats: int, *args, **kwargs) -> float:
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn(*args, **kwargs)
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def alternate(fn, repeats: int, *args, **kwargs) -> dict[str, float]:
    """Median seconds of ``fn(*args)`` with RCTCERT_INTERVALS=numpy and without, the two
    run alternately (load from other processes then hits both)."""
    fn(*args, **kwargs)  # warm up
    times: dict[str, list[float]] = {"numpy": [], "c": []}
    for _ in range(repeats):
        for backend in ("numpy", "c"):
            if backend == "numpy":
                os.environ[interval_vm.ENV] = "numpy"
            else:
                os.environ.pop(interval_vm.ENV, None)
            times[backend].append(median_time(fn, 1, *args, **kwargs))
    os.environ.pop(interval_vm.ENV, None)
    return {k: statistics.median(v) for k, v in times.items()}


def graphs(robot: str) -> tuple[dict[str, IntervalFunction], object]:
    targets = plan(Models(resolve(load_spec(SPECS / f"{robot}.toml"))))
    sigma = build_family(targets["nominal_min"].specs)
    bounder = sigma.bounders[0]  # type: ignore[attr-defined]
    out = {f"{robot} M": bounder._value, f"{robot} M Hessian": bounder._hessian}
    if "dc_max" in targets:
        terms = build_family(targets["dc_max"].specs).terms  # type: ignore[attr-defined]
        big = max(terms, key=lambda t: t._hessian.function.n_instructions())
        out[f"{robot} velocity (ΔC) Hessian"] = big._hessian
    return out, sigma


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("robots", nargs="*", default=["ur5", "panda"])
    ap.add_argument("--cells", type=int, default=256)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--velocity", action="store_true",
                    help="also the velocity and ‖w‖ families of the first robot")
    args = ap.parse_args()
    if not interval_vm.available():
        raise SystemExit("the compiled interval VM is unavailable (no compiler?)")
    rng = np.random.default_rng(0)
    n = args.cells
    print(f"N = {n} cells per call, medians of {args.repeats}; µs per cell")
    print(f"{'graph':34} {'instr':>6} {'n_work':>6} {'numpy':>9} {'C':>9} {'ratio':>7}")
    families = {}
    for robot in args.robots:
        gs, families[robot] = graphs(robot)
        for name, g in gs.items():
            [d] = g.in_nnz
            c = rng.uniform(-np.pi, np.pi, (n, d))
            box = (c - 0.05, c + 0.05)
            per = {}
            for backend in ("numpy", "c"):
                f = IntervalFunction(g.function, backend=backend)  # type: ignore[arg-type]
                f(box)  # warm up (and build the VM)
                per[backend] = median_time(f, args.repeats, box) / n * 1e6
            print(f"{name:34} {g.function.n_instructions():>6} {g.n_work:>6} "
                  f"{per['numpy']:>9.2f} {per['c']:>9.2f} {per['numpy'] / per['c']:>6.1f}×")
    print("\nwhole σ cell (nominal_min family, lower bound only), ms per cell")
    for robot, fam in families.items():
        d = len(fam.active)  # type: ignore[attr-defined]
        c = rng.uniform(-np.pi, np.pi, (n, d))
        rad = np.full((n, d), 0.05)
        per = {k: t / n * 1e3 for k, t in
               alternate(fam, args.repeats, c, rad, lower=True, upper=False).items()}
        print(f"{robot:8} numpy {per['numpy']:.3f}  C {per['c']:.3f}  "
              f"ratio {per['numpy'] / per['c']:.2f}×")
    if args.velocity:
        velocity_cells(args.robots[0], n, args.repeats, rng)


def velocity_cells(robot: str, n: int, repeats: int, rng: np.random.Generator) -> None:
    """Per cell of the velocity and ‖w‖ families (their default bounds), radius 0.05."""
    print(f"\n{robot} velocity and w families (default bounds), ms per cell")
    targets = plan(Models(resolve(load_spec(SPECS / f"{robot}.toml"))))
    for key in ("coriolis_max", "mcdot_max", "dc_max", "w_norm_max"):
        if key not in targets:
            continue
        fam = build_family(targets[key].specs)
        d = len(fam.active)  # type: ignore[attr-defined]
        c, rad = rng.uniform(-np.pi, np.pi, (n, d)), np.full((n, d), 0.05)
        per = {k: t / n * 1e3 for k, t in alternate(fam, repeats, c, rad).items()}
        print(f"{key:14} numpy {per['numpy']:.3f}  C {per['c']:.3f}  "
              f"ratio {per['numpy'] / per['c']:.2f}×")


if __name__ == "__main__":
    main()
