"""Microseconds per small matrix: the C kernels of rctcert.native.kernels against the numpy route.

    python benchmarks/bench_kernels.py [--configs 4096] [--bodies 8] [--repeats 5]
                                       [--chunk 256] [case ...]

A case is ``n:P`` (matrix size : velocity vertices); default ``6:32 7:64``. For each case it
times, interleaved so that machine noise hits both alike, on random Christoffel tensors
``Γ`` of shape ``(configs, bodies, n, n, n)`` and ±1 vertices ``(P, n)``:

* ``C``: :func:`rctcert.native.kernels.vertex_spectral_norms` on the whole batch;
* ``numpy``: the engine's current route, ``spectral_norm(contract(Γ, V, out_axis=1))``
  (tensordot, Gram matrices, eigvalsh), on chunks of ``--chunk`` configurations as the
  engine calls it (``--chunk 0``: the whole batch at once);

and, per configuration rather than per (body, vertex), the two symmetric kernels
(:func:`~rctcert.native.kernels.vertex_sym_abs_max` for Ṁ_c,
:func:`~rctcert.native.kernels.sym_eig_extremes`
for M) against ``eigvalsh``. It prints medians over the repeats (µs per matrix) and the
largest difference between the two routes, relative to the largest value in its row.
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable
from functools import partial

import numpy as np

from rctcert.bounds.vertices import contract, spectral_norm
from rctcert.native import kernels


def _chunked(fn: Callable[[np.ndarray], np.ndarray], x: np.ndarray, chunk: int) -> np.ndarray:
    if chunk <= 0:
        return fn(x)
    return np.concatenate([fn(x[lo:lo + chunk]) for lo in range(0, len(x), chunk)])


def numpy_norms(gamma: np.ndarray, v: np.ndarray, chunk: int) -> np.ndarray:
    """(N, P, K) spectral norms the way bounds.py does it today."""
    return _chunked(lambda g: spectral_norm(contract(g, v, out_axis=1)), gamma, chunk)


def numpy_mdot(d: np.ndarray, v: np.ndarray, chunk: int) -> np.ndarray:
    """(N, P) max |eig| of Ṁ at the vertices, as bounds.py does it today."""
    return _chunked(lambda x: np.abs(np.linalg.eigvalsh(contract(x, v, out_axis=1))).max(-1),
                    d, chunk)


def c_norms(gamma: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(N, P, K) spectral norms by the C kernel (axes as numpy_norms)."""
    return np.swapaxes(kernels.vertex_spectral_norms(gamma, v), 1, 2)


def c_extremes(a: np.ndarray) -> np.ndarray:
    return np.stack(kernels.sym_eig_extremes(a), axis=-1)


def numpy_extremes(a: np.ndarray) -> np.ndarray:
    return np.linalg.eigvalsh(a)[:, [0, -1]]


def timed(fn: Callable[[], object]) -> tuple[float, object]:
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("cases", nargs="*", default=["6:32", "7:64"])
    parser.add_argument("--configs", type=int, default=4096)
    parser.add_argument("--bodies", type=int, default=8)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--chunk", type=int, default=256)
    args = parser.parse_args()
    if not kernels.available():
        raise SystemExit("compiled kernels unavailable (no compiler or RCTCERT_NO_COMPILE=1)")
    rng = np.random.default_rng(0)
    n_cfg, k = args.configs, args.bodies
    print(f"µs per matrix, medians of {args.repeats}; N = {n_cfg}, K = {k}, numpy on chunks "
          f"of {args.chunk or n_cfg} configurations")
    print(f"{'n':>3} {'P':>4} {'kernel':24} {'matrices':>9} {'C':>8} {'numpy':>8} "
          f"{'speed-up':>9} {'max rel diff':>13}")
    for case in args.cases:
        n, p = (int(x) for x in case.split(":"))
        gamma = rng.normal(size=(n_cfg, k, n, n, n))
        dm = rng.normal(size=(n_cfg, n, n, n))
        dm = 0.5 * (dm + np.swapaxes(dm, 1, 2))  # ∂M/∂q_k is symmetric in its first two axes
        m = rng.normal(size=(n_cfg, n, n))
        m = m @ np.swapaxes(m, -1, -2) + n * np.eye(n)
        v = rng.choice([-1.0, 1.0], size=(p, n))
        rows: list[tuple[str, int, Callable[[], object], Callable[[], object]]] = [
            ("vertex_spectral_norms", n_cfg * k * p, partial(c_norms, gamma, v),
             partial(numpy_norms, gamma, v, args.chunk)),
            ("vertex_sym_abs_max", n_cfg * p, partial(kernels.vertex_sym_abs_max, dm, v),
             partial(numpy_mdot, dm, v, args.chunk)),
            ("sym_eig_extremes", n_cfg, partial(c_extremes, m), partial(numpy_extremes, m)),
        ]
        for name, count, fast, slow in rows:
            fast()  # build / load the library, touch the memory
            t_c, t_np, diff = [], [], 0.0
            for _ in range(args.repeats):
                dt, a = timed(fast)
                t_c.append(dt)
                dt, b = timed(slow)
                t_np.append(dt)
                a, b = np.asarray(a), np.asarray(b)
                scale = np.maximum(np.abs(b).max(axis=-1, keepdims=True), 1e-300)
                diff = max(diff, float(np.max(np.abs(a - b) / scale)))
            c_us = 1e6 * statistics.median(t_c) / count
            np_us = 1e6 * statistics.median(t_np) / count
            print(f"{n:3d} {p:4d} {name:24} {count:9d} {c_us:8.3f} {np_us:8.3f} "
                  f"{np_us / c_us:8.1f}x {diff:13.1e}")


if __name__ == "__main__":
    main()
