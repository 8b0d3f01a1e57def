"""Reference solutions of notebook 06 (the feature prediction, Eq. 16, the switched noise, Eq. 17, and the key of the choice
on the detection failures of the paper's Fig. 10)."""

import numpy as np


def predict(chi_p, J, nu, ts):
    return np.asarray(chi_p, float) + ts * (np.asarray(J) @ np.asarray(nu))


def R_k(fresh, R0, R1):
    return np.diag(R0 if fresh else R1)


#: detection-failure: a frame flagged unreliable or refused by the gate counts as no frame, so the ESKF is measured
#: by the prediction chi_p of Eq. (16) with R1 (Eq. 17), and the VMPC uses the filter's estimate.
FAILURE_KEY = "c"

SOLUTIONS = {"prediction-step": predict, "measurement-noise": R_k, "detection-failure": FAILURE_KEY}
