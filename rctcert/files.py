"""Writing output files so that a reader never sees half of one.

A CI step may read ``certificate.json``, ``report.html`` or a JUnit file while (or after)
a run is interrupted. :func:`write_atomic` writes a temporary file in the same folder,
flushes it to disk, then renames it over the target with :func:`os.replace`, which is
atomic on POSIX and Windows within one file system: the target is either the old file or
the new one, never a mixture.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path


def write_atomic(path: str | os.PathLike[str], text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically; return the path.

    Raises:
        OSError: The folder is not writable (nothing is left behind).

    """
    target = Path(path)
    fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}-", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return target


__all__ = ["write_atomic"]


def cache_root() -> Path:
    """The one root of rctcert's caches: ``$RCTCERT_CACHE``, else ``~/.cache/rctcert``.

    Compiled models live in ``compiled/`` under it (:func:`rctcert.native.build.cache_dir`),
    certificates in ``certificates/`` (:func:`rctcert.certificate.cache.cache_dir`).
    """
    return Path(os.environ.get("RCTCERT_CACHE") or Path.home() / ".cache" / "rctcert")

