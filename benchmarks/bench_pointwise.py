"""Pointwise products against the products of sups (issue 12), from the shipped certificates.

    python benchmarks/bench_pointwise.py [--draws 60] [--k-empirical ur5=1010 ...] [robot ...]

For each robot (default: ur5 and panda) it reads ``reports/<robot>/certificate.json`` and
prints, per pointwise product (docs/pointwise-products.md): the product of the factors'
sups (what the thresholds used before), the pointwise value (what they use now) and the
largest value a random search finds at the product's witness configuration with every
factor at the same point (``tests/test_pointwise.py``'s brute force, pinocchio's
dynamics); then k_1, k_life, k_relax and k_original with and without the products (the
thresholds are recomputed from the stored bounds), their dominant terms, and the gating
threshold over ``--k-empirical`` when given. No timing: nothing here is timed.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from rctcert.bounds.constants import PRODUCT_BY_NAME
from rctcert.certificate.recompute import recompute_robustness
from rctcert.problem import resolve
from rctcert.spec import load_spec
from rctcert.theorems import thresholds

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))
from test_pointwise import brute_force_products  # noqa: E402


def bench(name: str, draws: int, k_emp: float | None) -> None:
    cert = json.loads((ROOT / "reports" / name / "certificate.json").read_text())
    p = resolve(load_spec(ROOT / "specs" / f"{name}.toml"))
    b = cert["bounds"]
    print(f"== {name}")
    print(f"{'product':22s} {'of sups':>11s} {'pointwise':>11s} {'ratio':>6s} {'brute':>11s}")
    for key in PRODUCT_BY_NAME:
        e = b[key]
        sups = float(np.prod([b[f]["value"] ** pw for f, pw in e["factors"].items()]))
        q = np.array([e["at"]["q"][j] for j in p.joint_names])
        brute = brute_force_products(p, q, draws, seed=0)[key]
        print(f"{key:22s} {sups:11.5g} {e['value']:11.5g} {e['value'] / sups:6.3f} "
              f"{brute:11.5g}")
    values = {k: float(v["value"]) for k, v in b.items()}
    rob = recompute_robustness(cert)
    alpha = {k: r.alpha for k, r in rob.items()}
    sups_only = {k: v for k, v in values.items() if k not in PRODUCT_BY_NAME}
    old = thresholds(sups_only, mu=cert["gains"]["mu"], alpha=alpha, n=cert["robot"]["dof"])
    new = thresholds(values, mu=cert["gains"]["mu"], alpha=alpha, n=cert["robot"]["dof"])
    for key in ("k_1", "k_life", "k_relax", "k_original"):
        t = new[key]
        share = t.terms[t.dominant] / t.value
        print(f"{key:10s} {old[key].value:11.4g} -> {t.value:11.4g}  dominant {t.dominant} "
              f"({share:.0%})")
    gate = cert["gating_theorem"]
    if k_emp:
        print(f"gating {gate}: {old[gate].value / k_emp:.1f} -> {new[gate].value / k_emp:.1f} "
              f"times k_empirical = {k_emp:g}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("robots", nargs="*", default=["ur5", "panda"])
    parser.add_argument("--draws", type=int, default=60)
    parser.add_argument("--k-empirical", nargs="*", default=[],
                        help="name=value, the k_empirical to compare the gating threshold with")
    args = parser.parse_args()
    k_emp = {k: float(v) for k, v in (s.split("=") for s in args.k_empirical)}
    for name in args.robots:
        bench(name, args.draws, k_emp.get(name))


if __name__ == "__main__":
    main()
