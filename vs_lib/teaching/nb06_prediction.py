"""The exercises of notebook 06 (notebooks/06_feature_prediction.ipynb): predicting the feature between frames.

``prediction-step`` writes one Euler step of the feature prediction
(Eq. 16) and ``measurement-noise`` the switched measurement-noise covariance
(Eq. 17); both are checked on seeded random inputs. Importing this module
registers them with :mod:`vs_lib.teaching.exercises`.
"""

from __future__ import annotations

import math

import numpy as np

from vs_lib.teaching.exercises import Exercise, _compare, _rng, register


def _pred_ref(chi_p, J, nu, ts):
    return np.asarray(chi_p, float) + ts * (np.asarray(J) @ np.asarray(nu))


def _check_prediction(fn):
    rng = _rng("prediction-step")
    samples = [(rng.normal(size=2) * [0.1, 0.1] + [math.pi / 2, 0], rng.normal(size=(2, 6)), rng.normal(size=6),
                float(rng.uniform(0.005, 0.02))) for _ in range(5)]
    mistakes = [("nu ordered [omega; v]", lambda c, J, n, t: _pred_ref(c, J, np.r_[n[3:], n[:3]], t)),
                ("the step T_s left out", lambda c, J, n, t: _pred_ref(c, J, n, 1.0))]
    return _compare(fn, _pred_ref, samples, ("chi_p", "J", "nu", "ts"), mistakes=mistakes)


register(Exercise(
    "prediction-step", "06_feature_prediction", "feature prediction",
    "Write predict(chi_p, J, nu, ts) -> chi_p_next (2,): one step of the feature prediction between frames "
    "(Eq. 16) with the image Jacobian J (2, 6) held from the last frame and nu = [v_W; omega_B].",
    "Euler integration of chi_dot = J nu over one tick of ts seconds.",
    _check_prediction, points=1,
    forbidden=("vs_lib.estimation.eskf.FeaturePredictor.predict",)))


def _rk_ref(fresh, R0, R1):
    return np.diag(R0 if fresh else R1)


def _check_rk(fn):
    rng = _rng("measurement-noise")
    samples = []
    for i in range(6):
        R0 = rng.uniform(0.001, 0.01, 5)
        samples.append((bool(i % 2), R0, R0 + rng.uniform(0.01, 0.1, 5)))
    mistakes = [("R0 and R1 swapped", lambda f, a, b: _rk_ref(not f, a, b)),
                ("a vector instead of the diagonal matrix", lambda f, a, b: np.asarray(a if f else b))]
    return _compare(fn, _rk_ref, samples, ("fresh", "R0", "R1"), mistakes=mistakes)


register(Exercise(
    "measurement-noise", "06_feature_prediction", "feature prediction",
    "Write R_k(fresh, R0, R1) -> (5, 5): the measurement-noise covariance of Eq. (17): the small R0 when a fresh "
    "frame was measured, the larger R1 when chi is a prediction (diagonals given as vectors).",
    "a predicted feature is less trustworthy than a measured one.",
    _check_rk, points=1))
