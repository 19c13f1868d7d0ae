"""``verify``: re-check a certificate against its files and its own numbers.

A certificate claims: these files (URDF, spec) with these hashes gave these bound
constants, from which these thresholds follow, so this gain passes or fails. ``verify``
re-derives everything that can be re-derived without re-running the sampling:

- the SHA-256 of the URDF and of the spec file, read again from disk;
- α per theorem from the resolved ultimate bound (or α) and the stored σ, σ_c
  (:func:`rctcert.theorems.robustness`), and every threshold from the stored bound values,
  μ, those α and n (:func:`rctcert.theorems.thresholds`);
- K_p = μ k_v, the gating theorem, the verdict and the margin;
- the comparison, the derivation audit and the reaching-time table;
- each bound's value against the last entry of its running worst case (``history``);
- the integrity digest (:func:`certificate_digest`), when the certificate carries one.

So a hand-edited bound changes the recomputed thresholds, a hand-edited threshold or
verdict disagrees with its recomputation, and with a digest any other edit is caught too.
The digest is tamper-evident, not a signature: whoever edits a certificate can re-seal it.
What verify cannot redo is the sampling itself (run ``rctcert check`` again for that).
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from rctcert.certificate.document import SCHEMA
from rctcert.certificate.findings import Mismatch, VerifyReport, show
from rctcert.certificate.seal import certificate_digest, seal
from rctcert.errors import InputError
from rctcert.robot.catalog import BUNDLED
from rctcert.rounding import PROOF_TOLERANCE, exceeds
from rctcert.spec import DEFAULT_ULTIMATE_BOUND
from rctcert.status import Verdict
from rctcert.theorems import (
    THEOREM_KEYS,
    Robustness,
    gating,
    reaching_time_printed,
    robustness,
    thresholds,
)


def bound_values(cert: Mapping[str, Any]) -> dict[str, float]:
    """The bound constants of a certificate by name (non-finite values were stored as text)."""
    return {name: _as_float(b["value"]) for name, b in cert["bounds"].items()}


def recompute_robustness(cert: Mapping[str, Any]) -> dict[str, Robustness]:
    """α per theorem from the resolved ``controller.alpha`` or ``ultimate_bound`` and the bounds."""
    resolved = cert.get("spec", {}).get("resolved", {})
    alpha = resolved.get("controller.alpha", {}).get("value")
    if alpha is not None:
        return robustness(bound_values(cert), alpha=_as_float(alpha))
    ubar = resolved.get("controller.ultimate_bound", {}).get("value")
    return robustness(bound_values(cert), ultimate_bound=_as_float(
        DEFAULT_ULTIMATE_BOUND if ubar is None else ubar))


def recompute_thresholds(cert: Mapping[str, Any]) -> dict[str, Any]:
    """The thresholds that follow from the stored bounds, μ, each theorem's α and n."""
    rob = recompute_robustness(cert)
    return thresholds(bound_values(cert), mu=_as_float(cert["gains"]["mu"]),
                      alpha={k: r.alpha for k, r in rob.items()}, n=int(cert["robot"]["dof"]))


def read_certificate(path: str | Path) -> dict[str, Any]:
    """Load a ``certificate.json``.

    Raises:
        InputError: The file cannot be read or is not JSON (exit code 2).

    """
    p = Path(path)
    try:
        return json.loads(p.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as err:
        raise InputError(f"cannot read the certificate ({err}); give the path of a "
                         "certificate.json written by `rctcert check`", source=str(p)) from None
    except json.JSONDecodeError as err:
        raise InputError(f"not JSON: {err.msg} at line {err.lineno} column {err.colno}; a "
                         "certificate is the certificate.json that `rctcert check` writes",
                         source=str(p)) from None


def verify(cert_path: str | Path, *, base_dir: str | Path | None = None,
           proof: bool = False) -> VerifyReport:
    """Re-check the certificate at ``cert_path``.

    Args:
        cert_path: A ``certificate.json``.
        base_dir: Directory that relative file paths in the certificate (``spec.path``) are
            resolved against; default: the working directory, as ``rctcert check`` does.
        proof: Also re-evaluate every leaf of the proof artefact beside the certificate
            (:mod:`rctcert.certificate.verify_proof`).

    Raises:
        InputError: The file cannot be read or is not a certificate (exit code 2); a
            certificate that does not hold is a result (``exit_code`` 1), not an error.

    """
    data = read_certificate(cert_path)
    rep = verify_data(data, base_dir=base_dir, path=str(cert_path))
    if proof:
        from rctcert.certificate.verify_proof import check_proof

        check_proof(data, Path(cert_path).parent,
                    Path.cwd() if base_dir is None else Path(base_dir), rep)
    return rep


def verify_data(cert: Mapping[str, Any], *, base_dir: str | Path | None = None,
                path: str = "<dict>") -> VerifyReport:
    """:func:`verify` on a certificate already loaded (see there)."""
    if not isinstance(cert, Mapping) or not {"bounds", "gains", "robot"} <= set(cert):
        raise InputError("not an rctcert certificate (no bounds, gains and robot fields); "
                         "give the certificate.json that `rctcert check` writes", source=path)
    rep = VerifyReport(path)
    base = Path.cwd() if base_dir is None else Path(base_dir)
    rep._expect("schema", cert.get("schema"), SCHEMA, "written by another rctcert version")
    _check_digest(cert, rep)
    _check_files(cert, base, rep)
    try:
        _check_numbers(cert, rep)
    except (KeyError, TypeError, ValueError) as err:
        rep.mismatches.append(Mismatch(f"{err}", None, None, "a field the recomputation needs "
                                       "is absent or not a number", kind="missing"))
    return rep


# ------------------------------------------------------------------------------------------


def _check_digest(cert: Mapping[str, Any], rep: VerifyReport) -> None:
    if "digest" not in cert:
        rep.notes.append("no digest (unsealed certificate): fields that nothing recomputes, "
                         "such as the robot's name or the versions, are not protected")
        return
    rep._expect("digest", cert["digest"], certificate_digest(cert),
                "the certificate was edited after it was written")


def _check_files(cert: Mapping[str, Any], base: Path, rep: VerifyReport) -> None:
    robot = cert["robot"]
    candidates = [_resolve(robot.get("urdf"), base)]
    if robot.get("name") in BUNDLED:  # moved since (another venv): hash the bundled file
        try:
            candidates.append(BUNDLED[robot["name"]].urdf_path())
        except InputError:  # example-robot-data absent: only the stored path remains
            pass
    _check_file(rep, "robot.urdf_sha256", robot.get("urdf_sha256"), candidates, "URDF")
    spec = cert.get("spec", {})
    if not spec.get("sha256") or str(spec.get("path", "")).startswith("<"):
        rep.notes.append(f"spec {spec.get('path')!r} is not a file: its hash is not checked")
        return
    spec_path = _resolve(spec.get("path"), base)
    _check_file(rep, "spec.sha256", spec["sha256"], [spec_path], "spec")
    for i, inc in enumerate(spec.get("includes") or []):
        inc_path = None if spec_path is None else spec_path.parent / str(inc.get("path"))
        _check_file(rep, f"spec.includes[{i}].sha256", inc.get("sha256"), [inc_path],
                    "included file")


def _resolve(p: Any, base: Path) -> Path | None:
    if not p:
        return None
    path = Path(str(p)).expanduser()
    return path if path.is_absolute() else base / path


def _check_file(rep: VerifyReport, where: str, stored: Any, candidates: list[Path | None],
                what: str) -> None:
    paths = [p for p in candidates if p is not None]
    found = next((p for p in paths if p.is_file()), None)
    if found is None:
        shown = ", ".join(str(p) for p in paths) or "no path recorded"
        rep.mismatches.append(Mismatch(where, stored, None, f"{what} file not found: {shown}; "
                                       "run verify from the directory `rctcert check` ran in, "
                                       "or pass base_dir", kind="missing"))
        return
    if paths and found != paths[0]:
        rep.notes.append(f"{what} not at the stored path {paths[0]}; hashed {found} instead")
    actual = hashlib.sha256(found.read_bytes()).hexdigest()
    rep._expect(where, stored, actual, f"{what} {found} changed since the certificate was "
                "written")


def _check_numbers(cert: Mapping[str, Any], rep: VerifyReport) -> None:
    for name, b in cert["bounds"].items():
        hist = b.get("history")
        if "sampled" not in b:
            if hist:
                rep._expect(f"bounds.{name}.value", _as_float(b["value"]),
                            _as_float(hist[-1][1]), "the last entry of its running worst case")
            continue
        _check_sampled(name, b, rep)

    g = cert["gains"]
    mu, kv = _as_float(g["mu"]), g.get("kv")
    resolved = cert.get("spec", {}).get("resolved", {})

    def setting(key: str) -> Any:
        return resolved.get(key, {}).get("value")

    rep._expect("gains.mu", mu, setting("controller.mu"), "spec.resolved controller.mu")
    rep._expect("gains.kv", kv, setting("controller.kv"), "spec.resolved controller.kv")
    rep._expect("gains.kp", g.get("kp"), None if kv is None else mu * kv, "K_p = μ k_v")
    rob = recompute_robustness(cert)
    for key, r in rob.items():
        stored_r = (g.get("by_theorem") or {}).get(key)
        if stored_r is None:
            rep.mismatches.append(Mismatch(f"gains.by_theorem.{key}", None, r.alpha,
                                           "α of this theorem", kind="missing"))
            continue
        note = (f"{r.rule} with the stored {r.lyapunov.sigma} ({r.lyapunov.function}, "
                "theory.md)")
        rep._expect(f"gains.by_theorem.{key}.alpha", stored_r.get("alpha"), r.alpha, note)
        rep._expect(f"gains.by_theorem.{key}.ultimate_bound", stored_r.get("ultimate_bound"),
                    r.ultimate_bound, note)

    ths = recompute_thresholds(cert)
    for key in THEOREM_KEYS.values():
        if key in cert["thresholds"]:
            rep._expect(f"thresholds.{key}.alpha", cert["thresholds"][key].get("alpha"),
                        rob[key].alpha, "the α of the theorem's own Lyapunov function")
    stored = cert["thresholds"]
    for name, t in ths.items():
        if name not in stored:
            rep.mismatches.append(Mismatch(f"thresholds.{name}", None, t.value,
                                           "recomputed but absent", kind="missing"))
            continue
        rep._expect(f"thresholds.{name}.value", _as_float(stored[name]["value"]), t.value,
                    "recomputed from the stored bounds, μ, α and n")
        rep._expect(f"thresholds.{name}.terms", _floats(stored[name].get("terms", {})),
                    dict(t.terms), "term by term")
    extra = sorted(set(stored) - set(ths))
    if extra:
        rep.notes.append(f"thresholds {', '.join(extra)} do not follow from the bounds alone "
                         "(they come from checks) and are not recomputed")

    theorem = setting("controller.theorem") or "best"
    gate = gating(theorem, ths)
    rep._expect("gating_theorem", cert.get("gating_theorem"), gate,
                f"theorem = {theorem!r} over the recomputed thresholds")
    gr = rob[gate]
    rep._expect("gains.alpha", _as_float(g["alpha"]), gr.alpha, f"the gating {gate}'s α")
    rep._expect("gains.ultimate_bound", _as_float(g["ultimate_bound"]), gr.ultimate_bound,
                f"the gating {gate}'s ultimate bound, {gr.conclusion}")
    if kv is None:
        verdict, margin = Verdict.NO_GAINS, None
    else:
        margin = kv / ths[gate].value
        verdict = Verdict.PASS if exceeds(kv, ths[gate].value) else Verdict.FAIL
    rep._expect("verdict", cert.get("verdict"), verdict,
                f"k_v = {show(kv)} against {gate} = {show(ths[gate].value)}")
    rep._expect("margin", cert.get("margin"), margin, "k_v / gating threshold")

    comp = cert.get("comparison")
    if comp is not None:
        vals = {k: ths[k].value for k in THEOREM_KEYS.values()}
        rep._expect("comparison.values", _floats(comp.get("values", {})), vals)
        rep._expect("comparison.lowest", comp.get("lowest"), min(vals, key=lambda k: vals[k]))

    life = rob["k_life"]
    for row in cert.get("audit", []):
        q = row.get("quantity", "")
        if q in ("k_life", "k_1"):
            rep._expect(f"audit[{q}].consistent", row.get("consistent"), ths[q].value)
            rep._expect(f"audit[{q}].printed", row.get("printed"), ths[f"{q}_printed"].value)
        elif q.startswith("T_b"):
            s0 = 10.0 * life.ultimate_bound
            rep._expect(f"audit[{q}].consistent", row.get("consistent"),
                        life.reaching_time(mu, s0))
            rep._expect(f"audit[{q}].printed", row.get("printed"),
                        reaching_time_printed(life.alpha, mu, life.norm, s0))
    reaching = cert.get("reaching_time", {})
    rep._expect("reaching_time.theorem", reaching.get("theorem"), gate, "the gating theorem")
    for i, row in enumerate(reaching.get("table", [])):
        rep._expect(f"reaching_time.table[{i}].T_b", row.get("T_b"),
                    gr.reaching_time(mu, _as_float(row["s0_norm"])))


def _check_sampled(name: str, b: Mapping[str, Any], rep: VerifyReport) -> None:
    """Check a sampled bound's own consistency.

    Its value is the worse of sampled and refined, and sampled is no better than the Sobol
    running worst case (``history``) or the iid worst case it rests on. A bound proven over
    q (``proof``) has the proven bound as its value, which no sampled or refined value may
    beat (the artefact behind it is re-checked by ``verify --proof``).
    """
    sup = b.get("kind", "sup") == "sup"
    sampled = _as_float(b["sampled"])
    refined = b.get("refined")
    expected = sampled if refined is None else (
        max(sampled, _as_float(refined)) if sup else min(sampled, _as_float(refined)))
    proof = b.get("proof")
    if isinstance(proof, Mapping):
        stored_bound = proof.get("bound")  # null: not finite, the side of no information
        bound = (_as_float(stored_bound) if stored_bound is not None
                 else math.inf if sup else -math.inf)
        rep._expect(f"bounds.{name}.value", _as_float(b["value"]), bound, "the proven bound")
        beaten = bound < expected if sup else bound > expected
        if beaten and not math.isclose(bound, expected, rel_tol=PROOF_TOLERANCE):
            rep.mismatches.append(Mismatch(f"bounds.{name}.proof.bound", bound, expected,
                                           "a proven bound beaten by a value attained at a "
                                           "sampled or refined configuration: refuted"))
        return
    allowance = _as_float(b.get("fp_allowance", 0.0))
    if allowance < 0 or (allowance and sup):
        rep.mismatches.append(Mismatch(f"bounds.{name}.fp_allowance", allowance, None,
                                       "a rounding allowance only lowers a lower bound"))
    rep._expect(f"bounds.{name}.value", _as_float(b["value"]), expected - allowance,
                "the worse of its sampled and refined values"
                + (", less its rounding allowance" if allowance else ""))
    for label, ref in (("history", (b.get("history") or [[0, None]])[-1][1]),
                       ("iid_worst", b.get("iid_worst"))):
        if ref is None:
            continue
        ok = sampled >= _as_float(ref) if sup else sampled <= _as_float(ref)
        where = f"bounds.{name}.sampled"
        if ok:
            rep.checked.append(where)
        else:
            rep.mismatches.append(Mismatch(where, sampled, _as_float(ref),
                                           f"better than its own {label}, which it is the "
                                           "worst case of"))


def _as_float(v: Any) -> float:
    """A stored number: JSON numbers as they are, ``"inf"``/``"nan"`` text as floats."""
    if isinstance(v, bool):
        raise TypeError(f"{v!r} is not a number")
    return float(v)


def _floats(d: Mapping[str, Any]) -> dict[str, float]:
    return {k: _as_float(v) for k, v in d.items()}


__all__ = ["bound_values", "certificate_digest", "read_certificate",
           "recompute_thresholds", "seal", "verify", "verify_data"]
