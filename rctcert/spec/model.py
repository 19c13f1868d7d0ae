"""The spec's frozen objects: what to certify, with where each value came from."""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from rctcert.robot import catalog

TABLES: tuple[str, ...] = ("region", "trajectory", "uncertainty", "controller", "sampling",
                           "proof")
"""The spec's tables, in the order of the format."""

PerJoint = float | tuple[float, ...] | None
"""A per-joint value as written: one number for every joint, one per joint, or absent."""

OVERRIDABLE: tuple[str, ...] = (
    "robot",
    "strict_inertia",
    "controller.kv",
    "controller.mu",
    "sampling.samples",
    "sampling.seed",
    "controller.theorem",
    "controller.ultimate_bound",
    "controller.alpha",
    "proof.gap",
    "proof.seconds",
)
"""Key paths the command line may override; the flag value wins over the spec file."""

INERTIA_MODELS: tuple[str, ...] = ("nominal", "diagonal", "constant")
COUPLING_MODELS: tuple[str, ...] = ("nominal", "none")
THEOREMS: tuple[str, ...] = ("living", "relaxed", "original", "best")
SAMPLING_METHODS: tuple[str, ...] = ("sobol", "iid")

DEFAULT_MU = 1.0
DEFAULT_ULTIMATE_BOUND = 0.2
DEFAULT_SAMPLES = 4096
DEFAULT_SEED = 0
DEFAULT_METHOD = "sobol"
DEFAULT_PROOF_GAP = 0.05
DEFAULT_PROOF_SECONDS = 120.0


# --------------------------------------------------------------------------------------
# The frozen objects
# --------------------------------------------------------------------------------------


class _ReadOnlyMap(Mapping[str, str]):
    """A small immutable, hashable and picklable mapping (unlike ``MappingProxyType``)."""

    __slots__ = ("_data",)
    _data: dict[str, str]

    def __init__(self, data: Mapping[str, str]):
        object.__setattr__(self, "_data", dict(data))

    def __setattr__(self, name: str, value: object) -> None:
        raise AttributeError("the sources mapping is read-only")

    def __getstate__(self) -> dict[str, str]:
        return self._data

    def __setstate__(self, state: dict[str, str]) -> None:
        object.__setattr__(self, "_data", dict(state))

    def __getitem__(self, key: str) -> str:
        return self._data[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._data)

    def __len__(self) -> int:
        return len(self._data)

    def __hash__(self) -> int:
        return hash(tuple(self._data.items()))

    def __eq__(self, other: object) -> bool:
        if isinstance(other, Mapping):
            return dict(self.items()) == dict(other.items())
        return NotImplemented

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self._data!r})"


@dataclass(frozen=True)
class Region:
    """Where in state space the certificate holds.

    Attributes:
        q_min: Lower joint position bound, rad (m for prismatic joints); ``None`` means
            the URDF lower limits.
        q_max: Upper joint position bound, rad (m for prismatic joints); ``None`` means
            the URDF upper limits.
        qdot_max: Bound on ``|q̇_i|``, rad/s (m/s); ``None`` means the URDF velocity limits.

    """

    q_min: PerJoint
    q_max: PerJoint
    qdot_max: PerJoint


@dataclass(frozen=True)
class Trajectory:
    """The desired trajectories the controller may be asked to track.

    Attributes:
        qdot_max: Bound on ``|q̇_d,i|``, rad/s; ``None`` means 0.8 × ``region.qdot_max``
            (:data:`rctcert.problem.TRAJECTORY_SPEED_SHARE`).
        qddot_max: Bound on ``|q̈_d,i|``, rad/s².

    """

    qdot_max: PerJoint
    qddot_max: float | tuple[float, ...]


@dataclass(frozen=True)
class Uncertainty:
    """The real robot relative to its URDF.

    Attributes:
        mass_scale: Each link's mass and inertia is scaled by an independent factor in
            ``[1 - mass_scale, 1 + mass_scale]``; dimensionless, ``0 <= mass_scale < 1``.
        payload_mass: Range ``(lo, hi)`` of a point payload mass, kg, ``0 <= lo <= hi``.
        payload_frame: Frame the payload is attached to; ``None`` means the last link
            (resolved against the model later).
        payload_offset: Half-width of the cube around ``payload_frame`` in which the
            payload sits, m, ``>= 0``.
        viscous_friction: Per-joint bound on viscous friction, N·m·s/rad, ``>= 0``.
        coulomb_friction: Per-joint bound on Coulomb friction, N·m, ``>= 0``.
        disturbance: Bound on the norm of an external joint torque, N·m, ``>= 0``.

    """

    mass_scale: float
    payload_mass: tuple[float, float]
    payload_frame: str | None
    payload_offset: float
    viscous_friction: float | tuple[float, ...]
    coulomb_friction: float | tuple[float, ...]
    disturbance: float


@dataclass(frozen=True)
class Controller:
    """The controller's model ``(M_c, C_c, g_c)`` and its gains.

    Attributes:
        inertia: ``"nominal"`` (the URDF's M(q)), ``"diagonal"`` (its diagonal) or
            ``"constant"`` (a constant matrix).
        coriolis: ``"nominal"`` or ``"none"``.
        gravity: ``"nominal"`` or ``"none"``.
        kv: Velocity-error gain to certify, 1/s, ``> 0``; ``None`` means compute the
            thresholds only.
        mu: Sliding-variable gain, 1/s, ``> 0``.
        ultimate_bound: Ultimate bound on the tracking error, rad/s, ``> 0``; ``None``
            exactly when ``alpha`` is given.
        alpha: Robust-term gain, s/sqrt(kg·m²), ``> 0``; ``None`` unless given.
        theorem: ``"living"``, ``"relaxed"``, ``"original"`` or ``"best"``.

    """

    inertia: str
    coriolis: str
    gravity: str
    kv: float | None
    mu: float
    ultimate_bound: float | None
    alpha: float | None
    theorem: str


@dataclass(frozen=True)
class Sampling:
    """How the uncertainty and region are sampled.

    Attributes:
        samples: Number of samples, ``>= 2``.
        seed: Random seed, ``>= 0``.
        method: ``"sobol"`` (scrambled Sobol' points) or ``"iid"``.

    """

    samples: int
    seed: int
    method: str


@dataclass(frozen=True)
class Proof:
    """How ``rctcert check --prove`` proves the M-family and velocity constants over q.

    Attributes:
        gap: Relative gap between the proven bound and a value attained at a real point at
            which a constant's search stops, in (0, 1).
        seconds: Wall-time budget of the whole proof (s), > 0; a search that runs out of it
            still proves its looser bound (status ``budget``).
        cells: Budget in evaluated q-cells, >= 1; None for none.

    """

    gap: float
    seconds: float
    cells: int | None


@dataclass(frozen=True)
class Spec:
    """A validated spec with provenance.

    Attributes:
        source: The spec file path as given, or ``"<flags>"`` / ``"<dict>"``.
        sha256: Hex SHA-256 of the spec file bytes (``""`` when built from a dict).
        base_dir: Directory that relative paths (the robot URDF) are resolved against.
        robot: The robot as written: a bundled name or a URDF path.
        lock_joints: Joint names held at their neutral value.
        strict_inertia: Refuse a URDF whose inertias break the triangle inequality, instead
            of certifying it with a warning.
        description: Free text.
        armature: Each drive's reflected rotor inertia (kg·m²; kg for a prismatic joint),
            one number for every joint or one per joint; added to M's diagonal.
        region: See :class:`Region`.
        trajectory: See :class:`Trajectory`.
        uncertainty: See :class:`Uncertainty`.
        controller: See :class:`Controller`.
        sampling: See :class:`Sampling`.
        proof: See :class:`Proof` (used with ``--prove`` only).
        sources: For every key path (``"robot"``, ``"region.q_min"``,
            ``"controller.kv"``, ...) where its value came from: ``"spec"``, ``"flag"`` or
            ``"default"``. Read-only.

    """

    source: str
    sha256: str
    base_dir: Path
    robot: str
    lock_joints: tuple[str, ...]
    description: str
    region: Region
    trajectory: Trajectory
    uncertainty: Uncertainty
    controller: Controller
    sampling: Sampling
    proof: Proof
    sources: Mapping[str, str] = field(repr=False)
    includes: tuple[tuple[str, str], ...] = ()
    """Included files as ``(path as written, hex SHA-256)``, in order (see ``include``)."""
    strict_inertia: bool = False
    armature: PerJoint = 0.0
    """Each drive's reflected rotor inertia as written (kg·m², kg for a prismatic joint)."""

    def robot_is_path(self) -> bool:
        """Return True when ``robot`` names a URDF file rather than a bundled robot."""
        return catalog.is_path(self.robot)

    def robot_path(self) -> Path:
        """Return the robot's URDF file (:func:`rctcert.robot.catalog.locate`)."""
        return catalog.locate(self.robot, self.base_dir)

    def to_dict(self) -> dict[str, Any]:
        """Return all values as a plain JSON-serialisable dict (tuples become lists).

        The key order is stable: the order of the dataclass fields, tables in the order
        of the spec format, then ``sources``.
        """
        out: dict[str, Any] = {
            "source": self.source,
            "sha256": self.sha256,
            "base_dir": str(self.base_dir),
            "robot": self.robot,
            "lock_joints": list(self.lock_joints),
            "strict_inertia": self.strict_inertia,
            "description": self.description,
            "armature": _plain(self.armature),
        }
        for table in TABLES:
            obj = getattr(self, table)
            out[table] = {f.name: _plain(getattr(obj, f.name)) for f in fields(obj)}
        out["sources"] = dict(self.sources)
        return out


def _plain(value: object) -> object:
    if isinstance(value, tuple):
        return [_plain(v) for v in value]
    return value
