"""Figures of image-feature prediction, headless (Agg): the right artists, the right geometry, clear errors."""

from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.colors import to_hex  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from vs_lib import sim
from vs_lib.analysis import errors
from vs_lib.controllers.ground_truth import EstimatingTruthController
from vs_lib.model.camera import Camera
from vs_lib.model.features import FeatureRows
from vs_lib.plots import prediction as pp
from vs_lib.plots import style
from vs_lib.sensing.sensors import (
    EVENT_LOST,
    EVENT_OK,
    EVENT_OUTLIER,
    CameraSensorParams,
)
from vs_lib.sim import scenarios
from vs_lib.sim.log import Log
from vs_lib.world.pipeline import Pipeline

CAM = Camera.paper_sim()
ROWS = FeatureRows.for_camera(CAM)
TRUE = (math.pi / 2 + 0.05, 0.04)
DETECTED = (math.pi / 2 - 0.3, -0.25)
PREDICTED = (math.pi / 2 + 0.03, 0.06)


def _by_label(ax):
    return {line.get_label(): line for line in ax.lines}


def _color(line):
    return to_hex(line.get_color())


# ------------------------------------------------------------------ draw_midlines
def test_new_figure_without_pyplot_and_dark_image():
    n_before = len(plt.get_fignums())
    ax = pp.draw_midlines(CAM, ROWS, TRUE, title="t")
    assert isinstance(ax.figure, Figure)
    assert len(plt.get_fignums()) == n_before          # no pyplot global state
    assert ax.get_title() == "t"
    background = ax.patches[0]
    assert to_hex(background.get_facecolor()) == style.color("image_background").lower()
    assert background.get_width() == CAM.width and background.get_height() == CAM.height
    # image axes: v grows downwards
    lo, hi = ax.get_ylim()
    assert lo > hi


def test_number_of_lines_with_and_without_detection():
    base = pp.draw_midlines(CAM, ROWS, TRUE, chi_predicted=PREDICTED)
    full = pp.draw_midlines(CAM, ROWS, TRUE, chi_detected=DETECTED, chi_predicted=PREDICTED)
    only_true = pp.draw_midlines(CAM, None, TRUE)
    # centre line + true + predicted + 2 feature rows; the detection adds one line
    assert len(base.lines) == 5
    assert len(full.lines) == 6
    assert len(only_true.lines) == 2                   # centre line + true midline, no rows
    labels = _by_label(full)
    for key in ("centre", "true", "detected", "estimated", "rows"):
        assert pp.LABELS[key] in labels, key
        assert _color(labels[pp.LABELS[key]]) == style.color(pp.PALETTE_KEYS[key]).lower()
    assert pp.LABELS["detected"] not in _by_label(base)
    assert labels[pp.LABELS["true"]].get_linestyle() == "--"
    legend = [t.get_text() for t in full.get_legend().get_texts()]
    assert pp.LABELS["detected"] in legend and pp.LABELS["estimated"] in legend


def test_edges_are_white_polylines():
    v = np.linspace(0, CAM.height, 20)
    left, right = np.c_[300 + 0.05 * v, v], np.c_[600 - 0.05 * v, v]
    right[3] = np.nan                                   # a gap in the detection
    ax = pp.draw_midlines(CAM, ROWS, TRUE, edges_px=[left, right])
    edges = [ln for ln in ax.lines if _color(ln) == style.color("image_edges").lower()]
    assert len(edges) == 2
    assert np.allclose(edges[0].get_xydata(), left)
    assert [ln.get_label() for ln in edges] == [pp.LABELS["edges"], "_nolegend_"]
    # a single (N, 2) array is one polyline; the label can be changed
    ax = pp.draw_midlines(CAM, ROWS, TRUE, edges_px=left, edges_label="exact silhouette")
    edges = [ln for ln in ax.lines if _color(ln) == style.color("image_edges").lower()]
    assert len(edges) == 1 and edges[0].get_label() == "exact silhouette"


def test_midline_geometry_follows_the_line_equation():
    """Each drawn line runs from the top to the bottom row and satisfies x sin(theta) + y cos(theta) = r."""
    ax = pp.draw_midlines(CAM, ROWS, TRUE, chi_detected=DETECTED, chi_predicted=PREDICTED)
    labels = _by_label(ax)
    for key, chi in (("true", TRUE), ("detected", DETECTED), ("estimated", PREDICTED)):
        u, v = (np.asarray(a, float) for a in labels[pp.LABELS[key]].get_data())
        assert np.allclose(v, [0.0, CAM.height])
        x, y = CAM.normalized_from_pixel(u, v)
        assert np.allclose(x * math.sin(chi[0]) + y * math.cos(chi[0]), chi[1])
    # the desired feature (pi/2, 0) is the image centre line
    u, v = pp.midline_pixels(CAM, (math.pi / 2, 0.0))
    assert np.allclose(u, CAM.cu)
    centre = labels[pp.LABELS["centre"]]
    assert np.allclose(centre.get_xdata(), CAM.cu)


def test_draws_into_given_axes():
    fig = Figure()
    ax = fig.add_subplot()
    assert pp.draw_midlines(CAM, ROWS, TRUE, ax=ax) is ax


@pytest.mark.parametrize("theta", [0.0, math.pi, -0.2, 3.5])
@pytest.mark.parametrize("which", ["chi_true", "chi_detected", "chi_predicted"])
def test_theta_outside_the_branch_is_a_clear_error(theta, which):
    kwargs = {"chi_true": TRUE, which: (theta, 0.0)}
    with pytest.raises(ValueError, match=rf"{which}: theta must lie in \(0, pi\)"):
        pp.draw_midlines(CAM, ROWS, **kwargs)


def test_bad_inputs_are_clear_errors():
    with pytest.raises(ValueError, match="chi_detected must be finite.*pass None"):
        pp.draw_midlines(CAM, ROWS, TRUE, chi_detected=(np.nan, np.nan))
    with pytest.raises(ValueError, match=r"chi_true must be a line feature \(theta, r\) of shape \(2,\)"):
        pp.draw_midlines(CAM, ROWS, (1.0, 0.0, 0.0))
    with pytest.raises(ValueError, match=r"edges_px\[1\] must be a polyline"):
        pp.draw_midlines(CAM, ROWS, TRUE, edges_px=[np.zeros((3, 2)), np.zeros((3, 3))])


def test_true_midline_may_be_left_out():
    ax = pp.draw_midlines(CAM, ROWS, None, chi_detected=DETECTED)
    labels = _by_label(ax)
    assert pp.LABELS["true"] not in labels and pp.LABELS["detected"] in labels


# ------------------------------------------------------------------ plot_prediction_error
def _synthetic_log():
    """Two seconds at 100 Hz with a known error and a known list of frame events."""
    n = 201
    log = Log.allocate(n)
    log.t = np.arange(n) * 0.01
    log.chi_true = np.c_[np.full(n, math.pi / 2), np.zeros(n)]
    err_th = 0.01 * np.sin(log.t)
    err_r = np.full(n, 0.02)
    log.diagnostics = {"chi_hat_theta": math.pi / 2 + err_th, "chi_hat_r": -err_r}
    log.diagnostics["chi_hat_theta"][:5] = np.nan               # before the first frame
    log.frames_t = np.arange(30) / 15.0
    ev = np.full(30, EVENT_OK, dtype=np.int8)
    ev[[3, 4, 5]] = EVENT_LOST
    ev[[10, 20]] = EVENT_OUTLIER
    log.frames_event = ev
    return log, err_th, err_r


def test_estimate_error_and_rmse():
    """vs_lib.analysis.errors: the one estimate-error definition the figures and panels use."""
    log, err_th, err_r = _synthetic_log()
    e = errors.estimate_error(log)
    assert np.isnan(e[:5, 0]).all()
    assert np.allclose(np.abs(e[5:, 0]), np.abs(err_th[5:])) and np.allclose(np.abs(e[:, 1]), 0.02)
    th, r, n = errors.estimate_rmse(log)
    assert th == pytest.approx(math.sqrt(np.mean(err_th[5:] ** 2)))
    assert r == pytest.approx(0.02)
    assert n == np.isfinite(e).all(axis=1).sum()
    late = errors.estimate_rmse(log, t_from=5.0)
    assert math.isnan(late.theta) and math.isnan(late.r) and late.n == 0
    with pytest.raises(ValueError, match="chi_hat_theta"):
        errors.estimate_error(type("L", (), {"diagnostics": {}})())


def test_error_plot_has_both_curves_and_the_frame_events():
    log, _, _ = _synthetic_log()
    n_before = len(plt.get_fignums())
    axs = pp.plot_prediction_error(log)
    assert len(plt.get_fignums()) == n_before
    assert len(axs) == 2 and isinstance(axs[0].figure, Figure)
    for i, a in enumerate(axs):
        curve = a.lines[0]
        assert np.allclose(np.asarray(curve.get_ydata(), float)[5:], np.abs(errors.estimate_error(log))[5:, i])
        labels = {ln.get_label(): ln for ln in a.lines}
        assert labels["ok frame (25)"].get_xdata().size == 25
        assert labels["lost frame (3)"].get_marker() == "x"
        assert np.allclose(labels["outlier frame (2)"].get_xdata(), log.frames_t[[10, 20]])
        # the event markers sit in the strip below zero, the curve above it
        ymin, ymax = a.get_ylim()
        assert ymin < 0 < ymax
        assert np.all(labels["lost frame (3)"].get_ydata() < 0)
    assert "RMSE" in axs[0].lines[0].get_label()


def test_error_plot_on_one_axes():
    log, _, _ = _synthetic_log()
    fig = Figure()
    ax = fig.add_subplot()
    assert pp.plot_prediction_error(log, ax=ax) is ax
    assert len(ax.lines) == 2 + 3 + 1                 # two curves, three kinds of event, the zero line
    with pytest.raises(ValueError, match="one Axes or a pair"):
        pp.plot_prediction_error(log, ax=np.array([fig.add_subplot(), fig.add_subplot(), fig.add_subplot()]))


def test_error_plot_needs_an_estimate():
    sc = scenarios.paper_sim(pipeline=Pipeline.straight(12.0, 1.5), t_max=0.5)
    res = sim.run(sc, "truth", seed=0)
    with pytest.raises(ValueError, match="EstimatingTruthController"):
        pp.plot_prediction_error(res.log)


def test_error_plot_of_a_flight_with_faults():
    sc = scenarios.paper_sim(pipeline=Pipeline.straight(12.0, 1.5), t_max=3.0,
                             camera_sensor=CameraSensorParams(p_dropout=0.2, p_outlier=0.2, outlier_shift_px=300.0))
    res = sim.run(sc, EstimatingTruthController("eskf-pre"), seed=2)
    assert res.metrics["frames_lost"] > 0 and res.metrics["frames_outlier"] > 0
    axs = pp.plot_prediction_error(res.log)
    labels = {ln.get_label() for ln in axs[1].lines}
    assert f"lost frame ({res.metrics['frames_lost']})" in labels
    assert f"outlier frame ({res.metrics['frames_outlier']})" in labels
    assert all(np.isfinite(errors.estimate_rmse(res.log)))
