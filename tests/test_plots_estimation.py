"""Figures of the estimates and the ESKF panel, headless (Agg): content drawn, errors shown not raised."""

from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.collections import PolyCollection  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from vs_lib import sim
from vs_lib.analysis.errors import estimate_rmse
from vs_lib.controllers.ground_truth import EstimatingTruthController
from vs_lib.plots import estimation as pe
from vs_lib.sim import scenarios
from vs_lib.widgets import estimation

T_MAX = 4.0


@pytest.fixture(scope="module")
def runs():
    """4 s of the paper's set-up with sigma^2 = 0.01, flown with the ESKF-PRE and with holding."""
    sc = scenarios.paper_sim(sigma2=0.01, t_max=T_MAX)
    return {mode: sim.run(sc, EstimatingTruthController(mode), seed=0) for mode in ("eskf-pre", "hold")}


def _bands(ax):
    return [c for c in ax.collections if isinstance(c, PolyCollection)]


def test_diagnostics_carry_the_variances(runs):
    dg = runs["eskf-pre"].log.diagnostics
    for key in ("chi_hat_theta", "chi_hat_r", "P_theta", "P_r", *(f"d_hat_{i}" for i in range(5))):
        assert key in dg
    started = np.isfinite(dg["chi_hat_r"])
    assert started.sum() > 100
    assert np.all(dg["P_theta"][started] > 0) and np.all(dg["P_r"][started] > 0)
    assert np.all(np.isnan(runs["hold"].log.diagnostics["P_r"]))


def test_plot_estimate_draws_truth_frames_estimate_and_band(runs):
    log = runs["eskf-pre"].log
    ax = pe.plot_estimate(log)
    assert ax.figure is not None
    labels = [ln.get_label() for ln in ax.get_lines()]
    assert any("true" in s for s in labels) and any(s.startswith("frames (") for s in labels)
    est = [ln for ln in ax.get_lines() if ln.get_label().startswith("estimate (RMSE")][0]
    np.testing.assert_allclose(est.get_ydata(), log.diagnostics["chi_hat_r"])
    n_frames = int((log.img_arrived & log.img_reliable).sum())
    assert n_frames >= 0.9 * 15 * T_MAX
    assert len(_bands(ax)) == 1
    # the estimate beats the noisy frames (sigma^2 = 0.01 -> frame RMSE about 0.1)
    rm = estimate_rmse(log)
    assert rm.n > 100 and rm.r < 0.1 and rm.theta < 0.1
    ax_th = pe.plot_estimate(log, channel="theta")
    th = [ln for ln in ax_th.get_lines() if ln.get_label().startswith("estimate")][0]
    np.testing.assert_allclose(th.get_ydata(), log.diagnostics["chi_hat_theta"] - math.pi / 2)


def test_hold_mode_has_no_band_and_zero_disturbance(runs):
    log = runs["hold"].log
    ax = pe.plot_estimate(log, channel="theta")
    assert _bands(ax) == []
    axs = pe.plot_disturbance(log)
    d_lines = [ln for a in axs for ln in a.get_lines() if ln.get_label().startswith("$\\hat d")]
    assert len(d_lines) == 5
    assert all(np.nanmax(np.abs(ln.get_ydata())) == 0.0 for ln in d_lines)


def test_plot_disturbance_one_or_two_axes(runs):
    log = runs["eskf-pre"].log
    axs = pe.plot_disturbance(log)
    assert len(axs) == 2 and len(axs[0].get_lines()) >= 2 and len(axs[1].get_lines()) >= 3
    ax = pe.plot_disturbance(log, ax=Figure().add_subplot())
    assert sum(ln.get_label().startswith("$\\hat d") for ln in ax.get_lines()) == 5
    started = np.isfinite(log.diagnostics["chi_hat_r"])
    for i in range(5):
        d = log.diagnostics[f"d_hat_{i}"][started]
        assert np.all(np.isfinite(d)) and np.any(d != 0.0)


def test_covariance_band_and_bad_input():
    t = np.linspace(0, 1, 11)
    var = np.full(11, 0.04)
    var[:3] = np.nan
    ax = pe.plot_covariance_band(t, np.zeros(11), var, label="x")
    (band,) = _bands(ax)
    ys = np.concatenate([p.vertices[:, 1] for p in band.get_paths()])
    assert np.isclose(ys.max(), 0.4) and np.isclose(ys.min(), -0.4)      # 2 sigma = 2 * 0.2
    with pytest.raises(ValueError, match="var must be >= 0"):
        pe.plot_covariance_band(t, np.zeros(11), -np.ones(11))
    with pytest.raises(ValueError, match="one length"):
        pe.plot_covariance_band(t, np.zeros(10), np.ones(11))
    with pytest.raises(ValueError, match="channel must be one of"):
        pe.plot_estimate(sim.Log.allocate(3), channel="rho")
    with pytest.raises(ValueError, match="EstimatingTruthController"):
        pe.plot_estimate(sim.Log.allocate(3))


# ------------------------------------------------------------------ panel
@pytest.fixture(scope="module")
def panel():
    return estimation.eskf_panel(t_max=3.0)


def _png(panel):
    (out,) = panel.output.outputs
    return out["data"].get("image/png")


def test_panel_runs_and_reacts_to_a_slider(panel):
    assert panel.error is None and panel.result is not None and _png(panel)
    assert all(getattr(w, "continuous_update", False) is False for k, w in panel.sliders.items() if k != "mode")
    before = panel.rmse
    assert "RMSE" in panel.message.value
    panel.sliders["mode"].value = "hold"          # observed: runs by itself
    # (with the paper's placement the frames are exact, so holding them is the better chi estimate here)
    assert panel.result.controller == "truth+hold" and panel.rmse.r != before.r
    panel.sliders["mode"].value = "eskf-pre"
    panel.sliders["R1_scale"].value = 10.0
    assert panel.params.R1[0] == pytest.approx(1.0)
    res = panel.update()
    assert res is panel.result and panel.rmse != before and _png(panel)
    # the noise goes on the state measurement (the paper's placement) unless asked for on chi too
    assert panel.build_scenario().sensor_params()[1].sigma2_chi == 0.0
    panel.sliders["noise_on"].value = "state+chi"
    assert panel.build_scenario().sensor_params()[1].sigma2_chi == pytest.approx(0.01)
    frames = panel.result.log.img_arrived & panel.result.log.img_reliable
    assert np.any(panel.result.log.img_chi[frames, 1] != panel.result.log.chi_true[frames, 1])


def test_panel_shows_an_invalid_setting(panel):
    panel.sliders["R1_scale"].value = 0.5            # R1 below R0 on the velocity entries
    assert panel.result is None and panel.rmse is None
    assert "R1 must be >= R0" in panel.error and "R1 must be &gt;= R0" in panel.message.value
    (out,) = panel.output.outputs
    assert "R1 must be >= R0" in out["data"]["text/plain"] and "image/png" not in out["data"]
    panel.sliders["R1_scale"].value = 1.0
    assert panel.error is None and panel.result is not None
