"""Time to a gap of the proof over q of the M-family constants (rctcert.prove.constants).

    python benchmarks/bench_prove.py [--budget 120] [--gap 0.05] [--workers N] [robot ...]

For each robot (default ur5) it resolves the shipped spec (specs/<robot>.toml) and runs
:func:`rctcert.prove.constants.prove_constants` with the budget in seconds shared by all
of its searches (each search gets what is left divided by the searches still to run).
Per constant it prints the time and cells to a 10 % and to a 5 % gap (from its main
search's history; "-" if not reached), the gap and bound at the end, the status, the
cells and the basis. The search is anytime: a run that stops at the budget has proven
its bound.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from rctcert.problem import resolve
from rctcert.prove.constants import prove_constants
from rctcert.prove.proofset import ConstantProof
from rctcert.spec import load_spec

SPECS = Path(__file__).resolve().parent.parent / "specs"


def reached(c: ConstantProof, gap: float) -> str:
    """``seconds s / cells`` at the first point of the history with a gap ≤ ``gap``."""
    for seconds, bound, attained, cells in c.history:
        if abs(bound - attained) <= gap * abs(attained):
            return f"{seconds:6.1f} s / {cells:>7}"
    return f"{'-':>6}   / {'-':>7}"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("robots", nargs="*", default=["ur5"])
    ap.add_argument("--budget", type=float, default=120.0)
    ap.add_argument("--gap", type=float, default=0.05)
    ap.add_argument("--workers", type=int, default=None)
    args = ap.parse_args()
    for name in args.robots:
        problem = resolve(load_spec(SPECS / f"{name}.toml"))
        ps = prove_constants(problem, gap=args.gap, seconds=args.budget, workers=args.workers,
                             progress=lambda k, b, a, n: print(f"  search {k}: bound {b:.6g}, "
                                                               f"attained {a:.6g}, {n} cells"))
        print(f"{name}: budget {args.budget:g} s shared by {len(ps.searches)} searches "
              f"({ps.meta['evaluated_on']})")
        print(f"  {'constant':<11} {'to 10 %':>18} {'to 5 %':>18} {'gap':>9} {'bound':>12} "
              f"{'status':>7} {'cells':>8}")
        for c in ps.constants.values():
            print(f"  {c.name:<11} {reached(c, 0.10)} {reached(c, 0.05)} {100 * c.gap:8.2f}% "
                  f"{c.bound:12.6g} {c.status:>7} {c.cells:>8}   {c.basis[:60]}")


if __name__ == "__main__":
    main()
