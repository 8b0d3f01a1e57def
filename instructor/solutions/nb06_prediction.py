"""Reference solutions of notebook 06 (the feature prediction, Eq. 16, and the switched noise, Eq. 17)."""

import numpy as np


def predict(chi_p, J, nu, ts):
    return np.asarray(chi_p, float) + ts * (np.asarray(J) @ np.asarray(nu))


def R_k(fresh, R0, R1):
    return np.diag(R0 if fresh else R1)


SOLUTIONS = {"prediction-step": predict, "measurement-noise": R_k}
