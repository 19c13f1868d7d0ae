"""Time to a gap of the proof over q (rctcert.prove): sup ‖M‖ and σ = inf λ_min(M).

    python benchmarks/bench_prove.py [--budget 120] [--gap 0.05] [--boxes 0.25 0.5]
                                     [robot ...]

For each robot (default ur5) it loads the shipped spec's region (specs/<robot>.toml) and
runs :func:`rctcert.prove.bnb.prove` on the nominal model, one process, for:

* ``‖M‖`` and ``σ`` over the whole region, up to ``--gap`` or ``--budget`` seconds;
* ``σ`` over the boxes ``q₀ ± h`` for each ``h`` of ``--boxes`` (q₀ the region's centre,
  clipped to the region), where σ varies enough for the gap to close.

Per run it prints the time and cells to a 10 % and to a 5 % gap (from the search's
history; "-" if not reached), the gap and bound at the end, the cells evaluated and the
rate. The search is anytime: a run that stops at the budget has proven its bound.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from rctcert.problem import resolve
from rctcert.prove.bnb import LAMBDA_MAX, LAMBDA_MIN, Proof, prove
from rctcert.prove.cell import CellBounder
from rctcert.prove.model import mass_model
from rctcert.spec import load_spec

SPECS = Path(__file__).resolve().parent.parent / "specs"
LABEL = {LAMBDA_MAX: "‖M‖", LAMBDA_MIN: "σ"}


def reached(proof: Proof, gap: float) -> str:
    """``seconds s / cells`` at the first point of the history with a gap ≤ ``gap``."""
    for seconds, bound, attained, cells in proof.history:
        if abs(bound - attained) <= gap * abs(attained):
            return f"{seconds:6.1f} s / {cells:>7}"
    return f"{'-':>6}   / {'-':>7}"


def report(robot: str, region: str, proof: Proof) -> None:
    rate = proof.cells / proof.seconds
    print(f"{robot:6} {LABEL[proof.quantity]:4} {region:12} {reached(proof, 0.10):>18} "
          f"{reached(proof, 0.05):>18}  {proof.gap:7.2%} {proof.bound:10.5g} "
          f"{proof.attained:10.5g} {proof.cells:>8} {rate:7.0f}  {proof.status}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("robots", nargs="*", default=["ur5"])
    parser.add_argument("--budget", type=float, default=120.0, help="seconds per run")
    parser.add_argument("--gap", type=float, default=0.05, help="target relative gap")
    parser.add_argument("--boxes", type=float, nargs="*", default=[0.25, 0.5, 1.0],
                        help="half-widths (rad) of the boxes for σ around the centre")
    args = parser.parse_args()
    print(f"{'robot':6} {'':4} {'region':12} {'to 10 % (s/cells)':>18} "
          f"{'to 5 % (s/cells)':>18}  {'gap':>7} {'bound':>10} {'attained':>10} "
          f"{'cells':>8} {'cells/s':>7}  status")
    for name in args.robots:
        problem = resolve(load_spec(SPECS / f"{name}.toml"))
        model = mass_model(problem.robot.model)
        bounder = CellBounder(model)
        lo, hi = problem.q_min, problem.q_max
        for quantity in (LAMBDA_MAX, LAMBDA_MIN):
            proof = prove(model, lo, hi, quantity, gap=args.gap, seconds=args.budget,
                          bounder=bounder)
            report(name, "region", proof)
        centre = np.clip(0.5 * (lo + hi), lo, hi)
        for h in args.boxes:
            box_lo, box_hi = np.maximum(centre - h, lo), np.minimum(centre + h, hi)
            proof = prove(model, box_lo, box_hi, LAMBDA_MIN, gap=args.gap,
                          seconds=args.budget, bounder=bounder)
            report(name, f"q0 ± {h:g}", proof)


if __name__ == "__main__":
    main()
