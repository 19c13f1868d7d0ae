"""Tests of the ``rctcert`` command line: exit codes, the certificate, flags, init, robots."""

from __future__ import annotations

import hashlib
import json
import math
import shutil
import subprocess
import sys
import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from cli_output import explain
from typer.testing import CliRunner, Result

import rctcert
from rctcert.cli import app

SAMPLES = "128"

REQUIRED_BOUNDS = ("M_max", "sigma", "Mc_max", "sigma_c", "Minv_max", "Mcinv_max", "Cc_max",
                   "dC_max", "w_max", "Mcdot_max", "kappa_life", "kappa_relax")
REQUIRED_THRESHOLDS = ("k_life", "k_life_printed", "k_relax", "k_original", "k_1", "k_cor2")
SOURCES = {"spec", "flag", "default", "urdf", "region.qdot_max"}

# A spec for the bundled planar arm without a gain (and, in NO_ROBOT, without a robot).
NO_ROBOT = """\
[region]
qdot_max = [1.0, 1.5]

[trajectory]
qddot_max = 2.0

[uncertainty]
mass_scale = 0.1
payload_mass = [0.0, 0.5]

[sampling]
samples = 64
"""
NO_KV = 'robot = "planar_2link"\n' + NO_ROBOT


def run_check(cli: Callable[..., Result], *args: str | Path, out: Path,
              expect: int = 0) -> dict[str, Any]:
    """``rctcert check ARGS --out OUT``; assert the exit code; return the certificate."""
    result = cli("check", *args, "--out", out)
    assert result.exit_code == expect, explain(result)
    path = out / "certificate.json"
    assert path.is_file(), explain(result)
    return json.loads(path.read_text(encoding="utf-8"))


def is_number(x: object) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


@pytest.fixture(scope="module")
def planar(tmp_path_factory: pytest.TempPathFactory, specs_dir: Path
           ) -> tuple[Result, dict[str, Any], Path]:
    """One full run of the shipped planar spec (with the table, not quiet)."""
    out = tmp_path_factory.mktemp("planar")
    result = CliRunner().invoke(app, ["check", str(specs_dir / "planar_2link.toml"),
                                      "--samples", SAMPLES, "--out", str(out)])
    path = out / "certificate.json"
    cert = json.loads(path.read_text(encoding="utf-8")) if path.is_file() else {}
    return result, cert, out


# --------------------------------------------------------------------------------------
# check SPEC: the certificate
# --------------------------------------------------------------------------------------


def test_check_planar_passes_and_renders(planar: tuple[Result, dict, Path]) -> None:
    result, cert, out = planar
    assert result.exit_code == 0, explain(result)
    assert (out / "certificate.json").is_file()
    assert "PASS" in result.output, result.output
    assert "certificate:" in result.output and "certificate.json" in result.output, \
        result.output
    assert "Traceback" not in result.output


def test_certificate_has_every_required_key(planar: tuple[Result, dict, Path],
                                            specs_dir: Path, repo_root: Path) -> None:
    result, cert, _ = planar
    assert result.exit_code == 0, explain(result)
    for key in ("schema", "created", "verdict", "gating_theorem", "margin", "robot", "spec",
                "sampling", "bounds", "thresholds", "gains", "versions"):
        assert key in cert, key
    assert cert["schema"] == "rctcert.certificate/2"
    assert cert["verdict"] == "pass"
    assert cert["gating_theorem"] in cert["thresholds"]
    assert is_number(cert["margin"]) and cert["margin"] > 1

    robot = cert["robot"]
    assert robot["name"] == "planar_2link"
    urdf = repo_root / "rctcert" / "robots" / "planar_2link.urdf"
    assert robot["urdf_sha256"] == hashlib.sha256(urdf.read_bytes()).hexdigest()
    assert robot["dof"] == 2
    assert robot["joints"] == ["shoulder", "elbow"]

    spec = cert["spec"]
    spec_bytes = (specs_dir / "planar_2link.toml").read_bytes()
    assert spec["sha256"] == hashlib.sha256(spec_bytes).hexdigest()
    resolved = spec["resolved"]
    for key in ("robot", "region.q_min", "region.q_max", "region.qdot_max",
                "trajectory.qddot_max", "uncertainty.mass_scale", "controller.kv",
                "controller.mu", "sampling.samples", "sampling.seed"):
        assert key in resolved, key
    for key, entry in resolved.items():
        assert set(entry) >= {"value", "source"}, (key, entry)
        assert entry["source"] in SOURCES, (key, entry)
    assert resolved["controller.kv"] == {"value": 30000.0, "source": "spec"}
    assert resolved["sampling.samples"] == {"value": int(SAMPLES), "source": "flag"}
    assert resolved["region.qdot_max"] == {"value": [1.0, 1.5], "source": "spec"}
    assert resolved["region.q_min"]["source"] == "urdf"

    sampling = cert["sampling"]
    assert sampling["samples"] == int(SAMPLES)
    assert sampling["seed"] == 0
    assert isinstance(sampling["method"], str) and sampling["method"]

    for name in REQUIRED_BOUNDS:
        b = cert["bounds"][name]
        assert is_number(b["value"]), (name, b["value"])
        assert isinstance(b["method"], str) and b["method"], name
        q = b["at"]["q"]
        assert set(q) == {"shoulder", "elbow"}, (name, q)
        assert all(is_number(v) for v in q.values()), (name, q)
    assert cert["bounds"]["sigma"]["value"] > 0

    for name in REQUIRED_THRESHOLDS:
        t = cert["thresholds"][name]
        assert is_number(t["value"]) and t["value"] > 0, (name, t["value"])
        assert t["terms"], name
        assert math.fsum(t["terms"].values()) == pytest.approx(t["value"], rel=1e-12), name

    gains = cert["gains"]
    for key in ("kv", "mu", "alpha", "ultimate_bound"):
        assert key in gains, key
    assert gains["kv"] == 30000.0 and gains["mu"] == 2.0 and gains["ultimate_bound"] == 0.2
    assert is_number(gains["alpha"]) and gains["alpha"] > 0
    # α is the gating theorem's: 1/(s̄√σ) for the living choice, 1/(s̄√σ_c) otherwise.
    sigma_key = "sigma" if cert["gating_theorem"] == "k_life" else "sigma_c"
    assert gains["alpha"] == pytest.approx(
        1 / (0.2 * math.sqrt(cert["bounds"][sigma_key]["value"])), rel=1e-12)
    assert cert["thresholds"][cert["gating_theorem"]]["alpha"] == gains["alpha"]
    for key, sigma_key in (("k_life", "sigma"), ("k_relax", "sigma_c"),
                           ("k_original", "sigma_c")):
        by = gains["by_theorem"][key]
        assert by["ultimate_bound"] == pytest.approx(0.2, rel=1e-12)
        assert by["alpha"] == cert["thresholds"][key]["alpha"] == pytest.approx(
            1 / (0.2 * math.sqrt(cert["bounds"][sigma_key]["value"])), rel=1e-12)
    assert cert["basis"]["assumptions"] and all(isinstance(a, str) and a.endswith(".")
                                                for a in cert["basis"]["assumptions"])
    assert any(a.startswith("H4") for a in cert["basis"]["assumptions"])
    assert isinstance(cert["warnings"], list)

    gate = cert["thresholds"][cert["gating_theorem"]]["value"]
    assert cert["margin"] == pytest.approx(gains["kv"] / gate)
    assert gains["kv"] > gate

    versions = cert["versions"]
    assert versions["rctcert"] == rctcert.__version__
    for key in ("pinocchio", "numpy"):
        assert isinstance(versions[key], str) and versions[key][0].isdigit(), (key, versions)


def test_every_threshold_is_the_sum_of_its_terms(planar: tuple[Result, dict, Path]) -> None:
    _, cert, _ = planar
    for name, t in cert["thresholds"].items():
        assert math.fsum(t["terms"].values()) == pytest.approx(t["value"], rel=1e-12), name


def test_low_kv_fails_with_exit_1(cli: Callable[..., Result], specs_dir: Path,
                                  tmp_path: Path) -> None:
    cert = run_check(cli, specs_dir / "planar_2link.toml", "--kv", "1", "--samples", "64",
                     "-q", out=tmp_path, expect=1)
    assert cert["verdict"] == "fail"
    assert cert["gains"]["kv"] == 1.0
    assert cert["margin"] < 1
    assert cert["spec"]["resolved"]["controller.kv"] == {"value": 1.0, "source": "flag"}


def test_spec_without_kv_gives_no_gains_and_exit_0(cli: Callable[..., Result],
                                                   tmp_path: Path) -> None:
    spec = tmp_path / "nokv.toml"
    spec.write_text(NO_KV, encoding="utf-8")
    cert = run_check(cli, spec, "-q", out=tmp_path / "out")
    assert cert["verdict"] == "no-gains"
    assert cert["gains"]["kv"] is None
    assert cert["margin"] is None
    assert cert["spec"]["resolved"]["controller.kv"]["source"] == "default"
    assert all(t["value"] > 0 for t in cert["thresholds"].values())


def test_no_gains_table_output(cli: Callable[..., Result], tmp_path: Path) -> None:
    spec = tmp_path / "nokv.toml"
    spec.write_text(NO_KV, encoding="utf-8")
    result = cli("check", spec, "--out", tmp_path / "out")
    assert result.exit_code == 0, explain(result)
    assert "NO-GAINS" in result.output, result.output


def test_flags_override_the_spec_and_are_recorded(cli: Callable[..., Result], specs_dir: Path,
                                                  tmp_path: Path) -> None:
    cert = run_check(cli, specs_dir / "planar_2link.toml", "--kv", "5e6", "--mu", "3",
                     "--samples", "96", "--seed", "7", "--theorem", "living", "-q",
                     out=tmp_path)
    resolved = cert["spec"]["resolved"]
    assert resolved["controller.kv"] == {"value": 5e6, "source": "flag"}
    assert resolved["controller.mu"] == {"value": 3.0, "source": "flag"}
    assert resolved["sampling.samples"] == {"value": 96, "source": "flag"}
    assert resolved["sampling.seed"] == {"value": 7, "source": "flag"}
    assert resolved["controller.theorem"] == {"value": "living", "source": "flag"}
    # What the file says, untouched by flags, keeps source "spec".
    assert resolved["controller.ultimate_bound"] == {"value": 0.2, "source": "spec"}
    assert cert["gains"]["kv"] == 5e6 and cert["gains"]["mu"] == 3.0
    assert cert["sampling"]["samples"] == 96 and cert["sampling"]["seed"] == 7
    assert cert["gating_theorem"] == "k_life"
    assert 5e6 > cert["thresholds"]["k_life"]["value"]
    assert cert["verdict"] == "pass"


# --------------------------------------------------------------------------------------
# check ROBOT --spec FILE
# --------------------------------------------------------------------------------------


def test_check_bundled_robot_with_spec(cli: Callable[..., Result], tmp_path: Path) -> None:
    spec = tmp_path / "norobot.toml"
    spec.write_text(NO_ROBOT, encoding="utf-8")
    cert = run_check(cli, "planar_2link", "--spec", spec, "--kv", "1e6", "-q",
                     out=tmp_path / "out")
    assert cert["robot"]["name"] == "planar_2link"
    assert cert["robot"]["joints"] == ["shoulder", "elbow"]
    assert cert["spec"]["resolved"]["robot"] == {"value": "planar_2link", "source": "flag"}
    assert cert["verdict"] == "pass"


def test_check_robot_argument_overrides_spec_robot(cli: Callable[..., Result],
                                                   tmp_path: Path) -> None:
    spec = tmp_path / "ur5.toml"
    spec.write_text('robot = "ur5"\n' + NO_ROBOT.replace("[1.0, 1.5]", "1.0"),
                    encoding="utf-8")
    cert = run_check(cli, "planar_2link", "--spec", spec, "-q", out=tmp_path / "out")
    assert cert["robot"]["name"] == "planar_2link"
    assert cert["spec"]["resolved"]["robot"]["source"] == "flag"


def test_check_urdf_path_with_spec(cli: Callable[..., Result], repo_root: Path,
                                   tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    urdf = tmp_path / "arm.urdf"
    shutil.copyfile(repo_root / "rctcert" / "robots" / "planar_2link.urdf", urdf)
    (tmp_path / "sub").mkdir()
    spec = tmp_path / "sub" / "norobot.toml"
    spec.write_text(NO_ROBOT, encoding="utf-8")
    sha = hashlib.sha256(urdf.read_bytes()).hexdigest()

    cert = run_check(cli, urdf, "--spec", spec, "-q", out=tmp_path / "abs")
    assert cert["robot"]["name"] == "arm"
    assert cert["robot"]["urdf_sha256"] == sha
    assert cert["robot"]["dof"] == 2
    assert cert["spec"]["resolved"]["robot"]["source"] == "flag"

    # A relative URDF path on the command line is relative to the working directory,
    # not to the spec's folder.
    monkeypatch.chdir(tmp_path)
    cert = run_check(cli, "arm.urdf", "--spec", Path("sub") / "norobot.toml", "-q",
                     out=tmp_path / "rel")
    assert cert["robot"]["urdf_sha256"] == sha
    assert cert["verdict"] == "no-gains"


# --------------------------------------------------------------------------------------
# Determinism and the seed
# --------------------------------------------------------------------------------------


def _without_created(text: str) -> list[str]:
    return [line for line in text.splitlines() if not line.lstrip().startswith('"created"')]


def test_same_inputs_give_identical_certificates(cli: Callable[..., Result], specs_dir: Path,
                                                 tmp_path: Path) -> None:
    args = (specs_dir / "planar_2link.toml", "--samples", "64", "--seed", "3", "-q")
    texts = []
    for _ in range(2):
        run_check(cli, *args, out=tmp_path)
        texts.append((tmp_path / "certificate.json").read_text(encoding="utf-8"))
    a, b = (_without_created(t) for t in texts)
    assert len(a) == len(texts[0].splitlines()) - 1, "exactly one 'created' line expected"
    assert a == b


def test_different_seed_changes_the_bounds(cli: Callable[..., Result], specs_dir: Path,
                                           tmp_path: Path) -> None:
    spec = specs_dir / "planar_2link.toml"
    c0 = run_check(cli, spec, "--samples", "64", "--seed", "0", "-q", out=tmp_path / "s0")
    c1 = run_check(cli, spec, "--samples", "64", "--seed", "1", "-q", out=tmp_path / "s1")
    v0 = {k: b["value"] for k, b in c0["bounds"].items()}
    v1 = {k: b["value"] for k, b in c1["bounds"].items()}
    assert v0.keys() == v1.keys()
    assert v0 != v1
    assert c0["bounds"]["M_max"]["at"]["q"] != c1["bounds"]["M_max"]["at"]["q"]
    assert c1["spec"]["resolved"]["sampling.seed"] == {"value": 1, "source": "flag"}


# --------------------------------------------------------------------------------------
# robots, init, --version
# --------------------------------------------------------------------------------------


def test_robots_lists_the_bundled_robots(cli: Callable[..., Result]) -> None:
    result = cli("robots")
    assert result.exit_code == 0, explain(result)
    for name in ("ur5", "panda", "planar_2link"):
        assert name in result.output, result.output


def test_init_writes_a_spec_that_checks(cli: Callable[..., Result], tmp_path: Path) -> None:
    spec = tmp_path / "f.toml"
    result = cli("init", "planar_2link", "--out", spec)
    assert result.exit_code == 0, explain(result)
    text = spec.read_text(encoding="utf-8")
    data = tomllib.loads(text)
    assert data["robot"] == "planar_2link"
    assert "kv" not in data["controller"]

    cert = run_check(cli, spec, "--samples", "64", "-q", out=tmp_path / "nogains")
    assert cert["verdict"] == "no-gains"
    assert cert["spec"]["resolved"]["region.q_min"]["source"] == "spec"

    with_kv = tmp_path / "g.toml"
    assert "# kv = " in text
    with_kv.write_text(text.replace("# kv = ", "kv = 1e6  # ", 1), encoding="utf-8")
    cert = run_check(cli, with_kv, "--samples", "64", "-q", out=tmp_path / "gains")
    assert cert["gains"]["kv"] == 1e6
    assert cert["spec"]["resolved"]["controller.kv"] == {"value": 1e6, "source": "spec"}
    assert cert["verdict"] == "pass"


def test_init_without_out_prints_the_spec(cli: Callable[..., Result]) -> None:
    result = cli("init", "planar_2link")
    assert result.exit_code == 0, explain(result)
    data = tomllib.loads(result.stdout)
    assert data["robot"] == "planar_2link"
    assert set(data) >= {"region", "trajectory", "uncertainty", "controller", "sampling"}


def test_init_unknown_robot_lists_valid_names(cli: Callable[..., Result],
                                              tmp_path: Path) -> None:
    out = tmp_path / "f.toml"
    result = cli("init", "nosuchrobot", "--out", out)
    assert result.exit_code == 2, explain(result)
    assert "nosuchrobot" in result.output
    for name in ("ur5", "panda", "planar_2link"):
        assert name in result.output, result.output
    assert "Traceback" not in result.output
    assert not out.exists()


def test_version(cli: Callable[..., Result]) -> None:
    result = cli("--version")
    assert result.exit_code == 0, explain(result)
    assert result.output.strip() == f"rctcert {rctcert.__version__}"


def test_out_folder_with_brackets_is_printed_verbatim(cli: Callable[..., Result],
                                                      tmp_path: Path) -> None:
    # Paths are user data: they must not be read as console markup.
    spec = tmp_path / "nokv.toml"
    spec.write_text(NO_KV, encoding="utf-8")
    out = tmp_path / "run[" / "x]"
    result = cli("check", spec, "--out", out)
    assert result.exit_code == 0, explain(result)
    assert (out / "certificate.json").is_file()
    assert str(out / "certificate.json") in result.output.replace("\n", ""), result.output


# --------------------------------------------------------------------------------------
# The console script, in a real process
# --------------------------------------------------------------------------------------


def _console_script() -> list[str]:
    beside = Path(sys.executable).with_name("rctcert")
    if beside.is_file():
        return [str(beside)]
    found = shutil.which("rctcert")
    if found:
        return [found]
    return [sys.executable, "-c", "from rctcert.cli import main; main()"]


def test_console_script_bad_spec_has_no_traceback(tmp_path: Path) -> None:
    spec = tmp_path / "bad.toml"
    spec.write_text('robot = "planar_2link"\n[trajectory]\nqddot_max = 2.0\n'
                    "[controller]\nkvv = 30.0\n", encoding="utf-8")
    out = tmp_path / "out"
    proc = subprocess.run([*_console_script(), "check", str(spec), "-q", "--out", str(out)],
                          capture_output=True, text=True, timeout=120, cwd=tmp_path)
    report = f"rc={proc.returncode}\nstdout:\n{proc.stdout}\nstderr:\n{proc.stderr}"
    assert proc.returncode == 2, report
    assert "Traceback" not in proc.stderr and "Traceback" not in proc.stdout, report
    assert proc.stderr.startswith("error:"), report
    assert "bad.toml" in proc.stderr and "kvv" in proc.stderr, report
    assert not (out / "certificate.json").exists()
