"""The child of :func:`rctcert.robot.sandbox.probe_load`: load a URDF where a crash is harmless.

Run as ``python -P sandbox_child.py MEMORY_MB SAMPLES SEED`` with the URDF text on stdin.
It writes one JSON object on the original stdout; C-level stdout is redirected to stderr
so nothing pinocchio prints can corrupt it. Before each stage it prints a marker on
stderr, so the parent can tell where a crash happened. It imports nothing from rctcert
(``-P`` keeps the working directory off ``sys.path`` too), so a broken rctcert install
cannot be mistaken for a broken URDF.
"""

import json
import os
import resource
import sys
from collections.abc import Callable
from typing import Any, NoReturn


def main() -> None:
    """Probe the URDF on stdin (see the module docstring)."""

    def stage(what: str) -> None:
        sys.stderr.write("rctcert-probe-stage: " + what + "\n")
        sys.stderr.flush()

    out = os.fdopen(os.dup(1), "w")
    os.dup2(2, 1)
    sys.stdout = sys.stderr

    def reply(**kw: Any) -> NoReturn:
        out.write(json.dumps(kw))
        out.flush()
        sys.exit(0)

    limit = int(sys.argv[1]) * 1024 * 1024
    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    if hard != resource.RLIM_INFINITY:
        limit = min(limit, hard)
    resource.setrlimit(resource.RLIMIT_AS, (limit, hard))
    samples, seed = int(sys.argv[2]), int(sys.argv[3])
    text = sys.stdin.read()

    stage("importing pinocchio")
    try:
        import numpy as np
        import pinocchio as pin
    except MemoryError:
        reply(ok=False, stage="importing pinocchio", kind="memory")
    except Exception as exc:
        reply(ok=False, stage="importing pinocchio", kind="import", error=repr(exc))

    def run(what: str, fn: Callable[..., Any], *args: Any) -> Any:
        stage(what)
        try:
            return fn(*args)
        except MemoryError:
            reply(ok=False, stage=what, kind="memory")
        except Exception as exc:
            reply(ok=False, stage=what, kind="exception",
                  error=type(exc).__name__ + ": " + str(exc))

    model = run("building the model (pin.buildModelFromXML)", pin.buildModelFromXML, text)
    names = [str(n) for n in model.names[1:]]
    kinds = [model.joints[i].shortname() for i in range(1, model.njoints)]
    if model.nq != model.nv:
        extra = [[names[i - 1], kinds[i - 1], model.joints[i].nq, model.joints[i].nv]
                 for i in range(1, model.njoints) if model.joints[i].nq != model.joints[i].nv]
        reply(ok=False, stage="checking coordinates", kind="nq_nv", nq=model.nq, nv=model.nv,
              joints=extra)
    data = run("allocating the data (model.createData)", model.createData)

    lo = np.array(model.lowerPositionLimit, dtype=float)
    hi = np.array(model.upperPositionLimit, dtype=float)
    bad = ~(np.isfinite(lo) & np.isfinite(hi) & (lo <= hi))
    lo[bad], hi[bad] = -np.pi, np.pi
    rng = np.random.default_rng(seed)
    for _ in range(samples):
        q = lo + (hi - lo) * rng.random(model.nq)
        M = np.array(run("computing the mass matrix (pin.crba)", pin.crba, model, data, q))
        M = np.triu(M) + np.triu(M, 1).T
        g = np.array(run("computing gravity (pin.computeGeneralizedGravity)",
                         pin.computeGeneralizedGravity, model, data, q))
        if not (np.all(np.isfinite(M)) and np.all(np.isfinite(g))):
            reply(ok=False, stage="checking the dynamics", kind="nonfinite", q=q.tolist(),
                  M_finite=bool(np.all(np.isfinite(M))), g_finite=bool(np.all(np.isfinite(g))))
        try:
            np.linalg.cholesky(M)
        except np.linalg.LinAlgError:
            w, v = np.linalg.eigh(M)
            worst = int(np.argmax(np.abs(v[:, 0])))
            reply(ok=False, stage="checking the dynamics", kind="not_pd", q=q.tolist(),
                  min_eig=float(w[0]), joint=names[worst] if worst < len(names) else None)
    reply(ok=True, nq=model.nq, nv=model.nv, names=names, kinds=kinds)


if __name__ == "__main__":
    main()
