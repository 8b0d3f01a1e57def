"""The closed-loop runner: plant, wind, sensors and a controller on a multi-rate schedule.

``run(scenario, controller, seed)`` flies one mission and returns a
:class:`Result` with a :class:`Log` of arrays and a ``metrics`` dict.

Schedule (all rates from the scenario):

* physics at ``scenario.physics_hz`` (>= 500 Hz): wind and the plant's rate
  loop, motors and rigid body (:class:`vs_lib.quadrotor.Quadrotor`);
* camera captures at ``camera_sensor.rate_hz`` on the physics grid (a frame
  shows the pipe as it is at that physics step), delivered after the latency.
  With ``scenario.vision_mode == "silhouette"`` the detection is the exact
  silhouette on the feature rows (:func:`vs_lib.vision.observe_pipeline`);
  with ``"image"`` the camera image is rendered (:func:`vs_lib.render.render`)
  and the detector reads it (:func:`vs_lib.detector.detect`); an unreliable
  detection delivers nothing (its event is "not visible"). The camera
  sensor's own noise, dropouts and outliers apply on top in both modes;
* state measurements and the controller at ``state_sensor.rate_hz`` (the
  "tick"). The controller gets the newest frame that has arrived since the
  previous tick, or ``None``; its command is held over the physics steps of
  the tick;
* a velocity command goes through the PX4-like velocity autopilot on the
  physics grid at about ``autopilot.rate_hz``, on the true state (it stands
  for PX4's loop on its own onboard estimate).

A controller is any object with ``reset(scenario)`` and
``update(t, state_meas, image_meas_or_None) -> CtbrCommand | VelocityCommand``;
it may also offer ``diagnostics() -> dict[str, float]`` (logged every tick,
e.g. ``solve_ms``, estimates) and ``events() -> dict[str, int]`` (counters).
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from vs_lib.commands import CtbrCommand, VelocityCommand
from vs_lib.completion import OFF_PIPE, OffPipeClock, off_pipe_outcome
from vs_lib.quadrotor import Quadrotor, VelocityAutopilot
from vs_lib.sensors import (EVENT_LOST, EVENT_NAMES, EVENT_OUTLIER, EVENT_PARTIAL, CameraSensor,
                            StateSensor)
from vs_lib.vision import FULL, NONE, PARTIAL, observe_pipeline

_STATUS_CODE = {FULL: 0, PARTIAL: 1, NONE: 2}

#: Failure reasons reported in ``metrics["failure_reason"]`` (and :data:`vs_lib.completion.OFF_PIPE`:
#: more than ``scenario.max_off_pipe_s`` in total with ``|lateral| > D/2``).
CRASH, LOST, LEFT_PIPE, TIMEOUT, BAD_COMMAND = ("crash", "pipe lost", "left the pipe", "time out",
                                                "non-finite command")
FAILURE_REASONS = (CRASH, LOST, LEFT_PIPE, OFF_PIPE, TIMEOUT, BAD_COMMAND)


@dataclasses.dataclass
class Log:
    """Arrays of one mission, one row per tick (state-sensor rate).

    Attributes
    ----------
    t : ndarray (K,)
        Time, s.
    p, v, psi, omega : ndarray (K, 3)
        True position (m), velocity in W (m/s), Euler angles (rad), body rates (rad/s).
    chi_true : ndarray (K, 2)
        Ground-truth features ``(theta, r)`` from the exact silhouette (NaN when not fully visible).
    rho_true, rho_f_true : ndarray (K,)
        Ground-truth widths on the centre and front rows, px.
    view_status : ndarray (K,) int
        0 full, 1 partial, 2 none.
    s : ndarray (K,)
        Arc length of the nearest centreline point, m.
    lateral, height : ndarray (K,)
        Horizontal distance from the axis (m, signed: + left of the pipe's
        direction) and height above the axis, m.
    wind : ndarray (K, 3)
        Wind velocity at the vehicle, m/s.
    cmd_c, cmd_omega : ndarray (K,), (K, 3)
        Thrust (N) and body rates (rad/s) sent to the plant (after the autopilot).
    cmd_v, cmd_yaw_rate : ndarray (K, 3), (K,)
        Velocity command (NaN for CTBR controllers).
    img_arrived : ndarray (K,) bool
        A frame was delivered at this tick.
    img_chi : ndarray (K, 2)
        Its measured features (NaN otherwise).
    img_reliable : ndarray (K,) bool
    frames_t, frames_event : ndarray (F,)
        Capture times and ``EVENT_*`` of every camera frame.
    diagnostics : dict[str, ndarray (K,)]
        What the controller reported each tick.
    """

    t: np.ndarray
    p: np.ndarray
    v: np.ndarray
    psi: np.ndarray
    omega: np.ndarray
    chi_true: np.ndarray
    rho_true: np.ndarray
    rho_f_true: np.ndarray
    view_status: np.ndarray
    s: np.ndarray
    lateral: np.ndarray
    height: np.ndarray
    wind: np.ndarray
    cmd_c: np.ndarray
    cmd_omega: np.ndarray
    cmd_v: np.ndarray
    cmd_yaw_rate: np.ndarray
    img_arrived: np.ndarray
    img_chi: np.ndarray
    img_reliable: np.ndarray
    frames_t: np.ndarray
    frames_event: np.ndarray
    diagnostics: dict

    @classmethod
    def allocate(cls, n: int) -> "Log":
        nan = lambda *shape: np.full((n,) + shape, np.nan)  # noqa: E731
        return cls(t=nan(), p=nan(3), v=nan(3), psi=nan(3), omega=nan(3), chi_true=nan(2), rho_true=nan(),
                   rho_f_true=nan(), view_status=np.full(n, 2, dtype=np.int8), s=nan(), lateral=nan(),
                   height=nan(), wind=nan(3), cmd_c=nan(), cmd_omega=nan(3), cmd_v=nan(3), cmd_yaw_rate=nan(),
                   img_arrived=np.zeros(n, bool), img_chi=nan(2), img_reliable=np.zeros(n, bool),
                   frames_t=np.zeros(0), frames_event=np.zeros(0, dtype=np.int8), diagnostics={})

    def detected_chi_at(self, k: int):
        """The measured chi (2,) of the newest frame delivered at or before tick ``k``, or None."""
        upto = self.img_arrived[:k + 1] & np.isfinite(self.img_chi[:k + 1]).all(axis=1)
        idx = np.flatnonzero(upto)
        return self.img_chi[idx[-1]].copy() if idx.size else None

    def estimated_chi_at(self, k: int):
        """The controller's estimate of chi (2,) at tick ``k`` (diagnostics ``chi_hat_*``), or None."""
        th, r = self.diagnostics.get("chi_hat_theta"), self.diagnostics.get("chi_hat_r")
        if th is None or r is None or not (np.isfinite(th[k]) and np.isfinite(r[k])):
            return None
        return np.array([th[k], r[k]])

    def truncate(self, k: int) -> "Log":
        """The first ``k`` ticks (arrays are copied)."""
        out = {}
        for f in dataclasses.fields(self):
            val = getattr(self, f.name)
            if f.name == "diagnostics":
                out[f.name] = {key: arr[:k].copy() for key, arr in val.items()}
            elif f.name.startswith("frames_"):
                out[f.name] = val
            else:
                out[f.name] = val[:k].copy()
        return Log(**out)


@dataclasses.dataclass
class Result:
    """One mission: the scenario's name, the controller's name, the seed, the log and the metrics."""

    scenario: str
    controller: str
    seed: int
    log: Log
    metrics: dict


def _resolve_controller(controller):
    if isinstance(controller, str):
        from vs_lib import controllers
        return controllers.make(controller)
    for attr in ("reset", "update"):
        if not callable(getattr(controller, attr, None)):
            raise ValueError(f"controller must be a name or an object with reset(scenario) and "
                             f"update(t, state_meas, image_meas); {type(controller).__name__} has no {attr}()")
    return controller


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def initial_pose(scenario):
    """Start position (3,) and attitude ``psi`` (3,) of a scenario: above the pipe at ``start_s``."""
    pipe = scenario.pipeline
    s0 = scenario.start_s
    q = pipe.point_at(s0)
    heading = pipe.heading_at(s0)
    left = np.array([-math.sin(heading), math.cos(heading), 0.0])
    p = q + np.array([0.0, 0.0, scenario.start_height]) + scenario.start_lateral * left
    psi = np.array([0.0, 0.0, _wrap(heading + scenario.start_yaw_offset)])
    return p, psi


def run(scenario, controller, seed: int = 0, progress=None) -> Result:
    """Fly one mission; see the module docstring for the schedule.

    Parameters
    ----------
    scenario : vs_lib.scenarios.Scenario
    controller : str or controller object
        A name known to :func:`vs_lib.controllers.make` or an object with
        ``reset`` and ``update``.
    seed : int
        Seeds every random draw of the mission (wind, sensor noise, frame losses).
    progress : callable, optional
        ``progress(t, t_max)`` is called about once per simulated second (and
        at the end), e.g. to move a progress bar; it must not raise.

    Returns
    -------
    Result
    """
    if progress is not None and not callable(progress):
        raise ValueError(f"progress must be None or a callable progress(t, t_max), got {type(progress).__name__}")
    ctrl = _resolve_controller(controller)
    ctrl_name = controller if isinstance(controller, str) else getattr(ctrl, "name", type(ctrl).__name__)
    seq = np.random.SeedSequence(int(seed))
    # children 0-3 as before image mode existed (same streams), 4-5 for the renderer and the detector
    rng_wind, rng_state, rng_cam, rng_ctrl, rng_render, rng_detect = (np.random.default_rng(s)
                                                                       for s in seq.spawn(6))

    sc = scenario
    pipe = sc.pipeline
    wind = sc.wind.build()
    wind.reset(rng_wind)
    quad = Quadrotor(sc.vehicle, physics_hz=sc.physics_hz)
    p0, psi0 = initial_pose(sc)
    quad.reset(p=p0, v=np.zeros(3), psi=psi0, omega=np.zeros(3))
    autopilot = VelocityAutopilot(sc.vehicle, sc.autopilot)
    autopilot.reset()
    state_params, camera_params = sc.sensor_params()      # the sensors with the added noise
    state_sensor = StateSensor(state_params)
    state_sensor.reset(rng_state)
    cam_sensor = CameraSensor(camera_params, sc.camera, pipe.D)
    cam_sensor.reset(rng_cam)
    if hasattr(ctrl, "seed"):
        ctrl.seed(rng_ctrl)
    ctrl.reset(sc)

    a_all, b_all = pipe.pieces()
    s_pieces = np.concatenate([[0.0], np.cumsum(np.linalg.norm(b_all - a_all, axis=1))])[:-1]
    # Pieces that can be in view: the footprint of an 86 deg camera at the flying height
    # reaches about 1.2 h along the pipe; 1.5 h + 1 m either way leaves a margin for tilt.
    window_back = window_ahead = 1.0 + 1.5 * sc.start_height

    def view_at(p, R, s):
        lo = np.searchsorted(s_pieces, s - window_back)
        hi = np.searchsorted(s_pieces, s + window_ahead)
        lo, hi = max(0, lo - 1), max(hi, lo + 1)
        return observe_pipeline(sc.camera, p, R, a_all[lo:hi], b_all[lo:hi], pipe.D, sc.rows)

    if sc.vision_mode == "image":
        from vs_lib.detector import DetectorParams, detect
        from vs_lib.render import RenderParams, render
        render_params = sc.render if sc.render is not None else RenderParams.clean()
        detector_params = sc.detector if sc.detector is not None else DetectorParams()

    def camera_view(t_cap, p, R, s, exact=None):
        """What the camera's detection sees: the exact silhouette, or the detector on a rendered image."""
        if sc.vision_mode != "image":
            return exact if exact is not None else view_at(p, R, s)
        img = render(sc.camera, p, R, pipe, min(max(s, 0.0), pipe.length), render_params, rng_render, t_cap)
        return detect(img, sc.camera, sc.rows, pipe.D, detector_params, rng_detect).view

    dt_tick = 1.0 / sc.state_sensor.rate_hz
    n_sub = int(round(sc.physics_hz * dt_tick))
    dt_phys = 1.0 / sc.physics_hz
    # The velocity autopilot runs on the physics grid at (about) its own rate, on the
    # true state: it stands for PX4's loop on its onboard estimate.
    n_ap = max(1, int(round(sc.physics_hz / sc.autopilot.rate_hz)))
    n_ticks = int(math.ceil(sc.t_max / dt_tick)) + 1
    log = Log.allocate(n_ticks)
    frames_t, frames_ev = [], []
    cam_period = 1.0 / sc.camera_sensor.rate_hz
    next_capture = 0.0
    s_hint = sc.start_s
    s_goal = pipe.length - sc.end_margin
    lost_since = None
    off_pipe = OffPipeClock(0.5 * pipe.D, sc.max_off_pipe_s, dt_tick)
    failure = None
    success = False
    diag_keys = None
    c_cmd, w_cmd = sc.vehicle.mass * 9.81, np.zeros(3)   # until the first autopilot call
    wall0 = time.perf_counter()
    t = 0.0
    k = 0
    phys_step = 0
    ticks_per_report = max(1, int(round(sc.state_sensor.rate_hz)))
    for k in range(n_ticks):
        t = phys_step * dt_phys
        if progress is not None and k % ticks_per_report == 0:
            progress(t, sc.t_max)
        p, v, R, omega, psi = quad.p, quad.v, quad.R, quad.omega, quad.psi
        s, q_axis, tangent, _dist = pipe.nearest(p, s_hint)
        s_hint = s
        view = view_at(p, R, s)
        # ---- log the truth
        log.t[k] = t
        log.p[k], log.v[k], log.psi[k], log.omega[k] = p, v, psi, omega
        log.view_status[k] = _STATUS_CODE[view.status]
        if view.status == FULL:
            log.chi_true[k] = view.chi
            log.rho_true[k], log.rho_f_true[k] = view.rho, view.rho_f
        log.s[k] = s
        rel = p - q_axis
        th = math.atan2(tangent[1], tangent[0])
        log.lateral[k] = -math.sin(th) * rel[0] + math.cos(th) * rel[1]
        log.height[k] = rel[2]
        # ---- end of mission?
        reason = pipe.collision(p)
        if reason is not None:
            failure = f"{CRASH} ({reason})"
            break
        if abs(log.lateral[k]) > sc.max_lateral_m:
            failure = LEFT_PIPE
            break
        if off_pipe.tick(log.lateral[k]):
            failure = OFF_PIPE
            break
        if view.status == FULL:
            lost_since = None
        elif lost_since is None:
            lost_since = t
        elif t - lost_since > sc.lost_timeout_s:
            failure = LOST
            break
        if s >= s_goal:
            success = True
            break
        if k == n_ticks - 1:
            failure = TIMEOUT
            break
        # ---- sensing and control
        meas = state_sensor.measure(t, p, v, psi, omega)
        if t >= next_capture - 1e-9:       # a frame captured on the tick itself can arrive at once
            frames_t.append(t)
            frames_ev.append(cam_sensor.capture(t, camera_view(t, p, R, s, view)))
            next_capture += cam_period
        img = cam_sensor.deliver(t)
        if img is not None:
            log.img_arrived[k] = True
            log.img_chi[k] = img.chi
            log.img_reliable[k] = img.reliable
        cmd = ctrl.update(t, meas, img)
        if isinstance(cmd, VelocityCommand):
            if not cmd.is_finite():
                failure = BAD_COMMAND
                break
            log.cmd_v[k], log.cmd_yaw_rate[k] = cmd.v, cmd.yaw_rate
        elif isinstance(cmd, CtbrCommand):
            if not cmd.is_finite():
                failure = BAD_COMMAND
                break
            c_cmd, w_cmd = cmd.c, cmd.omega
        else:
            raise TypeError(f"controller {ctrl_name!r} returned {type(cmd).__name__}, "
                            "expected CtbrCommand or VelocityCommand")
        if hasattr(ctrl, "diagnostics"):
            dg = ctrl.diagnostics()
            if diag_keys is None:
                diag_keys = list(dg)
                log.diagnostics = {key: np.full(n_ticks, np.nan) for key in diag_keys}
            for key in diag_keys:
                log.diagnostics[key][k] = dg.get(key, np.nan)
        # ---- physics until the next tick
        vel_cmd = cmd if isinstance(cmd, VelocityCommand) else None
        for i_sub in range(n_sub):
            tp = phys_step * dt_phys
            if vel_cmd is not None and phys_step % n_ap == 0:
                qp, qv, qR, qw = quad.state_floats()
                c_cmd, w_cmd = autopilot.command(vel_cmd.v, vel_cmd.yaw_rate, p=qp, v=qv, R=np.array(qR),
                                                 omega=qw, dt=n_ap * dt_phys)
            if i_sub > 0 and tp >= next_capture - 1e-9:
                pp, RR = quad.p, quad.R
                ev = cam_sensor.capture(tp, camera_view(tp, pp, RR, s))
                frames_t.append(tp)
                frames_ev.append(ev)
                next_capture += cam_period
            w = wind.velocity(tp, quad.p)
            log.wind[k] = w
            quad.step(c_cmd, w_cmd, w)
            phys_step += 1
        log.cmd_c[k], log.cmd_omega[k] = c_cmd, w_cmd
    wall = time.perf_counter() - wall0
    if progress is not None:
        progress(sc.t_max, sc.t_max)
    n = k + 1
    log = log.truncate(n)
    log.frames_t = np.array(frames_t)
    log.frames_event = np.array(frames_ev, dtype=np.int8)
    metrics = compute_metrics(log, sc, success, failure, wall)
    if hasattr(ctrl, "events"):
        metrics.update({f"ctrl_{key}": val for key, val in ctrl.events().items()})
    return Result(scenario=sc.name, controller=ctrl_name, seed=int(seed), log=log, metrics=metrics)


def compute_metrics(log: Log, scenario, success: bool, failure, wall_time_s: float) -> dict:
    """The mission's metrics.

    RMSEs are over the ticks from ``scenario.metrics_start_s`` on where the
    pipe is fully visible, of ``theta - pi/2`` (rad) and ``r`` (normalized),
    against the ground-truth features. ``time_off_pipe_s`` (s) and
    ``max_lateral_m`` (m) are over the whole run, by the criterion of
    :mod:`vs_lib.completion`; ``max_abs_r`` is over the ticks with a full view.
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
