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

Failures (ours, as the VMPC's): every solve goes through the solver guard
(:mod:`vs_lib.controllers.solver_guard`); a refused solve falls back to the
next input of the shifted previous plan; after ``max_failures`` in a row, or
``max_blind_s`` without a reliable frame, the failsafe's velocity hold
(:mod:`vs_lib.controllers.failsafe`) until a run of reliable frames and a
successful solve. All are counted in ``events()`` as the VMPC's are.
"""

from __future__ import annotations

import dataclasses
import math

import casadi as ca
import numpy as np

from vs_lib import validation as check
from vs_lib.controllers.failsafe import HOLD, SOLVER, TRACK, Failsafe, FailsafeParams, hold_command
from vs_lib.controllers.ibvs import CHI_D
from vs_lib.controllers.ocp import LeastSquaresOcp, OcpOptions
from vs_lib.controllers.solver_guard import SolverGuard, first_input_of_plan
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
        Consecutive failed solves after which the failsafe holds (>= 1).
    max_blind_s : float
        Blind-flight limit: longest hold of a command without a reliable frame, s (> 0; ours: 0.5 s).
    failsafe : FailsafeParams
        The failsafe's resume, wait and give-up limits.
    """

    phi: tuple = CONSERVATIVE
    psi_nu: tuple = (0.1, 0.1, 0.1, 2.5, 2.5, 0.05)
    ocp: OcpOptions = OcpOptions()
    v_max: float = 2.0
    w_max: float = 1.0
    terrain: TerrainLawParams | None = None
    max_failures: int = 5
    max_blind_s: float = 0.5
    failsafe: FailsafeParams = FailsafeParams()

    def __post_init__(self):
        C = "IBVSMPCParams"
        check.integer(C, "max_failures", self.max_failures, low=1)
        check.positive(C, "max_blind_s", self.max_blind_s, unit="s", types=(int, float))
        if not isinstance(self.failsafe, FailsafeParams):
            raise TypeError(f"IBVSMPCParams.failsafe must be a FailsafeParams, got {type(self.failsafe).__name__}")
        check.diagonal(C, "phi", self.phi, 2, what="diagonal weights")
        check.diagonal(C, "psi_nu", self.psi_nu, 6, definite=True, what="diagonal weights")
        for name, unit in (("v_max", "m/s"), ("w_max", "rad/s")):
            check.positive(C, name, getattr(self, name), unit=unit)


#: Layout of IBVS-MPC's OCP constants ``c`` (11,): ``Phi^1/2`` (2), ``Psi_nu^1/2`` (6), ``t_BC`` (3, m).
C_SQRT_PHI = slice(0, 2)
C_SQRT_PSI_NU = slice(2, 8)
C_T_BC = slice(8, 11)


def _image_kinematics(R_BC):
    """``chi_dot = J(chi) nu`` (Eq. 8) as ``f(x, u, p, c)`` on CasADi symbols, the camera rotation ``R_BC`` as numbers.

    ``p = [psi (3); y1; y2; z1; z2; nu_ref (6)]`` (13,).
    """
    def f(x, u, p, c):
        eta = gen.points_from_chi(x[0], x[1], p[3], p[4], xp=CASADI)
        J = gen.image_jacobian(eta[0], eta[1], eta[2], eta[3], p[5], p[6], p[0], p[1], p[2],
                               R_BC, c[C_T_BC], xp=CASADI)
        return ca.mtimes(J, u)

    return f


def _stage_residual(x, u, p, c):
    """``[Phi^1/2 (chi - chi_d); Psi_nu^1/2 (nu - nu_ref)]`` (8, 1)."""
    return ca.vertcat(c[C_SQRT_PHI] * (x - ca.DM(CHI_D)), c[C_SQRT_PSI_NU] * (u - p[7:13]))


def _terminal_residual(x, p, c):
    """``Phi^1/2 (chi_N - chi_d)`` (2, 1)."""
    return c[C_SQRT_PHI] * (x - ca.DM(CHI_D))


class IBVSMPCController:
    """IBVS-MPC on the velocity interface: one solve per reliable frame, the command held in between.

    Attributes
    ----------
    solver_wrapper : callable or None
        ``solver_wrapper(ocp) -> ocp`` applied to the OCP built at each
        :meth:`reset` (None: the OCP itself); the seam for fault injection,
        as :class:`vs_lib.controllers.vmpc.VMPCController`'s.
    """

    name = "ibvs-mpc"

    def __init__(self, params: IBVSMPCParams | None = None):
        self.params = params or IBVSMPCParams()
        self.solver_wrapper = None

    def reset(self, scenario) -> None:
        pr = self.params
        cam = scenario.camera
        self._camera = cam
        self._rows = scenario.rows.normalized(cam)
        self._v_hd, self._rho_d = scenario.v_hd, scenario.rho_d
        self._terrain = pr.terrain or TerrainLawParams.for_camera(cam)
        R_BC = np.array(cam.R_BC, dtype=float)
        # the weights and the camera offset are constants of the OCP (one compiled OCP serves every
        # weight); the camera's rotation enters as numbers, part of the OCP's structure
        constants = np.concatenate([np.sqrt(np.asarray(pr.phi, float)), np.sqrt(np.asarray(pr.psi_nu, float)),
                                    np.asarray(cam.t_BC, float)])
        lim = np.r_[[pr.v_max] * 3, [pr.w_max] * 3]
        self._lb, self._ub = -lim, lim
        ocp = LeastSquaresOcp(_image_kinematics(R_BC), _stage_residual, _terminal_residual, nx=2, nu=6, n_p=13,
                              u_lb=-lim, u_ub=lim, options=pr.ocp, constants=constants,
                              structure_key=("ibvs-mpc", tuple(R_BC.ravel())))
        self.ocp = self.solver_wrapper(ocp) if self.solver_wrapper is not None else ocp
        # one solve per frame, the command held in between: the solve's budget is a frame period
        self.guard = SolverGuard(self._lb, self._ub, tick_s=1.0 / scenario.camera_sensor.rate_hz)
        self.failsafe = Failsafe(pr.failsafe, pr.max_blind_s, max_solver_failures=pr.max_failures)
        self._cmd = hold_command()
        self._stats = None
        self._tracking = False
        self.n_failures = 0
        self.n_solves = 0

    def _solve(self, image, psi):
        heading = np.array([math.cos(psi[2]), math.sin(psi[2]), 0.0])
        vz = vertical_velocity_reference(image.rho, image.rho_f, self._rho_d, self._v_hd, self._terrain)
        nu_ref = np.r_[self._v_hd * heading + np.array([0.0, 0.0, vz]), 0.0, 0.0, 0.0]
        p = np.r_[psi, self._rows, image.z, nu_ref]
        res = self.guard.solve(self.ocp, image.chi, p, u_guess=nu_ref)
        self._stats = res.stats
        self.n_solves += 1
        self.n_failures += int(not res.ok)
        return res

    def update(self, t, meas, image) -> VelocityCommand:
        self._stats = None            # diagnostics report a solve only on the tick it happened
        fs = self.failsafe
        reliable = image is not None and image.reliable
        if image is not None:
            fs.frame(t, bool(image.reliable))
        mode = fs.tick(t)
        if mode != TRACK:
            if mode == HOLD and fs.cause == SOLVER and reliable:
                fs.solver(t, self._solve(image, meas.psi).ok)   # keep solving in the hold
            self._tracking = False
            self._cmd = hold_command()
            return self._cmd
        if not reliable:
            return self._cmd
        if not self._tracking:         # (re)starting: the old plan is stale
            self._tracking = True
            self.ocp.reset()
        psi = meas.psi
        res = self._solve(image, psi)
        if fs.solver(t, res.ok) != TRACK:
            self._tracking = False
            self._cmd = hold_command()
            return self._cmd
        nu = res.u if res.ok else first_input_of_plan(self.ocp, self._lb, self._ub)
        if nu is None:
            self._cmd = hold_command()
            return self._cmd
        yaw_rate = float((euler_rate_matrix(psi) @ nu[3:])[2])
        self._cmd = VelocityCommand(v=nu[:3].copy(), yaw_rate=yaw_rate)
        return self._cmd

    def diagnostics(self) -> dict:
        s = self._stats
        nan = math.nan
        return {"solve_ms": s.time_ms if s else nan, "solve_iter": float(s.iterations) if s else nan,
                "solve_ok": float(s.success) if s else nan, "cost": s.cost if s else nan,
                "failsafe_mode": self.failsafe.mode_code}

    def events(self) -> dict:
        return {"solves": self.n_solves, "solver_failures": self.n_failures,
                "qp_fallbacks": getattr(self.ocp, "n_qp_fallbacks", 0),
                **self.guard.events(), **self.failsafe.events()}
