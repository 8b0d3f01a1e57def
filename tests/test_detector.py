"""Behaviour of the image detector (vs_lib.sensing.detector) on rendered and on garbage images."""

import math

import numpy as np
import pytest

from vs_lib.model.camera import Camera
from vs_lib.model.features import FeatureRows
from vs_lib.sensing.detector import (
    BAD_WIDTH,
    FEW_INLIERS,
    NO_PIPE,
    NOT_PARALLEL,
    Detection,
    DetectorParams,
    detect,
)
from vs_lib.sensing.renderer import LOST_BLACK, RenderParams, render
from vs_lib.sensing.silhouette import FULL, NONE, PARTIAL, observe_pipeline
from vs_lib.sim.scenarios import height_for_width
from vs_lib.world.pipeline import Pipeline

RHO_D = 300.0          # desired apparent width that sets the flying height, px
THETA_TOL = 0.01       # |theta error| on clean images, rad
R_TOL = 0.01           # |r error| on clean images (normalized)
RHO_TOL_PX = 2.0       # |rho error|, |rho_f error| on clean images, px
EDGE_TOL_PX = 1.5      # edges on the feature rows, px
MIN_FLAGGED = 0.9      # share of garbage images that must be flagged unreliable
WRONG_THETA, WRONG_R = 0.03, 0.03   # a reliable "full" chi off by more than this is "confident wrong"
MAX_CONFIDENT_WRONG = 0.05          # largest share of confident-wrong frames on degraded images


def pose(pipe, cam, s, lateral=0.0, yaw=0.0, roll=0.0, pitch=0.0, height_scale=1.0):
    h = height_for_width(cam, pipe.D, RHO_D) * height_scale
    return pipe.pose_above(s, h, lateral=lateral, yaw_offset=yaw, roll=roll, pitch=pitch)


def truth_and_detection(cam, pipe, s, params=RenderParams.clean(), seed=0, det_params=None, piece=None, **kw):
    rows = FeatureRows.for_camera(cam)
    a, b = pipe.pieces() if piece is None else pipe.pieces(piece)
    p, R = pose(pipe, cam, s, **kw)
    img = render(cam, p, R, pipe, s, params, np.random.default_rng(seed), t=0.1 * seed, max_piece_length=piece)
    return (observe_pipeline(cam, p, R, a, b, pipe.D, rows),
            detect(img, cam, rows, pipe.D, det_params or DetectorParams()))


def confident_wrong(truth, det) -> bool:
    if not (det.reliable and det.view.status == FULL):
        return False
    if truth.status != FULL:
        return True
    err = np.abs(det.view.chi - truth.chi)
    return bool(err[0] > WRONG_THETA or err[1] > WRONG_R)


def assert_close_to_truth(truth, det, cam):
    assert truth.status == FULL
    assert det.reliable and det.reason == "" and det.view.status == FULL
    v = det.view
    assert abs(v.chi[0] - truth.chi[0]) < THETA_TOL
    assert abs(v.chi[1] - truth.chi[1]) < R_TOL
    assert abs(v.rho - truth.rho) < RHO_TOL_PX and abs(v.rho_f - truth.rho_f) < RHO_TOL_PX
    np.testing.assert_allclose(cam.fu * v.edge_x, cam.fu * truth.edge_x, atol=EDGE_TOL_PX)
    np.testing.assert_allclose(v.eta1, truth.eta1, atol=EDGE_TOL_PX / cam.fu)
    np.testing.assert_allclose(v.eta2, truth.eta2, atol=EDGE_TOL_PX / cam.fu)
    np.testing.assert_allclose(v.z, truth.z, rtol=0.01)


POSES = [
    dict(s=4.0),
    dict(s=5.0, lateral=0.3, yaw=0.3, roll=0.05, pitch=-0.04),
    dict(s=20.0, lateral=-0.2, yaw=-0.2),                    # left curve
    dict(s=36.0, lateral=0.25, yaw=0.15, roll=-0.03),        # right curve
    dict(s=52.0, yaw=0.25, pitch=0.05, height_scale=1.2),    # curved downhill
    dict(s=12.0, lateral=-0.3, yaw=-0.35, height_scale=0.85),  # uphill
]


@pytest.mark.parametrize("kw", POSES)
def test_clean_images_give_the_exact_feature(track, cam, kw):
    kw = dict(kw)
    truth, det = truth_and_detection(cam, track, kw.pop("s"), **kw)
    assert_close_to_truth(truth, det, cam)
    assert det.n_inliers.min() >= DetectorParams().min_inliers
    for pts in det.edges_px:
        assert pts.ndim == 2 and pts.shape[1] == 2
    # the boundary lines pass through the edges on the feature rows
    rows = FeatureRows.for_camera(cam)
    u = cam.fu * det.view.edge_x + cam.cu
    for side in (0, 1):
        for k, v in enumerate((rows.center, rows.front)):
            assert abs(det.lines_px[side] @ [u[k, side], v, 1.0]) < 1e-6
            assert abs(np.polyval(det.curves_px[side], v) - u[k, side]) < 1e-6


@pytest.mark.parametrize("noise", [0.05, 0.1])
def test_noisy_images_still_give_the_feature(track, cam, noise):
    for seed, kw in enumerate(POSES[:3]):
        kw = dict(kw)
        truth, det = truth_and_detection(cam, track, kw.pop("s"), RenderParams(noise_std=noise), seed=seed, **kw)
        assert_close_to_truth(truth, det, cam)


def test_analog_images_give_the_feature(track, cam):
    for seed, kw in enumerate(POSES):
        kw = dict(kw)
        truth, det = truth_and_detection(cam, track, kw.pop("s"), RenderParams.analog(), seed=seed, **kw)
        assert_close_to_truth(truth, det, cam)


SMOOTH_PIECE_M = 0.02   # axis pieces fine enough for the tight small bend to look smooth, m


@pytest.mark.parametrize("pipe_name, s", [("cf_straight", 1.5), ("cf_bend", 2.2), ("cf_bend", 2.5),
                                          ("cf_bend", 2.8)])
def test_small_vehicle_camera(pipe_name, s):
    """On the 100 deg bend the boundaries are visibly curved (the quadratic fits take them)."""
    cf = Camera.crazyflie()
    pipe = getattr(Pipeline, pipe_name)()
    truth, det = truth_and_detection(cf, pipe, s, lateral=0.02, yaw=0.1, piece=SMOOTH_PIECE_M)
    assert_close_to_truth(truth, det, cf)


def test_darker_pipe_with_pipe_brighter_false(track, cam):
    params = RenderParams(pipe_albedo=0.1, ground_albedo=0.7, texture_contrast=0.2)
    truth, det = truth_and_detection(cam, track, 20.0, params, det_params=DetectorParams(pipe_brighter=False),
                                     yaw=0.1)
    assert_close_to_truth(truth, det, cam)
    _, det_wrong_polarity = truth_and_detection(cam, track, 20.0, params, yaw=0.1)
    assert not (det_wrong_polarity.reliable and det_wrong_polarity.view.status == FULL)


def test_detection_is_reproducible(track, cam):
    rows = FeatureRows.for_camera(cam)
    p, R = pose(track, cam, 30.0, yaw=0.1)
    img = render(cam, p, R, track, 30.0, RenderParams.analog(), np.random.default_rng(0))
    d1 = detect(img, cam, rows, track.D, rng=np.random.default_rng(5))
    d2 = detect(img, cam, rows, track.D, rng=np.random.default_rng(5))
    assert isinstance(d1, Detection)
    np.testing.assert_array_equal(d1.view.chi, d2.view.chi)
    np.testing.assert_array_equal(d1.edges_px[0], d2.edges_px[0])
    d3 = detect(img, cam, rows, track.D)
    d4 = detect(img, cam, rows, track.D)
    np.testing.assert_array_equal(d3.view.chi, d4.view.chi)


# ------------------------------------------------------------------ garbage
N_GARBAGE = 20


def assert_flagged(dets):
    flagged = [not d.reliable for d in dets]
    assert np.mean(flagged) >= MIN_FLAGGED
    for d in dets:
        if not d.reliable:
            assert d.reason in (NO_PIPE, FEW_INLIERS, NOT_PARALLEL, BAD_WIDTH)
            assert d.view.status == NONE and np.all(np.isnan(d.view.chi)) and math.isnan(d.view.rho)
            assert np.all(np.isnan(d.view.edge_x))


@pytest.mark.parametrize("kind", ["uniform", "gaussian"])
def test_pure_noise_is_flagged(cam, kind):
    rows = FeatureRows.for_camera(cam)
    rng = np.random.default_rng(11)
    dets = []
    for _ in range(N_GARBAGE):
        if kind == "uniform":
            img = rng.random((cam.height, cam.width), dtype=np.float32)
        else:
            img = np.clip(0.5 + 0.2 * rng.standard_normal((cam.height, cam.width)), 0, 1).astype(np.float32)
        dets.append(detect(img, cam, rows, 1.5, rng=rng))
    assert_flagged(dets)
    assert sum(d.reliable and d.view.status == FULL for d in dets) == 0


def test_image_without_pipe_is_flagged(track, cam):
    """The vehicle 8 m beside the pipe: textured ground only, with and without noise."""
    rows = FeatureRows.for_camera(cam)
    rng = np.random.default_rng(12)
    dets = []
    for k in range(N_GARBAGE):
        s = float(rng.uniform(2.0, track.length - 2.0))
        p, R = pose(track, cam, s, lateral=8.0, yaw=float(rng.uniform(-0.5, 0.5)))
        # four ground textures, five images each (a new texture is a 2048^2 FFT filter: about 1 s), at 20 places
        params = RenderParams(texture_seed=k // 5, texture_contrast=float(rng.uniform(0.2, 0.6)),
                              noise_std=float(rng.choice([0.0, 0.05, 0.1])))
        img = render(cam, p, R, track, s, params, rng)
        dets.append(detect(img, cam, rows, track.D, rng=rng))
    assert_flagged(dets)
    assert sum(d.reliable and d.view.status == FULL for d in dets) == 0


@pytest.mark.parametrize("level", [0.0, 0.5, 1.0])
def test_blank_image_is_no_pipe(cam, level):
    rows = FeatureRows.for_camera(cam)
    det = detect(np.full((cam.height, cam.width), level, dtype=np.float32), cam, rows, 1.5)
    assert not det.reliable and det.reason == NO_PIPE and det.view.status == NONE


def test_lost_rows_never_give_a_confident_wrong_answer(track, cam):
    """70 % of the rows black and heavy noise: correct, or flagged; never confidently wrong."""
    rng = np.random.default_rng(13)
    params = RenderParams(row_loss_prob=0.7, row_loss_fill=LOST_BLACK, noise_std=0.15, salt_pepper_prob=0.01)
    wrong = 0
    for k in range(N_GARBAGE):
        s = float(rng.uniform(2.0, track.length - 2.0))
        truth, det = truth_and_detection(cam, track, s, params, seed=k, lateral=float(rng.uniform(-0.3, 0.3)),
                                         yaw=float(rng.uniform(-0.3, 0.3)))
        wrong += confident_wrong(truth, det)
    assert wrong / N_GARBAGE <= MAX_CONFIDENT_WRONG


def test_very_noisy_images_are_correct_or_flagged(track, cam):
    rng = np.random.default_rng(14)
    wrong = 0
    for k in range(N_GARBAGE):
        s = float(rng.uniform(2.0, track.length - 2.0))
        truth, det = truth_and_detection(cam, track, s, RenderParams(noise_std=0.3, salt_pepper_prob=0.05), seed=k,
                                         yaw=float(rng.uniform(-0.3, 0.3)))
        wrong += confident_wrong(truth, det)
    assert wrong / N_GARBAGE <= MAX_CONFIDENT_WRONG


def test_pipe_partly_out_of_the_image(track, cam):
    """Lateral offsets that push one edge out of the image: never "full"; a "partial" edge is right."""
    for lateral in (1.6, 2.2, -2.0):
        truth, det = truth_and_detection(cam, track, 4.0, lateral=lateral)
        assert truth.status == PARTIAL
        assert det.view.status != FULL
        if det.view.status == PARTIAL:
            assert det.reliable
            seen = np.isfinite(det.view.edge_x)
            assert seen.any()
            np.testing.assert_allclose(cam.fu * det.view.edge_x[seen], cam.fu * truth.edge_x[seen],
                                       atol=EDGE_TOL_PX)


# ------------------------------------------------------- synthetic shapes
def stripe_image(cam, left, right, ground=0.2, pipe=0.8):
    """A bright region between the curves u = left(v) and u = right(v)."""
    v, u = np.mgrid[0:cam.height, 0:cam.width]
    return np.where((u >= left(v)) & (u <= right(v)), pipe, ground).astype(np.float32)


def test_non_parallel_boundaries_are_flagged(cam):
    rows = FeatureRows.for_camera(cam)
    img = stripe_image(cam, lambda v: 300 + 0.0 * v, lambda v: 400 + 0.8 * v)
    det = detect(img, cam, rows, 1.5)
    assert not det.reliable and det.reason == NOT_PARALLEL


def test_narrow_stripe_is_an_implausible_width(cam):
    rows = FeatureRows.for_camera(cam)
    img = stripe_image(cam, lambda v: 400 + 0.0 * v, lambda v: 410 + 0.0 * v)
    det = detect(img, cam, rows, 1.5)
    assert not det.reliable and det.reason == BAD_WIDTH
    wide = detect(stripe_image(cam, lambda v: 300 + 0.0 * v, lambda v: 600 + 0.0 * v), cam, rows, 1.5)
    assert wide.reliable and wide.view.status == FULL
    assert wide.view.rho == pytest.approx(300.0, abs=1.0)
    assert wide.view.chi[0] == pytest.approx(math.pi / 2, abs=1e-3)


# ------------------------------------------------------------ bad input
@pytest.mark.parametrize("field, value", [
    ("blur_sigma_px", -1.0), ("band_half_rows", 5), ("band_half_rows", 1.5), ("n_fit_bands", 2),
    ("band_margin_px", -1), ("grad_threshold", 0.0), ("peaks_per_row", 0), ("ransac_iterations", 0),
    ("inlier_tol_px", 0.0), ("max_bend_px", -1.0), ("refine_iterations", 11), ("min_inliers", 2),
    ("min_inliers", 100), ("min_inliers_near_row", 50), ("near_row_px", 0.0), ("max_angle_deg", 0.0),
    ("max_angle_deg", 91.0), ("min_width_px", 0.0), ("max_width_px", 10.0), ("max_width_ratio", 0.5),
    ("lost_row_level", 1.0), ("pipe_brighter", "yes"), ("seed", -1), ("grad_threshold", math.nan),
])
def test_invalid_params_raise_naming_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        DetectorParams(**{field: value})


def test_invalid_inputs_raise(cam):
    rows = FeatureRows.for_camera(cam)
    good = np.zeros((cam.height, cam.width), dtype=np.float32)
    with pytest.raises(ValueError, match="image"):
        detect(np.zeros((10, 10), dtype=np.float32), cam, rows, 1.5)
    with pytest.raises(ValueError, match="image"):
        detect(good.astype(np.uint8), cam, rows, 1.5)
    with pytest.raises(ValueError, match="D"):
        detect(good, cam, rows, -1.0)
    with pytest.raises(ValueError, match="rng"):
        detect(good, cam, rows, 1.5, rng=3)
    with pytest.raises(ValueError, match="params"):
        detect(good, cam, rows, 1.5, params={"seed": 1})
    with pytest.raises(ValueError, match="rows"):
        detect(good, cam, FeatureRows(center=900.0, front=10.0), 1.5)
