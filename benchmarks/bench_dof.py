"""``rctcert check`` on generated serial chains of 2…20 joints: wall time and max RSS per DoF.

    python benchmarks/bench_dof.py [--dofs 2 4 6 8 10 12] [--samples 1024] [--repeats 1]
                                   [--timeout 900] [--plot sweep.svg]

The chain is issue 13's: revolute joints with alternating axes (z, y, z, y, …), links of
0.25 m whose masses decrease from 2 kg (×0.85 per link, rod-like inertias), limits ±π rad
and 2 rad/s; the spec has a 4 rad/s² trajectory acceleration bound, a 20 % mass scale, a
0–1 kg payload at the last link, viscous and Coulomb friction, a 0.5 N·m disturbance,
``--samples`` Sobol samples and the default checks (refinement, SDP, Riccati, 4 closed-loop
scenarios). Each run is
``rctcert check chainN.urdf --spec spec.toml --no-cache --no-html`` as a new user would type
it, measured in a fresh interpreter (``benchmarks/bench_blocks.py``'s ``measure``: wall
seconds, and the max RSS of the command and its worker processes). Per DoF it prints the
median wall time and max RSS over ``--repeats``, the gate and its value, and how each
velocity-dependent constant was obtained (``bounds.<k>.method``: vertex = exact
enumeration, sound = a proven bound; ``/grouped`` when the basis is the grouped bound over
the velocity box, ``rctcert/bounds/velocity.py``), and which compass searches stopped at
their work budget (``rctcert/refine/direct.py``, issue 13). A run over ``--timeout``
seconds is stopped and reported as such; larger DoFs are then skipped.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_blocks import measure  # noqa: E402  (a sibling script, not a package)

VELOCITY_CONSTANTS = ("Cc_max", "dC_max", "Mcdot_max", "w_max")


def chain_urdf(n: int) -> str:
    """A serial chain of ``n`` revolute joints, axes alternating z and y."""
    parts = ['<?xml version="1.0"?>', f'<robot name="chain{n}">', '<link name="base"/>']
    parent = "base"
    for k in range(n):
        mass = 2.0 * 0.85**k
        length = 0.25
        ixx = mass * length**2 / 12
        izz = mass * 0.03**2 / 2
        axis = "0 0 1" if k % 2 == 0 else "0 1 0"
        origin = "0 0 0.1" if k == 0 else f"0 0 {length}"
        name = f"link{k + 1}"
        parts.append(
            f'<link name="{name}"><inertial><origin xyz="0 0 {length / 2}"/>'
            f'<mass value="{mass:.6g}"/><inertia ixx="{ixx:.6g}" ixy="0" ixz="0" '
            f'iyy="{ixx:.6g}" iyz="0" izz="{izz:.6g}"/></inertial></link>')
        parts.append(
            f'<joint name="joint{k + 1}" type="revolute"><parent link="{parent}"/>'
            f'<child link="{name}"/><origin xyz="{origin}" rpy="0 0 0"/>'
            f'<axis xyz="{axis}"/><limit lower="-3.14159" upper="3.14159" velocity="2" '
            'effort="100"/></joint>')
        parent = name
    parts += ["</robot>", ""]
    return "\n".join(parts)


SPEC = """\
[trajectory]
qddot_max = 4.0

[uncertainty]
mass_scale = 0.2
payload_mass = [0.0, 1.0]
payload_frame = "link{n}"
viscous_friction = 0.1
coulomb_friction = 0.2
disturbance = 0.5

[controller]
mu = 2.0

[sampling]
samples = {samples}
seed = 0
"""


def write_chain_spec(folder: Path, n: int, samples: int) -> Path:
    """``chain{n}.urdf`` and ``spec{n}.toml`` naming it (``robot``) in ``folder``: the spec."""
    (folder / f"chain{n}.urdf").write_text(chain_urdf(n), encoding="utf-8")
    spec = folder / f"spec{n}.toml"
    spec.write_text(f'robot = "chain{n}.urdf"\n' + SPEC.format(n=n, samples=samples),
                    encoding="utf-8")
    return spec


def run(folder: Path, n: int, samples: int, timeout: float) -> dict[str, object] | None:
    """One ``rctcert check`` of the n-joint chain; None when it exceeded ``timeout``."""
    urdf = folder / f"chain{n}.urdf"
    urdf.write_text(chain_urdf(n), encoding="utf-8")
    spec = folder / f"spec{n}.toml"
    spec.write_text(SPEC.format(n=n, samples=samples), encoding="utf-8")
    out = folder / f"out{n}"
    exe = str(Path(sys.executable).with_name("rctcert"))
    cmd = [exe, "check", str(urdf), "--spec", str(spec), "--no-cache", "--no-html", "-q",
           "--out", str(out)]
    try:
        proc = subprocess.run([sys.executable, __file__, "--measure", json.dumps(cmd)],
                              capture_output=True, text=True, check=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return None
    wall, rss, code, err = json.loads(proc.stdout)
    if code not in (0, 1):
        raise SystemExit(f"rctcert check failed on {n} joints ({code}):\n{err}")
    cert = json.loads((out / "certificate.json").read_text(encoding="utf-8"))
    gate = cert["gating_theorem"]
    capped = [k for k in ("w_max", "life_sqrtMw") if "budget" in str(
        cert["bounds"].get(k, {}).get("refine_status", ""))]
    return {"wall": wall, "rss": rss, "gate": f"{gate} = {cert['thresholds'][gate]['value']:.4g}",
            "capped": ", ".join(("w search" if k == "w_max" else "product search")
                                for k in capped) or "none",
            "methods": {k: cert["bounds"][k]["method"]
                        + ("/grouped" if "grouped bound" in cert["bounds"][k]["basis"] else "")
                        for k in VELOCITY_CONSTANTS}}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dofs", type=int, nargs="+", default=[2, 4, 6, 8, 10, 12])
    parser.add_argument("--samples", type=int, default=1024)
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--timeout", type=float, default=900.0)
    parser.add_argument("--plot", type=Path, help="write wall time and max RSS per DoF as SVG")
    parser.add_argument("--measure", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.measure:
        print(json.dumps(measure(json.loads(args.measure), dict(os.environ))))
        return
    print(f"{'DoF':>4} {'wall s':>8} {'max RSS MB':>11}  gate; methods of "
          + ", ".join(VELOCITY_CONSTANTS))
    rows: list[tuple[int, float, float]] = []
    with tempfile.TemporaryDirectory() as tmp:
        for n in args.dofs:
            runs = [run(Path(tmp), n, args.samples, args.timeout) for _ in range(args.repeats)]
            done = [r for r in runs if r is not None]
            if not done:
                print(f"{n:>4} {'> ' + format(args.timeout, 'g'):>8} {'-':>11}  timed out; "
                      "larger chains skipped")
                break
            wall = statistics.median(float(r["wall"]) for r in done)  # type: ignore[arg-type]
            rss = statistics.median(float(r["rss"]) for r in done)  # type: ignore[arg-type]
            last = done[-1]
            methods = ", ".join(str(v) for v in last["methods"].values())  # type: ignore[attr-defined]
            print(f"{n:>4} {wall:8.1f} {rss:11.0f}  {last['gate']}; {methods}; "
                  f"stopped at budget: {last['capped']}", flush=True)
            rows.append((n, wall, rss))
    if args.plot and rows:
        plot(rows, args.samples, args.plot)


TARGETS = ((12, 60.0, 1.0), (20, 300.0, 2.0))
"""Issue 13's targets: (DoF, wall s, max RSS GB)."""


def plot(rows: list[tuple[int, float, float]], samples: int, path: Path) -> None:
    """Wall time and max RSS against DoF, the targets as reference lines (SVG)."""
    import numpy as np

    from rctcert.checks.plot import Panel, svg

    dof = np.array([r[0] for r in rows], float)
    panels = [
        Panel("wall time (s)", [("wall s", dof, np.array([r[1] for r in rows]))],
              hlines=[(f"target at {n} DoF", t) for n, t, _ in TARGETS], log=True),
        Panel("max RSS (GB)", [("max RSS GB", dof, np.array([r[2] for r in rows]) / 1e3)],
              hlines=[(f"target at {n} DoF", m) for n, _, m in TARGETS], log=True),
    ]
    path.write_text(svg(panels, f"rctcert check on bench_dof chains ({samples} samples)",
                        x_label="joints"), encoding="utf-8")


if __name__ == "__main__":
    main()
