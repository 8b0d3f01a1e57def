"""Estimation: the ESKF of Eq. 12-17 (a pure step and a stateful filter, with the feature predictor) and the feature estimator the controllers ride on.
"""

from __future__ import annotations

from vs_lib.estimation.eskf import (ESKFParams, ESKF, FeaturePredictor, eskf_step, q_matrices, alpha_from,
    tuning, TUNINGS, TUNING_AS_PRINTED, TUNING_AUTHORS, TUNING_STEP_SCALED)
from vs_lib.estimation.feature_estimator import MODES, Estimate, FeatureEstimator

__all__ = ["ESKFParams", "ESKF", "FeaturePredictor", "eskf_step", "q_matrices", "alpha_from", "tuning",
    "TUNINGS", "TUNING_AS_PRINTED", "TUNING_AUTHORS", "TUNING_STEP_SCALED", "MODES", "Estimate",
    "FeatureEstimator"]
