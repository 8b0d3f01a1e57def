"""Reference solutions of notebook 02 (the feature Jacobian, Eq. 7, the twist map, Eq. 9, and the line's interaction matrix at
the nominal image, a derivation)."""

import math

import numpy as np


def J_chi_eta(eta):
    x1, y1, x2, y2 = (float(v) for v in eta)
    dx, dy = x2 - x1, y2 - y1
    theta = math.pi / 2 + math.atan(dx / dy)
    q = dx * dx + dy * dy                      # d theta / d(dx) = dy / q, d theta / d(dy) = -dx / q
    d_theta = np.array([-dy / q, dx / q, dy / q, -dx / q])
    d_r = (x1 * math.cos(theta) - y1 * math.sin(theta)) * d_theta + np.array(
        [math.sin(theta), math.cos(theta), 0.0, 0.0])
    return np.vstack([d_theta, d_r])


def T(psi, camera):
    from vs_lib.model.geometry import rotation_wb, skew
    R_WB = rotation_wb(psi)
    R_BC, t_BC = np.asarray(camera.R_BC), np.asarray(camera.t_BC)
    top = np.hstack([R_WB @ R_BC, R_WB @ skew(t_BC) @ R_BC])
    bottom = np.hstack([np.zeros((3, 3)), R_BC])
    return np.vstack([top, bottom])


def camera_twist(psi, nu, camera):
    from vs_lib.model.geometry import rotation_wb
    R_CB = np.asarray(camera.R_BC).T
    v_W, omega_B = np.asarray(nu[:3], float), np.asarray(nu[3:], float)
    v_c = R_CB @ (rotation_wb(psi).T @ v_W + np.cross(omega_B, np.asarray(camera.t_BC)))
    return np.r_[v_c, R_CB @ omega_B]


def J_line_nominal(y1, y2, z1, z2):
    import sympy as sp
    # J^chi_eta at x1 = x2 = 0: theta row (-1, 0, 1, 0) / (y2 - y1), r row (y2, 0, -y1, 0) / (y2 - y1);
    # the point interaction matrix at x = 0 has the x row (-1/Z, 0, 0, 0, -1, y) and the y row
    # (0, -1/Z, y/Z, 1 + y^2, 0, 0), which J^chi_eta does not pick (its y columns are zero).
    dy = y2 - y1
    theta_row = [(1 / z1 - 1 / z2) / dy, 0, 0, 0, 0, 1]
    r_row = [-(y2 / z1 - y1 / z2) / dy, 0, 0, 0, -1, 0]
    return sp.Matrix([theta_row, r_row])


SOLUTIONS = {"chi-jacobian": J_chi_eta, "twist-map": T, "camera-twist": camera_twist,
             "line-interaction": J_line_nominal}
