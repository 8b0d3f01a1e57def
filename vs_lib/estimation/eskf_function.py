"""The stateful ESKF's step (Eq. 7-9, 14, 15 and 17) as one CasADi function, compiled when a C compiler is there.

:class:`vs_lib.estimation.eskf.ESKF` steps through :func:`step_function`: one
call per step on preallocated arrays (``Function.buffer``), in C when the
system has a compiler (:func:`vs_lib.model.compile_cache.compiled`, cached on
disk by source hash), else on CasADi's virtual machine. The expression is
built from the generated model (:mod:`vs_lib.model._generated`, evaluated on
CasADi symbols): ``J`` of Eq. (7)-(9) at the frame's points, ``A_bar``,
``B_bar``, ``c_bar`` of Eq. (14), then Eq. (15) in the form of
:meth:`vs_lib.estimation.eskf.ESKF.step`'s docstring: with ``C = [I5 0]``,
``L = P C^T (C P C^T + R_k / (1 + alpha))^-1`` by a Cholesky factorization of
the 5x5 innovation matrix, the filtered estimate ``x_filt = x_hat + L e``, the
predictor gain ``K = -A L``, ``x_hat+ = A x_filt + B u + c`` and the Joseph form
``P+ = M + M^T``, ``M = (1 + alpha)/2 (A + K C) P (A + K C)^T + K R_k K^T / 2 + (q1 + Q2) / 2``
(symmetric to the last bit). ``tests/test_eskf_fast.py`` checks it against the
readable :func:`vs_lib.estimation.eskf.eskf_step` and
:func:`vs_lib.estimation.eskf.filtered_estimate` (to 1e-12 of each array's
largest entry), on the compiled library and on the virtual machine.

Layout (every matrix row-major): the per-step input ``a`` (:data:`N_A`) is
``[x_hat (10); P (100); y (5); u (4); eta (4); z (2); psi (3); ts; fresh]``
(``fresh`` 1.0 picks ``R0``, 0.0 ``R1``, Eq. 17), the constant input ``c``
(:data:`N_C`) ``[m; g; R_BC (9); t_BC (3); alpha; R0 (25); R1 (25); q1 + Q2 (100)]``,
the output (:data:`N_OUT`) ``[x_hat+ (10); P+ (100); x_filt (10); e (5); L^T (50); K (50)]``.
"""

from __future__ import annotations

import casadi as ca

from vs_lib.model import _generated as gen
from vs_lib.model.backends import CASADI
from vs_lib.model.compile_cache import DEFAULT_FLAGS, compiled, find_compiler

NX_BAR, NY, NU = 10, 5, 4
#: Offsets of the blocks of the per-step input ``a``.
A_X, A_P, A_Y, A_U, A_ETA, A_Z, A_PSI, A_TS, A_FRESH = 0, 10, 110, 115, 119, 123, 125, 128, 129
N_A = 130
#: Offsets of the blocks of the constant input ``c``.
C_M, C_G, C_RBC, C_TBC, C_ALPHA, C_R0, C_R1, C_Q = 0, 1, 2, 11, 14, 15, 40, 65
N_C = 165
#: Offsets of the blocks of the output.
O_X, O_P, O_XF, O_E, O_LT, O_K = 0, 10, 110, 120, 125, 175
N_OUT = 225
#: Compiler flags: no contraction into fused multiply-adds, so that the result is the same on every CPU.
FLAGS = (*DEFAULT_FLAGS, "-ffp-contract=off")


def _rows(v, n: int, m: int):
    """The (n, m) matrix whose rows are stored one after the other in ``v``."""
    return ca.reshape(v, m, n).T


def _flat(M):
    """``M`` stored row by row (a column)."""
    return ca.vec(M.T)


def _cholesky_solve(S, B):
    """``S^-1 B`` for a symmetric positive definite ``S`` (n, n) by Cholesky (NaN when ``S`` is not)."""
    n = S.shape[0]
    L = [[None] * n for _ in range(n)]
    for j in range(n):
        d = S[j, j]
        for k in range(j):
            d = d - L[j][k] * L[j][k]
        L[j][j] = ca.sqrt(d)
        for i in range(j + 1, n):
            s = S[i, j]
            for k in range(j):
                s = s - L[i][k] * L[j][k]
            L[i][j] = s / L[j][j]
    Y = [None] * n                                   # L Y = B
    for i in range(n):
        r = B[i, :]
        for k in range(i):
            r = r - L[i][k] * Y[k]
        Y[i] = r / L[i][i]
    X = [None] * n                                   # L^T X = Y
    for i in reversed(range(n)):
        r = Y[i]
        for k in range(i + 1, n):
            r = r - L[k][i] * X[k]
        X[i] = r / L[i][i]
    return ca.vertcat(*X)


def model_matrices(a, c):
    """``J`` (2, 6) of Eq. (7)-(9) and ``A_bar`` (10, 10), ``B_bar`` (10, 4), ``c_bar`` (10,) of Eq. (14), on symbols.

    ``a`` and ``c`` are the step function's inputs (see the module docstring).
    """
    eta, z, psi = a[A_ETA:A_ETA + 4], a[A_Z:A_Z + 2], a[A_PSI:A_PSI + 3]
    R_BC, t_BC = _rows(c[C_RBC:C_RBC + 9], 3, 3), c[C_TBC:C_TBC + 3]
    J = gen.image_jacobian(eta[0], eta[1], eta[2], eta[3], z[0], z[1], psi[0], psi[1], psi[2], R_BC, t_BC,
                           xp=CASADI)
    A, B, c_bar = gen.eskf_matrices(J, psi[0], psi[1], psi[2], c[C_M], c[C_G], a[A_TS], xp=CASADI)
    return J, A, B, c_bar


def build_step_function() -> ca.Function:
    """``eskf_step(a (N_A), c (N_C)) -> out (N_OUT)`` on SX (see the module docstring)."""
    a, c = ca.SX.sym("a", N_A), ca.SX.sym("c", N_C)
    x, P = a[A_X:A_X + NX_BAR], _rows(a[A_P:A_P + NX_BAR * NX_BAR], NX_BAR, NX_BAR)
    y, u = a[A_Y:A_Y + NY], a[A_U:A_U + NU]
    _, A, B, c_bar = model_matrices(a, c)
    inflate = 1.0 + c[C_ALPHA]
    R = ca.if_else(a[A_FRESH], _rows(c[C_R0:C_R0 + 25], NY, NY), _rows(c[C_R1:C_R1 + 25], NY, NY))
    Q = _rows(c[C_Q:C_Q + NX_BAR * NX_BAR], NX_BAR, NX_BAR)
    e = y - x[:NY]                                             # innovation
    S = P[:NY, :NY] + R / inflate                              # C P C^T + R_k / (1 + alpha)
    Lt = _cholesky_solve(S, P[:, :NY].T)                       # L^T (5, 10)
    x_filt = x + ca.mtimes(Lt.T, e)
    AL = ca.mtimes(A, Lt.T)                                    # A L = -K
    AKC = ca.horzcat(A[:, :NY] - AL, A[:, NY:])                # A + K C
    M = ca.mtimes(ca.mtimes(AKC, (0.5 * inflate) * P), AKC.T) + ca.mtimes(ca.mtimes(AL, 0.5 * R), AL.T) + 0.5 * Q
    out = ca.vertcat(ca.mtimes(A, x_filt) + ca.mtimes(B, u) + c_bar, _flat(M + M.T), x_filt, e, _flat(Lt),
                     _flat(-AL))
    return ca.Function("eskf_step", [a, c], [out], ["a", "c"], ["out"])


_FUNCTIONS: dict = {}


def step_function(compile_: bool | None = None) -> tuple[ca.Function, str]:
    """The step function and how it runs (``"compiled"``, ``"cached"``, ``"casadi-vm"`` or ``"fallback: ..."``).

    ``compile_``: None compiles when a C compiler is on the PATH, False keeps
    CasADi's virtual machine. Built once per process and mode.
    """
    if compile_ is None:
        compile_ = find_compiler() is not None
    if compile_ not in _FUNCTIONS:
        fun = build_step_function()
        _FUNCTIONS[compile_] = compiled(fun, FLAGS) if compile_ else (fun, "casadi-vm")
    return _FUNCTIONS[compile_]
