"""The drives' rotor inertias (``armature``): one constant diagonal term of M, everywhere.

The references are independent of the term's implementation in rctcert: pinocchio's own
CRBA and ABA with ``model.armature`` set, and the exact shift of a spectrum by a multiple
of the identity (``λ(A + aI) = λ(A) + a``), which turns the sampled and the proven σ and
‖M‖ of a robot without armature into those of the robot with it.
"""

from __future__ import annotations

import functools
import tempfile
from pathlib import Path

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest
from prove_support import planar_truth

from rctcert.bounds.engine import BoundEngine
from rctcert.checks.models import draw_realisation, real_model, scaled_terms
from rctcert.dynamics.symbolic import ARMATURE, Basis
from rctcert.problem import resolve
from rctcert.prove.artefact import recheck
from rctcert.prove.constants import prove_constants
from rctcert.prove.proofset import ProofStatus
from rctcert.prove.targets import Models
from rctcert.spec import load_spec

ROOT = Path(__file__).resolve().parent.parent
ARM = 0.05
"""kg·m²: the planar arm's armature in these tests (its σ is about 0.05 kg·m² without)."""
GAP = 0.05


def spec_with(tmp: Path, name: str, armature: str) -> Path:
    """``specs/NAME.toml`` with ``armature = ARMATURE`` written under its robot line."""
    text = (ROOT / "specs" / f"{name}.toml").read_text()
    head, rest = text.split("\nrobot = ", 1)
    line, tail = rest.split("\n", 1)
    out = tmp / f"{name}_armature.toml"
    out.write_text(f"{head}\nrobot = {line}\narmature = {armature}\n{tail}")
    return out


@functools.cache
def planar(armature: str | None):
    """The planar arm's problem, with the spec's armature written as ``armature``."""
    if armature is None:
        return resolve(load_spec(ROOT / "specs" / "planar_2link.toml"))
    return resolve(load_spec(spec_with(Path(tempfile.mkdtemp()), "planar_2link", armature)))


def test_a_number_is_every_joint_s_and_a_list_is_one_per_joint(tmp_path) -> None:
    one = resolve(load_spec(spec_with(tmp_path, "planar_2link", "0.05")))
    assert np.array_equal(one.robot.model.armature, [0.05, 0.05])
    each = resolve(load_spec(spec_with(tmp_path, "planar_2link", "[0.05, 0.02]")))
    assert np.array_equal(each.robot.model.armature, [0.05, 0.02])
    assert each.resolved()["armature"] == {"value": [0.05, 0.02], "source": "spec"}
    none = planar(None)
    assert not np.any(none.robot.model.armature)
    assert none.resolved()["armature"]["source"] == "default"


def test_every_model_of_m_adds_the_armature_as_pinocchio_does(tmp_path) -> None:
    """The mirror (bodies, bilinear forms) and the proof's CRBA against pinocchio's CRBA."""
    p = resolve(load_spec(spec_with(tmp_path, "ur5", "[0.3, 0.3, 0.2, 0.1, 0.1, 0.05]")))
    r = p.robot
    basis = Basis(r.model, r.payload_joint, r.payload_placement)
    assert basis.body_names[-1] == ARMATURE
    assert len(basis.body_names) == len(basis.body_joints) + 1 == scaled_terms(r.model)
    rng = np.random.default_rng(0)
    qs = rng.uniform(p.q_min, p.q_max, (16, r.dof))
    truth = np.stack([r.mass_matrix(q) for q in qs])
    terms = basis.bodies(qs)
    # The mirror snaps the URDF's round-off in rotations (1e-10), so it and pinocchio agree
    # to 1e-11 on ur5 with or without armature; the armature's own term is exact (below).
    np.testing.assert_allclose(terms.M.sum(axis=1), truth, rtol=0, atol=1e-9)
    assert np.array_equal(terms.M[:, -1], np.broadcast_to(np.diag(r.model.armature), truth.shape))
    assert not np.any(terms.dM[:, -1]) and not np.any(terms.g[:, -1])
    x, y = rng.normal(size=r.dof), rng.normal(size=r.dof)
    forms = np.array(basis.forms_function(qs[0], x, y)).ravel()
    assert forms[-1] == pytest.approx(x @ np.diag(r.model.armature) @ y, rel=1e-12)
    assert forms.sum() == pytest.approx(x @ terms.M[0].sum(axis=0) @ y, rel=1e-12)
    models = Models(p)
    nominal = ca.Function("m", [models.q], [models.nominal])
    bodies = [ca.Function("m", [models.q], [e]) for _, e in models.bodies()]
    for q, t in zip(qs, truth, strict=True):
        np.testing.assert_allclose(np.array(nominal(q)), t, rtol=0, atol=1e-9)
        np.testing.assert_allclose(sum(np.array(f(q)) for f in bodies), t, rtol=0, atol=1e-9)
    # The payload's unit term carries no armature (a 1 kg point mass alone): the proof's
    # against the mirror's J_vᵀ J_v.
    unit = ca.Function("m", [models.q], [models.payload_unit()])
    np.testing.assert_allclose(np.array(unit(qs[0])), basis.payload(qs[:1], np.zeros(3)).M[0, 0],
                               rtol=0, atol=1e-9)


def test_a_realisation_scales_the_armature_with_its_last_factor(tmp_path) -> None:
    """pinocchio's M and ABA of a drawn robot against the mirror's terms at its scales."""
    p = resolve(load_spec(spec_with(tmp_path, "ur5", "0.2")))
    r = p.robot
    basis = Basis(r.model, r.payload_joint, r.payload_placement)
    real = draw_realisation(p, np.random.default_rng(3), "interior")
    real = type(real)(real.scales, 0.0, real.payload_offset, real.viscous, real.coulomb,
                      real.kind)  # no payload: the terms below are the bodies' alone
    assert len(real.scales) == len(basis.body_names)
    model = real_model(p, real)
    assert np.allclose(model.armature, 0.2 * real.scales[-1])
    q = np.random.default_rng(4).uniform(p.q_min, p.q_max)
    m = np.einsum("k,kij->ij", real.scales, basis.bodies(q[None]).M[0])
    data = model.createData()
    got = pin.crba(model, data, q)
    np.testing.assert_allclose(np.triu(got) + np.triu(got, 1).T, m, rtol=0, atol=1e-9)
    tau = np.linspace(-1.0, 1.0, r.dof)
    acc = pin.aba(model, model.createData(), q, np.zeros(r.dof), tau)
    grav = pin.computeGeneralizedGravity(model, model.createData(), q)
    np.testing.assert_allclose(m @ acc + grav, tau, rtol=0, atol=1e-9)


def test_sampled_constants_shift_by_the_armature_exactly() -> None:
    """A uniform armature a shifts every M's spectrum by its scale times a (planar arm).

    σ = λ_min((1 − x)(M + aI)) = σ₀ + (1 − x)a per configuration, ‖M‖ at the all-upper
    vertex by (1 + x)a, ‖M_c‖ and σ_c by a; ΔC, C_c and Ṁ_c do not see a constant term.
    """
    p0, p1 = planar(None), planar(str(ARM))
    x = p0.spec.uncertainty.mass_scale
    qs = np.random.default_rng(5).uniform(p0.q_min, p0.q_max, (256, 2))
    values = []
    for p in (p0, p1):
        r = p.robot
        engine = BoundEngine(p, Basis(r.model, r.payload_joint, r.payload_placement))
        values.append(engine.evaluate(qs).values)
    v0, v1 = values
    shift = {"sigma": (1 - x) * ARM, "M_max": (1 + x) * ARM, "sigma_c": ARM, "Mc_max": ARM}
    for key, d in shift.items():
        np.testing.assert_allclose(v1[key], v0[key] + d, rtol=1e-12, atol=1e-12, err_msg=key)
    for key in ("dC_max", "Cc_max", "Mcdot_max"):
        np.testing.assert_allclose(v1[key], v0[key], rtol=1e-12, err_msg=key)


def test_the_proof_with_armature_is_on_the_safe_side_of_the_closed_form() -> None:
    """planar_2link with a = 0.05: the proven M family against the closed form shifted by a,
    within the gap; its artefact re-checks, and not for another armature."""
    p = planar(str(ARM))
    ps = prove_constants(p, gap=GAP, workers=1)
    every = planar_truth(p, ARM)
    truth = {k: every[k] for k in ("M_max", "sigma", "Mc_max", "sigma_c")}
    for name, t in truth.items():
        c = ps.constants[name]
        assert c.status == ProofStatus.PROVEN, name
        if c.kind == "sup":
            assert t <= c.bound <= t * (1 + 1.01 * GAP), (name, c.bound, t)
        else:
            assert t * (1 - 1.01 * GAP) <= c.bound <= t, (name, c.bound, t)
    assert recheck(ps, p) == []
    other = planar("0.06")
    assert any("armature" in m for m in recheck(ps, other))


def test_the_certificate_states_the_armature(tmp_path) -> None:
    from rctcert.certificate.statements import assumptions
    with_arm = " ".join(assumptions(planar("[0.05, 0.02]")))
    assert "armature = [0.05, 0.02] kg·m²" in with_arm and "±0.1" in with_arm
    assert "armature" not in " ".join(assumptions(planar(None)))


def test_the_structural_floor_is_below_lambda_min_everywhere(tmp_path) -> None:
    """pinocchio's λ_min(M) at 10⁴ configurations of ur5 with armature against the floor."""
    from rctcert.prove.model import structural_floor
    p = resolve(load_spec(spec_with(tmp_path, "ur5", "[0.3, 0.3, 0.2, 0.1, 0.1, 0.05]")))
    floor = structural_floor(p.robot.model)
    assert 0.05 * (1 - 1e-4) < floor < 0.05  # the smallest armature, less the allowances
    qs = np.random.default_rng(6).uniform(p.q_min, p.q_max, (10_000, p.robot.dof))
    data = p.robot.model.createData()
    low = min(np.linalg.eigvalsh(pin.crba(p.robot.model, data, q), UPLO="U")[0] for q in qs)
    assert low >= floor
    assert structural_floor(planar(None).robot.model) == -np.inf  # no armature: no floor
    assert structural_floor(planar("[0.05, 0.0]").robot.model) == -np.inf


def test_the_floor_accounts_for_a_negative_inertia() -> None:
    """A body whose inertia is negative (the reader accepts a trace's 1e-9 of it) lowers
    the floor by at least what it takes from λ_min: here min armature is not a floor."""
    from rctcert.prove.model import structural_floor
    model = pin.Model(planar(str(ARM)).robot.model)
    for j in range(1, model.njoints):
        model.inertias[j] = pin.Inertia.Zero()
    negative = pin.Inertia.Zero()
    negative.inertia = np.diag([0.0, -0.01, 0.0])  # pinocchio's constructor refuses it
    model.inertias[2] = negative
    qs = np.random.default_rng(7).uniform(-np.pi, np.pi, (2000, 2))
    data = model.createData()
    low = min(np.linalg.eigvalsh(pin.crba(model, data, q), UPLO="U")[0] for q in qs)
    assert low < ARM - 0.01  # the rigid part is negative: a floor of ARM would be wrong
    assert structural_floor(model) <= low


def test_sigma_s_cells_are_raised_to_the_floor() -> None:
    """Every λ_min search of a robot with armature carries the floor, and a cell as wide
    as the whole region, which certifies nothing by itself, is bounded by it."""
    from rctcert.prove.families import build_family
    from rctcert.prove.proofset import plan
    p = planar(str(ARM))
    models = Models(p)
    searches = plan(models)
    floors = {k: s.specs[0].floor for k, s in searches.items() if k.endswith("_min")}
    assert floors and all(f == models.floor > 0.999 * ARM for f in floors.values()), floors
    fam = build_family(searches["nominal_min"].specs)
    wide = fam(np.zeros((1, len(fam.active))), np.full((1, len(fam.active)), 50.0))
    assert wide.lam_min[0] == models.floor
    unfloored = build_family(plan(Models(planar(None)))["nominal_min"].specs)
    assert unfloored(np.zeros((1, 1)), np.full((1, 1), 50.0)).lam_min[0] < 0
