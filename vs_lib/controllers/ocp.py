"""A shared builder for the least-squares optimal-control problems of the MPCs (CasADi).

Problem (multiple shooting, RK4 with step ``tp``, horizon ``N``)::

    min_{x_0..x_N, u_0..u_{N-1}}  1/2 sum_k ||r(x_k, u_k, p)||^2 + 1/2 ||r_N(x_N, p)||^2
    s.t.  x_0 = x_init (a bound),   x_{k+1} = F(x_k, u_k, p),   u_lb <= u_k <= u_ub

The residuals already carry the square roots of the weights (``r = W^1/2 (y - y_ref)``),
so the Gauss-Newton Hessian ``J_r^T J_r`` is exact for the cost and needs no second
derivatives of the model (measured with ``benchmarks/mpc_speed.py``: the exact
Hessian of a model of this size is most of IPOPT's time).

Solvers (``OcpOptions.solver``):

* ``"rti"`` (default): one Gauss-Newton SQP step per call (a real-time
  iteration), the QP built by one CasADi function and solved by a CasADi conic
  solver (``qp_solver``: the structure-exploiting ``"hpipm"`` by default, or
  ``"qrqp"``/``"osqp"``), warm started from the previous solution shifted by
  one step. Measured on the VMPC's OCP (N = 20, 8 states, 4 inputs): hpipm
  about 4x faster than qrqp, the same solution.
* ``"ipopt"``: converged interior point on the same problem (``expand=True``,
  primal and dual warm start), the reference.

Variables are ordered ``[x_0, u_0, x_1, u_1, ..., x_N]``.
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import NamedTuple

import casadi as ca
import numpy as np

from vs_lib import validation as check
from vs_lib.controllers.compile_cache import compiled

#: Solver modes of HPIPM's interior-point method (fastest to most robust).
HPIPM_MODES = ("speed_abs", "speed", "balance", "robust")


@dataclasses.dataclass(frozen=True)
class OcpOptions:
    """Horizon, integration and solver of an OCP.

    Attributes
    ----------
    N : int
        Horizon length, steps (>= 1).
    tp : float
        Prediction step, s (> 0).
    solver : str
        ``"rti"`` or ``"ipopt"``.
    qp_solver : str
        Conic solver of the RTI scheme (``"hpipm"``, ``"qrqp"``, ``"osqp"``).
    rti_iterations : int
        Gauss-Newton steps per call in ``"rti"`` mode (1 = real-time iteration).
    levenberg_marquardt : float
        Multiple of the identity added to the Gauss-Newton Hessian (>= 0).
    ipopt_max_iter : int
        Iteration limit of IPOPT.
    ipopt_tol : float
        IPOPT's tolerance.
    compile_qp : bool
        Compile the QP-data function (model, RK4 sensitivities, Gauss-Newton
        Hessian) to C with the system compiler, cached on disk
        (:mod:`vs_lib.controllers.compile_cache`); without a working compiler the CasADi
        virtual machine is used, with a warning. RTI only.
    hpipm_mode : str
        HPIPM's solver mode (``"speed_abs"``, ``"speed"``, ``"balance"``, ``"robust"``).
    """

    N: int = 20
    tp: float = 0.1
    solver: str = "rti"
    qp_solver: str = "hpipm"
    rti_iterations: int = 1
    levenberg_marquardt: float = 1e-6
    ipopt_max_iter: int = 200
    ipopt_tol: float = 1e-8
    compile_qp: bool = False
    hpipm_mode: str = "robust"

    def __post_init__(self):
        if int(self.N) != self.N or self.N < 1:
            raise ValueError(f"OcpOptions.N must be a whole number >= 1 (steps), got {self.N}")
        check.positive("OcpOptions", "tp", self.tp, unit="s")
        if self.solver not in ("rti", "ipopt"):
            raise ValueError(f"OcpOptions.solver must be 'rti' or 'ipopt', got {self.solver!r}")
        if self.qp_solver not in ("qrqp", "osqp", "hpipm"):
            raise ValueError(f"OcpOptions.qp_solver must be 'qrqp', 'osqp' or 'hpipm', got {self.qp_solver!r}")
        check.nonnegative("OcpOptions", "levenberg_marquardt", self.levenberg_marquardt)
        if not isinstance(self.compile_qp, bool):
            raise ValueError(f"OcpOptions.compile_qp must be True or False, got {self.compile_qp!r}")
        if self.hpipm_mode not in HPIPM_MODES:
            raise ValueError(f"OcpOptions.hpipm_mode must be one of {HPIPM_MODES}, got {self.hpipm_mode!r}")
        if int(self.rti_iterations) != self.rti_iterations or self.rti_iterations < 1:
            raise ValueError(f"OcpOptions.rti_iterations must be a whole number >= 1, got {self.rti_iterations}")
        check.positive("OcpOptions", "ipopt_tol", self.ipopt_tol)
        check.integer("OcpOptions", "ipopt_max_iter", self.ipopt_max_iter, low=1)


@dataclasses.dataclass
class SolveStats:
    """What one solve did.

    Attributes
    ----------
    time_ms : float
        Wall time of the call, ms.
    iterations : int
        Solver iterations (Gauss-Newton steps for RTI).
    status : str
        Solver status string.
    success : bool
        The solver reported success and the result is finite.
    cost : float
        Cost of the returned trajectory.
    """

    time_ms: float
    iterations: int
    status: str
    success: bool
    cost: float


class SolveRecord(NamedTuple):
    """One call of :meth:`LeastSquaresOcp.solve`: its inputs and its statistics.

    Attributes
    ----------
    x0 : ndarray (nx,)
        The initial state solved from.
    p : ndarray (n_p,)
        The parameters (references, scenario constants) of the solve.
    stats : SolveStats
        Time, iterations, status, success and cost of the solve.
    """

    x0: np.ndarray
    p: np.ndarray
    stats: "SolveStats"


def rk4(f, x, u, p, h):
    """One RK4 step of ``x_dot = f(x, u, p)`` over ``h`` (works on CasADi symbols)."""
    k1 = f(x, u, p)
    k2 = f(x + 0.5 * h * k1, u, p)
    k3 = f(x + 0.5 * h * k2, u, p)
    k4 = f(x + h * k3, u, p)
    return x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)


class LeastSquaresOcp:
    """Multiple-shooting least-squares OCP (see the module docstring).

    Parameters
    ----------
    dynamics : callable
        ``f(x, u, p) -> x_dot`` on CasADi SX symbols (``x`` (nx,1), ``u`` (nu,1), ``p`` (np,1)).
    stage_residual : callable
        ``r(x, u, p) -> (nr,1)`` weighted stage residual.
    terminal_residual : callable
        ``r_N(x, p) -> (nrN,1)`` weighted terminal residual.
    nx, nu, n_p : int
        Dimensions of state, input and parameters.
    u_lb, u_ub : array_like (nu,)
        Input bounds.
    options : OcpOptions
    """

    def __init__(self, dynamics, stage_residual, terminal_residual, nx: int, nu: int, n_p: int,
                 u_lb, u_ub, options: OcpOptions):
        self.nx, self.nu, self.n_p = nx, nu, n_p
        self.options = options
        N = options.N
        self.u_lb = np.asarray(u_lb, dtype=float)
        self.u_ub = np.asarray(u_ub, dtype=float)
        if self.u_lb.shape != (nu,) or self.u_ub.shape != (nu,) or np.any(self.u_lb > self.u_ub):
            raise ValueError(f"u_lb and u_ub must be ({nu},) with u_lb <= u_ub")
        x = ca.SX.sym("x", nx)
        u = ca.SX.sym("u", nu)
        p = ca.SX.sym("p", n_p)
        self.F = ca.Function("F", [x, u, p], [rk4(dynamics, x, u, p, options.tp)])
        self.r = ca.Function("r", [x, u, p], [stage_residual(x, u, p)])
        self.rN = ca.Function("rN", [x, p], [terminal_residual(x, p)])
        # decision vector [x0 u0 x1 u1 ... xN]
        self.n_w = N * (nx + nu) + nx
        w = ca.SX.sym("w", self.n_w)
        X = [w[k * (nx + nu): k * (nx + nu) + nx] for k in range(N + 1)]
        U = [w[k * (nx + nu) + nx: (k + 1) * (nx + nu)] for k in range(N)]
        res = [self.r(X[k], U[k], p) for k in range(N)] + [self.rN(X[N], p)]
        R = ca.vertcat(*res)
        # The initial state is fixed by bounds on x_0 (set at each solve), so the equality
        # constraints are the N shooting gaps alone (the structure hpipm expects).
        gaps = [self.F(X[k], U[k], p) - X[k + 1] for k in range(N)]
        G = ca.vertcat(*gaps)
        self.n_g = G.shape[0]
        cost = 0.5 * ca.dot(R, R)
        self._cost = ca.Function("cost", [w, p], [cost])
        # --- RTI: the Gauss-Newton QP around w, in the step dw
        Jr = ca.jacobian(R, w)
        Jg = ca.jacobian(G, w)
        # Gauss-Newton Hessian plus a tiny Levenberg-Marquardt term: states the cost does
        # not weigh (attitude, the velocity across the heading) would otherwise give
        # zero-curvature directions that some QP solvers reject.
        H = ca.mtimes(Jr.T, Jr) + options.levenberg_marquardt * ca.DM.eye(self.n_w)
        g = ca.mtimes(Jr.T, R)
        self._qp_data = ca.Function("qp_data", [w, p], [H, g, Jg, G], ["w", "p"], ["H", "g", "A", "G"])
        #: How the QP data are evaluated: "casadi-vm", or from vs_lib.controllers.compile_cache ("compiled", "cached",
        #: "fallback: ...").
        self.qp_data_backend = "casadi-vm"
        if options.compile_qp and options.solver == "rti":
            self._qp_data, self.qp_data_backend = compiled(self._qp_data)
        Hs, As = H.sparsity(), Jg.sparsity()
        qp_opts = {"print_iter": False, "print_header": False, "print_info": False} \
            if options.qp_solver == "qrqp" else {}
        if options.qp_solver == "osqp":
            qp_opts = {"osqp": {"verbose": False, "eps_abs": 1e-7, "eps_rel": 1e-7, "polish": True}}
        if options.qp_solver == "hpipm":
            qp_opts = {"N": N, "nx": [nx] * (N + 1), "nu": [nu] * N + [0],
                       "ng": [0] * (N + 1), "hpipm": {"mode": options.hpipm_mode}}
        self._qp = ca.conic("qp", options.qp_solver, {"h": Hs, "a": As}, qp_opts)
        # a dense active-set fallback for the rare QP the primary solver gives up on
        self._qp_fallback = None if options.qp_solver == "qrqp" else ca.conic(
            "qp_fallback", "qrqp", {"h": Hs, "a": As},
            {"print_iter": False, "print_header": False, "print_info": False})
        self.n_qp_fallbacks = 0
        #: The last call of :meth:`solve` as a :class:`SolveRecord` (None before the first), for
        #: recorders such as :class:`vs_lib.plots.vmpc.HorizonRecorder`; :attr:`n_solves` counts the calls.
        self.last_solve: SolveRecord | None = None
        self.n_solves = 0
        # bounds on w (inputs only)
        lbw = np.full(self.n_w, -np.inf)
        ubw = np.full(self.n_w, np.inf)
        for k in range(N):
            i = k * (nx + nu) + nx
            lbw[i:i + nu] = self.u_lb
            ubw[i:i + nu] = self.u_ub
        self._lbw, self._ubw = lbw, ubw
        # --- IPOPT on the same problem
        if options.solver == "ipopt":
            nlp = {"x": w, "p": p, "f": cost, "g": G}
            self._nlp = ca.nlpsol("nlp", "ipopt", nlp, {
                "expand": True, "print_time": False,
                "ipopt": {"print_level": 0, "sb": "yes", "max_iter": options.ipopt_max_iter,
                          "tol": options.ipopt_tol, "hessian_approximation": "exact",
                          "warm_start_init_point": "yes", "mu_init": 1e-3}})
        self._w = None
        self._lam_g = np.zeros(self.n_g)
        self._lam_x = np.zeros(self.n_w)

    # ------------------------------------------------------------- helpers
    def _index_x(self, k):
        i = k * (self.nx + self.nu)
        return slice(i, i + self.nx)

    def _index_u(self, k):
        i = k * (self.nx + self.nu) + self.nx
        return slice(i, i + self.nu)

    def initial_guess(self, x0, u_guess, p) -> np.ndarray:
        """A guess made by rolling the model out from ``x0`` with ``u_guess`` held."""
        w = np.zeros(self.n_w)
        x = np.asarray(x0, float)
        u = np.clip(np.asarray(u_guess, float), self.u_lb, self.u_ub)
        for k in range(self.options.N):
            w[self._index_x(k)] = x
            w[self._index_u(k)] = u
            x = np.array(self.F(x, u, p)).ravel()
        w[self._index_x(self.options.N)] = x
        return w

    def reset(self) -> None:
        """Forget the warm start."""
        self._w = None
        self._lam_g[:] = 0
        self._lam_x[:] = 0

    def shift(self) -> None:
        """Shift the stored solution by one step (the last input and state repeated)."""
        if self._w is None:
            return
        step = self.nx + self.nu
        w = self._w
        self._w = np.concatenate([w[step:], w[-step:]])
        self._w[-self.nx - self.nu:-self.nx] = w[self._index_u(self.options.N - 1)]

    def trajectory(self):
        """The stored solution as ``(X (N+1, nx), U (N, nu))``."""
        if self._w is None:
            raise RuntimeError("LeastSquaresOcp.trajectory: no solution yet (call solve first)")
        N = self.options.N
        X = np.array([self._w[self._index_x(k)] for k in range(N + 1)])
        U = np.array([self._w[self._index_u(k)] for k in range(N)])
        return X, U

    # --------------------------------------------------------------- solve
    def solve(self, x0, p, u_guess=None):
        """Solve from ``x0`` with parameters ``p``; returns ``(u0 (nu,), SolveStats)``.

        The previous solution, shifted by one step, is the warm start; without
        one, the model is rolled out with ``u_guess`` (default: midpoint of the bounds).
        A failed or non-finite solve leaves the stored solution unchanged and
        returns ``success=False`` (the caller decides the fallback).
        """
        t0 = time.perf_counter()
        x0 = np.asarray(x0, float)
        p = np.asarray(p, float)
        if self._w is None:
            if u_guess is None:
                u_guess = 0.5 * (np.where(np.isfinite(self.u_lb), self.u_lb, 0) +
                                 np.where(np.isfinite(self.u_ub), self.u_ub, 0))
            self._w = self.initial_guess(x0, u_guess, p)
        else:
            self.shift()
        if self.options.solver == "rti":
            w, iters, status, ok = self._rti(x0, p)
        else:
            w, iters, status, ok = self._ipopt(x0, p)
        ok = ok and bool(np.all(np.isfinite(w)))
        if ok:
            self._w = w
        cost = float(self._cost(self._w, p)) if ok else math.nan
        stats = SolveStats(time_ms=1e3 * (time.perf_counter() - t0), iterations=iters, status=status,
                           success=ok, cost=cost)
        self.last_solve = SolveRecord(x0=x0.copy(), p=p.copy(), stats=stats)
        self.n_solves += 1
        return self._w[self._index_u(0)].copy(), stats

    def _rti(self, x0, p):
        w = self._w.copy()
        status, ok = "", True
        lbw, ubw = self._bounds(x0)
        for it in range(self.options.rti_iterations):
            H, g, A, G = self._qp_data(w, p)
            gap = -np.array(G).ravel()
            qp_args = dict(h=H, g=g, a=A, lba=gap, uba=gap, lbx=lbw - w, ubx=ubw - w)
            sol, status, ok = self._solve_qp(self._qp, qp_args)
            if not ok and self._qp_fallback is not None:
                self.n_qp_fallbacks += 1
                sol, status, ok = self._solve_qp(self._qp_fallback, qp_args)
                status = f"fallback qrqp: {status}"
            if sol is None:
                return self._w, it + 1, status, False
            dw = np.array(sol["x"]).ravel()
            if not ok or not np.all(np.isfinite(dw)):
                return self._w, it + 1, status, False
            w = w + dw
        return w, self.options.rti_iterations, status, ok

    @staticmethod
    def _solve_qp(qp, args):
        """Call a conic solver; a raised error or a failure is reported, never raised."""
        try:
            sol = qp(**args)
        except RuntimeError as exc:
            return None, f"qp error: {str(exc).splitlines()[-1]}", False
        st = qp.stats()
        ok = bool(st.get("success", True)) and bool(np.all(np.isfinite(np.array(sol["x"]))))
        return sol, str(st.get("return_status", "ok")), ok

    def _bounds(self, x0):
        lbw, ubw = self._lbw.copy(), self._ubw.copy()
        lbw[self._index_x(0)] = x0
        ubw[self._index_x(0)] = x0
        return lbw, ubw

    def _ipopt(self, x0, p):
        lbw, ubw = self._bounds(x0)
        sol = self._nlp(x0=self._w, p=p, lbx=lbw, ubx=ubw, lbg=0.0, ubg=0.0,
                        lam_x0=self._lam_x, lam_g0=self._lam_g)
        st = self._nlp.stats()
        ok = bool(st.get("success", False))
        if ok:
            self._lam_x = np.array(sol["lam_x"]).ravel()
            self._lam_g = np.array(sol["lam_g"]).ravel()
        return np.array(sol["x"]).ravel(), int(st.get("iter_count", -1)), str(st.get("return_status", "")), ok
