"""The closed-loop runner end to end: a ground-truth controller, determinism, failures, rates."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from vs_lib import sim, world
from vs_lib.sensing.sensors import CameraSensorParams, StateSensorParams
from vs_lib.sim import scenarios
from vs_lib.vehicle.commands import CtbrCommand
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


class _Sideways:
    """Flies sideways off the pipe at 1.5 m/s."""

    name = "sideways"

    def reset(self, scenario):
        from vs_lib.controllers.ground_truth import GroundTruthController
        self._truth = GroundTruthController()
        self._truth.reset(scenario)

    def update(self, t, meas, image):
        cmd = self._truth.update(t, meas, image)
        return dataclasses.replace(cmd, v=cmd.v + np.array([0.0, 1.5, 0.0]))


def test_losing_the_pipe_is_a_reported_failure(short_sim):
    m = sim.run(short_sim.replace(lost_timeout_s=0.5), _Sideways(), seed=0).metrics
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
