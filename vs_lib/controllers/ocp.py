"""A shared builder for the least-squares optimal-control problems of the MPCs (CasADi).

Problem (multiple shooting, RK4 with step ``tp``, horizon ``N``)::

    min_{x_0..x_N, u_0..u_{N-1}}  1/2 sum_k ||r(x_k, u_k, p, c)||^2 + 1/2 ||r_N(x_N, p, c)||^2
    s.t.  x_0 = x_init (a bound),   x_{k+1} = F(x_k, u_k, p, c),   u_lb <= u_k <= u_ub

The residuals already carry the square roots of the weights (``r = W^1/2 (y - y_ref)``),
so the Gauss-Newton Hessian ``J_r^T J_r`` is exact for the cost and needs no second
derivatives of the model (measured with ``benchmarks/mpc_speed.py``: the exact
Hessian of a model of this size is most of IPOPT's time).

Two kinds of parameters: ``p`` changes at every solve (estimates, references) and
``c`` (``constants``) is fixed for the life of the OCP (weights, the vehicle's mass,
the camera's mounting). Both, and the step ``tp`` and the Levenberg-Marquardt term,
are inputs of the generated functions, never numbers inside them: one compiled
library serves every weight, every slider value and every scenario of the same
structure (horizon, model, cost form). Functions built for a ``structure_key`` are
kept for the life of the process, so a second OCP of the same structure is built
in microseconds.

Solvers (``OcpOptions.solver``):

* ``"rti"`` (default): one Gauss-Newton SQP step per call (a real-time
  iteration), warm started from the previous solution shifted by one step. The QP
  solver (``qp_solver``):

  - ``"riccati"`` (default): the stage-wise Riccati recursion of
    :mod:`vs_lib.controllers.qp_riccati` in one compiled function, exact when no
    input bound binds; when one would be violated, the exact condensed box QP
    (DAQP, then qrqp);
  - ``"hpipm"``, ``"qrqp"``, ``"osqp"``: the sparse QP of the whole horizon through
    ``casadi.conic`` (with a qrqp fallback), kept for comparison
    (``benchmarks/mpc_speed.py`` measures them all).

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
from vs_lib.model.compile_cache import compiled, find_compiler, warn_no_compiler_once
from vs_lib.controllers.condense_compiled import Condenser
from vs_lib.controllers.integrators import rk4
from vs_lib.controllers.qp_riccati import BLOCKS, RTI_OUTPUTS, BoxQpSolver, build_rti_functions

#: Solver modes of HPIPM's interior-point method (fastest to most robust).
HPIPM_MODES = ("speed_abs", "speed", "balance", "robust")

#: QP solvers of the real-time iteration (:class:`OcpOptions` ``qp_solver``).
QP_SOLVERS = ("riccati", "hpipm", "qrqp", "osqp")

#: Tolerance of the Riccati step's bound check, in the inputs' units: a step that leaves a
#: bound by more goes to the exact bounded QP.
BOUND_TOL = 1e-9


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
        QP solver of the RTI scheme (:data:`QP_SOLVERS`; ``"riccati"`` by default).
    rti_iterations : int
        Gauss-Newton steps per call in ``"rti"`` mode (1 = real-time iteration).
    levenberg_marquardt : float
        Multiple of the identity added to the Gauss-Newton Hessian (>= 0).
    ipopt_max_iter : int
        Iteration limit of IPOPT.
    ipopt_tol : float
        IPOPT's tolerance.
    compile_qp : bool or None
        Compile the RTI's functions to C with the system compiler, cached on disk
        by source hash (:mod:`vs_lib.model.compile_cache`). None (default):
        compile when a C compiler is on the PATH; False: CasADi's virtual machine;
        True: compile, and warn when it cannot (the virtual machine is used then).
        RTI only.
    hpipm_mode : str
        HPIPM's solver mode (``"speed_abs"``, ``"speed"``, ``"balance"``, ``"robust"``).
    """

    N: int = 20
    tp: float = 0.1
    solver: str = "rti"
    qp_solver: str = "riccati"
    rti_iterations: int = 1
    levenberg_marquardt: float = 1e-6
    ipopt_max_iter: int = 200
    ipopt_tol: float = 1e-8
    compile_qp: bool | None = None
    hpipm_mode: str = "robust"

    def __post_init__(self):
        if int(self.N) != self.N or self.N < 1:
            raise ValueError(f"OcpOptions.N must be a whole number >= 1 (steps), got {self.N}")
        check.positive("OcpOptions", "tp", self.tp, unit="s")
        if self.solver not in ("rti", "ipopt"):
            raise ValueError(f"OcpOptions.solver must be 'rti' or 'ipopt', got {self.solver!r}")
        if self.qp_solver not in QP_SOLVERS:
            raise ValueError(f"OcpOptions.qp_solver must be one of {QP_SOLVERS}, got {self.qp_solver!r}")
        check.nonnegative("OcpOptions", "levenberg_marquardt", self.levenberg_marquardt)
        if self.compile_qp is not None and not isinstance(self.compile_qp, bool):
            raise ValueError(f"OcpOptions.compile_qp must be None, True or False, got {self.compile_qp!r}")
        if self.hpipm_mode not in HPIPM_MODES:
            raise ValueError(f"OcpOptions.hpipm_mode must be one of {HPIPM_MODES}, got {self.hpipm_mode!r}")
        if int(self.rti_iterations) != self.rti_iterations or self.rti_iterations < 1:
            raise ValueError(f"OcpOptions.rti_iterations must be a whole number >= 1, got {self.rti_iterations}")
        check.positive("OcpOptions", "ipopt_tol", self.ipopt_tol)
        check.integer("OcpOptions", "ipopt_max_iter", self.ipopt_max_iter, low=1)

    @property
    def compiles(self) -> bool:
        """Whether the RTI's functions are to be compiled (``compile_qp``, None meaning: a compiler exists)."""
        if self.solver != "rti":
            return False
        return find_compiler() is not None if self.compile_qp is None else self.compile_qp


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


@dataclasses.dataclass
class _OcpFunctions:
    """The CasADi functions of one OCP structure, shared by every OCP built with its key.

    ``par = [p (n_p); c (n_c); tp]`` is the parameter vector of every function.
    """

    F: ca.Function            # (x, u, par) -> x_next
    r: ca.Function            # (x, u, par) -> stage residual
    rN: ca.Function           # (x, par) -> terminal residual
    backend: str              # "casadi-vm", "compiled", "cached" or "fallback: ..."
    stage_costs: ca.Function  # (w, par) -> 1/2 ||r_k||^2 (N+1,), the terminal last
    rti: ca.Function | None = None            # riccati: (w, x_init, par, mu, u_lb, u_ub) -> RTI_OUTPUTS
    rti_blocks: ca.Function | None = None     # riccati: (w, par, mu) -> BLOCKS, for the bounded QP
    qp_data: ca.Function | None = None        # sparse: (w, par, mu) -> H, g, A, G
    qp: ca.Function | None = None
    qp_fallback: ca.Function | None = None
    nlp: ca.Function | None = None


#: Functions built so far in this process, by structure (see :class:`LeastSquaresOcp` ``structure_key``).
_BUILT: dict = {}


def _build_functions(dynamics, stage_residual, terminal_residual, nx, nu, n_p, n_c, options) -> _OcpFunctions:
    N = options.N
    n_par = n_p + n_c + 1
    x, u, par = ca.SX.sym("x", nx), ca.SX.sym("u", nu), ca.SX.sym("par", n_par)
    p_, c_, h_ = par[:n_p], par[n_p:n_p + n_c], par[n_p + n_c]
    f = ca.Function("f", [x, u, par], [dynamics(x, u, p_, c_)])          # continuous
    F = ca.Function("F", [x, u, par], [rk4(f, x, u, par, h_)])
    r = ca.Function("r", [x, u, par], [stage_residual(x, u, p_, c_)])
    rN = ca.Function("rN", [x, par], [terminal_residual(x, p_, c_)])
    n_w = N * (nx + nu) + nx
    w = ca.SX.sym("w", n_w)
    X = [w[k * (nx + nu): k * (nx + nu) + nx] for k in range(N + 1)]
    U = [w[k * (nx + nu) + nx: (k + 1) * (nx + nu)] for k in range(N)]
    res = [r(X[k], U[k], par) for k in range(N)] + [rN(X[N], par)]
    R = ca.vertcat(*res)
    # The initial state is fixed by bounds on x_0 (set at each solve), so the equality
    # constraints are the N shooting gaps alone (the structure hpipm expects).
    G = ca.vertcat(*[F(X[k], U[k], par) - X[k + 1] for k in range(N)])
    cost = 0.5 * ca.dot(R, R)
    fun = _OcpFunctions(F=F, r=r, rN=rN, backend="casadi-vm",
                        stage_costs=ca.Function("stage_costs", [w, par], [ca.vertcat(*[0.5 * ca.sumsqr(e)
                                                                                      for e in res])]))
    if options.solver == "ipopt":
        nlp = {"x": w, "p": par, "f": cost, "g": G}
        fun.nlp = ca.nlpsol("nlp", "ipopt", nlp, {
            "expand": True, "print_time": False,
            "ipopt": {"print_level": 0, "sb": "yes", "max_iter": options.ipopt_max_iter,
                      "tol": options.ipopt_tol, "hessian_approximation": "exact",
                      "warm_start_init_point": "yes", "mu_init": 1e-3}})
        return fun
    compile_ = options.compiles
    if options.compile_qp is None and not compile_:
        warn_no_compiler_once()
    if options.qp_solver == "riccati":
        rti, blocks, stage_costs = build_rti_functions(f, r, rN, nx, nu, N, n_par, h_index=n_par - 1)
        fun.rti, fun.rti_blocks, fun.stage_costs = rti, blocks, stage_costs
        if compile_:
            fun.rti, fun.backend = compiled(rti)
            fun.rti_blocks, _ = compiled(blocks)
            fun.stage_costs, _ = compiled(stage_costs)
        return fun
    # --- the sparse QP of the whole horizon, for casadi.conic
    mu = ca.SX.sym("mu")
    Jr, Jg = ca.jacobian(R, w), ca.jacobian(G, w)
    # Gauss-Newton Hessian plus a tiny Levenberg-Marquardt term: states the cost does
    # not weigh (attitude, the velocity across the heading) would otherwise give
    # zero-curvature directions that some QP solvers reject.
    H = ca.mtimes(Jr.T, Jr) + mu * ca.SX.eye(n_w)
    fun.qp_data = ca.Function("qp_data", [w, par, mu], [H, ca.mtimes(Jr.T, R), Jg, G],
                              ["w", "par", "mu"], ["H", "g", "A", "G"])
    if compile_:
        fun.qp_data, fun.backend = compiled(fun.qp_data)
    Hs, As = H.sparsity(), Jg.sparsity()
    quiet = {"print_iter": False, "print_header": False, "print_info": False}
    qp_opts = {"qrqp": quiet,
               "osqp": {"osqp": {"verbose": False, "eps_abs": 1e-7, "eps_rel": 1e-7, "polish": True}},
               "hpipm": {"N": N, "nx": [nx] * (N + 1), "nu": [nu] * N + [0], "ng": [0] * (N + 1),
                         "hpipm": {"mode": options.hpipm_mode}}}[options.qp_solver]
    fun.qp = ca.conic("qp", options.qp_solver, {"h": Hs, "a": As}, qp_opts)
    # a dense active-set fallback for the rare QP the primary solver gives up on
    if options.qp_solver != "qrqp":
        fun.qp_fallback = ca.conic("qp_fallback", "qrqp", {"h": Hs, "a": As}, quiet)
    return fun


class LeastSquaresOcp:
    """Multiple-shooting least-squares OCP (see the module docstring).

    Parameters
    ----------
    dynamics : callable
        ``f(x, u, p, c) -> x_dot`` on CasADi SX symbols (``x`` (nx,1), ``u`` (nu,1),
        ``p`` (n_p,1), ``c`` (n_c,1)).
    stage_residual : callable
        ``r(x, u, p, c) -> (nr,1)`` weighted stage residual.
    terminal_residual : callable
        ``r_N(x, p, c) -> (nrN,1)`` weighted terminal residual.
    nx, nu, n_p : int
        Dimensions of state, input and per-solve parameters.
    u_lb, u_ub : array_like (nu,)
        Input bounds.
    options : OcpOptions
    constants : array_like (n_c,), optional
        The constants ``c`` (weights, vehicle and camera constants), fixed for this OCP.
    structure_key : hashable, optional
        Names the structure of the three callables (everything about them that is
        not in ``p`` or ``c``). OCPs built with the same key, dimensions and
        options reuse the functions built for the first one; None builds afresh.

    Attributes
    ----------
    F, r, rN : casadi.Function
        The discrete step ``F(x, u, p)``, the stage residual ``r(x, u, p)`` and the
        terminal residual ``rN(x, p)`` with this OCP's constants and step.
    qp_data_backend : str
        How the RTI's functions are evaluated: ``"casadi-vm"``, or from
        :func:`vs_lib.model.compile_cache.compiled` (``"compiled"``,
        ``"cached"``, ``"fallback: ..."``).
    n_qp_fallbacks : int
        QPs the first solver could not take (``riccati``: a bound was active).
    """

    def __init__(self, dynamics, stage_residual, terminal_residual, nx: int, nu: int, n_p: int,
                 u_lb, u_ub, options: OcpOptions, constants=None, structure_key=None):
        self.nx, self.nu, self.n_p = nx, nu, n_p
        self.options = options
        N = options.N
        self.u_lb = np.array(u_lb, dtype=float)
        self.u_ub = np.array(u_ub, dtype=float)
        if self.u_lb.shape != (nu,) or self.u_ub.shape != (nu,) or np.any(self.u_lb > self.u_ub):
            raise ValueError(f"u_lb and u_ub must be ({nu},) with u_lb <= u_ub")
        c = np.zeros(0) if constants is None else np.asarray(constants, dtype=float).ravel()
        if not np.all(np.isfinite(c)):
            raise ValueError("LeastSquaresOcp: constants must be finite")
        self.constants = c
        n_c = c.size
        key = None if structure_key is None else (structure_key, nx, nu, n_p, n_c, options.N, options.solver,
                                                  options.qp_solver, options.hpipm_mode, options.compiles,
                                                  options.ipopt_max_iter, options.ipopt_tol)
        fun = _BUILT.get(key) if key is not None else None
        if fun is None:
            fun = _build_functions(dynamics, stage_residual, terminal_residual, nx, nu, n_p, n_c, options)
            if key is not None:
                _BUILT[key] = fun
        self._fun = fun
        self.qp_data_backend = fun.backend
        self.n_w = N * (nx + nu) + nx
        self.n_g = N * nx
        # par = [p; c; tp]: p is written at each solve, the rest once
        self._par = np.zeros(n_p + n_c + 1)
        self._par[n_p:n_p + n_c] = c
        self._par[-1] = options.tp
        xs, us, ps = ca.SX.sym("x", nx), ca.SX.sym("u", nu), ca.SX.sym("p", n_p)
        par_sym = ca.vertcat(ps, ca.DM(self._par[n_p:]))
        self.F = ca.Function("F", [xs, us, ps], [fun.F(xs, us, par_sym)])
        self.r = ca.Function("r", [xs, us, ps], [fun.r(xs, us, par_sym)])
        self.rN = ca.Function("rN", [xs, ps], [fun.rN(xs, par_sym)])
        self.n_qp_fallbacks = 0
        #: The last call of :meth:`solve` as a :class:`SolveRecord` (None before the first), for
        #: recorders such as :class:`vs_lib.plots.vmpc.HorizonRecorder`; :attr:`n_solves` counts the calls.
        self.last_solve: SolveRecord | None = None
        self.n_solves = 0
        #: ``1/2 ||r_k||^2`` of the stored plan per stage (N + 1,), the terminal last (nan before a solve).
        self.stage_costs = np.full(N + 1, np.nan)
        self._w_in = np.zeros(self.n_w)
        cbuf, self._costs_call = fun.stage_costs.buffer()
        cbuf.set_arg(0, memoryview(self._w_in))
        cbuf.set_arg(1, memoryview(self._par))
        cbuf.set_res(0, memoryview(self.stage_costs))
        self._costs_buffer = cbuf
        # bounds on w (inputs only); views of the inputs inside w
        lbw = np.full(self.n_w, -np.inf)
        ubw = np.full(self.n_w, np.inf)
        for k in range(N):
            i = k * (nx + nu) + nx
            lbw[i:i + nu] = self.u_lb
            ubw[i:i + nu] = self.u_ub
        self._lbw, self._ubw = lbw, ubw
        self._w = None
        self._costs_fresh = False
        self._lam_g = np.zeros(self.n_g)
        self._lam_x = np.zeros(self.n_w)
        if fun.rti is not None:
            self._setup_riccati()

    # ------------------------------------------------------------- helpers
    def _stages(self, w):
        """``(X (N, nx), U (N, nu))`` views of the stages of ``w`` (the terminal state excluded)."""
        N, nx, nu = self.options.N, self.nx, self.nu
        XU = w[:N * (nx + nu)].reshape(N, nx + nu)
        return XU[:, :nx], XU[:, nx:]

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
        self.stage_costs[:] = np.nan

    def shift(self) -> None:
        """Shift the stored solution by one step (the last input and state repeated)."""
        if self._w is None:
            return
        step = self.nx + self.nu
        w = self._w
        # [x_1 u_1 ... u_{N-1} x_N] moves to the front (x_N lands in the last stage's state); the
        # last step's entries [u_{N-1}, x_N] stay: the last input and the terminal state repeated
        # (NumPy copies overlapping slices as if through a temporary)
        w[:-step] = w[step:]

    def trajectory(self):
        """The stored solution as ``(X (N+1, nx), U (N, nu))``."""
        if self._w is None:
            raise RuntimeError("LeastSquaresOcp.trajectory: no solution yet (call solve first)")
        X, U = self._stages(self._w)
        return np.vstack([X, self._w[-self.nx:]]), U.copy()

    # --------------------------------------------------------------- solve
    def solve(self, x0, p, u_guess=None):
        """Solve from ``x0`` with parameters ``p``; returns ``(u0 (nu,), SolveStats)``.

        The previous solution, shifted by one step, is the warm start; without
        one, the model is rolled out with ``u_guess`` (default: midpoint of the bounds).
        A failed or non-finite solve leaves the stored solution unchanged and
        returns ``success=False`` (the caller decides the fallback).
        """
        t0 = time.perf_counter()
        x0 = np.array(x0, dtype=float)        # copies: the record keeps them
        p = np.array(p, dtype=float)
        self._par[:self.n_p] = p
        if self._w is None:
            if u_guess is None:
                u_guess = 0.5 * (np.where(np.isfinite(self.u_lb), self.u_lb, 0) +
                                 np.where(np.isfinite(self.u_ub), self.u_ub, 0))
            self._w = self.initial_guess(x0, u_guess, p)
        else:
            self.shift()
        if self.options.solver == "ipopt":
            w, iters, status, ok = self._ipopt(x0)
        elif self._fun.rti is not None:
            w, iters, status, ok = self._rti_riccati(x0)
        else:
            w, iters, status, ok = self._rti_sparse(x0)
        ok = ok and math.isfinite(w @ w)      # NaN or inf anywhere in the plan
        if ok:
            self._w[:] = w
            cost = self._plan_cost()
        else:
            cost = math.nan
            self.stage_costs[:] = np.nan
        stats = SolveStats(time_ms=1e3 * (time.perf_counter() - t0), iterations=iters, status=status,
                           success=ok, cost=cost)
        self.last_solve = SolveRecord(x0=x0, p=p, stats=stats)
        self.n_solves += 1
        return self._w[self.nx:self.nx + self.nu].copy(), stats

    def _plan_cost(self) -> float:
        """The stored plan's cost (its stages in :attr:`stage_costs`)."""
        if self._costs_fresh:              # the Riccati step evaluated them at the new plan
            self.stage_costs[:] = self._l_next
            return float(self._l_next.sum())
        self._w_in[:] = self._w
        self._costs_call()
        return float(self.stage_costs.sum())

    # ---------------------------------------------------- riccati (default)
    def _setup_riccati(self):
        """Preallocated arrays bound to the compiled functions through ``Function.buffer`` (no per-call conversion)."""
        nx = self.nx
        self._x_init = np.zeros(nx)
        self._mu = np.array([self.options.levenberg_marquardt])
        self._rti_out = {}         # the outputs of both functions, by name
        self._rti_buffer, self._rti_call = self._bind(
            self._fun.rti, (self._w_in, self._x_init, self._par, self._mu, self.u_lb, self.u_ub), RTI_OUTPUTS)
        self._blocks_buffer, self._blocks_call = self._bind(self._fun.rti_blocks, (self._w_in, self._par, self._mu),
                                                            BLOCKS)
        # the bounded QP: condensed into the QP solver's own arrays
        N = self.options.N
        self._box_qp = BoxQpSolver(N * self.nu)
        self._condenser = Condenser(self._rti_out, nx, self.nu, N, self._box_qp.H, self._box_qp.g,
                                    compile_=self.options.compiles)
        self._lb_stacked, self._ub_stacked = np.tile(self.u_lb, N), np.tile(self.u_ub, N)
        self._w_next = self._rti_out["w_next"].reshape(-1)
        self._violation = self._rti_out["violation"].reshape(-1)
        self._l_next = self._rti_out["l"].reshape(-1)
        self._costs_fresh = False

    def _bind(self, fun, inputs, names):
        """``fun``'s buffer and call, on ``inputs`` and on new dense column-major outputs kept in ``_rti_out`` by name."""
        buf, call = fun.buffer()
        for i, arr in enumerate(inputs):
            buf.set_arg(i, memoryview(arr))
        for i, name in enumerate(names):
            sp = fun.sparsity_out(i)
            out = np.zeros(sp.shape, order="F")
            if sp.nnz() != out.size:
                raise RuntimeError(f"LeastSquaresOcp: RTI output {name} is not dense")
            self._rti_out[name] = out
            buf.set_res(i, memoryview(out.reshape(-1, order="F")))
        return buf, call

    def _rti_riccati(self, x0):
        """``rti_iterations`` Riccati steps from the stored (shifted) plan; ``(w, iterations, status, ok)``.

        ``w`` is the work array bound to the compiled function (:meth:`solve` copies it into the plan).
        """
        w = self._w_in                 # the linearization point, bound to the compiled function
        w[:] = self._w
        self._x_init[:] = x0
        status = "riccati"
        for _ in range(self.options.rti_iterations):
            self._rti_call()
            if self._violation[0] <= BOUND_TOL:      # NaN fails too: a broken recursion goes on below
                w[:] = self._w_next
                self._costs_fresh = True
                continue
            # a bound would be violated: the exact bounded QP
            self.n_qp_fallbacks += 1
            dw, status = self._bounded_step(w, x0)
            if dw is None:
                return self._w, 1, status, False
            w += dw
            self._costs_fresh = False
        return w, self.options.rti_iterations, status, True

    def _bounded_step(self, w, x0):
        """The exact step of the QP with its input bounds: condensed, then DAQP (qrqp if DAQP fails)."""
        N, nx, nu = self.options.N, self.nx, self.nu
        self._blocks_call()                  # the stage blocks at w (the linearization point, bound)
        condensed = self._condenser.condense(x0 - w[:nx])
        if condensed is None:
            return None, "non-finite QP data"
        Gamma, xi = condensed
        qp = self._box_qp
        U = self._stages(w)[1].ravel()
        np.subtract(self._lb_stacked, U, out=qp.lb)
        np.subtract(self._ub_stacked, U, out=qp.ub)
        du, status = qp.solve()
        if du is None:
            return None, f"bounded QP failed ({status})"
        dx = (Gamma @ du + xi).reshape(N + 1, nx)
        dw = np.concatenate((np.hstack((dx[:N], du.reshape(N, nu))).ravel(), dx[N]))   # [dx_0, du_0, ..., dx_N]
        return dw, f"bounded QP, {status}"

    # ------------------------------------------------- sparse conic solvers
    def _rti_sparse(self, x0):
        w = self._w.copy()
        status, ok = "", True
        lbw, ubw = self._bounds(x0)
        fun = self._fun
        mu = self.options.levenberg_marquardt
        for it in range(self.options.rti_iterations):
            H, g, A, G = fun.qp_data(w, self._par, mu)
            gap = -np.array(G).ravel()
            qp_args = dict(h=H, g=g, a=A, lba=gap, uba=gap, lbx=lbw - w, ubx=ubw - w)
            sol, status, ok = self._solve_qp(fun.qp, qp_args)
            if not ok and fun.qp_fallback is not None:
                self.n_qp_fallbacks += 1
                sol, status, ok = self._solve_qp(fun.qp_fallback, qp_args)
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

    def _ipopt(self, x0):
        lbw, ubw = self._bounds(x0)
        nlp = self._fun.nlp
        sol = nlp(x0=self._w, p=self._par, lbx=lbw, ubx=ubw, lbg=0.0, ubg=0.0,
                  lam_x0=self._lam_x, lam_g0=self._lam_g)
        st = nlp.stats()
        ok = bool(st.get("success", False))
        if ok:
            self._lam_x = np.array(sol["lam_x"]).ravel()
            self._lam_g = np.array(sol["lam_g"]).ravel()
        return np.array(sol["x"]).ravel(), int(st.get("iter_count", -1)), str(st.get("return_status", "")), ok
