"""The failsafe supervisor, the solver guard and the estimator's health checks (issue: fail safe).

Unit tests drive each piece with synthetic inputs; closed-loop tests fly the
faults that used to end in the pipe and check that they now end in tracking,
a latched hold or a named failure.
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
import pytest

from vs_lib import sim
from vs_lib.controllers.failsafe import ABORT, HOLD, TRACK, WAIT, Failsafe, FailsafeParams
from vs_lib.controllers.ibvs import IBVSController, IBVSParams
from vs_lib.controllers.ocp import SolveStats
from vs_lib.controllers.solver_guard import SolverGuard
from vs_lib.controllers.vmpc import VMPCController
from vs_lib.controllers.vmpc_problem import VMPCParams
from vs_lib.estimation.health import HealthParams, filter_problem, pseudo_measurement_nis, width_consistent
from vs_lib.sim import scenarios
from vs_lib.study.faults import FaultySolver
from vs_lib.world.pipeline import Pipeline

HOLD_CODE = 2.0


# ------------------------------------------------------------------ supervisor
def _frames(fs, t0, n, dt=1 / 15, usable=True):
    t = t0
    for _ in range(n):
        fs.frame(t, usable)
        mode = fs.tick(t)
        t += dt
    return t, mode


def test_the_supervisor_waits_for_a_run_of_usable_frames_then_tracks():
    fs = Failsafe(FailsafeParams(resume_frames=3), max_blind_s=0.5)
    assert fs.tick(0.0) == WAIT
    t, mode = _frames(fs, 0.01, 2)
    assert mode == WAIT                       # two frames are not a run of three
    fs.frame(t, False)                        # a bad frame breaks the run
    assert fs.tick(t) == WAIT
    t, mode = _frames(fs, t + 0.05, 2)
    assert mode == WAIT
    t, mode = _frames(fs, t, 1)
    assert mode == TRACK
    assert [tr.target for tr in fs.transitions] == [TRACK]


def test_a_blind_hold_is_latched_until_a_run_of_frames_and_gives_up_with_a_reason():
    fs = Failsafe(FailsafeParams(resume_frames=3, give_up_s=2.0), max_blind_s=0.5)
    t, _ = _frames(fs, 0.0, 3)
    assert fs.mode == TRACK
    assert fs.tick(t + 0.4) == TRACK          # within the blind limit
    assert fs.tick(t + 0.6) == HOLD
    assert fs.cause == "blind"
    t2, mode = _frames(fs, t + 0.7, 2)
    assert mode == HOLD                       # latched: two frames do not end it
    for k in range(20):                       # ticks without frames keep the hold
        assert fs.tick(t2 + 0.01 * k) == HOLD
    t3, mode = _frames(fs, t2 + 0.2, 1)
    assert mode == TRACK                      # the third usable frame since the hold began
    assert fs.tick(t3 + 0.6) == HOLD
    assert fs.tick(t3 + 2.7) == ABORT
    assert "held 2 s without recovering" in fs.abort_reason and "no usable frame" in fs.abort_reason
    ev = fs.events()
    assert ev["failsafe_holds_blind"] == 2 and ev["failsafe_resumes"] == 1 and ev["failsafe_aborts"] == 1


def test_a_solver_hold_needs_a_successful_solve_to_end():
    fs = Failsafe(FailsafeParams(resume_frames=1), max_blind_s=0.5, max_solver_failures=3)
    _frames(fs, 0.0, 1)
    for k in range(2):
        assert fs.solver(0.1 + 0.01 * k, False) == TRACK
    assert fs.solver(0.13, False) == HOLD and fs.cause == "solver"
    _frames(fs, 0.2, 3)
    assert fs.mode == HOLD                    # frames alone do not end a solver hold
    fs.solver(0.45, True)
    _frames(fs, 0.5, 1)
    assert fs.mode == TRACK


def test_the_wait_gives_up_without_a_usable_frame():
    fs = Failsafe(FailsafeParams(wait_timeout_s=1.0), max_blind_s=0.5)
    for k in range(150):
        fs.frame(0.01 * k, False if k % 7 == 0 else None)
        mode = fs.tick(0.01 * k)
    assert mode == ABORT and fs.abort_reason == "no usable frame within 1 s of the start"


def test_an_unhealthy_estimate_holds_while_tracking():
    fs = Failsafe(FailsafeParams(resume_frames=2), max_blind_s=0.5)
    _frames(fs, 0.0, 2)
    fs.frame(0.2, True)
    assert fs.tick(0.2, "covariance trace 2e+03 > 1000") == HOLD
    assert fs.cause == "estimate" and "covariance trace" in fs.transitions[-1].reason


@pytest.mark.parametrize("kw,match", [
    (dict(resume_frames=0), r"FailsafeParams.resume_frames must be an integer in \[1, inf\)"),
    (dict(resume_frames=2.5), r"FailsafeParams.resume_frames"),
    (dict(wait_timeout_s=float("nan")), r"FailsafeParams.wait_timeout_s must be a finite number in \(0, inf\) s"),
    (dict(give_up_s=-1.0), r"FailsafeParams.give_up_s must be a finite number in \(0, inf\) s, got -1.0"),
])
def test_failsafe_parameters_are_validated(kw, match):
    with pytest.raises(ValueError, match=match):
        FailsafeParams(**kw)


def test_controller_parameters_take_only_failsafe_parameters():
    with pytest.raises(TypeError, match="IBVSParams.failsafe must be a FailsafeParams"):
        IBVSParams(failsafe=3)
    with pytest.raises(TypeError, match="VMPCParams.failsafe must be a FailsafeParams"):
        VMPCParams(failsafe={"give_up_s": 1})
    with pytest.raises(ValueError, match=r"IBVSParams.max_blind_s must be a finite number in \(0, inf\) s"):
        IBVSParams(max_blind_s=0.0)


# ------------------------------------------------------------------ solver guard
class _FakeOcp:
    def __init__(self, out, exc=None):
        self.out, self.exc, self.resets = out, exc, 0

    def solve(self, x0, p, u_guess=None):
        if self.exc is not None:
            raise self.exc
        return self.out

    def reset(self):
        self.resets += 1


def _stats(success=True):
    return SolveStats(time_ms=0.1, iterations=1, status="ok", success=success, cost=0.0)


LB, UB = np.array([-1.0, -1.0, 2.0]), np.array([1.0, 1.0, 20.0])


def test_the_guard_turns_every_solver_fault_into_a_named_refusal():
    g = SolverGuard(LB, UB, tick_s=0.01)
    cases = [
        (_FakeOcp(None, RuntimeError("qp died\nlast line")), "solver raised RuntimeError: last line",
         "solver_exceptions", 1),
        (_FakeOcp(None, ZeroDivisionError("x")), "solver raised ZeroDivisionError", "solver_exceptions", 1),
        (_FakeOcp((np.zeros(3), _stats(False))), "solver status", "solver_not_success", 0),
        (_FakeOcp((np.array([0.0, np.nan, 5.0]), _stats())), "non-finite", "solver_non_finite", 1),
        (_FakeOcp((np.array([0.0, 0.0, 73.0]), _stats())), "input 2 = 73 outside its bounds [2, 20]",
         "solver_out_of_bounds", 1),
    ]
    for ocp, reason, counter, resets in cases:
        before = g.counts[counter]
        res = g.solve(ocp, np.zeros(2), np.zeros(1))
        assert not res.ok and res.u is None and reason in res.reason, res
        assert g.counts[counter] == before + 1
        assert ocp.resets == resets


def test_the_guard_clamps_small_violations_and_counts_them():
    g = SolverGuard(LB, UB, tick_s=0.01, clamp_tol=0.05)
    res = g.solve(_FakeOcp((np.array([1.04, -0.2, 1.5]), _stats())), np.zeros(2), np.zeros(1))
    assert res.ok and np.array_equal(res.u, [1.0, -0.2, 2.0])
    assert g.counts["solver_clamped"] == 1


def test_a_slow_solve_is_a_deadline_miss_and_a_ctrl_c_still_interrupts():
    class Slow(_FakeOcp):
        def solve(self, x0, p, u_guess=None):
            time.sleep(0.02)
            return np.zeros(3) + [0.0, 0.0, 5.0], _stats()
    g = SolverGuard(LB, UB, tick_s=0.01)
    assert g.solve(Slow(None), np.zeros(2), np.zeros(1)).ok
    assert g.counts["deadline_misses"] == 1
    with pytest.raises(KeyboardInterrupt):
        g.solve(_FakeOcp(None, KeyboardInterrupt()), np.zeros(2), np.zeros(1))


# ------------------------------------------------------------------ health
def _healthy():
    x = np.r_[math.pi / 2, 0.1, 0.5, 0.0, 0.0, np.zeros(5)]
    return x, np.diag(np.r_[[0.5] * 5, [1.0] * 5])


def test_filter_problem_names_each_kind_of_sickness():
    hp = HealthParams()
    x, P = _healthy()
    assert filter_problem(x, P, hp) is None
    bad = []
    x1 = x.copy(); x1[0] = np.nan; bad.append((x1, P, "non-finite estimate"))                        # noqa: E702
    P1 = P.copy(); P1[3, 3] = np.inf; bad.append((x, P1, "non-finite covariance"))                  # noqa: E702
    P2 = P.copy(); P2[2, 2] = -1e-3; bad.append((x, P2, "covariance diagonal not positive"))        # noqa: E702
    bad.append((x, 300 * P, "covariance trace 2.25e+03 > 1000"))
    P3 = P.copy(); P3[0, 1] = 0.1; bad.append((x, P3, "covariance not symmetric"))                  # noqa: E702
    x2 = x.copy(); x2[1] = 1e134; bad.append((x2, P, "|r| estimate"))                               # noqa: E702
    x3 = x.copy(); x3[2:5] = 100.0; bad.append((x3, P, "speed estimate"))                           # noqa: E702
    x4 = x.copy(); x4[7] = -5e3; bad.append((x4, P, "|d_hat|"))                                     # noqa: E702
    for xb, Pb, text in bad:
        got = filter_problem(xb, Pb, hp)
        assert got is not None and text in got, (text, got)


def test_the_pseudo_measurement_and_width_gates():
    I2 = np.eye(2)
    assert pseudo_measurement_nis([1.0, 0.0], [1.0, 0.0], 0.1 * I2, 0.1 * I2) == 0.0
    assert pseudo_measurement_nis([1.2, 0.0], [1.0, 0.0], 0.1 * I2, 0.1 * I2) == pytest.approx(0.2)
    assert pseudo_measurement_nis([np.nan, 0.0], [1.0, 0.0], I2, I2) == math.inf
    hp = HealthParams()
    assert width_consistent(380.0, 380.0, 300.0, 300.0, 0.07, hp)        # an 80 px false edge passes
    assert not width_consistent(600.0, 300.0, 300.0, 300.0, 0.07, hp)    # a 300 px one does not
    assert not width_consistent(300.0, 140.0, 300.0, 300.0, 0.07, hp)
    assert width_consistent(600.0, 600.0, 300.0, 300.0, 1.0, hp)         # a second later it may have grown
    with pytest.raises(ValueError, match=r"HealthParams.width_gate must be a finite number in \[0, inf\)"):
        HealthParams(width_gate=-0.1)
    with pytest.raises(ValueError, match="HealthParams.pseudo_gate_chi2"):
        HealthParams(pseudo_gate_chi2=float("nan"))


# ------------------------------------------------------------------ closed loop
@pytest.fixture(scope="module")
def short():
    return scenarios.paper_sim(pipeline=Pipeline.straight(8.0), t_max=14.0)


def _camera(sc, **kw):
    return sc.replace(camera_sensor=dataclasses.replace(sc.camera_sensor, **kw))


@pytest.mark.parametrize("prediction", [True, False])
def test_a_dead_camera_is_a_velocity_hold_and_a_named_failure_never_a_sink(short, prediction):
    """Issue item 1: with every frame lost the ESKF controllers used to send m g open loop and, with the
    5 % thrust-map error, sank onto the pipe in 2.6 s. Now they hold and give up with a reason."""
    params = VMPCParams(failsafe=FailsafeParams(wait_timeout_s=3.0))
    sc = _camera(short, dead_windows=((0.0, math.inf),))
    res = sim.run(sc, VMPCController(prediction=prediction, params=params), seed=0)
    m, log = res.metrics, res.log
    assert m["failure_reason"] == "failsafe: no usable frame within 3 s of the start", m["failure_reason"]
    assert np.all(np.isfinite(log.cmd_v[:-1]))            # the velocity hold on every tick
    # The velocity hold's PI takes up the 5 % thrust-map error in a few seconds: a sink of about
    # 0.2 m that stops (the open-loop m g of before kept sinking, onto the pipe in 2.6 s).
    assert log.p[0, 2] - log.p[:, 2].min() < 0.4
    assert abs(log.v[-1, 2]) < 0.05
    assert [tr.target for tr in log.transitions] == [ABORT]


def test_eskf_vmpc_holds_on_every_tick_while_the_solver_is_dead(short):
    """Issue item 2: ESKF-VMPC's safe hover went out only on ticks with a fresh frame and the vehicle
    crashed below the pipe top; now the hold is latched and the run ends in a named failure."""
    ctrl = VMPCController(prediction=False, params=VMPCParams(failsafe=FailsafeParams(give_up_s=3.0)))
    rng = np.random.default_rng(0)
    ctrl.solver_wrapper = lambda ocp: FaultySolver(ocp, "raise", first_call=60, n_calls=10**6, rng=rng)
    res = sim.run(short, ctrl, seed=0)
    m, log = res.metrics, res.log
    assert m["failure_reason"].startswith("failsafe: held 3 s without recovering (solver failed"), m
    mode = log.diagnostics["failsafe_mode"]
    first_hold = int(np.argmax(mode == HOLD_CODE))
    assert first_hold > 0 and np.all(mode[first_hold:-1] == HOLD_CODE)     # latched to the end
    assert np.all(np.isfinite(log.cmd_v[first_hold:-1]))
    assert m["ctrl_solver_exceptions"] > 0
    assert log.height.min() > 0.5 * short.start_height


def test_garbage_from_the_solver_never_reaches_the_motors(short):
    """Issue item 4 (solver output trusted): a success-flagged input of five times the bounds is refused."""
    ctrl = VMPCController(prediction=True)
    rng = np.random.default_rng(1)
    ctrl.solver_wrapper = lambda ocp: FaultySolver(ocp, "garbage", first_call=100, n_calls=150, rng=rng)
    res = sim.run(short, ctrl, seed=0)
    m, log = res.metrics, res.log
    assert m["ctrl_solver_out_of_bounds"] > 0
    mg = short.vehicle.mass * 9.81
    ctbr = np.isfinite(log.cmd_c) & np.isnan(log.cmd_v[:, 0])
    assert np.all(log.cmd_c[ctbr] <= VMPCParams().c_max_g * mg + 1e-9)
    assert not m["failure_reason"] or not m["failure_reason"].startswith(sim.CRASH), m["failure_reason"]


def test_every_outlier_frame_never_raises_and_the_estimate_stays_finite(short):
    """Issue item 3: with every frame an outlier the ESKF ran to 1e134 and the run raised OverflowError."""
    sc = _camera(short, p_outlier=1.0, outlier_shift_px=300.0)
    for prediction in (True, False):
        res = sim.run(sc, VMPCController(prediction=prediction), seed=0)
        m = res.metrics
        assert m["failure_reason"] is None or not m["failure_reason"].startswith((sim.CRASH, "controller error"))
        th = res.log.diagnostics["chi_hat_theta"]
        assert np.all(np.abs(th[np.isfinite(th)]) < 10.0)


def test_ibvs_holds_instead_of_flying_its_last_command_blind(short):
    """Issue item 5: camera dead 4-9 s; IBVS flew its last velocity for 5 s. Now: at most max_blind_s."""
    sc = _camera(short, dead_windows=((4.0, 9.0),)).replace(t_max=25.0)
    res = sim.run(sc, IBVSController(), seed=0)
    log, m = res.log, res.metrics
    blind = (log.t > 4.0 + 0.5 + 0.1) & (log.t < 9.0)
    assert np.all(log.cmd_v[blind] == 0.0)
    assert m["ctrl_failsafe_holds_blind"] == 1 and m["ctrl_failsafe_resumes"] == 1
    assert m["success"], m["failure_reason"]


@pytest.mark.parametrize("rate", [0.0, 0.25, 0.5, 0.75, 1.0])
def test_every_outlier_rate_ends_in_tracking_a_hold_or_a_named_failure(short, rate):
    """Issue item 2: from 0 to 100 % outliers, never an exception or a crash; the outcome is named."""
    sc = _camera(short, p_outlier=rate, outlier_shift_px=300.0).replace(t_max=6.0)
    res = sim.run(sc, VMPCController(prediction=True), seed=2)
    reason = res.metrics["failure_reason"]
    assert reason in (None, sim.TIMEOUT) or reason.startswith(("failsafe:", sim.LOST, sim.LEFT_PIPE, sim.OFF_PIPE)), \
        reason
    mode = res.log.diagnostics["failsafe_mode"]
    assert np.all(np.isin(mode[np.isfinite(mode)], (0.0, 1.0, 2.0, 3.0)))
