"""Figures of the controllers and the baseline panel, headless (Agg): content drawn, errors shown not raised."""

from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from vs_lib import sim
from vs_lib.plots import control as pc
from vs_lib.plots import style
from vs_lib.sim import scenarios
from vs_lib.widgets import control
from vs_lib.world.pipeline import Pipeline

T_MAX = 3.0
PIPE = Pipeline.straight(12.0, 1.5)


@pytest.fixture(scope="module")
def runs():
    """3 s on a 12 m straight pipe from 0.3 m to the side, flown by both baselines and by ``truth``."""
    sc = scenarios.paper_sim(pipeline=PIPE, t_max=T_MAX, start_lateral=0.3)
    return {name: sim.run(sc, name, seed=0) for name in ("ibvs", "ibvs-mpc", "truth")}


def _line(ax, label):
    hits = [ln for ln in ax.get_lines() if ln.get_label() == label]
    assert hits, f"no line {label!r} in {[ln.get_label() for ln in ax.get_lines()]}"
    return hits[0]


# ------------------------------------------------------------------ plot_commands
def test_plot_commands_draws_the_command_and_what_the_plant_got(runs):
    log = runs["ibvs-mpc"].log
    axs = pc.plot_commands(log)
    assert len(axs) == 3 and all(a.figure is axs[0].figure for a in axs)
    assert isinstance(axs[0].figure, Figure)
    a_v, a_w, a_c = axs
    for i, name in enumerate(("x_W", "y_W", "z_W")):
        np.testing.assert_array_equal(_line(a_v, f"{name} command").get_ydata(), log.cmd_v[:, i])
    np.testing.assert_array_equal(_line(a_w, "yaw-rate command").get_ydata(), log.cmd_yaw_rate)
    for i, name in enumerate("xyz"):
        np.testing.assert_array_equal(_line(a_w, rf"$\omega_{name}$ to plant").get_ydata(), log.cmd_omega[:, i])
    np.testing.assert_array_equal(_line(a_c, "collective thrust $c$ to plant").get_ydata(), log.cmd_c)
    # the start offset (0.3 m to the left) is corrected by flying right, -y_W
    assert np.nanmin(log.cmd_v[:, 1]) < -0.05
    # thrust near the weight of the 1.5 kg vehicle
    assert 10.0 < np.nanmedian(log.cmd_c) < 20.0


def test_plot_commands_into_given_axes_and_without_a_velocity_command(runs):
    fig = Figure()
    given = fig.subplots(3, 1)
    out = pc.plot_commands(runs["ibvs"].log, ax=given)
    assert list(out) == list(given)
    with pytest.raises(ValueError, match="3 Axes"):
        pc.plot_commands(runs["ibvs"].log, ax=given[:2])
    hover = sim.run(scenarios.paper_sim(pipeline=PIPE, t_max=0.5), "hover", seed=0).log
    axs = pc.plot_commands(hover)
    assert any("no velocity command" in t.get_text() for t in axs[0].texts)
    assert not any(ln.get_label().endswith("command") for ln in axs[0].get_lines())


# ------------------------------------------------------------------ plot_solve_times
def test_plot_solve_times_marks_median_and_p95(runs):
    log = runs["ibvs-mpc"].log
    ms = log.diagnostics["solve_ms"]
    ms = ms[np.isfinite(ms)]
    assert ms.size >= 0.9 * 15 * T_MAX
    ax = pc.plot_solve_times(log)
    assert isinstance(ax.figure, Figure)
    assert sum(p.get_height() for p in ax.patches) == ms.size
    med = [ln for ln in ax.get_lines() if ln.get_label().startswith("median")][0]
    p95 = [ln for ln in ax.get_lines() if ln.get_label().startswith("95th")][0]
    assert med.get_xdata()[0] == pytest.approx(np.median(ms))
    assert p95.get_xdata()[0] == pytest.approx(np.percentile(ms, 95))
    assert med.get_xdata()[0] == pytest.approx(runs["ibvs-mpc"].metrics["mpc_solve_ms_median"])


def test_plot_solve_times_says_so_without_solves(runs):
    ax = pc.plot_solve_times(runs["ibvs"].log)            # IBVS solves nothing
    assert not ax.patches
    assert "No MPC solve times" in ax.texts[0].get_text() and "no solve_ms" in ax.texts[0].get_text()
    log = runs["ibvs-mpc"].log.truncate(len(runs["ibvs-mpc"].log.t))
    log.diagnostics["solve_ms"][:] = math.nan
    ax = pc.plot_solve_times(log)
    assert "NaN on every tick" in ax.texts[0].get_text()
    with pytest.raises(ValueError, match="bins"):
        pc.plot_solve_times(runs["ibvs-mpc"].log, bins=0)


# ------------------------------------------------------------------ plot_path_over_pipe
def test_plot_path_over_pipe_draws_the_path_in_3d(runs):
    log = runs["ibvs"].log
    ax = pc.plot_path_over_pipe(PIPE, log)
    assert ax.name == "3d" and isinstance(ax.figure, Figure)
    path = _line(ax, "vehicle")
    x, y, z = path.get_data_3d()
    np.testing.assert_allclose(np.c_[x, y, z], log.p)
    sx, sy, sz = _line(ax, "start").get_data_3d()
    np.testing.assert_allclose([sx[0], sy[0], sz[0]], log.p[0])
    # drop lines every DROP_STEP m of flown distance, from the path down to the pipe top (axis + D/2)
    drops = [ln for ln in ax.get_lines()
             if ln.get_color() == style.color("drop_line") and len(ln.get_data_3d()[0]) == 2]
    flown = np.sum(np.linalg.norm(np.diff(log.p, axis=0), axis=1))
    assert len(drops) == int(flown // pc.DROP_STEP) + 1
    for ln in drops:
        _, _, dz = ln.get_data_3d()
        assert dz[1] == pytest.approx(PIPE.points[0, 2] + 0.75) and dz[0] > dz[1]
    with pytest.raises(ValueError, match="3D Axes"):
        pc.plot_path_over_pipe(PIPE, log, ax=Figure().add_subplot())


# ------------------------------------------------------------------ baseline panel
@pytest.fixture(scope="module")
def panel():
    return control.baseline_panel(t_max=T_MAX, pipeline=PIPE)


def test_panel_runs_on_creation(panel):
    assert panel.result is not None and panel.error is None
    assert panel.result.controller == "ibvs"
    assert panel.result.metrics["sim_time_s"] == pytest.approx(T_MAX, abs=0.02)
    kinds = [o["data"].keys() for o in panel.output.outputs]
    assert "image/png" in kinds[0] and "text/html" in kinds[1]
    assert "RMSE" in panel.message.value
    assert set(panel.sliders) == {"controller", "lambda_theta", "lambda_r", "phi_theta", "phi_r",
                                  "psi_omega_xy", "wind"}
    assert panel.scenario.start_lateral == pytest.approx(0.3) and panel.scenario.pipeline is PIPE
    assert not panel.sliders["lambda_r"].disabled and panel.sliders["phi_r"].disabled


def test_panel_settings_change_the_result(panel):
    panel.sliders["controller"].value = "ibvs"
    panel.sliders["lambda_r"].value = 0.6
    slow = panel.update()
    panel.sliders["lambda_r"].value = 1.2           # observed: this already ran
    fast = panel.result
    assert fast is not slow and fast.controller == "ibvs"
    assert panel.controller.params.gain == (pytest.approx(0.6), pytest.approx(1.2))
    assert not np.allclose(fast.log.cmd_v, slow.log.cmd_v, equal_nan=True)
    # twice the rate on r: a harder first push to the right (-y_W) against the start offset
    assert np.nanmin(fast.log.cmd_v[:, 1]) < 1.5 * np.nanmin(slow.log.cmd_v[:, 1]) < 0

    panel.sliders["controller"].value = "ibvs-mpc"
    mpc = panel.result
    assert mpc.controller == "ibvs-mpc" and np.isfinite(mpc.metrics["mpc_solve_ms_median"])
    assert panel.sliders["lambda_r"].disabled and not panel.sliders["phi_r"].disabled
    panel.sliders["psi_omega_xy"].value = 5.0
    assert panel.controller.params.psi_nu[3:5] == (5.0, 5.0)
    panel.sliders["wind"].value = True
    windy = panel.result
    assert panel.scenario.name == "paper-sim-wind"
    assert np.nanmean(windy.log.wind[:, 1]) > 2.0
    panel.sliders["wind"].value = False


def test_panel_shows_a_negative_gain_instead_of_raising(panel):
    panel.sliders["controller"].value = "ibvs"
    panel.sliders["lambda_theta"].value = -0.5
    assert panel.update() is None
    assert panel.result is None and "gain must be two rates > 0" in panel.error
    assert "Cannot run" in panel.message.value
    assert "-0.5" in panel.output.outputs[0]["data"]["text/plain"]
    panel.sliders["lambda_theta"].value = 0.6
    assert panel.result is not None and panel.error is None

    panel.sliders["controller"].value = "ibvs-mpc"
    panel.sliders["phi_r"].value = -0.2
    assert panel.result is None and "phi must be finite and >= 0" in panel.error
    panel.sliders["phi_r"].value = 0.3
    assert panel.result is not None and panel.error is None


def test_panel_rejects_a_bad_time():
    with pytest.raises(ValueError, match="t_max"):
        control.BaselinePanel(t_max=0.0, run=False)
