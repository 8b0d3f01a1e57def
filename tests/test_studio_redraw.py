"""The studio redraws by updating the figure it shows: the same Figure object after a new result or a new
camera time, with the artists (lines, markers, texts, titles, legends, limits) and the pixels of a figure
built anew for that result; a run that brings other panels builds a new figure."""

from __future__ import annotations

import base64
import io

import numpy as np
import pytest
from matplotlib.colors import to_hex
from PIL import Image

from vs_lib.sim import scenarios
from vs_lib.widgets import studio as ws
from vs_lib.widgets.base import LiveFigure
from vs_lib.world.pipeline import Pipeline

#: Simulated time of the test flights, s (short: each panel change flies again).
T_MAX = 2.5


@pytest.fixture(scope="module")
def config():
    """A short mission: 2.5 s on a straight 10 m pipe from a 0.3 m offset, ESKF-VMPC."""
    sc = scenarios.paper_sim(pipeline=Pipeline.straight(10.0, 1.5), start_lateral=0.3, t_max=T_MAX)
    return ws.StudioConfig(method="eskf-vmpc", scenario=sc)


def _data(line) -> list:
    data = line.get_data_3d() if hasattr(line, "get_data_3d") else line.get_data()
    return [np.asarray(a, dtype=float) for a in data]


def _shown(fig) -> dict:
    """What a figure shows, Axes by Axes: titles, axis labels and limits, the visible lines (label,
    colour, style, marker, data), the visible texts and the legend's entries; and the suptitle."""
    axes = []
    for ax in fig.axes:
        lines = []
        for ln in ax.get_lines():
            if not ln.get_visible():
                continue
            label = "" if ln.get_label().startswith("_") else ln.get_label()
            data = _data(ln)
            flat = np.nan_to_num(np.concatenate([a.ravel() for a in data])) if data else np.zeros(0)
            lines.append(((label, to_hex(ln.get_color()), str(ln.get_linestyle()), str(ln.get_marker()),
                           tuple(np.round(flat[:6], 9)), len(flat)), data))
        lines.sort(key=lambda item: item[0])
        legend = ax.get_legend()
        limits = [ax.get_xlim(), ax.get_ylim()] + ([ax.get_zlim()] if ax.name == "3d" else [])
        axes.append({"title": ax.get_title(), "xlabel": ax.get_xlabel(), "ylabel": ax.get_ylabel(),
                     "limits": np.array(limits), "lines": lines,
                     "texts": sorted(t.get_text() for t in ax.texts if t.get_visible()),
                     "legend": None if legend is None else [t.get_text() for t in legend.get_texts()]})
    return {"suptitle": fig.get_suptitle(), "axes": axes}


def _assert_same(updated, fresh) -> None:
    a, b = _shown(updated), _shown(fresh)
    assert a["suptitle"] == b["suptitle"]
    assert len(a["axes"]) == len(b["axes"])
    for i, (x, y) in enumerate(zip(a["axes"], b["axes"])):
        for key in ("title", "xlabel", "ylabel", "texts", "legend"):
            assert x[key] == y[key], (i, key)
        np.testing.assert_allclose(x["limits"], y["limits"], rtol=1e-12, atol=1e-12, err_msg=f"Axes {i} limits")
        assert [k[:4] for k, _ in x["lines"]] == [k[:4] for k, _ in y["lines"]], i
        for (key, dx), (_, dy) in zip(x["lines"], y["lines"]):
            assert len(dx) == len(dy), (i, key)
            for u, v in zip(dx, dy):
                np.testing.assert_allclose(u, v, rtol=0, atol=0, equal_nan=True, err_msg=f"Axes {i}, {key[:4]}")


def _pixels(output_item) -> np.ndarray:
    return np.asarray(Image.open(io.BytesIO(base64.b64decode(output_item["data"]["image/png"]))).convert("RGB"))


def _fresh_pixels(view_type, *args) -> np.ndarray:
    """The PNG of a figure built anew for ``args`` (the same rendering as the panels')."""
    live = LiveFigure(view_type)
    live.draw(*args)
    return _pixels(live.png_output(""))


@pytest.fixture(scope="module")
def panel(config):
    return ws.MissionPanel(config)


def test_a_new_result_is_drawn_into_the_same_figure(panel):
    fig, first, png = panel.figure, panel.result, panel.output.outputs[0]
    assert panel.live.n_builds == 1 and fig.get_dpi() == 90
    panel.controls["phi_r"].value = 0.3                   # a slider release: fly, then redraw
    assert panel.result is not first and panel.result.metrics["rmse_r"] != first.metrics["rmse_r"]
    assert panel.figure is fig and panel.live.n_builds == 1 and panel.live.n_updates == 1
    assert panel.output.outputs[0]["data"]["image/png"] != png["data"]["image/png"]
    fresh = ws.mission_figure(panel.config, panel.result, panel.t_view.value)
    _assert_same(fig, fresh)
    # and it looks exactly the same, laid out as a new figure is
    pixels = _pixels(panel.output.outputs[0])
    assert np.array_equal(pixels, _fresh_pixels(ws.MissionFigure, panel.config, panel.result, panel.t_view.value))


def test_the_camera_time_slider_redraws_only_the_camera_and_the_cursors(panel):
    fig, runs, builds = panel.figure, panel.n_runs, panel.live.n_builds
    # the first move leaves the run's last row, which has no estimate: the camera legend gains an
    # entry, so the figure is laid out again; the second changes only the overlay
    for t_view, layouts in ((1.0, 1), (1.7, 0)):
        moves, laid_out = panel.live.n_moves, panel.live.n_layouts
        panel.t_view.value = t_view
        assert panel.n_runs == runs and panel.figure is fig and panel.live.n_builds == builds
        assert panel.live.n_moves == moves + 1 and panel.live.n_layouts == laid_out + layouts
        assert panel.live.view.camera.ax.get_title() == f"camera at t = {t_view:.2f} s"
        _assert_same(fig, ws.mission_figure(panel.config, panel.result, t_view))
        assert np.array_equal(_pixels(panel.output.outputs[0]),
                              _fresh_pixels(ws.MissionFigure, panel.config, panel.result, t_view))


def test_another_controller_builds_a_new_figure(panel):
    fig = panel.figure
    panel.controls["method"].value = "ibvs"                # no estimate, no bounds, no solve times
    assert panel.error is None and panel.result.controller == "ibvs"
    assert panel.figure is not fig and panel.live.n_builds == 2
    view = panel.live.view
    labels = [ln.get_label() for ln in view.feature_axes[0].get_lines()]
    assert "estimate" not in labels and "true" in labels
    assert "no MPC solves" in view.solves.ax.texts[0].get_text()
    _assert_same(panel.figure, ws.mission_figure(panel.config, panel.result, panel.t_view.value))
    rebuilt = panel.figure
    panel.controls["seed"].value = 1                       # same controller: updated again
    assert panel.figure is rebuilt and panel.live.n_builds == 2
    _assert_same(rebuilt, ws.mission_figure(panel.config, panel.result, panel.t_view.value))


def test_the_compare_panel_updates_its_figure(config):
    cp = ws.ComparePanel(config, ws.apply_control(config, "method", "eskf-pre-vmpc"))
    fig = cp.live.figure
    cp.b.controls["phi_r"].value = 0.3
    assert cp.live.figure is fig and cp.live.n_builds == 1 and cp.live.n_updates == 1
    fresh = ws.compare_figure(cp.a.config, cp.a.result, cp.b.config, cp.b.result)
    _assert_same(fig, fresh)
    a_theta = cp.live.view.axes[0]
    legend = [t.get_text() for t in a_theta.get_legend().get_texts()]
    assert legend == ["A: eskf-vmpc", "B: eskf-pre-vmpc"]
    assert np.array_equal(_pixels(cp.output.outputs[0]),
                          _fresh_pixels(ws.CompareFigure, cp.a.config, cp.a.result, cp.b.config, cp.b.result))


def test_live_figure_moves_only_a_drawn_figure():
    live = LiveFigure(ws.MissionFigure)
    assert live.figure is None
    with pytest.raises(RuntimeError, match="before the first draw"):
        live.move("show_time", 1.0)
