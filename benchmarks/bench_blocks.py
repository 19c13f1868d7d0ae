"""``rctcert check`` on a 12-joint quadruped on a fixed trunk: per block against whole robot.

    python benchmarks/bench_blocks.py [--repeats 3] [--samples 1024] [--whole-samples N]
                                      [--skip-whole]

The script writes a quadruped-like tree (a fixed trunk carrying 4 legs of 3 joints: hip
abduction, hip flexion, knee) and a spec (mass_scale 0.1, no payload, viscous and Coulomb
friction, a disturbance, ``--samples`` Sobol samples, the default checks: refinement, SDP,
Riccati and 4 closed-loop scenarios) into a temporary folder, then times
``rctcert check SPEC --no-cache`` as a child process, ``--repeats`` times each, with the
legs computed as independent blocks (the default) and as one robot
(``RCTCERT_NO_BLOCKS=1``). It prints the median wall time and the median max RSS of each
run (``resource.getrusage(RUSAGE_CHILDREN)`` in a fresh interpreter per run, so it covers
that run and its worker processes only), and each run's verdict, gate and check statuses.

The whole-robot run enumerates 2^11 velocity vertices (times the parameter vertices) per
configuration; ``--whole-samples`` runs it on fewer samples when it is too slow (the
output says so).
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

LEG = (("hip", 0.8, (0.0008, 0.0010, 0.0008), "1 0 0", "0 0 0"),
       ("thigh", 1.2, (0.0060, 0.0060, 0.0010), "0 1 0", "0 {side} 0"),
       ("calf", 0.25, (0.0020, 0.0020, 0.0001), "0 1 0", "0 0 -0.2"))


def legged_urdf(name: str, hips: dict[str, tuple[float, float]],
                chain: tuple[tuple, ...] | list[tuple]) -> str:
    """A fixed trunk (no inertia enters M) with a leg of ``chain`` at each hip ``(x, y)``.

    ``chain``: per link (name, mass, principal inertia, joint axis, joint origin), the name
    formatted with the link's index ``k``, the origin with the leg's side offset; the first
    link's centre of mass is on its joint, the others' 0.1 m below it.
    """
    parts = ['<?xml version="1.0"?>', f'<robot name="{name}">',
             '<link name="trunk"><inertial><origin xyz="0 0 0"/><mass value="6"/>'
             '<inertia ixx="0.05" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial>'
             '</link>']
    for leg, (x, y) in hips.items():
        parent = "trunk"
        side = 0.08 if y > 0 else -0.08
        for k, (part, mass, inertia, axis, xyz) in enumerate(chain):
            link = f"{leg}_{part.format(k=k)}"
            origin = f"{x} {y} 0" if k == 0 else xyz.format(side=side)
            com = "0 0 -0.1" if k else "0 0 0"
            parts.append(
                f'<link name="{link}"><inertial><origin xyz="{com}"/><mass value="{mass}"/>'
                f'<inertia ixx="{inertia[0]}" ixy="0" ixz="0" iyy="{inertia[1]}" iyz="0" '
                f'izz="{inertia[2]}"/></inertial></link>')
            parts.append(
                f'<joint name="{link}_joint" type="revolute"><parent link="{parent}"/>'
                f'<child link="{link}"/><origin xyz="{origin}" rpy="0 0 0"/>'
                f'<axis xyz="{axis}"/><limit lower="-1.5" upper="1.5" velocity="4" '
                'effort="30"/></joint>')
            parent = link
    parts += ["</robot>", ""]
    return "\n".join(parts)


def quadruped_urdf() -> str:
    """A fixed trunk (no inertia enters M) with four 3-joint legs."""
    return legged_urdf("quadruped", {"FL": (0.2, 0.1), "FR": (0.2, -0.1), "HL": (-0.2, 0.1),
                                     "HR": (-0.2, -0.1)}, LEG)


SPEC = """\
robot = "quadruped.urdf"

[trajectory]
qddot_max = 4.0

[uncertainty]
mass_scale = 0.1
payload_mass = [0.0, 0.0]
viscous_friction = 0.05
coulomb_friction = 0.1
disturbance = 0.2

[controller]
kv = 60.0
mu = 2.0

[sampling]
samples = {samples}
seed = 0
"""


def measure(cmd: list[str], env: dict[str, str]) -> tuple[float, float, int, str]:
    """Run ``cmd``: wall seconds, max RSS of it and its descendants (MB), exit code, stderr.

    Called in a fresh interpreter (``--measure``), so that RUSAGE_CHILDREN covers this one
    command only.
    """
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - t0
    rss = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    return wall, rss, proc.returncode, proc.stderr


def run(folder: Path, samples: int, whole: bool) -> tuple[float, float, str]:
    """One ``rctcert check``: wall seconds, max RSS (MB), the outcome."""
    spec = folder / f"spec_{samples}.toml"
    spec.write_text(SPEC.format(samples=samples), encoding="utf-8")
    out = folder / ("whole" if whole else "blocks")
    env = dict(os.environ)
    env.pop("RCTCERT_NO_BLOCKS", None)
    if whole:
        env["RCTCERT_NO_BLOCKS"] = "1"
    exe = str(Path(sys.executable).with_name("rctcert"))
    cmd = [exe, "check", str(spec), "--no-cache", "--no-html", "-q", "--out", str(out)]
    proc = subprocess.run([sys.executable, __file__, "--measure", json.dumps(cmd)], env=env,
                          capture_output=True, text=True, check=True)
    wall, rss, code, err = json.loads(proc.stdout)
    if code not in (0, 1):
        raise SystemExit(f"rctcert check failed ({code}):\n{err}")
    cert = json.loads((out / "certificate.json").read_text(encoding="utf-8"))
    gate = cert["gating_theorem"]
    th = cert["thresholds"][gate]["value"]
    checks = {k: v.get("status") for k, v in cert.get("checks", {}).items()}
    return wall, rss, f"{cert['verdict']}, {gate} = {th:.6g} 1/s, checks {checks}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--samples", type=int, default=1024)
    parser.add_argument("--whole-samples", type=int, default=None,
                        help="samples of the whole-robot run (default: --samples)")
    parser.add_argument("--skip-whole", action="store_true")
    parser.add_argument("--measure", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.measure:
        print(json.dumps(measure(json.loads(args.measure), dict(os.environ))))
        return
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        (folder / "quadruped.urdf").write_text(quadruped_urdf(), encoding="utf-8")
        modes = [("blocks", False, args.samples)]
        if not args.skip_whole:
            modes.append(("whole robot (RCTCERT_NO_BLOCKS=1)", True,
                          args.whole_samples or args.samples))
        for label, whole, samples in modes:
            walls, rsss, outcome = [], [], ""
            for _ in range(args.repeats):
                wall, rss, outcome = run(folder, samples, whole)
                walls.append(wall)
                rsss.append(rss)
            print(f"{label}: {samples} samples, median {statistics.median(walls):.2f} s over "
                  f"{args.repeats} (runs {', '.join(f'{w:.2f}' for w in walls)}), median max "
                  f"RSS {statistics.median(rsss):.0f} MB; {outcome}", flush=True)


if __name__ == "__main__":
    main()
