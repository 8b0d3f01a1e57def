"""The design studio driven from code, headless: values bound through dataclasses.replace, callbacks run,
errors shown in the panel, the A/B panel re-flies only the side that changed, the animation renders."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from vs_lib.plots import animation
from vs_lib.sim import scenarios
from vs_lib.widgets import studio as ws
from vs_lib.world.pipeline import Pipeline


@pytest.fixture(scope="module")
def config():
    """A short mission: 5 s on a straight 10 m pipe from a 0.3 m offset."""
    sc = scenarios.paper_sim(pipeline=Pipeline.straight(10.0, 1.5), start_lateral=0.3, t_max=5.0)
    return ws.StudioConfig(method="eskf-vmpc", scenario=sc)


def test_replace_path_goes_through_dataclasses_replace(config):
    c2 = ws.replace_path(config, "vmpc.phi[1]", 0.3)
    assert c2.vmpc.phi == (0.2, 0.3, 0.01, 1.0) and config.vmpc.phi[1] == 1.0
    c3 = ws.replace_path(config, "scenario.camera_sensor.rate_hz", 10.0)
    assert c3.scenario.camera_sensor.rate_hz == 10.0 and c3.scenario.pipeline is config.scenario.pipeline
    assert ws.get_path(c3, "vmpc.ocp.N") == 20
    with pytest.raises(ValueError, match="camera_sensor.rate_hz .* must be <= the state"):
        ws.replace_path(config, "scenario.camera_sensor.rate_hz", 500.0)   # Scenario validates again
    with pytest.raises(ValueError, match="OcpOptions.N must be"):
        ws.replace_path(config, "vmpc.ocp.N", 0)
    with pytest.raises(ValueError, match="has no field 'nope'"):
        ws.replace_path(config, "vmpc.nope", 1)
    with pytest.raises(ValueError, match="unknown control"):
        ws.apply_control(config, "gain", 1.0)
    with pytest.raises(ValueError, match="method must be one of"):
        dataclasses.replace(config, method="pid")


def test_every_control_maps_to_its_field(config):
    cfg = config
    for key, value, check in [
        ("wind", True, lambda c: type(c.scenario.wind).__name__ == "GaussianGustParams"),
        ("sigma2", 0.01, lambda c: c.scenario.added_noise.sigma2 == 0.01 and
         c.scenario.sensor_params()[0].sigma_psi == pytest.approx(0.1) and
         c.scenario.sensor_params()[1].sigma2_chi == 0.0),          # the paper's placement: not on chi
        ("noise_on", "state+chi", lambda c: c.scenario.added_noise.placement == "state+chi"),
        ("camera_hz", 30.0, lambda c: c.scenario.camera_sensor.rate_hz == 30.0),
        ("p_dropout", 0.2, lambda c: c.scenario.camera_sensor.p_dropout == 0.2),
        ("phi_theta", 0.5, lambda c: c.vmpc.phi[0] == 0.5),
        ("N", 10, lambda c: c.vmpc.ocp.N == 10),
        ("tp", 0.05, lambda c: c.vmpc.ocp.tp == 0.05),
        ("R1_chi", 0.3, lambda c: c.eskf.R1[:2] == (0.3, 0.3)),
        ("t_max", 7.0, lambda c: c.scenario.t_max == 7.0),
        ("seed", 3, lambda c: c.seed == 3),
        ("method", "ibvs", lambda c: c.method == "ibvs"),
    ]:
        new = ws.apply_control(cfg, key, value)
        assert check(new), key
    # the two noise controls compose in either order
    both = ws.apply_control(ws.apply_control(cfg, "noise_on", "state+chi"), "sigma2", 0.001)
    assert both.scenario.sensor_params()[1].sigma2_chi == 0.001
    other = ws.apply_control(ws.apply_control(cfg, "sigma2", 0.001), "noise_on", "state+chi")
    assert other.scenario.added_noise == both.scenario.added_noise


def test_mission_panel_reruns_on_a_slider_and_redraws(config):
    p = ws.MissionPanel(config)
    assert p.error is None and p.n_runs == 1 and p.progress.value == 1.0
    first = p.result
    kinds = [set(o["data"]) for o in p.output.outputs]
    assert "image/png" in kinds[0] and "text/html" in kinds[1]
    p.controls["phi_r"].value = 0.3                       # what a front-end slider change does
    assert p.n_runs == 2 and p.result is not first
    assert p.config.vmpc.phi[1] == 0.3
    assert p.result.metrics["rmse_r"] != first.metrics["rmse_r"]
    assert "RMSE" in p.message.value


def test_camera_time_slider_redraws_without_flying(config):
    p = ws.MissionPanel(config)
    runs, draws, res = p.n_runs, p.n_draws, p.result
    png = p.output.outputs[0]["data"]["image/png"]
    p.t_view.value = 1.5
    assert p.n_runs == runs and p.result is res
    assert p.n_draws == draws + 1 and p.output.outputs[0]["data"]["image/png"] != png


def test_invalid_setting_shows_its_message_in_the_panel(config):
    p = ws.MissionPanel(config)
    p.controls["camera_hz"].value = 120.0                 # faster than the 100 Hz state rate
    assert p.result is None and "camera_sensor.rate_hz" in p.error
    assert "Cannot run" in p.message.value and "must be &lt;= the state" in p.message.value
    assert "camera_sensor.rate_hz" in p.output.outputs[0]["data"]["text/plain"]
    assert p.progress.bar_style == "danger"
    p.controls["camera_hz"].value = 15.0                  # and it recovers
    assert p.error is None and p.result is not None
    p.controls["phi_theta"].value = -0.2
    assert "phi must be finite and >= 0" in p.error


def test_compare_panel_flies_only_the_changed_side(config):
    cp = ws.ComparePanel(config, dataclasses.replace(config, method="eskf-pre-vmpc"))
    ra, rb = cp.a.result, cp.b.result
    assert ra.controller == "eskf-vmpc" and rb.controller == "eskf-pre-vmpc"
    rows = dict(cp.rows())
    assert "|" in rows["RMSE r"] and rows["method"] == "eskf-vmpc  |  eskf-pre-vmpc"
    cp.b.controls["camera_hz"].value = 5.0
    assert cp.a.result is ra and cp.b.result is not rb and cp.b.n_runs == 2
    assert cp.b.config.scenario.camera_sensor.rate_hz == 5.0
    assert "image/png" in cp.output.outputs[0]["data"]
    cp.a.controls["camera_hz"].value = 140.0
    assert "Cannot run A" in cp.message.value


def test_flight_animation_renders_frames(config):
    res = config.run()
    anim = animation.flight_animation(res, config.scenario, fps=5.0, speed=2.0, max_frames=6)
    assert 2 <= len(anim.frame_ticks) <= 6
    assert np.all(np.diff(anim.frame_ticks) > 0)
    html = anim.to_jshtml()
    assert "<script" in html and html.count("data:image/png;base64") >= len(anim.frame_ticks)
    with pytest.raises(ValueError, match="fps"):
        animation.flight_animation(res, config.scenario, fps=0.0)


def test_progress_callback_of_the_runner(config):
    seen = []
    config.run(progress=lambda t, t_max: seen.append((t, t_max)))
    assert len(seen) >= 5 and seen[-1] == (5.0, 5.0)
    assert all(b == 5.0 for _, b in seen) and [a for a, _ in seen] == sorted(a for a, _ in seen)
    with pytest.raises(ValueError, match="progress must be None or a callable"):
        from vs_lib import sim
        sim.run(config.scenario, "hover", progress=3)
