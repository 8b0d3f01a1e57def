"""The exercises of notebook 05 (notebooks/05_eskf.ipynb): the ESKF's gain and covariance bound.

``kalman-gain`` writes the predictor-form gain (Eq. 15) and
``covariance-update`` the covariance bound; both are checked against one
step of :func:`vs_lib.estimation.eskf.eskf_step` on seeded random inputs, and
the typical mistakes are that step with altered inputs (``alpha = 0``,
``A = -I``) or simple transformations of its result. Importing this module
registers them with :mod:`vs_lib.teaching.exercises`.
"""

from __future__ import annotations

import numpy as np

from vs_lib.estimation.eskf import NX_BAR, NY, eskf_step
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


def _step(A, P, R, alpha):
    """``(P_next, K)`` of one step of the library's :func:`eskf_step` with Q1 = Q2 = 0 (the state part unused)."""
    z = np.zeros(A.shape[0])
    _, P_next, K = eskf_step(z, P, np.zeros(R.shape[0]), np.zeros(4), A, np.zeros((A.shape[0], 4)), z, R,
                             np.zeros_like(P), np.zeros_like(P), alpha)
    return P_next, K


def _lib_gain(A, P, R, alpha):
    return _step(A, P, R, alpha)[1]


def _lib_cov(A, P, R, alpha):
    return _step(A, P, R, alpha)[0]


def _check_kalman_gain(fn):
    samples = _eskf_samples(_rng("kalman-gain"))
    eye = np.eye(NX_BAR)
    mistakes = [("R instead of R / (1 + alpha)", lambda A, P, R, a: _lib_gain(A, P, R, 0.0)),
                # the gain is linear in A: with A = -I it is the filter-form gain P C^T S^-1
                ("the filter-form gain P C^T S^-1 (without -A)", lambda A, P, R, a: _lib_gain(-eye, P, R, a)),
                ("+A instead of -A", lambda A, P, R, a: -_lib_gain(A, P, R, a))]
    return _compare(fn, _lib_gain, samples, ("A", "P", "R", "alpha"), tol=1e-8, mistakes=mistakes)


register(Exercise(
    "kalman-gain", "05_eskf", "ESKF",
    "Write gain(A, P, R, alpha) -> K (10, 5): the ESKF's predictor-form gain of Eq. (15), for the extended-state "
    "matrix A (10, 10), the covariance bound P (10, 10), the measurement noise R (5, 5) and the inflation alpha.",
    "K = -A P C^T (C P C^T + R / (1 + alpha))^-1 with C = [I5 0] = vs_lib.estimation.eskf.C_BAR, which picks the "
    "measured part [chi; v] of the state; mind the sign and the 1 + alpha.",
    _check_kalman_gain, points=2,
    forbidden=("vs_lib.estimation.eskf.eskf_step", "vs_lib.estimation.eskf._eskf_step",
               "vs_lib.estimation.eskf.filtered_estimate", "vs_lib.estimation.eskf._filtered_estimate")))


def _check_covariance(fn):
    samples = _eskf_samples(_rng("covariance-update"))

    # Both mistakes keep the gain K of the right alpha, so they are not eskf_step at alpha = 0 (which changes K
    # too). With Q1 = Q2 = 0 the library's bound is P+ = (1 + alpha) M + K R K^T, M = (A + K C) P (A + K C)^T,
    # so each is the library's P+ and K recombined: M + K R K^T = (P+ + alpha K R K^T) / (1 + alpha).
    def no_inflation(A, P, R, a):
        Pn, K = _step(A, P, R, a)
        return (Pn + a * K @ R @ K.T) / (1 + a)

    def no_krk(A, P, R, a):
        Pn, K = _step(A, P, R, a)
        return Pn - K @ R @ K.T
    mistakes = [("the factor (1 + alpha) left out", no_inflation), ("the K R K^T term left out", no_krk)]
    return _compare(fn, _lib_cov, samples, ("A", "P", "R", "alpha"), tol=1e-8, mistakes=mistakes)


register(Exercise(
    "covariance-update", "05_eskf", "ESKF",
    "Write cov_update(A, P, R, alpha) -> P_next (10, 10): the ESKF's covariance bound of Eq. (15) after one step, "
    "with the gain K of the previous exercise and without the disturbance and process-noise terms (Q1 = Q2 = 0 "
    "here).",
    "P_next = (1 + alpha)(A + K C) P (A + K C)^T + K R K^T, the Joseph form: it stays symmetric positive definite "
    "whatever the gain.",
    _check_covariance, points=2,
    forbidden=("vs_lib.estimation.eskf.eskf_step", "vs_lib.estimation.eskf._eskf_step")))
