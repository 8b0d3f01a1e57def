"""The one plot style (vs_lib.plots.style), headless (Agg): one colour per quantity in every figure, clear errors."""

from __future__ import annotations

import ast
import itertools
import math
import pathlib

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.axes import Axes  # noqa: E402
from matplotlib.colors import is_color_like, to_hex, to_rgb  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from vs_lib import study
from vs_lib.model import state as S
from vs_lib.model.camera import Camera
from vs_lib.model.features import FeatureRows
from vs_lib.plots import camera_view, control, estimation, mission, prediction, style, vmpc
from vs_lib.sensing.sensors import EVENT_LOST, EVENT_NAMES, EVENT_OK, EVENT_OUTLIER, EVENT_PARTIAL
from vs_lib.sim.log import Log
from vs_lib.sim import scenarios
from vs_lib.world.pipeline import Pipeline

ROOT = pathlib.Path(__file__).resolve().parents[1]
CAM = Camera.paper_sim()
ROWS = FeatureRows.for_camera(CAM)
#: The colours that share figures most and must never be mistaken for each other.
SHARED = ("theta", "r", "truth", "estimate", "detection")


def _hex(artist) -> str:
    return to_hex(artist.get_color())


def _line(ax, prefix: str):
    found = [ln for ln in ax.lines if ln.get_label().startswith(prefix)]
    assert found, f"no line labelled {prefix!r} in {[ln.get_label() for ln in ax.lines]}"
    return found[0]


@pytest.fixture(scope="module")
def log():
    """Two seconds at 100 Hz: a drifting feature, frames every 7 ticks (two unreliable), an estimate, a disturbance."""
    n = 201
    lg = Log.allocate(n)
    lg.t = np.arange(n) * 0.01
    lg.chi_true = np.c_[math.pi / 2 + 0.05 * np.sin(lg.t), 0.1 * np.cos(lg.t)]
    lg.v = np.c_[np.full(n, 1.0), np.zeros(n), np.zeros(n)]
    lg.psi = np.zeros((n, 3))
    arrived = np.arange(n) % 7 == 3
    lg.img_arrived = arrived
    lg.img_chi = np.where(arrived[:, None], lg.chi_true + 0.01, np.nan)
    lg.img_reliable = arrived.copy()
    lg.img_reliable[np.flatnonzero(arrived)[[2, 5]]] = False
    lg.diagnostics = {"chi_hat_theta": lg.chi_true[:, 0] + 0.002, "chi_hat_r": lg.chi_true[:, 1] - 0.003,
                      "P_theta": np.full(n, 1e-5), "P_r": np.full(n, 1e-5)}
    for i in range(S.ND):
        lg.diagnostics[f"d_hat_{i}"] = 0.1 * (i + 1) * np.ones(n)
    lg.frames_t = np.arange(30) / 15.0
    ev = np.full(30, EVENT_OK, dtype=np.int8)
    ev[[3, 4]] = EVENT_LOST
    ev[[10, 20]] = EVENT_OUTLIER
    ev[25] = EVENT_PARTIAL
    lg.frames_event = ev
    return lg


def _horizon():
    n_steps = 10
    X = np.zeros((n_steps + 1, S.NX))
    X[:, S.THETA] = math.pi / 2 + 0.01
    X[:, S.VX] = 1.0
    return vmpc.Horizon(t=0.5, X=X, U=np.zeros((n_steps, S.NU)), tp=0.1)


# ------------------------------------------------------------------ the palette
def test_palette_has_the_quantities_the_figures_use():
    wanted = {"theta", "r", "v_h", "v_z", "x", "y", "z", "thrust", "truth", "estimate", "detection", "prediction",
              "reference", "frame_ok", "frame_outlier", "frame_lost", "frame_partial", "frame_not_visible",
              "IBVS", "IBVS-MPC", "ESKF-VMPC", "ESKF-PRE-VMPC", "pipe", "path"}
    assert wanted <= set(style.PALETTE), sorted(wanted - set(style.PALETTE))
    for key, value in style.PALETTE.items():
        assert is_color_like(value) and value.startswith("#") and len(value) == 7, (key, value)
    with pytest.raises(TypeError):
        style.PALETTE["theta"] = "#000000"                    # read-only: one palette for everyone
    # the key tables of the figure modules name palette keys
    for keys in (estimation.D_KEYS, vmpc.OUTPUT_KEYS, vmpc.INPUT_KEYS, control.AXIS_KEYS,
                 tuple(prediction.PALETTE_KEYS.values()), tuple(style.EVENT_KEYS.values()), style.METHOD_KEYS):
        assert set(keys) <= set(style.PALETTE), keys


def test_every_colour_the_figure_modules_look_up_is_in_the_palette():
    """Each literal ``style.color("...")`` in vs_lib/plots and vs_lib/study/figures.py names a palette key."""
    sources = sorted((ROOT / "vs_lib" / "plots").glob("*.py")) + [ROOT / "vs_lib" / "study" / "figures.py"]
    looked_up = set()
    for path in sources:
        for node in ast.walk(ast.parse(path.read_text())):
            if (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr == "color"
                    and isinstance(node.func.value, ast.Name) and node.func.value.id == "style" and node.args
                    and isinstance(node.args[0], ast.Constant)):
                looked_up.add(node.args[0].value)
    assert {"theta", "r", "truth", "estimate", "detection", "reference"} <= looked_up
    assert looked_up <= set(style.PALETTE), sorted(looked_up - set(style.PALETTE))


def test_unknown_key_is_a_clear_error():
    assert style.color("theta") == style.PALETTE["theta"]
    with pytest.raises(ValueError, match=r"no colour for 'thetta'; did you mean 'theta'"):
        style.color("thetta")
    with pytest.raises(ValueError, match="Known keys: theta, r, "):
        style.color("no such quantity")
    with pytest.raises(ValueError, match="no colour for"):
        style.color(None)


# Machado, Oliveira and Fernandes (2009): full protan, deutan and tritan vision, on linear RGB.
_CVD = {
    "normal": np.eye(3),
    "protan": np.array([[0.152286, 1.052583, -0.204868], [0.114503, 0.786281, 0.099216],
                        [-0.003882, -0.048116, 1.051998]]),
    "deutan": np.array([[0.367322, 0.860646, -0.227968], [0.280085, 0.672501, 0.047413],
                        [-0.011820, 0.042940, 0.968881]]),
    "tritan": np.array([[1.255528, -0.076749, -0.178779], [-0.078411, 0.930809, 0.147602],
                        [0.004733, 0.691367, 0.303900]]),
}
#: Smallest CIELAB distance between two of the SHARED colours, in normal and in simulated colour-blind vision.
MIN_DELTA_E = {"normal": 40.0, "protan": 15.0, "deutan": 15.0, "tritan": 15.0}


def _lab(hex_color: str, vision: str) -> np.ndarray:
    srgb = np.asarray(to_rgb(hex_color))
    linear = np.where(srgb <= 0.04045, srgb / 12.92, ((srgb + 0.055) / 1.055) ** 2.4)
    linear = np.clip(_CVD[vision] @ linear, 0.0, 1.0)
    xyz = np.array([[0.4124, 0.3576, 0.1805], [0.2126, 0.7152, 0.0722], [0.0193, 0.1192, 0.9505]]) @ linear
    ratio = xyz / np.array([0.95047, 1.0, 1.08883])                   # D65 white
    f = np.where(ratio > (6 / 29) ** 3, np.cbrt(ratio), ratio / (3 * (6 / 29) ** 2) + 4 / 29)
    return np.array([116 * f[1] - 16, 500 * (f[0] - f[1]), 200 * (f[1] - f[2])])


@pytest.mark.parametrize("vision", sorted(_CVD))
def test_theta_r_truth_estimate_and_detection_stay_apart(vision):
    for a, b in itertools.combinations(SHARED, 2):
        distance = float(np.linalg.norm(_lab(style.color(a), vision) - _lab(style.color(b), vision)))
        assert distance >= MIN_DELTA_E[vision], f"{a} and {b}: delta E {distance:.1f} in {vision} vision"


# ------------------------------------------------------------------ one colour per quantity, in every figure
def test_theta_and_r_are_drawn_in_one_colour_by_every_figure(log):
    features = mission.plot_features(log)
    errors = prediction.plot_prediction_error(log)
    horizon = vmpc.plot_horizon(_horizon(), log)
    disturbance = estimation.plot_disturbance(log)
    for j, (name, key) in enumerate(((r"$\theta - \pi/2$", "theta"), (r"$r$", "r"))):
        drawn = {
            "plot_features": _hex(_line(features[j], f"{name} true")),
            "plot_prediction_error": _hex(errors[j].lines[0]),
            "plot_horizon": _hex(_line(horizon[j], f"{name} flown")),
            "plot_disturbance": _hex(disturbance[0].lines[j]),
        }
        assert set(drawn.values()) == {style.color(key).lower()}, drawn
    assert _hex(errors[0].lines[0]) != _hex(errors[1].lines[0])


def test_truth_estimate_and_detection_are_drawn_in_one_colour_by_every_figure(log):
    est = estimation.plot_estimate(log, channel="theta")
    mid = prediction.draw_midlines(CAM, ROWS, (math.pi / 2 + 0.05, 0.04), chi_detected=(math.pi / 2 - 0.2, -0.1),
                                   chi_predicted=(math.pi / 2 + 0.03, 0.06))
    horizon = vmpc.plot_horizon(_horizon(), log)
    pipe = Pipeline.straight(12.0, 1.5)
    sc = scenarios.paper_sim(pipeline=pipe)
    view = camera_view.draw_pipeline_view(sc.camera, pipe.point_at(6.0) + np.array([0.0, 0.0, sc.start_height]),
                                          np.eye(3), pipe, sc.rows, measured_chi=[math.pi / 2 + 0.1, 0.05])
    lines = {ln.get_label(): ln for ln in mid.lines}
    truth = {_hex(_line(est, r"$\theta - \pi/2$ true")), _hex(lines[prediction.LABELS["true"]]),
             _hex(_line(view, "midline"))}
    estimate = {_hex(_line(est, "estimate (RMSE")), _hex(lines[prediction.LABELS["estimated"]]),
                _hex(_line(horizon[0], "estimate (ESKF)"))}
    detection = {_hex(_line(est, "frames (")), _hex(lines[prediction.LABELS["detected"]]),
                 _hex(_line(view, r"measured $\chi$"))}
    assert truth == {style.color("truth").lower()}
    assert estimate == {style.color("estimate").lower()}
    assert detection == {style.color("detection").lower()}


def test_frame_events_have_one_look_in_every_figure(log):
    looks = {(style.event_marker(code), style.event_color(code)) for code in range(len(EVENT_NAMES))}
    assert len(looks) == len(EVENT_NAMES)                     # every event tells itself apart
    features = mission.plot_features(log)
    errors = prediction.plot_prediction_error(log)
    for name, code in (("lost", EVENT_LOST), ("outlier", EVENT_OUTLIER), ("partial", EVENT_PARTIAL)):
        a = _line(features[1], f"{name} frame")
        b = _line(errors[1], f"{name} frame")
        assert _hex(a) == _hex(b) == style.event_color(code).lower()
        assert a.get_marker() == b.get_marker() == style.event_marker(code)
    with pytest.raises(ValueError, match="unknown camera-frame event 7"):
        style.event_color(7)


def test_draw_frame_events_marks_each_event_once_with_its_count(log):
    ax = style.new_axes((4.0, 3.0))
    drawn = style.draw_frame_events(ax, log.frames_t, log.frames_event, -1.0, events=(EVENT_OUTLIER, EVENT_OK))
    assert [ln.get_label() for ln in drawn] == ["outlier frame (2)", "ok frame (25)"]
    np.testing.assert_allclose(drawn[0].get_xdata(), log.frames_t[[10, 20]])
    assert np.all(np.asarray(drawn[0].get_ydata()) == -1.0)
    assert style.draw_frame_events(ax, log.frames_t, log.frames_event, 0.0, events=()) == []
    with pytest.raises(ValueError, match="one length"):
        style.draw_frame_events(ax, log.frames_t[:3], log.frames_event, 0.0)


def test_methods_keep_their_colour_whatever_their_tuning():
    assert study.method_color("ESKF-PRE-VMPC(0.001)") == style.color("ESKF-PRE-VMPC")
    assert study.method_color("ESKF-PRE-VMPC(0.05) [noise]") == style.color("ESKF-PRE-VMPC")
    assert study.method_color("ESKF-VMPC(0.001) [aggressive, noise]") == style.color("ESKF-VMPC(0.001) [aggressive]")
    colours = {study.method_color(m) for m in ("IBVS", "IBVS-MPC", "ESKF-VMPC", "ESKF-PRE-VMPC")}
    assert len(colours) == 4
    assert study.method_color("theta", 1) == style.fallback_color(1) != style.color("theta")


# ------------------------------------------------------------------ new_axes
def test_new_axes_returns_axes_of_a_figure_outside_pyplot():
    n_before = len(plt.get_fignums())
    ax = style.new_axes((4.0, 3.0))
    assert isinstance(ax, Axes) and isinstance(ax.figure, Figure)
    assert tuple(ax.figure.get_size_inches()) == (4.0, 3.0)
    stacked = style.new_axes((4.0, 5.0), nrows=2, sharex=True)
    assert stacked.shape == (2,) and stacked[0].figure is stacked[1].figure
    assert stacked[0].get_shared_x_axes().joined(stacked[0], stacked[1])
    grid = style.new_axes((6.0, 4.0), nrows=2, ncols=3)
    assert grid.shape == (2, 3)
    assert style.new_axes((4.0, 4.0), projection="3d").name == "3d"
    assert len(plt.get_fignums()) == n_before                 # nothing registered in pyplot
    with pytest.raises(ValueError, match="figsize"):
        style.new_axes((0.0, 3.0))
    with pytest.raises(ValueError, match="nrows and ncols"):
        style.new_axes((4.0, 3.0), nrows=0)
