"""The model layer: the generated unified model, its backends, the state's index names, geometry, the camera and the line feature.

These are the paper's Eq. 5-10 (line feature, depth from width, interaction matrix, twist map,
unified model). Nothing here imports any other part of vs_lib except :mod:`vs_lib.validation`.
"""

from __future__ import annotations

from vs_lib.model.backends import NUMPY, CASADI
from vs_lib.model.camera import Camera, R_BC_DOWN
from vs_lib.model.features import (line_feature, line_feature_jacobian, depth_from_width, points_from_chi,
    FeatureRows)
from vs_lib.model.geometry import (rotation_wb, euler_rate_matrix, euler_from_rotation, skew, rotation_exp,
    is_rotation)
from vs_lib.model.unified import (GRAVITY, ModelParams, point_interaction_matrix, camera_twist_from_nu,
    twist_map_T, twist_map_T_paper, image_jacobian, unified_dynamics, unified_dynamics_jacobians,
    unified_dynamics_casadi, eskf_subsystem, eskf_matrices)
from vs_lib.model import state

__all__ = ["NUMPY", "CASADI", "Camera", "R_BC_DOWN", "line_feature", "line_feature_jacobian",
    "depth_from_width", "points_from_chi", "FeatureRows", "rotation_wb", "euler_rate_matrix",
    "euler_from_rotation", "skew", "rotation_exp", "is_rotation", "GRAVITY", "ModelParams",
    "point_interaction_matrix", "camera_twist_from_nu", "twist_map_T", "twist_map_T_paper",
    "image_jacobian", "unified_dynamics", "unified_dynamics_jacobians", "unified_dynamics_casadi",
    "eskf_subsystem", "eskf_matrices", "state"]
