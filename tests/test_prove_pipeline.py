"""``check --prove`` end to end: certificate fields, thresholds from proven bounds, verify --proof.

The proof engine's own soundness (closed form, containment, tampered artefacts) is tested in
``tests/test_prove_constants.py``; here the pipeline around it: that the verdict uses the
proven bounds, that the certificate says what is proven and what is not, that the artefact
written beside it is the one it hashes, and that ``verify --proof`` catches a changed leaf,
a missing artefact and an edited bound.
"""

from __future__ import annotations

import functools
import json
import shutil
import warnings
from pathlib import Path

import numpy as np
import pytest
from prove_support import rewrite_proof
from typer.testing import CliRunner

from rctcert import certify
from rctcert.certificate.verify import verify
from rctcert.cli import app
from rctcert.options import CheckOptions, Resources
from rctcert.prove.proofset import ProofSet
from rctcert.report import render_html
from rctcert.spec import load_spec

SPEC = Path(__file__).resolve().parents[1] / "specs" / "planar_2link.toml"
QUICK = CheckOptions(sdp=False, riccati=False, scenarios=0, refine=False, prove=True)
M_FAMILY = ("M_max", "sigma", "Minv_max", "Mc_max", "sigma_c", "Mcinv_max", "kappa_life",
            "kappa_relax", "Cc_max", "Mcdot_max", "dC_max", "w_max")
"""Every constant proven on planar_2link (the M family, the velocity constants and ‖w‖)."""


@functools.cache
def proven_run(workers: int = 1):
    """planar_2link with 256 samples, the M-family proven (one local process)."""
    spec = load_spec(SPEC, {"sampling.samples": 256})
    return certify(spec, options=QUICK, resources=Resources(workers=workers), use_cache=False)


def written(tmp_path: Path) -> Path:
    folder = tmp_path / "run"
    proven_run().write(folder)
    return folder / "certificate.json"


def test_the_verdict_rests_on_the_proven_bounds() -> None:
    cert = proven_run().certificate.data
    assert cert["run"]["prove"] is True
    assert cert["basis"]["proof"]["proven"] == list(M_FAMILY)
    assert cert["basis"]["proof"]["sampled"] == []  # w_max too (tests/test_prove_w.py)
    for name in M_FAMILY:
        b = cert["bounds"][name]
        p = b["proof"]
        assert b["value"] == p["bound"], name
        assert p["status"] in ("proven", "budget")
        # A proven sup is at least every sampled value, a proven inf at most (no allowance:
        # the proof is rounded outward already).
        if b["kind"] == "sup":
            assert p["bound"] >= b["sampled"] and p["bound"] >= p["attained"], name
        else:
            assert p["bound"] <= b["sampled"] and p["bound"] <= p["attained"], name
        assert "fp_allowance" not in b
        assert b["over_q"].startswith("proven over the whole region")
    assert "the smaller of two forms" in cert["basis"]["proof"]["statement"]
    assert "w_max" not in cert["basis"]["proof"]["statement"].split("Not proven:")[1]
    assert "proven over q (basis.proof), none sampled" in cert["summary"]
    assert any("proven over q" in a for a in cert["basis"]["assumptions"])


def test_thresholds_follow_from_the_proven_values_and_verify_holds(tmp_path: Path) -> None:
    path = written(tmp_path)
    rep = verify(path, proof=True)
    assert rep.ok, rep.render()
    assert any("leaves re-evaluated" in c for c in rep.checked)
    assert "proof.sha256" in rep.checked


def test_the_artefact_is_the_one_the_certificate_hashes(tmp_path: Path) -> None:
    path = written(tmp_path)
    cert = json.loads(path.read_text())
    artefact = ProofSet.read(path.parent / cert["proof"]["artifact"],
                             sha256=cert["proof"]["sha256"])
    for name in M_FAMILY:
        assert artefact.constants[name].bound == cert["bounds"][name]["value"]


def test_verify_proof_fails_on_a_tampered_leaf(tmp_path: Path) -> None:
    path = written(tmp_path)
    npz = path.parent / "proof.npz"
    with np.load(npz, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    key = next(k for k in arrays if k.endswith(".leaf_bound"))
    arrays[key] = arrays[key].copy()
    arrays[key][0] *= 0.5  # a leaf claims a tighter bound than it proves
    np.savez_compressed(npz, **arrays)
    rep = verify(path, proof=True)
    assert not rep.ok
    assert any(m.where == "proof.sha256" for m in rep.mismatches), rep.render()
    # Re-hashed consistently (artefact and certificate): the leaves themselves are re-checked.
    rewrite_proof(path, npz, arrays)
    rep = verify(path, proof=True)
    wheres = [m.where for m in rep.mismatches]
    assert "digest" in wheres and "proof.artifact" in wheres, rep.render()
    assert "proof.sha256" not in wheres


def test_verify_proof_fails_without_the_artefact_and_on_an_edited_bound(tmp_path: Path) -> None:
    path = written(tmp_path)
    other = tmp_path / "copy"
    shutil.copytree(path.parent, other)
    (other / "proof.npz").unlink()
    rep = verify(other / "certificate.json", proof=True)
    assert [m.where for m in rep.mismatches] == ["proof.artifact"]
    assert rep.mismatches[0].kind == "missing"
    cert = json.loads(path.read_text())
    cert["bounds"]["M_max"]["value"] *= 0.9
    cert["bounds"]["M_max"]["proof"]["bound"] *= 0.9
    path.write_text(json.dumps(cert))
    rep = verify(path, proof=True)
    wheres = {m.where for m in rep.mismatches}
    assert {"bounds.M_max.proof.bound", "bounds.M_max.value"} <= wheres, rep.render()


def test_verify_proof_on_a_certificate_without_a_proof(tmp_path: Path) -> None:
    run = certify(load_spec(SPEC, {"sampling.samples": 64}), use_cache=False,
                  options=CheckOptions(sdp=False, riccati=False, scenarios=0, refine=False))
    path = run.write(tmp_path)
    assert not (tmp_path / "proof.npz").exists()
    assert verify(path).ok
    rep = verify(path, proof=True)
    assert [(m.where, m.kind) for m in rep.mismatches] == [("proof", "missing")]


def test_the_command_line_writes_and_verifies_the_proof(tmp_path: Path,
                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(Path(__file__).resolve().parents[1])
    runner = CliRunner()
    out = tmp_path / "cli"
    res = runner.invoke(app, ["check", str(SPEC), "--samples", "128", "--prove",
                              "--proof-seconds", "60", "--workers", "1", "--no-sdp",
                              "--no-riccati", "--scenarios", "0", "--no-refine", "-q",
                              "--out", str(out)])
    assert res.exit_code == 0, res.output
    cert = json.loads((out / "certificate.json").read_text())
    assert "--prove" in cert["command"] and cert["proof"]["seconds_budget"] == 60.0
    assert cert["spec"]["resolved"]["sampling.samples"]["source"] == "flag"
    res = runner.invoke(app, ["verify", str(out / "certificate.json"), "--proof"])
    assert res.exit_code == 0, res.output


def test_a_proof_run_is_not_served_from_the_cache(tmp_path: Path,
                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("RCTCERT_CERT_CACHE", str(tmp_path / "cache"))
    spec = load_spec(SPEC, {"sampling.samples": 64})
    first = certify(spec, options=QUICK)
    second = certify(spec, options=QUICK)
    assert not first.cached and not second.cached
    assert second.result is not None and second.result.proofs is not None


def test_dask_scheduler_gives_the_local_proof() -> None:
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, processes=False, dashboard_address=None) as lc:
        on_cluster = certify(load_spec(SPEC, {"sampling.samples": 256}), options=QUICK,
                             resources=Resources(scheduler=lc.scheduler_address),
                             use_cache=False)
    local = proven_run().certificate.data
    remote = on_cluster.certificate.data
    assert remote["proof"]["evaluated_on"] != local["proof"]["evaluated_on"]
    for name in M_FAMILY:
        assert remote["bounds"][name]["proof"]["bound"] == local["bounds"][name]["proof"]["bound"]
    assert remote["thresholds"]["k_relax"]["value"] == local["thresholds"]["k_relax"]["value"]


def test_an_unreachable_scheduler_is_bad_input(tmp_path: Path,
                                               monkeypatch: pytest.MonkeyPatch) -> None:
    import rctcert.prove.parallel as parallel

    monkeypatch.setattr(parallel, "CONNECT_SECONDS", 1)
    res = CliRunner().invoke(app, ["check", str(SPEC), "--samples", "64", "--prove",
                                   "--scheduler", "tcp://127.0.0.1:9", "--no-sdp",
                                   "--no-riccati", "--scenarios", "0", "--no-refine", "-q",
                                   "--out", str(tmp_path)])
    assert res.exit_code == 2, res.output
    assert "cannot reach the Dask scheduler at 'tcp://127.0.0.1:9'" in res.output
    assert "Traceback" not in res.output


def test_a_proof_without_a_positive_sigma_proves_no_gain(tmp_path: Path) -> None:
    """ur5 on a 2 000-cell budget: σ is not bounded away from 0, so every threshold is inf."""
    ur5 = SPEC.parent / "ur5.toml"
    spec_file = tmp_path / "ur5_budget.toml"
    spec_file.write_text(ur5.read_text() + "\n[proof]\nseconds = 600.0\ncells = 2000\n")
    spec = load_spec(spec_file, {"sampling.samples": 128, "controller.kv": 1e5})
    run = certify(spec, options=QUICK, resources=Resources(workers=1), use_cache=False)
    cert = run.certificate.data
    sigma = cert["bounds"]["sigma"]["proof"]
    assert sigma["status"] == "budget" and sigma["bound"] <= 0
    assert cert["bounds"]["Minv_max"]["value"] == float("inf")
    w = cert["bounds"]["w_max"]["proof"]  # the norm inequality divides by σ on every cell
    assert w["status"] == "budget" and w["bound"] is None
    assert all(cert["thresholds"][k]["value"] == float("inf")
               for k in ("k_life", "k_relax", "k_original"))
    assert cert["verdict"] == "fail" and run.exit_code == 1
    assert "no finite k_v is proven sufficient" in cert["summary"]
    path = run.write(tmp_path / "out")
    rep = verify(path, proof=True)
    assert rep.ok, rep.render()
    with warnings.catch_warnings():  # no NaN arithmetic on the way to the report
        warnings.simplefilter("error", RuntimeWarning)
        html = render_html(json.loads(path.read_text()))
    assert "no finite ultimate bound" in html


def test_a_sample_beyond_a_proven_bound_refutes_it() -> None:
    from rctcert.rounding import PROOF_TOLERANCE, refuted

    assert refuted(1.0, 1.0 + 10 * PROOF_TOLERANCE, sup=True)
    assert not refuted(1.0, 1.0 + 0.5 * PROOF_TOLERANCE, sup=True)  # the models' rounding
    assert refuted(0.5, 0.4, sup=False) and not refuted(0.4, 0.5, sup=False)
    assert not refuted(float("inf"), 1e300, sup=True)
    assert not refuted(float("-inf"), 1e-3, sup=False)


def test_refutation_compares_with_values_the_constants_take(specs_dir) -> None:
    """A sound per-configuration value (‖w‖'s split, a triangle bound) is not a value the
    constant takes: a proof of another sound form may lie below it. The check then uses
    the value at a real vertex (``attained``), or nothing (‖w‖)."""
    from rctcert.bounds.engine import BoundEngine
    from rctcert.check import _attained
    from rctcert.dynamics.symbolic import Basis
    from rctcert.problem import resolve
    from rctcert.samples import sample_region
    from rctcert.spec import load_spec
    from rctcert.status import Method

    p = resolve(load_spec(specs_dir / "ur5.toml"))
    r = p.robot
    engine = BoundEngine(p, Basis(r.model, r.payload_joint, r.payload_placement))
    qs = sample_region(p.q_min, p.q_max, 16, seed=1)
    bounds = engine.run(qs, workers=1)
    computed = {k: b.value for k, b in bounds.items()}
    seen = _attained(bounds, computed)
    assert bounds["w_max"].method == Method.SOUND and "w_max" not in seen
    assert bounds["dC_max"].method == Method.SOUND
    assert seen["dC_max"] == bounds["dC_max"].attained <= bounds["dC_max"].value
    assert seen["M_max"] == computed["M_max"] and seen["sigma"] == computed["sigma"]


def test_verify_refutes_only_with_values_the_constants_take() -> None:
    """verify's refutation test is check's: where the engine's method is sound its sampled
    and refined values are upper bounds, and a proof of a tighter sound form (‖w‖ per block
    on a tree) may lie below them; the value at a real vertex (``attained``) must not."""
    from rctcert.certificate.findings import VerifyReport
    from rctcert.certificate.verify_numbers import _check_sampled

    def found(entry: dict) -> list[str]:
        rep = VerifyReport("<dict>")
        _check_sampled("w_max", entry, rep)
        return [m.where for m in rep.mismatches]

    sound = {"kind": "sup", "method": "sound", "sampled": 84.0, "refined": 88.0,
             "value": 71.0, "proof": {"bound": 71.0}}
    assert found(sound) == []  # below the sampled upper bounds: no contradiction
    assert found({**sound, "attained": 70.0}) == []
    assert found({**sound, "attained": 75.0}) == ["bounds.w_max.proof.bound"]
    exact = {**sound, "method": "vertex"}  # there the sampled value is attained: refuted
    assert found(exact) == ["bounds.w_max.proof.bound"]
