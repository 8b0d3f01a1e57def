"""The simulator's ground truth: the vectorised exact views equal the per-pose ones, for poses and for missions.

``vs_lib.sim.runner.run`` fills ``chi_true``, ``rho_true``, ``rho_f_true`` and
``view_status`` after the flight with one call of
:func:`vs_lib.sensing.silhouette_batch.observe_pipeline_batch`. These tests hold
it to :func:`vs_lib.sensing.silhouette.observe_pipeline` called pose by pose:
status codes exactly, floats to :data:`FLOAT_TOL`.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from flight_helpers import Sideways
from view_tracks import TRACKS

from vs_lib import sim
from vs_lib.model.camera import Camera
from vs_lib.model.features import FeatureRows
from vs_lib.model.geometry import rotation_wb
from vs_lib.sensing.sensors import CameraSensorParams
from vs_lib.sensing.silhouette import (
    FULL,
    NONE,
    PARTIAL,
    observe_pipeline,
    silhouette_on_rows,
)
from vs_lib.sensing.silhouette_batch import (
    STATUSES,
    observe_pipeline_batch,
    silhouette_on_rows_batch,
)
from vs_lib.sim import scenarios
from vs_lib.sim.log import _STATUS_CODE
from vs_lib.sim.metrics import compute_metrics
from vs_lib.sim.runner import piece_starts, pieces_in_view, view_half_width
from vs_lib.world.pipeline import Pipeline, Segment

#: Largest difference allowed between a vectorised float and its per-pose value.
FLOAT_TOL = 1e-12
#: Random poses per track in the pose-by-pose comparison.
N_POSES = 300
#: Fields of a view compared as arrays, and as floats.
ARRAY_FIELDS = ("edge_x", "eta1", "eta2", "z", "chi")
FLOAT_FIELDS = ("rho", "rho_f")
#: The metrics computed from the ground truth (vs_lib.sim.metrics), compared to FLOAT_TOL.
TRUTH_METRICS = ("rmse_theta", "rmse_r", "max_abs_r", "max_abs_theta_err")


def _random_poses(pipe: Pipeline, rng: np.random.Generator, n: int):
    """``n`` body poses around the pipe: arc lengths (n,), positions (n, 3) and attitudes (n, 3, 3).

    Heights 0.2-4 D above the axis (the lowest are inside the pipe), lateral
    offsets of about one D (often beyond the image's edge), yaws of about
    35 deg and tilts of about 17 deg: full, partial and empty views.
    """
    s = rng.uniform(0.0, pipe.length, n)
    height = rng.uniform(0.2, 4.0, n) * pipe.D
    lateral = rng.normal(0.0, 1.0, n) * pipe.D
    yaw_offset = rng.normal(0.0, 0.6, n)
    roll = rng.normal(0.0, 0.3, n)
    pitch = rng.normal(0.0, 0.3, n)
    poses = [pipe.pose_above(s[k], height[k], lateral[k], yaw_offset[k], roll[k], pitch[k]) for k in range(n)]
    return s, np.array([p for p, _ in poses]), np.array([R for _, R in poses])


def _per_pose_views(camera, p_WB, R_WB, a, b, D, rows, lo, hi):
    """``observe_pipeline`` pose by pose, each pose with its pieces ``lo[k]:hi[k]``."""
    return [observe_pipeline(camera, p_WB[k], R_WB[k], a[lo[k]:hi[k]], b[lo[k]:hi[k]], D, rows)
            for k in range(len(p_WB))]


def _assert_views_equal(batch, views):
    """The batch equals the per-pose views: statuses exactly, floats to FLOAT_TOL with the same NaNs."""
    assert len(batch) == len(views)
    np.testing.assert_array_equal(batch.status, [v.status for v in views])
    for name in ARRAY_FIELDS + FLOAT_FIELDS:
        expected = np.array([getattr(v, name) for v in views], dtype=float)
        np.testing.assert_allclose(getattr(batch, name), expected, rtol=0.0, atol=FLOAT_TOL, equal_nan=True,
                                   err_msg=name)


@pytest.fixture(scope="module", params=sorted(TRACKS))
def track_case(request):
    """One track, its camera and feature rows, its pieces and random poses with the runner's piece windows."""
    build_pipe, build_camera = TRACKS[request.param]
    pipe, camera = build_pipe(), build_camera()
    rows = FeatureRows.for_camera(camera)
    a, b = pipe.pieces()
    rng = np.random.default_rng(20240611)
    s, p_WB, R_WB = _random_poses(pipe, rng, N_POSES)
    height = 2.0 * pipe.D                     # the window's flying height, as a scenario's start_height
    lo, hi = pieces_in_view(piece_starts(a, b), s, 1.0 + 1.5 * height)
    return {"pipe": pipe, "camera": camera, "rows": rows, "a": a, "b": b, "p_WB": p_WB, "R_WB": R_WB, "lo": lo,
            "hi": hi}


def test_batch_views_equal_the_per_pose_views(track_case):
    c = track_case
    batch = observe_pipeline_batch(c["camera"], c["p_WB"], c["R_WB"], c["a"], c["b"], c["pipe"].D, c["rows"],
                                   piece_lo=c["lo"], piece_hi=c["hi"])
    views = _per_pose_views(c["camera"], c["p_WB"], c["R_WB"], c["a"], c["b"], c["pipe"].D, c["rows"],
                            c["lo"], c["hi"])
    _assert_views_equal(batch, views)
    # the random poses reach every status, so every branch of the detection is compared
    assert set(batch.status.tolist()) == set(STATUSES)
    np.testing.assert_array_equal(batch.visible, batch.status == FULL)


def test_batch_silhouette_equals_the_per_pose_silhouette(track_case):
    c = track_case
    radius = 0.5 * c["pipe"].D
    ys = c["rows"].normalized(c["camera"])
    x, depth = silhouette_on_rows_batch(c["camera"], c["p_WB"], c["R_WB"], c["a"], c["b"], radius, ys,
                                        piece_lo=c["lo"], piece_hi=c["hi"])
    for k in range(N_POSES):
        lo, hi = c["lo"][k], c["hi"][k]
        x_k, depth_k = silhouette_on_rows(c["camera"], c["p_WB"][k], c["R_WB"][k], c["a"][lo:hi], c["b"][lo:hi],
                                          radius, ys)
        np.testing.assert_allclose(x[k], x_k, rtol=0.0, atol=FLOAT_TOL, equal_nan=True, err_msg=f"x, pose {k}")
        np.testing.assert_allclose(depth[k], depth_k, rtol=0.0, atol=FLOAT_TOL, equal_nan=True,
                                   err_msg=f"depth, pose {k}")


def test_batch_over_all_pieces():
    """Without piece ranges every pose sees the whole pipe (here the short bent one)."""
    pipe, camera = Pipeline.cf_bend(), Camera.crazyflie()
    rows = FeatureRows.for_camera(camera)
    a, b = pipe.pieces()
    _, p_WB, R_WB = _random_poses(pipe, np.random.default_rng(7), 60)
    batch = observe_pipeline_batch(camera, p_WB, R_WB, a, b, pipe.D, rows)
    views = [observe_pipeline(camera, p_WB[k], R_WB[k], a, b, pipe.D, rows) for k in range(len(p_WB))]
    _assert_views_equal(batch, views)


def test_batch_special_poses():
    """Inside the pipe, far off to the side, across the pipe, upside down, and one pose alone."""
    pipe, camera = Pipeline.paper_sim_track(), Camera.paper_sim()
    rows = FeatureRows.for_camera(camera)
    a, b = pipe.pieces()
    poses = [pipe.pose_above(10.0, 0.0),                          # body on the axis: camera inside the pipe
             pipe.pose_above(10.0, 2.4, lateral=30.0),            # nothing in view
             pipe.pose_above(20.0, 2.4, yaw_offset=math.pi / 2),  # the pipe across the image
             pipe.pose_above(30.0, 2.4, roll=math.pi),            # looking up
             pipe.pose_above(40.0, 2.4)]                          # the nominal view
    p_WB, R_WB = np.array([p for p, _ in poses]), np.array([R for _, R in poses])
    lo, hi = pieces_in_view(piece_starts(a, b), np.array([10.0, 10.0, 20.0, 30.0, 40.0]), 4.6)
    batch = observe_pipeline_batch(camera, p_WB, R_WB, a, b, pipe.D, rows, piece_lo=lo, piece_hi=hi)
    _assert_views_equal(batch, _per_pose_views(camera, p_WB, R_WB, a, b, pipe.D, rows, lo, hi))
    assert batch.status[1] == NONE and batch.status[-1] == FULL
    single = observe_pipeline_batch(camera, p_WB[-1:], R_WB[-1:], a, b, pipe.D, rows, piece_lo=lo[-1:],
                                    piece_hi=hi[-1:])
    _assert_views_equal(single, [batch.view(len(poses) - 1)])


def test_batch_view_of_one_pose_is_a_pipeline_view():
    pipe, camera = Pipeline.paper_sim_track(), Camera.paper_sim()
    rows = FeatureRows.for_camera(camera)
    a, b = pipe.pieces()
    p, R = pipe.pose_above(5.0, 2.4, lateral=0.3, yaw_offset=0.1)
    batch = observe_pipeline_batch(camera, p[None], R[None], a, b, pipe.D, rows)
    view, expected = batch.view(0), observe_pipeline(camera, p, R, a, b, pipe.D, rows)
    assert view.status == expected.status == FULL and view.visible
    for name in ARRAY_FIELDS + FLOAT_FIELDS:
        np.testing.assert_allclose(getattr(view, name), getattr(expected, name), rtol=0.0, atol=FLOAT_TOL)
    assert not view.chi.flags.writeable


def test_batch_of_no_poses():
    pipe, camera = Pipeline.paper_sim_track(), Camera.paper_sim()
    a, b = pipe.pieces()
    batch = observe_pipeline_batch(camera, np.zeros((0, 3)), np.zeros((0, 3, 3)), a, b, pipe.D,
                                   FeatureRows.for_camera(camera), piece_lo=np.zeros(0, int),
                                   piece_hi=np.zeros(0, int))
    assert len(batch) == 0 and batch.chi.shape == (0, 2) and batch.edge_x.shape == (0, 2, 2)


@pytest.mark.parametrize("kwargs, match", [
    ({"p_WB": np.zeros(3)}, "p_WB must be body positions of shape"),
    ({"R_WB": np.zeros((2, 3, 3))}, "R_WB must be rotations of shape"),
    ({"piece_lo": np.zeros(1, int)}, "piece_lo and piece_hi must be given together"),
    ({"piece_lo": np.zeros(1, int), "piece_hi": np.zeros(1, int)}, "piece ranges must satisfy"),
    ({"piece_lo": np.zeros(1, int), "piece_hi": np.full(1, 10**6)}, "piece ranges must satisfy"),
    ({"piece_lo": np.zeros(1), "piece_hi": np.ones(1)}, "piece_lo must be an integer array"),
    ({"D": 0.0}, "D \\(pipe diameter\\) must be"),
])
def test_batch_rejects_bad_arguments(kwargs, match):
    pipe, camera = Pipeline.paper_sim_track(), Camera.paper_sim()
    a, b = pipe.pieces()
    p, R = pipe.pose_above(5.0, 2.4)
    args = {"camera": camera, "p_WB": p[None], "R_WB": R[None], "a": a, "b": b, "D": pipe.D,
            "rows": FeatureRows.for_camera(camera)}
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        observe_pipeline_batch(**args)


# ---------------------------------------------------------------------------------------------- missions
def _per_tick_truth(scenario, log):
    """The ground truth as the runner computed it before: ``observe_pipeline`` at every logged tick.

    The attitude is rebuilt from the logged Euler angles (``rotation_wb(psi)``),
    which differs from the plant's ``R`` by rounding (~1e-16).

    Returns
    -------
    chi (K, 2), rho (K,), rho_f (K,), status codes (K,) int8
    """
    pipe = scenario.pipeline
    a, b = pipe.pieces()
    lo, hi = pieces_in_view(piece_starts(a, b), log.s, view_half_width(scenario))
    n = log.t.size
    chi, rho, rho_f = np.full((n, 2), np.nan), np.full(n, np.nan), np.full(n, np.nan)
    status = np.empty(n, dtype=np.int8)
    for k in range(n):
        view = observe_pipeline(scenario.camera, log.p[k], rotation_wb(log.psi[k]), a[lo[k]:hi[k]],
                                b[lo[k]:hi[k]], pipe.D, scenario.rows)
        status[k] = _STATUS_CODE[view.status]
        if view.status == FULL:
            chi[k], rho[k], rho_f[k] = view.chi, view.rho, view.rho_f
    return chi, rho, rho_f, status


def _assert_log_truth_is_per_tick(scenario, res):
    """The logged truth and the metrics from it equal those of the per-tick views."""
    log = res.log
    chi, rho, rho_f, status = _per_tick_truth(scenario, log)
    np.testing.assert_array_equal(log.view_status, status)
    assert log.view_status.dtype == np.int8 and log.chi_true.shape == (log.t.size, 2)
    for name, expected in (("chi_true", chi), ("rho_true", rho), ("rho_f_true", rho_f)):
        np.testing.assert_allclose(getattr(log, name), expected, rtol=0.0, atol=FLOAT_TOL, equal_nan=True,
                                   err_msg=name)
    per_tick_log = dataclasses.replace(log, chi_true=chi, rho_true=rho, rho_f_true=rho_f, view_status=status)
    m = res.metrics
    old = compute_metrics(per_tick_log, scenario, m["success"], m["failure_reason"], m["wall_time_s"])
    for key in TRUTH_METRICS:
        assert m[key] == pytest.approx(old[key], rel=0.0, abs=FLOAT_TOL), key


@pytest.mark.parametrize("controller", ["ibvs", "eskf-pre-vmpc"])
def test_mission_ground_truth_equals_the_per_tick_views(controller):
    sc = scenarios.paper_sim(t_max=3)
    res = sim.run(sc, controller, seed=3)
    assert res.log.t.size == 301
    _assert_log_truth_is_per_tick(sc, res)


@pytest.fixture(scope="module")
def short_sim():
    pipe = Pipeline.from_segments([Segment(length=6.0), Segment(length=6.0, turn_deg=20.0, slope_deg=5.0)], D=1.5)
    return scenarios.paper_sim(pipeline=pipe)


def test_a_lost_pipe_is_noticed_within_a_frame_period(short_sim):
    """The "pipe lost" clock runs on the captures: at most one frame period (+ a physics step) late."""
    camera_hz, timeout = 5.0, 0.5
    sc = short_sim.replace(lost_timeout_s=timeout, camera_sensor=CameraSensorParams(rate_hz=camera_hz))
    res = sim.run(sc, Sideways(), seed=0)
    log = res.log
    assert res.metrics["failure_reason"] == sim.LOST
    assert {_STATUS_CODE[FULL], _STATUS_CODE[PARTIAL]} <= set(log.view_status.tolist())
    _assert_log_truth_is_per_tick(sc, res)
    # a per-tick clock would fail at the first tick more than `timeout` after the first tick without a full view
    t_lost = log.t[np.flatnonzero(log.view_status != _STATUS_CODE[FULL])[0]]
    dt_tick, dt_phys = 1.0 / sc.state_sensor.rate_hz, 1.0 / sc.physics_hz
    per_tick_failure = t_lost + timeout + dt_tick
    assert per_tick_failure - dt_tick - 1e-9 <= log.t[-1] <= per_tick_failure + 1.0 / camera_hz + dt_phys + 1e-9


class _BrokenReset:
    """A controller whose reset raises: the run ends at its first tick."""

    name = "broken"

    def reset(self, scenario):
        raise RuntimeError("no reset")

    def update(self, t, meas, image):
        raise AssertionError("never called")


def test_a_run_without_a_tick_has_no_ground_truth(short_sim):
    res = sim.run(short_sim, _BrokenReset(), seed=0)
    log = res.log
    assert res.metrics["failure_reason"].startswith(sim.CONTROLLER_ERROR)
    assert log.t.size == 1
    np.testing.assert_array_equal(log.view_status, [_STATUS_CODE[NONE]])
    assert np.isnan(log.chi_true).all() and np.isnan(log.rho_true).all() and np.isnan(log.rho_f_true).all()
