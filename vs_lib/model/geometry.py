"""Rigid-body geometry: rotations, Euler angles, and the silhouette of a cylinder.

Conventions: world frame W with z up; ``psi = (phi, beta, alpha)`` = roll,
pitch, yaw (rad), ``R_WB = Rz(alpha) Ry(beta) Rx(phi)`` (paper, Sec. II-A).
"""

from __future__ import annotations

import math

import numpy as np

from vs_lib import validation as check
from vs_lib.model import _generated as gen


def rotation_wb(psi) -> np.ndarray:
    """``R_WB`` (3, 3) from ``psi = (phi, beta, alpha)`` in rad (generated)."""
    p = check.finite_array("", "psi", psi, (3,))
    return gen.rotation_wb(float(p[0]), float(p[1]), float(p[2]))


def euler_rate_matrix(psi) -> np.ndarray:
    """``M`` (3, 3) with ``psi_dot = M omega_B`` (Eq. 3, generated).

    Raises ``ValueError`` at |pitch| >= 89 deg, where M is (nearly) singular.
    """
    p = check.finite_array("", "psi", psi, (3,))
    if abs(p[1]) >= math.radians(89.0):
        raise ValueError(f"pitch beta must be within (-89, 89) deg for M(psi), got {math.degrees(p[1]):.1f} deg")
    return gen.euler_rate_matrix(float(p[0]), float(p[1]), float(p[2]))


def euler_from_rotation(R) -> np.ndarray:
    """ZYX Euler angles ``(phi, beta, alpha)`` (3,) of a rotation matrix, rad.

    ``beta`` is taken in [-pi/2, pi/2]; ``phi``, ``alpha`` in (-pi, pi].
    """
    R = np.asarray(R, dtype=float)
    beta = -math.asin(max(-1.0, min(1.0, R[2, 0])))
    phi = math.atan2(R[2, 1], R[2, 2])
    alpha = math.atan2(R[1, 0], R[0, 0])
    return np.array([phi, beta, alpha])


def skew(w) -> np.ndarray:
    """``[w]x`` (3, 3) with ``[w]x p = w x p``."""
    w = np.asarray(w, dtype=float)
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def rotation_exp(w) -> np.ndarray:
    """Rotation matrix ``exp([w]x)`` (3, 3) of a rotation vector ``w`` (rad), Rodrigues."""
    w = np.asarray(w, dtype=float)
    angle = float(np.linalg.norm(w))
    K = skew(w)
    if angle < 1e-12:
        return np.eye(3) + K
    return np.eye(3) + math.sin(angle) / angle * K + (1 - math.cos(angle)) / angle**2 * (K @ K)


def is_rotation(R, tol: float = 1e-9) -> bool:
    """True if ``R`` is a 3x3 proper rotation (orthonormal, det +1) within ``tol``."""
    R = np.asarray(R, dtype=float)
    return (R.shape == (3, 3) and bool(np.all(np.isfinite(R)))
            and np.allclose(R.T @ R, np.eye(3), atol=tol) and abs(np.linalg.det(R) - 1.0) < tol)


def cylinder_contour_generators(p0, axis, radius: float, eye):
    """The two occluding contour generators of an infinite cylinder seen from ``eye``.

    Seen from a point outside it, a cylinder (axis through ``p0`` along the
    unit vector ``axis``, radius ``radius``) is bounded by two straight lines
    of its surface, parallel to the axis, where the viewing rays graze it.
    In the plane normal to the axis, with the eye at distance ``d`` from the
    axis along ``e1``, they pass through ``p0 + (R^2/d) e1 +- R sqrt(1 - R^2/d^2) e2``.

    Parameters
    ----------
    p0 : array_like (3,)
        A point of the axis, m.
    axis : array_like (3,)
        Axis direction (normalized here).
    radius : float
        Cylinder radius, m (> 0).
    eye : array_like (3,)
        Viewpoint (camera centre), m.

    Returns
    -------
    (q_left, q_right, axis) : ndarray (3,), ndarray (3,), ndarray (3,)
        A point of each contour generator and the unit axis direction.
        ``q_left`` is the one on the side ``+e2 = axis x e1``.

    Raises
    ------
    ValueError
        If the eye is inside the cylinder or on its surface.
    """
    p0 = check.finite_array("", "p0", p0, (3,))
    a = check.finite_array("", "axis", axis, (3,))
    eye = check.finite_array("", "eye", eye, (3,))
    if radius <= 0:
        raise ValueError(f"radius must be > 0 m, got {radius}")
    a = a / np.linalg.norm(a)
    w = eye - p0
    w_perp = w - (w @ a) * a
    dist = float(np.linalg.norm(w_perp))
    if dist <= radius * (1 + 1e-9):
        raise ValueError(f"eye is inside the cylinder (distance to axis {dist:.4f} m <= radius {radius} m)")
    e1 = w_perp / dist
    e2 = np.cross(a, e1)
    along = radius**2 / dist
    across = radius * math.sqrt(1.0 - (radius / dist) ** 2)
    base = p0 + (w @ a) * a  # the foot of the eye on the axis
    return base + along * e1 + across * e2, base + along * e1 - across * e2, a
