"""A terminal cost for the VMPC that satisfies Assumption 1 near the reference (ours, beyond the paper).

The stability argument of Theorem 1 (Eq. 25-31) needs a terminal weight
``Phi_N`` and a local control law ``delta(e)`` with (Eq. 27)::

    ||h(e, delta(e))||^2_{P_N} <= ||e||^2_{P_N} - ||e||^2_Q - ||delta(e)||^2_R

The paper takes ``Phi_N = Phi``. Then the right-hand side is
``-||delta||^2_R <= 0`` while the left is ``>= 0``: the inequality can only
hold where one step lands on an unweighted error with zero input, so it fails
for almost every ``e``. This module builds a terminal weight that does
satisfy it, the usual way (Chen & Allgoewer 1998; Rawlings, Mayne & Diehl,
*Model Predictive Control*, Sec. 2.5):

1. **Linearize the error dynamics** at the reference, a cruise over a centred
   pipe (``theta = pi/2``, ``r = 0``, ``v = v_hd`` along the heading, level,
   ``c = m g``, ``d_hat = 0``, nominal depths ``fu D / rho_d``), in discrete
   time with the OCP's RK4 step: ``e+ = A e + B delta`` with
   ``e = x - x_ref`` (8) and ``delta = u - u_ref`` (4). The stage cost is
   ``e^T Q e + delta^T R delta`` with ``Q = C_o^T Phi C_o`` (``C_o`` the
   Jacobian of the output error ``x_o - x_od`` in ``x``) and
   ``R = diag(Psi, psi_c / (m g)^2)``, as the OCP's residuals weigh them.
2. **Remove the uncontrollable direction.** ``theta + alpha`` (the pipe's
   heading in W) cannot be changed by any input (``python -m vs_lib check``);
   its eigenvalue is 1, so ``(A, B)`` is not stabilizable and the Riccati
   equation has no stabilizing solution in the 8 states. The model is
   invariant to a rotation of the whole scene about the vertical: turning
   ``alpha`` by ``s`` together with the velocity (``e_alpha = s``,
   ``e_vy = v_hd s``) changes nothing the model or the cost sees
   (``A v = v``, ``Q v = 0`` for that direction ``v``). We therefore work in
   the 7 yaw-invariant coordinates ``z = (theta, r, v_h, v_lat, v_z, phi,
   beta)``, the velocity in the heading frame (``v_h`` along it, ``v_lat``
   across), which leave ``alpha`` out: ``z = T e`` to first order, ``T``
   (7, 8) with ``T v = 0``, and ``T A = A_r T``, ``T B = B_r``. In ``z`` the
   heading mode is gone and ``(A_r, B_r)`` is controllable. (Simply dropping
   ``alpha`` while keeping ``v_y`` in W would not be exact: at the cruise
   ``r_dot`` depends on ``v_y - v_hd (theta + alpha - pi/2)``, the speed across
   the *pipe*, and ``alpha`` enters there.)
3. **Riccati.** ``P_r, K_r`` from ``control.dlqr(A_r, B_r, Q_r, R)``; the
   terminal weight is ``P_N = (1 + kappa) T^T P_r T`` (PSD, rank 7, zero on
   the heading direction) with the local law ``delta = -K e``, ``K = K_r T``.
   For the linear model the LQR solution turns Eq. (27) into an equality; the
   factor ``1 + kappa`` (``VMPCParams.terminal_margin``) leaves a slack
   ``kappa (||e||^2_Q + ||delta||^2_R)`` that absorbs the (cubic) nonlinear
   remainder in a neighbourhood of the reference. Without it the nonlinear
   step violates Eq. (27) on about half of any neighbourhood.

In the OCP the terminal residual is ``L^T e_z`` (``P_N = L L^T`` on the 7
coordinates, Cholesky) with ``e_z`` from :func:`heading_frame_error`, which
is the same to first order and holds for any heading of the pipe in W.
:func:`heading_frame_error` also tilts the reference attitude so that the
thrust cancels the estimated acceleration disturbance ``d_hat[2:5]``
(with ``d_hat = 0`` it is level), so a steady disturbance does not make the
terminal cost pull the vehicle level; ``d_hat`` on the feature channels is
not compensated in the reference. ``P_N`` itself is computed once, at
``d_hat = 0`` and the nominal depths.

:func:`check_terminal_decrease` tests Eq. (27) on sampled errors, for the
linear model and for the OCP's own nonlinear step and costs
(:class:`NonlinearErrorModel`). :func:`decrease_shares` measures the
decrease of ``J*`` of Theorem 1 along a run; :func:`nominal_closed_loop`
runs the MPC on its own prediction model (plant = model, ``p`` fixed,
one solve per ``tp``), the setting of the theorem.

The costs here are the paper's (sums of squares, no factor 1/2); the OCP's
``SolveStats.cost`` is half of that, which scales both sides of every
inequality alike.
"""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

import casadi as ca
import numpy as np

from vs_lib.controllers.ocp import rk4
from vs_lib.controllers.vmpc_problem import VMPCParams, output_error, vmpc_dynamics
from vs_lib.model import state as S
from vs_lib.model.unified import GRAVITY

#: The yaw-invariant error coordinates of :func:`heading_frame_error`.
REDUCED_NAMES = ("theta", "r", "v_h", "v_lat", "vz", "phi", "beta")


#: Half-widths of the box of sampled state errors ``e = x - x_ref`` at scale 1:
#: theta (rad), r (-), vx, vy, vz (m/s), phi, beta, alpha (rad).
NEIGHBOURHOOD = (0.05, 0.05, 0.1, 0.1, 0.1, 0.05, 0.05, 0.05)


def _casadi(*a) -> bool:
    return any(isinstance(v, (ca.SX, ca.MX, ca.DM)) for v in a)


def heading_frame_error(x, p, g: float = GRAVITY):
    """The yaw-invariant error ``z - z_ref`` (7,) of the Riccati terminal cost.

    ``z = (theta, r, v_h, v_lat, v_z, phi, beta)``: the velocity in the
    heading frame, ``v_h = cos(alpha) v_x + sin(alpha) v_y`` (Eq. 18) and
    ``v_lat = -sin(alpha) v_x + cos(alpha) v_y``; ``alpha`` itself is left out
    (see the module docstring). Reference
    ``z_ref = (pi/2, 0, v_hd, 0, v_zd, phi_ref, beta_ref)`` where
    ``(phi_ref, beta_ref)`` point the thrust along
    ``a = (-d_x, -d_y, g - d_z)`` (``d = d_hat[2:5]``, in W, expressed in the
    heading frame), the attitude that holds the velocity against the
    estimated disturbance; level for ``d_hat = 0``.

    Parameters
    ----------
    x : array_like (8,) or CasADi (8, 1)
    p : array_like (9,) or CasADi (9, 1)
        ``[d_hat (5); z1; z2; v_hd; v_zd]``.
    g : float
        Gravity magnitude, m/s^2.

    Returns
    -------
    ndarray (7,) or CasADi (7, 1)
    """
    if _casadi(x, p):
        cos, sin, atan2, sqrt = ca.cos, ca.sin, ca.atan2, ca.sqrt
    else:
        x, p = np.asarray(x, float), np.asarray(p, float)
        if x.shape != (S.NX,) or p.shape != (9,):
            raise ValueError(f"x must be (8,) and p (9,), got {x.shape} and {p.shape}")
        cos, sin, atan2, sqrt = np.cos, np.sin, np.arctan2, np.sqrt
    ca_, sa = cos(x[S.ALPHA]), sin(x[S.ALPHA])
    v_h = ca_ * x[S.VX] + sa * x[S.VY]
    v_lat = -sa * x[S.VX] + ca_ * x[S.VY]
    ax, ay, az = -p[2], -p[3], g - p[4]
    a_h, a_l = ca_ * ax + sa * ay, -sa * ax + ca_ * ay
    # R_WB e3 in the heading frame is (sin(beta) cos(phi), -sin(phi), cos(beta) cos(phi))
    phi_ref = atan2(-a_l, sqrt(a_h ** 2 + az ** 2))
    beta_ref = atan2(a_h, az)
    e = [x[S.THETA] - math.pi / 2, x[S.R], v_h - p[7], v_lat, x[S.VZ] - p[8],
         x[S.PHI] - phi_ref, x[S.BETA] - beta_ref]
    return ca.vertcat(*e) if _casadi(x, p) else np.array(e, dtype=float)


class ErrorLinearization(NamedTuple):
    """The VMPC's error dynamics linearized at the cruise (see the module docstring).

    ``e+ = A e + B delta``, ``e = x - x_ref`` (8), ``delta = u - u_ref`` (4),
    stage cost ``e^T Q e + delta^T R delta``; reduced to ``z = T e`` (7):
    ``z+ = A_r z + B_r delta``, ``Q = T^T Q_r T``, ``C_o = C_r T``.
    """

    A: np.ndarray         #: (8, 8) d F / d x at the reference
    B: np.ndarray         #: (8, 4) d F / d u
    C_o: np.ndarray       #: (4, 8) d (x_o - x_od) / d x
    Q: np.ndarray         #: (8, 8) C_o^T Phi C_o
    R: np.ndarray         #: (4, 4) diag(Psi, psi_c / (m g)^2)
    T: np.ndarray         #: (7, 8) d heading_frame_error / d x
    A_r: np.ndarray       #: (7, 7)
    B_r: np.ndarray       #: (7, 4)
    C_r: np.ndarray       #: (4, 7)
    Q_r: np.ndarray       #: (7, 7)
    x_ref: np.ndarray     #: (8,) the cruise state (alpha = 0: the pipe along x_W)
    u_ref: np.ndarray     #: (4,) (0, 0, 0, m g)
    p_ref: np.ndarray     #: (9,) (0 (5), z, z, v_hd, 0)
    tp: float             #: step of the discrete model, s


def reference(scenario) -> tuple:
    """``(x_ref (8,), u_ref (4,), p_ref (9,))``: the cruise over a centred pipe along ``x_W``.

    Nominal depths ``fu D / rho_d`` (Eq. 6), ``v_hd`` of the scenario, ``v_zd = 0``,
    ``d_hat = 0``.
    """
    z = scenario.camera.fu * scenario.pipeline.D / scenario.rho_d
    x_ref = np.zeros(S.NX)
    x_ref[S.THETA], x_ref[S.VX] = math.pi / 2, scenario.v_hd
    u_ref = np.array([0.0, 0.0, 0.0, scenario.vehicle.mass * GRAVITY])
    p_ref = np.r_[np.zeros(S.ND), z, z, scenario.v_hd, 0.0]
    return x_ref, u_ref, p_ref


def linearize_error_dynamics(params: VMPCParams, scenario) -> ErrorLinearization:
    """Linearize the VMPC's RK4 step at the cruise and reduce it to the yaw-invariant coordinates.

    Parameters
    ----------
    params : VMPCParams
        Supplies ``Phi``, ``Psi``, ``psi_c`` and the step ``ocp.tp``.
    scenario : vs_lib.sim.scenarios.Scenario
        Camera, rows, mass, pipe diameter, ``rho_d`` and ``v_hd``.

    Returns
    -------
    ErrorLinearization

    Raises
    ------
    RuntimeError
        If the reference is not an equilibrium of the step or the model is not
        invariant to the heading (both would be bugs in the model).
    """
    tp = params.ocp.tp
    m = scenario.vehicle.mass
    x_ref, u_ref, p_ref = reference(scenario)
    x, u, p = ca.SX.sym("x", S.NX), ca.SX.sym("u", S.NU), ca.SX.sym("p", 9)
    xn = rk4(vmpc_dynamics(scenario), x, u, p, tp)
    lin_f = ca.Function("lin_error", [x, u, p], [xn, ca.jacobian(xn, x), ca.jacobian(xn, u),
                                         ca.jacobian(output_error(x, p), x),
                                         ca.jacobian(heading_frame_error(x, p), x)])
    x1, A, B, C_o, T = (np.array(M, dtype=float) for M in lin_f(x_ref, u_ref, p_ref))
    if np.max(np.abs(x1.ravel() - x_ref)) > 1e-9:
        raise RuntimeError(f"the cruise is not an equilibrium of the RK4 step: F - x_ref = {x1.ravel() - x_ref}")
    T_pinv = np.linalg.pinv(T)
    A_r, B_r, C_r = T @ A @ T_pinv, T @ B, C_o @ T_pinv
    if np.max(np.abs(T @ A - A_r @ T)) > 1e-9 or np.max(np.abs(C_o - C_r @ T)) > 1e-12:
        raise RuntimeError("the linearized model or cost is not invariant to the heading: "
                           "the reduction to heading-frame coordinates is not exact")
    Phi = np.diag(np.asarray(params.phi, float))
    R = np.diag(np.r_[np.asarray(params.psi, float), params.psi_c / (m * GRAVITY) ** 2])
    return ErrorLinearization(A=A, B=B, C_o=C_o, Q=C_o.T @ Phi @ C_o, R=R, T=T, A_r=A_r, B_r=B_r, C_r=C_r,
                              Q_r=C_r.T @ Phi @ C_r, x_ref=x_ref, u_ref=u_ref, p_ref=p_ref, tp=tp)


@dataclasses.dataclass(frozen=True, eq=False)
class RiccatiInfo:
    """What :func:`riccati_terminal_weight` computed besides ``P_N`` and ``K``.

    Attributes
    ----------
    lin : ErrorLinearization
    P_r : ndarray (7, 7)
        The terminal weight on the heading-frame error, ``(1 + margin) P_lqr``.
    P_lqr : ndarray (7, 7)
        The stabilizing solution of the DARE of ``(A_r, B_r, Q_r, R)``.
    K_r : ndarray (4, 7)
        The LQR gain in the reduced coordinates (``delta = -K_r z``).
    L : ndarray (7, 7)
        Lower-triangular ``L`` with ``P_r = L L^T`` (the OCP's residual is ``L^T e_z``).
    margin : float
        ``kappa`` of ``P_r = (1 + kappa) P_lqr``.
    closed_loop_eigs : ndarray (7,)
        Eigenvalues of ``A_r - B_r K_r``.
    dare_residual : float
        Largest entry of the DARE's residual at ``P_lqr``.
    """

    lin: ErrorLinearization
    P_r: np.ndarray
    P_lqr: np.ndarray
    K_r: np.ndarray
    L: np.ndarray
    margin: float
    closed_loop_eigs: np.ndarray
    dare_residual: float


def dare_residual(P, A, B, Q, R) -> np.ndarray:
    """``A^T P A - P - A^T P B (R + B^T P B)^-1 B^T P A + Q`` (zero at a DARE solution)."""
    G = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
    return A.T @ P @ A - P - A.T @ P @ B @ G + Q


def riccati_terminal_weight(params: VMPCParams, scenario, margin: float | None = None):
    """The Riccati terminal weight ``P_N`` (8, 8) and the local law ``delta = -K e``.

    Parameters
    ----------
    params : VMPCParams
        Weights and ``ocp.tp``; ``terminal_margin`` is the default margin.
    scenario : vs_lib.sim.scenarios.Scenario
    margin : float or None
        ``kappa >= 0`` in ``P_N = (1 + kappa) T^T P_lqr T`` (None: ``params.terminal_margin``).

    Returns
    -------
    P_N : ndarray (8, 8)
        Symmetric PSD, rank 7 (zero on the heading direction).
    K : ndarray (4, 8)
        ``K_r T``.
    info : RiccatiInfo
    """
    kappa = params.terminal_margin if margin is None else float(margin)
    if not (math.isfinite(kappa) and kappa >= 0):
        raise ValueError(f"margin must be finite and >= 0, got {margin}")
    if params.psi_c <= 0 or min(params.psi) <= 0:
        raise ValueError(f"the Riccati equation needs R > 0: VMPCParams.psi and psi_c must be > 0, "
                         f"got psi={tuple(params.psi)}, psi_c={params.psi_c}")
    lin = linearize_error_dynamics(params, scenario)
    # lazy: python-control takes seconds to import and only the Riccati terminal needs it
    import control

    K_r, P_lqr, eigs = control.dlqr(lin.A_r, lin.B_r, lin.Q_r, lin.R)
    K_r, P_lqr = np.asarray(K_r, float), np.asarray(P_lqr, float)
    P_lqr = 0.5 * (P_lqr + P_lqr.T)
    P_r = (1.0 + kappa) * P_lqr
    L = np.linalg.cholesky(P_r)
    info = RiccatiInfo(lin=lin, P_r=P_r, P_lqr=P_lqr, K_r=K_r, L=L, margin=kappa,
                       closed_loop_eigs=np.asarray(eigs),
                       dare_residual=float(np.max(np.abs(dare_residual(P_lqr, lin.A_r, lin.B_r, lin.Q_r, lin.R)))))
    return lin.T.T @ P_r @ lin.T, K_r @ lin.T, info
