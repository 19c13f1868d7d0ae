"""``certify``: the library's entry point, the whole run exactly as ``rctcert check`` makes it.

    spec ─► cache lookup ─► check(): robot ─► samples of q ─► bounds ─► refine ─► thresholds
                                      ─► checks ─► certificate ─► seal ─► cache store

The command line parses its flags into a :class:`~rctcert.spec.Spec` and
:class:`~rctcert.options.CheckOptions`, calls :func:`certify` and renders the :class:`Run`;
a Python caller gets the same sealed certificate for the same inputs.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from rctcert.certificate import Certificate, cache, seal
from rctcert.options import CheckOptions, Resources
from rctcert.spec import Spec, load_spec

if TYPE_CHECKING:  # pragma: no cover
    from rctcert.check import Result

Progress = Callable[[str, int, int], None]
"""Called as ``progress(stage, done, total)`` during long stages."""


@dataclass(frozen=True)
class Run:
    """What :func:`certify` produced.

    Attributes:
        certificate: The sealed certificate (``digest`` set), as ``rctcert check`` writes it.
        result: The typed stage results (problem, samples, bounds, thresholds, timings);
            None when the certificate came from the cache.
        cached: True when nothing was recomputed.

    """

    certificate: Certificate
    result: Result | None
    cached: bool

    @property
    def verdict(self) -> str:
        """``pass``, ``fail`` or ``no-gains``."""
        return self.certificate.verdict

    @property
    def exit_code(self) -> int:
        """0 on pass or no gains, 1 on fail (as the command line)."""
        return self.certificate.exit_code

    def write(self, out_dir: str | os.PathLike[str]) -> Path:
        """Write ``certificate.json`` (and, for a proof, ``proof.npz``) into ``out_dir``.

        Returns the certificate's path. The proof artefact is written first, so that a
        certificate never names an artefact that is not there.
        """
        proofs = self.result.proofs if self.result is not None else None
        if proofs is not None:
            from rctcert.certificate.build import PROOF_FILE

            folder = Path(out_dir)
            folder.mkdir(parents=True, exist_ok=True)
            sha = proofs.write(folder / PROOF_FILE)
            if sha != self.certificate.data["proof"]["sha256"]:
                raise RuntimeError("the proof artefact's content changed after sealing")
        return self.certificate.write(Path(out_dir))


def certify(spec: Spec | str | os.PathLike[str], *, options: CheckOptions | None = None,
            overrides: Mapping[str, object] | None = None, command: str | None = None,
            use_cache: bool = True, progress: Progress | None = None,
            resources: Resources | None = None) -> Run:
    """Certify the gains a spec describes (or compute its thresholds), with caching.

    Args:
        spec: A loaded spec, or the path of a spec file.
        options: The heavier steps to run (default :class:`CheckOptions`).
        overrides: Values that take precedence over the spec file (``{"controller.kv":
            2e4}``), when ``spec`` is a path; a loaded spec has them applied already.
        command: The command line to record in the certificate.
        use_cache: Serve an unchanged run from the certificate cache
            (:func:`rctcert.certificate.cache.cache_dir`); False recomputes (and still stores).
        progress: Callback for long stages.
        resources: Workers or a Dask scheduler for ``options.prove`` (never changes the
            certificate). A proof run is not served from the cache (its artefact is not
            cached); it is computed each time.

    Raises:
        InputError: The spec or its robot is invalid (a failed certificate is a result).

    """
    if not isinstance(spec, Spec):
        spec = load_spec(spec, overrides)
    elif overrides:
        raise ValueError("overrides apply to a spec path; a loaded Spec has its own")
    opts = options or CheckOptions()
    key = cache.spec_cache_key(spec, {"options": dataclasses.asdict(opts)})
    use_cache = use_cache and not opts.prove
    hit = cache.lookup(key) if use_cache else None
    if hit is not None:
        return Run(Certificate(seal({**hit, "command": command})), None, True)
    from rctcert.check import check  # the numerical stack loads only on a miss

    result = check(spec, command=command, options=opts, progress=progress, resources=resources)
    cert = Certificate(seal(result.certificate.data))
    if not opts.prove:
        try:
            cache.store(key, cert.data)
        except OSError:  # a read-only cache only costs the next run its time
            pass
    return Run(cert, result, False)


__all__ = ["Run", "certify"]
