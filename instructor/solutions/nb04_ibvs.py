"""Reference solutions of notebook 04 (the IBVS law, its gains, and the prediction of the first roll command)."""

import numpy as np


def ibvs(J, e, gain, W, nu_cruise):
    Wi = np.linalg.inv(W)
    Jp = Wi @ J.T @ np.linalg.inv(J @ Wi @ J.T)
    return -Jp @ gain @ e + (np.eye(6) - Jp @ J) @ nu_cruise


SOLUTIONS = {"ibvs-law": ibvs, "ibvs-gain": (1.0, 1.0), "first-roll": "a"}
