"""Shared, generic fixtures for the rctcert tests."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest
from typer.testing import CliRunner, Result

REPO_ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="session", autouse=True)
def _one_blas_thread():
    """The tests run as the command line does: one BLAS thread (rctcert/threads.py)."""
    from rctcert.threads import one_blas_thread

    with one_blas_thread():
        yield


@pytest.fixture(scope="session")
def repo_root() -> Path:
    """The repository checkout (holds ``specs/`` and ``rctcert/``)."""
    return REPO_ROOT


@pytest.fixture(scope="session")
def specs_dir(repo_root: Path) -> Path:
    """The shipped example specs."""
    return repo_root / "specs"


@pytest.fixture
def cli() -> Callable[..., Result]:
    """Run the ``rctcert`` typer app in-process: ``cli("check", "x.toml", "-q")``.

    Arguments may be strings or paths. Exceptions are caught by the runner (they show up
    as ``result.exception``), so a test can tell a clean exit from an escaped error.
    """
    from rctcert.cli import app

    runner = CliRunner()

    def invoke(*args: str | Path, input: str | None = None) -> Result:
        return runner.invoke(app, [str(a) for a in args], input=input)

    return invoke


@pytest.fixture(autouse=True, scope="session")
def _isolated_certificate_cache(tmp_path_factory: pytest.TempPathFactory) -> None:
    """Tests never read certificates cached by earlier runs or by the user.

    Compiled models (``$RCTCERT_CACHE/compiled``) are keyed by their source and stay shared.
    """
    import os

    os.environ["RCTCERT_CERT_CACHE"] = str(tmp_path_factory.mktemp("certificates"))
