"""The closed-loop runner end to end: a ground-truth controller, determinism, failures, rates."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from flight_helpers import Sideways
from vs_lib import sim, world
from vs_lib.sensing.sensors import CameraSensorParams, StateSensorParams
from vs_lib.sim import scenarios
from vs_lib.vehicle.commands import CtbrCommand, VelocityCommand
from vs_lib.world.pipeline import Pipeline, Segment


@pytest.fixture(scope="module")
def short_sim():
    """The paper's set-up on a short straight-then-curving pipe (keeps the tests fast)."""
    pipe = Pipeline.from_segments([Segment(length=6.0), Segment(length=6.0, turn_deg=20.0, slope_deg=5.0)], D=1.5)
    return scenarios.paper_sim(pipeline=pipe)


def test_ground_truth_controller_completes_the_default_track():
    res = sim.run(scenarios.paper_sim(), "truth", seed=0)
    m = res.metrics
    assert m["success"], m["failure_reason"]
    assert m["inspected_length_m"] > 60.0
    # flying on the true position keeps the pipe near the image centre and upright
    assert m["max_abs_r"] < 0.05 and m["max_abs_theta_err"] < 0.2
    assert m["frames"] == pytest.approx(m["sim_time_s"] * 15, abs=2)
    for key in ("rmse_theta", "rmse_r", "success", "failure_reason", "sim_time_s", "wall_time_s",
                "mpc_solve_ms_median", "mpc_solve_ms_p95"):
        assert key in m


def test_same_seed_gives_a_bit_identical_log(short_sim):
    noisy = short_sim.replace(camera_sensor=CameraSensorParams(sigma2_chi=0.01, p_dropout=0.2, p_outlier=0.1),
                              wind=world.GaussianGust.paper().params)
    a = sim.run(noisy, "truth", seed=11).log
    b = sim.run(noisy, "truth", seed=11).log
    c = sim.run(noisy, "truth", seed=12).log
    for f in dataclasses.fields(a):
        if f.name == "diagnostics":
            continue
        x, y = getattr(a, f.name), getattr(b, f.name)
        assert np.array_equal(x, y, equal_nan=True), f.name
    assert not np.array_equal(a.p, c.p[: len(a.p)] if len(c.p) >= len(a.p) else c.p, equal_nan=True)


def test_rates_of_the_schedule(short_sim):
    sc = short_sim.replace(camera_sensor=CameraSensorParams(rate_hz=10.0))
    log = sim.run(sc, "truth", seed=0).log
    np.testing.assert_allclose(np.diff(log.t), 0.01, atol=1e-9)              # 100 Hz ticks
    np.testing.assert_allclose(np.diff(log.frames_t), 0.1, atol=2e-3)          # 10 Hz frames on the 2 ms grid
    arrivals = np.flatnonzero(log.img_arrived)
    assert arrivals.size == pytest.approx(log.frames_t.size, abs=1)


class _Drop:
    """Cuts the thrust: the vehicle falls onto the pipe."""

    name = "drop"

    def reset(self, scenario):
        pass

    def update(self, t, meas, image):
        return CtbrCommand(c=0.0, omega=np.zeros(3))


def test_a_crash_is_a_reported_failure(short_sim):
    m = sim.run(short_sim, _Drop(), seed=0).metrics
    assert not m["success"]
    assert m["failure_reason"].startswith("crash")
    assert m["sim_time_s"] < 2.0


def test_losing_the_pipe_is_a_reported_failure(short_sim):
    m = sim.run(short_sim.replace(lost_timeout_s=0.5), Sideways(), seed=0).metrics
    assert not m["success"]
    assert m["failure_reason"] in (sim.LOST, sim.LEFT_PIPE)


def test_total_frame_loss_is_the_pipe_lost():
    pipe = Pipeline.straight(12.0, 1.5)
    sc = scenarios.paper_sim(pipeline=pipe, camera_sensor=CameraSensorParams(p_dropout=1.0))
    res = sim.run(sc, "truth", seed=0)
    assert res.metrics["frames_lost"] == res.metrics["frames"]    # every frame lost, the truth controller flies on
    assert res.metrics["success"]


def test_unknown_controller_name():
    with pytest.raises(ValueError, match="ControllerSpec.name must be one of .*got 'nope'"):
        sim.run(scenarios.paper_sim(), "nope")


@pytest.mark.parametrize("change,field", [
    (dict(physics_hz=250.0), "physics_hz must be >= 500"),
    (dict(state_sensor=StateSensorParams(rate_hz=1000.0), physics_hz=500.0), "must be >= the state"),
    (dict(camera_sensor=CameraSensorParams(rate_hz=200.0)), "camera_sensor.rate_hz"),
    (dict(state_sensor=StateSensorParams(rate_hz=70.0)), "integer multiple"),
    (dict(v_hd=-0.5), r"Scenario.v_hd must be a finite number in \(0, inf\) m/s, got -0.5"),
    (dict(start_height=0.5), "Scenario.start_height must be above the pipe top"),
])
def test_scenario_validation(change, field):
    with pytest.raises(ValueError, match=field):
        scenarios.paper_sim(**change)


def test_start_height_gives_the_desired_width():
    sc = scenarios.paper_sim()
    log = sim.run(sc.replace(t_max=0.05), "hover", seed=0).log
    assert log.rho_true[0] == pytest.approx(sc.rho_d, rel=1e-6)


# ---------------------------------------------------------------- a run never loses its log
class _RaisesAt:
    """A controller with a bug: it raises from ``where`` ("reset", "update" or "diagnostics") after ``t_bug`` s."""

    name = "buggy"

    def __init__(self, where: str, t_bug: float = 0.5, result=None):
        self.where, self.t_bug, self.result, self._t = where, t_bug, result, 0.0

    def reset(self, scenario):
        if self.where == "reset":
            raise KeyError("no such gain")

    def update(self, t, meas, image):
        self._t = t
        if self.where == "update" and t > self.t_bug:
            raise RuntimeError("student's bug")
        if self.where == "wrong type" and t > self.t_bug:
            return self.result
        return VelocityCommand(v=np.zeros(3), yaw_rate=0.0)

    def diagnostics(self):
        if self.where == "diagnostics" and self._t > self.t_bug:
            raise ZeroDivisionError("in diagnostics")
        return {"x": 1.0}


@pytest.mark.parametrize("where,reason", [
    ("update", "controller error: RuntimeError: student's bug"),
    ("diagnostics", "controller error: ZeroDivisionError: in diagnostics"),
    ("wrong type", "controller error: TypeError: controller 'buggy' returned str, expected CtbrCommand or "
                   "VelocityCommand"),
])
def test_a_controller_that_raises_ends_the_run_with_its_log(where, reason):
    sc = scenarios.paper_sim(pipeline=Pipeline.straight(10.0, 1.5), t_max=3.0)
    res = sim.run(sc, _RaisesAt(where, result="not a command"), seed=0)
    assert not res.metrics["success"]
    assert res.metrics["failure_reason"] == reason
    # the log runs up to the tick of the bug and is finite before it
    assert res.log.t[-1] == pytest.approx(0.51, abs=1e-9)
    assert len(res.log.t) == 52 and np.isfinite(res.log.p).all()
    assert np.isfinite(res.log.cmd_c[:-1]).all()


def test_a_controller_that_raises_in_reset_gets_a_named_failure_at_t0():
    res = sim.run(scenarios.paper_sim(pipeline=Pipeline.straight(10.0, 1.5)), _RaisesAt("reset"), seed=0)
    assert res.metrics["failure_reason"] == "controller error: KeyError: 'no such gain'"
    assert len(res.log.t) == 1 and res.log.t[0] == 0.0 and np.isfinite(res.log.p[0]).all()


class _NaNAfter:
    """A plant (through the seam) whose state turns NaN after ``t_nan`` s."""

    def __init__(self, vehicle, physics_hz, t_nan=1.0):
        from vs_lib.vehicle import Quadrotor
        self._q = Quadrotor(vehicle, physics_hz=physics_hz)
        self._steps_left = int(round(t_nan * physics_hz))

    def __getattr__(self, name):
        return getattr(self._q, name)

    @property
    def p(self):
        return self._q.p if self._steps_left > 0 else np.full(3, np.nan)

    def step(self, c_cmd, omega_cmd, wind_W=(0.0, 0.0, 0.0)):
        self._steps_left -= 1
        self._q.step(c_cmd, omega_cmd, wind_W)


def test_a_non_finite_plant_state_ends_the_run_with_its_log():
    sc = scenarios.paper_sim(pipeline=Pipeline.straight(10.0, 1.5), t_max=3.0)
    res = sim.run(sc, "ibvs", seed=0, plant=_NaNAfter)
    assert res.metrics["failure_reason"] == "non-finite state"
    assert res.log.t[-1] == pytest.approx(1.0, abs=1e-9)
    assert np.isfinite(res.log.p[:-1]).all() and np.isnan(res.log.p[-1]).all()
