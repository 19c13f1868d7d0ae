"""Names a package re-exports, imported on first use (PEP 562).

A package's ``__init__`` that imported its submodules eagerly would make ``import rctcert``
(and the command line's start-up, and a cache hit) load pinocchio, CasADi and SciPy.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from importlib import import_module
from typing import Any


def exports(package: str, where: Mapping[str, str]) -> Callable[[str], Any]:
    """A module ``__getattr__`` that serves each name of ``where`` from its module.

    Args:
        package: The package's ``__name__`` (for the error message).
        where: Exported name -> the module that defines it.

    """
    def __getattr__(name: str) -> Any:
        if name in where:
            return getattr(import_module(where[name]), name)
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    return __getattr__


__all__ = ["exports"]
