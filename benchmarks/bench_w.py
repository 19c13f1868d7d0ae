"""The ‖w‖ bound before and after the Neumann split (issue 12): values, brute force, cost.

    python benchmarks/bench_w.py [--samples 512] [--repeats 3] [--draws 150] [robot ...]

For each robot (default: ur5 and panda, their shipped specs) over the same scrambled-Sobol
samples of q:

* ``old``: the norm inequality's sup over the samples; ``new``: the engine's ``w_max``
  (the smaller of the split and the norm inequality per configuration);
* ``brute``: the largest ‖M(θ)⁻¹ r‖ found by random search at the new bound's worst
  configuration (``tests/test_w_bound.py``'s search, pinocchio's exact dynamics);
* the gating threshold with each value, from the shipped certificate's terms
  (``reports/<spec>/certificate.json``; the threshold is affine in ‖w‖), and its ratio to
  ``--k-empirical`` when given (``name=value``; k_empirical does not depend on the bounds);
* configurations per second of :meth:`BoundEngine.evaluate` with the split (after) and
  with it stubbed out (before), medians over the repeats, one process.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from rctcert.bounds.engine import BoundEngine
from rctcert.dynamics.symbolic import Basis
from rctcert.problem import resolve
from rctcert.samples import sample_region
from rctcert.spec import load_spec

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))
from test_w_bound import brute_force_w  # noqa: E402


def _gate(cert: dict, w: float) -> float:
    """The gating threshold with ‖w‖ = w (its ‖w‖ term scaled from the certificate's)."""
    gate = cert["thresholds"][cert["gating_theorem"]]
    key = next(k for k in gate["terms"] if "‖w‖" in k)
    w_cert = cert["bounds"]["w_max"]["value"]
    return float(gate["value"] - gate["terms"][key] + gate["terms"][key] * w / w_cert)


def bench(name: str, samples: int, repeats: int, draws: int, k_emp: float | None) -> None:
    p = resolve(load_spec(ROOT / "specs" / f"{name}.toml"))
    r = p.robot
    engine = BoundEngine(p, Basis(r.model, r.payload_joint, r.payload_placement))
    qs = sample_region(p.q_min, p.q_max, samples, seed=0)
    vals = engine.evaluate(qs).values
    old, new = float(vals["_w_norm"].max()), float(vals["w_max"].max())
    worst = int(np.argmax(vals["w_max"]))
    brute = brute_force_w(p, qs[worst], draws, seed=0)
    t_new, t_old = [], []
    split = engine.residual.over_positions

    def stub(**kw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return np.full(len(kw["m0"]), np.inf), np.zeros((len(kw["m0"]), 4))

    chunk = qs[:256]
    for _ in range(repeats):
        t0 = time.perf_counter()
        engine.evaluate(chunk)
        t_new.append(len(chunk) / (time.perf_counter() - t0))
        engine.residual.over_positions = stub  # type: ignore[method-assign]
        t0 = time.perf_counter()
        engine.evaluate(chunk)
        t_old.append(len(chunk) / (time.perf_counter() - t0))
        engine.residual.over_positions = split  # type: ignore[method-assign]
    print(f"{name}: w_max old {old:.4g}  new {new:.4g}  (÷{old / new:.3g})  brute force "
          f"{brute:.4g} at the new worst q (new/brute {new / brute:.3g})")
    cert_path = ROOT / "reports" / name / "certificate.json"
    if cert_path.exists():
        cert = json.loads(cert_path.read_text(encoding="utf-8"))
        g_old, g_new = _gate(cert, old), _gate(cert, new)
        line = f"  {cert['gating_theorem']}: {g_old:.4g} -> {g_new:.4g} 1/s"
        if k_emp:
            line += (f"; k_gate/k_empirical {g_old / k_emp:.4g} -> {g_new / k_emp:.4g} "
                     f"(k_empirical {k_emp:g})")
        print(line)
    print(f"  configurations/s (median of {repeats}): before {statistics.median(t_old):.4g}, "
          f"after {statistics.median(t_new):.4g}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("robots", nargs="*", default=["ur5", "panda"])
    parser.add_argument("--samples", type=int, default=512)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--draws", type=int, default=150)
    parser.add_argument("--k-empirical", action="append", default=[],
                        help="name=value, e.g. ur5=347")
    args = parser.parse_args()
    emp = {k: float(v) for k, v in (s.split("=") for s in args.k_empirical)}
    for name in args.robots:
        bench(name, args.samples, args.repeats, args.draws, emp.get(name))


if __name__ == "__main__":
    main()
