"""The controllers: the protocol, the reference controllers, IBVS, IBVS-MPC, the OCP, the VMPC, the terrain law and one registry.

The VMPC is split by job: its problem (Eq. 18-23), its terminal cost (Eq. 25-28), its cost residuals
and the controller; the terrain-adaptive vertical velocity law is Eq. 24. Build any controller with
:func:`make_controller` from a :class:`ControllerSpec`.
"""

from __future__ import annotations

from vs_lib.controllers.protocol import Controller
from vs_lib.controllers.registry import ControllerSpec, make_controller, names, register
from vs_lib.controllers.ground_truth import (GroundTruthGains, GroundTruthController, HoverController,
    EstimatingTruthController)
from vs_lib.controllers.ibvs import IBVSParams, IBVSController, ibvs_twist, weighted_pseudo_inverse, CHI_D
from vs_lib.controllers.ibvs_mpc import IBVSMPCParams, IBVSMPCController
from vs_lib.controllers.ocp import OcpOptions, SolveStats, LeastSquaresOcp, rk4
from vs_lib.controllers.vmpc_problem import (VMPCParams, AGGRESSIVE, CONSERVATIVE, PHI_V, PAPER_REAL_PHI,
    TERMINALS, vmpc_dynamics, output_error, input_bounds)
from vs_lib.controllers.vmpc_terminal import (heading_frame_error, linearize_error_dynamics,
    riccati_terminal_weight, dare_residual, ErrorLinearization, RiccatiInfo)
from vs_lib.controllers.vmpc_cost import vmpc_residuals
from vs_lib.controllers.vmpc import VMPCController, build_vmpc_ocp
from vs_lib.controllers.terrain_law import TerrainLawParams, vertical_velocity_reference

__all__ = ["Controller", "ControllerSpec", "make_controller", "names", "register", "GroundTruthGains", "GroundTruthController",
    "HoverController", "EstimatingTruthController", "IBVSParams", "IBVSController", "ibvs_twist",
    "weighted_pseudo_inverse", "CHI_D", "IBVSMPCParams", "IBVSMPCController", "OcpOptions", "SolveStats",
    "LeastSquaresOcp", "rk4", "VMPCParams", "AGGRESSIVE", "CONSERVATIVE", "PHI_V", "PAPER_REAL_PHI", "TERMINALS",
    "vmpc_dynamics", "output_error", "input_bounds", "heading_frame_error", "linearize_error_dynamics",
    "riccati_terminal_weight", "dare_residual", "ErrorLinearization", "RiccatiInfo", "vmpc_residuals",
    "VMPCController", "build_vmpc_ocp", "TerrainLawParams", "vertical_velocity_reference"]
