"""One closed-loop run's record: its time series and checks, and how it is saved.

:class:`Trace` is what :func:`rctcert.checks.simulate.run_scenario` returns; it writes
itself as ``.npz`` (arrays plus the checks as JSON) or as CSV (one row per output time).
"""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np


@dataclass
class Trace:
    """One closed-loop run: arrays over the output times, and its checks.

    Attributes:
        t: Times (s).
        q, qdot: The real robot's state (T, n).
        qd: Desired positions (T, n).
        e, edot: Tracking error and its rate (T, n).
        s: ``ė + L e`` (T, n).
        L_ratio: ``‖L(t) − μI‖/μ`` (T,).
        cor2_eig: ``λmax(sym(M L − k_v M_c + C_c))`` (T,), kg·m²/s.
        s_norm: ``‖s(t)‖`` (T,).
        tau: Controller torque (T, n).
        s_measure: What the ultimate bound is checked on (T,), rad/s: ``‖s‖`` for the
            living choice, ``‖M_c^½ s‖/√σ_c`` for the relaxed and original theorems.
        checks: The run's verdicts and margins (see :func:`run_scenario`).
        scenario: What the run was drawn from.

    """

    t: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    qd: np.ndarray
    e: np.ndarray
    edot: np.ndarray
    s: np.ndarray
    L_ratio: np.ndarray
    cor2_eig: np.ndarray
    s_norm: np.ndarray
    tau: np.ndarray
    s_measure: np.ndarray
    checks: dict[str, Any] = field(default_factory=dict)
    scenario: dict[str, Any] = field(default_factory=dict)

    ARRAYS = ("t", "q", "qdot", "qd", "e", "edot", "s", "L_ratio", "cor2_eig", "s_norm", "tau",
              "s_measure")

    @property
    def passed(self) -> bool:
        """All checks of the run passed."""
        return bool(self.checks.get("passed", False))

    def arrays(self) -> dict[str, np.ndarray]:
        """The time series by name."""
        return {k: getattr(self, k) for k in self.ARRAYS}

    def save_npz(self, path: str | Path) -> Path:
        """Write the arrays (and the checks as JSON text) to a ``.npz`` file."""
        path = Path(path)
        arrays: dict[str, Any] = dict(self.arrays())
        arrays["meta"] = np.array(json.dumps({"checks": self.checks, "scenario": self.scenario}))
        np.savez_compressed(path, **arrays)
        return path

    def save_csv(self, path: str | Path) -> Path:
        """Write one row per output time, one column per scalar (``e_0``, ``e_1``, ...)."""
        path = Path(path)
        cols: list[tuple[str, np.ndarray]] = []
        for name, arr in self.arrays().items():
            if arr.ndim == 1:
                cols.append((name, arr))
            else:
                cols.extend((f"{name}_{j}", arr[:, j]) for j in range(arr.shape[1]))
        with path.open("w", newline="", encoding="utf-8") as fh:
            writer = csv.writer(fh)
            writer.writerow([c for c, _ in cols])
            for i in range(len(self.t)):
                writer.writerow([repr(float(a[i])) for _, a in cols])
        return path



__all__ = ["Trace"]
