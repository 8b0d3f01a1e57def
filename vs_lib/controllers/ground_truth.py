"""Reference controllers that fly from the true state: the ground truth, a hover, and the ground truth with an estimator riding along.

* ``"truth"`` (:class:`GroundTruthController`): flies along the pipe from the
  *true* position and the known pipeline geometry, with no camera at all. It
  proves the simulator end to end and gives an upper bound on what any
  vision-based controller can do on a track.
* ``"hover"`` (:class:`HoverController`): constant hover thrust and zero rates;
  used by the speed benchmark.
* :class:`EstimatingTruthController`: the ground truth flying, with a
  :class:`~vs_lib.estimation.FeatureEstimator` riding along, so that
  estimators can be compared on identical flights.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from vs_lib.estimation.eskf import ESKFParams
from vs_lib.estimation.feature_estimator import FeatureEstimator
from vs_lib.vehicle.commands import CtbrCommand, VelocityCommand


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


@dataclasses.dataclass(frozen=True)
class GroundTruthGains:
    """Gains of :class:`GroundTruthController`.

    Attributes
    ----------
    k_lateral : float
        Lateral position gain, 1/s (> 0).
    k_height : float
        Height gain, 1/s (> 0).
    k_yaw : float
        Heading gain, 1/s (> 0).
    max_speed : float
        Bound on the commanded speed, m/s (> 0).
    """

    k_lateral: float = 0.8
    k_height: float = 0.8
    k_yaw: float = 1.0
    max_speed: float = 2.0

    def __post_init__(self):
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"GroundTruthGains.{f.name} must be > 0, got {v}")


class GroundTruthController:
    """Follows the pipe's axis at ``v_hd`` from the true position (velocity interface).

    The command is the axis tangent times ``v_hd`` (so it climbs with the
    slope), plus proportional corrections of the lateral offset and of the
    height above the axis towards ``scenario.start_height``, and a yaw rate
    that turns the heading onto the pipe's.
    """

    name = "truth"

    def __init__(self, gains: GroundTruthGains | None = None):
        self.gains = gains or GroundTruthGains()

    def reset(self, scenario) -> None:
        self._pipe = scenario.pipeline
        self._v_hd = scenario.v_hd
        self._h_d = scenario.start_height
        self._s = scenario.start_s

    def update(self, t, meas, image) -> VelocityCommand:
        g = self.gains
        s, q, tangent, _ = self._pipe.nearest(meas.p, self._s)
        self._s = s
        rel = meas.p - q
        th = math.atan2(tangent[1], tangent[0])
        left = np.array([-math.sin(th), math.cos(th), 0.0])
        lateral = float(left @ rel)
        v = self._v_hd * tangent - g.k_lateral * lateral * left
        v[2] += g.k_height * (self._h_d - rel[2])
        speed = float(np.linalg.norm(v))
        if speed > g.max_speed:
            v *= g.max_speed / speed
        yaw_rate = g.k_yaw * _wrap(th - meas.psi[2])
        return VelocityCommand(v=v, yaw_rate=yaw_rate)


class HoverController:
    """Hover thrust ``m g`` (the controller's belief, without the thrust-map error) and zero rates."""

    name = "hover"

    def reset(self, scenario) -> None:
        self._c = scenario.vehicle.mass * 9.81

    def update(self, t, meas, image) -> CtbrCommand:
        return CtbrCommand(c=self._c, omega=np.zeros(3))


class EstimatingTruthController:
    """The ground-truth controller flying, with a :class:`FeatureEstimator` riding along.

    It logs the estimate (``chi_hat_*``, ``d_hat_*``) so that estimators can be
    compared on identical flights.
    """

    def __init__(self, mode: str = "eskf-pre", params: ESKFParams | None = None):
        self.name = f"truth+{mode}"
        self._truth = GroundTruthController()
        self.estimator = FeatureEstimator(mode, params)
        self._est = None

    def reset(self, scenario) -> None:
        self._truth.reset(scenario)
        self.estimator.reset(scenario)
        self._est = None

    def update(self, t, meas, image):
        self._est = self.estimator.update(t, meas, image)
        return self._truth.update(t, meas, image)

    def diagnostics(self) -> dict:
        """``chi_hat_theta``, ``chi_hat_r``, ``d_hat_0..4`` and the filter's variances ``P_theta``, ``P_r``.

        ``P_theta``, ``P_r`` are the filtered covariance's ``P[0, 0]`` (rad^2) and
        ``P[1, 1]`` (normalized^2): the bound on the variance of the estimate just logged
        (NaN in ``"hold"`` mode, which runs no filter, and before the first frame).
        """
        e = self._est
        nan = math.nan
        if e is None:
            return {"chi_hat_theta": nan, "chi_hat_r": nan, **{f"d_hat_{i}": nan for i in range(5)},
                    "P_theta": nan, "P_r": nan}
        P = self.estimator.eskf.P_filt if self.estimator.eskf.P is not None else None
        if self.estimator.mode == "hold" or P is None:
            p_th = p_r = nan
        else:
            p_th, p_r = float(P[0, 0]), float(P[1, 1])
        return {"chi_hat_theta": e.chi[0], "chi_hat_r": e.chi[1],
                **{f"d_hat_{i}": e.d_hat[i] for i in range(5)}, "P_theta": p_th, "P_r": p_r}
