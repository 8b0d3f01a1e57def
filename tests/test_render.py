"""Behaviour of the synthetic camera image (vs_lib.sensing.renderer)."""

import math

import numpy as np
import pytest

from vs_lib.model.camera import Camera
from vs_lib.model.features import FeatureRows
from vs_lib.sensing.renderer import LOST_BLACK, RenderParams, render
from vs_lib.sensing.silhouette import FULL, observe_pipeline
from vs_lib.sim.scenarios import height_for_width
from vs_lib.world.pipeline import Pipeline

RHO_D = 300.0        # desired apparent width that sets the flying height, px
EDGE_TOL_PX = 1.5    # rendered silhouette vs the exact one on the feature rows, px


def pose(pipe, cam, s, lateral=0.0, yaw=0.0, roll=0.0, pitch=0.0, height_scale=1.0):
    """Body pose over station ``s``: offset sideways, yawed and tilted relative to the pipe."""
    h = height_for_width(cam, pipe.D, RHO_D) * height_scale
    return pipe.pose_above(s, h, lateral=lateral, yaw_offset=yaw, roll=roll, pitch=pitch)


def pipe_mask_edges(img, row, threshold):
    """Edge u positions (px) on an image row of a binary pipe/ground split at ``threshold``."""
    m = np.flatnonzero(img[int(row)] > threshold)
    return np.array([m[0] - 0.5, m[-1] + 0.5])


def flat_params():
    """No texture, so a fixed threshold separates the pipe (even its dark limb) from the ground."""
    return RenderParams(texture_contrast=0.0)


def threshold(params):
    ground = params.ground_albedo * (params.ambient + (1 - params.ambient) * params.light_dir[2])
    limb = params.pipe_albedo * params.ambient
    assert limb > ground
    return 0.5 * (ground + limb)


@pytest.mark.parametrize("camera_name", ["paper_sim", "crazyflie"])
@pytest.mark.parametrize("preset", ["clean", "analog"])
def test_image_shape_dtype_range(camera_name, preset):
    cam = getattr(Camera, camera_name)()
    pipe = Pipeline.paper_sim_track() if camera_name == "paper_sim" else Pipeline.cf_straight()
    s = 0.5 * pipe.length
    p, R = pose(pipe, cam, s)
    img = render(cam, p, R, pipe, s, getattr(RenderParams, preset)(), np.random.default_rng(0), t=0.3)
    assert img.shape == (cam.height, cam.width)
    assert img.dtype == np.float32
    assert np.all(np.isfinite(img)) and img.min() >= 0.0 and img.max() <= 1.0


# straight level, straight with yaw and tilt, the left curve (segment 3), the right curve
# (segment 5), the curved downhill (segment 7), an uphill slope with pitch
EDGE_POSES = [
    dict(s=4.0),
    dict(s=5.0, lateral=0.3, yaw=0.3, roll=0.05, pitch=-0.04),
    dict(s=20.0, lateral=-0.2, yaw=-0.2),
    dict(s=36.0, lateral=0.25, yaw=0.15, roll=-0.03),
    dict(s=52.0, yaw=0.25, pitch=0.05, height_scale=1.2),
    dict(s=12.0, lateral=-0.3, yaw=-0.35, height_scale=0.85),
]


@pytest.mark.parametrize("kw", EDGE_POSES)
def test_pipe_edges_match_the_exact_silhouette(track, cam, kw):
    rows = FeatureRows.for_camera(cam)
    a, b = track.pieces()
    s = kw.pop("s")
    p, R = pose(track, cam, s, **kw)
    params = flat_params()
    img = render(cam, p, R, track, s, params)
    truth = observe_pipeline(cam, p, R, a, b, track.D, rows)
    assert truth.status == FULL
    u_true = cam.fu * truth.edge_x + cam.cu           # [row, side]
    for k, row in enumerate((rows.center, rows.front)):
        u = pipe_mask_edges(img, row, threshold(params))
        np.testing.assert_allclose(u, u_true[k], atol=EDGE_TOL_PX)


def test_edges_on_the_small_bend(cam):
    """The small vehicle's camera over the 100 deg bend."""
    cf = Camera.crazyflie()
    pipe = Pipeline.cf_bend()
    rows = FeatureRows.for_camera(cf)
    a, b = pipe.pieces()
    params = flat_params()
    for s in (2.2, 2.5, 2.8):
        p, R = pose(pipe, cf, s, lateral=0.02, yaw=0.1)
        img = render(cf, p, R, pipe, s, params)
        truth = observe_pipeline(cf, p, R, a, b, pipe.D, rows)
        assert truth.status == FULL
        u_true = cf.fu * truth.edge_x + cf.cu
        for k, row in enumerate((rows.center, rows.front)):
            np.testing.assert_allclose(pipe_mask_edges(img, row, threshold(params)), u_true[k], atol=EDGE_TOL_PX)


def test_finer_pieces_on_the_small_bend():
    """With ``max_piece_length`` the bend is drawn from finer pieces, matching an exact view of the same pieces."""
    cf = Camera.crazyflie()
    pipe = Pipeline.cf_bend()
    rows = FeatureRows.for_camera(cf)
    piece = 0.02
    a, b = pipe.pieces(piece)
    params = flat_params()
    s = 2.5
    p, R = pose(pipe, cf, s, yaw=-0.1)
    img = render(cf, p, R, pipe, s, params, max_piece_length=piece)
    u_true = cf.fu * observe_pipeline(cf, p, R, a, b, pipe.D, rows).edge_x + cf.cu
    for k, row in enumerate((rows.center, rows.front)):
        np.testing.assert_allclose(pipe_mask_edges(img, row, threshold(params)), u_true[k], atol=EDGE_TOL_PX)
    with pytest.raises(ValueError, match="max_piece_length"):
        render(cf, p, R, pipe, s, params, max_piece_length=0.0)


def test_pipe_is_brighter_than_the_ground(track, cam):
    rows = FeatureRows.for_camera(cam)
    a, b = track.pieces()
    s = 20.0
    p, R = pose(track, cam, s, lateral=0.2, yaw=0.2)
    img = render(cam, p, R, track, s, RenderParams.clean())
    u = cam.fu * observe_pipeline(cam, p, R, a, b, track.D, rows).edge_x[0] + cam.cu
    row = img[int(rows.center)]
    inside = row[int(u[0]) + 2:int(u[1]) - 1]
    outside = np.concatenate([row[:int(u[0]) - 1], row[int(u[1]) + 2:]])
    assert inside.min() > np.median(outside)
    assert inside.mean() > outside.mean() + 0.25


def test_pipe_looks_round(track, cam):
    """Lambertian shading: the grey level varies smoothly across the pipe, brightest inside."""
    rows = FeatureRows.for_camera(cam)
    a, b = track.pieces()
    s = 4.0
    p, R = pose(track, cam, s)
    img = render(cam, p, R, track, s, RenderParams.clean())
    u = cam.fu * observe_pipeline(cam, p, R, a, b, track.D, rows).edge_x[0] + cam.cu
    row = img[int(rows.center), int(u[0]) + 2:int(u[1]) - 1]
    assert row.max() - row.min() > 0.15
    assert 10 < int(np.argmax(row)) < row.size - 10
    assert np.abs(np.diff(row)).max() < 0.02


def test_texture_seed_changes_the_ground_only(track, cam):
    s = 4.0
    p, R = pose(track, cam, s)
    a = render(cam, p, R, track, s, RenderParams.clean(texture_seed=1))
    b = render(cam, p, R, track, s, RenderParams.clean(texture_seed=2))
    assert np.array_equal(a[:, 350:550], b[:, 350:550])      # the pipe
    assert not np.array_equal(a[:, :200], b[:, :200])         # the ground


def test_noise_and_artifacts_are_seeded(track, cam):
    s = 30.0
    p, R = pose(track, cam, s, yaw=0.1)
    params = RenderParams.analog()
    a = render(cam, p, R, track, s, params, np.random.default_rng(7), t=0.2)
    b = render(cam, p, R, track, s, params, np.random.default_rng(7), t=0.2)
    c = render(cam, p, R, track, s, params, np.random.default_rng(8), t=0.2)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)


def test_clean_render_needs_no_rng_and_is_deterministic(track, cam):
    s = 30.0
    p, R = pose(track, cam, s)
    assert np.array_equal(render(cam, p, R, track, s, RenderParams.clean()),
                          render(cam, p, R, track, s, RenderParams.clean(), np.random.default_rng(1)))


def test_gaussian_noise_level(track, cam):
    s = 4.0
    p, R = pose(track, cam, s)
    clean = render(cam, p, R, track, s, RenderParams.clean())
    noisy = render(cam, p, R, track, s, RenderParams(noise_std=0.05), np.random.default_rng(0))
    diff = (noisy - clean)[(clean > 0.2) & (clean < 0.8)]
    assert abs(float(diff.std()) - 0.05) < 0.003


def test_rolling_bars_move_with_time(track, cam):
    s = 4.0
    p, R = pose(track, cam, s)
    params = RenderParams(bar_amplitude=0.2, bar_period_px=100.0, bar_speed_px_s=50.0)
    clean = render(cam, p, R, track, s, RenderParams.clean())
    a = render(cam, p, R, track, s, params, t=0.0)
    b = render(cam, p, R, track, s, params, t=1.0)          # moved by half a period
    gain_a = (a / clean)[:, 400].astype(float)
    gain_b = (b / clean)[:, 400].astype(float)
    assert gain_a.max() == pytest.approx(1.2, abs=0.01) and gain_a.min() == pytest.approx(0.8, abs=0.01)
    np.testing.assert_allclose(gain_a - 1.0, -(gain_b - 1.0), atol=1e-3)


@pytest.mark.parametrize("fill", ["previous", "black"])
def test_lost_rows(track, cam, fill):
    s = 4.0
    p, R = pose(track, cam, s, yaw=0.3)
    clean = render(cam, p, R, track, s, RenderParams.clean())
    img = render(cam, p, R, track, s, RenderParams(row_loss_prob=0.3, row_loss_fill=fill), np.random.default_rng(3))
    changed = ~np.all(img == clean, axis=1)
    assert 0.2 < changed.mean() < 0.4
    if fill == LOST_BLACK:
        assert np.all(img[changed] == 0.0)
    else:
        # each changed row repeats the last received one (or is black at the top)
        for v in np.flatnonzero(changed):
            src = v - 1
            while src >= 0 and changed[src]:
                src -= 1
            expected = clean[src] if src >= 0 else 0.0
            assert np.array_equal(img[v], np.broadcast_to(expected, img[v].shape))


def test_salt_and_pepper_share(track, cam):
    s = 4.0
    p, R = pose(track, cam, s)
    img = render(cam, p, R, track, s, RenderParams(salt_pepper_prob=0.02), np.random.default_rng(0))
    white, black = np.mean(img == 1.0), np.mean(img == 0.0)
    assert white == pytest.approx(0.01, abs=0.002) and black == pytest.approx(0.01, abs=0.002)


def test_motion_blur_softens_vertical_edges(track, cam):
    s = 4.0
    p, R = pose(track, cam, s)
    sharp = render(cam, p, R, track, s, RenderParams.clean())
    blurred = render(cam, p, R, track, s, RenderParams(motion_blur_px=9))
    assert np.abs(np.diff(blurred[240])).max() < 0.5 * np.abs(np.diff(sharp[240])).max()
    vertical = render(cam, p, R, track, s, RenderParams(motion_blur_px=9, motion_blur_dir="vertical"))
    # the pipe runs along the columns: a vertical blur hardly changes its edges
    assert np.abs(np.diff(vertical[240])).max() > 0.8 * np.abs(np.diff(sharp[240])).max()


@pytest.mark.parametrize("field, value", [
    ("texture_seed", -1), ("texture_seed", 1.5), ("texture_scale", 0.0), ("texture_scale", 50.0),
    ("texture_contrast", 1.5), ("ground_albedo", -0.1), ("pipe_albedo", 2.0), ("ambient", math.nan),
    ("light_dir", (0.0, 0.0, 2.0)), ("light_dir", (0.0, 0.0, -1.0)), ("light_dir", (1.0, 0.0)),
    ("motion_blur_px", -1), ("motion_blur_px", 2.5), ("motion_blur_px", 100), ("motion_blur_dir", "diagonal"),
    ("noise_std", -0.01), ("salt_pepper_prob", 1.1), ("row_loss_prob", -0.5), ("row_loss_fill", "white"),
    ("bar_amplitude", 1.0), ("bar_period_px", 0.0), ("bar_speed_px_s", math.inf),
])
def test_invalid_params_raise_naming_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        RenderParams(**{field: value})


def test_invalid_render_inputs_raise(track, cam):
    s = 4.0
    p, R = pose(track, cam, s)
    with pytest.raises(ValueError, match="s_hint"):
        render(cam, p, R, track, -1.0, RenderParams.clean())
    with pytest.raises(ValueError, match="rng"):
        render(cam, p, R, track, s, RenderParams.analog())
    with pytest.raises(ValueError, match="R_WB"):
        render(cam, p, 2.0 * R, track, s, RenderParams.clean())
    with pytest.raises(ValueError, match="p_WB"):
        render(cam, p[:2], R, track, s, RenderParams.clean())
    with pytest.raises(ValueError, match="params"):
        render(cam, p, R, track, s, None)
