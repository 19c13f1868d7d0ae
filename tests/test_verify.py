"""``verify`` re-checks a certificate; the cache returns an unchanged run's certificate.

Every tamper test edits one field of a real certificate (the planar arm, 256 samples,
checked from a copy of its spec in a temporary folder) and asserts that verify names
that field, or the numbers that follow from it, and exits 1.
"""

from __future__ import annotations

import copy
import json
import shutil
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from rctcert.certificate import SCHEMA, Certificate, cache, certificate_digest, seal
from rctcert.certificate.verify import verify, verify_data
from rctcert.errors import InputError


@pytest.fixture(scope="module")
def run(specs_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, Any]]:
    """(folder holding spec.toml, its certificate) for a copy of the planar spec."""
    from rctcert.check import check
    from rctcert.spec import load_spec

    folder = tmp_path_factory.mktemp("verify")
    spec = folder / "spec.toml"
    shutil.copy(specs_dir / "planar_2link.toml", spec)
    result = check(load_spec(spec, {"sampling.samples": 256}))
    return folder, json.loads(result.certificate.to_json())


def write(cert: dict[str, Any], folder: Path) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    return Certificate(cert).write(folder)


def wheres(report: Any) -> set[str]:
    return {m.where for m in report.mismatches}


def test_a_fresh_certificate_verifies(run: tuple[Path, dict[str, Any]], tmp_path: Path) -> None:
    _, cert = run
    report = verify(write(cert, tmp_path))
    assert report.ok and report.exit_code == 0, report.render()
    for where in ("robot.urdf_sha256", "spec.sha256", "thresholds.k_relax.value", "verdict",
                  "margin", "gating_theorem", "gains.ultimate_bound"):
        assert where in report.checked, where
    assert report.render().startswith("OK ")
    assert any("no digest" in n for n in report.notes)


def test_a_sealed_certificate_verifies_its_digest(run: tuple[Path, dict[str, Any]],
                                                  tmp_path: Path) -> None:
    _, cert = run
    sealed = seal(cert)
    assert list(sealed)[-1] == "digest" and sealed["digest"].startswith("sha256:")
    assert seal(sealed) == sealed  # sealing twice changes nothing
    report = verify(write(sealed, tmp_path))
    assert report.ok and "digest" in report.checked, report.render()


def test_a_hand_edited_bound_fails(run: tuple[Path, dict[str, Any]], tmp_path: Path) -> None:
    _, cert = run
    edited = copy.deepcopy(cert)
    edited["bounds"]["w_max"]["value"] *= 0.9
    report = verify(write(edited, tmp_path))
    assert report.exit_code == 1
    found = wheres(report)
    assert "bounds.w_max.value" in found  # against its own running worst case
    # The thresholds that use the sup of ‖w‖ (k_life and k_relax use the pointwise
    # products with ‖w‖, docs/pointwise-products.md, whose edit is caught below).
    for name in ("k_original", "k_life_printed"):
        assert f"thresholds.{name}.value" in found, report.render()
    assert "thresholds.k_cor2.value" not in found  # does not depend on ‖w‖
    text = report.render()
    assert "MISMATCH" in text and "thresholds.k_original.value: stored" in text


def test_a_hand_edited_product_fails(run: tuple[Path, dict[str, Any]], tmp_path: Path) -> None:
    _, cert = run
    edited = copy.deepcopy(cert)
    edited["bounds"]["relax_sqrtMc_w"]["value"] *= 0.9
    found = wheres(verify(write(edited, tmp_path)))
    assert {"bounds.relax_sqrtMc_w.value", "thresholds.k_relax.value"} <= found
    assert "thresholds.k_original.value" not in found  # product of sups
    raised = copy.deepcopy(cert)  # above the product of its factors' sups
    raised["bounds"]["life_sqrtM"]["value"] = 1.01 * (
        raised["bounds"]["kappa_life"]["value"] * raised["bounds"]["M_max"]["value"] ** 0.5)
    assert "bounds.life_sqrtM.value" in wheres(verify(write(raised, tmp_path)))


def test_a_consistently_edited_bound_is_caught_by_history_or_digest(
        run: tuple[Path, dict[str, Any]], tmp_path: Path) -> None:
    from rctcert.certificate.recompute import recompute_thresholds

    _, cert = run
    edited = seal(cert)
    assert edited["bounds"] is not cert["bounds"]  # a deep copy
    edited["bounds"]["sigma"]["value"] *= 1.5
    for name, t in recompute_thresholds(edited).items():  # a careful forger
        edited["thresholds"][name]["value"] = t.value
        edited["thresholds"][name]["terms"] = dict(t.terms)
    report = verify(write(edited, tmp_path))
    # σ sets the living choice's α (α = 1/(s̄√σ)); the gating k_relax's comes from σ_c.
    assert {"bounds.sigma.value", "digest", "gains.by_theorem.k_life.alpha",
            "thresholds.k_life.alpha"} <= wheres(report)


@pytest.mark.parametrize(("path", "value", "expected"), [
    (("thresholds", "k_relax", "value"), 1.0, {"thresholds.k_relax.value"}),
    (("verdict",), "fail", {"verdict"}),
    (("gating_theorem",), "k_original", {"gating_theorem"}),
    (("margin",), 99.0, {"margin"}),
    (("gains", "kv"), 1.0, {"gains.kv", "gains.kp", "verdict", "margin"}),
    (("gains", "mu"), 3.0, {"gains.mu", "thresholds.k_relax.value"}),
    (("robot", "dof"), 5, {"thresholds.k_original.value"}),
    (("schema",), "rctcert.certificate/0", {"schema"}),
])
def test_hand_edits_are_named(run: tuple[Path, dict[str, Any]], tmp_path: Path,
                              path: tuple[str, ...], value: Any, expected: set[str]) -> None:
    _, cert = run
    edited = copy.deepcopy(cert)
    target = edited
    for key in path[:-1]:
        target = target[key]
    target[path[-1]] = value
    report = verify(write(edited, tmp_path))
    assert report.exit_code == 1
    assert expected <= wheres(report), report.render()


def test_the_digest_covers_every_field_but_created(run: tuple[Path, dict[str, Any]]) -> None:
    _, cert = run
    sealed = seal(cert)
    later = {**sealed, "created": "2099-01-01T00:00:00Z"}
    assert certificate_digest(later) == sealed["digest"]
    reordered = dict(reversed(list(sealed.items())))
    assert certificate_digest(reordered) == sealed["digest"]
    renamed = copy.deepcopy(sealed)
    renamed["robot"]["name"] = "another arm"  # nothing recomputes a name
    report = verify_data(renamed, base_dir=Path.cwd())
    assert wheres(report) == {"digest"}, report.render()


def test_a_changed_spec_file_fails(run: tuple[Path, dict[str, Any]], tmp_path: Path) -> None:
    folder, cert = run
    spec = tmp_path / "spec.toml"
    shutil.copy(folder / "spec.toml", spec)
    moved = copy.deepcopy(cert)
    moved["spec"]["path"] = "spec.toml"  # relative: resolved against base_dir
    path = write(moved, tmp_path / "out")
    assert verify(path, base_dir=tmp_path).ok
    spec.write_text(spec.read_text() + "\n# edited\n")
    report = verify(path, base_dir=tmp_path)
    assert report.exit_code == 1 and wheres(report) == {"spec.sha256"}, report.render()
    assert "changed since the certificate was written" in report.render()


def test_a_missing_file_fails_and_says_so(run: tuple[Path, dict[str, Any]],
                                          tmp_path: Path) -> None:
    _, cert = run
    moved = copy.deepcopy(cert)
    moved["spec"]["path"] = "nowhere/spec.toml"
    report = verify(write(moved, tmp_path), base_dir=tmp_path)
    assert report.exit_code == 1
    (m,) = report.mismatches
    assert m.kind == "missing" and m.where == "spec.sha256"
    assert "spec file not found" in str(m) and str(tmp_path / "nowhere/spec.toml") in str(m)


def test_a_moved_bundled_urdf_is_found_again(run: tuple[Path, dict[str, Any]],
                                             tmp_path: Path) -> None:
    _, cert = run
    moved = copy.deepcopy(cert)
    moved["robot"]["urdf"] = "/no/such/site-packages/planar_2link.urdf"
    report = verify(write(moved, tmp_path))
    assert report.ok, report.render()
    assert any("hashed" in n for n in report.notes)


def test_unreadable_input_is_an_input_error(tmp_path: Path) -> None:
    bad = tmp_path / "certificate.json"
    bad.write_text("{not json")
    with pytest.raises(InputError, match="not JSON"):
        verify(bad)
    with pytest.raises(InputError, match="cannot read"):
        verify(tmp_path / "absent.json")
    bad.write_text("[1, 2]")
    with pytest.raises(InputError, match="not an rctcert certificate"):
        verify(bad)


# ------------------------------------------------------------------------------------------
# The cache
# ------------------------------------------------------------------------------------------


@pytest.fixture
def cache_root(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.delenv("RCTCERT_CERT_CACHE", raising=False)  # set by conftest for isolation
    monkeypatch.setenv("RCTCERT_CACHE", str(tmp_path))
    return tmp_path / "certificates"


def test_cache_key_depends_on_each_input_only() -> None:
    base = cache.cache_key("a" * 64, "b" * 64, {"controller.kv": 5.0}, "0.1.0")
    assert base == cache.cache_key("a" * 64, "b" * 64, {"controller.kv": 5.0, "robot": None},
                                   "0.1.0")  # a flag not given does not split the cache
    assert len(base) == 64 and int(base, 16) >= 0
    others = {
        cache.cache_key("c" * 64, "b" * 64, {"controller.kv": 5.0}, "0.1.0"),
        cache.cache_key("a" * 64, "c" * 64, {"controller.kv": 5.0}, "0.1.0"),
        cache.cache_key("a" * 64, "b" * 64, {"controller.kv": 6.0}, "0.1.0"),
        cache.cache_key("a" * 64, "b" * 64, {}, "0.1.0"),
        cache.cache_key("a" * 64, "b" * 64, {"controller.kv": 5.0}, "0.2.0"),
    }
    assert base not in others and len(others) == 5


def test_store_then_lookup(run: tuple[Path, dict[str, Any]], cache_root: Path) -> None:
    _, cert = run
    key = cache.cache_key(cert["robot"]["urdf_sha256"], cert["spec"]["sha256"], {}, "x")
    assert cache.lookup(key) is None
    path = cache.store(key, cert)
    assert path.parent == cache_root and path.name == f"{key}.json"
    assert cache.lookup(key) == json.loads(Certificate(cert).to_json())
    assert [p.name for p in cache_root.iterdir()] == [path.name]  # no temporary file left


def test_a_bad_entry_is_a_miss(cache_root: Path) -> None:
    key = cache.cache_key("a", "b")
    cache_root.mkdir(parents=True)
    (cache_root / f"{key}.json").write_text("{half a file")
    assert cache.lookup(key) is None
    (cache_root / f"{key}.json").write_text(json.dumps({"schema": "rctcert.certificate/0"}))
    assert cache.lookup(key) is None
    (cache_root / f"{key}.json").write_text(json.dumps({"schema": SCHEMA}))
    assert cache.lookup(key) == {"schema": SCHEMA}
    with pytest.raises(ValueError, match="not a cache key"):
        cache.lookup("../../etc/passwd")


def test_the_hit_path_imports_no_heavy_library() -> None:
    """A cache hit in CI must not pay for SciPy, CasADi or pinocchio (seconds to import)."""
    code = ("import sys, rctcert.certificate.cache, rctcert.certificate.verify, rctcert.report, "
            "rctcert.tune; "
            "print([m for m in ('scipy', 'casadi', 'pinocchio', 'rctcert.check') "
            "if m in sys.modules])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, timeout=60)
    assert out.stdout.strip() == "[]", out.stdout + out.stderr


def test_a_hit_costs_well_under_a_second(run: tuple[Path, dict[str, Any]],
                                         cache_root: Path) -> None:
    from rctcert.spec import load_spec

    folder, cert = run
    overrides = {"sampling.samples": 256, "controller.kv": None}
    key = cache.spec_cache_key(load_spec(folder / "spec.toml", overrides))
    cache.store(key, cert)
    t0 = time.perf_counter()
    spec = load_spec(folder / "spec.toml", overrides)
    hit = cache.lookup(cache.spec_cache_key(spec))
    elapsed = time.perf_counter() - t0
    assert hit is not None and hit["bounds"] == cert["bounds"]
    assert elapsed < 0.5, elapsed
    edited = folder / "edited.toml"
    edited.write_text((folder / "spec.toml").read_text() + "\n# edited\n")
    assert cache.spec_cache_key(load_spec(edited, overrides)) != key


def test_the_code_digest_covers_the_whole_package() -> None:
    """Every stage's source is hashed (the digest lives in a subpackage now)."""
    root = Path(cache.__file__).resolve().parents[1]
    files = {p.relative_to(root).as_posix() for p in cache.source_files()}
    for needed in ("bounds/engine.py", "theorems.py", "spec/schema.py", "checks/run.py",
                   "native/kernels.c", "report/templates/report.html.j2",
                   "robots/planar_2link.urdf"):
        assert needed in files, needed
