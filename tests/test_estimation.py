"""Feature estimation in the loop: ESKF-PRE against holding the last frame, on identical flights."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vs_lib import sim
from vs_lib.controllers.ground_truth import EstimatingTruthController
from vs_lib.estimation.feature_estimator import FeatureEstimator
from vs_lib.sensing.sensors import CameraSensorParams
from vs_lib.sim import scenarios


def _chi_rmse(log):
    ok = np.isfinite(log.chi_true[:, 0]) & np.isfinite(log.diagnostics["chi_hat_theta"])
    e_th = log.diagnostics["chi_hat_theta"][ok] - log.chi_true[ok, 0]
    e_r = log.diagnostics["chi_hat_r"][ok] - log.chi_true[ok, 1]
    return math.sqrt(np.mean(e_th**2)), math.sqrt(np.mean(e_r**2))


@pytest.mark.parametrize("rate_hz,sigma2", [(5.0, 0.001), (15.0, 0.01)])
def test_eskf_pre_beats_holding_the_last_frame(rate_hz, sigma2):
    """With noisy frames (the noise on chi too), the filter's estimate beats holding the last noisy frame."""
    sc = scenarios.paper_sim(sigma2=sigma2, noise_placement="state+chi", camera_rate_hz=rate_hz, t_max=20.0)
    hold = _chi_rmse(sim.run(sc, EstimatingTruthController("hold"), seed=3).log)
    pre = _chi_rmse(sim.run(sc, EstimatingTruthController("eskf-pre"), seed=3).log)
    assert pre[0] < hold[0] and pre[1] < hold[1], (pre, hold)


def test_outliers_are_gated():
    # gross false edges (as in the paper's Fig. 10); with Table II's R0 = 0.01 the 99.9 % gate
    # only sees jumps of more than about 0.37 rad in theta or in r
    sc = scenarios.paper_sim(camera_sensor=CameraSensorParams(p_outlier=0.2, outlier_shift_px=300.0), t_max=15.0)
    ctrl = EstimatingTruthController("eskf-pre")
    res = sim.run(sc, ctrl, seed=1)
    assert res.metrics["frames_outlier"] > 20
    assert ctrl.estimator.n_rejected >= 0.5 * res.metrics["frames_outlier"]
    hold = EstimatingTruthController("hold")
    res_hold = sim.run(sc, hold, seed=1)
    assert _chi_rmse(res.log)[1] < 0.7 * _chi_rmse(res_hold.log)[1]


def test_unknown_mode():
    with pytest.raises(ValueError, match="mode must be one of"):
        FeatureEstimator("kalman")
