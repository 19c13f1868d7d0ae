"""The engine's ‖w‖ per configuration, and what is which column of its diagnostics.

Split out of :mod:`rctcert.bounds.engine` so that :meth:`BoundEngine.evaluate` can compute
only what a search needs (issue 13): ``w_max`` needs σ (``‖M⁻¹‖``) and ``‖ΔC‖`` from the
engine, then the norm inequality of theory.md and the Neumann split of
:mod:`rctcert.bounds.residual`, the smaller per configuration. The arithmetic is the one the
engine always did, moved here unchanged.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from rctcert.bounds.constants import W_KEYS
from rctcert.bounds.parameters import delta_g, delta_m_accel
from rctcert.bounds.residual import SPLIT_KEYS
from rctcert.dynamics.symbolic import christoffel


def w_values(engine: Any, bt: Any, m0: np.ndarray, mc: np.ndarray, dm0: np.ndarray,
             g0: np.ndarray, gc: np.ndarray, gamma_c: np.ndarray, payloads: list[Any],
             vals: dict[str, np.ndarray]) -> None:
    """Add ``w_max`` and its diagnostics (``_w_norm``, ``_w_terms``, ``_w_split``) to ``vals``.

    ``engine`` is the :class:`~rctcert.bounds.engine.BoundEngine`; ``vals`` must hold its
    ``Minv_max`` and ``dC_max`` at the same configurations; ``bt`` are the bodies' terms,
    ``m0``/``dm0``/``g0`` the nominal M, Ṁ and g, ``mc``/``gc``/``gamma_c`` the controller's.
    """
    n_q = len(m0)
    dma = delta_m_accel(engine, bt, m0 - mc, payloads)
    dg = delta_g(engine, bt, g0 - gc, payloads)
    vals["_w_norm"] = vals["Minv_max"] * (
        dma + vals["dC_max"] * engine.qd_dot_norm + dg + engine.friction_norm
    )
    vals["_w_terms"] = np.stack([dma, vals["dC_max"] * engine.qd_dot_norm, dg,
                                 np.full(n_q, engine.friction_norm)], axis=1)
    split, vals["_w_split"] = engine.residual.over_positions(
        m0=m0, dm_nom=m0 - mc, dg_nom=g0 - gc, mk=bt.M, gk=bt.g,
        gamma_b0=christoffel(dm0) - gamma_c, gamma_k=christoffel(bt.dM),
        payloads=payloads)
    vals["w_max"] = np.minimum(vals["_w_norm"], split)


def w_split_rows(norm: np.ndarray, split: np.ndarray) -> np.ndarray:
    """``(N, 6)`` rows for :func:`w_split`: norm-inequality value, split value, split parts."""
    return np.concatenate([norm[:, None], split.sum(axis=1)[:, None], split], axis=1)


def w_split(row: np.ndarray) -> dict[str, float]:
    """The two ‖w‖ bounds at one configuration and the split's parts (rad/s²)."""
    keys = ("norm inequality", "Neumann split", *SPLIT_KEYS)
    return {k: float(v) for k, v in zip(keys, row, strict=True)}


def w_terms(row: np.ndarray) -> dict[str, float]:
    """The four parts of the ‖w‖ bound at one configuration, by :data:`W_KEYS` name (N·m)."""
    return {k: float(v) for k, v in zip(W_KEYS, row, strict=True)}
