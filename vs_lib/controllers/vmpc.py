"""The visual-servoing MPC (VMPC, Eq. 18-23) with disturbance compensation: ESKF-VMPC and ESKF-PRE-VMPC.

Prediction model: the unified model of Eq. (10) with the estimated lumped
disturbance ``d_hat`` held over the horizon (Eq. 11), RK4 with ``tp``; the
depths of the two feature points are held at the last frame's (Eq. 6).
Optimization output ``x_o = [theta; r; v_h; v_z]`` with
``v_h = cos(alpha) vx + sin(alpha) vy`` (Eq. 18-19), reference
``x_od = [pi/2; 0; v_hd; v_zd]`` with ``v_zd`` from Eq. (24) (Eq. 23).
Inputs: the body rates, weighted by ``Psi`` (Eq. 20, reference 0), and the
collective thrust. The paper does not weight the thrust; a least-squares
problem with an unweighted input has a Hessian that relies on the dynamics
alone, so we add a small weight (``psi_c``) on ``c - m g``, too small to
matter for tracking (the thrust stays free to fight the vertical error).

Controllers:

* ``"eskf-pre-vmpc"``: ESKF-PRE at the state rate, the MPC solved every tick.
* ``"eskf-vmpc"``: the ESKF and the MPC update only on a new reliable frame;
  the command is held in between.

Terminal cost (``VMPCParams.terminal``): ``"paper"`` weighs the terminal
output error with ``Phi_N`` (``Phi`` unless given), as Eq. (22) does;
``"riccati"`` uses the full weight ``P_N`` of :mod:`vs_lib.controllers.vmpc_terminal` (ours,
beyond the paper): the Riccati solution of the error dynamics linearized at
the cruise, on the yaw-invariant error of
:func:`vs_lib.controllers.vmpc_terminal.heading_frame_error`, as the residual ``L^T e`` with
``P_N = L L^T``. It is what Assumption 1 (Eq. 27) asks of a terminal cost near
the reference, which ``Phi_N = Phi`` is not (notebook 09).

Failures: a failed or non-finite solve falls back to the next input of the
previous (shifted) solution; after ``max_failures`` in a row, to the safe
hover. Flying blind is bounded too: ESKF-VMPC holds its last command at most
``max_hold_s`` without a fresh reliable frame, ESKF-PRE-VMPC flies on
prediction alone at most ``max_predict_s``; beyond that the safe hover takes
over until a frame arrives (a burst of lost frames on the small vehicle's
analog link would otherwise hold a full-thrust command for a second: a
fly-away). The safe hover is the autopilot's velocity hold: a
:class:`~vs_lib.vehicle.commands.VelocityCommand` of zero velocity and yaw rate,
which brakes and holds position on the state measurements alone, the
failsafe a PX4 vehicle falls back to (a levelling thrust-and-rates hover
without velocity feedback keeps whatever climb rate it had). The estimator
is told the hover input ``c = m g``, zero rates, meanwhile. All are counted.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from vs_lib.controllers.ocp import LeastSquaresOcp
from vs_lib.controllers.terrain_law import TerrainLawParams, vertical_velocity_reference
from vs_lib.controllers.vmpc_cost import vmpc_residuals
from vs_lib.controllers.vmpc_problem import VMPCParams, input_bounds, vmpc_dynamics
from vs_lib.estimation.eskf import ESKFParams
from vs_lib.estimation.feature_estimator import FeatureEstimator
from vs_lib.model import state as S
from vs_lib.model.unified import GRAVITY
from vs_lib.vehicle.commands import CtbrCommand, VelocityCommand


def build_vmpc_ocp(params: VMPCParams, scenario) -> LeastSquaresOcp:
    """The VMPC's OCP for a scenario's camera, rows and mass.

    Parameters of the OCP: ``p = [d_hat (5); z1; z2; v_hd; v_zd]`` (9,).
    """
    stage, terminal = vmpc_residuals(params, scenario)
    lb, ub = input_bounds(params, scenario)
    return LeastSquaresOcp(vmpc_dynamics(scenario), stage, terminal, nx=S.NX, nu=S.NU, n_p=9,
                           u_lb=lb, u_ub=ub, options=params.ocp)


class VMPCController:
    """ESKF-(PRE-)VMPC on the thrust-and-rates interface (see the module docstring)."""

    def __init__(self, prediction: bool = True, params: VMPCParams | None = None,
                 eskf_params: ESKFParams | None = None):
        self.prediction = prediction
        self.name = "eskf-pre-vmpc" if prediction else "eskf-vmpc"
        self.params = params or VMPCParams()
        self.estimator = FeatureEstimator("eskf-pre" if prediction else "eskf", eskf_params)

    def reset(self, scenario) -> None:
        pr = self.params
        self._m = scenario.vehicle.mass
        self._hover = self._m * GRAVITY
        self._v_hd, self._rho_d = scenario.v_hd, scenario.rho_d
        self._terrain = pr.terrain or TerrainLawParams.for_camera(scenario.camera)
        self.ocp = build_vmpc_ocp(pr, scenario)
        self.estimator.reset(scenario)
        self._u = np.array([0.0, 0.0, 0.0, self._hover])
        self._stats = None
        self._stage_cost = math.nan
        self._failures = 0
        self.n_failures = 0
        self.n_fallback_hover = 0
        self.n_solves = 0
        self.n_blind_hover_ticks = 0
        self.n_blind_episodes = 0
        self._blind = False
        self._t_fresh = -math.inf
        self._est = None

    def _safe_hover(self) -> VelocityCommand:
        """The autopilot's velocity hold (zero velocity and yaw rate); the estimator is told ``c = m g``."""
        self._u = np.array([0.0, 0.0, 0.0, self._hover])
        return VelocityCommand(v=np.zeros(3), yaw_rate=0.0)

    def update(self, t, meas, image) -> CtbrCommand | VelocityCommand:
        self._stats = None
        self._stage_cost = math.nan
        est = self.estimator.update(t, meas, image, u=self._u)
        self._est = est
        if est is None:                      # no frame yet: hover
            return CtbrCommand(c=self._hover, omega=np.zeros(3))
        if est.fresh:
            self._t_fresh = t
        elif self._t_fresh == -math.inf:
            self._t_fresh = t                # the first estimate counts as a frame
        limit = self.params.max_predict_s if self.prediction else self.params.max_hold_s
        if t - self._t_fresh > limit:        # flying blind too long: safe hover until a frame arrives
            self.n_blind_hover_ticks += 1
            self.n_blind_episodes += int(not self._blind)
            self._blind = True
            return self._safe_hover()
        if self._blind:                      # back from blind flight: the old plan is stale
            self._blind = False
            self.ocp.reset()
        if not self.prediction and not est.fresh:
            return CtbrCommand(c=float(self._u[3]), omega=self._u[0:3].copy())
        x0 = np.r_[est.chi, est.v, meas.psi]
        vzd = vertical_velocity_reference(est.rho, est.rho_f, self._rho_d, self._v_hd, self._terrain)
        p = np.r_[est.d_hat, est.z, self._v_hd, vzd]
        u, stats = self.ocp.solve(x0, p, u_guess=self._u)
        self._stats = stats
        self.n_solves += 1
        if stats.success:
            self._failures = 0
            self._u = u
            # first stage of the returned plan, same scaling as stats.cost (1/2 ||r||^2)
            self._stage_cost = 0.5 * float(ca.sumsqr(self.ocp.r(x0, u, p)))
        else:
            self._failures += 1
            self.n_failures += 1
            if self._failures >= self.params.max_failures:
                self.n_fallback_hover += 1
                self.ocp.reset()
                return self._safe_hover()
            else:
                _, U = self.ocp.trajectory()     # the shifted previous plan's first input
                self._u = U[0].copy()
        return CtbrCommand(c=float(self._u[3]), omega=self._u[0:3].copy())

    def diagnostics(self) -> dict:
        """Per tick: solve time, iterations, success, ``cost`` (``J*`` of the returned plan) and
        ``stage_cost`` (its first stage), both as the OCP counts them (1/2 sum of squares; nan
        without a successful solve); the estimates ``chi_hat`` and ``d_hat``."""
        s, e = self._stats, self._est
        nan = math.nan
        out = {"solve_ms": s.time_ms if s else nan, "solve_iter": float(s.iterations) if s else nan,
               "solve_ok": float(s.success) if s else nan, "cost": s.cost if s else nan,
               "stage_cost": self._stage_cost}
        # the same keys on every tick (the runner fixes the logged keys at the first tick, before any frame)
        out.update({"chi_hat_theta": e.chi[0] if e is not None else nan,
                    "chi_hat_r": e.chi[1] if e is not None else nan,
                    **{f"d_hat_{i}": e.d_hat[i] if e is not None else nan for i in range(5)}})
        return out

    def events(self) -> dict:
        return {"solves": self.n_solves, "solver_failures": self.n_failures,
                "hover_fallbacks": self.n_fallback_hover, "qp_fallbacks": self.ocp.n_qp_fallbacks,
                "blind_hover_episodes": self.n_blind_episodes, "blind_hover_ticks": self.n_blind_hover_ticks,
                "frames_rejected": self.estimator.n_rejected}
