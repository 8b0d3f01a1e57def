"""Reference solutions of notebook 05 (the ESKF's predictor-form gain, Eq. 15, and its covariance bound)."""

import numpy as np


def gain(A, P, R, alpha):
    from vs_lib.estimation.eskf import C_BAR
    S = C_BAR @ P @ C_BAR.T + R / (1 + alpha)
    return -A @ P @ C_BAR.T @ np.linalg.inv(S)


def cov_update(A, P, R, alpha):
    from vs_lib.estimation.eskf import C_BAR
    K = -A @ P @ C_BAR.T @ np.linalg.inv(C_BAR @ P @ C_BAR.T + R / (1 + alpha))
    AKC = A + K @ C_BAR
    return (1 + alpha) * AKC @ P @ AKC.T + K @ R @ K.T


SOLUTIONS = {"kalman-gain": gain, "covariance-update": cov_update}
