"""Estimation: the ESKF of Eq. 12-17 (a pure step and a stateful filter, with the feature predictor) and the feature estimator the controllers ride on.
"""

from vs_lib.estimation.eskf import (NX_BAR, NY, C_BAR, GATE_CHI2_2DOF_999, q_matrices, alpha_from, eskf_step, ESKFParams, TUNING_AS_PRINTED, TUNING_AUTHORS, TUNING_STEP_SCALED, TUNINGS, tuning, FeaturePredictor, ESKF)
from vs_lib.estimation.feature_estimator import (MODES, Estimate, FeatureEstimator)
