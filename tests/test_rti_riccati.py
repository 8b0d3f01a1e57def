"""The real-time iteration's Riccati path: the exact QP step, the bounded fallback, one library for every weight."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from vs_lib.model import compile_cache
from vs_lib.controllers.ocp import OcpOptions
from vs_lib.controllers.qp_riccati import BoxQpSolver, condense
from vs_lib.controllers.vmpc import build_vmpc_ocp
from vs_lib.controllers.vmpc_cost import vmpc_residuals
from vs_lib.controllers.vmpc_problem import VMPCParams
from vs_lib.sim import scenarios

P_CRUISE = np.r_[np.zeros(5), 3.0, 3.0, 1.0, 0.0]          # d_hat = 0, depths 3 m, v_hd = 1 m/s, v_zd = 0


@pytest.fixture(scope="module")
def sc():
    return scenarios.paper_sim(t_max=5.0)


def _exact(sc, params=VMPCParams()):
    """The same OCP solved by the sparse QP with qrqp, an exact active-set method."""
    return build_vmpc_ocp(dataclasses.replace(params, ocp=OcpOptions(qp_solver="qrqp", compile_qp=False)), sc)


def _fly(ocp, x0, steps):
    """Warm-started solves along the plan (the next start is the plan's second state); the plans."""
    plans = []
    for _ in range(steps):
        _, st = ocp.solve(x0, P_CRUISE)
        assert st.success, st.status
        X, U = ocp.trajectory()
        plans.append(U.copy())
        x0 = X[1]
    return plans


def test_riccati_step_is_the_qp_solution_when_no_bound_binds(sc):
    x0 = np.array([math.pi / 2 + 0.1, 0.2, 1.0, 0.0, 0.0, 0.0, 0.0, 0.1])
    ric, ref = build_vmpc_ocp(VMPCParams(), sc), _exact(sc)
    for U, U_ref in zip(_fly(ric, x0, 6), _fly(ref, x0, 6)):
        np.testing.assert_allclose(U, U_ref, atol=1e-9)
    assert ric.n_qp_fallbacks == 0
    assert ric.last_solve.stats.status == "riccati"


def test_a_start_with_active_bounds_is_solved_exactly(sc):
    # 1.2 m beside the pipe, 0.6 rad off: thrust and rate bounds bind over much of the horizon
    x0 = np.array([math.pi / 2 + 0.6, 1.2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    ric, ref = build_vmpc_ocp(VMPCParams(), sc), _exact(sc)
    plans, plans_ref = _fly(ric, x0, 8), _fly(ref, x0, 8)
    assert ric.n_qp_fallbacks >= 8
    assert "bounded QP" in ric.last_solve.stats.status
    for U, U_ref in zip(plans, plans_ref):
        np.testing.assert_allclose(U, U_ref, atol=1e-8)
        active = (U <= ric.u_lb + 1e-7) | (U >= ric.u_ub - 1e-7)
        assert active.sum() >= 5
        assert np.all(U >= ric.u_lb - 1e-9) and np.all(U <= ric.u_ub + 1e-9)


def test_the_condensed_qp_is_the_stagewise_qp():
    nx, nu, N = 8, 4, 20
    rng = np.random.default_rng(3)

    def spd(n):
        M = rng.normal(size=(n, n))
        return M @ M.T

    b = {"A": np.hstack([np.eye(nx) + 0.05 * rng.normal(size=(nx, nx)) for _ in range(N)]),
         "B": rng.normal(size=(nx, N * nu)), "c": rng.normal(size=(nx, N)),
         "Q": np.hstack([spd(nx) for _ in range(N)]), "S": 0.1 * rng.normal(size=(nu, N * nx)),
         "R": np.hstack([spd(nu) + np.eye(nu) for _ in range(N)]), "q": rng.normal(size=(nx, N)),
         "s": rng.normal(size=(nu, N)), "Q_N": spd(nx), "q_N": rng.normal(size=(nx, 1))}
    dx0 = rng.normal(size=nx)
    H, g = np.full((N * nu, N * nu), np.nan), np.full(N * nu, np.nan)     # every entry must be written
    Gamma, xi = condense(b, dx0, nx, nu, N, H, g)
    np.testing.assert_allclose(H, H.T, atol=1e-12)

    def stagewise(du):
        """The QP's cost and its states, stage by stage."""
        du = du.reshape(N, nu)
        dx, cost, states = dx0.copy(), 0.0, [dx0]
        for k in range(N):
            Q, S = b["Q"][:, k * nx:(k + 1) * nx], b["S"][:, k * nx:(k + 1) * nx]
            R = b["R"][:, k * nu:(k + 1) * nu]
            cost += 0.5 * dx @ Q @ dx + du[k] @ S @ dx + 0.5 * du[k] @ R @ du[k] + b["q"][:, k] @ dx \
                + b["s"][:, k] @ du[k]
            dx = b["A"][:, k * nx:(k + 1) * nx] @ dx + b["B"][:, k * nu:(k + 1) * nu] @ du[k] + b["c"][:, k]
            states.append(dx)
        return cost + 0.5 * dx @ b["Q_N"] @ dx + b["q_N"].ravel() @ dx, np.concatenate(states)

    J0, _ = stagewise(np.zeros(N * nu))
    for _ in range(5):
        z = rng.normal(size=N * nu)
        J, states = stagewise(z)
        assert abs(J - (J0 + g @ z + 0.5 * z @ H @ z)) <= 1e-12 * abs(J) + 1e-9
        np.testing.assert_allclose(Gamma @ z + xi, states, atol=1e-10)


def test_the_bounded_qp_answer_is_checked_against_its_optimality_conditions():
    rng = np.random.default_rng(0)
    n = 12
    qp = BoxQpSolver(n)
    M = rng.normal(size=(n, n))
    qp.H[:] = M @ M.T + np.eye(n)
    qp.g[:] = 5 * rng.normal(size=n)
    qp.lb[:], qp.ub[:] = -0.5, 0.5
    z, status = qp.solve()
    assert z is not None and status.startswith("daqp")
    assert qp.kkt_residual(z) < 1e-9
    assert np.any(np.abs(z) >= 0.5 - 1e-9)                   # some bounds bind
    wrong = z.copy()
    wrong[0] = 0.0 if abs(z[0]) > 0.1 else 0.3
    assert qp.kkt_residual(wrong) > 1e-3                     # a wrong answer fails the check


def test_one_generated_function_serves_every_weight(sc):
    opts = OcpOptions(compile_qp=False)
    a = build_vmpc_ocp(VMPCParams(ocp=opts), sc)
    b = build_vmpc_ocp(VMPCParams(phi=(0.3, 0.3, 0.02, 0.5), psi=(0.1, 0.1, 0.02), psi_c=2e-3,
                                  ocp=OcpOptions(compile_qp=False, tp=0.08, levenberg_marquardt=1e-5)), sc)
    # the same C source (so one compiled library, whatever the weights, step and damping)
    assert compile_cache.library_path(a._fun.rti) == compile_cache.library_path(b._fun.rti)
    x0 = np.array([math.pi / 2 + 0.1, 0.2, 1.0, 0.0, 0.0, 0.0, 0.0, 0.1])
    ua, _ = a.solve(x0, P_CRUISE)
    ub, _ = b.solve(x0, P_CRUISE)
    assert np.abs(ua - ub).max() > 1e-3                      # ... and the weights do act
    # the residuals read the weights as the numbers would
    params = VMPCParams(phi=(0.3, 0.3, 0.02, 0.5), psi=(0.1, 0.1, 0.02), psi_c=2e-3)
    stage, terminal = vmpc_residuals(params, sc)
    u = np.array([0.1, -0.2, 0.05, 14.0])
    np.testing.assert_allclose(np.array(b.r(x0, u, P_CRUISE)).ravel(), np.array(stage(x0, u, P_CRUISE)).ravel(),
                               atol=1e-14)
    np.testing.assert_allclose(np.array(b.rN(x0, P_CRUISE)).ravel(), np.array(terminal(x0, P_CRUISE)).ravel(),
                               atol=1e-14)


@pytest.mark.skipif(compile_cache.find_compiler() is None, reason="no C compiler on this machine")
def test_compiled_and_virtual_machine_agree(sc):
    x0 = np.array([math.pi / 2 + 0.6, 1.2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    cc = build_vmpc_ocp(VMPCParams(ocp=OcpOptions(compile_qp=True)), sc)
    vm = build_vmpc_ocp(VMPCParams(ocp=OcpOptions(compile_qp=False)), sc)
    assert cc.qp_data_backend in ("compiled", "cached") and vm.qp_data_backend == "casadi-vm"
    for U, U_vm in zip(_fly(cc, x0, 4), _fly(vm, x0, 4)):
        np.testing.assert_allclose(U, U_vm, atol=1e-10)


def test_a_non_finite_parameter_is_a_failed_solve_not_an_error(sc):
    ocp = build_vmpc_ocp(VMPCParams(), sc)
    x0 = np.array([math.pi / 2, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    _, ok = ocp.solve(x0, P_CRUISE)
    bad = P_CRUISE.copy()
    bad[5] = np.nan
    u, st = ocp.solve(x0, bad)
    assert ok.success and not st.success and math.isnan(st.cost)
    assert np.all(np.isfinite(u))                            # the stored plan is kept
    assert np.all(np.isnan(ocp.stage_costs))


def test_without_a_compiler_the_default_warns_once_and_uses_the_virtual_machine(sc, monkeypatch):
    from vs_lib.controllers import ocp as ocp_module
    monkeypatch.setattr(ocp_module, "find_compiler", lambda: None)
    monkeypatch.setattr(compile_cache, "_WARNED_NO_COMPILER", [])
    with pytest.warns(RuntimeWarning, match="no C compiler"):
        o = build_vmpc_ocp(VMPCParams(ocp=OcpOptions(N=7)), sc)
    assert o.qp_data_backend == "casadi-vm"
    x0 = np.array([math.pi / 2, 0.1, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    _, st = o.solve(x0, P_CRUISE)
    assert st.success
