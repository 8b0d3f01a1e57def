"""Figures of the simulator and the simulator panel, headless (Agg): content drawn, errors shown not raised."""

from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402

from vs_lib import plots, sim, widgets, world
from vs_lib.model.geometry import rotation_wb
from vs_lib.sensing.sensors import CameraSensorParams
from vs_lib.sim import scenarios
from vs_lib.world.pipeline import Pipeline, Segment

T_MAX = 4.0


@pytest.fixture(scope="module")
def short():
    """The paper's set-up on a 12 m straight pipe, 4 s of flight."""
    return scenarios.paper_sim(pipeline=Pipeline.straight(12.0, 1.5), t_max=T_MAX)


@pytest.fixture(scope="module")
def noisy_run(short):
    """Latency, noise, dropouts and outliers, in the paper's wind."""
    sc = short.replace(camera_sensor=CameraSensorParams(latency_s=0.03, sigma2_chi=0.001, p_dropout=0.2,
                                                        p_outlier=0.2),
                       wind=world.GaussianGust.paper().params)
    res = sim.run(sc, "truth", seed=3)
    assert res.metrics["frames_lost"] > 0 and res.metrics["frames_outlier"] > 0
    return res


def _n_lines(ax):
    return sum(np.isfinite(np.asarray(line.get_xydata(), dtype=float)).all(axis=1).any() for line in ax.lines)


# ------------------------------------------------------------------ draw_pipeline_view
def test_pipeline_view_on_a_curve_draws_edges_midline_and_annotations():
    pipe = Pipeline.from_segments([Segment(length=6.0), Segment(length=8.0, turn_deg=40.0)], D=1.5)
    sc = scenarios.paper_sim(pipeline=pipe)
    s = 7.0
    p = pipe.point_at(s) + np.array([0.0, 0.0, sc.start_height])
    R = rotation_wb([0.0, 0.0, pipe.heading_at(s)])
    ax = plots.draw_pipeline_view(sc.camera, p, R, pipe, sc.rows, n_rows=40, measured_chi=[math.pi / 2 + 0.1, 0.05],
                                  title="curve")
    labels = [line.get_label() for line in ax.lines]
    for want in ("pipe edges", "midline (every row)", "feature rows", r"image centre ($\chi_d$)",
                 r"$\chi$ line through $\eta_1, \eta_2$", r"measured $\chi$"):
        assert want in labels, want
    edges = [line for line in ax.lines if line.get_color() == plots.style.color("silhouette")]
    assert len(edges) == 2
    u = edges[0].get_xdata()
    assert len(u) == 40 and np.isfinite(u).sum() >= 30
    # the pipe bends in view: its edge is not a straight image line
    v = edges[0].get_ydata()
    ok = np.isfinite(u)
    fit = np.polyval(np.polyfit(v[ok], u[ok], 1), v[ok])
    assert np.max(np.abs(fit - u[ok])) > 1.0
    texts = " ".join(t.get_text() for t in ax.texts)
    assert r"$\rho$ = " in texts and r"$\rho_f$ = " in texts and "measured" in texts
    assert ax.collections                       # the pipe body
    assert ax.get_ylim()[0] > ax.get_ylim()[1]  # v down
    assert ax.get_title() == "curve"


def test_pipeline_view_without_the_pipe_says_so():
    pipe = Pipeline.straight(12.0, 1.5)
    sc = scenarios.paper_sim(pipeline=pipe)
    p = np.array([6.0, 8.0, 3.0])                 # far to the side
    ax = plots.draw_pipeline_view(sc.camera, p, np.eye(3), pipe, sc.rows)
    assert "detection: none" in ax.texts[0].get_text()


def test_pipeline_view_rejects_bad_arguments():
    pipe = Pipeline.straight(12.0, 1.5)
    sc = scenarios.paper_sim(pipeline=pipe)
    with pytest.raises(ValueError, match="n_rows"):
        plots.draw_pipeline_view(sc.camera, [1, 0, 3], np.eye(3), pipe, sc.rows, n_rows=1)
    with pytest.raises(ValueError, match="measured_chi"):
        plots.draw_pipeline_view(sc.camera, [1, 0, 3], np.eye(3), pipe, sc.rows, measured_chi=[1.0])


# ------------------------------------------------------------------ features, timing, wind
def test_plot_features_shows_truth_deliveries_and_lost_frames(noisy_run):
    log, m = noisy_run.log, noisy_run.metrics
    axs = plots.plot_features(log)
    assert len(axs) == 2 and axs[0].figure is axs[1].figure
    labels = [line.get_label() for a in axs for line in a.lines]
    assert any(lbl.startswith(r"$\theta - \pi/2$ true") for lbl in labels)
    assert any(lbl.startswith(r"$r$ delivered") for lbl in labels)
    assert f"lost frame ({m['frames_lost']})" in labels
    assert f"outlier frame ({m['frames_outlier']})" in labels
    delivered = [line for line in axs[1].lines if line.get_label().startswith(r"$r$ delivered")][0]
    assert len(delivered.get_xdata()) == int((log.img_arrived & np.isfinite(log.img_chi).all(axis=1)).sum())
    # one Axes: both quantities on it
    ax = plots.plot_features(log, ax=plots.style.new_axes((6, 3)))
    assert _n_lines(ax) >= 4


def test_plot_timing_has_all_lanes_and_pairs_deliveries_with_captures(noisy_run):
    log = noisy_run.log
    ax = plots.plot_timing(log, 1.0, 1.5, latency_s=0.03)
    labels = [t.get_text() for t in ax.get_yticklabels()]
    assert labels[0] == "physics 500 Hz" and labels[1].startswith("state + controller 100")
    assert labels[2].startswith("camera capture 15")
    vlines = [c for c in ax.collections if isinstance(c, LineCollection)]
    n_segments = sum(len(c.get_segments()) for c in vlines)
    n_ticks = np.sum((log.t >= 1.0 - 1e-9) & (log.t <= 1.5 + 1e-9))
    assert n_segments >= 250 + n_ticks        # physics grid + ticks + frames
    arrows = [t for t in ax.texts if getattr(t, "arrow_patch", None) is not None]
    n_deliv = np.sum(log.img_arrived & (log.t >= 1.0 - 1e-9) & (log.t <= 1.5 + 1e-9))
    assert len(arrows) == n_deliv > 0
    # a capture never arrives before the latency has passed
    for a in arrows:
        (t_cap, _), (t_del, _) = a.xyann, a.xy
        assert t_del >= t_cap + 0.03 - 1e-9
    # too dense a grid is only named
    ax = plots.plot_timing(log, 0.0, 3.0)
    assert any("too dense" in t.get_text() for t in ax.texts)
    with pytest.raises(ValueError, match="t0 < t1"):
        plots.plot_timing(log, 1.0, 1.0)


def test_plot_wind_draws_the_components(noisy_run):
    ax = plots.plot_wind(noisy_run.log)
    labels = [line.get_label() for line in ax.lines]
    assert sum(lbl.startswith(("x_W", "y_W", "z_W", "speed")) for lbl in labels) == 4
    y = [line for line in ax.lines if line.get_label().startswith("y_W")][0]
    assert 2.0 < np.nanmean(y.get_ydata()) < 4.0


# ------------------------------------------------------------------ simulator panel
@pytest.fixture(scope="module")
def panel(short):
    return widgets.simulator_panel(base=short, t_max=3.0)


def test_panel_runs_on_creation(panel):
    assert panel.result is not None and panel.error is None
    assert panel.result.metrics["sim_time_s"] == pytest.approx(3.0, abs=0.02)
    kinds = [o["data"].keys() for o in panel.output.outputs]
    assert "image/png" in kinds[0] and "text/html" in kinds[1]
    assert "done" in panel.message.value
    assert set(panel.sliders) == {"wind", "camera_rate", "sigma2", "dropout", "outlier", "seed"}
    assert panel.button.description == "Run" and not panel.button.disabled


def test_panel_settings_change_the_result(panel):
    for k, v in (("wind", 0.0), ("camera_rate", 15.0), ("sigma2", 0.0), ("dropout", 0.0), ("outlier", 0.0)):
        panel.sliders[k].value = v
    clean = panel.update()
    assert clean.metrics["frames_lost"] == 0
    arrived = clean.log.img_arrived
    np.testing.assert_allclose(clean.log.img_chi[arrived], clean.log.chi_true[arrived], atol=0.02)

    panel.sliders["dropout"].value = 0.5
    panel.sliders["sigma2"].value = 0.01
    panel.sliders["outlier"].value = 0.2
    bad = panel.update()
    assert bad is panel.result and bad.metrics["frames_lost"] > 5
    assert bad.metrics["frames_outlier"] > 0
    err = bad.log.img_chi[bad.log.img_arrived] - bad.log.chi_true[bad.log.img_arrived]
    assert np.nanstd(err[:, 1]) > 0.05
    assert panel.scenario.camera_sensor.p_dropout == 0.5

    panel.sliders["wind"].value = 3.0
    windy = panel.update()
    assert np.nanmean(windy.log.wind[:, 1]) > 2.0
    panel.sliders["camera_rate"].value = 30.0
    fast = panel.update()
    assert fast.metrics["frames"] == pytest.approx(2 * bad.metrics["frames"], abs=2)


def test_panel_shows_an_invalid_camera_rate_instead_of_raising(panel):
    panel.sliders["camera_rate"].value = 120.0
    assert panel.update() is None
    assert panel.result is None and "must be <=" in panel.error
    assert "Cannot run" in panel.message.value
    assert "120" in panel.output.outputs[0]["data"]["text/plain"]
    assert not panel.button.disabled
    panel.sliders["camera_rate"].value = 15.0
    assert panel.update() is not None and panel.error is None


def test_panel_rejects_bad_construction_arguments(short):
    with pytest.raises(ValueError, match="t_max"):
        widgets.SimulatorPanel(base=short, t_max=0.0, run=False)
    with pytest.raises(ValueError, match="base"):
        widgets.SimulatorPanel(base="paper", run=False)
