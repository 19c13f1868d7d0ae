"""One BLAS thread against numpy's default pool: ``rctcert check`` wall and CPU time.

    python benchmarks/bench_threads.py [--dofs 6] [--robots ur5] [--repeats 3]

Each case runs ``rctcert check … --no-cache --no-html`` in a fresh process, alternately
with the default (one BLAS thread, rctcert/threads.py) and with ``RCTCERT_BLAS_THREADS=0``
(OpenBLAS's own pool), so that both see the same load; it prints the median wall time
and CPU time (user + system, the command and its workers) of each, their ratio, and
whether the two certificates' bounds and thresholds are equal. Cases: bench_dof.py's
generated chains (``--dofs``) and shipped specs (``--robots``).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_dof import write_chain_spec  # noqa: E402  (a sibling script, not a package)

REPO = Path(__file__).resolve().parents[1]


def timed(cmd: list[str], env: dict[str, str]) -> tuple[float, float, int]:
    """Wall and CPU seconds of ``cmd`` and its descendants, and its exit code (fresh process)."""
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - t0
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, ru.ru_utime + ru.ru_stime, proc.returncode


def one(spec: Path, out: Path, blas: str | None) -> tuple[float, float, dict[str, object]]:
    env = dict(os.environ)
    env.pop("RCTCERT_BLAS_THREADS", None)
    if blas is not None:
        env["RCTCERT_BLAS_THREADS"] = blas
    exe = str(Path(sys.executable).with_name("rctcert"))
    cmd = [exe, "check", str(spec), "--no-cache", "--no-html", "-q", "--out", str(out)]
    proc = subprocess.run([sys.executable, __file__, "--timed", json.dumps(cmd)], env=env,
                          capture_output=True, text=True, check=True)
    wall, cpu, code = json.loads(proc.stdout)
    if code not in (0, 1):
        raise SystemExit(f"rctcert check failed on {spec} ({code})")
    cert = json.loads((out / "certificate.json").read_text(encoding="utf-8"))
    numbers = {k: b.get("value") for k, b in cert["bounds"].items()}
    numbers.update({k: t.get("value") for k, t in cert["thresholds"].items()})
    return wall, cpu, numbers


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dofs", type=int, nargs="*", default=[6])
    parser.add_argument("--robots", nargs="*", default=["ur5"])
    parser.add_argument("--samples", type=int, default=1024)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--timed", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.timed:
        print(json.dumps(timed(json.loads(args.timed), dict(os.environ))))
        return
    print(f"{'case':>10} {'one thread: wall, cpu s':>24} {'BLAS pool: wall, cpu s':>23} "
          f"{'wall ratio':>10} {'cpu ratio':>9}  same numbers")
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        cases: list[tuple[str, Path]] = []
        for n in args.dofs:
            cases.append((f"chain{n}", write_chain_spec(folder, n, args.samples)))
        cases += [(r, REPO / "specs" / f"{r}.toml") for r in args.robots]
        for name, spec in cases:
            runs: dict[str, list[tuple[float, float, dict[str, object]]]] = {"1": [], "0": []}
            for _ in range(args.repeats):
                for blas in ("1", "0"):
                    runs[blas].append(one(spec, folder / f"{name}-{blas}", None if blas == "1"
                                          else blas))
            med = {k: (statistics.median(r[0] for r in v), statistics.median(r[1] for r in v))
                   for k, v in runs.items()}
            same = all(r[2] == runs["1"][0][2] for v in runs.values() for r in v)
            print(f"{name:>10} {med['1'][0]:>11.1f}, {med['1'][1]:>10.1f} "
                  f"{med['0'][0]:>11.1f}, {med['0'][1]:>9.1f} "
                  f"{med['0'][0] / med['1'][0]:>10.2f} {med['0'][1] / med['1'][1]:>9.2f}  {same}")


if __name__ == "__main__":
    main()
