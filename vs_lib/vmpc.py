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
``"riccati"`` uses the full weight ``P_N`` of :mod:`vs_lib.terminal` (ours,
beyond the paper): the Riccati solution of the error dynamics linearized at
the cruise, on the yaw-invariant error of
:func:`vs_lib.terminal.heading_frame_error`, as the residual ``L^T e`` with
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
:class:`~vs_lib.commands.VelocityCommand` of zero velocity and yaw rate,
which brakes and holds position on the state measurements alone, the
failsafe a PX4 vehicle falls back to (a levelling thrust-and-rates hover
without velocity feedback keeps whatever climb rate it had). The estimator
is told the hover input ``c = m g``, zero rates, meanwhile. All are counted.
"""

from __future__ import annotations

import dataclasses
import math

import casadi as ca
import numpy as np

from vs_lib import _generated as gen
from vs_lib import state as S
from vs_lib.backends import CASADI
from vs_lib.commands import CtbrCommand, VelocityCommand
from vs_lib.eskf import ESKFParams
from vs_lib.estimation import FeatureEstimator
from vs_lib.model import GRAVITY
from vs_lib.ocp import LeastSquaresOcp, OcpOptions
from vs_lib.terrain import TerrainLawParams, vertical_velocity_reference

#: Table III: (phi_theta, phi_r).
AGGRESSIVE = (0.2, 1.0)
CONSERVATIVE = (0.3, 0.3)
#: Table II(b), column R: the whole Phi of the small-vehicle experiments.
PAPER_REAL_PHI = (0.3, 0.1, 0.01, 0.1)

#: Terminal costs of :class:`VMPCParams` (``terminal``).
TERMINALS = ("paper", "riccati")


def _weights(name, v, n):
    a = np.asarray(v, dtype=float)
    if a.shape != (n,):
        raise ValueError(f"{name} must be {n} diagonal weights, got shape {a.shape}")
    if not np.all(np.isfinite(a)) or np.any(a < 0):
        raise ValueError(f"{name} must be finite and >= 0 (positive semi-definite), got {a.tolist()}")
    return a


@dataclasses.dataclass(frozen=True)
class VMPCParams:
    """Weights, horizon and bounds of the VMPC (Table II, III).

    Attributes
    ----------
    phi : tuple (4,)
        ``Phi`` on ``[theta - pi/2, r, v_h - v_hd, v_z - v_zd]``; Table II(b):
        ``(phi_theta, phi_r, 0.01, 1)``, aggressive ``(0.2, 1.0)``.
    phi_N : tuple (4,) or None
        Terminal weight ``Phi_N`` (None: ``Phi``, as in the paper).
    psi : tuple (3,)
        ``Psi`` on the body rates (Table II(a)), (rad/s)^-2.
    psi_c : float
        Weight on ``(c - m g) / (m g)`` (ours, see the module docstring).
    ocp : OcpOptions
    w_max : tuple (3,)
        Body-rate bounds, rad/s.
    c_min_g, c_max_g : float
        Thrust bounds as multiples of ``m g``.
    terrain : TerrainLawParams or None
    max_failures : int
        Consecutive failed solves before the safe hover (>= 1).
    max_hold_s : float
        ESKF-VMPC: longest hold of a command without a fresh reliable frame, s
        (> 0; ours: 0.5 s, 5 frame periods of the small vehicle's camera).
    max_predict_s : float
        ESKF-PRE-VMPC: longest flight on feature prediction alone, s (> 0;
        ours: 2 s, over which the prediction error of notebook 06 stays small).

    terminal : str
        ``"paper"``: terminal weight ``Phi_N`` on ``x_o`` (Eq. 22);
        ``"riccati"``: the full Riccati weight of :mod:`vs_lib.terminal` (ours).
    terminal_margin : float
        ``kappa >= 0``: the Riccati weight is ``(1 + kappa) P_LQR``, the slack
        that lets Assumption 1 hold for the nonlinear step near the
        reference (:func:`vs_lib.terminal.riccati_terminal_weight`); unused
        with ``"paper"``.
    """

    phi: tuple = (0.2, 1.0, 0.01, 1.0)
    phi_N: tuple | None = None
    psi: tuple = (0.05, 0.05, 0.01)
    psi_c: float = 1e-3
    ocp: OcpOptions = OcpOptions()
    w_max: tuple = (1.5, 1.5, 1.0)
    c_min_g: float = 0.3
    c_max_g: float = 1.8
    terrain: TerrainLawParams | None = None
    max_failures: int = 5
    max_hold_s: float = 0.5
    max_predict_s: float = 2.0
    terminal: str = "paper"
    terminal_margin: float = 0.2

    def __post_init__(self):
        _weights("VMPCParams.phi", self.phi, 4)
        if self.phi_N is not None:
            _weights("VMPCParams.phi_N", self.phi_N, 4)
        _weights("VMPCParams.psi", self.psi, 3)
        if not (math.isfinite(self.psi_c) and self.psi_c >= 0):
            raise ValueError(f"VMPCParams.psi_c must be >= 0, got {self.psi_c}")
        w = np.asarray(self.w_max, float)
        if w.shape != (3,) or np.any(w <= 0):
            raise ValueError(f"VMPCParams.w_max must be three rate bounds > 0 rad/s, got {self.w_max}")
        if not (0 <= self.c_min_g < 1 < self.c_max_g):
            raise ValueError(f"VMPCParams thrust bounds must satisfy 0 <= c_min_g < 1 < c_max_g, "
                             f"got {self.c_min_g}, {self.c_max_g}")
        if not (isinstance(self.max_failures, int) and self.max_failures >= 1):
            raise ValueError(f"VMPCParams.max_failures must be an integer >= 1, got {self.max_failures!r}")
        for name in ("max_hold_s", "max_predict_s"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"VMPCParams.{name} must be > 0, got {v!r}")
        if self.terminal not in TERMINALS:
            raise ValueError(f"VMPCParams.terminal must be one of {TERMINALS}, got {self.terminal!r}")
        if not (isinstance(self.terminal_margin, (int, float)) and math.isfinite(self.terminal_margin)
                and self.terminal_margin >= 0):
            raise ValueError(f"VMPCParams.terminal_margin must be finite and >= 0, got {self.terminal_margin!r}")
        if self.terminal == "riccati":
            if self.phi_N is not None:
                raise ValueError("VMPCParams.phi_N is the paper terminal's weight; with terminal='riccati' "
                                 "the terminal weight comes from the Riccati equation: leave phi_N None")
            if self.psi_c <= 0 or min(self.psi) <= 0:
                raise ValueError(f"VMPCParams.terminal='riccati' needs positive input weights psi and psi_c "
                                 f"(the Riccati equation's R > 0), got psi={tuple(self.psi)}, psi_c={self.psi_c}")

    @classmethod
    def with_weights(cls, setting: str, **kw) -> "VMPCParams":
        """``"aggressive"`` or ``"conservative"`` (Table III) with the rest of Table II."""
        table = {"aggressive": AGGRESSIVE, "conservative": CONSERVATIVE}
        if setting not in table:
            raise ValueError(f"setting must be 'aggressive' or 'conservative', got {setting!r}")
        th, r = table[setting]
        return cls(phi=(th, r, 0.01, 1.0), **kw)

    @classmethod
    def paper_real(cls, **kw) -> "VMPCParams":
        """The small-vehicle weights, Table II(b) column R: ``Phi = diag(0.3, 0.1, 0.01, 0.1)``."""
        return cls(phi=PAPER_REAL_PHI, **kw)


def vmpc_dynamics(scenario):
    """The VMPC's continuous prediction model ``f(x, u, p)`` on CasADi symbols (Eq. 11, 21).

    ``p = [d_hat (5); z1; z2; v_hd; v_zd]`` (9,); only ``d_hat`` and the
    depths enter the dynamics.
    """
    cam = scenario.camera
    m, g = scenario.vehicle.mass, GRAVITY
    y1, y2 = scenario.rows.normalized(cam)
    R_BC, t_BC = cam.R_BC, cam.t_BC

    def f(x, u, p):
        return gen.unified_dynamics(x, u, p[0:5], m, g, y1, y2, p[5], p[6], R_BC, t_BC, xp=CASADI)

    return f


def output_error(x, p):
    """``x_o - x_od = [theta - pi/2; r; v_h - v_hd; v_z - v_zd]`` (4,1) on CasADi symbols (Eq. 19, 23)."""
    v_h = ca.cos(x[S.ALPHA]) * x[S.VX] + ca.sin(x[S.ALPHA]) * x[S.VY]
    return ca.vertcat(x[S.THETA] - math.pi / 2, x[S.R], v_h - p[7], x[S.VZ] - p[8])


def vmpc_residuals(params: VMPCParams, scenario):
    """The weighted stage and terminal residuals of the VMPC, ``(r(x, u, p), r_N(x, p))``.

    Stage: ``[Phi^1/2 (x_o - x_od); Psi^1/2 omega; psi_c^1/2 (c - m g)/(m g)]``.
    Terminal: ``Phi_N^1/2 (x_o - x_od)`` (``terminal="paper"``) or
    ``L^T e`` (``"riccati"``, :func:`vs_lib.terminal.riccati_terminal_weight`).
    """
    m, g = scenario.vehicle.mass, GRAVITY
    sphi = np.sqrt(np.asarray(params.phi, float))
    spsi = np.sqrt(np.asarray(params.psi, float))
    spc = math.sqrt(params.psi_c)

    def stage(x, u, p):
        return ca.vertcat(sphi * output_error(x, p), spsi * u[0:3], spc * (u[3] - m * g) / (m * g))

    if params.terminal == "riccati":
        from vs_lib import terminal as term      # terminal.py builds on this module
        _, _, info = term.riccati_terminal_weight(params, scenario)
        Lt = ca.DM(info.L.T)

        def terminal(x, p):
            return ca.mtimes(Lt, term.heading_frame_error(x, p, g))
    else:
        sphiN = np.sqrt(np.asarray(params.phi_N if params.phi_N is not None else params.phi, float))

        def terminal(x, p):
            return sphiN * output_error(x, p)

    return stage, terminal


def input_bounds(params: VMPCParams, scenario):
    """``(u_lb, u_ub)`` (4,) each: body-rate and thrust bounds."""
    mg = scenario.vehicle.mass * GRAVITY
    w = np.asarray(params.w_max, float)
    return np.r_[-w, params.c_min_g * mg], np.r_[w, params.c_max_g * mg]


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
