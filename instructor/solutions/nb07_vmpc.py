"""Reference solutions of notebook 07 (the VMPC's stage cost, Eq. 22, and the output weights in the wind)."""

import math

import numpy as np


def stage_cost(x, u, p, phi, psi, psi_c, m):
    from vs_lib.model import state as S
    g = 9.81
    v_h = math.cos(x[S.ALPHA]) * x[S.VX] + math.sin(x[S.ALPHA]) * x[S.VY]
    e = np.array([x[S.THETA] - math.pi / 2, x[S.R], v_h - p[7], x[S.VZ] - p[8]])
    return float(e @ (np.asarray(phi) * e) + u[:3] @ (np.asarray(psi) * u[:3])
                 + psi_c * ((u[3] - m * g) / (m * g)) ** 2)


SOLUTIONS = {"vmpc-stage-cost": stage_cost, "tune-phi-wind": (0.2, 1.0)}
