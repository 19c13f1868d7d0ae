"""rctcert: certify the gains of robust computed-torque controllers."""

from __future__ import annotations

__version__ = "0.1.0"
