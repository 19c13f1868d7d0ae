"""The HTML report, its SVG plots, the JUnit XML and the shipped reports.

The report is rendered from certificates of the shipped planar arm (a real run, 256
samples), as they are today and with the fields later rctcert versions add (checks with
traces, per-bound confidence, k_sdp, a tuning run), so one renderer is tested on both.
"""

from __future__ import annotations

import copy
import json
import math
import re
import shutil
from html import escape as html_escape
from html.parser import HTMLParser
from pathlib import Path
from typing import Any
from xml.etree import ElementTree as ET

import pytest

from rctcert.certificate import SCHEMA, Certificate
from rctcert.report import numbers, render_html, render_junit, svg, write_report
from rctcert.report.shipped import regenerate, shipped_specs, stale

SECTIONS = ["verdict", "inputs", "bounds", "thresholds", "audit", "mu", "tradeoff",
            "convergence", "checks", "provenance"]
"""The report's sections, in the order issue 5 asks for."""

VOID = {"area", "base", "br", "col", "embed", "hr", "img", "input", "link", "meta", "source",
        "track", "wbr"}


@pytest.fixture(scope="module")
def cert(specs_dir: Path) -> dict[str, Any]:
    """A certificate with the heavier checks switched off (the 'not run' case)."""
    from rctcert.check import CheckOptions, check
    from rctcert.spec import load_spec

    spec = load_spec(specs_dir / "planar_2link.toml", {"sampling.samples": 256})
    result = check(spec, command="rctcert check specs/planar_2link.toml --samples 256",
                   options=CheckOptions(sdp=False, riccati=False, scenarios=0))
    return json.loads(result.certificate.to_json())


@pytest.fixture(scope="module")
def checked(specs_dir: Path) -> dict[str, Any]:
    """A certificate with the default checks (SDP, Riccati, 4 scenarios) as check() runs them."""
    from rctcert.check import check
    from rctcert.spec import load_spec

    spec = load_spec(specs_dir / "planar_2link.toml", {"sampling.samples": 256})
    return json.loads(check(spec).certificate.to_json())


def test_real_checks_are_rendered_with_traces(checked: dict[str, Any]) -> None:
    html = render_html(checked)
    checks = html.split('<section id="checks">', 1)[1].split("</section>", 1)[0]
    assert "Not run" not in checks
    for key in ("corollary2_sdp", "riccati_frozen", "riccati_trajectories", "simulation"):
        assert key in checks and checked["checks"][key]["status"] == "pass"
    assert "‖s(t)‖ against the ultimate bound" in checks  # the traces' plot
    assert "k_sdp" in html


def with_future_fields(cert: dict[str, Any]) -> dict[str, Any]:
    """``cert`` plus what later versions add: checks (one failing, traces), confidence..."""
    from rctcert.tune import tune

    c = copy.deepcopy(cert)
    t = [0.05 * i for i in range(120)]
    c["checks"] = {
        "corollary2_sdp": {"status": "pass", "k_min": 12345.6, "margin": 2.43, "samples": 256},
        "riccati_frozen": {"status": "pass", "max_ratio": 0.41},
        "riccati_trajectories": {"status": "fail", "max_ratio": 1.07},
        "simulation": {"status": "pass", "scenarios": 32, "worst_seed": 7, "traces": [
            {"seed": 7, "t": t, "s_norm": [2 * math.exp(-0.8 * x) + 0.05 for x in t],
             "L_ratio": [0.6 * (1 - math.exp(-x)) for x in t],
             "cor2_eig": [-50.0 - x for x in t], "T_b": 1.5},
            {"seed": 3, "t": t, "s_norm": [1.5 * math.exp(-1.1 * x) for x in t],
             "L_ratio": [0.3 * (1 - math.exp(-2 * x)) for x in t]}],
            "runs": [{"seed": 7, "passed": True, "s_ratio": 0.3},
                     {"seed": 3, "passed": True, "s_ratio": 0.1}],
            "problems": ["seed 9: integrator gave up"],
            "config": {"harmonics": 3, "omega_rad_s": [0.5, 3.0]}},
    }
    c["bounds"]["w_max"].update({"sampled": 200.0, "refined": 210.5, "epsilon": 0.01,
                                 "confidence": 0.99, "converged": True})
    c["thresholds"]["k_sdp"] = {"value": 12345.6, "title": "Corollary 2 by SDP",
                                "formula": "min k_v s.t. the LMI", "terms": {"SDP": 12345.6},
                                "dominant": "SDP", "printed": False, "unit": "1/s"}
    c["tune"] = tune(c, max_reaching_time=2.0).to_dict()
    return c


@pytest.fixture(scope="module")
def future(cert: dict[str, Any]) -> dict[str, Any]:
    return with_future_fields(cert)


@pytest.fixture(scope="module")
def page(cert: dict[str, Any]) -> str:
    return render_html(cert)


def section_ids(html: str) -> list[str]:
    return re.findall(r'<section id="([^"]+)"', html)


def svgs(html: str) -> list[str]:
    return re.findall(r"<svg\b.*?</svg>", html, flags=re.S)


class _Balance(HTMLParser):
    """Checks that every non-void element is closed, in order."""

    def __init__(self) -> None:
        super().__init__()
        self.stack: list[str] = []
        self.errors: list[str] = []

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        if tag not in VOID:
            self.stack.append(tag)

    def handle_startendtag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        pass

    def handle_endtag(self, tag: str) -> None:
        if not self.stack or self.stack[-1] != tag:
            self.errors.append(f"</{tag}> closes {self.stack[-1:] or 'nothing'}")
        else:
            self.stack.pop()


# ------------------------------------------------------------------------------------------
# Structure
# ------------------------------------------------------------------------------------------


def test_warnings_are_shown_in_the_verdict_section(cert: dict[str, Any]) -> None:
    assert 'id="warnings"' not in render_html(cert)  # none: the page is unchanged
    warned = {**cert, "warnings": ["Link 'a' <has> a placeholder & more.", "Second one."]}
    html = render_html(warned)
    verdict = html[html.index('<section id="verdict">'):html.index('<section id="inputs">')]
    assert 'id="warnings"' in verdict and "Warnings (2)" in verdict
    assert "Link &#39;a&#39; &lt;has&gt; a placeholder &amp; more." in verdict
    assert "<li>Second one.</li>" in verdict


@pytest.mark.parametrize("variant", ["today", "future"])
def test_sections_come_in_the_required_order(variant: str, page: str,
                                             future: dict[str, Any]) -> None:
    html = page if variant == "today" else render_html(future)
    assert section_ids(html) == SECTIONS


@pytest.mark.parametrize("variant", ["today", "future"])
def test_the_page_is_self_contained(variant: str, page: str, future: dict[str, Any]) -> None:
    html = page if variant == "today" else render_html(future)
    assert "http" not in html.lower()  # no URL at all, not even an SVG namespace
    assert "<script" not in html.lower()
    assert "<link" not in html.lower()
    assert "@import" not in html and "url(" not in html
    assert not re.search(r"\bsrc\s*=", html)
    for href in re.findall(r'href="([^"]*)"', html):
        assert href.startswith("#"), href
    for target in re.findall(r'href="#([^"]*)"', html):
        assert f'id="{target}"' in html, target


@pytest.mark.parametrize("variant", ["today", "future"])
def test_every_svg_is_well_formed_and_the_page_balanced(variant: str, page: str,
                                                        cert: dict[str, Any],
                                                        future: dict[str, Any]) -> None:
    c = cert if variant == "today" else future
    html = page if variant == "today" else render_html(future)
    found = svgs(html)
    # μ plot, trade-off, one convergence plot per bound, the ‖w‖ bar, a bar per threshold
    assert len(found) >= 3 + len(c["bounds"]) + len(c["thresholds"]), len(found)
    for s in found:
        root = ET.fromstring(s)
        assert root.tag == "svg"
        assert root.get("viewBox")
        assert root.find("title") is not None  # accessible name
    parser = _Balance()
    parser.feed(html)
    parser.close()
    assert parser.errors == [] and parser.stack == [], (parser.errors, parser.stack)


def test_rendering_is_deterministic_and_needs_only_the_json(cert: dict[str, Any], page: str,
                                                             tmp_path: Path) -> None:
    path = Certificate(cert).write(tmp_path)
    again = json.loads(path.read_text(encoding="utf-8"))
    assert render_html(again) == page
    out = write_report(again, tmp_path)
    assert out == tmp_path / "report.html" and out.parent == path.parent
    assert out.read_text(encoding="utf-8") == page


# ------------------------------------------------------------------------------------------
# Content
# ------------------------------------------------------------------------------------------


def test_verdict_banner_states_gain_threshold_and_margin(cert: dict[str, Any], page: str) -> None:
    banner = page.split('<section id="verdict">', 1)[1].split("</section>", 1)[0]
    gate = cert["gating_theorem"]
    assert 'class="banner pass"' in banner and "PASS" in banner
    assert gate in banner
    assert numbers.fmt_number(cert["thresholds"][gate]["value"], 5) in banner
    assert numbers.fmt_number(cert["gains"]["kv"], 5) in banner
    assert numbers.fmt_number(cert["margin"], 4) in banner


def test_failing_and_no_gain_banners(cert: dict[str, Any]) -> None:
    failed = copy.deepcopy(cert)
    failed["gains"]["kv"], failed["verdict"] = 1.0, "fail"
    assert 'class="banner fail"' in render_html(failed)
    none = copy.deepcopy(cert)
    none["gains"]["kv"], none["verdict"], none["margin"] = None, "no-gains", None
    html = render_html(none)
    assert 'class="banner no-gains"' in html and "NO GAIN GIVEN" in html


def test_inputs_show_values_and_where_they_came_from(cert: dict[str, Any], page: str) -> None:
    inputs = page.split('<section id="inputs">', 1)[1].split("</section>", 1)[0]
    assert cert["robot"]["urdf_sha256"] in inputs
    assert cert["spec"]["sha256"] in inputs
    for joint in cert["robot"]["joints"]:
        assert joint in inputs
    assert "badge src-flag" in inputs  # sampling.samples came from a flag
    assert "badge src-urdf" in inputs  # the region from the URDF limits
    for key in cert["spec"]["resolved"]:
        if key not in ("region.q_min", "region.q_max", "region.qdot_max",
                       "trajectory.qdot_max", "trajectory.qddot_max",
                       "uncertainty.viscous_friction", "uncertainty.coulomb_friction"):
            assert key in inputs, key


def test_every_bound_is_shown_with_where_it_was_attained(cert: dict[str, Any],
                                                         page: str) -> None:
    bounds = page.split('<section id="bounds">', 1)[1].split("</section>", 1)[0]
    for name, b in cert["bounds"].items():
        assert name in bounds
        assert numbers.fmt_number(b["value"], 6) in bounds, name
        for q in b["at"]["q"].values():
            assert numbers.fmt_number(q, 4) in bounds, (name, q)
    assert "No confidence estimates in this certificate" not in bounds
    for b in cert["bounds"].values():  # the scenario statement a reviewer can quote
        assert html_escape(b["statement"], quote=False) in bounds


def test_every_threshold_has_its_terms_and_a_bar(cert: dict[str, Any], page: str) -> None:
    for name, t in cert["thresholds"].items():
        card = page.split(f'id="th-{name}"', 1)[1].split('<div class="card', 1)[0]
        assert "<svg" in card, name
        for label in t["terms"]:
            assert label in card, (name, label)
        assert "(dominant)" in card
        if t["printed"]:
            assert "as printed, audit only" in card
    gate = cert["gating_theorem"]
    assert '<span class="badge">gates</span>' in page.split(f'id="th-{gate}"', 1)[1][:600]


def test_audit_shows_printed_beside_consistent(cert: dict[str, Any], page: str) -> None:
    audit = page.split('<section id="audit">', 1)[1].split("</section>", 1)[0]
    for row in cert["audit"]:
        assert numbers.fmt_number(row["consistent"], 6) in audit
        assert numbers.fmt_number(row["printed"], 6) in audit


def test_mu_plot_has_the_three_theorems_and_the_configured_point(page: str) -> None:
    mu = page.split('<section id="mu">', 1)[1].split("</section>", 1)[0]
    root = ET.fromstring(svgs(mu)[0])
    texts = [t.text or "" for t in root.iter("text")]
    for k in ("k_life", "k_relax", "k_original"):
        assert k in texts
    assert any(t.startswith("configured (μ, k_v)") for t in texts)
    assert len(root.findall("polyline")) == 3
    assert root.find("polygon") is not None  # the diamond


def test_convergence_has_one_plot_per_bound(cert: dict[str, Any], page: str) -> None:
    conv = page.split('<section id="convergence">', 1)[1].split("</section>", 1)[0]
    assert len(svgs(conv)) == len(cert["bounds"])
    assert conv.count("last doubling changed it by") == len(cert["bounds"])


def test_checks_not_run_today(page: str) -> None:
    checks = page.split('<section id="checks">', 1)[1].split("</section>", 1)[0]
    for key in ("corollary2_sdp", "riccati_frozen", "riccati_trajectories", "simulation"):
        assert f"Not run: this certificate has no {key} result." in checks


def test_future_fields_are_rendered(future: dict[str, Any]) -> None:
    html = render_html(future)
    checks = html.split('<section id="checks">', 1)[1].split("</section>", 1)[0]
    assert "Not run" not in checks
    assert 'badge st-fail">fail' in checks and 'badge st-pass">pass' in checks
    assert "12346" in checks and "worst_seed" in checks
    assert "‖s(t)‖ against the ultimate bound" in checks
    assert "Lemma 1 keeps it below 1" in checks and "Corollary 2 asks &lt; 0" in checks
    assert "seed 7" in checks and "T_b seed 7" in checks
    assert "<li>seed 9: integrator gave up</li>" in checks  # problems as a list
    assert "<th class=\"n\">s_ratio</th>" in checks  # runs as a table
    assert "harmonics = 3; omega_rad_s = [0.5, 3]" in checks
    bounds = html.split('<section id="bounds">', 1)[1].split("</section>", 1)[0]
    assert "confidence 0.99" in bounds and "refined 210.5" in bounds
    assert 'id="th-k_sdp"' in html
    trade = html.split('<section id="tradeoff">', 1)[1].split("</section>", 1)[0]
    assert "Tuning run" in trade and "(chosen)" in trade and "μ tuned" in trade


def test_a_sparse_certificate_still_renders(cert: dict[str, Any]) -> None:
    sparse = copy.deepcopy(cert)
    for key in ("w_terms", "audit", "reaching_time", "comparison", "basis", "command",
                "sampling"):
        sparse.pop(key)
    for b in sparse["bounds"].values():
        b.pop("history")
    del sparse["bounds"]["sigma"]  # the plots need it: they say why they are missing
    html = render_html(sparse)
    assert section_ids(html) == SECTIONS
    assert "Not drawn: cannot recompute the thresholds" in html
    assert "no history stored" in html
    assert "rebuilt from the flags recorded in the certificate" in html
    assert f"rctcert check {cert['spec']['path']} --samples 256" in html


# ------------------------------------------------------------------------------------------
# SVG helpers
# ------------------------------------------------------------------------------------------


@pytest.mark.parametrize(("value", "text"), [
    (0.0, "0"), (2.0, "2"), (1000.0, "1000"), (12345.0, "12345"), (0.0126602, "0.0127"),
    (1.0e6, "10⁶"), (1.04e6, "1.04×10⁶"), (-2.5e-5, "-2.5×10⁻⁵"), (math.inf, "inf"),
    (9.9996e5, "10⁶"), (-1e-7, "-10⁻⁷"),
])
def test_fmt_number(value: float, text: str) -> None:
    assert numbers.fmt_number(value) == text


def test_log_axes_drop_what_they_cannot_draw() -> None:
    s = svg.line_plot([svg.Series("a", [0.0, 1.0, 10.0, 100.0], [1.0, 1.0, math.nan, 5.0]),
                       svg.Series("empty", [1.0], [math.inf])],
                      xlog=True, ylog=True, title="t <&> \"q\"",
                      markers=[svg.Marker(-1.0, 1.0, "off")])
    root = ET.fromstring(s)
    labels = [t.text for t in root.iter("text")]
    assert "empty (no finite values)" in labels and "off (off the axes)" in labels
    assert 't <&> "q"' in labels
    (line,) = root.findall("polyline")
    assert len(line.get("points", "").split()) == 2  # (1, 1) and (100, 5)


def test_log_ticks_are_decades_and_linear_ticks_distinct() -> None:
    s = svg.line_plot([svg.Series("a", [1e-3, 1e3], [0.012660, 0.012668])], xlog=True)
    labels = [t.text for t in ET.fromstring(s).iter("text")]
    for decade in ("0.001", "0.01", "0.1", "1", "10", "100", "1000"):
        assert decade in labels
    yticks = [t for t in labels if t and t.startswith("0.0126")]
    assert len(yticks) == len(set(yticks)) >= 3, yticks


def test_stacked_bar_is_proportional() -> None:
    root = ET.fromstring(svg.stacked_bar([("a", 3.0), ("b", 1.0), ("bad", math.nan)],
                                         width=400))
    widths = [float(r.get("width", 0)) for r in root.findall("rect")]
    assert widths == pytest.approx([300.0, 100.0, 0.0])
    assert ET.fromstring(svg.stacked_bar([("z", 0.0)])).find("text") is not None


def test_nothing_to_plot() -> None:
    root = ET.fromstring(svg.line_plot([svg.Series("a", [], [])], title="x"))
    assert "nothing to plot" in "".join(t.text or "" for t in root.iter("text"))


# ------------------------------------------------------------------------------------------
# JUnit
# ------------------------------------------------------------------------------------------


def parse_junit(text: str) -> tuple[ET.Element, dict[str, ET.Element]]:
    root = ET.fromstring(text.encode("utf-8"))
    suite = root.find("testsuite")
    assert suite is not None
    cases = {c.get("name", "").split(" ", 1)[0]: c for c in suite.iter("testcase")}
    for el in (root, suite):
        assert int(el.get("tests", -1)) == len(cases)
        for tag, attr in (("failure", "failures"), ("error", "errors"),
                          ("skipped", "skipped")):
            assert int(el.get(attr, -1)) == len(suite.findall(f"testcase/{tag}")), attr
    return suite, cases


def test_junit_has_a_case_per_threshold_and_check(cert: dict[str, Any]) -> None:
    suite, cases = parse_junit(render_junit(cert))
    assert set(cases) == set(cert["thresholds"]) | {"corollary2_sdp", "riccati_frozen",
                                                    "riccati_trajectories", "simulation"}
    assert int(suite.get("failures", -1)) == 0  # the certificate passes
    gate = cases[cert["gating_theorem"]]
    assert gate.find("failure") is None and gate.find("skipped") is None
    life = cases["k_life"].find("skipped")  # does not gate and k_v does not exceed it
    assert life is not None and "does not exceed k_life" in life.get("message", "")
    assert "informational" in life.get("message", "")
    for name, t in cert["thresholds"].items():
        if t["printed"]:
            skipped = cases[name].find("skipped")
            assert skipped is not None and "as printed" in skipped.get("message", ""), name
    for key in ("corollary2_sdp", "simulation"):
        skipped = cases[key].find("skipped")
        assert skipped is not None and skipped.get("message") == "not run"


def test_junit_failure_carries_the_numbers(cert: dict[str, Any]) -> None:
    low = copy.deepcopy(cert)
    low["gains"]["kv"], low["verdict"] = 1.0, "fail"
    suite, cases = parse_junit(render_junit(low))
    gate = cert["gating_theorem"]
    failure = cases[gate].find("failure")
    assert failure is not None
    value = cert["thresholds"][gate]["value"]
    msg = failure.get("message", "")
    assert "k_v = 1 1/s" in msg and f"{value:.6g}" in msg and "gates" in msg
    assert int(suite.get("failures", -1)) == 1
    strict = ET.fromstring(render_junit(low, strict=True).encode())
    assert int(strict.get("failures", -1)) > 1


def test_junit_checks_by_status_and_no_gain(future: dict[str, Any],
                                            cert: dict[str, Any]) -> None:
    _, cases = parse_junit(render_junit(future))
    assert cases["corollary2_sdp"].find("failure") is None
    failure = cases["riccati_trajectories"].find("failure")
    assert failure is not None and "max_ratio = 1.07" in failure.get("message", "")
    odd = copy.deepcopy(future)
    odd["checks"]["simulation"]["status"] = "solver-error"
    odd["checks"]["riccati_frozen"].update(status="inconclusive", reason="no gain given")
    _, cases = parse_junit(render_junit(odd))
    error = cases["simulation"].find("error")
    assert error is not None and "integrator gave up" in error.get("message", "")
    skipped = cases["riccati_frozen"].find("skipped")
    assert skipped is not None and "no gain given" in skipped.get("message", "")
    none = copy.deepcopy(cert)
    none["gains"]["kv"] = None
    _, cases = parse_junit(render_junit(none))
    for name in cert["thresholds"]:
        assert cases[name].find("skipped") is not None, name


# ------------------------------------------------------------------------------------------
# Shipped reports
# ------------------------------------------------------------------------------------------


def test_shipped_reports_are_current(repo_root: Path) -> None:
    specs = shipped_specs(repo_root / "specs")
    assert specs and not any(p.name.endswith("_gains.toml") for p in specs)
    present = [p for p in specs if (repo_root / "reports" / p.stem / "certificate.json").is_file()]
    if not present:
        pytest.skip("reports/<spec>/ not generated (git-ignored): "
                    "run `python -m rctcert.report.shipped` from the repository root")
    assert stale(repo_root / "specs", repo_root / "reports") == []


def test_stale_reports_are_detected(specs_dir: Path, tmp_path: Path,
                                    monkeypatch: pytest.MonkeyPatch) -> None:
    specs = tmp_path / "specs"
    specs.mkdir()
    shutil.copy(specs_dir / "planar_2link.toml", specs)
    (specs / "planar_2link_gains.toml").write_text("[controller]\nkv = 1.0\n")
    monkeypatch.chdir(tmp_path)
    import rctcert.spec as spec_module

    real = spec_module.load_spec
    monkeypatch.setattr(spec_module, "load_spec",
                        lambda p, o=None: real(p, {"sampling.samples": 64, **(o or {})}))
    (folder,) = regenerate("specs", "reports")
    assert folder == Path("reports/planar_2link")
    assert stale("specs", "reports") == []

    cert_path = folder / "certificate.json"
    cert = json.loads(cert_path.read_text())
    assert cert["spec"]["path"] == "specs/planar_2link.toml" and cert["digest"]
    (folder / "report.html").write_text(render_html(cert) + "<!-- edited -->")
    assert "not what the current renderer makes" in " ".join(stale("specs", "reports"))
    cert["schema"] = "rctcert.certificate/0"
    cert_path.write_text(json.dumps(cert))
    assert f"rctcert writes {SCHEMA!r}" in " ".join(stale("specs", "reports"))
    cert_path.unlink()
    assert "no certificate.json" in " ".join(stale("specs", "reports"))


@pytest.mark.parametrize(("status", "outcome"), [
    ("pass", "pass"), ("fail", "fail"), ("inconclusive", "skip"), ("solver-error", "error"),
    ("optimal", "error"), ("passed", "error"), ("ok", "error"), ("PASS", "error"), (None, "error"),
])
def test_junit_maps_exactly_the_closed_set_of_statuses(status: object, outcome: str) -> None:
    """Only the four CheckStatus values have a meaning; a solver's "optimal" is no pass."""
    from rctcert.report.junit import status_class

    assert status_class(status) == outcome
