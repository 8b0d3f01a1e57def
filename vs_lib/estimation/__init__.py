"""Estimation: the extended-state Kalman filter and the feature estimator the controllers ride on.

The ESKF of the paper's Eq. 12-17 is a pure step (:func:`eskf_step`, with :func:`filtered_estimate`) under a
stateful filter (:class:`ESKF`, whose own step is the fast path tested against them), with the feature predictor
between frames (:class:`FeaturePredictor`).
"""

from __future__ import annotations

from vs_lib.estimation.eskf import (ESKFParams, ESKF, FeaturePredictor, eskf_step, filtered_estimate, q_matrices,
    alpha_from, tuning, TUNINGS, TUNING_AS_PRINTED, TUNING_AUTHORS, TUNING_STEP_SCALED)
from vs_lib.estimation.feature_estimator import MODES, Estimate, FeatureEstimator

__all__ = ["ESKFParams", "ESKF", "FeaturePredictor", "eskf_step", "filtered_estimate", "q_matrices", "alpha_from",
    "tuning", "TUNINGS", "TUNING_AS_PRINTED", "TUNING_AUTHORS", "TUNING_STEP_SCALED", "MODES", "Estimate",
    "FeatureEstimator"]
