"""Cost of building a proof's searches (``rctcert.prove.proofset.plan``) on large trees.

    python benchmarks/bench_plan.py [--legs 4] [--joints 5 3] [--repeats 3]

Before a proof over q runs a single cell it builds its searches: the symbolic models
(:class:`rctcert.prove.targets.Models`), the velocity specs (2^(n−1) velocity vertices
over the whole robot), the block partition and each block's specs
(:mod:`rctcert.prove.blocks`). On a tree this is the part whose cost grows with the joint
count. The script writes a fixed-trunk tree of ``--legs`` legs of J joints for each J of
``--joints`` (bench_blocks.py's quadruped leg, extended by pitch joints of light links
past the knee) with bench_blocks.py's spec, and per tree, in a fresh interpreter each
time, times ``resolve`` + ``Models`` + ``plan`` and reads the process's max RSS
(``resource.getrusage(RUSAGE_SELF)``). It prints the medians over ``--repeats`` and the
searches the plan holds (per block).
"""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_blocks import LEG, SPEC, legged_urdf  # noqa: E402  (a sibling script, not a package)

EXTRA = ("link{k}", 0.1, (0.0002, 0.0002, 0.00002), "0 1 0", "0 0 -0.15")
"""A joint past the knee: a light link pitching about y, 0.15 m below its parent."""


def tree_urdf(legs: int, joints: int) -> str:
    """A fixed trunk (no inertia enters M) with ``legs`` legs of ``joints`` revolute joints."""
    chain = [*LEG[:joints], *(EXTRA for _ in range(max(0, joints - len(LEG))))]
    hips = {f"leg{leg}": ((0.2 if leg % 2 == 0 else -0.2),
                          0.1 * (1 + leg // 2) * (1 if leg < 2 else -1)) for leg in range(legs)}
    return legged_urdf(f"tree{legs}x{joints}", hips, chain)


def measure(spec: str) -> dict[str, object]:
    """In this interpreter: seconds of resolve + Models + plan, max RSS, the plan's keys."""
    from rctcert.problem import resolve
    from rctcert.prove.proofset import plan
    from rctcert.prove.targets import Models
    from rctcert.spec import load_spec

    t0 = time.perf_counter()
    searches = plan(Models(resolve(load_spec(Path(spec)))))
    seconds = time.perf_counter() - t0
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20  # KiB → GiB
    return {"seconds": seconds, "rss": rss, "searches": sorted(searches)}


def kinds(keys: list[str]) -> list[str]:
    """``key ×count`` per search kind, blocks (``key[b]``) counted under their key."""
    count: dict[str, int] = {}
    for k in keys:
        count[k.split("[")[0]] = count.get(k.split("[")[0], 0) + 1
    return [f"{k} ×{n}" if n > 1 else k for k, n in count.items()]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--legs", type=int, default=4)
    parser.add_argument("--joints", type=int, nargs="+", default=[5, 3])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--measure", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.measure:
        print(json.dumps(measure(args.measure)))
        return
    folder = Path(tempfile.mkdtemp(prefix="bench_plan_"))
    for joints in args.joints:
        name = f"tree{args.legs}x{joints}"
        (folder / "quadruped.urdf").write_text(tree_urdf(args.legs, joints), encoding="utf-8")
        spec = folder / f"{name}.toml"
        spec.write_text(SPEC.format(samples=64), encoding="utf-8")
        runs = [json.loads(subprocess.run(
            [sys.executable, __file__, "--measure", str(spec)], capture_output=True,
            text=True, check=True).stdout) for _ in range(args.repeats)]
        seconds = statistics.median(r["seconds"] for r in runs)
        rss = statistics.median(r["rss"] for r in runs)
        print(f"{name} ({args.legs * joints} joints): plan {seconds:.2f} s, "
              f"max RSS {rss:.2f} GiB (medians of {args.repeats}); "
              f"{len(runs[0]['searches'])} searches ({' '.join(kinds(runs[0]['searches']))})")


if __name__ == "__main__":
    main()
