"""Health checks of the ESKF: is the estimate still a belief worth flying on?

The ESKF of Eq. (12)-(15) has no check of its own: fed frames that are all
outliers, its estimate can run off to 1e134 and its covariance lose
symmetry and sign within a second. :func:`filter_problem` is the check run
after every filter step; :func:`pseudo_measurement_nis` is the gate on the
predicted feature of Eq. (16) before it becomes a pseudo-measurement
(Eq. 17). On a problem, :class:`vs_lib.estimation.feature_estimator.FeatureEstimator`
drops the filter and restarts it from the next reliable frame, and the
controller's failsafe holds meanwhile
(:mod:`vs_lib.controllers.failsafe`).

Choices (the paper has no health check): the bounds below are wide enough
that no nominal mission comes near them (the nominal trace of ``P`` stays
below the initial trace ``tr P0 = 7.5``; the pseudo-measurement NIS below
1), and tight enough that a divergence is caught within a few steps, long
before a float overflows.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from vs_lib import validation as check
from vs_lib.estimation.eskf import D, V, nis_2x2
from vs_lib.model import state as S

#: chi-square quantile of 2 degrees of freedom at 1 - 1e-9: a pseudo-measurement beyond it is no measurement.
GATE_CHI2_2DOF_1E9 = -2.0 * math.log(1e-9)


@dataclasses.dataclass(frozen=True)
class HealthParams:
    """Bounds of the filter's health checks.

    Attributes
    ----------
    max_trace_P : float
        Largest trace of the covariance (mixed units, as ``P`` is), > 0.
    max_asymmetry : float
        Largest ``max|P - P^T| / max|P|``, >= 0 (a few round-offs are fine).
    max_abs_r : float
        Largest ``|r|`` of the estimate (normalized; the image spans about +-1), > 0.
    max_abs_d : float
        Largest entry of ``|d_hat|`` (rad/s on the feature channels, m/s^2 on the velocity ones), > 0.
    max_speed : float
        Largest estimated speed, m/s (> 0).
    pseudo_gate_chi2 : float
        NIS gate on a predicted feature (2 dof) against the filter's prior, > 0 (``inf`` disables it).
    width_gate : float
        Largest ``|ln(rho / rho_last)|`` (and the same of ``rho_f``) of a fresh frame
        against the last accepted one, >= 0, plus ``width_rate`` per second since it.
        The default 0.4 (+49 %, -33 %) takes the small vehicle's 80 px false
        edges on a 300 px pipe (about 27 %) as before and rejects the 150 px and
        larger ones, whose depth (Eq. 6) would be half or double the truth.
    width_rate : float
        Allowed growth of that bound, 1/s (>= 0): a climb of 0.5 m/s at 2 m
        changes the width by 25 % per second.
    """

    max_trace_P: float = 1e3
    max_asymmetry: float = 1e-6
    max_abs_r: float = 10.0
    max_abs_d: float = 1e3
    max_speed: float = 50.0
    pseudo_gate_chi2: float = GATE_CHI2_2DOF_1E9
    width_gate: float = 0.4
    width_rate: float = 1.0

    def __post_init__(self):
        C = "HealthParams"
        for name in ("max_trace_P", "max_abs_r", "max_abs_d", "max_speed"):
            check.positive(C, name, getattr(self, name), types=(int, float))
        for name in ("max_asymmetry", "width_gate", "width_rate"):
            check.nonnegative(C, name, getattr(self, name), types=(int, float))
        if self.pseudo_gate_chi2 != math.inf:
            check.positive(C, "pseudo_gate_chi2", self.pseudo_gate_chi2, types=(int, float),
                           what="a finite number or inf")


def filter_problem(x, P, params: HealthParams) -> str | None:
    """What is wrong with an ESKF state, or None when it is healthy.

    Parameters
    ----------
    x : ndarray (10,)
        ``[theta, r, v (3), d_hat (5)]``, rad, normalized, m/s, rad/s and m/s^2.
    P : ndarray (10, 10)
        Its covariance.
    params : HealthParams

    Returns
    -------
    str or None
        E.g. ``"non-finite estimate"``, ``"covariance trace 3.2e+05 > 1e+03"``.
    """
    xs = np.asarray(x, dtype=float).tolist()      # the checks on x are on ten Python floats
    if not all(map(math.isfinite, xs)):
        return "non-finite estimate"
    P = np.asarray(P, dtype=float)
    if not np.isfinite(P).all():
        return "non-finite covariance"
    diag = P.diagonal().tolist()
    d_min = min(diag)
    if d_min <= 0.0:
        return f"covariance diagonal not positive (min {d_min:.3g})"
    tr = sum(diag)
    if tr > params.max_trace_P:
        return f"covariance trace {tr:.3g} > {params.max_trace_P:g}"
    if P.tobytes() != P.T.tobytes():     # not symmetric to the last bit (the filter's own P is): how far off?
        asym = float(np.abs(P - P.T).max()) / float(np.abs(P).max())
        if asym > params.max_asymmetry:
            return f"covariance not symmetric (relative asymmetry {asym:.3g} > {params.max_asymmetry:g})"
    r = abs(xs[S.R])
    if r > params.max_abs_r:
        return f"|r| estimate {r:.3g} > {params.max_abs_r:g}"
    vx, vy, vz = xs[V]
    speed = math.sqrt(vx * vx + vy * vy + vz * vz)
    if speed > params.max_speed:
        return f"speed estimate {speed:.3g} m/s > {params.max_speed:g} m/s"
    d = max(map(abs, xs[D]))
    if d > params.max_abs_d:
        return f"|d_hat| {d:.3g} > {params.max_abs_d:g}"
    return None


def width_consistent(rho, rho_f, rho_last, rho_f_last, dt: float, params: HealthParams) -> bool:
    """True when a frame's widths ``rho``, ``rho_f`` (px) agree with the last accepted ones after ``dt`` s.

    The bound is ``params.width_gate + params.width_rate * dt`` on ``|ln(rho / rho_last)|``
    and on the same of the front row.
    """
    bound = params.width_gate + params.width_rate * max(0.0, dt)
    for a, b in ((rho, rho_last), (rho_f, rho_f_last)):
        if not (a > 0 and b > 0 and abs(math.log(a / b)) <= bound):
            return False
    return True


def pseudo_measurement_nis(chi_pred, chi_prior, P_chi, R_chi) -> float:
    """NIS (2 dof) of a predicted feature ``chi_pred`` (2,) against the prior ``chi_prior`` (2,).

    ``P_chi`` (2, 2) is the prior's covariance and ``R_chi`` (2, 2) the
    pseudo-measurement's (``R1`` on chi, Eq. 17); ``inf`` when the innovation
    is not finite or its covariance singular (:func:`vs_lib.estimation.eskf.nis_2x2`).
    """
    p0, p1 = np.asarray(chi_pred, dtype=float).tolist()
    q0, q1 = np.asarray(chi_prior, dtype=float).tolist()
    e0, e1 = p0 - q0, p1 - q1
    if not (math.isfinite(e0) and math.isfinite(e1)):
        return math.inf
    (a00, a01), (a10, a11) = np.asarray(P_chi, dtype=float).tolist()
    (b00, b01), (b10, b11) = np.asarray(R_chi, dtype=float).tolist()
    try:
        return nis_2x2(e0, e1, a00 + b00, a01 + b01, a10 + b10, a11 + b11)
    except np.linalg.LinAlgError:
        return math.inf
