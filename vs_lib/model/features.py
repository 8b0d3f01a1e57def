"""The line feature ``chi = (theta, r)`` of the pipe's midline (Eq. 5-6).

Image points are in normalized coordinates ``(x, y) = (X/Z, Y/Z)`` (Eq. 4).
The line is ``x sin(theta) + y cos(theta) = r``; ``theta`` lies in (0, pi) so
the desired value pi/2 (pipe along the image's vertical axis) is no wrap
point, and ``r`` is the signed distance of the line from the principal point.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from vs_lib import validation as check
from vs_lib.model import _generated as gen

#: Smallest row separation |y2 - y1| (normalized) for which chi is defined.
MIN_ROW_SEPARATION = 1e-9


def _check_rows(y1: float, y2: float, x1: float, x2: float) -> None:
    if abs(x2 - x1) < MIN_ROW_SEPARATION and abs(y2 - y1) < MIN_ROW_SEPARATION:
        raise ValueError(f"eta1 and eta2 coincide at ({x1:.6g}, {y1:.6g}): a line needs two distinct points")
    if abs(y2 - y1) < MIN_ROW_SEPARATION:
        raise ValueError(f"eta1 and eta2 lie on one image row (y = {y1:.6g}); chi = (theta, r) on the "
                         "branch theta in (0, pi) needs |y2 - y1| > 1e-9. Take the points on two rows.")


def line_feature(eta1, eta2) -> np.ndarray:
    """Line feature ``chi = (theta, r)`` (2,) of the line through two points (Eq. 5).

    Parameters
    ----------
    eta1, eta2 : array_like (2,)
        Two midline points in normalized image coordinates, on different rows.

    Returns
    -------
    ndarray (2,)
        ``theta`` in (0, pi) rad and ``r`` (normalized units).

    Raises
    ------
    ValueError
        If the points coincide or lie on one image row (theta would be 0 or pi,
        the edge of the branch).
    """
    p1 = check.finite_array("", "eta1", eta1, (2,), what="a normalized image point (x, y)")
    p2 = check.finite_array("", "eta2", eta2, (2,), what="a normalized image point (x, y)")
    _check_rows(p1[1], p2[1], p1[0], p2[0])
    return gen.line_feature(float(p1[0]), float(p1[1]), float(p2[0]), float(p2[1]))


def line_feature_jacobian(eta) -> np.ndarray:
    """``J^chi_eta`` (2, 4): derivative of ``chi`` with respect to ``eta = (x1, y1, x2, y2)`` (Eq. 7)."""
    e = check.finite_array("", "eta", eta, (4,), what="two image points (x1, y1, x2, y2)")
    _check_rows(e[1], e[3], e[0], e[2])
    return gen.line_feature_jacobian(*map(float, e))


def depth_from_width(rho: float, D: float, fu: float) -> float:
    """Depth of a midline point from the pipe's apparent width (Eq. 6): ``z = fu D / rho``.

    Parameters
    ----------
    rho : float
        Apparent pipe width at the point's image row, px (> 0).
    D : float
        Pipe diameter, m (> 0).
    fu : float
        Horizontal focal length, px (> 0).

    Returns
    -------
    float
        Depth along the optical axis, m.
    """
    for name, v, unit in (("rho", rho, "px"), ("D", D, "m"), ("fu", fu, "px")):
        check.positive("depth_from_width", name, v, unit=unit, types=check.REAL_NUMBER_TYPES)
    return float(fu) * float(D) / float(rho)


def points_from_chi(chi, y1: float, y2: float):
    """The two points of the line ``chi`` on the image rows ``y1``, ``y2`` (normalized).

    Returns
    -------
    (eta1, eta2) : ndarray (2,), ndarray (2,)
    """
    c = check.finite_array("", "chi", chi, (2,), what="a line feature (theta, r)")
    if not (0.0 < c[0] < math.pi):
        raise ValueError(f"theta must lie in (0, pi) rad, got {c[0]}")
    e = gen.points_from_chi(float(c[0]), float(c[1]), float(y1), float(y2))
    return e[0:2], e[2:4]


@dataclasses.dataclass(frozen=True)
class FeatureRows:
    """The two image rows on which the midline points are taken.

    ``eta1`` and ``rho`` are read on the ``center`` row, ``eta2`` and
    ``rho_f`` on the ``front`` row (nearer the image top, which looks ahead
    with :data:`vs_lib.model.camera.R_BC_DOWN`). These rows also fix the points used
    to write ``J`` through the state ``chi`` in the unified model.

    Attributes
    ----------
    center : float
        Row of ``eta1``, px from the image top.
    front : float
        Row of ``eta2``, px from the image top (``front < center``).
    """

    center: float
    front: float

    def __post_init__(self):
        if not (self.front < self.center):
            raise ValueError(f"FeatureRows.front must lie above the centre row (front < center px), "
                             f"got front = {self.front}, center = {self.center}")

    @classmethod
    def for_camera(cls, camera, front_fraction: float = 0.1) -> "FeatureRows":
        """Centre row at the principal point, front row ``front_fraction`` of the height from the top.

        The default 0.1 keeps the front row inside the image with a margin
        while leaving it nearly the half-height ``c_v`` away from the centre,
        the scale Eq. (24) divides the width difference by.
        """
        if not (0.0 <= front_fraction < camera.cv / camera.height):
            raise ValueError(f"front_fraction must lie in [0, cv/height = {camera.cv / camera.height:.3f}), "
                             f"got {front_fraction}")
        return cls(center=float(camera.cv), front=float(front_fraction * camera.height))

    def normalized(self, camera):
        """The rows in normalized coordinates ``(y_center, y_front)``."""
        return ((self.center - camera.cv) / camera.fv, (self.front - camera.cv) / camera.fv)
