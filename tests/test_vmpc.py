"""The VMPC: first move, bounds, RTI against IPOPT, injected solver failures, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vs_lib import model, sim
from vs_lib.controllers.ocp import OcpOptions, SolveStats
from vs_lib.controllers.vmpc import VMPCController, build_vmpc_ocp
from vs_lib.controllers.vmpc_problem import VMPCParams
from vs_lib.model import state as S
from vs_lib.sim import scenarios
from vs_lib.world.pipeline import Pipeline


@pytest.fixture(scope="module")
def scenario():
    return scenarios.paper_sim(pipeline=Pipeline.straight(20.0, 1.5))


def _p(z=2.27, v_hd=0.5, vzd=0.0):
    return np.r_[np.zeros(5), z, z, v_hd, vzd]


def test_first_move_goes_towards_the_reference(scenario):
    ocp = build_vmpc_ocp(VMPCParams(ocp=OcpOptions(rti_iterations=10)), scenario)
    x0 = np.zeros(S.NX)
    x0[S.THETA], x0[S.R] = math.pi / 2 + 0.15, 0.12
    hover = scenario.vehicle.mass * 9.81
    u0, st = ocp.solve(x0, _p(), u_guess=np.array([0, 0, 0, hover]))
    assert st.success
    # theta too large -> positive yaw rate (theta_dot = -wz at level attitude)
    assert u0[S.WZ] > 0
    params = model.ModelParams.nominal(scenario.vehicle.mass, scenario.camera, 1.5, 300.0)
    assert model.unified_dynamics(x0, u0, None, params)[S.THETA] < 0
    # r > 0 is removed by flying towards -y, which needs a roll to +phi first: the roll rate
    # makes r grow before the velocity brings it down (the non-minimum-phase coupling the
    # paper blames for IBVS's trouble with r), so the first move is wx > 0
    assert u0[S.WX] > 0
    X, U = ocp.trajectory()
    assert np.all(X[1:6, S.PHI] > 0) and np.all(X[2:8, S.VY] < 0)
    assert abs(X[12, S.THETA] - math.pi / 2) < 0.03 and abs(X[12, S.R]) < 0.03
    # (Past mid-horizon the plan rolls the other way and builds up a sideways speed that
    # the paper's cost does not see -- it weighs neither the attitude nor the velocity
    # across the heading -- and uses the roll to hold r: a horizon-end artefact of Phi_N = Phi.)


def test_bounds_hold(scenario):
    pr = VMPCParams(w_max=(0.2, 0.2, 0.1), c_min_g=0.8, c_max_g=1.1, ocp=OcpOptions(rti_iterations=10))
    ocp = build_vmpc_ocp(pr, scenario)
    x0 = np.zeros(S.NX)
    x0[S.THETA], x0[S.R], x0[S.VZ] = math.pi / 2 + 0.4, 0.3, -0.8
    ocp.solve(x0, _p(), u_guess=np.array([0, 0, 0, 14.7]))
    _, U = ocp.trajectory()
    mg = scenario.vehicle.mass * 9.81
    assert np.all(np.abs(U[:, :3]) <= np.array([0.2, 0.2, 0.1]) + 1e-6)
    assert np.all(U[:, 3] >= 0.8 * mg - 1e-6) and np.all(U[:, 3] <= 1.1 * mg + 1e-6)


def test_rti_and_ipopt_agree_on_the_first_move_at_a_converged_state(scenario):
    x0 = np.zeros(S.NX)
    x0[S.THETA], x0[S.R], x0[S.VX] = math.pi / 2 + 0.05, -0.04, 0.4
    hover = np.array([0, 0, 0, scenario.vehicle.mass * 9.81])
    gn = build_vmpc_ocp(VMPCParams(ocp=OcpOptions(solver="rti", rti_iterations=20)), scenario)
    u_gn, st = gn.solve(x0, _p(), u_guess=hover)
    assert st.success
    ip = build_vmpc_ocp(VMPCParams(ocp=OcpOptions(solver="ipopt")), scenario)
    u_ip, st = ip.solve(x0, _p(), u_guess=hover)
    assert st.success
    np.testing.assert_allclose(u_gn[:3], u_ip[:3], atol=2e-3)       # rad/s
    assert abs(u_gn[3] - u_ip[3]) < 2e-3 * hover[3]                 # N


def test_injected_solver_failures_fall_back_and_are_counted(scenario):
    """Ten failed solves in a row (flagged failures, through the solver_wrapper seam): the first
    max_failures - 1 fly the shifted plan, then the failsafe holds (latched) until the solver and
    the view are back; the mission goes on and every failure is counted."""
    ctrl = VMPCController(prediction=True, params=VMPCParams(max_failures=3))
    sc = scenario.replace(t_max=3.0)
    calls = {"n": 0}

    class Flaky:
        def __init__(self, ocp):
            self.ocp = ocp

        def __getattr__(self, name):
            return getattr(self.ocp, name)

        def solve(self, x0, p, u_guess=None):
            calls["n"] += 1
            u, st = self.ocp.solve(x0, p, u_guess)
            if 50 <= calls["n"] < 60:          # ten failures in a row, then recovery
                return u, SolveStats(time_ms=st.time_ms, iterations=1, status="injected", success=False,
                                     cost=math.nan)
            return u, st

    ctrl.solver_wrapper = Flaky
    res = sim.run(sc, ctrl, seed=0)
    m = res.metrics
    assert m["ctrl_solver_failures"] == 10, m
    assert m["ctrl_solver_not_success"] == 10, m
    assert m["ctrl_hover_fallbacks"] == 1 and m["ctrl_failsafe_holds_solver"] == 1, m
    assert m["ctrl_failsafe_resumes"] == 1, m
    assert m["failure_reason"] in (None, sim.TIMEOUT)          # no crash: the mission goes on
    assert np.all(np.isfinite(res.log.cmd_c[:-1]))       # the last row is the end state, no command
    # in the hold the command is the velocity hold on every tick, never a thrust-and-rates command
    mode = res.log.diagnostics["failsafe_mode"]
    held = mode == 2
    assert held.sum() > 0 and np.all(np.isfinite(res.log.cmd_v[held])), held.sum()
    assert any(tr.target == "hold" and tr.cause == "solver" for tr in res.log.transitions)


def test_eskf_pre_vmpc_completes_a_straight_pipe(scenario):
    sc = scenario.replace(start_lateral=0.3, start_yaw_offset=0.2)
    m = sim.run(sc, "eskf-pre-vmpc", seed=0).metrics
    assert m["success"], m["failure_reason"]
    assert m["ctrl_solver_failures"] == 0


@pytest.mark.parametrize("kw,match", [
    (dict(phi=(0.2, -1.0, 0.01, 1.0)), "phi must be finite and >= 0"),
    (dict(phi=(0.2, 1.0)), "phi must be 4 diagonal weights"),
    (dict(psi=(0.05, 0.05)), "psi must be 3 diagonal weights"),
    (dict(w_max=(1.0, 0.0, 1.0)), r"w_max\[1\] must be a finite number in \(0, inf\) rad/s"),
    (dict(c_min_g=1.2), "thrust bounds"),
    (dict(max_hold_s=0.0), r"VMPCParams.max_hold_s must be a finite number in \(0, inf\) s, got 0.0"),
    (dict(max_predict_s=-1.0), r"VMPCParams.max_predict_s must be a finite number in \(0, inf\) s, got -1.0"),
    (dict(max_failures=0), "max_failures must be an integer >= 1"),
])
def test_invalid_vmpc_parameters(kw, match):
    with pytest.raises(ValueError, match=match):
        VMPCParams(**kw)


def test_weight_presets():
    assert VMPCParams.with_weights("aggressive").phi[:2] == (0.2, 1.0)
    assert VMPCParams.with_weights("conservative").phi[:2] == (0.3, 0.3)
    with pytest.raises(ValueError, match="setting must be"):
        VMPCParams.with_weights("bold")


@pytest.mark.parametrize("name", ["eskf-vmpc", "eskf-pre-vmpc"])
def test_vmpc_controllers_fly_the_default_track(name):
    m = sim.run(scenarios.paper_sim(), name, seed=0).metrics
    assert m["success"], m["failure_reason"]
    assert m["inspected_length_m"] > 60.0
    assert m["max_abs_r"] < 0.1 and m["max_abs_theta_err"] < 0.25


@pytest.mark.parametrize("prediction", [False, True])
def test_long_frame_loss_brakes_into_the_velocity_hold_instead_of_flying_away(prediction):
    """A link that loses most frames: the controller flies blind at most max_hold_s / max_predict_s,
    then holds position through the autopilot; the vehicle never climbs away."""
    cam = scenarios.degraded_analog_camera(p_dropout=0.0, p_burst=0.08, burst_mean_frames=15.0, p_outlier=0.0)
    sc = scenarios.paper_real("SP-NW", camera_sensor=cam)
    params = VMPCParams.paper_real(max_hold_s=0.3, max_predict_s=0.6)
    res = sim.run(sc, VMPCController(prediction=prediction, params=params), seed=3)
    m, log = res.metrics, res.log
    assert m["ctrl_blind_hover_episodes"] >= 1, m
    assert m["ctrl_blind_hover_ticks"] > 0
    assert np.all(np.isfinite(log.cmd_c[:-1]))
    # never more than 0.3 m above the start height (a held full-thrust command climbs metres in a second)
    assert log.p[:, 2].max() < log.p[0, 2] + 0.3, log.p[:, 2].max()
