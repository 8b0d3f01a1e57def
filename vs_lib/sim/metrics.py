"""The metrics of one mission, from its log."""

from __future__ import annotations

import math

import numpy as np

from vs_lib.sensing.sensors import EVENT_LOST, EVENT_NAMES, EVENT_OUTLIER, EVENT_PARTIAL
from vs_lib.sim.completion import off_pipe_outcome
from vs_lib.sim.log import TIMEOUT, Log


def compute_metrics(log: Log, scenario, success: bool, failure, wall_time_s: float) -> dict:
    """The mission's metrics.

    RMSEs are over the ticks from ``scenario.metrics_start_s`` on where the
    pipe is fully visible, of ``theta - pi/2`` (rad) and ``r`` (normalized),
    against the ground-truth features. ``time_off_pipe_s`` (s) and
    ``max_lateral_m`` (m) are over the whole run, by the criterion of
    :mod:`vs_lib.sim.completion`; ``max_abs_r`` is over the ticks with a full view.
    """
    off = off_pipe_outcome(log.lateral[np.isfinite(log.lateral)], 0.5 * scenario.pipeline.D,
                           1.0 / scenario.state_sensor.rate_hz, scenario.max_off_pipe_s)
    ok = (log.view_status == 0) & (log.t >= scenario.metrics_start_s)
    th = log.chi_true[ok, 0] - math.pi / 2
    r = log.chi_true[ok, 1]
    rmse = lambda a: float(np.sqrt(np.mean(a**2))) if a.size else math.nan  # noqa: E731
    sim_time = float(log.t[-1]) if log.t.size else 0.0
    solve = log.diagnostics.get("solve_ms")
    solve = solve[np.isfinite(solve)] if solve is not None else np.zeros(0)
    ev = log.frames_event
    return {
        "rmse_theta": rmse(th),
        "rmse_r": rmse(r),
        "success": bool(success),
        "failure_reason": None if success else (failure or TIMEOUT),
        "inspected_length_m": float(log.s[-1] - log.s[0]) if log.s.size else 0.0,
        "sim_time_s": sim_time,
        "wall_time_s": float(wall_time_s),
        "realtime_factor": sim_time / wall_time_s if wall_time_s > 0 else math.inf,
        "mpc_solve_ms_median": float(np.median(solve)) if solve.size else math.nan,
        "mpc_solve_ms_p95": float(np.percentile(solve, 95)) if solve.size else math.nan,
        "max_abs_r": float(np.max(np.abs(r))) if r.size else math.nan,
        "max_abs_theta_err": float(np.max(np.abs(th))) if th.size else math.nan,
        "time_off_pipe_s": off.time_off_pipe_s,
        "max_lateral_m": off.max_lateral_m,
        "frames": int(ev.size),
        "frames_lost": int(np.sum(ev == EVENT_LOST)),
        "frames_outlier": int(np.sum(ev == EVENT_OUTLIER)),
        "frames_partial": int(np.sum(ev == EVENT_PARTIAL)),
        "frames_event_names": list(EVENT_NAMES),
    }
