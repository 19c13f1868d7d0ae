"""Thresholds and timings of the issue-4 checks on the shipped arms.

    python benchmarks/bench_checks.py [--scenarios 4] [--states 64] [--kv K] [robot ...]

For each robot (default ur5 and panda, with their shipped specs) it runs the closed-form
certification, then :func:`rctcert.checks.run_checks` with the SDP, the frozen Riccati, the
closed-loop scenarios and the empirical minimal gain, and prints k_life, k_relax,
k_original, k_sdp and k_empirical with the time of each stage. The gain-dependent checks
run at ``--kv``, else the spec's k_v, else the lowest closed-form threshold.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from rctcert.check import check
from rctcert.checks import run_checks
from rctcert.spec import load_spec

SPECS = Path(__file__).resolve().parent.parent / "specs"
THEOREMS = ("k_life", "k_relax", "k_original")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("robots", nargs="*", default=["ur5", "panda"])
    parser.add_argument("--scenarios", type=int, default=4)
    parser.add_argument("--states", type=int, default=64)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--kv", type=float, default=None)
    parser.add_argument("--no-empirical", action="store_true")
    args = parser.parse_args()
    for name in args.robots:
        t0 = time.perf_counter()
        result = check(load_spec(SPECS / f"{name}.toml"))
        t_check = time.perf_counter() - t0
        ths = {k: result.thresholds[k].value for k in THEOREMS}
        kv = args.kv or result.problem.spec.controller.kv or min(ths.values())
        t0 = time.perf_counter()
        rep = run_checks(result.check_inputs, kv=kv, scenarios=args.scenarios, seed=args.seed,
                         empirical=not args.no_empirical, states=args.states)
        t_all = time.perf_counter() - t0
        print(f"== {name}: k_v = {kv:.4g} 1/s, {args.states} states, "
              f"{args.scenarios} scenarios")
        for k, v in ths.items():
            print(f"  {k:12} {v:12.4g} 1/s")
        k_sdp = rep.thresholds["k_sdp"]["value"]
        print(f"  {'k_sdp':12} {k_sdp:12.4g} 1/s   (closed form k_cor2 = "
              f"{result.thresholds['k_cor2'].value:.4g})")
        emp = rep.thresholds.get("k_empirical")
        if emp is not None:
            lo, hi = emp["bracket"]
            print(f"  {'k_empirical':12} {emp['value'] or float('nan'):12.4g} 1/s   "
                  f"(bracket {lo:.4g}, {hi:.4g}; {emp['runs']} runs; {emp['outcome']}; "
                  f"binding: {emp['binding']})")
            if emp["ratio"]:
                print("  ratio to k_empirical: " + ", ".join(
                    f"{k} {v:.3g}" for k, v in emp["ratio"].items()))
        for cname, entry in rep.to_dict().items():
            extra = {k: entry.get(k) for k in ("k_min", "margin", "max_ratio", "worst_seed")
                     if entry.get(k) is not None}
            print(f"  {cname:22} {entry['status']:13} {extra}")
        print(f"  seconds: check {t_check:.2f}, " + ", ".join(
            f"{k} {v:.2f}" for k, v in rep.timings.items()) + f", all checks {t_all:.2f}")


if __name__ == "__main__":
    main()
