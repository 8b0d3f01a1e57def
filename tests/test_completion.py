"""The completion criterion: off the pipe (|lateral| > D/2) for more than 1 s in total fails the run."""

from __future__ import annotations

import numpy as np
import pytest

from vs_lib import sim
from vs_lib.sim import scenarios
from vs_lib.sim.completion import OFF_PIPE, OffPipeClock, off_pipe_outcome
from vs_lib.vehicle.commands import VelocityCommand
from vs_lib.world.pipeline import Pipeline

DT = 0.01
HALF = 0.75            # D/2 of the simulation pipe


def _lateral(n_off, n=500, start=100, value=0.9):
    lat = np.full(n, 0.2)
    lat[start:start + n_off] = value
    return lat


def test_0_9_s_off_the_pipe_passes_and_1_1_s_fails():
    ok = off_pipe_outcome(_lateral(90), HALF, DT)
    assert not ok.failed and ok.fail_index is None
    assert ok.time_off_pipe_s == pytest.approx(0.9) and ok.max_lateral_m == pytest.approx(0.9)
    bad = off_pipe_outcome(_lateral(110), HALF, DT)
    assert bad.failed and bad.fail_index == 100 + 100        # the 101st off tick takes it past 1 s
    assert bad.time_off_pipe_s == pytest.approx(1.01)
    # exactly 1 s is still allowed; both sides of the pipe count
    assert not off_pipe_outcome(_lateral(100), HALF, DT).failed
    assert off_pipe_outcome(_lateral(110, value=-0.8), HALF, DT).failed


def test_the_time_off_the_pipe_adds_up_over_episodes():
    lat = np.zeros(1000)
    lat[100:160] = 0.8          # 0.6 s
    lat[500:550] = -0.8         # 0.5 s more: 1.1 s in total
    out = off_pipe_outcome(lat, HALF, DT)
    assert out.failed and out.fail_index == 500 + 40
    assert not off_pipe_outcome(lat[:520], HALF, DT).failed
    # at the radius itself the vehicle is still above the pipe
    assert off_pipe_outcome(np.full(300, HALF), HALF, DT).time_off_pipe_s == 0.0


def test_the_clock_validates_its_inputs():
    with pytest.raises(ValueError, match=r"OffPipeClock.half_width_m must be a finite number in \(0, inf\) m, got -1"):
        OffPipeClock(-1, 1.0, DT)
    with pytest.raises(ValueError, match=r"OffPipeClock.limit_s must be a finite number in \(0, inf\) s, got 0.0"):
        OffPipeClock(HALF, 0.0, DT)
    with pytest.raises(ValueError, match="lateral_m must be a finite 1-D array"):
        off_pipe_outcome([0.1, float("nan")], HALF, DT)
    with pytest.raises(ValueError, match=r"Scenario.max_off_pipe_s must be a finite number in \(0, inf\) s, got 0.0"):
        scenarios.paper_sim(max_off_pipe_s=0.0)


class _Hold:
    """Holds position where it is (the autopilot's velocity hold)."""

    name = "hold"

    def reset(self, scenario):
        pass

    def update(self, t, meas, image):
        return VelocityCommand(v=np.zeros(3), yaw_rate=0.0)


def test_a_vehicle_beside_the_pipe_fails_off_the_pipe():
    """Started 1.0 m beside the axis (D/2 = 0.75 m) and holding there: the run stops after 1 s, 'off the pipe'."""
    sc = scenarios.paper_sim(pipeline=Pipeline.straight(10.0, 1.5), start_lateral=1.0, t_max=5.0)
    res = sim.run(sc, _Hold(), seed=0)
    m = res.metrics
    assert not m["success"] and m["failure_reason"] == OFF_PIPE
    assert m["sim_time_s"] == pytest.approx(1.0, abs=0.02)
    assert m["time_off_pipe_s"] == pytest.approx(1.01, abs=1e-9) and m["max_lateral_m"] == pytest.approx(1.0, abs=0.02)
    # the log's own lateral history gives the same verdict
    out = off_pipe_outcome(res.log.lateral, 0.75, 0.01)
    assert out.failed and out.fail_index == res.log.t.size - 1
    # a longer allowance lets the same flight go on until another criterion stops it
    m2 = sim.run(sc.replace(max_off_pipe_s=10.0), _Hold(), seed=0).metrics
    assert m2["failure_reason"] != OFF_PIPE and m2["time_off_pipe_s"] > 1.5


def test_a_vehicle_that_returns_to_the_pipe_completes():
    """The ground-truth controller starts 0.9 m beside the axis, steers back within a second and completes."""
    sc = scenarios.paper_sim(pipeline=Pipeline.straight(6.0, 1.5), start_lateral=0.9)
    m = sim.run(sc, "truth", seed=0).metrics
    assert m["success"], m["failure_reason"]
    assert 0.0 < m["time_off_pipe_s"] < 1.0 and m["max_lateral_m"] == pytest.approx(0.9, abs=0.01)
