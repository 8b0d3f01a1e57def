"""The real-time iteration's QP solved stage by stage: Riccati recursion, a bound check, a condensed fallback.

The Gauss-Newton QP of :class:`vs_lib.controllers.ocp.LeastSquaresOcp` around the
current guess ``w = [x_0, u_0, ..., x_N]`` has, per stage ``k``,

* the linearised shooting step ``dx_{k+1} = A_k dx_k + B_k du_k + c_k`` with
  ``A_k = dF/dx``, ``B_k = dF/du`` and the gap ``c_k = F(x_k, u_k) - x_{k+1}``;
* the cost ``1/2 [dx; du]^T [[Q_k, S_k^T], [S_k, R_k]] [dx; du] + q_k^T dx + s_k^T du``
  with ``Q = J_x^T J_x + mu I``, ``S = J_u^T J_x``, ``R = J_u^T J_u + mu I``,
  ``q = J_x^T r``, ``s = J_u^T r`` from the stage residual ``r`` and its Jacobians
  (Gauss-Newton, ``mu`` the Levenberg-Marquardt term), and ``Q_N``, ``q_N`` from the
  terminal residual;
* ``dx_0 = x_init - x_0`` fixed, and the input bounds ``u_lb <= u_k + du_k <= u_ub``.

Without the input bounds this equality-constrained QP is solved exactly by the
backward Riccati recursion (with ``P_N = Q_N``, ``p_N = q_N``)::

    Q_uu = R + B^T P B,   Q_ux = S + B^T P A,   Q_xx = Q + A^T P A
    K = -Q_uu^-1 Q_ux,    k = -Q_uu^-1 (s + B^T (P c + p))
    P <- Q_xx + Q_ux^T K, p <- q + A^T (P c + p) + Q_ux^T k

and the forward pass ``du_k = K_k dx_k + k_k``. When that solution respects
every input bound it is also the solution of the bounded QP (a convex QP whose
unconstrained minimiser is feasible); when it does not, :func:`condense`
eliminates the states (``dx = Gamma du + xi``) and the dense box-constrained QP
in the ``N nu`` inputs goes to an exact active-set solver (DAQP, then qrqp).
The Levenberg-Marquardt term on the states is kept in the condensed Hessian:
dropping it changes the first input measurably on a start with active bounds.

:func:`build_rti_functions` builds the symbolic pieces: one SX function per
stage (RK4 step, its sensitivities, the cost blocks), mapped over the horizon
inside one MX function that also runs the recursion, so the generated C stays
small (it compiles in seconds) and a whole update is one call. The stage
blocks themselves come from a second function, called only when a bound binds
(writing them out on every update cost about 6 % of it).
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from vs_lib.controllers.integrators import rk4_sensitivities


def _lower_solve(L, b):
    """``L^-1 b`` for a lower-triangular SX ``L`` (n, n) and ``b`` (n, m), by forward substitution."""
    n = L.shape[0]
    rows = []
    for i in range(n):
        acc = b[i, :]
        for j in range(i):
            acc = acc - L[i, j] * rows[j]
        rows.append(acc / L[i, i])
    return ca.vertcat(*rows)


def _upper_solve(U, b):
    """``U^-1 b`` for an upper-triangular SX ``U`` (n, n) and ``b`` (n, m), by back substitution."""
    n = U.shape[0]
    rows = [None] * n
    for i in reversed(range(n)):
        acc = b[i, :]
        for j in range(i + 1, n):
            acc = acc - U[i, j] * rows[j]
        rows[i] = acc / U[i, i]
    return ca.vertcat(*rows)


def _spd_solve(M, b):
    """``M^-1 b`` for a symmetric positive definite SX ``M`` through its Cholesky factor (NaN if it is not)."""
    U = ca.chol(M)                       # M = U^T U, U upper triangular
    return _upper_solve(U, _lower_solve(U.T, b))


def riccati_step_function(nx: int, nu: int, sparsity: dict | None = None) -> ca.Function:
    """One backward Riccati step (SX): ``(P, p, A, B, c, Q, S, R, q, s) -> (P_prev, p_prev, K, k)``.

    ``sparsity`` may give the structural patterns of ``A``, ``B``, ``Q``, ``S``
    and ``R`` (``casadi.Sparsity`` by name, e.g. the stage function's outputs): the
    products then skip the structural zeros (about half of ``A`` for the VMPC).
    """
    sp = sparsity or {}

    def sym(name, n, m):
        return ca.SX.sym(name, sp[name]) if name in sp else ca.SX.sym(name, n, m)

    P, A = ca.SX.sym("P", nx, nx), sym("A", nx, nx)
    p, c, q = ca.SX.sym("p", nx), ca.SX.sym("c", nx), ca.SX.sym("q", nx)
    B, S = sym("B", nx, nu), sym("S", nu, nx)
    R, s = sym("R", nu, nu), ca.SX.sym("s", nu)
    Q = sym("Q", nx, nx)
    Pc = ca.mtimes(P, c) + p
    PB, PA = ca.mtimes(P, B), ca.mtimes(P, A)
    Quu = R + ca.mtimes(B.T, PB)
    Qux = S + ca.mtimes(B.T, PA)
    Qxx = Q + ca.mtimes(A.T, PA)
    qu = s + ca.mtimes(B.T, Pc)
    qx = q + ca.mtimes(A.T, Pc)
    Kk = -_spd_solve(0.5 * (Quu + Quu.T), ca.horzcat(Qux, qu))
    K, k = Kk[:, :nx], Kk[:, nx]
    P_prev = Qxx + ca.mtimes(Qux.T, K)
    P_prev = 0.5 * (P_prev + P_prev.T)
    p_prev = qx + ca.mtimes(Qux.T, k)
    return ca.Function("riccati_step", [P, p, A, B, c, Q, S, R, q, s], [P_prev, p_prev, K, k])


def stage_function(f, r, nx: int, nu: int, n_par: int, h_index: int) -> ca.Function:
    """The QP blocks of one stage (SX): ``(x, u, x_next, par, mu) -> (A, B, c, Q, S, R, q, s, l)``.

    ``f(x, u, par)`` is the continuous model (RK4 over ``h = par[h_index]``, with the
    sensitivities of :func:`vs_lib.controllers.integrators.rk4_sensitivities`),
    ``r(x, u, par)`` the stage residual, ``mu`` the Levenberg-Marquardt term and
    ``l = 1/2 ||r||^2`` the stage cost.
    """
    x, u, xn = ca.SX.sym("x", nx), ca.SX.sym("u", nu), ca.SX.sym("x_next", nx)
    par, mu = ca.SX.sym("par", n_par), ca.SX.sym("mu")
    xf, A, B = rk4_sensitivities(f, x, u, par, par[h_index])
    res = r(x, u, par)
    Jx, Ju = ca.jacobian(res, x), ca.jacobian(res, u)
    Q = ca.mtimes(Jx.T, Jx) + mu * ca.SX.eye(nx)
    R = ca.mtimes(Ju.T, Ju) + mu * ca.SX.eye(nu)
    return ca.Function("rti_stage", [x, u, xn, par, mu], [
        A, B, xf - xn, Q, ca.mtimes(Ju.T, Jx), R, ca.mtimes(Jx.T, res), ca.mtimes(Ju.T, res),
        0.5 * ca.dot(res, res)])


def terminal_function(rN, nx: int, n_par: int) -> ca.Function:
    """The terminal QP blocks (SX): ``(x, par, mu) -> (Q_N, q_N, l_N)``."""
    x, par, mu = ca.SX.sym("x", nx), ca.SX.sym("par", n_par), ca.SX.sym("mu")
    res = rN(x, par)
    J = ca.jacobian(res, x)
    return ca.Function("rti_terminal", [x, par, mu], [ca.mtimes(J.T, J) + mu * ca.SX.eye(nx),
                                                     ca.mtimes(J.T, res), 0.5 * ca.dot(res, res)])


#: Names of the outputs of the RTI function built by :func:`build_rti_functions`, in order.
RTI_OUTPUTS = ("w_next", "violation", "l")

#: Names of the outputs of the blocks function built by :func:`build_rti_functions` (what :func:`condense` reads).
BLOCKS = ("A", "B", "c", "Q", "S", "R", "q", "s", "Q_N", "q_N")


def build_rti_functions(f, r, rN, nx: int, nu: int, N: int, n_par: int, h_index: int):
    """The MX functions of one real-time iteration and of the plan's cost.

    Parameters
    ----------
    f : casadi.Function
        Continuous model ``(x (nx), u (nu), par (n_par)) -> x_dot (nx)``, integrated by RK4
        over ``h = par[h_index]``.
    r, rN : casadi.Function
        Stage residual ``(x, u, par)`` and terminal residual ``(x, par)``.
    nx, nu, N, n_par : int
        State, input, horizon and parameter dimensions.
    h_index : int
        Where the step ``h`` (s) sits in ``par``.

    Returns
    -------
    rti : casadi.Function
        ``(w (n_w), x_init (nx), par (n_par), mu, u_lb (nu), u_ub (nu)) -> RTI_OUTPUTS``:
        ``w_next = w + dw`` (n_w) with the Riccati step ``dw``; ``violation``, the
        largest amount by which an input of ``w_next`` leaves its bounds (<= 0 when
        none does; NaN when the step is not finite); ``l`` (N + 1,), ``1/2 ||r_k||^2``
        of ``w_next`` per stage, the terminal last.
    blocks : casadi.Function
        ``(w, par, mu) -> BLOCKS``: the stage blocks at ``w``, side by side, for
        :func:`condense`: ``A`` (nx, N nx), ``B`` (nx, N nu), ``c`` (nx, N), ``Q``
        (nx, N nx), ``S`` (nu, N nx), ``R`` (nu, N nu), ``q`` (nx, N), ``s`` (nu, N),
        ``Q_N`` (nx, nx), ``q_N`` (nx,).
    stage_costs : casadi.Function
        ``(w, par) -> (N + 1,)``: ``1/2 ||r_k||^2`` per stage, the terminal last.
    """
    stage = stage_function(f, r, nx, nu, n_par, h_index)
    term = terminal_function(rN, nx, n_par)
    step = riccati_step_function(nx, nu, {name: stage.sparsity_out(i) for i, name in
                                          enumerate(("A", "B", "c", "Q", "S", "R")) if name != "c"})
    # the plan's cost from the residuals alone (the stage function would also evaluate its Jacobians)
    xs, us, ps = ca.SX.sym("x", nx), ca.SX.sym("u", nu), ca.SX.sym("par", n_par)
    l_k = ca.Function("stage_cost", [xs, us, ps], [0.5 * ca.sumsqr(r(xs, us, ps))]).map(N)
    l_N = ca.Function("terminal_cost", [xs, ps], [0.5 * ca.sumsqr(rN(xs, ps))])
    n_w = N * (nx + nu) + nx

    def split(v):
        """``(X (nx, N), U (nu, N), x_N (nx,))`` of a decision vector."""
        XU = ca.reshape(v[:N * (nx + nu)], nx + nu, N)
        return XU[:nx, :], XU[nx:, :], v[N * (nx + nu):]

    def plan_costs(v, par):
        X, U, x_N = split(v)
        return ca.vertcat(l_k(X, U, par).T, l_N(x_N, par))

    w, x_init = ca.MX.sym("w", n_w), ca.MX.sym("x_init", nx)
    par, mu = ca.MX.sym("par", n_par), ca.MX.sym("mu")
    u_lb, u_ub = ca.MX.sym("u_lb", nu), ca.MX.sym("u_ub", nu)
    X, U, x_N = split(w)
    X_next = ca.horzcat(X[:, 1:], x_N) if N > 1 else x_N
    A, B, c, Q, S, R, q, s, _ = stage.map(N)(X, U, X_next, par, mu)
    Q_N, q_N, _ = term(x_N, par, mu)

    def blk(M, k, n):
        return M[:, k * n:(k + 1) * n]

    P, p = Q_N, q_N
    gains = [None] * N
    for k in reversed(range(N)):
        P, p, K, kk = step(P, p, blk(A, k, nx), blk(B, k, nu), c[:, k], blk(Q, k, nx), blk(S, k, nx),
                           blk(R, k, nu), q[:, k], s[:, k])
        gains[k] = (K, kk)
    dx = x_init - X[:, 0]
    parts = []
    for k in range(N):
        K, kk = gains[k]
        du = ca.mtimes(K, dx) + kk
        parts += [dx, du]
        dx = ca.mtimes(blk(A, k, nx), dx) + ca.mtimes(blk(B, k, nu), du) + c[:, k]
    parts.append(dx)
    dw = ca.vertcat(*parts)
    w_next = w + dw
    _, U_next, _ = split(w_next)
    lb, ub = ca.repmat(u_lb, 1, N), ca.repmat(u_ub, 1, N)
    # fmax drops NaN in C: 0 * sum(dw) puts a non-finite step back into the violation
    violation = ca.mmax(ca.fmax(lb - U_next, U_next - ub)) + 0.0 * ca.sum1(dw)
    rti = ca.Function("rti_riccati", [w, x_init, par, mu, u_lb, u_ub],
                      [ca.densify(e) for e in (w_next, violation, plan_costs(w_next, par))],
                      ["w", "x_init", "par", "mu", "u_lb", "u_ub"], list(RTI_OUTPUTS))
    w1, par1, mu1 = ca.MX.sym("w", n_w), ca.MX.sym("par", n_par), ca.MX.sym("mu")
    X1, U1, x_N1 = split(w1)
    X1_next = ca.horzcat(X1[:, 1:], x_N1) if N > 1 else x_N1
    stage_blocks = stage.map(N)(X1, U1, X1_next, par1, mu1)[:8]
    Q_N1, q_N1, _ = term(x_N1, par1, mu1)
    blocks = ca.Function("rti_blocks", [w1, par1, mu1],
                         [ca.densify(e) for e in (*stage_blocks, Q_N1, q_N1)], ["w", "par", "mu"], list(BLOCKS))
    w2, par2 = ca.MX.sym("w", n_w), ca.MX.sym("par", n_par)
    costs = ca.Function("rti_stage_costs", [w2, par2], [plan_costs(w2, par2)], ["w", "par"], ["l"])
    return rti, blocks, costs


def condense(blocks: dict, dx0: np.ndarray, nx: int, nu: int, N: int, H: np.ndarray, g: np.ndarray):
    """The box-constrained QP in the inputs alone, the states eliminated (``dx = Gamma du + xi``).

    With ``G_k = d dx_k / d du`` (``G_{k+1} = A_k G_k + [0 .. B_k .. 0]``, nx x N nu, zero
    from column ``k nu`` on) and ``M_i = sum_{k > i} Phi_{k,i+1}^T Q_k G_k`` (``M_i = Q_{i+1}
    G_{i+1} + A_{i+1}^T M_{i+1}``, ``Phi`` the products of the ``A``), block row ``i`` of the
    Hessian is ``B_i^T M_i + S_i G_i + R_i`` on and left of the diagonal (mirrored to the
    right), and ``g_i = s_i + S_i xi_i + B_i^T m_i`` with ``m_i = Q_{i+1} xi_{i+1} + q_{i+1} +
    A_{i+1}^T m_{i+1}``. About ``5 N`` products of ``nx x nx`` by ``nx x N nu`` blocks, each
    below OpenBLAS's threading threshold (a threaded product on a busy 2-core machine costs
    milliseconds); a compiled version took over a minute to compile for no gain.

    Parameters
    ----------
    blocks : dict
        The stage blocks (:data:`BLOCKS`) as the blocks function returns them (dense arrays).
    dx0 : ndarray (nx,)
        The fixed initial state step ``x_init - x_0``.
    nx, nu, N : int
    H : ndarray (N nu, N nu)
        Written: the condensed Hessian (symmetric).
    g : ndarray (N nu,)
        Written: the condensed gradient.

    Returns
    -------
    Gamma : ndarray ((N + 1) nx, N nu), xi : ndarray ((N + 1) nx,)
        The state steps ``dx = Gamma du + xi`` (``dx_0 = xi_0 = dx0``).
    """
    A, B, c = blocks["A"], blocks["B"], blocks["c"]
    Q, S, R = blocks["Q"], blocks["S"], blocks["R"]
    n_u = N * nu
    Gamma = np.zeros((N + 1, nx, n_u))
    xi = np.zeros((N + 1, nx))
    xi[0] = dx0
    for k in range(N):
        Ak = A[:, k * nx:(k + 1) * nx]
        Gamma[k + 1, :, :k * nu] = Ak @ Gamma[k, :, :k * nu]
        Gamma[k + 1, :, k * nu:(k + 1) * nu] = B[:, k * nu:(k + 1) * nu]
        xi[k + 1] = Ak @ xi[k] + c[:, k]
    M = blocks["Q_N"] @ Gamma[N]                       # M_{N-1}
    m = blocks["Q_N"] @ xi[N] + np.ravel(blocks["q_N"])
    for i in range(N - 1, -1, -1):
        us, left = slice(i * nu, (i + 1) * nu), slice(0, (i + 1) * nu)
        Bi, Si = B[:, us], S[:, i * nx:(i + 1) * nx]
        row = Bi.T @ M[:, left]
        row[:, :i * nu] += Si @ Gamma[i, :, :i * nu]
        row[:, i * nu:] += R[:, us]
        H[us, left] = row
        H[left, us] = row.T
        g[us] = blocks["s"][:, i] + Si @ xi[i] + Bi.T @ m
        if i > 0:
            Qi, Ai = Q[:, i * nx:(i + 1) * nx], A[:, i * nx:(i + 1) * nx]
            M = Qi @ Gamma[i] + Ai.T @ M
            m = Qi @ xi[i] + blocks["q"][:, i] + Ai.T @ m
    H[:] = 0.5 * (H + H.T)
    return Gamma.reshape((N + 1) * nx, n_u), xi.ravel()


#: Largest :meth:`BoxQpSolver.kkt_residual` of an accepted bounded-QP solution.
KKT_TOL = 1e-7


class BoxQpSolver:
    """Exact solution of ``min 1/2 z^T H z + g^T z, lb <= z <= ub`` (dense ``H``): DAQP, then qrqp.

    The problem's data live in this object's arrays (``H`` column-major (n, n), ``g``,
    ``lb``, ``ub``), which DAQP reads through ``Function.buffer`` without a conversion;
    fill them, then call :meth:`solve`.

    Parameters
    ----------
    n : int
        Number of variables.
    """

    def __init__(self, n: int):
        self.n = n
        dense, empty = ca.Sparsity.dense(n, n), ca.Sparsity(0, n)
        self.H = np.zeros((n, n), order="F")
        self.g, self.lb, self.ub, self.z = np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n)
        self._daqp = ca.conic("box_qp_daqp", "daqp", {"h": dense, "a": empty}) if ca.has_conic("daqp") else None
        self._qrqp = ca.conic("box_qp_qrqp", "qrqp", {"h": dense, "a": empty}, {
            "print_iter": False, "print_header": False, "print_info": False})
        if self._daqp is not None:
            data = {"h": self.H.reshape(-1, order="F"), "g": self.g, "lbx": self.lb, "ubx": self.ub}
            self._keep = []
            buf, self._daqp_call = self._daqp.buffer()
            for i in range(self._daqp.n_in()):
                arr = data.get(self._daqp.name_in(i))
                if arr is None:
                    arr = np.zeros(self._daqp.sparsity_in(i).nnz())
                self._keep.append(arr)
                buf.set_arg(i, memoryview(arr))
            for i in range(self._daqp.n_out()):
                arr = self.z if self._daqp.name_out(i) == "x" else np.zeros(self._daqp.sparsity_out(i).nnz())
                self._keep.append(arr)
                buf.set_res(i, memoryview(arr))
            self._daqp_buffer = buf
        #: How many solves each solver was asked for (DAQP succeeds in almost every case).
        self.calls = {"daqp": 0, "qrqp": 0}

    def kkt_residual(self, z) -> float:
        """How far ``z`` is from optimal: the largest violation of the bounds or of stationarity.

        With ``r = H z + g``, a variable strictly inside its bounds needs ``r_i = 0``, one at
        its lower bound ``r_i >= 0``, one at its upper bound ``r_i <= 0``; the residual is
        the largest amount by which ``z`` or ``r`` misses these, in units of ``r``, scaled by
        ``1 + |g|_inf`` (0 at the exact solution of this convex QP).
        """
        r = self.H @ z + self.g
        eps = 1e-9 * (1.0 + np.abs(z).max())
        at_lb, at_ub = z <= self.lb + eps, z >= self.ub - eps
        lo = np.where(at_ub, -np.inf, 0.0)
        hi = np.where(at_lb, np.inf, 0.0)
        stationarity = np.abs(r - np.clip(r, lo, hi)).max()
        feasibility = max(0.0, (self.lb - z).max(), (z - self.ub).max())
        return float(max(stationarity / (1.0 + np.abs(self.g).max()), feasibility))

    def solve(self):
        """``(z (n,), status)`` for the data in ``H``, ``g``, ``lb``, ``ub``, or ``(None, status)`` when both fail.

        A solution counts only when its :meth:`kkt_residual` is below :data:`KKT_TOL`
        (CasADi keeps no statistics for a call through a buffer, so the answer is
        checked instead of the solver's word).
        """
        status = ""
        if self._daqp is not None:
            self.calls["daqp"] += 1
            try:
                self._daqp_call()
                res = self.kkt_residual(self.z) if np.isfinite(self.z).all() else math.inf
                if res <= KKT_TOL:
                    return self.z, "daqp"
                status = f"daqp: KKT residual {res:.2g}"
            except RuntimeError as exc:
                status = f"daqp error: {str(exc).splitlines()[-1]}"
        self.calls["qrqp"] += 1
        try:
            sol = self._qrqp(h=self.H, g=self.g, lbx=self.lb, ubx=self.ub)
        except RuntimeError as exc:
            return None, f"{status}; qrqp error: {str(exc).splitlines()[-1]}"
        z = np.asarray(sol["x"]).ravel()
        res = self.kkt_residual(z) if np.isfinite(z).all() else math.inf
        if res <= KKT_TOL:
            return z, f"{status}; qrqp"
        return None, f"{status}; qrqp: KKT residual {res:.2g}"
