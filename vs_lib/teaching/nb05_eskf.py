"""The exercises of notebook 05 (notebooks/05_eskf.ipynb): the ESKF's gain and covariance bound.

``kalman-gain`` writes the predictor-form gain (Eq. 15) and
``covariance-update`` the covariance bound; both are checked against one
step of :func:`vs_lib.estimation.eskf.eskf_step` on seeded random inputs.
Importing this module registers them with :mod:`vs_lib.teaching.exercises`.
"""

from __future__ import annotations

import numpy as np

from vs_lib.estimation.eskf import C_BAR, NX_BAR, NY, eskf_step
from vs_lib.teaching.exercises import Exercise, _compare, _rng, register


def _eskf_samples(rng, n=4):
    out = []
    for _ in range(n):
        A = np.eye(NX_BAR) + 0.01 * rng.normal(size=(NX_BAR, NX_BAR))
        M = rng.normal(size=(NX_BAR, NX_BAR))
        P = M @ M.T + np.eye(NX_BAR)
        R = np.diag(rng.uniform(0.01, 0.1, NY))
        out.append((A, P, R, float(rng.uniform(0.0, 0.5))))
    return out


def _gain_ref(A, P, R, alpha):
    S = C_BAR @ P @ C_BAR.T + R / (1 + alpha)
    return -A @ P @ C_BAR.T @ np.linalg.inv(S)


def _check_kalman_gain(fn):
    samples = _eskf_samples(_rng("kalman-gain"))

    def ref(A, P, R, alpha):       # the library's gain, from one step of eskf_step
        z = np.zeros(A.shape[0])
        _, _, K = eskf_step(z, P, np.zeros(R.shape[0]), np.zeros(4), A, np.zeros((A.shape[0], 4)), z, R,
                            np.zeros_like(P), np.zeros_like(P), alpha)
        return K
    mistakes = [("R instead of R / (1 + alpha)", lambda A, P, R, a: _gain_ref(A, P, R, 0.0)),
                ("the filter-form gain P C^T S^-1 (without -A)",
                 lambda A, P, R, a: P @ C_BAR.T @ np.linalg.inv(C_BAR @ P @ C_BAR.T + R / (1 + a))),
                ("+A instead of -A", lambda A, P, R, a: -_gain_ref(A, P, R, a))]
    return _compare(fn, ref, samples, ("A", "P", "R", "alpha"), tol=1e-8, mistakes=mistakes)


register(Exercise(
    "kalman-gain", "05_eskf", "ESKF",
    "Write gain(A, P, R, alpha) -> K (10, 5): the ESKF's predictor-form gain "
    "K = -A P C^T (C P C^T + R / (1 + alpha))^-1 with C = [I5 0] (Eq. 15).",
    "C = vs_lib.estimation.eskf.C_BAR picks the measured part [chi; v] of the state; mind the sign and the 1 + alpha.",
    _check_kalman_gain, points=2,
    forbidden=("vs_lib.estimation.eskf.eskf_step", "vs_lib.estimation.eskf._eskf_step",
               "vs_lib.estimation.eskf.filtered_estimate", "vs_lib.estimation.eskf._filtered_estimate")))


def _cov_ref(A, P, R, alpha):
    K = _gain_ref(A, P, R, alpha)
    AKC = A + K @ C_BAR
    return (1 + alpha) * AKC @ P @ AKC.T + K @ R @ K.T


def _check_covariance(fn):
    samples = _eskf_samples(_rng("covariance-update"))

    def ref(A, P, R, alpha):
        z = np.zeros(A.shape[0])
        _, Pn, _ = eskf_step(z, P, np.zeros(R.shape[0]), np.zeros(4), A, np.zeros((A.shape[0], 4)), z, R,
                             np.zeros_like(P), np.zeros_like(P), alpha)
        return Pn

    def no_inflation(A, P, R, a):
        K = _gain_ref(A, P, R, a)
        AKC = A + K @ C_BAR
        return AKC @ P @ AKC.T + K @ R @ K.T

    def no_krk(A, P, R, a):
        K = _gain_ref(A, P, R, a)
        AKC = A + K @ C_BAR
        return (1 + a) * AKC @ P @ AKC.T
    mistakes = [("the factor (1 + alpha) left out", no_inflation), ("the K R K^T term left out", no_krk)]
    return _compare(fn, ref, samples, ("A", "P", "R", "alpha"), tol=1e-8, mistakes=mistakes)


register(Exercise(
    "covariance-update", "05_eskf", "ESKF",
    "Write cov_update(A, P, R, alpha) -> P_next (10, 10): the ESKF's covariance bound "
    "(1 + alpha)(A + K C) P (A + K C)^T + K R K^T with the gain K of the previous exercise (Q1 = Q2 = 0 here).",
    "this is the Joseph form: it stays symmetric positive definite whatever the gain.",
    _check_covariance, points=2,
    forbidden=("vs_lib.estimation.eskf.eskf_step", "vs_lib.estimation.eskf._eskf_step")))
