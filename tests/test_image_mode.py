"""Image mode: the simulator flies on rendered images read by the detector; the vision panel and figure."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from vs_lib import sim
from vs_lib.sensing.renderer import RenderParams
from vs_lib.sim import scenarios
from vs_lib.world.pipeline import Pipeline


@pytest.fixture(scope="module")
def short():
    return scenarios.paper_sim(pipeline=Pipeline.straight(10.0, 1.5), start_lateral=0.3, t_max=5.0)


def test_image_mode_flies_like_silhouette_mode_on_clean_images(short):
    sil = sim.run(short, "eskf-pre-vmpc", seed=0).metrics
    img = sim.run(short.replace(vision_mode="image"), "eskf-pre-vmpc", seed=0).metrics
    assert img["failure_reason"] in (None, sim.TIMEOUT)
    assert img["frames"] == sil["frames"] and img["frames_lost"] == 0
    # the detector reads the clean image to a fraction of a pixel: the flights are nearly the same
    assert img["rmse_r"] == pytest.approx(sil["rmse_r"], rel=0.1, abs=2e-3)
    assert img["rmse_theta"] == pytest.approx(sil["rmse_theta"], rel=0.1, abs=2e-3)


def test_unreliable_detections_deliver_nothing(short):
    garbage = dataclasses.replace(RenderParams.clean(), noise_std=0.6)
    res = sim.run(short.replace(vision_mode="image", render=garbage, t_max=2.0), "hover", seed=1)
    ev = res.log.frames_event
    assert ev.size > 10
    assert np.mean(ev != 0) > 0.8              # "not visible": the detector refused the images
    assert res.log.img_arrived.sum() < 0.2 * ev.size     # and they never reached the controller


def test_image_mode_is_deterministic(short):
    sc = short.replace(vision_mode="image", render=RenderParams.analog(), t_max=2.0)
    a = sim.run(sc, "eskf-vmpc", seed=3)
    b = sim.run(sc, "eskf-vmpc", seed=3)
    np.testing.assert_array_equal(a.log.img_chi, b.log.img_chi)
    np.testing.assert_array_equal(a.log.p, b.log.p)


def test_bad_vision_settings(short):
    with pytest.raises(ValueError, match="vision_mode must be one of"):
        short.replace(vision_mode="camera")
    with pytest.raises(ValueError, match="render must be None or a vs_lib.sensing.renderer.RenderParams"):
        short.replace(render={"noise_std": 0.1})


def test_pose_above():
    pipe = Pipeline.paper_sim_track()
    p, R = pipe.pose_above(20.0, 2.0, lateral=0.5, yaw_offset=0.1)
    q = pipe.point_at(20.0)
    h = pipe.heading_at(20.0)
    np.testing.assert_allclose(p - q, [-0.5 * math.sin(h), 0.5 * math.cos(h), 2.0], atol=1e-12)
    assert math.atan2(R[1, 0], R[0, 0]) == pytest.approx(h + 0.1)
    with pytest.raises(ValueError, match="s must be an arc length"):
        pipe.pose_above(-1.0, 2.0)


def test_vision_panel_sliders_redraw_and_flag():
    from vs_lib.widgets.vision import vision_panel
    panel = vision_panel()
    assert panel.detection.reliable and "image/png" in panel.output.outputs[0]["data"]
    png = panel.output.outputs[0]["data"]["image/png"]
    panel.sliders["noise_std"].value = 0.4
    panel.sliders["row_loss_prob"].value = 0.7
    assert panel.output.outputs[0]["data"]["image/png"] != png
    assert not panel.detection.reliable and "reliable: False" in panel.message.value
    panel.sliders["bar_amplitude"].value = 0.6
    assert panel.error is None
