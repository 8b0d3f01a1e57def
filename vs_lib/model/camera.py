"""Pinhole camera rigidly mounted on the body (Eq. 4).

Camera frame C uses OpenCV axes: z along the optical axis, x to the right of
the image, y down the image. ``R_BC`` rotates camera coordinates into body
coordinates and ``t_BC`` is the camera origin expressed in the body frame B, so
a body-frame point is ``p_B = R_BC p_C + t_BC``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from vs_lib import validation as check
from vs_lib.model.geometry import is_rotation

# A downward camera whose image top points along the body x axis (forward):
# camera x = -body y, camera y = -body x, camera z = -body z.
R_BC_DOWN = ((0.0, -1.0, 0.0), (-1.0, 0.0, 0.0), (0.0, 0.0, -1.0))


@dataclasses.dataclass(frozen=True, eq=False)
class Camera:
    """Intrinsics and extrinsics of the onboard camera.

    Attributes
    ----------
    fu, fv : float
        Focal lengths, px (> 0).
    cu, cv : float
        Principal point, px; must lie inside the image.
    width, height : int
        Image size, px (> 0).
    R_BC : ndarray (3, 3)
        Camera-to-body rotation (proper, orthonormal).
    t_BC : ndarray (3,)
        Camera origin in the body frame, m.
    """

    fu: float
    fv: float
    cu: float
    cv: float
    width: int
    height: int
    R_BC: np.ndarray = dataclasses.field(default_factory=lambda: np.array(R_BC_DOWN))
    t_BC: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))

    def __post_init__(self):
        for name in ("fu", "fv"):
            check.positive("Camera", name, getattr(self, name), unit="px", what="a finite focal length")
        for name in ("width", "height"):
            v = getattr(self, name)
            if int(v) != v or v <= 0:
                raise ValueError(f"Camera.{name} must be a positive whole number of px, got {v}")
        if not (0.0 <= self.cu <= self.width):
            raise ValueError(f"Camera.cu must lie in the image, 0 <= cu <= width = {self.width} px, got {self.cu}")
        if not (0.0 <= self.cv <= self.height):
            raise ValueError(f"Camera.cv must lie in the image, 0 <= cv <= height = {self.height} px, got {self.cv}")
        R = np.array(self.R_BC, dtype=float)
        if not is_rotation(R):
            raise ValueError("Camera.R_BC must be a proper rotation (R^T R = I, det R = +1) within 1e-9, "
                             f"got {R.tolist()}")
        t = np.array(self.t_BC, dtype=float)
        if t.shape != (3,) or not np.all(np.isfinite(t)):
            raise ValueError(f"Camera.t_BC must be a finite 3-vector in m, got {self.t_BC}")
        R.setflags(write=False)
        t.setflags(write=False)
        object.__setattr__(self, "R_BC", R)
        object.__setattr__(self, "t_BC", t)
        object.__setattr__(self, "width", int(self.width))
        object.__setattr__(self, "height", int(self.height))

    # ----------------------------------------------------------------- presets
    @classmethod
    def paper_sim(cls) -> "Camera":
        """The simulation camera of the paper (Sec. V-B): 848x480 px, fu = fv = 454.68 px.

        Principal point at the image centre; looking down, image top forward,
        mounted 0.108 m ahead of and 0.01 m below the body origin (the values
        of the authors' simulation code).
        """
        return cls(fu=454.68, fv=454.68, cu=424.0, cv=240.0, width=848, height=480,
                   R_BC=np.array(R_BC_DOWN), t_BC=np.array([0.108, 0.0, -0.01]))

    @classmethod
    def crazyflie(cls) -> "Camera":
        """The small vehicle's analog camera: 756x560 px (paper, Fig. 8).

        The paper gives no intrinsics. We take fu = fv = 405 px, which gives
        the same horizontal field of view as the simulation camera
        (2 atan(378/405) = 86 deg, typical of the wide M8 lenses of micro FPV
        cameras) and puts the desired apparent width rho_d = 300 px of the
        0.2 m pipe (Table II) at a depth fu D / rho_d = 0.27 m, a flying height
        that fits an indoor set-up. Principal point at the image centre; the
        camera hangs 0.015 m under the body origin, looking down.
        """
        return cls(fu=405.0, fv=405.0, cu=378.0, cv=280.0, width=756, height=560,
                   R_BC=np.array(R_BC_DOWN), t_BC=np.array([0.0, 0.0, -0.015]))

    # --------------------------------------------------------------- intrinsics
    @property
    def K(self) -> np.ndarray:
        """Intrinsic matrix (3, 3) of Eq. (4)."""
        return np.array([[self.fu, 0.0, self.cu], [0.0, self.fv, self.cv], [0.0, 0.0, 1.0]])

    @property
    def hfov_deg(self) -> float:
        """Horizontal field of view, deg (symmetric about the principal point)."""
        return math.degrees(2 * math.atan(0.5 * self.width / self.fu))

    def pixel_from_normalized(self, x, y):
        """Pixel coordinates ``(u, v)`` of normalized coordinates ``(x, y)`` (Eq. 4)."""
        return self.fu * np.asarray(x) + self.cu, self.fv * np.asarray(y) + self.cv

    def normalized_from_pixel(self, u, v):
        """Normalized coordinates ``(x, y)`` of pixel coordinates ``(u, v)`` (Eq. 4)."""
        return (np.asarray(u) - self.cu) / self.fu, (np.asarray(v) - self.cv) / self.fv

    def in_image(self, u, v) -> np.ndarray:
        """True where the pixel ``(u, v)`` lies inside the image."""
        u, v = np.asarray(u), np.asarray(v)
        return (u >= 0) & (u <= self.width) & (v >= 0) & (v <= self.height)

    # --------------------------------------------------------------- extrinsics
    def pose_in_world(self, p_WB, R_WB):
        """Camera centre ``p_WC`` (3,) and attitude ``R_WC`` (3, 3) for a body pose."""
        R_WB = np.asarray(R_WB, dtype=float)
        return np.asarray(p_WB, dtype=float) + R_WB @ self.t_BC, R_WB @ self.R_BC

    def world_to_camera(self, p_W, p_WB, R_WB) -> np.ndarray:
        """Camera coordinates of world points ``p_W`` (..., 3), m."""
        p_WC, R_WC = self.pose_in_world(p_WB, R_WB)
        return (np.asarray(p_W, dtype=float) - p_WC) @ R_WC

    def project(self, p_W, p_WB, R_WB):
        """Normalized image coordinates (..., 2) and depths (...,) of world points."""
        P = self.world_to_camera(p_W, p_WB, R_WB)
        return P[..., :2] / P[..., 2:3], P[..., 2]

    def image_line(self, q_W, dir_W, p_WB, R_WB) -> np.ndarray:
        """Homogeneous image line (3,) of the 3D line through ``q_W`` along ``dir_W``.

        In normalized coordinates the line is ``{(x, y): l . (x, y, 1) = 0}``
        with ``l = Q_C x D_C``, the normal of the plane through the camera centre
        that contains the 3D line.
        """
        _, R_WC = self.pose_in_world(p_WB, R_WB)
        Q = self.world_to_camera(q_W, p_WB, R_WB)
        D = np.asarray(dir_W, dtype=float) @ R_WC
        return np.cross(Q, D)
