"""Load a URDF with pinocchio in a child process, so a crash or hang cannot take us down.

pinocchio can segfault, hang or exhaust memory on files that are valid XML.
:func:`probe_load` runs the load, ``createData()`` and a few dynamics evaluations in a
fresh Python process under a memory limit and a timeout, and turns every way that can go
wrong into an :class:`~rctcert.errors.InputError` that names the file, says what happened
(with the last lines pinocchio printed on stderr) and how to fix it.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

from rctcert.errors import InputError

PROBE_SAMPLES = 8
"""Random configurations at which the child evaluates M(q) and g(q)."""

PROBE_SEED = 20240531
"""Seed of the configurations, so a probe is reproducible."""

_STDERR_LINES = 12
_STDERR_CHARS = 2000
_STAGE_MARK = "rctcert-probe-stage: "

# The child: stdin is the URDF text; argv[1] the memory limit in MB, argv[2] the number of
# samples, argv[3] the seed. It writes one JSON object on the original stdout; C-level
# stdout is redirected to stderr so nothing pinocchio prints can corrupt it. Before each
# stage it prints a marker on stderr, so the parent can tell where a crash happened.
CHILD = Path(__file__).resolve().parent / "sandbox_child.py"
"""The child program (:mod:`rctcert.robot.sandbox_child`), run by path in a fresh interpreter."""


@dataclass(frozen=True)
class ProbeResult:
    """What pinocchio made of a URDF, as seen by the child process.

    Attributes:
        nq: Number of configuration coordinates (equal to ``nv`` on success).
        nv: Number of velocity coordinates (degrees of freedom).
        joint_names: pinocchio's ``model.names[1:]`` (the movable joints, in its order).
        joint_kinds: ``model.joints[i].shortname()`` for ``i >= 1``, e.g. ``"JointModelRZ"``.

    """

    nq: int
    nv: int
    joint_names: tuple[str, ...]
    joint_kinds: tuple[str, ...]


def probe_load(
    urdf_text: str,
    *,
    source: str,
    timeout_s: float = 60.0,
    memory_mb: int = 4096,
    _child_code: str | None = None,
) -> ProbeResult:
    """Load URDF text with pinocchio in a child process and check its dynamics.

    The child builds the model, allocates its data and, at :data:`PROBE_SAMPLES` random
    configurations within the model's position limits (fixed seed), computes the mass
    matrix M(q) (``pin.crba``, symmetrised from its upper triangle) and the gravity
    torque g(q), and checks both are finite and that M(q) is positive definite.

    Args:
        urdf_text: The URDF text, normally from
            :func:`rctcert.robot.urdf.normalize.normalized_urdf`.
        source: The file the text came from, for messages.
        timeout_s: Wall-clock limit of the child in seconds.
        memory_mb: Address-space limit (RLIMIT_AS) of the child in MiB.
        _child_code: Test hook: Python code run in the child instead of the probe.

    Returns:
        The model's sizes and joints.

    Raises:
        InputError: The child crashed (killed by a signal), timed out, ran out of memory,
            pinocchio raised, the model has ``nq != nv``, or M(q) or g(q) is not finite
            or M(q) is not positive definite.
        RuntimeError: The child could not import pinocchio or gave no readable answer
            (an installation problem, not bad input).

    """
    program = ["-c", _child_code] if _child_code is not None else [str(CHILD)]
    cmd = [sys.executable, "-P", *program,
           str(int(memory_mb)), str(PROBE_SAMPLES), str(PROBE_SEED)]
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1",
               MKL_NUM_THREADS="1")
    env.pop("PYTHONFAULTHANDLER", None)  # its Python stack would push pinocchio's lines out
    try:
        proc = subprocess.run(
            cmd, input=urdf_text.encode("utf-8"), capture_output=True, timeout=timeout_s,
            env=env, check=False,
        )
    except subprocess.TimeoutExpired as exc:
        err = _decode(exc.stderr)
        raise InputError(
            f"pinocchio did not finish within {timeout_s:g} s while {_last_stage(err)}, and "
            "was stopped. Such slowness comes from a model far larger than an arm (hundreds "
            "of joints) or a pathological file: give the URDF of the arm alone, or lock "
            f"joints you do not need.{_tail(err)}",
            source=source,
        ) from None
    err = _decode(proc.stderr)
    stage = _last_stage(err)
    if proc.returncode < 0:
        raise InputError(_signal_message(-proc.returncode, stage, memory_mb) + _tail(err),
                         source=source)
    out = _decode(proc.stdout).strip()
    try:
        reply = json.loads(out) if out else None
    except json.JSONDecodeError:
        reply = None
    if not isinstance(reply, dict):
        if proc.returncode != 0:
            hint = (f"it probably ran out of memory (limit {memory_mb} MiB): give a smaller "
                    "model" if "MemoryError" in err else "check that the file loads with "
                    "pinocchio (`python -c \"import pinocchio; "
                    "pinocchio.buildModelFromUrdf('robot.urdf')\"`)")
            raise InputError(
                f"the pinocchio load process failed (exit code {proc.returncode}) while "
                f"{stage}; {hint}.{_tail(err)}",
                source=source,
            )
        raise RuntimeError(
            f"{source}: the pinocchio load process gave no readable result "
            f"(exit code {proc.returncode}, stdout {out[:200]!r}).{_tail(err)}"
        )
    if reply.get("ok"):
        return ProbeResult(
            nq=int(reply["nq"]),
            nv=int(reply["nv"]),
            joint_names=tuple(reply["names"]),
            joint_kinds=tuple(reply["kinds"]),
        )
    raise _failure(reply, source, memory_mb, err)


def _failure(reply: dict[str, object], source: str, memory_mb: int,
             err: str) -> InputError | RuntimeError:
    """Turn the child's failure report into an exception."""
    kind = reply.get("kind")
    stage = reply.get("stage", "loading")
    if kind == "import":
        return RuntimeError(
            f"{source}: the pinocchio load process could not import pinocchio "
            f"({reply.get('error')}); install it with `pip install pin`.{_tail(err)}"
        )
    if kind == "memory":
        return InputError(
            f"pinocchio ran out of memory (limit {memory_mb} MiB) while {stage}. That "
            "takes a model far larger than an arm (hundreds of joints): give the URDF of "
            f"the arm alone, or lock joints you do not need.{_tail(err)}",
            source=source,
        )
    if kind == "exception":
        tail = _tail(err)
        more = " Its own reason is usually in the lines it printed below." if tail else ""
        return InputError(
            f"pinocchio refused the file while {stage}: {str(reply.get('error')).rstrip('.')}. "
            "Check the file "
            f"with rctcert.robot.urdf.read.read_urdf and fix the element named.{more}{tail}",
            source=source,
        )
    if kind == "nq_nv":
        joints = reply.get("joints") or []
        assert isinstance(joints, list)
        shown = ", ".join(f"'{j[0]}' ({j[1]}, nq={j[2]}, nv={j[3]})"
                          for j in joints if isinstance(j, list) and len(j) == 4)
        return InputError(
            f"pinocchio models the joints {shown} with more position coordinates than "
            f"velocities (nq={reply.get('nq')}, nv={reply.get('nv')}); rctcert needs "
            "nq == nv: load the text from rctcert.robot.urdf.normalize.normalized_urdf, "
            "which turns continuous joints into revolute ones, and give their range in "
            "[region].q_min / q_max",
            source=source,
        )
    if kind == "nonfinite":
        what = " and ".join(
            name for name, ok in (("M(q)", reply.get("M_finite")), ("g(q)", reply.get("g_finite")))
            if not ok
        )
        return InputError(
            f"pinocchio computed a non-finite {what} at q = {_fmt_q(reply.get('q'))} rad; "
            "an inertial value or origin in the file is absurdly large: check the "
            "<inertial> and <origin> elements",
            source=source,
        )
    if kind == "not_pd":
        joint = reply.get("joint")
        near = f", worst along joint '{joint}'" if joint else ""
        return InputError(
            f"the mass matrix M(q) is not positive definite at q = {_fmt_q(reply.get('q'))} "
            f"(smallest eigenvalue {reply.get('min_eig'):.3g}{near}); a movable joint "
            "moves no mass or inertia (e.g. a massless gripper or tool frame): give the "
            "links it moves an <inertial> with positive mass and inertia, or lock that "
            "joint",
            source=source,
        )
    return RuntimeError(f"{source}: unexpected report from the pinocchio load process: "
                        f"{reply!r}.{_tail(err)}")


def _signal_message(signum: int, stage: str, memory_mb: int) -> str:
    try:
        name = signal.Signals(signum).name
    except ValueError:
        name = f"signal {signum}"
    if name == "SIGKILL":
        hint = ("it was killed, most likely by the system for using too much memory: give "
                "a smaller model")
    elif name == "SIGABRT":
        hint = (f"pinocchio aborted, often an out-of-memory inside C++ (limit {memory_mb} "
                "MiB) or an internal assertion: give a smaller model and check the file "
                "with rctcert.robot.urdf.read.read_urdf")
    else:
        hint = ("pinocchio crashes like this on structures it cannot handle, such as very "
                "long chains (thousands of links) or kinematic cycles: check the file with "
                "rctcert.robot.urdf.read.read_urdf and give the URDF of the arm alone")
    return f"pinocchio crashed ({name}) while {stage}; {hint}."


def _last_stage(err: str) -> str:
    stage = "starting"
    for line in err.splitlines():
        if line.startswith(_STAGE_MARK):
            stage = line[len(_STAGE_MARK):].strip()
    return stage


def _tail(err: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip() and not ln.startswith(_STAGE_MARK)]
    if not lines:
        return ""
    text = "\n".join(lines[-_STDERR_LINES:])
    if len(text) > _STDERR_CHARS:
        text = "..." + text[-_STDERR_CHARS:]
    return f" Last lines pinocchio printed:\n{text}"


def _decode(data: bytes | str | None) -> str:
    if data is None:
        return ""
    if isinstance(data, str):
        return data
    return data.decode("utf-8", errors="replace")


def _fmt_q(q: object) -> str:
    if not isinstance(q, list):
        return "?"
    return "[" + ", ".join(f"{float(v):.3g}" for v in q) + "]"
