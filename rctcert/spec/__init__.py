"""The spec file: what to certify, validated once at load into frozen objects.

A spec is a TOML file naming the robot, the region of state space the certificate must
hold in, the desired trajectories, the uncertainty of the real robot relative to its URDF,
the controller's model and gains, and how to sample. :func:`load_spec` reads and validates
it completely; every later stage works with the frozen :class:`Spec` and never sees raw
TOML. Every value records where it came from (``"spec"``, ``"flag"``, ``"include"`` or
``"default"``) in :attr:`Spec.sources`, so that a report can say which numbers the user
actually chose.

Per-joint values (positions, velocity and acceleration bounds, friction) stay as written
(a scalar or a tuple) until the robot model is known; :func:`resolve_joint_values` then
broadcasts them, checks their length and fills in URDF defaults.

All errors are :class:`rctcert.errors.InputError` with ``source`` set to the spec file and
``where`` set to the key path, e.g. ``[region].q_min``.

The package, in the order a spec goes through it:

* :mod:`~rctcert.spec.load`: the entry points, a spec file or command-line values to a
  :class:`Spec`;
* :mod:`~rctcert.spec.read`: TOML files, and the gains files a spec ``include``s;
* :mod:`~rctcert.spec.parse`: the TOML mapping checked against the schema, defaults and
  flags applied, into the frozen :class:`Spec`;
* :mod:`~rctcert.spec.schema`: every key once: check, default, unit, example, doc;
* :mod:`~rctcert.spec.validators`: the checks of one value (type, range, the fix);
* :mod:`~rctcert.spec.messages`: how errors are worded (where, values shown as TOML);
* :mod:`~rctcert.spec.model`: the frozen objects (:class:`Spec` and its tables);
* :mod:`~rctcert.spec.joints`: per-joint values resolved against the robot, and the
  region rule ``q_min < q_max``;
* :mod:`~rctcert.spec.template`: the commented starter spec of ``rctcert init``, written
  from the schema.
"""

from rctcert.spec.joints import check_region, resolve_joint_values
from rctcert.spec.load import default_spec, load_spec
from rctcert.spec.model import (
    COUPLING_MODELS,
    DEFAULT_METHOD,
    DEFAULT_MU,
    DEFAULT_SAMPLES,
    DEFAULT_SEED,
    DEFAULT_ULTIMATE_BOUND,
    INERTIA_MODELS,
    OVERRIDABLE,
    SAMPLING_METHODS,
    TABLES,
    THEOREMS,
    Controller,
    PerJoint,
    Proof,
    Region,
    Sampling,
    Spec,
    Trajectory,
    Uncertainty,
)
from rctcert.spec.parse import parse_spec
from rctcert.spec.read import INCLUDABLE
from rctcert.spec.schema import ALL_KEYS
from rctcert.spec.template import init_spec_gaps, init_spec_text

__all__ = [
    "ALL_KEYS",
    "COUPLING_MODELS",
    "DEFAULT_METHOD",
    "DEFAULT_MU",
    "DEFAULT_SAMPLES",
    "DEFAULT_SEED",
    "DEFAULT_ULTIMATE_BOUND",
    "INCLUDABLE",
    "INERTIA_MODELS",
    "OVERRIDABLE",
    "SAMPLING_METHODS",
    "TABLES",
    "THEOREMS",
    "Controller",
    "PerJoint",
    "Proof",
    "Region",
    "Sampling",
    "Spec",
    "Trajectory",
    "Uncertainty",
    "check_region",
    "default_spec",
    "init_spec_gaps",
    "init_spec_text",
    "load_spec",
    "parse_spec",
    "resolve_joint_values",
]
