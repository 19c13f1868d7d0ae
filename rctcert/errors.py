"""The one exception type rctcert raises for bad input.

The library raises :class:`InputError`; only the command line turns it into exit code 2.
A failed certificate is a result, never an exception.
"""

from __future__ import annotations


class InputError(Exception):
    """Bad input: a broken URDF, an unknown or invalid spec key, an impossible value.

    The message is one paragraph that names the file, the element or key, the bad value
    and the fix, so that the command line can print it as it is.

    Attributes:
        source: The file (or other origin) the bad input came from, if known.
        where: The element or key path inside it, e.g. ``joint 'elbow' <limit>`` or
            ``[region].q_min``.

    """

    def __init__(self, message: str, *, source: str | None = None, where: str | None = None):
        super().__init__(message)
        self.source = source
        self.where = where

    def __str__(self) -> str:
        msg = super().__str__()
        prefix = ""
        if self.source:
            prefix += f"{self.source}: "
        if self.where and not msg.startswith(self.where):
            prefix += f"{self.where}: "
        return prefix + msg
