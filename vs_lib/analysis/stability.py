"""Stability checks of the VMPC's terminal ingredients (Eq. 25-31): the one-step decrease of the terminal cost on samples, the decrease shares along a closed loop, the nominal closed loop."""

from __future__ import annotations

import dataclasses
import math

import casadi as ca
import numpy as np

from vs_lib.controllers.ocp import LeastSquaresOcp, rk4
from vs_lib.controllers.vmpc_cost import vmpc_residuals
from vs_lib.controllers.vmpc_problem import VMPCParams, input_bounds, vmpc_dynamics
from vs_lib.controllers.vmpc_terminal import NEIGHBOURHOOD, reference
from vs_lib.model import state as S


def one_step_gain(P_N, A, B, R) -> np.ndarray:
    """``K`` (4, 8) minimizing ``||A e + B delta||^2_{P_N} + ||delta||^2_R`` for every ``e`` (``delta = -K e``).

    For the linear model this is the most favourable ``delta(e)`` Assumption 1
    could use with a given ``P_N``: if Eq. (27) fails with it, no ``delta`` works.
    """
    return np.linalg.solve(R + B.T @ P_N @ B, B.T @ P_N @ A)


def sample_errors(n: int, scale: float = 1.0, rng=None) -> np.ndarray:
    """``n`` errors ``e`` (n, 8) uniform in the box ``scale * NEIGHBOURHOOD``."""
    rng = np.random.default_rng(rng)
    return rng.uniform(-1.0, 1.0, (int(n), S.NX)) * scale * np.asarray(NEIGHBOURHOOD)


class NonlinearErrorModel:
    """The OCP's own RK4 step, stage cost and terminal cost in the error coordinates at the cruise.

    ``step(E, D)`` is ``F(x_ref + e, u_ref + delta, p_ref) - x_ref``; ``stage``
    is ``||r||^2`` and ``terminal`` is ``||r_N||^2`` of
    :func:`vs_lib.controllers.vmpc_problem.vmpc_residuals` for ``params`` (so the terminal cost is
    the paper's or the Riccati one, whichever ``params.terminal`` selects).
    Rows of ``E`` (n, 8) and ``D`` (n, 4) are samples.
    """

    def __init__(self, params: VMPCParams, scenario):
        self.params = params
        self.x_ref, self.u_ref, self.p_ref = reference(scenario)
        stage, terminal = vmpc_residuals(params, scenario)
        x, u, p = ca.SX.sym("x", S.NX), ca.SX.sym("u", S.NU), ca.SX.sym("p", 9)
        self._F = ca.Function("F", [x, u, p], [rk4(vmpc_dynamics(scenario), x, u, p, params.ocp.tp)])
        self._l = ca.Function("l", [x, u, p], [ca.sumsqr(stage(x, u, p))])
        self._V = ca.Function("V", [x, p], [ca.sumsqr(terminal(x, p))])
        self.u_lb, self.u_ub = input_bounds(params, scenario)

    def _cols(self, E, D=None):
        X = (self.x_ref + np.atleast_2d(E)).T
        if D is None:
            return X
        return X, (self.u_ref + np.atleast_2d(D)).T

    def step(self, E, D) -> np.ndarray:
        X, U = self._cols(E, D)
        return np.array(self._F.map(X.shape[1])(X, U, self.p_ref)).T - self.x_ref

    def stage(self, E, D) -> np.ndarray:
        X, U = self._cols(E, D)
        return np.array(self._l.map(X.shape[1])(X, U, self.p_ref)).ravel()

    def terminal(self, E) -> np.ndarray:
        X = self._cols(E)
        return np.array(self._V.map(X.shape[1])(X, self.p_ref)).ravel()


@dataclasses.dataclass(frozen=True)
class DecreaseResult:
    """Eq. (27) on a set of samples: ``gap = V(h(e, delta)) - V(e) + l(e, delta)``, holds where ``gap <= 0``.

    Attributes
    ----------
    n : int
        Number of samples.
    share_holds : float
        Share of the samples where the inequality holds (up to the tolerance).
    worst_violation : float
        Largest ``gap`` (> 0: a violation), in the paper's cost units.
    worst_relative : float
        Largest ``gap / l(e, delta)``: the violation as a share of the stage cost.
    median_relative : float
        Median of ``gap / l``.
    inputs_within_bounds : float
        Share of samples whose ``u_ref + delta`` respects the OCP's input bounds
        (nan for the linear check).
    gaps : ndarray (n,)
    """

    n: int
    share_holds: float
    worst_violation: float
    worst_relative: float
    median_relative: float
    inputs_within_bounds: float
    gaps: np.ndarray = dataclasses.field(repr=False)


@dataclasses.dataclass(frozen=True)
class DecreaseReport:
    """:func:`check_terminal_decrease` for the linear model and, optionally, the nonlinear step."""

    linear: DecreaseResult
    nonlinear: DecreaseResult | None


def _result(V1, V0, l, tol, in_bounds=math.nan) -> DecreaseResult:
    gap = V1 - V0 + l
    scale = np.maximum(np.maximum(np.abs(V0), l), 1e-300)
    holds = gap <= tol * scale
    rel = gap / np.maximum(l, 1e-300)
    return DecreaseResult(n=len(gap), share_holds=float(np.mean(holds)), worst_violation=float(np.max(gap)),
                          worst_relative=float(np.max(rel)), median_relative=float(np.median(rel)),
                          inputs_within_bounds=float(in_bounds), gaps=gap)


def check_terminal_decrease(P_N, K, A, B, Q, R, samples, nonlinear: NonlinearErrorModel | None = None,
                            tol: float = 1e-9) -> DecreaseReport:
    """Test Assumption 1 (Eq. 27) with ``delta(e) = -K e`` on sampled errors.

    Linear: ``h = A e + B delta``, ``V(e) = e^T P_N e``, ``l = e^T Q e + delta^T R delta``.
    Nonlinear (if ``nonlinear`` is given): ``h``, ``l`` and ``V`` of the OCP
    itself (:class:`NonlinearErrorModel`; ``V`` is its terminal residual,
    equal to ``e^T P_N e`` to second order when ``P_N`` is that model's weight).

    Parameters
    ----------
    P_N : ndarray (8, 8)
    K : ndarray (4, 8)
    A, B : ndarray (8, 8), (8, 4)
    Q, R : ndarray (8, 8), (4, 4)
    samples : ndarray (n, 8)
        State errors ``e = x - x_ref`` (e.g. :func:`sample_errors`).
    nonlinear : NonlinearErrorModel or None
    tol : float
        Relative tolerance on the gap (numerical equality counts as holding).

    Returns
    -------
    DecreaseReport
    """
    E = np.atleast_2d(np.asarray(samples, float))
    if E.shape[1] != S.NX:
        raise ValueError(f"samples must be (n, {S.NX}) state errors, got {E.shape}")
    D = -E @ np.asarray(K, float).T
    E1 = E @ A.T + D @ B.T
    quad = lambda M, X: np.einsum("ij,jk,ik->i", X, M, X)
    lin = _result(quad(P_N, E1), quad(P_N, E), quad(Q, E) + quad(R, D), tol)
    nl = None
    if nonlinear is not None:
        U = nonlinear.u_ref + D
        inb = np.mean(np.all((U >= nonlinear.u_lb - 1e-12) & (U <= nonlinear.u_ub + 1e-12), axis=1))
        nl = _result(nonlinear.terminal(nonlinear.step(E, D)), nonlinear.terminal(E), nonlinear.stage(E, D),
                     tol, inb)
    return DecreaseReport(linear=lin, nonlinear=nl)


# ---------------------------------------------------------------------------
# J* along a run (Theorem 1)
# ---------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class DecreaseShares:
    """How often the optimal cost decreased between solves ``lag`` ticks apart.

    Attributes
    ----------
    n : int
        Pairs ``(k, k + lag)`` with both solves successful and finite.
    lag : int
        Ticks between the compared solves.
    proof : float
        Share with ``J(k + lag) - J(k) <= -stage_scale * l(k)``, the inequality of the proof (Eq. 31).
    decrease : float
        Share with ``J(k + lag) < J(k)``.
    median_ratio : float
        Median of ``(J(k + lag) - J(k)) / l(k)`` (-1: exactly the proof's bound).
    """

    n: int
    lag: int
    proof: float
    decrease: float
    median_ratio: float


def decrease_shares(cost, stage_cost, lag: int = 1, stage_scale: float = 1.0, start: int = 0) -> DecreaseShares:
    """Shares of steps where ``J*`` fell by the proof's bound and where it fell at all.

    Parameters
    ----------
    cost, stage_cost : array_like (K,)
        ``J*(k)`` and the first stage ``l(k)`` of the plan at each tick (nan:
        no successful solve), in the same units (e.g. ``diagnostics["cost"]``
        and ``diagnostics["stage_cost"]`` of :class:`vs_lib.controllers.vmpc.VMPCController`).
    lag : int
        Compare ``J*(k + lag)`` with ``J*(k)`` (``tp / ts`` ticks: one prediction step).
    stage_scale : float
        Multiplies ``l(k)`` in the bound (``ts / tp`` for consecutive ticks
        when the MPC runs faster than its prediction step).
    start : int
        First tick used.
    """
    J = np.asarray(cost, float)[start:]
    lk = np.asarray(stage_cost, float)[start:]
    if int(lag) != lag or lag < 1:
        raise ValueError(f"lag must be a whole number >= 1 of ticks, got {lag}")
    J0, J1, l0 = J[:-lag], J[lag:], lk[:-lag]
    ok = np.isfinite(J0) & np.isfinite(J1) & np.isfinite(l0)
    dJ, l0 = (J1 - J0)[ok], l0[ok]
    if dJ.size == 0:
        return DecreaseShares(n=0, lag=int(lag), proof=math.nan, decrease=math.nan, median_ratio=math.nan)
    return DecreaseShares(n=int(dJ.size), lag=int(lag), proof=float(np.mean(dJ <= -stage_scale * l0)),
                          decrease=float(np.mean(dJ < 0)),
                          median_ratio=float(np.median(dJ / np.maximum(l0, 1e-300))))


def nominal_closed_loop(ocp: LeastSquaresOcp, x0, p, steps: int, u_guess=None) -> dict:
    """Run the MPC on its own prediction model: ``x+ = F(x, u0, p)``, one solve per ``tp``, ``p`` fixed.

    The setting of Theorem 1 (no model error, no estimator, the reference
    fixed), so what is left to break the decrease of ``J*`` is the solver
    (one Gauss-Newton step in RTI mode) and the terminal cost.

    Returns
    -------
    dict with ``x`` (steps + 1, 8), ``u`` (steps, 4), ``cost`` (steps,) the
    OCP's ``J*`` (1/2 sum of squares), ``stage_cost`` (steps,) the first stage
    of each plan in the same units, ``x_N`` (steps, 8) the predicted terminal
    state of each plan, ``success`` (steps,) bool.
    """
    x = np.asarray(x0, float).copy()
    p = np.asarray(p, float)
    xs, us, J, lk, xN, ok = [x.copy()], [], [], [], [], []
    ocp.reset()
    for _ in range(int(steps)):
        u, st = ocp.solve(x, p, u_guess=u_guess)
        J.append(st.cost)
        lk.append(0.5 * float(ca.sumsqr(ocp.r(x, u, p))) if st.success else math.nan)
        xN.append(ocp.trajectory()[0][-1])
        ok.append(st.success)
        x = np.array(ocp.F(x, u, p)).ravel()
        xs.append(x.copy())
        us.append(u.copy())
    return {"x": np.array(xs), "u": np.array(us), "cost": np.array(J), "stage_cost": np.array(lk),
            "x_N": np.array(xN), "success": np.array(ok)}
