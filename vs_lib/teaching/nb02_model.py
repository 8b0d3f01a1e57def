"""The exercises of notebook 02 (notebooks/02_symbolic_model.ipynb): the feature Jacobian and the twist map.

``chi-jacobian`` writes the Jacobian of the line feature with respect to the
midline points; ``twist-map`` the map T from the camera's twist to the
vehicle's (Eq. 9), and ``camera-twist`` its inverse. They are checked against
:mod:`vs_lib.model` on seeded random inputs. Importing this module registers
them with :mod:`vs_lib.teaching.exercises`.
"""

from __future__ import annotations

import math

import numpy as np

from vs_lib import model
from vs_lib.model.camera import Camera
from vs_lib.model.features import line_feature_jacobian
from vs_lib.model.geometry import rotation_wb, skew
from vs_lib.teaching.exercises import Exercise, _compare, _rng, register
from vs_lib.teaching.nb01_camera import _eta_samples


def _camera():
    return Camera.paper_sim()


def _jac_ref(eta):
    return line_feature_jacobian(eta)


def _check_chi_jacobian(fn):
    rng = _rng("chi-jacobian")
    samples = [(np.r_[a, b],) for a, b in _eta_samples(rng)]
    mistakes = [("the transpose", lambda e: _jac_ref(e).T), ("the opposite sign", lambda e: -_jac_ref(e))]
    return _compare(fn, _jac_ref, samples, ("eta",), mistakes=mistakes)



register(Exercise(
    "chi-jacobian", "02_symbolic_model", "line feature",
    "Write J_chi_eta(eta) -> (2, 4): the Jacobian of (theta, r) with respect to eta = (x1, y1, x2, y2) "
    "(Eq. 7), by hand, with SymPy, or by central differences of your line_feature.",
    "rows are (theta, r), columns (x1, y1, x2, y2); differentiate theta first, then r = x1 sin(theta) + y1 cos(theta).",
    _check_chi_jacobian, points=2,
    forbidden=("vs_lib.model.features.line_feature_jacobian",)))


def _psi_samples(rng, n=5):
    return [(rng.uniform([-0.3, -0.3, -math.pi], [0.3, 0.3, math.pi]),) for _ in range(n)]


def _check_twist_map(fn):
    cam = _camera()
    samples = [(psi, cam) for (psi,) in _psi_samples(_rng("twist-map"))]
    mistakes = [("the T printed in the paper (R_WB missing from the upper-right block)",
                 lambda psi, c: model.twist_map_T_paper(psi, c)),
                ("the inverse map T^-1", lambda psi, c: model.camera_twist_from_nu(psi, c))]
    return _compare(fn, lambda psi, c: model.twist_map_T(psi, c), samples, ("psi", "camera"), mistakes=mistakes)



register(Exercise(
    "twist-map", "02_symbolic_model", "twist map",
    "Write T(psi, camera) -> (6, 6) with nu = T [v_c; omega_c], nu = [v_W; omega_B] (Eq. 9), from the camera "
    "centre p_C = p_B + R_WB t_BC.",
    "differentiate p_C: v_W = v_B + R_WB (omega_B x t_BC); then write v_B, omega_B through the camera's twist.",
    _check_twist_map, points=2,
    forbidden=("vs_lib.model.unified.twist_map_T", "vs_lib.model._generated.twist_map_T",
               "vs_lib.model.unified.camera_twist_from_nu", "vs_lib.model._generated.camera_twist_from_nu")))


def _check_camera_twist(fn):
    cam = _camera()
    rng = _rng("camera-twist")
    samples = [(psi, rng.normal(size=6), cam) for (psi,) in _psi_samples(rng)]
    ref = lambda psi, nu, c: model.camera_twist_from_nu(psi, c) @ nu  # noqa: E731
    def no_lever_arm(psi, nu, c):
        R_CB = np.asarray(c.R_BC).T
        return np.r_[R_CB @ rotation_wb(psi).T @ nu[:3], R_CB @ nu[3:]]
    mistakes = [("T nu instead of T^-1 nu", lambda psi, nu, c: model.twist_map_T(psi, c) @ nu),
                ("the lever arm t_BC left out", no_lever_arm)]
    return _compare(fn, ref, samples, ("psi", "nu", "camera"), mistakes=mistakes)



register(Exercise(
    "camera-twist", "02_symbolic_model", "twist map",
    "Write camera_twist(psi, nu, camera) -> (6,): the camera's twist [v_c; omega_c] in the camera frame for the "
    "vehicle's nu = [v_W; omega_B] (the inverse of Eq. 9).",
    "invert T, or rotate: omega_c = R_BC^T omega_B and v_c = R_BC^T (R_WB^T v_W + omega_B x t_BC).",
    _check_camera_twist, points=2,
    forbidden=("vs_lib.model.unified.camera_twist_from_nu", "vs_lib.model._generated.camera_twist_from_nu")))
