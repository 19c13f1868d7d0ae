"""rctcert: certify the gains of robust computed-torque controllers.

The library entry point is :func:`certify`::

    from rctcert import certify, load_spec
    run = certify(load_spec("specs/ur5.toml"))
    run.certificate.verdict, run.certificate.data["thresholds"]["k_relax"]["value"]

It runs the whole pipeline exactly as ``rctcert check`` does (cache and seal included) and
returns a :class:`Run`: the sealed :class:`Certificate` and the typed stage results
(``rctcert.check.check`` is the same pipeline without cache and seal). Bad input raises
:class:`InputError`. The names are imported on first use, so that
``import rctcert`` (and the command line's start-up) does not load the numerical stack.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from rctcert.lazy import exports

__version__ = "0.1.0"

_EXPORTS = {
    "certify": "rctcert.pipeline",
    "Run": "rctcert.pipeline",
    "load_spec": "rctcert.spec",
    "Spec": "rctcert.spec",
    "Certificate": "rctcert.certificate",
    "InputError": "rctcert.errors",
    "CheckOptions": "rctcert.options",
}

if TYPE_CHECKING:  # pragma: no cover
    from rctcert.certificate import Certificate
    from rctcert.errors import InputError
    from rctcert.options import CheckOptions
    from rctcert.pipeline import Run, certify
    from rctcert.spec import Spec, load_spec


__getattr__ = exports(__name__, _EXPORTS)


__all__ = ["Certificate", "CheckOptions", "InputError", "Run", "Spec", "__version__", "certify",
           "load_spec"]
