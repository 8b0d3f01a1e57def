"""Estimate errors of a logged mission: the estimated line feature against the true one.

One definition serves every notebook, panel and figure: the error of the
logged estimate ``chi_hat`` (``diagnostics["chi_hat_theta"]``,
``["chi_hat_r"]``, logged by the VMPC controllers and by
:class:`vs_lib.controllers.EstimatingTruthController`) against the
ground-truth feature ``chi_true`` of the exact silhouette (Eq. 5), and its
RMSE over the ticks where both exist: the estimate starts with the first
reliable frame, the truth needs a full view of the pipe.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np


class EstimateRMSE(NamedTuple):
    """RMSE of the estimated feature, per channel.

    Attributes
    ----------
    theta : float
        RMSE of ``theta_hat - theta``, rad (NaN when no tick qualifies).
    r : float
        RMSE of ``r_hat - r``, normalized image units (NaN when no tick qualifies).
    n : int
        Number of ticks it is taken over.
    """

    theta: float
    r: float
    n: int


def estimate_error(log) -> np.ndarray:
    """Signed error ``chi_hat - chi_true`` (K, 2) of a logged mission: theta (rad), r (normalized).

    NaN where the estimate or the truth is undefined.

    Parameters
    ----------
    log : vs_lib.sim.Log
        With ``diagnostics["chi_hat_theta"]`` and ``["chi_hat_r"]``.

    Raises
    ------
    ValueError
        When the log holds no estimate, naming what is missing.
    """
    dg = getattr(log, "diagnostics", None)
    have = sorted(dg) if isinstance(dg, dict) else []
    missing = [k for k in ("chi_hat_theta", "chi_hat_r") if k not in have]
    if missing:
        raise ValueError(f"the log has no estimate ({', '.join(missing)} missing from log.diagnostics, which has "
                         f"{have}); fly a controller that logs chi_hat, e.g. "
                         "vs_lib.controllers.EstimatingTruthController")
    chi_hat = np.column_stack([np.asarray(dg["chi_hat_theta"], float), np.asarray(dg["chi_hat_r"], float)])
    return chi_hat - log.chi_true


def estimate_rmse(log, t_from: float = 0.0) -> EstimateRMSE:
    """RMSE of the estimate against the truth over the ticks from ``t_from`` s where both exist.

    Parameters
    ----------
    log : vs_lib.sim.Log
        With ``diagnostics["chi_hat_theta"]`` and ``["chi_hat_r"]``.
    t_from : float
        First time counted, s.

    Returns
    -------
    EstimateRMSE
        ``(theta rad, r normalized, n ticks)``; NaN RMSEs when no tick qualifies.
    """
    err = estimate_error(log)
    ok = np.isfinite(err).all(axis=1) & (np.asarray(log.t) >= t_from)
    if not ok.any():
        return EstimateRMSE(math.nan, math.nan, 0)
    rms = np.sqrt(np.mean(err[ok] ** 2, axis=0))
    return EstimateRMSE(float(rms[0]), float(rms[1]), int(ok.sum()))
