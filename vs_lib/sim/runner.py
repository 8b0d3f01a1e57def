"""The closed-loop runner: plant, wind, sensors and a controller on a multi-rate schedule.

``run(scenario, controller, seed)`` flies one mission and returns a
:class:`Result` with a :class:`Log` of arrays and a ``metrics`` dict.

Schedule (all rates from the scenario):

* physics at ``scenario.physics_hz`` (>= 500 Hz): wind and the plant's rate
  loop, motors and rigid body (:class:`vs_lib.vehicle.plant.Quadrotor`);
* camera captures at ``camera_sensor.rate_hz`` on the physics grid (a frame
  shows the pipe as it is at that physics step), delivered after the latency.
  With ``scenario.vision_mode == "silhouette"`` the detection is the exact
  silhouette on the feature rows (:func:`vs_lib.sensing.silhouette.observe_pipeline`);
  with ``"image"`` the camera image is rendered (:func:`vs_lib.sensing.renderer.render`)
  and the detector reads it (:func:`vs_lib.sensing.detector.detect`); an unreliable
  detection delivers nothing (its event is "not visible"). The camera
  sensor's own noise, dropouts and outliers apply on top in both modes;
* state measurements and the controller at ``state_sensor.rate_hz`` (the
  "tick"). The controller gets the newest frame that has arrived since the
  previous tick, or ``None``; its command is held over the physics steps of
  the tick;
* the ground truth of the log (``chi_true``, ``rho_true``, ``rho_f_true``,
  ``view_status``: the exact silhouette at every tick) is computed after the
  flight, for all ticks at once (:func:`vs_lib.sensing.silhouette_batch.observe_pipeline_batch`),
  from the logged positions, the attitudes and the arc lengths. During the
  flight the exact view is computed only at the camera's captures, and the
  "pipe lost" clock (``scenario.lost_timeout_s``) runs on the status of
  those captures: it starts at the first capture without a full view and
  stops at the next one with a full view, so a lost pipe is noticed up to
  one frame period (plus one physics step) later than a per-tick check would;
* a velocity command goes through the PX4-like velocity autopilot on the
  physics grid at about ``autopilot.rate_hz``, on the true state (it stands
  for PX4's loop on its own onboard estimate).

A controller is any object with ``reset(scenario)`` and
``update(t, state_meas, image_meas_or_None) -> CtbrCommand | VelocityCommand``;
it may also offer ``diagnostics() -> dict[str, float]`` (logged every tick,
e.g. ``solve_ms``, estimates) and ``events() -> dict[str, int]`` (counters).
"""

from __future__ import annotations

import functools
import math
import time

import numpy as np

from vs_lib import validation as check
from vs_lib.controllers.failsafe import ABORT, Failsafe
from vs_lib.controllers.protocol import check_controller
from vs_lib.controllers.registry import ControllerSpec, make_controller
from vs_lib.sensing.sensors import CameraSensor, StateSensor
from vs_lib.sensing.silhouette import FULL, observe_pipeline
from vs_lib.sensing.silhouette_batch import observe_pipeline_batch
from vs_lib.sim.completion import OFF_PIPE, OffPipeClock
from vs_lib.sim.log import (
    _STATUS_CODE,
    BAD_COMMAND,
    CONTROLLER_ERROR,
    CRASH,
    FAILSAFE,
    LEFT_PIPE,
    LOST,
    NON_FINITE_STATE,
    TIMEOUT,
    Log,
    Result,
)
from vs_lib.sim.metrics import compute_metrics
from vs_lib.vehicle.autopilot import VelocityAutopilot
from vs_lib.vehicle.commands import CtbrCommand, VelocityCommand
from vs_lib.vehicle.plant import Quadrotor, step_velocity
from vs_lib.vehicle.protocol import PlantFactory


def _resolve_controller(controller):
    if isinstance(controller, (str, ControllerSpec)):
        return make_controller(controller)
    check_controller(controller)
    return controller


def _resolve_plant(plant, scenario):
    if plant is None:
        return Quadrotor(scenario.vehicle, physics_hz=scenario.physics_hz)
    if not callable(plant):
        raise ValueError(f"plant must be None or a factory plant(vehicle, physics_hz) -> Plant, "
                         f"got {type(plant).__name__}")
    built = plant(scenario.vehicle, scenario.physics_hz)
    missing = [a for a in ("reset", "step", "state_floats", "p", "v", "R", "psi", "omega") if not hasattr(built, a)]
    if missing:
        raise ValueError(f"plant factory returned a {type(built).__name__} without {', '.join(missing)} "
                         f"(see vs_lib.vehicle.Plant)")
    return built


def _controller_error(exc: Exception) -> str:
    """The failure reason of a controller that raised: ``"controller error: <type>: <message>"``."""
    return f"{CONTROLLER_ERROR}: {type(exc).__name__}: {exc}"


def _all_finite(*vectors) -> bool:
    """True when every entry of the float sequences is finite (``math.isfinite`` on each).

    The plant's state as plain floats (:meth:`~vs_lib.vehicle.Plant.state_floats`: three 3-tuples and
    the rows of ``R``): the same answer as ``np.isfinite(a).all()`` on the arrays, without building them.
    """
    isfinite = math.isfinite
    for vec in vectors:
        for x in vec:
            if not isfinite(x):
                return False
    return True


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def view_half_width(scenario) -> float:
    """Half-length (m) of the stretch of pipe, either way along it, whose pieces can be in view.

    The footprint of an 86 deg camera at the flying height ``h`` reaches about
    ``1.2 h`` along the pipe; ``1.5 h + 1`` m either way leaves a margin for tilt.
    """
    return 1.0 + 1.5 * scenario.start_height


def piece_starts(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Arc length (m) at the start of each axis piece ``a[i] -> b[i]`` (P,), from 0 (the chord lengths' sums)."""
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(b - a, axis=1))])[:-1]


def pieces_in_view(s_pieces: np.ndarray, s, half_width: float):
    """Index range ``[lo, hi)`` of the axis pieces that can be in view from arc length ``s``.

    Parameters
    ----------
    s_pieces : ndarray (P,)
        Arc length at the start of each piece, m (:func:`piece_starts`).
    s : float or ndarray (n,)
        Arc length(s) of the vehicle's nearest axis point, m.
    half_width : float
        How far along the pipe either way the pieces can be seen, m (:func:`view_half_width`).

    Returns
    -------
    lo, hi : int or ndarray (n,) of int
        The pieces ``lo <= i < hi``: those starting within ``half_width`` of ``s``
        and the one before; at least one piece, ``0 <= lo < hi <= P``.
    """
    lo = np.searchsorted(s_pieces, s - half_width)
    hi = np.searchsorted(s_pieces, s + half_width)
    return np.maximum(0, lo - 1), np.minimum(np.maximum(hi, lo + 1), s_pieces.shape[0])


def _fill_ground_truth(log: Log, R_ticks: np.ndarray, n_viewed: int, scenario, a_all: np.ndarray,
                       b_all: np.ndarray) -> None:
    """Write ``chi_true``, ``rho_true``, ``rho_f_true`` and ``view_status`` of ticks ``0 .. n_viewed - 1``.

    One vectorised pass of :func:`~vs_lib.sensing.silhouette_batch.observe_pipeline_batch` over the
    logged poses, each tick with the pieces that were in view from its arc length ``log.s``:
    the values that calling :func:`~vs_lib.sensing.silhouette.observe_pipeline` at every tick
    gives (status codes exactly, floats to rounding). Ticks from ``n_viewed`` on (a run that
    stopped on a non-finite state or a controller that failed in ``reset``) keep the
    allocated "none" status and NaN.

    Parameters
    ----------
    log : Log
        The mission's log, truncated to its ticks; filled in place.
    R_ticks : ndarray (K_alloc, 3, 3)
        Body attitude ``R_WB`` at each tick (at least ``n_viewed`` rows).
    n_viewed : int
        Number of leading ticks with a finite state and an arc length ``log.s``.
    scenario : Scenario
    a_all, b_all : ndarray (P, 3)
        All the pipe's axis pieces (``scenario.pipeline.pieces()``), m.
    """
    if n_viewed == 0:
        return
    ticks = slice(0, n_viewed)
    lo, hi = pieces_in_view(piece_starts(a_all, b_all), log.s[ticks], view_half_width(scenario))
    truth = observe_pipeline_batch(scenario.camera, log.p[ticks], R_ticks[ticks], a_all, b_all,
                                   scenario.pipeline.D, scenario.rows, piece_lo=lo, piece_hi=hi)
    status_code = np.empty(n_viewed, dtype=log.view_status.dtype)
    for name, code in _STATUS_CODE.items():
        status_code[truth.status == name] = code
    log.view_status[ticks] = status_code
    log.chi_true[ticks] = truth.chi               # NaN unless the view is full, as the per-tick views
    log.rho_true[ticks] = truth.rho
    log.rho_f_true[ticks] = truth.rho_f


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


def run(scenario, controller, seed: int = 0, progress=None, plant: PlantFactory | None = None) -> Result:
    """Fly one mission; see the module docstring for the schedule.

    Parameters
    ----------
    scenario : vs_lib.sim.scenarios.Scenario
    controller : str, ControllerSpec or Controller
        A name or a :class:`~vs_lib.controllers.ControllerSpec` (built by
        :func:`vs_lib.controllers.make_controller`), or any object with
        ``reset`` and ``update`` (:class:`vs_lib.controllers.Controller`).
    seed : int
        Seeds every random draw of the mission (wind, sensor noise, frame losses).
    progress : callable, optional
        ``progress(t, t_max)`` is called about once per simulated second (and
        at the end), e.g. to move a progress bar; it must not raise.
    plant : PlantFactory, optional
        ``plant(scenario.vehicle, scenario.physics_hz) -> Plant`` builds the
        vehicle's physics (:class:`vs_lib.vehicle.Plant`); default: the numpy
        :class:`vs_lib.vehicle.Quadrotor`. RotorPy's multirotor plugs in here
        (:class:`vs_lib.vehicle.rotorpy_plant.RotorPyPlant`).

    Returns
    -------
    Result
    """
    if progress is not None and not callable(progress):
        raise ValueError(f"progress must be None or a callable progress(t, t_max), got {type(progress).__name__}")
    seed = check.integer("", "seed", seed, low=0)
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
    quad = _resolve_plant(plant, sc)
    p0, psi0 = initial_pose(sc)
    quad.reset(p=p0, v=np.zeros(3), psi=psi0, omega=np.zeros(3))
    autopilot = VelocityAutopilot(sc.vehicle, sc.autopilot)
    autopilot.reset()
    state_params, camera_params = sc.sensor_params()      # the sensors with the added noise
    state_sensor = StateSensor(state_params)
    state_sensor.reset(rng_state)
    cam_sensor = CameraSensor(camera_params, sc.camera, pipe.D)
    cam_sensor.reset(rng_cam)
    setup_failure = None
    try:
        if hasattr(ctrl, "seed"):
            ctrl.seed(rng_ctrl)
        ctrl.reset(sc)
    except Exception as exc:   # a controller's bug ends the run with a named reason, never the caller
        setup_failure = _controller_error(exc)

    a_all, b_all = pipe.pieces()
    s_pieces = piece_starts(a_all, b_all)
    half_width = view_half_width(sc)

    def view_at(p, R, s):
        lo, hi = pieces_in_view(s_pieces, s, half_width)
        return observe_pipeline(sc.camera, p, R, a_all[lo:hi], b_all[lo:hi], pipe.D, sc.rows)

    if sc.vision_mode == "image":
        # lazy: only the image mode renders and detects (scipy, about 0.3 s)
        from vs_lib.sensing.detector import DetectorParams, detect

        # lazy: only the image mode renders and detects (scipy, about 0.3 s)
        from vs_lib.sensing.renderer import RenderParams, render
        render_params = sc.render if sc.render is not None else RenderParams.clean()
        detector_params = sc.detector if sc.detector is not None else DetectorParams()

    def camera_view(t_cap, p, R, s, exact):
        """What the camera's detection sees: the exact silhouette ``exact``, or the detector on a rendered image."""
        if sc.vision_mode != "image":
            return exact
        img = render(sc.camera, p, R, pipe, min(max(s, 0.0), pipe.length), render_params, rng_render, t_cap)
        return detect(img, sc.camera, sc.rows, pipe.D, detector_params, rng_detect).view

    frames_t, frames_ev = [], []
    # The "pipe lost" clock runs on the camera's captures, not on every tick: ``lost_since`` is the
    # time (s) of the first capture without a full exact view since the last full one (None while
    # the latest capture is full), and the ticks fail the mission once it is older than
    # ``lost_timeout_s``. So a lost pipe is noticed up to one frame period (+ one physics step)
    # later than a per-tick check would; the per-tick truth is computed after the flight.
    lost_since = None

    def capture(t_cap, p, R, s) -> None:
        """Capture one frame at ``t_cap`` (s) from the pose ``p``, ``R`` and move the "pipe lost" clock.

        The exact view is computed here in both vision modes: the silhouette mode's frame is
        that view, and its status drives the clock.
        """
        nonlocal lost_since
        exact = view_at(p, R, s)
        frames_t.append(t_cap)
        frames_ev.append(cam_sensor.capture(t_cap, camera_view(t_cap, p, R, s, exact)))
        if exact.status == FULL:
            lost_since = None
        elif lost_since is None:
            lost_since = t_cap

    dt_tick = 1.0 / sc.state_sensor.rate_hz
    n_sub = int(round(sc.physics_hz * dt_tick))
    dt_phys = 1.0 / sc.physics_hz
    # The velocity autopilot runs on the physics grid at (about) its own rate, on the
    # true state: it stands for PX4's loop on its onboard estimate.
    n_ap = max(1, int(round(sc.physics_hz / sc.autopilot.rate_hz)))
    dt_ap = n_ap * dt_phys
    # the autopilot's update and the physics step that follows it: one compiled call for the
    # quadrotor (Quadrotor.step_velocity), state_floats -> command -> step for any other plant
    autopilot_step = quad.step_velocity if isinstance(quad, Quadrotor) else functools.partial(step_velocity, quad)
    n_ticks = int(math.ceil(sc.t_max / dt_tick)) + 1
    log = Log.allocate(n_ticks)
    R_ticks = np.full((n_ticks, 3, 3), np.nan)    # R_WB at each tick, for the ground truth after the flight
    n_viewed = 0                                  # ticks 0 .. n_viewed - 1 get the ground truth
    cam_period = 1.0 / sc.camera_sensor.rate_hz
    next_capture = 0.0
    s_hint = sc.start_s
    s_goal = pipe.length - sc.end_margin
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
        # p as the array the pipeline's queries take, and its floats; v, omega (3-tuples) and R (nested
        # rows) as the plant's floats, the values of quad.v, .omega and .R without building the arrays
        p = quad.p
        p_f = p.tolist()
        _, v_f, R_f, omega_f = quad.state_floats()
        psi = quad.psi
        # ---- log the truth
        log.t[k] = t
        log.p[k], log.v[k], log.psi[k], log.omega[k] = p_f, v_f, psi, omega_f
        if setup_failure is not None:
            failure = setup_failure
            break
        if not _all_finite(p_f, v_f, omega_f, *R_f):
            failure = NON_FINITE_STATE
            break
        s, q_axis, tangent, _dist = pipe.nearest_floats(p, s_hint)
        s_hint = s
        R_ticks[k] = R_f
        n_viewed = k + 1
        log.s[k] = s
        rel_x, rel_y, rel_z = p_f[0] - q_axis[0], p_f[1] - q_axis[1], p_f[2] - q_axis[2]
        th = math.atan2(tangent[1], tangent[0])
        lateral = -math.sin(th) * rel_x + math.cos(th) * rel_y
        log.lateral[k] = lateral
        log.height[k] = rel_z
        # ---- end of mission?
        reason = pipe.collision(p, s_hint=s)       # the terrain of the local branch, under p
        if reason is not None:
            failure = f"{CRASH} ({reason})"
            break
        if abs(lateral) > sc.max_lateral_m:
            failure = LEFT_PIPE
            break
        if off_pipe.tick(lateral):
            failure = OFF_PIPE
            break
        if lost_since is not None and t - lost_since > sc.lost_timeout_s:
            failure = LOST
            break
        if s >= s_goal:
            success = True
            break
        if k == n_ticks - 1:
            failure = TIMEOUT
            break
        # ---- sensing and control
        meas = state_sensor.measure(t, p_f, v_f, psi, omega_f)
        if t >= next_capture - 1e-9:       # a frame captured on the tick itself can arrive at once
            capture(t, p, np.array(R_f), s)
            next_capture += cam_period
        img = cam_sensor.deliver(t)
        if img is not None:
            log.img_arrived[k] = True
            log.img_chi[k] = img.chi
            log.img_reliable[k] = img.reliable
        try:
            cmd = ctrl.update(t, meas, img)
            if not isinstance(cmd, (VelocityCommand, CtbrCommand)):
                raise TypeError(f"controller {ctrl_name!r} returned {type(cmd).__name__}, "
                                "expected CtbrCommand or VelocityCommand")
            dg = ctrl.diagnostics() if hasattr(ctrl, "diagnostics") else None
        except Exception as exc:   # a controller's bug (a student's own too) ends the run, never its log
            failure = _controller_error(exc)
            break
        failsafe = getattr(ctrl, "failsafe", None)
        if isinstance(failsafe, Failsafe) and failsafe.mode == ABORT:
            failure = f"{FAILSAFE}: {failsafe.abort_reason}"
            break
        if isinstance(cmd, VelocityCommand):
            if not cmd.is_finite():
                failure = BAD_COMMAND
                break
            log.cmd_v[k], log.cmd_yaw_rate[k] = cmd.v, cmd.yaw_rate
        else:
            if not cmd.is_finite():
                failure = BAD_COMMAND
                break
            c_cmd, w_cmd = cmd.c, cmd.omega
        if dg is not None:
            if diag_keys is None:
                diag_keys = list(dg)
                log.diagnostics = {key: np.full(n_ticks, np.nan) for key in diag_keys}
            for key in diag_keys:
                log.diagnostics[key][k] = dg.get(key, np.nan)
        # ---- physics until the next tick
        vel_cmd = cmd if isinstance(cmd, VelocityCommand) else None
        w = None                         # the wind of the tick's latest physics step (logged once per tick)
        try:
            for i_sub in range(n_sub):
                tp = phys_step * dt_phys
                if i_sub > 0 and tp >= next_capture - 1e-9:
                    capture(tp, quad.p, quad.R, s)
                    next_capture += cam_period
                w = wind.velocity(tp, quad.p)
                if vel_cmd is not None and phys_step % n_ap == 0:     # the autopilot on the true state, then the step
                    c_cmd, w_cmd = autopilot_step(autopilot, vel_cmd.v, vel_cmd.yaw_rate, dt_ap, w)
                else:
                    quad.step(c_cmd, w_cmd, w)
                phys_step += 1
        except ArithmeticError as exc:   # an overflow in the plant, the wind or the autopilot
            failure = f"{NON_FINITE_STATE} ({type(exc).__name__}: {exc})"
            if w is not None:
                log.wind[k] = w
            break
        log.wind[k] = w
        log.cmd_c[k], log.cmd_omega[k] = c_cmd, w_cmd
    n = k + 1
    log = log.truncate(n)
    _fill_ground_truth(log, R_ticks, n_viewed, sc, a_all, b_all)
    wall = time.perf_counter() - wall0
    if progress is not None:
        progress(sc.t_max, sc.t_max)
    log.frames_t = np.array(frames_t)
    log.frames_event = np.array(frames_ev, dtype=np.int8)
    failsafe = getattr(ctrl, "failsafe", None)
    if isinstance(failsafe, Failsafe):
        log.transitions = list(failsafe.transitions)
    metrics = compute_metrics(log, sc, success, failure, wall)
    if hasattr(ctrl, "events"):
        metrics.update({f"ctrl_{key}": val for key, val in ctrl.events().items()})
    return Result(scenario=sc.name, controller=ctrl_name, seed=int(seed), log=log, metrics=metrics)
