"""Behaviour of the exact pipe view (vs_lib.sensing.silhouette), its drawing and the camera panel."""

import math

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from vs_lib import plots, widgets
from vs_lib.model.camera import Camera
from vs_lib.model.features import FeatureRows, line_feature
from vs_lib.model.geometry import rotation_wb
from vs_lib.sensing.silhouette import PipeView, observe_cylinder

D = 1.5                      # pipe diameter, m (Table II, simulation)
R = D / 2
P0 = np.array([0.0, 0.0, R])  # pipe on the ground along world x
AXIS = np.array([1.0, 0.0, 0.0])
H = 2.4                      # body height above the axis, m


@pytest.fixture
def cam():
    return Camera.paper_sim()


def view_at(cam, lateral=0.0, height=H, psi=(0.0, 0.0, 0.0), **kw):
    p_WB = np.array([0.0, lateral, R + height])
    return observe_cylinder(cam, p_WB, rotation_wb(psi), P0, AXIS, kw.pop("D", D), kw.pop("rows", None))


def camera_height_above_axis(cam, height=H):
    """Level attitude: the camera centre sits t_BC[2] above the body origin."""
    return height + cam.t_BC[2]


def test_centred_level_gives_desired_feature(cam):
    v = view_at(cam)
    assert isinstance(v, PipeView)
    np.testing.assert_allclose(v.chi, [math.pi / 2, 0.0], atol=1e-12)
    assert abs(v.eta1[0]) < 1e-12 and abs(v.eta2[0]) < 1e-12
    # The midline points lie on the two feature rows, left edge left of right edge.
    yc, yf = FeatureRows.for_camera(cam).normalized(cam)
    assert v.eta1[1] == yc and v.eta2[1] == yf
    assert np.all(v.edge_x[:, 0] < v.edge_x[:, 1])
    assert v.visible


def test_edges_are_the_image_lines_of_the_contours(cam):
    v = view_at(cam, lateral=0.4, psi=(0.05, -0.08, 0.2))
    yc, yf = FeatureRows.for_camera(cam).normalized(cam)
    for row, y in enumerate((yc, yf)):
        for side in range(2):
            assert abs(v.edges[side] @ [v.edge_x[row, side], y, 1.0]) < 1e-12
    np.testing.assert_allclose(v.eta1, [v.edge_x[0].mean(), yc], atol=1e-15)
    np.testing.assert_allclose(v.chi, line_feature(v.eta1, v.eta2), atol=0)


@pytest.mark.parametrize("lateral", [-0.6, -0.2, 0.3, 0.8])
def test_lateral_offset_gives_r_of_right_sign_and_size(cam, lateral):
    v = view_at(cam, lateral=lateral)
    # Body +y is to the left; the camera x axis is body -y, so a vehicle to the
    # left of the pipe (lateral > 0) sees it on the right of the image: r > 0.
    assert np.sign(v.chi[1]) == np.sign(lateral)
    assert abs(v.chi[0] - math.pi / 2) < 1e-12   # level, yaw 0: still vertical
    # Projection of the axis itself: seen from the camera the axis lies at
    # world y = -lateral, i.e. camera x = +lateral (camera x = -world y), at depth h.
    h = camera_height_above_axis(cam)
    (x_axis, _), _ = cam.project(P0, np.array([0.0, lateral, R + H]), np.eye(3))
    assert x_axis == pytest.approx(lateral / h, rel=1e-12)
    # The silhouette's midline is not the axis's projection: the two grazing
    # rays leave at gamma -+ delta from the optical axis (gamma = atan(lateral/h),
    # delta = asin(R/d)), and the mean of their tangents exceeds tan(gamma).
    d = math.hypot(lateral, h)
    gamma, delta = math.atan(lateral / h), math.asin(R / d)
    r_exact = 0.5 * (math.tan(gamma + delta) + math.tan(gamma - delta))
    assert v.chi[1] == pytest.approx(r_exact, rel=1e-12)
    assert abs(v.chi[1]) > abs(x_axis)
    assert abs(v.chi[1]) == pytest.approx(abs(x_axis), rel=0.15)


@pytest.mark.parametrize("yaw", [-0.4, -0.1, 0.15, 0.5])
def test_yaw_turns_theta_away_from_pi_over_2(cam, yaw):
    # Level camera over a horizontal pipe: the pipe is parallel to the image
    # plane, both edges and the midline are parallel to its image, whose
    # direction turns by -yaw (nose left, the pipe's far end leans right).
    v = view_at(cam, psi=(0.0, 0.0, yaw))
    assert v.chi[0] == pytest.approx(math.pi / 2 - yaw, abs=1e-12)
    assert np.sign(math.pi / 2 - v.chi[0]) == np.sign(yaw)
    # A far end that leans right: eta2 (front row) right of eta1 for yaw > 0.
    assert np.sign(v.eta2[0] - v.eta1[0]) == np.sign(yaw)


@pytest.mark.parametrize("height", [1.5, H, 6.0])
def test_width_from_straight_above_matches_grazing_rays(cam, height):
    # Directly above the axis, level: on the centre row (y = 0) the image plane
    # cut is the plane normal to the axis, where the two occluding rays graze
    # the circle at the half-angle asin(R/d) from the optical axis.
    v = view_at(cam, height=height)
    d = camera_height_above_axis(cam, height)
    rho_exact = 2 * cam.fu * math.tan(math.asin(R / d))
    assert v.rho == pytest.approx(rho_exact, rel=1e-12)
    # The edges are parallel in the image, so the front row sees the same width.
    assert v.rho_f == pytest.approx(rho_exact, rel=1e-12)


@pytest.mark.parametrize("height", [1.5, H, 6.0, 20.0])
def test_depth_from_width_recovers_distance_to_axis(cam, height):
    # Eq. (6) z = fu D / rho with rho = 2 fu R / sqrt(d^2 - R^2) gives exactly
    # z = sqrt(d^2 - R^2): the width of the pipe is measured between the
    # tangent points, which lie nearer than the axis. Relative to d the error
    # is 1 - sqrt(1 - q) with q = (R/d)^2, which lies in [q/2, q] for q in
    # [0, 1]: about 5 % at the paper's 2.4 m over a 1.5 m pipe, 0.07 % at 20 m.
    v = view_at(cam, height=height)
    d = camera_height_above_axis(cam, height)
    np.testing.assert_allclose(v.z, math.sqrt(d**2 - R**2), rtol=1e-12)
    q = (R / d) ** 2
    err = (d - v.z) / d
    assert np.all(err >= q / 2) and np.all(err <= q)


def test_out_of_view_is_not_visible(cam):
    far = view_at(cam, lateral=4.0)          # pipe beyond the right image border
    assert not far.visible
    assert np.all(np.isfinite(far.chi))      # the lines are still defined
    up = view_at(cam, psi=(math.pi, 0.0, 0.0))  # upside down: pipe behind the camera
    assert np.all(up.edge_depth < 0)
    assert not up.visible


def test_camera_inside_pipe_raises(cam):
    with pytest.raises(ValueError, match="inside the pipe"):
        view_at(cam, height=0.3)


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), float("inf"), "1.5", None])
def test_bad_diameter_raises(cam, bad):
    with pytest.raises(ValueError, match=r"D \(pipe diameter\) must be a finite number > 0 m"):
        view_at(cam, D=bad)


@pytest.mark.parametrize("kwargs, name", [
    (dict(p_WB=[0.0, 0.0]), "p_WB"),
    (dict(R_WB=np.eye(2)), "R_WB"),
    (dict(R_WB=2 * np.eye(3)), "R_WB"),
    (dict(p0=[0.0, 0.0, np.nan]), "p0"),
    (dict(axis=[0.0, 0.0, 0.0]), "axis"),
    (dict(rows=(240.0, 48.0)), "rows"),
])
def test_bad_inputs_name_the_parameter(cam, kwargs, name):
    args = dict(p_WB=[0.0, 0.0, R + H], R_WB=np.eye(3), p0=P0, axis=AXIS, D=D, rows=None)
    args.update(kwargs)
    with pytest.raises(ValueError, match=name):
        observe_cylinder(cam, **args)


def test_view_is_frozen(cam):
    v = view_at(cam)
    with pytest.raises(ValueError):
        v.chi[0] = 0.0
    with pytest.raises(AttributeError):
        v.rho = 1.0


def test_draw_camera_view_returns_axes_in_image_pixels(cam):
    v = view_at(cam, lateral=0.3, psi=(0.0, 0.0, 0.2))
    ax = plots.draw_camera_view(v, cam, title="test")
    try:
        x0, x1 = ax.get_xlim()
        y0, y1 = ax.get_ylim()
        assert x0 < 0 < cam.width < x1
        assert y0 > cam.height > 0 > y1          # v grows downwards, like an image
        assert ax.get_title() == "test"
        labels = {l.get_label() for l in ax.get_lines()}
        assert {"pipe edges", "midline", "feature rows"} <= labels
        text = " ".join(t.get_text() for t in ax.texts)
        assert "theta" in text and r"\rho_f" in text
        # Edges are clipped to the image rectangle.
        edge = next(l for l in ax.get_lines() if l.get_label() == "pipe edges")
        u, vv = edge.get_data()
        assert np.all((u >= -1e-9) & (u <= cam.width + 1e-9) & (vv >= -1e-9) & (vv <= cam.height + 1e-9))
    finally:
        plt.close(ax.figure)


def test_camera_panel_redraws_headless():
    panel = widgets.camera_panel()
    assert set(panel.sliders) == {"lateral", "height", "yaw", "roll", "pitch"}
    assert all(not s.continuous_update for s in panel.sliders.values())
    before = panel.view
    np.testing.assert_allclose(before.chi, [math.pi / 2, 0.0], atol=1e-12)
    assert panel.output.outputs and "image/png" in panel.output.outputs[0]["data"]
    png_before = panel.output.outputs[0]["data"]["image/png"]

    panel.sliders["lateral"].value = 0.5
    panel.update()
    assert panel.view is not before
    assert panel.view.chi[1] > 0.1
    assert panel.error is None and panel.message.value == ""
    assert panel.output.outputs[0]["data"]["image/png"] != png_before
    assert plt.get_fignums() == []   # the panel leaves no pyplot figures behind


def test_camera_panel_shows_error_instead_of_raising():
    panel = widgets.camera_panel()
    panel.sliders["height"].value = 0.5       # below the radius 0.75 m: camera inside the pipe
    panel.update()                            # must not raise
    assert panel.view is None
    assert "inside the pipe" in panel.error
    assert "inside the pipe" in panel.message.value
    (out,) = panel.output.outputs
    assert "inside the pipe" in out["data"]["text/plain"]
    # Back to a valid height: the view returns.
    panel.sliders["height"].value = 2.0
    assert panel.view is not None and panel.error is None


def test_camera_panel_warns_when_out_of_view():
    panel = widgets.camera_panel()
    panel.sliders["lateral"].value = 3.0
    assert panel.view is not None and not panel.view.visible
    assert "not fully in view" in panel.message.value
    assert "image/png" in panel.output.outputs[0]["data"]
