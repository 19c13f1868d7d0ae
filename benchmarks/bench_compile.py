"""Compile time and speed of a generated model at both optimisation levels, per DoF.

    python benchmarks/bench_compile.py [--dofs 6 12 20] [--rows 512]

For bench_dof.py's chain of each DoF, it builds the model's CasADi graph, writes the C
that :mod:`rctcert.dynamics.batch` would compile (the bodies' function, the largest),
compiles it with :data:`rctcert.native.build.FLAGS` and with ``LARGE_FLAGS`` (gcc, fresh
each time, not the cache) and times one batch of ``--rows`` configurations through each
library. It prints the source size, which flags :func:`~rctcert.native.build.flags_for`
picks, and for each level the compile seconds, the compiler's max RSS (of the compiles so
far: RUSAGE_CHILDREN keeps the maximum) and the cost per configuration; and whether the
two libraries' outputs are identical.
"""

from __future__ import annotations

import argparse
import ctypes
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_dof import write_chain_spec  # noqa: E402  (a sibling script, not a package)

import rctcert.dynamics.batch as batch  # noqa: E402
from rctcert.native.build import FLAGS, LARGE_FLAGS, compiler, flags_for  # noqa: E402


def sources(folder: Path, n: int) -> dict[str, str]:
    """The C of each batch function of the n-joint chain's model (nothing compiled)."""
    from rctcert.dynamics.symbolic import Basis
    from rctcert.problem import resolve
    from rctcert.spec import load_spec

    spec = write_chain_spec(folder, n, 16)
    got: dict[str, str] = {}
    real = batch.shared_library

    def keep(source: str, name: str) -> None:
        got[name] = source

    batch.shared_library = keep  # type: ignore[assignment]
    try:
        r = resolve(load_spec(spec)).robot
        Basis(r.model, r.payload_joint, r.payload_placement)
    finally:
        batch.shared_library = real
    return got


def compile_and_time(cc: str, src: Path, flags: tuple[str, ...], rows: int, width: int
                     ) -> tuple[float, float, float, np.ndarray]:
    """Compile seconds, compiler max RSS (MB), ms per configuration, and the outputs."""
    out = src.with_suffix(f".{flags[0]}.so")
    t0 = time.perf_counter()
    subprocess.run([cc, *flags, str(src), "-o", str(out), "-lm"], check=True)
    seconds = time.perf_counter() - t0
    rss = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    lib = ctypes.CDLL(str(out))
    arr = np.ctypeslib.ndpointer(np.float64, flags="C_CONTIGUOUS")
    lib.rct_batch.argtypes = [arr, arr, ctypes.c_long]
    n = int(src.stem.split("_")[-1])
    q = np.random.default_rng(0).uniform(-3, 3, (rows, n))
    res = np.empty((rows, width))
    best = np.inf
    for _ in range(5):
        t = time.perf_counter()
        lib.rct_batch(q, res, rows)
        best = min(best, time.perf_counter() - t)
    return seconds, rss, 1e3 * best / rows, res


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dofs", type=int, nargs="+", default=[6, 12])
    parser.add_argument("--rows", type=int, default=512)
    args = parser.parse_args()
    cc = compiler()
    if cc is None:
        raise SystemExit("no C compiler (or RCTCERT_NO_COMPILE=1)")
    print(f"{'DoF':>4} {'source MB':>9} {'picks':>6}  per level: compile s, gcc RSS MB, "
          "ms per configuration; same outputs")
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for n in args.dofs:
            source = sources(folder, n)["rct_bodies"]
            src = folder / f"bodies_{n}.c"
            src.write_text(source, encoding="utf-8")
            width = int(source.split("out_width = ")[1].split(",")[0])
            cells, outs = [], []
            for flags in (FLAGS, LARGE_FLAGS):
                s, rss, ms, res = compile_and_time(cc, src, flags, args.rows, width)
                cells.append(f"{flags[0]}: {s:6.1f} s, {rss:6.0f} MB, {ms:.3f} ms")
                outs.append(res)
            same = bool(np.array_equal(outs[0], outs[1]))
            print(f"{n:>4} {len(source) / 1e6:>9.2f} {flags_for(source)[0]:>6}  "
                  + "; ".join(cells) + f"; {same}")


if __name__ == "__main__":
    main()
