"""The VMPC's problem (Eq. 18-23): weights, the prediction model, the output residuals and the input bounds."""

from __future__ import annotations

import dataclasses
import math

import casadi as ca
import numpy as np

from vs_lib import validation as check
from vs_lib.controllers.failsafe import FailsafeParams
from vs_lib.controllers.ocp import OcpOptions
from vs_lib.controllers.terrain_law import TerrainLawParams
from vs_lib.model import _generated as gen
from vs_lib.model import state as S
from vs_lib.model.backends import CASADI
from vs_lib.model.unified import GRAVITY

#: Table III: (phi_theta, phi_r).
AGGRESSIVE = (0.2, 1.0)


CONSERVATIVE = (0.3, 0.3)


#: Table II(a): the weights of the velocity errors in Phi, (phi_vh, phi_vz); with (phi_theta, phi_r) of
#: Table III they make the whole ``Phi = diag(phi_theta, phi_r, phi_vh, phi_vz)``.
PHI_V = (0.01, 1.0)


#: Table II(b), column R: the whole Phi of the small-vehicle experiments.
PAPER_REAL_PHI = (0.3, 0.1, 0.01, 0.1)


#: Terminal costs of :class:`VMPCParams` (``terminal``).
TERMINALS = ("paper", "riccati")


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
        Consecutive failed solves before the failsafe's hold (>= 1).
    max_hold_s : float
        ESKF-VMPC's blind-flight limit: longest hold of a command without a fresh
        reliable frame, s (> 0; ours: 0.5 s, 5 frame periods of the small vehicle's camera).
    max_predict_s : float
        ESKF-PRE-VMPC's blind-flight limit: longest flight on feature prediction
        alone, s (> 0; ours: 2 s, over which the prediction error of notebook 06 stays small).
    failsafe : FailsafeParams
        The failsafe supervisor's resume, wait and give-up limits
        (:mod:`vs_lib.controllers.failsafe`).

    terminal : str
        ``"paper"``: terminal weight ``Phi_N`` on ``x_o`` (Eq. 22);
        ``"riccati"``: the full Riccati weight of :mod:`vs_lib.controllers.vmpc_terminal` (ours).
    terminal_margin : float
        ``kappa >= 0``: the Riccati weight is ``(1 + kappa) P_LQR``, the slack
        that lets Assumption 1 hold for the nonlinear step near the
        reference (:func:`vs_lib.controllers.vmpc_terminal.riccati_terminal_weight`); unused
        with ``"paper"``.
    """

    phi: tuple = (*AGGRESSIVE, *PHI_V)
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
    failsafe: FailsafeParams = FailsafeParams()
    terminal: str = "paper"
    terminal_margin: float = 0.2

    def __post_init__(self):
        C = "VMPCParams"
        check.diagonal(C, "phi", self.phi, 4, what="diagonal weights")
        if self.phi_N is not None:
            check.diagonal(C, "phi_N", self.phi_N, 4, what="diagonal weights")
        check.diagonal(C, "psi", self.psi, 3, what="diagonal weights")
        check.nonnegative(C, "psi_c", self.psi_c)
        check.vector(C, "w_max", self.w_max, 3, low=0.0, low_open=True, unit="rad/s")
        if not (0 <= self.c_min_g < 1 < self.c_max_g):
            raise ValueError(f"VMPCParams thrust bounds must satisfy 0 <= c_min_g < 1 < c_max_g, "
                             f"got {self.c_min_g}, {self.c_max_g}")
        if not (isinstance(self.max_failures, int) and self.max_failures >= 1):
            raise ValueError(f"VMPCParams.max_failures must be an integer >= 1, got {self.max_failures!r}")
        for name in ("max_hold_s", "max_predict_s"):
            check.positive(C, name, getattr(self, name), unit="s", types=(int, float))
        if not isinstance(self.failsafe, FailsafeParams):
            raise TypeError(f"VMPCParams.failsafe must be a FailsafeParams, got {type(self.failsafe).__name__}")
        if self.terminal not in TERMINALS:
            raise ValueError(f"VMPCParams.terminal must be one of {TERMINALS}, got {self.terminal!r}")
        check.nonnegative(C, "terminal_margin", self.terminal_margin, types=(int, float))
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
        return cls.with_phi(*table[setting], **kw)

    @classmethod
    def with_phi(cls, phi_theta: float, phi_r: float, **kw) -> "VMPCParams":
        """``Phi = diag(phi_theta, phi_r, phi_vh, phi_vz)`` with the velocity weights :data:`PHI_V` of Table II."""
        return cls(phi=(phi_theta, phi_r, *PHI_V), **kw)

    @classmethod
    def paper_real(cls, **kw) -> "VMPCParams":
        """The small-vehicle weights, Table II(b) column R: ``Phi = diag(0.3, 0.1, 0.01, 0.1)``."""
        return cls(phi=PAPER_REAL_PHI, **kw)


#: Layout of the OCP's per-solve parameters ``p`` (9,): ``d_hat`` (5), the depths ``z1, z2`` (m) of the
#: two feature points at the last frame, ``v_hd`` and ``v_zd`` (m/s).
P_D_HAT, P_DEPTHS, P_V_HD, P_V_ZD = slice(0, 5), slice(5, 7), 7, 8
N_P = 9


#: Layout of the model constants ``c_model`` (15,) of the prediction model (:func:`model_constants`):
#: the mass (kg), the two feature rows (normalized image ordinates), the camera's rotation
#: ``R_BC`` (row by row) and its offset ``t_BC`` (m) in the body frame.
C_MASS = 0
C_ROWS = slice(1, 3)
C_R_BC = slice(3, 12)
C_T_BC = slice(12, 15)
N_MODEL_CONSTANTS = 15


def model_constants(scenario) -> np.ndarray:
    """The constants of the VMPC's prediction model for a scenario, ``c_model`` (15,) (layout ``C_*``)."""
    cam = scenario.camera
    c = np.zeros(N_MODEL_CONSTANTS)
    c[C_MASS] = scenario.vehicle.mass
    c[C_ROWS] = scenario.rows.normalized(cam)
    c[C_R_BC] = np.asarray(cam.R_BC, float).ravel()
    c[C_T_BC] = np.asarray(cam.t_BC, float).ravel()
    return c


def _matrix3(v):
    """A 3 x 3 matrix from its 9 entries row by row (numpy or CasADi)."""
    return np.reshape(v, (3, 3)) if isinstance(v, np.ndarray) else ca.reshape(v, 3, 3).T


def vmpc_model(x, u, p, c, R_BC=None):
    """The VMPC's continuous prediction model ``f(x, u, p, c)`` on CasADi symbols (Eq. 11, 21).

    ``p = [d_hat (5); z1; z2; v_hd; v_zd]`` (9,); only ``d_hat`` and the depths
    enter the dynamics. ``c`` starts with the model constants of :func:`model_constants`
    (mass, rows, camera mounting), as symbols or numbers. ``R_BC`` (3, 3), when
    given as numbers, replaces ``c``'s rotation: the VMPC's OCP passes the
    camera's rotation as numbers, whose zeros and ones prune about a fifth of the
    model's arithmetic (the rotation is then part of the OCP's structure, as the
    horizon is; both of the paper's vehicles have the same downward mounting).
    """
    y1, y2 = c[C_ROWS][0], c[C_ROWS][1]
    R = _matrix3(c[C_R_BC]) if R_BC is None else np.asarray(R_BC, float)
    z1, z2 = p[P_DEPTHS][0], p[P_DEPTHS][1]
    return gen.unified_dynamics(x, u, p[P_D_HAT], c[C_MASS], GRAVITY, y1, y2, z1, z2, R, c[C_T_BC], xp=CASADI)


def vmpc_dynamics(scenario):
    """The VMPC's continuous prediction model ``f(x, u, p)`` with a scenario's constants (Eq. 11, 21).

    ``p = [d_hat (5); z1; z2; v_hd; v_zd]`` (9,); see :func:`vmpc_model`.
    """
    c = model_constants(scenario)

    def f(x, u, p):
        return vmpc_model(x, u, p, c)

    return f


def output_error(x, p):
    """``x_o - x_od = [theta - pi/2; r; v_h - v_hd; v_z - v_zd]`` (4,1) on CasADi symbols (Eq. 19, 23)."""
    v_h = ca.cos(x[S.ALPHA]) * x[S.VX] + ca.sin(x[S.ALPHA]) * x[S.VY]
    return ca.vertcat(x[S.THETA] - math.pi / 2, x[S.R], v_h - p[P_V_HD], x[S.VZ] - p[P_V_ZD])


def input_bounds(params: VMPCParams, scenario):
    """``(u_lb, u_ub)`` (4,) each: body-rate and thrust bounds."""
    mg = scenario.vehicle.mass * GRAVITY
    w = np.asarray(params.w_max, float)
    return np.r_[-w, params.c_min_g * mg], np.r_[w, params.c_max_g * mg]
