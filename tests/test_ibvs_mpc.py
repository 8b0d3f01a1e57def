"""IBVS-MPC and the shared OCP builder: bounds, RTI against IPOPT, closed loop, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vs_lib import sim
from vs_lib.controllers.ibvs_mpc import IBVSMPCController, IBVSMPCParams
from vs_lib.controllers.ocp import OcpOptions
from vs_lib.model.camera import Camera
from vs_lib.model.features import FeatureRows
from vs_lib.sim import scenarios
from vs_lib.world.pipeline import Pipeline


def _controller(solver="rti", **kw):
    ctrl = IBVSMPCController(IBVSMPCParams(ocp=OcpOptions(solver=solver), **kw))
    ctrl.reset(scenarios.paper_sim(pipeline=Pipeline.straight(12.0, 1.5)))
    return ctrl


def _problem(chi):
    cam = Camera.paper_sim()
    rows = FeatureRows.for_camera(cam).normalized(cam)
    nu_ref = np.array([0.5, 0, 0, 0, 0, 0.0])
    return np.asarray(chi, float), np.r_[0.0, 0.0, 0.3, rows, 2.27, 2.27, nu_ref]


def test_first_move_corrects_the_error_and_respects_the_bounds():
    ctrl = _controller(v_max=0.3, w_max=0.2)
    x0, p = _problem([math.pi / 2 + 0.3, 0.25])
    for _ in range(3):          # RTI converges over a few calls from the same state
        u0, stats = ctrl.ocp.solve(x0, p, u_guess=p[7:])
    assert stats.success
    X, U = ctrl.ocp.trajectory()
    assert np.all(np.abs(U[:, :3]) <= 0.3 + 1e-6) and np.all(np.abs(U[:, 3:]) <= 0.2 + 1e-6)
    # theta above pi/2 is reduced by a positive yaw rate (theta_dot = -wz), r by moving right (-y)
    assert u0[5] > 0 and u0[1] < 0
    assert abs(X[-1, 0] - math.pi / 2) < abs(x0[0] - math.pi / 2) and abs(X[-1, 1]) < abs(x0[1])


def test_rti_agrees_with_ipopt_at_a_converged_state():
    x0, p = _problem([math.pi / 2 + 0.1, -0.08])
    # Gauss-Newton SQP iterated to convergence from one state (the RTI scheme does one such
    # step per control tick); the least-squares problem's GN and exact solutions coincide
    # up to the residual-curvature term, small at a well-fitted optimum.
    ctrl = IBVSMPCController(IBVSMPCParams(ocp=OcpOptions(solver="rti", rti_iterations=15)))
    ctrl.reset(scenarios.paper_sim(pipeline=Pipeline.straight(12.0, 1.5)))
    u_rti, st_rti = ctrl.ocp.solve(x0, p, u_guess=p[7:])
    assert st_rti.success
    ip = _controller("ipopt")
    u_ip, st = ip.ocp.solve(x0, p, u_guess=p[7:])
    assert st.success
    np.testing.assert_allclose(u_rti, u_ip, atol=1e-4)


def test_ibvs_mpc_completes_a_straight_pipe():
    sc = scenarios.paper_sim(pipeline=Pipeline.straight(20.0, 1.5), start_lateral=0.3, start_yaw_offset=0.2)
    m = sim.run(sc, "ibvs-mpc", seed=0).metrics
    assert m["success"], m["failure_reason"]
    assert m["ctrl_solver_failures"] == 0
    assert m["mpc_solve_ms_median"] < 20.0


@pytest.mark.parametrize("kw,match", [
    (dict(phi=(-0.3, 0.3)), "phi must be finite and >= 0"),
    (dict(phi=(0.3, 0.3, 0.3)), "phi must be 2 diagonal weights"),
    (dict(psi_nu=(0.1,) * 5), "psi_nu must be 6 diagonal weights"),
    (dict(psi_nu=(0.1, 0.1, 0.1, 2.5, 0.0, 0.05)), "psi_nu must be finite and > 0"),
])
def test_invalid_weights(kw, match):
    with pytest.raises(ValueError, match=match):
        IBVSMPCParams(**kw)


@pytest.mark.parametrize("kw,match", [(dict(N=0), "N must be a whole number >= 1"),
                                      (dict(tp=0.0), r"OcpOptions.tp must be a finite number in \(0, inf\) s, got 0.0"),
                                      (dict(solver="acados"), "solver must be")])
def test_invalid_ocp_options(kw, match):
    with pytest.raises(ValueError, match=match):
        OcpOptions(**kw)


def test_ibvs_mpc_flies_the_default_track():
    m = sim.run(scenarios.paper_sim(), "ibvs-mpc", seed=0).metrics
    assert m["success"], m["failure_reason"]
    assert m["inspected_length_m"] > 60.0
    assert m["max_abs_r"] < 0.1 and m["max_abs_theta_err"] < 0.25
    assert m["ctrl_solver_failures"] == 0
