"""The unit test of theory.md: scale every mass by λ and the consistent thresholds stay.

Scaling every mass and inertia of the robot (and the payload, the friction and the
disturbance, which are forces) by λ scales M, C, g and τ by λ. The thresholds with
consistent units contain only κ's, μ and terms in 1/s built from ratios of those, so they
are invariant once α = 1/(s̄√σ) is rescaled by 1/√λ (the check does that itself, since the
spec gives the ultimate bound s̄). The as-printed k_life and k_1 add ‖ΔC‖ (kg·m²/s) to
terms in 1/s, so they change.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from rctcert.bounds.constants import CONSTANTS
from rctcert.check import Result, check
from rctcert.robot.catalog import bundled
from rctcert.spec import parse_spec

LAMBDA = 3.7
ULTIMATE_BOUND = 2.0
"""rad/s. Loose enough that κ_life·α√‖M‖‖w‖ (∝ 1/s̄) does not swamp the as-printed
κ_life·‖ΔC‖ term: at 0.2 rad/s it is ~10⁴ times larger and k_life_printed moves by only
3e-4 relative under the scaling (the exact change is checked either way)."""

TOL = {
    # The two runs evaluate the same 256 configurations; the scaled model differs only by
    # the rounding of λ·m (one ulp, ~1e-16) propagated through a few dozen operations, so
    # invariant quantities agree to ~1e-14. 1e-9 leaves a wide margin, while a unit
    # inconsistency changes a term by a factor λ^(±½) or λ (≥ 0.48 relative for λ = 3.7).
    "invariant": 1e-9,
    # The as-printed thresholds must visibly change: their ‖ΔC‖ term scales by λ.
    "printed_changes": 1e-3,
}

CONSISTENT = ("k_1", "k_life", "k_relax", "k_original", "k_cor2", "k_cor2_paper")
PRINTED = ("k_life_printed", "k_1_printed")

# Powers of λ by unit: inertia-like units scale as λ, their inverses as 1/λ, ratios and
# accelerations (‖w‖ = ‖M⁻¹ τ‖) not at all.
LAMBDA_POWER = {"kg·m²": 1, "1/(kg·m²)": -1, "kg·m²/s": 1, "1": 0, "rad/s²": 0}


def scaled_urdf(source: Path, target: Path, factor: float) -> Path:
    """A copy of ``source`` with every <mass> and <inertia> multiplied by ``factor``."""
    tree = ET.parse(source)
    masses = tree.getroot().iter("mass")
    inertias = tree.getroot().iter("inertia")
    count = 0
    for el in masses:
        el.set("value", repr(float(el.get("value")) * factor))
        count += 1
    for el in inertias:
        for key in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"):
            el.set(key, repr(float(el.get(key, "0")) * factor))
    assert count == 2
    tree.write(target)
    return target


def spec_for(robot: str, factor: float, base_dir: Path, controller: dict[str, str]):
    data = {
        "robot": robot,
        "region": {"q_min": [-1.0, -2.0], "q_max": [2.0, 2.4], "qdot_max": [1.0, 1.5]},
        "trajectory": {"qddot_max": [2.0, 2.0]},
        "uncertainty": {"mass_scale": 0.1, "payload_mass": [0.0, 0.5 * factor],
                        "payload_frame": "tool0", "viscous_friction": 0.1 * factor,
                        "coulomb_friction": [0.2 * factor, 0.3 * factor],
                        "disturbance": 0.5 * factor},
        "controller": {"mu": 1.5, "ultimate_bound": ULTIMATE_BOUND, **controller},
        "sampling": {"samples": 256},
    }
    return parse_spec(data, source="<dict>", base_dir=base_dir)


CONTROLLERS = {
    "nominal": {},
    "diagonal-no-coupling": {"inertia": "diagonal", "coriolis": "none", "gravity": "none"},
    "constant": {"inertia": "constant"},
}


@pytest.fixture(params=list(CONTROLLERS), scope="module")
def pair(request, tmp_path_factory) -> tuple[Result, Result]:
    tmp = tmp_path_factory.mktemp("units")
    urdf = scaled_urdf(bundled("planar_2link").urdf_path(), tmp / "heavy_2link.urdf", LAMBDA)
    controller = CONTROLLERS[request.param]
    original = check(spec_for("planar_2link", 1.0, tmp, controller))
    heavy = check(spec_for(str(urdf), LAMBDA, tmp, controller))
    return original, heavy


def test_consistent_thresholds_are_invariant(pair):
    original, heavy = pair
    for name in CONSISTENT:
        a, b = original.thresholds[name].value, heavy.thresholds[name].value
        assert b == pytest.approx(a, rel=TOL["invariant"]), name


def test_printed_thresholds_are_not(pair):
    original, heavy = pair
    b0 = original.certificate.data["bounds"]  # the values the thresholds use (refined)
    # Only the κ_life·‖ΔC‖ term moves, and by exactly the factor λ.
    moved = b0["kappa_life"]["value"] * b0["dC_max"]["value"] * (LAMBDA - 1)
    for name in PRINTED:
        a, b = original.thresholds[name].value, heavy.thresholds[name].value
        assert abs(b - a) > TOL["printed_changes"] * abs(a), name
        assert b - a == pytest.approx(moved, abs=TOL["invariant"] * abs(b)), name


def test_bounds_scale_with_their_unit(pair):
    original, heavy = pair
    assert {c.unit for c in CONSTANTS} <= set(LAMBDA_POWER)
    for c in CONSTANTS:
        factor = LAMBDA ** LAMBDA_POWER[c.unit]
        a, b = original.bounds[c.name].value, heavy.bounds[c.name].value
        assert b == pytest.approx(factor * a, rel=TOL["invariant"], abs=1e-300), c.name


def test_alpha_is_rescaled_by_one_over_root_lambda(pair):
    original, heavy = pair
    a = original.certificate.data["gains"]["alpha"]
    b = heavy.certificate.data["gains"]["alpha"]
    assert b == pytest.approx(a / math.sqrt(LAMBDA), rel=TOL["invariant"])
