"""IBVS-MPC: an MPC on the image kinematics alone (the paper's second baseline, "integrated VMPC-K").

Prediction model: ``chi_dot = J(chi) nu`` (Eq. 8), ``J`` written through the
state ``chi`` on the two feature rows at the frame's depths, the attitude held
at its measured value over the horizon; the decision variable is the 6-DOF
twist ``nu = [v_W; omega_B]``. Cost (least squares, :mod:`vs_lib.controllers.ocp`)::

    sum_k ||chi_k - chi_d||^2_Phi + ||nu_k - nu_ref||^2_Psi_nu + ||chi_N - chi_d||^2_Phi

with ``nu_ref`` the cruise (``v_hd`` along the heading, ``v_zd`` of Eq. 24,
no rotation). The first twist goes to the velocity autopilot like IBVS's:
the world velocity, and the yaw rate through ``M``; roll and pitch rates are
dropped, and ``Psi_nu`` weighs them 25 times the velocities so the optimizer
does not lean on them (the role of IBVS's ``W``).
"""

from __future__ import annotations

import dataclasses
import math

import casadi as ca
import numpy as np

from vs_lib import validation as check
from vs_lib.controllers.ibvs import CHI_D
from vs_lib.controllers.ocp import LeastSquaresOcp, OcpOptions
from vs_lib.controllers.terrain_law import TerrainLawParams, vertical_velocity_reference
from vs_lib.model import _generated as gen
from vs_lib.model.backends import CASADI
from vs_lib.model.geometry import euler_rate_matrix
from vs_lib.vehicle.commands import VelocityCommand

#: Table III of the paper: (phi_theta, phi_r).
AGGRESSIVE = (0.2, 1.0)
CONSERVATIVE = (0.3, 0.3)


@dataclasses.dataclass(frozen=True)
class IBVSMPCParams:
    """Weights, horizon and bounds of IBVS-MPC.

    Attributes
    ----------
    phi : tuple (2,)
        State weights ``(phi_theta, phi_r)`` (Table III; default conservative).
    psi_nu : tuple (6,)
        Input weights on ``nu - nu_ref`` (``v`` in (m/s)^-2, ``omega`` in (rad/s)^-2).
    ocp : OcpOptions
        Horizon ``N = 20``, ``tp = 0.1 s``, solver.
    v_max : float
        Bound on each velocity component, m/s (> 0).
    w_max : float
        Bound on each body rate, rad/s (> 0).
    terrain : TerrainLawParams or None
        Eq. (24) for ``v_zd`` (None: the authors' gains, ``c_v`` from the camera).
    max_failures : int
        Consecutive failed solves after which the command becomes hover (zero velocity).
    """

    phi: tuple = CONSERVATIVE
    psi_nu: tuple = (0.1, 0.1, 0.1, 2.5, 2.5, 0.05)
    ocp: OcpOptions = OcpOptions()
    v_max: float = 2.0
    w_max: float = 1.0
    terrain: TerrainLawParams | None = None
    max_failures: int = 5

    def __post_init__(self):
        C = "IBVSMPCParams"
        check.diagonal(C, "phi", self.phi, 2, what="diagonal weights")
        check.diagonal(C, "psi_nu", self.psi_nu, 6, definite=True, what="diagonal weights")
        for name, unit in (("v_max", "m/s"), ("w_max", "rad/s")):
            check.positive(C, name, getattr(self, name), unit=unit)


class IBVSMPCController:
    """IBVS-MPC on the velocity interface: one solve per reliable frame, the command held in between."""

    name = "ibvs-mpc"

    def __init__(self, params: IBVSMPCParams | None = None):
        self.params = params or IBVSMPCParams()

    def reset(self, scenario) -> None:
        pr = self.params
        cam = scenario.camera
        self._camera = cam
        self._rows = scenario.rows.normalized(cam)
        self._v_hd, self._rho_d = scenario.v_hd, scenario.rho_d
        self._terrain = pr.terrain or TerrainLawParams.for_camera(cam)
        sqrt_phi = np.sqrt(np.asarray(pr.phi, float))
        sqrt_psi = np.sqrt(np.asarray(pr.psi_nu, float))
        R_BC, t_BC = cam.R_BC, cam.t_BC

        def f(x, u, p):
            eta = gen.points_from_chi(x[0], x[1], p[3], p[4], xp=CASADI)
            J = gen.image_jacobian(eta[0], eta[1], eta[2], eta[3], p[5], p[6], p[0], p[1], p[2],
                                   R_BC, t_BC, xp=CASADI)
            return ca.mtimes(J, u)

        chi_d = ca.DM(CHI_D)
        stage = lambda x, u, p: ca.vertcat(sqrt_phi * (x - chi_d), sqrt_psi * (u - p[7:13]))  # noqa: E731
        terminal = lambda x, p: sqrt_phi * (x - chi_d)  # noqa: E731
        lim = np.r_[[pr.v_max] * 3, [pr.w_max] * 3]
        self.ocp = LeastSquaresOcp(f, stage, terminal, nx=2, nu=6, n_p=13, u_lb=-lim, u_ub=lim, options=pr.ocp)
        self._cmd = VelocityCommand(v=np.zeros(3), yaw_rate=0.0)
        self._stats = None
        self._failures = 0
        self.n_failures = 0
        self.n_solves = 0

    def update(self, t, meas, image) -> VelocityCommand:
        self._stats = None            # diagnostics report a solve only on the tick it happened
        if image is None or not image.reliable:
            return self._cmd
        pr = self.params
        psi = meas.psi
        heading = np.array([math.cos(psi[2]), math.sin(psi[2]), 0.0])
        vz = vertical_velocity_reference(image.rho, image.rho_f, self._rho_d, self._v_hd, self._terrain)
        nu_ref = np.r_[self._v_hd * heading + np.array([0.0, 0.0, vz]), 0.0, 0.0, 0.0]
        p = np.r_[psi, self._rows, image.z, nu_ref]
        nu, stats = self.ocp.solve(image.chi, p, u_guess=nu_ref)
        self._stats = stats
        self.n_solves += 1
        if stats.success:
            self._failures = 0
        else:
            self._failures += 1
            self.n_failures += 1
            if self._failures >= pr.max_failures:
                self.ocp.reset()
                self._cmd = VelocityCommand(v=np.zeros(3), yaw_rate=0.0)
                return self._cmd
        yaw_rate = float((euler_rate_matrix(psi) @ nu[3:])[2])
        self._cmd = VelocityCommand(v=nu[:3].copy(), yaw_rate=yaw_rate)
        return self._cmd

    def diagnostics(self) -> dict:
        s = self._stats
        if s is None:
            return {"solve_ms": math.nan, "solve_iter": math.nan, "solve_ok": math.nan, "cost": math.nan}
        return {"solve_ms": s.time_ms, "solve_iter": float(s.iterations), "solve_ok": float(s.success),
                "cost": s.cost}

    def events(self) -> dict:
        return {"solves": self.n_solves, "solver_failures": self.n_failures}
