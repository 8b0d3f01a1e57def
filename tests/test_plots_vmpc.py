"""Figures of the VMPC and the VMPC panel, headless (Agg): content drawn, errors shown not raised."""

from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from vs_lib import sim
from vs_lib.controllers.ocp import OcpOptions
from vs_lib.controllers.vmpc import VMPCController, build_vmpc_ocp
from vs_lib.controllers.vmpc_problem import VMPCParams
from vs_lib.model import state as S
from vs_lib.plots import vmpc as pv
from vs_lib.sim import scenarios
from vs_lib.widgets import vmpc
from vs_lib.world.pipeline import Pipeline, Segment

T_MAX = 3.0
T_SOLVES = (0.5, 1.2)


@pytest.fixture(scope="module")
def recorded():
    """3 s of ESKF-PRE-VMPC on a straight pipe from 0.3 m to the side, horizons kept at 0.5 s and 1.2 s."""
    sc = scenarios.paper_sim(pipeline=Pipeline.straight(15.0, 1.5), start_lateral=0.3, t_max=T_MAX)
    rec = pv.HorizonRecorder(VMPCController(prediction=True), times=T_SOLVES)
    return sc, rec, sim.run(sc, rec, seed=0)


def test_recorder_flies_like_the_controller_and_keeps_the_horizons(recorded):
    sc, rec, res = recorded
    assert res.controller == "eskf-pre-vmpc"
    plain = sim.run(sc, VMPCController(prediction=True), seed=0)
    np.testing.assert_array_equal(plain.log.p, res.log.p)            # recording changes nothing
    assert [round(h.t, 2) for h in rec.horizons] == list(T_SOLVES)
    h = rec.horizons[0]
    N = VMPCParams().ocp.N
    assert h.X.shape == (N + 1, S.NX) and h.U.shape == (N, S.NU) and h.tp == 0.1
    assert h.p.shape == (9,) and h.p[7] == sc.v_hd                  # v_hd of Eq. (23)
    k = int(np.argmin(np.abs(res.log.t - h.t)))
    # the horizon starts at the estimate the solve got, close to the truth
    assert abs(h.X[0, S.THETA] - res.log.diagnostics["chi_hat_theta"][k]) < 1e-12
    assert abs(h.X[0, S.R] - res.log.chi_true[k, 1]) < 0.01
    err = pv.horizon_error(h, res.log)
    assert err["error"].shape[1] == 4 and len(err["t"]) == N + 1       # 0.5 s + 2 s horizon < 3 s
    assert np.all(err["rms"] < [0.01, 0.02, 0.1, 0.1])


def test_plot_horizon_draws_prediction_truth_and_references(recorded):
    sc, rec, res = recorded
    h = rec.horizons[1]
    axs = pv.plot_horizon(h, res.log)
    assert len(axs) == 4 and isinstance(axs[0].figure, Figure)
    pred = [ln for ln in axs[1].get_lines() if ln.get_label() == "predicted at the solve"][0]
    np.testing.assert_allclose(pred.get_xdata(), h.t + 0.1 * np.arange(h.X.shape[0]))
    np.testing.assert_allclose(pred.get_ydata(), h.X[:, S.R])
    th = [ln for ln in axs[0].get_lines() if ln.get_label() == "predicted at the solve"][0]
    np.testing.assert_allclose(th.get_ydata(), h.X[:, S.THETA] - math.pi / 2)
    flown = [ln for ln in axs[2].get_lines() if "flown" in ln.get_label()][0]
    t = flown.get_xdata()
    assert t.min() >= h.t - 0.5 - 1e-9 and t.max() <= h.t + 2.0 + 1e-9
    refs = {round(float(ln.get_ydata()[0]), 6) for ln in axs[2].get_lines() if ln.get_label() == "reference"}
    assert refs == {sc.v_hd}
    assert any(ln.get_label() == "estimate (ESKF)" for ln in axs[0].get_lines())


def test_plot_horizon_of_an_ocp_without_a_log():
    sc = scenarios.paper_sim(pipeline=Pipeline.straight(15.0, 1.5))
    ocp = build_vmpc_ocp(VMPCParams(ocp=OcpOptions(N=8, tp=0.1, rti_iterations=5)), sc)
    with pytest.raises(ValueError, match="no solution yet"):
        pv.plot_horizon(ocp)
    x0 = np.zeros(S.NX)
    x0[S.THETA], x0[S.R] = math.pi / 2, 0.15
    ocp.solve(x0, np.r_[np.zeros(5), 2.27, 2.27, 0.5, 0.0], u_guess=np.array([0, 0, 0, 14.7]))
    axs = pv.plot_horizon(ocp, t_solve=2.0)
    pred = [ln for ln in axs[1].get_lines() if ln.get_label() == "predicted at the solve"][0]
    assert pred.get_xdata()[0] == 2.0 and len(pred.get_xdata()) == 9
    with pytest.raises(ValueError, match="Horizon or a LeastSquaresOcp"):
        pv.plot_horizon("not a horizon")
    with pytest.raises(ValueError, match="4 Axes"):
        pv.plot_horizon(ocp, ax=[Figure().add_subplot()])


def test_plot_inputs_draws_commands_and_bounds(recorded):
    _, rec, res = recorded
    axs = pv.plot_inputs(res.log, bounds=rec.controller.ocp, hover_thrust=14.715)
    a_w, a_c = axs
    rates = [ln for ln in a_w.get_lines() if ln.get_label().startswith(r"$\omega")]
    assert len(rates) == 3
    np.testing.assert_allclose(rates[0].get_ydata(), res.log.cmd_omega[:, 0])
    c = [ln for ln in a_c.get_lines() if ln.get_label() == "$c$"][0]
    np.testing.assert_allclose(c.get_ydata(), res.log.cmd_c)
    levels = {round(float(ln.get_ydata()[0]), 6) for ln in a_w.get_lines() if ln.get_linestyle() == "--"
              and len(ln.get_ydata()) == 2}
    assert {1.5, -1.5, 1.0, -1.0} <= levels                          # VMPCParams.w_max
    assert any(ln.get_label().startswith("bounds") for ln in a_c.get_lines())
    assert len(pv.plot_inputs(res.log)[0].get_lines()) >= 3          # without bounds
    with pytest.raises(ValueError, match="bounds must be"):
        pv.plot_inputs(res.log, bounds=(np.zeros(3), np.ones(3)))


def test_plot_solve_times_over_t(recorded):
    _, _, res = recorded
    ax = pv.plot_solve_times_over_t(res.log, budget_ms=10.0)
    dots = ax.get_lines()[0]
    ms = res.log.diagnostics["solve_ms"]
    assert len(dots.get_xdata()) == np.isfinite(ms).sum() > 250       # a solve on (nearly) every tick
    assert "median" in ax.get_title()
    empty = pv.plot_solve_times_over_t(sim.Log.allocate(3))
    assert "no MPC solves" in empty.texts[0].get_text()


def test_plot_height_profile_on_a_slope():
    pipe = Pipeline.from_segments([Segment(length=3.0), Segment(length=4.0, slope_deg=8.0)], D=1.5)
    sc = scenarios.paper_sim(pipeline=pipe, t_max=4.0)
    res = sim.run(sc, VMPCController(prediction=True), seed=0)
    axs = pv.plot_height_profile(res.log, pipe, rho_d=sc.rho_d, height_d=sc.start_height, label="run")
    a_h, a_rho = axs
    assert a_rho.get_shared_x_axes().joined(a_h, a_rho) or a_rho.bbox.bounds == a_h.bbox.bounds  # a twin
    h = [ln for ln in a_h.get_lines() if ln.get_label() == "run: height above axis"][0]
    np.testing.assert_allclose(h.get_xdata(), res.log.s)
    np.testing.assert_allclose(h.get_ydata(), res.log.height)
    rho = [ln for ln in a_rho.get_lines() if "centre row" in ln.get_label()][0]
    np.testing.assert_allclose(rho.get_ydata(), res.log.rho_true)
    assert any("rho_d" in ln.get_label() for ln in a_rho.get_lines())
    assert sum(ln.get_gid() == "joint" for ln in a_h.get_lines()) == 1
    assert {t.get_text() for t in a_h.texts} == {"level", "+8°"}
    # a pair of Axes: a second run overlays without new joints
    pv.plot_height_profile(res.log, pipe, ax=axs, label="again", color="k")
    assert sum(ln.get_gid() == "joint" for ln in a_h.get_lines()) == 1
    assert sum("height above axis" in ln.get_label() for ln in a_h.get_lines()) == 2


# ---------------------------------------------------------------- the panel
@pytest.fixture(scope="module")
def panel():
    return vmpc.vmpc_panel(t_max=2.0)


def _png(panel):
    return [o for o in panel.output.outputs if "image/png" in o["data"]]


def test_panel_runs_and_redraws_on_a_slider(panel):
    assert panel.error is None and panel.result is not None
    assert panel.result.controller == "eskf-pre-vmpc" and len(_png(panel)) == 1
    assert "RMSE" in panel.message.value
    first = panel.result
    panel.sliders["phi_r"].value = 0.3
    assert panel.result is not first and panel.params.phi[:2] == (0.2, 0.3)
    assert not np.array_equal(panel.result.log.p, first.log.p)
    panel.sliders["prediction"].value = False
    assert panel.result.controller == "eskf-vmpc"
    panel.sliders["psi_scale"].value = 2.0
    np.testing.assert_allclose(panel.params.psi, (0.1, 0.1, 0.02))
    panel.sliders["prediction"].value = True
    panel.sliders["phi_r"].value = 1.0
    panel.sliders["psi_scale"].value = 1.0


@pytest.mark.parametrize("key,value,match", [
    ("N", 0, "N must be a whole number >= 1"),
    ("phi_r", -0.2, "phi must be finite and >= 0"),
    ("psi_scale", -0.5, "psi must be finite and >= 0"),
    ("tp", 0.0, "OcpOptions.tp must be a finite number in (0, inf) s, got 0.0"),
])
def test_panel_shows_invalid_values(panel, key, value, match):
    old = panel.sliders[key].value
    panel.sliders[key].value = value                 # observe -> update(); must not raise
    try:
        assert panel.result is None and match in panel.error
        assert "Cannot run" in panel.message.value and _png(panel) == []
        assert match in panel.output.outputs[0]["data"]["text/plain"]
    finally:
        panel.sliders[key].value = old
    assert panel.error is None and panel.result is not None


def test_panel_rejects_bad_t_max():
    with pytest.raises(ValueError, match="t_max"):
        vmpc.VmpcPanel(t_max=0.0, run=False)
