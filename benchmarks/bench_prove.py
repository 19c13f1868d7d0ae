"""Time to a gap of the proof over q of the constants (rctcert.prove.constants).

    python benchmarks/bench_prove.py [--budget 120] [--gap 0.05] [--workers N]
                                     [--velocity-only | --w-only | --only SEARCH]
                                     [--no-symmetry] [--no-split]
                                     [--region-radius R] [--floor S] [--no-difference]
                                     [--probe on|off] [--lift-dc R]
                                     [--no-blocks] [robot ...]

For each robot (default ur5) it resolves the shipped spec (specs/<robot>.toml; a path
ending in ``.toml`` is used as given, and ``quadruped`` is bench_blocks.py's 12-joint tree
on a fixed trunk with its spec) and runs
:func:`rctcert.prove.constants.prove_constants` with the budget in seconds shared by all
of its searches (by its scheduler: a σ that is not yet positive first, then in proportion
to each search's distance from the gap target). It prints each search's own seconds,
cells and gap.
Per constant it prints the time and cells to a 10 % and to a 5 % gap (from its main
search's history; "-" if not reached), the gap and bound at the end, the status, the
cells and the basis. The search is anytime: a run that stops at the budget has proven
its bound.

``--no-blocks`` proves a tree robot's block-diagonal searches over all its joints at
once, as before rctcert.prove.blocks (such a proof does not verify), for an A/B.

``--no-symmetry`` (with ``--only`` or ``--velocity-only``) searches the box without the
symmetries of rctcert.prove.symmetry, for an A/B in one run.

``--no-split`` (with ``--w-only``) bounds ‖w‖'s cells without the Neumann split form
(rctcert.prove.wbound, form 3): the norm and energy forms alone, as before it, for an A/B.
``--probe on|off`` probes the widest joint at every split of every search, or of none
(rctcert.prove.bnb.PROBE; by default only the families that ask for it, κ_relax's pencil).

``--lift-dc R`` lifts ‖w‖'s ΔC norms on cells no wider than R rad
(rctcert.prove.wbound.LIFT_DC_RADIUS), for an A/B.

``--velocity-only`` runs only the searches of the velocity constants (Cc_max, Mcdot_max,
dC_max; rctcert.prove.ctargets), the budget split evenly between them, to measure them
apart from the M family with which they share the budget in a full proof.

``--w-only`` runs only the ‖w‖ search (rctcert.prove.wtargets: the norm inequality with
every factor on the same cell) with the whole budget (``--floor S``: σ floored at S kg·m²,
what σ's search proves first in a full proof; without it ur5's ‖w‖ stays unbounded);
``--only SEARCH`` any one search of the plan (``nominal_min`` is σ's, ``nominal_max``
‖M‖'s, ...), also printing the time to a 20 % gap. ``--region-radius R`` replaces the
spec's region by q_centre ± R rad (a spec copy with ``[region] q_min, q_max``; the
centre is the region's, the home pose 0 on ur5) to measure a smaller region.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from rctcert.problem import Problem, resolve
from rctcert.prove.blocks import Blocks
from rctcert.prove.bnb import BranchAndBound, Proof, prove
from rctcert.prove.constants import prove_constants
from rctcert.prove.ctargets import velocity_specs
from rctcert.prove.families import build_family
from rctcert.prove.parallel import Evaluator
from rctcert.prove.proofset import ConstantProof, groups, members, plan, view, with_floor
from rctcert.prove.targets import Models
from rctcert.prove.velocity import VelocityFamily
from rctcert.prove.wbound import WSpec
from rctcert.prove.wtargets import W_KEY
from rctcert.spec import load_spec

SPECS = Path(__file__).resolve().parent.parent / "specs"


def reached(c: ConstantProof | Proof, gap: float) -> str:
    """``seconds s / cells`` at the first point of the history with a gap ≤ ``gap``."""
    for seconds, bound, attained, cells in c.history:
        if abs(bound - attained) <= gap * abs(attained):
            return f"{seconds:6.1f} s / {cells:>7}"
    return f"{'-':>6}   / {'-':>7}"


MILESTONES = (4096, 16384, 65536)
"""Cell counts at which --velocity-only prints the gap (machine-independent progress)."""


def gap_at(p: Proof, cells: int) -> str:
    """The gap after the last batch that ended with at most ``cells`` cells ("-" if none)."""
    rows = [(b, a) for _, b, a, c in p.history if c <= cells]
    if not rows or p.cells < cells:
        return f"{'-':>7}"
    b, a = rows[-1]
    return f"{100 * abs(b - a) / abs(a):6.1f}%"


def plain(family: Any, off: bool) -> Any:
    """``family`` without its symmetries when ``off`` (an A/B of rctcert.prove.symmetry)."""
    if off:
        family.__dict__["symmetries"] = ()
    return family


def velocity_only(problem: Problem, budget: float, gap: float, workers: int | None,
                  no_symmetry: bool = False) -> None:
    """Each velocity search alone, with an even share of the budget."""
    specs = velocity_specs(Models(problem))
    families = {k: plain(VelocityFamily(v), no_symmetry) for k, v in specs.items()}
    print(f"  {'search':<13} {'to 10 %':>18} {'to 5 %':>18} {'gap':>9} {'bound':>10} "
          f"{'attained':>10} {'status':>7} {'cells':>8}  gap at " + " / ".join(
              f"{c // 1024}k" for c in MILESTONES) + " cells")
    with Evaluator(families, workers=workers) as ev:
        for key, fam in families.items():
            p = prove(fam, problem.q_min, problem.q_max, "lambda_max", gap=gap,
                      seconds=budget / len(families), mapper=ev.mapper(key))
            print(f"  {key:<13} {reached(p, 0.10)} {reached(p, 0.05)} {100 * p.gap:8.2f}% "
                  f"{p.bound:10.5g} {p.attained:10.5g} {p.status:>7} {p.cells:>8}  "
                  + " / ".join(gap_at(p, c) for c in MILESTONES))


def only(problem: Problem, key: str, budget: float, gap: float, workers: int | None,
         floor: float = 0.0, no_symmetry: bool = False, blocks: bool = True,
         split: bool = True) -> None:
    """One search of the plan alone (e.g. ``nominal_min``, σ's), with the whole budget.

    ``floor`` > 0: the ‖w‖ or κ_relax search floored at it (σ's or σ_c's proven bound, as
    the full proof gives them; :func:`rctcert.prove.proofset.with_floor`). A search in
    blocks runs as the full proof runs it (:class:`rctcert.prove.blocks.Blocks`).
    """
    searches = plan(Models(problem), blocks=blocks)
    keys = members(searches, key)
    if not keys:
        why = (" (payload offset cube or too many q̈_d vertices: it stays sampled)"
               if key == W_KEY else "")
        print(f"  {key} is not searched for this spec{why}; the searches: "
              + ", ".join(groups(searches)))
        return
    chosen = {k: with_floor(searches[k], floor) if floor > 0 else searches[k] for k in keys}
    if not split:  # a WSpec without M's terms has no split form (and the old widening)
        chosen = {k: dataclasses.replace(s, specs=tuple(
            dataclasses.replace(x, mass=()) if isinstance(x, WSpec) else x for x in s.specs))
            for k, s in chosen.items()}
    fams = {k: plain(build_family(s.specs), no_symmetry) for k, s in chosen.items()}
    with Evaluator(fams, workers=workers) as ev:
        if keys == [key]:
            p = prove(fams[key], problem.q_min, problem.q_max, searches[key].quantity,
                      gap=gap, seconds=budget, mapper=ev.mapper(key))
        else:
            group = Blocks([BranchAndBound(fams[k], *s.box(problem.q_min, problem.q_max),
                                           s.quantity, gap=gap, mapper=ev.mapper(k))
                            for k, s in chosen.items()], rss=key == W_KEY)
            while group.open and group.seconds < budget:
                group.run(batches=1)
            done = {k: dataclasses.replace(s, proof=r)
                    for (k, s), r in zip(chosen.items(), group.results(), strict=True)}
            p = view(done, key, problem.q_min).result
            print(f"  in {len(keys)} blocks: " + "; ".join(
                f"{k} {len(s.block or ())} joints, {s.result.cells} cells"
                for k, s in done.items()))
    print(f"  {'search':<11} {'to 20 %':>18} {'to 10 %':>18} {'to 5 %':>18} {'gap':>9} "
          f"{'bound':>10} {'attained':>10} {'status':>7} {'cells':>8} {'seconds':>8}")
    print(f"  {key:<11} {reached(p, 0.20)} {reached(p, 0.10)} {reached(p, 0.05)} "
          f"{100 * p.gap:8.2f}% {p.bound:10.5g} {p.attained:10.5g} {p.status:>7} "
          f"{p.cells:>8} {p.seconds:8.1f}")
    if key == W_KEY and key in fams:  # one search (blocks: each block has its own)
        parts = fams[key].parts(p.at)
        print("  at the attaining q: " + ", ".join(f"{k} {v:.5g}" for k, v in parts.items()))


def spec_path(name: str, folder: Path) -> Path:
    """specs/<name>.toml, the path itself (``*.toml``), or the quadruped's spec in ``folder``."""
    if name.endswith(".toml"):
        return Path(name)
    if name == "quadruped":
        sys.path.insert(0, str(Path(__file__).resolve().parent))
        from bench_blocks import SPEC, quadruped_urdf

        (folder / "quadruped.urdf").write_text(quadruped_urdf(), encoding="utf-8")
        (folder / "quadruped.toml").write_text(SPEC.format(samples=1024), encoding="utf-8")
        return folder / "quadruped.toml"
    return SPECS / f"{name}.toml"


def region_copy(name: str, radius: float, folder: Path) -> Path:
    """A copy of the spec of ``name`` (:func:`spec_path`) whose region is q_centre ± radius."""
    source = spec_path(name, folder)
    centre = resolve(load_spec(source)).q_centre
    lo, hi = np.round(centre - radius, 12).tolist(), np.round(centre + radius, 12).tolist()
    text = source.read_text().replace("[region]", f"[region]\nq_min = {lo}\nq_max = {hi}", 1)
    out = source.parent / f"{source.stem}_r{radius:g}.toml"
    out.write_text(text)
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("robots", nargs="*", default=["ur5"])
    ap.add_argument("--budget", type=float, default=120.0)
    ap.add_argument("--gap", type=float, default=0.05)
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--velocity-only", action="store_true")
    ap.add_argument("--w-only", action="store_true")
    ap.add_argument("--only", default=None, metavar="SEARCH",
                    help="one search of the plan alone, e.g. nominal_min (σ)")
    ap.add_argument("--region-radius", type=float, default=None)
    ap.add_argument("--no-symmetry", action="store_true",
                    help="with --only or --velocity-only: without the proven symmetries")
    ap.add_argument("--no-split", action="store_true",
                    help="with --w-only: ‖w‖'s cells without the split form")
    ap.add_argument("--floor", type=float, default=0.0,
                    help="with --w-only or --only kappa_relax's key: its floor (kg·m²)")
    ap.add_argument("--no-blocks", action="store_true",
                    help="a tree's searches over all joints at once (not rctcert.prove.blocks)")
    ap.add_argument("--no-difference", action="store_true",
                    help="κ_relax's pencil without its difference bound (pencil.DIFFERENCE)")
    ap.add_argument("--probe", choices=("on", "off"), default=None,
                    help="probe the widest joint at every split of every search, or of "
                    "none (default: the families that ask for it; rctcert.prove.bnb.PROBE)")
    ap.add_argument("--lift-dc", type=float, default=None,
                    help="widest cell half-width (rad) on which ‖w‖'s ΔC norms are lifted "
                    "(rctcert.prove.wbound.LIFT_DC_RADIUS)")
    args = ap.parse_args()
    if args.lift_dc is not None:
        import rctcert.prove.wbound as wbound
        wbound.LIFT_DC_RADIUS = args.lift_dc
    if args.probe is not None:
        import rctcert.prove.bnb as bnb
        bnb.PROBE = args.probe == "on"
    if args.no_difference:
        import rctcert.prove.pencil as pencil
        pencil.DIFFERENCE = False
    folder = Path(tempfile.mkdtemp(prefix="bench_prove_"))
    for name in args.robots:
        path = (spec_path(name, folder) if args.region_radius is None
                else region_copy(name, args.region_radius, folder))
        problem = resolve(load_spec(path))
        if args.region_radius is not None:
            print(f"{name}: region q_centre ± {args.region_radius:g} rad ({path})")
        if args.w_only or args.only:
            key = args.only or W_KEY
            print(f"{name}: the {key} search only, budget {args.budget:g} s")
            only(problem, key, args.budget, args.gap, args.workers, args.floor,
                 args.no_symmetry, not args.no_blocks, not args.no_split)
            continue
        if args.velocity_only:
            print(f"{name}: velocity searches only, budget {args.budget:g} s shared evenly")
            velocity_only(problem, args.budget, args.gap, args.workers, args.no_symmetry)
            continue
        t0 = time.perf_counter()
        ps = prove_constants(problem, gap=args.gap, seconds=args.budget, workers=args.workers,
                             blocks=not args.no_blocks)
        print(f"{name}: budget {args.budget:g} s shared by {len(ps.searches)} searches "
              f"({ps.meta['evaluated_on']}), {time.perf_counter() - t0:.1f} s"
              + (", blocks off" if args.no_blocks else ""))
        print(f"  {'search':<16} {'own s':>7} {'cells':>8} {'gap':>9} {'bound':>12} "
              f"{'attained':>12} {'status':>7}")
        for s in ps.searches.values():
            r = s.result
            print(f"  {s.key:<16} {r.seconds:7.1f} {r.cells:>8} {100 * r.gap:8.2f}% "
                  f"{r.bound:12.6g} {r.attained:12.6g} {r.status:>7}")
        print(f"  {'constant':<11} {'to 10 %':>18} {'to 5 %':>18} {'gap':>9} {'bound':>12} "
              f"{'status':>7} {'cells':>8}")
        for c in ps.constants.values():
            print(f"  {c.name:<11} {reached(c, 0.10)} {reached(c, 0.05)} {100 * c.gap:8.2f}% "
                  f"{c.bound:12.6g} {c.status:>7} {c.cells:>8}   {c.basis[:60]}")


if __name__ == "__main__":
    main()
