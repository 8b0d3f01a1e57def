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

Failures (:mod:`vs_lib.controllers.failsafe`, :mod:`vs_lib.controllers.solver_guard`):
every solve goes through the solver guard (exceptions caught, status,
finiteness and bounds checked, deadline misses counted); a refused solve
falls back to the next input of the previous (shifted) plan, and after
``max_failures`` in a row the failsafe holds. Flying blind is bounded too:
ESKF-VMPC holds its last command at most ``max_hold_s`` without a fresh
reliable frame, ESKF-PRE-VMPC flies on prediction alone at most
``max_predict_s``; beyond that the failsafe holds (a burst of lost frames
on the small vehicle's analog link would otherwise hold a full-thrust
command for a second: a fly-away). A filter that fails its health check
(:mod:`vs_lib.estimation.health`) is dropped and restarted from the next
reliable frame, and the failsafe holds meanwhile. Every hold is the
autopilot's velocity hold (:func:`vs_lib.controllers.failsafe.hold_command`):
it brakes and holds position on the state measurements alone, the failsafe a
PX4 vehicle falls back to (a levelling thrust-and-rates hover without
velocity feedback keeps whatever climb rate it had, and with a thrust-map
error sinks). A hold is latched: it ends after a run of reliable frames with
a healthy estimate (and, after solver failures, a successful solve: the
controller keeps solving in the hold without applying the result). The
estimator is told the hover input ``c = m g``, zero rates, meanwhile. All
are counted.
"""

from __future__ import annotations

import math

import numpy as np

from vs_lib.controllers.failsafe import HOLD, SOLVER, TRACK, Failsafe, hold_command
from vs_lib.controllers.ocp import LeastSquaresOcp
from vs_lib.controllers.solver_guard import SolverGuard, first_input_of_plan
from vs_lib.controllers.terrain_law import TerrainLawParams, vertical_velocity_reference
from vs_lib.controllers.vmpc_cost import vmpc_constants, vmpc_stage_residual, vmpc_terminal_residual
from vs_lib.controllers.vmpc_problem import (
    N_P,
    P_D_HAT,
    P_DEPTHS,
    P_V_HD,
    P_V_ZD,
    VMPCParams,
    input_bounds,
    vmpc_model,
)
from vs_lib.estimation.eskf import ESKFParams
from vs_lib.estimation.feature_estimator import FeatureEstimator
from vs_lib.model import state as S
from vs_lib.model.unified import GRAVITY
from vs_lib.vehicle.commands import CtbrCommand, VelocityCommand

#: The diagnostics' keys of the estimated disturbance's entries.
_D_HAT_KEYS = tuple(f"d_hat_{i}" for i in range(5))


def build_vmpc_ocp(params: VMPCParams, scenario) -> LeastSquaresOcp:
    """The VMPC's OCP for a scenario's camera, rows and mass.

    Parameters of the OCP: ``p = [d_hat (5); z1; z2; v_hd; v_zd]`` (9,); its
    constants are the model's and the weights (:func:`vs_lib.controllers.vmpc_cost.vmpc_constants`),
    so every VMPC with the same horizon, terminal cost and camera rotation shares
    one set of compiled functions.
    """
    lb, ub = input_bounds(params, scenario)
    R_BC = np.array(scenario.camera.R_BC, dtype=float)

    def model(x, u, p, c):
        return vmpc_model(x, u, p, c, R_BC=R_BC)

    return LeastSquaresOcp(model, vmpc_stage_residual, vmpc_terminal_residual(params.terminal),
                           nx=S.NX, nu=S.NU, n_p=N_P, u_lb=lb, u_ub=ub, options=params.ocp,
                           constants=vmpc_constants(params, scenario),
                           structure_key=("vmpc", params.terminal, tuple(R_BC.ravel())))


class VMPCController:
    """ESKF-(PRE-)VMPC on the thrust-and-rates interface (see the module docstring).

    Parameters
    ----------
    prediction : bool
        ESKF-PRE-VMPC (True) or ESKF-VMPC (False).
    params : VMPCParams, optional
    eskf_params : ESKFParams, optional

    Attributes
    ----------
    solver_wrapper : callable or None
        ``solver_wrapper(ocp) -> ocp`` applied to the OCP built at each
        :meth:`reset`, before it is used (None: the OCP itself). A seam for
        fault injection (``python -m vs_lib faults``) and instrumentation; the
        wrapper must offer ``solve``, ``reset`` and ``trajectory``.
    """

    def __init__(self, prediction: bool = True, params: VMPCParams | None = None,
                 eskf_params: ESKFParams | None = None):
        self.prediction = prediction
        self.name = "eskf-pre-vmpc" if prediction else "eskf-vmpc"
        self.params = params or VMPCParams()
        self.estimator = FeatureEstimator("eskf-pre" if prediction else "eskf", eskf_params)
        self.solver_wrapper = None

    def reset(self, scenario) -> None:
        pr = self.params
        self._m = scenario.vehicle.mass
        self._hover = self._m * GRAVITY
        self._v_hd, self._rho_d = scenario.v_hd, scenario.rho_d
        self._terrain = pr.terrain or TerrainLawParams.for_camera(scenario.camera)
        ocp = build_vmpc_ocp(pr, scenario)
        self.ocp = self.solver_wrapper(ocp) if self.solver_wrapper is not None else ocp
        self._lb, self._ub = input_bounds(pr, scenario)
        # the solve's budget: a tick for ESKF-PRE-VMPC (a solve every tick), a frame period for ESKF-VMPC
        rate = scenario.state_sensor.rate_hz if self.prediction else scenario.camera_sensor.rate_hz
        self.guard = SolverGuard(self._lb, self._ub, tick_s=1.0 / rate)
        self.failsafe = Failsafe(pr.failsafe, pr.max_predict_s if self.prediction else pr.max_hold_s,
                                 max_solver_failures=pr.max_failures)
        self.estimator.reset(scenario)
        self._u = np.array([0.0, 0.0, 0.0, self._hover])
        self._x0, self._p = np.zeros(S.NX), np.zeros(N_P)      # the solve's inputs, filled in place
        self._stats = None
        self._stage_cost = math.nan
        self.n_failures = 0
        self.n_solves = 0
        self._tracking = False
        self._est = None

    def _hold(self) -> VelocityCommand:
        """The failsafe's hold; the estimator is told ``c = m g``, zero rates, and the next plan starts afresh."""
        self._u = np.array([0.0, 0.0, 0.0, self._hover])
        self._tracking = False
        return hold_command()

    def _solve(self, est, meas):
        """One guarded solve from the estimate; returns the :class:`GuardedSolve` (stats kept for diagnostics)."""
        x0, p = self._x0, self._p
        x0[S.CHI], x0[S.V], x0[S.PSI] = est.chi, est.v, meas.psi
        p[P_D_HAT], p[P_DEPTHS] = est.d_hat, est.z
        p[P_V_HD] = self._v_hd
        p[P_V_ZD] = vertical_velocity_reference(est.rho, est.rho_f, self._rho_d, self._v_hd, self._terrain)
        res = self.guard.solve(self.ocp, x0, p, u_guess=self._u)
        self._stats = res.stats
        self.n_solves += 1
        if res.ok:
            # first stage of the returned plan, same scaling as stats.cost (1/2 ||r||^2)
            stage_costs = getattr(self.ocp, "stage_costs", None)
            self._stage_cost = float(stage_costs[0]) if stage_costs is not None else math.nan
        else:
            self.n_failures += 1
        return res

    def update(self, t, meas, image) -> CtbrCommand | VelocityCommand:
        self._stats = None
        self._stage_cost = math.nan
        est = self.estimator.update(t, meas, image, u=self._u)
        self._est = est
        fs = self.failsafe
        if image is not None:   # a usable frame: reliable, and accepted by the filter's gate
            fs.frame(t, bool(image.reliable and est is not None and est.fresh))
        problem = None if est is not None else (self.estimator.problem or "no estimate yet")
        mode = fs.tick(t, problem)
        if mode != TRACK:
            if mode == HOLD and fs.cause == SOLVER and est is not None and (self.prediction or est.fresh):
                fs.solver(t, self._solve(est, meas).ok)   # in the hold, keep solving to see the solver recover
            return self._hold()
        if not self._tracking:                  # (re)starting: the old plan is stale
            self._tracking = True
            self.ocp.reset()
        if not self.prediction and not est.fresh:
            return CtbrCommand(c=float(self._u[3]), omega=self._u[0:3].copy())
        res = self._solve(est, meas)
        if fs.solver(t, res.ok) != TRACK:
            return self._hold()
        if res.ok:
            self._u = res.u
        else:
            u_plan = first_input_of_plan(self.ocp, self._lb, self._ub)   # the shifted previous plan's input
            if u_plan is None:
                return self._hold()
            self._u = u_plan
        return CtbrCommand(c=float(self._u[3]), omega=self._u[0:3].copy())

    def diagnostics(self) -> dict:
        """Per tick: solve time, iterations, success, ``cost`` (``J*`` of the returned plan) and
        ``stage_cost`` (its first stage), both as the OCP counts them (1/2 sum of squares; nan
        without a successful solve); the estimates ``chi_hat`` and ``d_hat``; the failsafe's mode
        (``failsafe_mode``: 0 wait, 1 track, 2 hold, 3 abort)."""
        s, e = self._stats, self._est
        nan = math.nan
        out = {"solve_ms": s.time_ms if s else nan, "solve_iter": float(s.iterations) if s else nan,
               "solve_ok": float(s.success) if s else nan, "cost": s.cost if s else nan,
               "stage_cost": self._stage_cost}
        # the same keys on every tick (the runner fixes the logged keys at the first tick, before any frame)
        theta, r = e.chi.tolist() if e is not None else (nan, nan)
        out.update({"chi_hat_theta": theta, "chi_hat_r": r,
                    **dict(zip(_D_HAT_KEYS, e.d_hat.tolist() if e is not None else (nan,) * 5)),
                    "failsafe_mode": self.failsafe.mode_code})
        return out

    def events(self) -> dict:
        return {"solves": self.n_solves, "solver_failures": self.n_failures,
                "qp_fallbacks": getattr(self.ocp, "n_qp_fallbacks", 0),
                "frames_rejected": self.estimator.n_rejected,
                "pseudo_rejected": self.estimator.n_pseudo_rejected,
                "estimator_resets": self.estimator.n_resets,
                **self.guard.events(), **self.failsafe.events()}
