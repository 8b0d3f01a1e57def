"""The vision model against brute-force ray casting, and the sensor model's statistics."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vs_lib.model import geometry
from vs_lib.model.camera import Camera
from vs_lib.model.features import FeatureRows
from vs_lib.sensing import silhouette
from vs_lib.sensing.sensors import (
    EVENT_LOST,
    EVENT_OK,
    EVENT_OUTLIER,
    NOISE_ON_STATE,
    NOISE_ON_STATE_AND_CHI,
    CameraSensor,
    CameraSensorParams,
    MeasurementNoise,
    StateSensor,
    StateSensorParams,
)


def _arc_pieces(radius_of_curvature, length, n, z=0.0):
    """Axis pieces of a pipe along +x that curves left with the given radius (inf: straight)."""
    s = np.linspace(-length / 2, length / 2, n + 1)
    if math.isinf(radius_of_curvature):
        pts = np.column_stack([s, 0 * s, 0 * s + z])
    else:
        ang = s / radius_of_curvature
        pts = np.column_stack([radius_of_curvature * np.sin(ang), radius_of_curvature * (1 - np.cos(ang)),
                               0 * s + z])
    return pts[:-1], pts[1:]


def _ray_cast_edges(cam, p_WB, R_WB, a, b, radius, y, n=4000):
    """Leftmost and rightmost normalized x on row y whose ray hits any finite cylinder piece."""
    p_WC, R_WC = cam.pose_in_world(p_WB, R_WB)
    u = np.linspace(0, cam.width, n)
    x = (u - cam.cu) / cam.fu
    dirs = np.column_stack([x, np.full(n, y), np.ones(n)]) @ R_WC.T        # (n, 3) in W
    # Every ray of row y lies in the plane through the camera centre spanned by (1, 0, 0) and (0, y, 1)
    # (camera frame), of normal (0, -1, y). A hit point is within sqrt((L/2)^2 + radius^2) of its piece's
    # midpoint, so a piece farther than that from the plane (plus 1 mm for rounding) cannot be hit: leaving
    # those out gives the same hits for a fraction of the work (most of the 512 pieces are far from the row).
    n_W = R_WC @ np.array([0.0, -1.0, y]) / math.hypot(1.0, y)
    reach = np.sqrt((0.5 * np.linalg.norm(b - a, axis=1)) ** 2 + radius**2) + 1e-3
    near = np.abs((0.5 * (a + b) - p_WC) @ n_W) <= reach
    a, b = a[near], b[near]
    axis = b - a
    L = np.linalg.norm(axis, axis=1)
    axis = axis / L[:, None]                                             # (P, 3)
    w = p_WC - a                                                         # (P, 3)
    da = dirs @ axis.T                                                   # (n, P)
    wa = np.sum(w * axis, axis=1)                                        # (P,)
    wperp = w - wa[:, None] * axis
    # |dperp|^2, 2 dperp.wperp with dperp = dir - (dir.axis) axis
    A = np.sum(dirs**2, axis=1)[:, None] - da**2
    B = 2 * (dirs @ wperp.T)
    C = np.sum(wperp**2, axis=1)[None, :] - radius**2
    disc = B**2 - 4 * A * C
    ok = disc >= 0
    tt = np.where(ok, (-B - np.sqrt(np.where(ok, disc, 0))) / (2 * A), np.nan)
    along = wa[None, :] + tt * da
    hit = (ok & (tt > 0) & (along >= 0) & (along <= L[None, :])).any(axis=1)
    if not hit.any():
        return None
    idx = np.flatnonzero(hit)
    return x[idx[0]], x[idx[-1]], x[1] - x[0]


@pytest.mark.parametrize("curvature_radius", [math.inf, 12.0, 6.0])
def test_silhouette_against_ray_casting(curvature_radius):
    rng = np.random.default_rng(3)
    cam = Camera.paper_sim()
    radius = 0.75
    # Short enough that a curved pipe does not come back into view (no second silhouette on a
    # row). The silhouette works on 0.125 m pieces; the reference casts rays at pieces eight
    # times finer, whose union has eight times smaller wedge gaps at the bend.
    a, b = _arc_pieces(curvature_radius, 8.0, 64)
    a_fine, b_fine = _arc_pieces(curvature_radius, 8.0, 512)
    # straight: exact up to the ray grid; curved: plus the piecewise-straight approximation,
    # which shifts an edge by up to ~1 px where it runs at a shallow angle to the rows
    tol_px = 0.0 if math.isinf(curvature_radius) else 1.5
    checked = 0
    for _ in range(40):
        p = np.array([rng.uniform(-2, 2), rng.uniform(-0.8, 0.8), rng.uniform(2.0, 3.5)])
        psi = np.array([rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2), rng.uniform(-0.6, 0.6)])
        R = geometry.rotation_wb(psi)
        ys = np.array([0.0, -0.3, 0.25])
        xs, _ = silhouette.silhouette_on_rows(cam, p, R, a, b, radius, ys)
        for j, y in enumerate(ys):
            ref = _ray_cast_edges(cam, p, R, a_fine, b_fine, radius, y)
            inside = ref is not None and ref[0] > -cam.cu / cam.fu + 1e-3 and ref[1] < (cam.width - cam.cu) / cam.fu - 1e-3
            if not inside:
                continue
            lo, hi, step = ref
            tol = 2 * step + tol_px / cam.fu
            assert abs(xs[0, j] - lo) < tol, (psi, p, y)
            assert abs(xs[1, j] - hi) < tol, (psi, p, y)
            checked += 1
    assert checked > 50


def test_width_seen_from_above_matches_the_analytic_cylinder():
    """Straight above the axis the width on the centre row is 2 fu tan(asin(R/d))."""
    cam = Camera.paper_sim()
    rows = FeatureRows.for_camera(cam)
    a, b = _arc_pieces(math.inf, 40.0, 40)
    for height in (1.8, 2.4, 3.5):
        p = np.array([-cam.t_BC[0], 0.0, height - cam.t_BC[2]])   # camera centre right above the axis
        view = silhouette.observe_pipeline(cam, p, np.eye(3), a, b, 1.5, rows)
        assert view.status == silhouette.FULL
        d = height
        assert view.rho == pytest.approx(2 * cam.fu * math.tan(math.asin(0.75 / d)), rel=1e-9)
        np.testing.assert_allclose(view.chi, [math.pi / 2, 0.0], atol=1e-12)


def test_pipe_out_of_view_and_partial_views():
    cam = Camera.paper_sim()
    rows = FeatureRows.for_camera(cam)
    a, b = _arc_pieces(math.inf, 40.0, 40)
    far = silhouette.observe_pipeline(cam, np.array([0.0, 8.0, 2.4]), np.eye(3), a, b, 1.5, rows)
    assert far.status == silhouette.NONE and np.all(np.isnan(far.chi))
    # half-way out: one edge beyond the image border
    edge = silhouette.observe_pipeline(cam, np.array([0.0, 2.6, 2.4]), np.eye(3), a, b, 1.5, rows)
    assert edge.status == silhouette.PARTIAL


# ------------------------------------------------------------------ sensors
def _full_view():
    cam = Camera.paper_sim()
    rows = FeatureRows.for_camera(cam)
    a, b = _arc_pieces(math.inf, 40.0, 40)
    return cam, silhouette.observe_pipeline(cam, np.array([-0.108, 0.2, 2.4]), np.eye(3), a, b, 1.5, rows)


def test_dropout_and_burst_statistics():
    cam, view = _full_view()
    n = 20000
    pr = CameraSensorParams(p_dropout=0.1)
    sensor = CameraSensor(pr, cam, 1.5)
    sensor.reset(np.random.default_rng(1))
    ev = np.array([sensor.capture(i / 15, view) for i in range(n)])
    frac = np.mean(ev == EVENT_LOST)
    assert abs(frac - 0.1) < 4 * math.sqrt(0.1 * 0.9 / n)
    # bursts: stationary share of burst frames = p_b L / (1 + p_b L) for geometric length L (approx.)
    pr = CameraSensorParams(p_burst=0.02, burst_mean_frames=10)
    sensor = CameraSensor(pr, cam, 1.5)
    sensor.reset(np.random.default_rng(2))
    ev = np.array([sensor.capture(i / 15, view) for i in range(n)])
    lost = ev == EVENT_LOST
    starts = np.flatnonzero(lost[1:] & ~lost[:-1])
    runs = []
    for s0 in starts:
        e = s0 + 1
        while e < n and lost[e]:
            e += 1
        runs.append(e - s0 - 1)
    mean_run = np.mean(runs)
    assert 8.5 < mean_run < 11.5          # geometric with mean 10
    q = 1 / 10                              # leave probability
    expected = 0.02 / (0.02 + q)            # two-state chain, stationary share in burst
    assert abs(lost.mean() - expected) < 0.03


def test_noise_variance_and_outliers():
    cam, view = _full_view()
    pr = CameraSensorParams(sigma2_chi=0.01, p_outlier=0.2)
    sensor = CameraSensor(pr, cam, 1.5)
    sensor.reset(np.random.default_rng(5))
    chis, events = [], []
    for i in range(5000):
        ev = sensor.capture(i / 15, view)
        m = sensor.deliver(i / 15)
        events.append(ev)
        if ev == EVENT_OK:
            chis.append(m.chi - view.chi)
        else:
            assert ev in (EVENT_OUTLIER, EVENT_LOST)
    err = np.array(chis)
    np.testing.assert_allclose(err.var(axis=0), [0.01, 0.01], rtol=0.08)
    assert abs(np.mean(np.array(events) == EVENT_OUTLIER) - 0.2) < 0.03


def test_latency_delays_delivery():
    cam, view = _full_view()
    sensor = CameraSensor(CameraSensorParams(latency_s=0.05), cam, 1.5)
    sensor.reset(np.random.default_rng(0))
    sensor.capture(1.0, view)
    assert sensor.deliver(1.04) is None
    m = sensor.deliver(1.05)
    assert m is not None and m.t_capture == 1.0 and m.t_arrival == pytest.approx(1.05)


@pytest.mark.parametrize("kw,field", [({"rate_hz": 0}, "rate_hz"), ({"p_dropout": 1.5}, "p_dropout"),
                                      ({"p_outlier": -0.1}, "p_outlier"), ({"latency_s": -1}, "latency_s"),
                                      ({"burst_mean_frames": 0.5}, "burst_mean_frames")])
def test_camera_sensor_params_validate(kw, field):
    with pytest.raises(ValueError, match=f"CameraSensorParams.{field}"):
        CameraSensorParams(**kw)


def test_state_sensor_params_validate():
    with pytest.raises(ValueError, match="StateSensorParams.sigma_v"):
        StateSensorParams(sigma_v=-0.1)


# ---------------------------------------------------------------- where the study's added noise goes
def _state_errors(state_params, n=4000, seed=3):
    sensor = StateSensor(state_params)
    sensor.reset(np.random.default_rng(seed))
    p, v, psi, w = np.array([1.0, 2.0, 3.0]), np.array([0.5, -0.1, 0.05]), np.array([0.02, -0.03, 1.2]), np.zeros(3)
    ms = [sensor.measure(0.01 * i, p, v, psi, w) for i in range(n)]
    return {name: np.array([getattr(m, name) for m in ms]) - truth
            for name, truth in (("p", p), ("v", v), ("psi", psi), ("omega", w))}


def _chi_errors(camera_params, n=3000, seed=4):
    cam, view = _full_view()
    sensor = CameraSensor(camera_params, cam, 1.5)
    sensor.reset(np.random.default_rng(seed))
    errs = []
    for i in range(n):
        sensor.capture(i / 15, view)
        errs.append(sensor.deliver(i / 15).chi - view.chi)
    return np.array(errs)


@pytest.mark.parametrize("sigma2", [0.001, 0.01])
def test_the_papers_placement_noises_the_state_and_not_chi(sigma2):
    """N(0, sigma^2 I) on the measured velocity and Euler angles (variance sigma^2 each), none on chi."""
    state, camera = MeasurementNoise(sigma2).apply(StateSensorParams(), CameraSensorParams())
    err = _state_errors(state)
    for name in ("v", "psi"):
        np.testing.assert_allclose(err[name].var(axis=0), sigma2, rtol=0.08)
        np.testing.assert_allclose(err[name].mean(axis=0), 0.0, atol=4 * math.sqrt(sigma2 / 4000))
    assert np.all(err["p"] == 0) and np.all(err["omega"] == 0)
    assert np.all(_chi_errors(camera) == 0.0)


@pytest.mark.parametrize("sigma2", [0.001, 0.01])
def test_the_robustness_placement_noises_chi_too(sigma2):
    state, camera = MeasurementNoise(sigma2, NOISE_ON_STATE_AND_CHI).apply(StateSensorParams(), CameraSensorParams())
    err = _state_errors(state)
    for name in ("v", "psi"):
        np.testing.assert_allclose(err[name].var(axis=0), sigma2, rtol=0.08)
    np.testing.assert_allclose(_chi_errors(camera).var(axis=0), sigma2, rtol=0.08)


def test_added_noise_adds_to_a_sensors_own_noise():
    own = CameraSensorParams(sigma2_chi=0.001)
    state, camera = MeasurementNoise(0.01).apply(StateSensorParams(sigma_v=0.1), own)
    assert camera is own                                   # the paper's placement leaves the camera alone
    assert state.sigma_v == pytest.approx(math.sqrt(0.02)) and state.sigma_psi == pytest.approx(0.1)
    _, camera = MeasurementNoise(0.01, NOISE_ON_STATE_AND_CHI).apply(StateSensorParams(), own)
    assert camera.sigma2_chi == pytest.approx(0.011)
    assert MeasurementNoise(0.0, NOISE_ON_STATE_AND_CHI).apply(StateSensorParams(), own)[1] is own
    with pytest.raises(ValueError, match=r"MeasurementNoise.sigma2 must be a finite variance in \[0, inf\), got -0.1"):
        MeasurementNoise(-0.1)
    with pytest.raises(ValueError, match="MeasurementNoise.placement must be one of"):
        MeasurementNoise(0.01, "chi")


class _Recorder:
    """Flies the ground-truth controller and keeps every state measurement it is given."""

    name = "recorder"

    def reset(self, scenario):
        from vs_lib.controllers.ground_truth import GroundTruthController
        self._truth = GroundTruthController()
        self._truth.reset(scenario)
        self.meas = []

    def update(self, t, meas, image):
        self.meas.append(meas)
        return self._truth.update(t, meas, image)


def test_the_runner_hands_the_controller_the_noisy_state():
    """Through sim.run: the measurement a controller gets minus the logged truth has variance sigma^2."""
    from vs_lib import sim
    from vs_lib.sim import scenarios
    from vs_lib.world.pipeline import Pipeline

    sc = scenarios.paper_sim(sigma2=0.01, pipeline=Pipeline.straight(10.0, 1.5), t_max=8.0)
    assert sc.added_noise == MeasurementNoise(0.01, NOISE_ON_STATE)
    rec = _Recorder()
    log = sim.run(sc, rec, seed=2).log
    k = len(rec.meas)
    v_err = np.array([m.v for m in rec.meas]) - log.v[:k]
    psi_err = np.array([m.psi for m in rec.meas]) - log.psi[:k]
    psi_err[:, 2] = (psi_err[:, 2] + math.pi) % (2 * math.pi) - math.pi
    np.testing.assert_allclose(v_err.var(axis=0), 0.01, rtol=0.15)
    np.testing.assert_allclose(psi_err.var(axis=0), 0.01, rtol=0.15)
    assert np.all(np.array([m.omega for m in rec.meas]) == log.omega[:k])


def test_median_is_numpys():
    from vs_lib.sensing.silhouette import _median
    rng = np.random.default_rng(3)
    for n in range(1, 40):
        x = rng.uniform(0.1, 0.3, n)
        x[rng.integers(n)] = x[0]                      # a tie
        assert _median(x) == float(np.median(x))
    assert math.isnan(_median(np.array([0.2, np.nan, 0.1])))
