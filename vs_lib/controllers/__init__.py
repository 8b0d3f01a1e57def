"""The controllers: the :class:`Controller` protocol, the reference controllers, IBVS, IBVS-MPC, the OCP builder, the VMPC (problem, terminal cost, controller), the terrain-adaptive vertical velocity law (Eq. 24), and one registry on top.
"""

from vs_lib.controllers.compile_cache import (DEFAULT_FLAGS, cache_dir, find_compiler, library_path, compiled)
from vs_lib.controllers.ground_truth import (GroundTruthGains, GroundTruthController, HoverController, EstimatingTruthController)
from vs_lib.controllers.ibvs import (CHI_D, weighted_pseudo_inverse, ibvs_twist, IBVSParams, IBVSController)
from vs_lib.controllers.ibvs_mpc import (IBVSMPCParams, IBVSMPCController)
from vs_lib.controllers.ocp import (HPIPM_MODES, OcpOptions, SolveStats, rk4, LeastSquaresOcp)
from vs_lib.controllers.registry import (names, register, make)
from vs_lib.controllers.terrain_law import (TerrainLawParams, vertical_velocity_reference)
from vs_lib.controllers.vmpc import (build_vmpc_ocp, VMPCController)
from vs_lib.controllers.vmpc_problem import (AGGRESSIVE, CONSERVATIVE, PAPER_REAL_PHI, TERMINALS, VMPCParams, vmpc_dynamics, output_error, vmpc_residuals, input_bounds)
from vs_lib.controllers.vmpc_terminal import (REDUCED_NAMES, NEIGHBOURHOOD, heading_frame_error, ErrorLinearization, reference, linearize_error_dynamics, RiccatiInfo, dare_residual, riccati_terminal_weight)
