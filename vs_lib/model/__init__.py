"""The model layer: the generated unified model (Eq. 5-10), its backends, the state's index names, geometry, the camera and the line feature.

Nothing here imports any other part of vs_lib except :mod:`vs_lib.validation`.
"""

from vs_lib.model.backends import (NUMPY, CASADI)
from vs_lib.model.camera import (R_BC_DOWN, Camera)
from vs_lib.model.features import (MIN_ROW_SEPARATION, line_feature, line_feature_jacobian, depth_from_width, points_from_chi, FeatureRows)
from vs_lib.model.geometry import (rotation_wb, euler_rate_matrix, euler_from_rotation, skew, rotation_exp, is_rotation, cylinder_contour_generators)
from vs_lib.model.state import (THETA, R, VX, VY, VZ, PHI, BETA, ALPHA, NX, CHI, V, PSI, STATE_NAMES, WX, WY, WZ, C, NU, OMEGA, INPUT_NAMES, ND, DIST_NAMES, NNU, NU_V, NU_OMEGA, NETA)
from vs_lib.model.unified import (GRAVITY, ModelParams, point_interaction_matrix, camera_twist_from_nu, twist_map_T, twist_map_T_paper, image_jacobian, unified_dynamics, unified_dynamics_jacobians, unified_dynamics_casadi, eskf_subsystem, eskf_matrices)
