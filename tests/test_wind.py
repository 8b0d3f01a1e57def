"""Behaviour of the wind models (vs_lib.world.wind): statistics, determinism, the fan jet, validation.

Statistical checks use tolerances computed from the processes' own
autocorrelation (the variance of a sample mean or variance of a correlated
sequence), at 5 standard deviations, with fixed seeds.
"""

import dataclasses
import math

import numpy as np
import pytest
import scipy.integrate
import scipy.linalg

from vs_lib.world import dryden
from vs_lib.world.dryden import DrydenWind
from vs_lib.world.pipeline import Pipeline
from vs_lib.world.wind import ConstantWind, FanJet, GaussianGust, NoWind, WindModel

Z = 5.0                       # number of standard deviations allowed in statistical checks
ORIGIN = np.zeros(3)


def run(model, times, p=ORIGIN, seed=0):
    model.reset(np.random.default_rng(seed))
    return np.array([model.velocity(t, p) for t in times])


def sum_rho(rho_of_lag, dt, n_terms):
    """``sum_k rho_k`` and ``sum_k rho_k^2`` over k = -n..n for a sampled autocorrelation."""
    k = np.arange(1, n_terms)
    r = rho_of_lag(k * dt)
    return 1 + 2 * r.sum(), 1 + 2 * (r**2).sum()


def check_mean_var(x, mean, var, rho_of_lag, dt):
    """Sample mean and variance of a stationary Gaussian sequence against their expected values."""
    n = len(x)
    s1, s2 = sum_rho(rho_of_lag, dt, 20000)
    sd_mean = math.sqrt(var / n * s1)
    sd_var = math.sqrt(2 * var**2 / n * s2)
    assert abs(x.mean() - mean) < Z * sd_mean + 1e-12, (x.mean(), mean, sd_mean)
    assert abs(x.var() - var) < Z * sd_var + 1e-12, (x.var(), var, sd_var)


def autocorr(x, lag):
    x = x - x.mean()
    return float(np.dot(x[:-lag], x[lag:]) / np.dot(x, x))


# ------------------------------------------------------------- protocol
ALL_MODELS = [NoWind(), ConstantWind((1.0, -2.0, 0.5)), GaussianGust.paper(), DrydenWind.paper_like(),
              FanJet.paper_real()]


@pytest.mark.parametrize("model", ALL_MODELS, ids=lambda m: type(m).__name__)
def test_protocol_and_params(model):
    assert isinstance(model, WindModel)
    params = model.params
    fields = dataclasses.fields(params)
    if fields:
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(params, fields[0].name, 0.0)
    rebuilt = params.build()
    assert type(rebuilt) is type(model) and rebuilt.params == params
    assert type(model).from_params(params).params == params
    model.reset(np.random.default_rng(1))
    v = model.velocity(0.0, np.array([1.75, 0.0, 0.4]))
    assert v.shape == (3,) and np.all(np.isfinite(v))
    v[:] = 99.0                                           # the caller owns the returned array
    assert not np.allclose(model.velocity(0.0, np.array([1.75, 0.0, 0.4])), 99.0)


def test_no_wind_and_constant_wind():
    assert np.array_equal(NoWind().velocity(0.0, ORIGIN), np.zeros(3))
    c = ConstantWind(velocity=(1.0, 2.0, -0.5))
    for t in (0.0, 1.0, 7.5):
        assert np.array_equal(c.velocity(t, np.array([3.0, 4.0, 5.0])), [1.0, 2.0, -0.5])


def test_time_rules_and_rng():
    g = GaussianGust.paper()
    with pytest.raises(RuntimeError, match="reset"):
        g.velocity(0.0, ORIGIN)
    with pytest.raises(TypeError, match="Generator"):
        g.reset(42)
    g.reset(np.random.default_rng(3))
    v1 = g.velocity(1.0, ORIGIN)
    assert np.array_equal(g.velocity(1.0, ORIGIN), v1)           # same time: same sample
    assert not np.array_equal(g.velocity(1.1, ORIGIN), v1)
    with pytest.raises(ValueError, match="decrease"):
        g.velocity(0.5, ORIGIN)
    g.reset(np.random.default_rng(3))                              # reset restarts the realisation
    assert np.array_equal(g.velocity(1.0, ORIGIN), v1)


@pytest.mark.parametrize("make", [GaussianGust.paper, DrydenWind.paper_like, FanJet.paper_real])
def test_determinism_with_seed(make):
    times = np.arange(0.0, 5.0, 0.01)
    p = np.array([1.75, 0.0, 0.4])
    a, b, c = run(make(), times, p, seed=5), run(make(), times, p, seed=5), run(make(), times, p, seed=6)
    assert np.array_equal(a, b)
    assert not np.allclose(a, c)


# --------------------------------------------------------- Gauss-Markov
def test_gauss_markov_mean_variance_and_autocorrelation():
    tau, var = 2.0, 0.04
    g = GaussianGust(mean=(0.5, 3.0, -0.2), variance=(var, 4 * var, 0.0), correlation_time=tau)
    dt = 0.2
    times = np.arange(200_000) * dt
    x = run(g, times, seed=1)
    rho = lambda lag: np.exp(-lag / tau)                        # noqa: E731
    check_mean_var(x[:, 0], 0.5, var, rho, dt)
    check_mean_var(x[:, 1], 3.0, 4 * var, rho, dt)
    assert np.all(x[:, 2] == -0.2)                               # zero variance: no fluctuation
    # Autocorrelation at lag tau is e^-1 (Bartlett's variance of an AR(1) sample autocorrelation).
    a, k, n = math.exp(-dt / tau), int(round(tau / dt)), len(times)
    sd_r = math.sqrt(((1 + a * a) * (1 - a ** (2 * k)) / (1 - a * a) - 2 * k * a ** (2 * k)) / n)
    for axis in (0, 1):
        assert abs(autocorr(x[:, axis], k) - math.exp(-1)) < Z * sd_r


def test_gauss_markov_exact_at_any_step():
    """Coarse and irregular steps give the stationary variance: the discretisation is exact."""
    tau, var = 2.0, 0.04
    g = GaussianGust(mean=(0.0, 0.0, 0.0), variance=var, correlation_time=tau)
    dt = 5.0
    x = run(g, np.arange(40_000) * dt, seed=2)[:, 0]
    check_mean_var(x, 0.0, var, lambda lag: np.exp(-lag / tau), dt)
    rng = np.random.default_rng(4)
    times = np.cumsum(rng.uniform(0.0, 20.0, 40_000))           # irregular; gaps >> tau on average
    x = run(g, times, seed=3)[:, 0]
    assert abs(x.var() - var) < Z * math.sqrt(2 * var**2 / len(x) * 1.2)


def test_gauss_markov_start_at_zero():
    g = GaussianGust(mean=(0.0, 1.0, 0.0), variance=0.04, correlation_time=2.0, stationary_start=False)
    g.reset(np.random.default_rng(0))
    assert np.array_equal(g.velocity(0.0, ORIGIN), [0.0, 1.0, 0.0])


def test_gaussian_gust_paper_preset():
    p = GaussianGust.paper().params
    assert p.mean == (0.0, 3.0, 0.0)
    assert p.variance == (0.0, 0.04, 0.0)
    assert p.correlation_time == 2.0
    x = run(GaussianGust.paper(), np.arange(0.0, 200.0, 0.01), seed=0)
    assert np.all(x[:, 0] == 0.0) and np.all(x[:, 2] == 0.0)


# --------------------------------------------------------------- Dryden
def test_dryden_intensities_and_scales_follow_mil_f_8785c():
    p = dryden.DrydenWindParams(wind_speed_20ft=10.0, altitude=100 * dryden.FT)
    k = 0.177 + 0.000823 * 100.0
    assert np.allclose(p.sigma, [1.0 / k**0.4, 1.0 / k**0.4, 1.0])
    assert np.allclose(p.scale_lengths, np.array([100.0 / k**1.2, 100.0 / k**1.2, 100.0]) * dryden.FT)
    low = dryden.DrydenWindParams(wind_speed_20ft=10.0, altitude=1.0)            # below 10 ft: clamped
    ten = dryden.DrydenWindParams(wind_speed_20ft=10.0, altitude=10 * dryden.FT)
    assert np.allclose(low.sigma, ten.sigma) and np.allclose(low.scale_lengths, ten.scale_lengths)
    assert dryden.DrydenWindParams(mean=(0, 0.2, 0)).effective_airspeed == dryden.MIN_AIRSPEED
    assert dryden.DrydenWindParams(mean=(0, 3, 4), airspeed=7.0).effective_airspeed == 7.0
    axes = dryden.DrydenWindParams(mean=(0.0, 3.0, 0.0)).axes
    assert np.allclose(axes, [[0, 1, 0], [-1, 0, 0], [0, 0, 1]])              # u along the wind, v left, w up


def test_dryden_variances_and_autocorrelation():
    d = DrydenWind.paper_like()
    p = d.params
    su, sv, sw = p.sigma
    Tu, Tv, Tw = p.time_constants
    dt = 1.0
    n = 100_000
    d.reset(np.random.default_rng(8))
    uvw = np.empty((n, 3))
    vel = np.empty((n, 3))
    for k in range(n):
        vel[k] = d.velocity(k * dt, ORIGIN)
        uvw[k] = d.turbulence_uvw()
    assert np.allclose(vel, np.array(p.mean) + uvw @ p.axes)
    rho_u = lambda lag: np.exp(-lag / Tu)                                            # noqa: E731
    rho_v = lambda lag: np.exp(-lag / Tv) * (1 - lag / (2 * Tv))                     # noqa: E731
    rho_w = lambda lag: np.exp(-lag / Tw) * (1 - lag / (2 * Tw))                     # noqa: E731
    check_mean_var(uvw[:, 0], 0.0, su**2, rho_u, dt)
    check_mean_var(uvw[:, 1], 0.0, sv**2, rho_v, dt)
    check_mean_var(uvw[:, 2], 0.0, sw**2, rho_w, dt)
    # Shapes of the autocorrelations at lag T: e^-1 (first order) and e^-1 / 2 (Dryden lateral).
    k = int(round(Tu / dt))
    assert autocorr(uvw[:, 0], k) == pytest.approx(rho_u(k * dt), abs=0.03)
    assert autocorr(uvw[:, 1], k) == pytest.approx(rho_v(k * dt), abs=0.03)
    k = 1                                                                            # 1 s ~ T_w
    assert autocorr(uvw[:, 2], k) == pytest.approx(rho_w(k * dt), abs=0.02)


@pytest.mark.parametrize("tau", [1e-7, 1e-5, 9.99e-4, 1.001e-3, 0.05, 1.0, 30.0])
def test_dryden_second_order_transition_is_exact(tau):
    F, G = dryden._dryden2_transition(tau)
    assert np.allclose(F @ F.T + G @ G.T, np.eye(2), atol=1e-12)            # keeps the identity covariance
    # F is the matrix exponential of the critically damped filter in normalized coordinates,
    # dz/d(t/T) = [[0, 1], [-1, -2]] z (state with identity stationary covariance).
    A = np.array([[0.0, 1.0], [-1.0, -2.0]])
    assert np.allclose(F, scipy.linalg.expm(A * tau), atol=1e-12)
    # ... and G G^T is the exact noise covariance int_0^tau e^(A s) B B^T e^(A^T s) ds, B = (0, 2).
    s = np.linspace(0.0, tau, 2001)
    E = np.array([scipy.linalg.expm(A * si) @ np.array([0.0, 2.0]) for si in s])
    Q = scipy.integrate.simpson(E[:, :, None] * E[:, None, :], x=s, axis=0)
    assert np.allclose(G @ G.T, Q, atol=1e-6 * max(1.0, tau), rtol=1e-5)


def test_dryden_at_physics_rate_has_exact_increments():
    """At 1 kHz (dt/T_w ~ 1e-3, the Taylor-series branch) one-step increments have the exact variance.

    For a stationary process, ``Var(y(t + dt) - y(t)) = 2 sigma^2 (1 - rho(dt))``.
    """
    d = DrydenWind(mean=(0.0, 3.0, 0.0), wind_speed_20ft=3.0, altitude=3.0)
    sw, Tw = d.params.sigma[2], d.params.time_constants[2]
    dt = 0.001
    assert dt / Tw < dryden._SERIES_TAU
    n = 50_000
    d.reset(np.random.default_rng(12))
    w = np.array([d.velocity(k * dt, ORIGIN)[2] for k in range(n)])
    dw = np.diff(w)
    expected = 2 * sw**2 * (1 - math.exp(-dt / Tw) * (1 - dt / (2 * Tw)))
    # Increments of this (spectrum ~ omega^-2) process are nearly uncorrelated; allow 50 % more spread.
    assert abs(np.mean(dw**2) - expected) < Z * math.sqrt(2 * 1.5 / len(dw)) * expected


# ---------------------------------------------------------------- fan jet
@pytest.fixture
def jet():
    return FanJet(position=(0.0, 0.0, 1.0), direction=(0.0, 2.0, 0.0), exit_speed=4.0, exit_radius=0.2,
                  spread_angle_deg=10.0)


def test_fan_jet_zero_behind_the_fan(jet):
    rng = np.random.default_rng(0)
    for _ in range(200):
        p = np.array([rng.uniform(-3, 3), -rng.uniform(0, 3), rng.uniform(-2, 4)])    # y <= 0: behind
        assert np.array_equal(jet.mean_velocity(p), np.zeros(3))
        assert np.array_equal(jet.velocity(0.0, p), np.zeros(3))                     # no reset needed


def test_fan_jet_decays_monotonically_along_its_axis(jet):
    y = np.linspace(0.01, 20.0, 400)
    u = np.array([jet.mean_velocity([0.0, yy, 1.0])[1] for yy in y])
    assert u[0] == pytest.approx(4.0, rel=0.01)
    assert np.all(np.diff(u) < 0)
    # Far field: the round-jet 1/x law (x measured from the virtual origin).
    x0 = -math.sqrt(2) * 0.2 / math.tan(math.radians(10.0))
    assert np.allclose(u[y > 5] * (y[y > 5] - x0), u[-1] * (y[-1] - x0), rtol=1e-9)
    # The velocity points along the jet.
    v = jet.mean_velocity([0.3, 2.0, 1.2])
    assert v[0] == 0.0 and v[2] == 0.0 and v[1] > 0


def test_fan_jet_gaussian_across_and_momentum_conserving(jet):
    b0, tan = math.sqrt(2) * 0.2, math.tan(math.radians(10.0))
    for x in (0.5, 2.0, 6.0):
        r = np.linspace(0.0, 3.0, 301)
        u = np.array([jet.mean_velocity([rr, x, 1.0])[1] for rr in r])
        b = b0 + x * tan
        assert np.allclose(u, u[0] * np.exp(-(r / b) ** 2), rtol=1e-12)
        # Same profile in any radial direction.
        assert jet.mean_velocity([0.0, x, 1.0 + 0.3])[1] == pytest.approx(jet.mean_velocity([0.3, x, 1.0])[1])
        # Momentum flux int U^2 dA equals the exit's pi r0^2 U0^2.
        rr = np.linspace(0.0, 6 * b, 4001)
        uu = np.array([jet.mean_velocity([q, x, 1.0])[1] for q in rr])
        flux = np.trapezoid(uu**2 * 2 * np.pi * rr, rr)
        assert flux == pytest.approx(math.pi * 0.2**2 * 4.0**2, rel=1e-4)


def test_fan_jet_paper_real_over_the_straight_pipe():
    fan = FanJet.paper_real()
    pipe = Pipeline.cf_straight()
    flight_z = 0.39                                       # axis 0.1 m + depth 0.27 m + camera offset
    a, b = pipe.inspected
    mid = pipe.point_at(0.5 * (a + b))
    v = fan.mean_velocity([mid[0], mid[1], flight_z])
    assert 1.0 <= np.linalg.norm(v) <= 2.0
    assert abs(np.dot(v, pipe.tangent_at(0.5 * (a + b)))) < 1e-12          # blows across the pipe
    ends = [np.linalg.norm(fan.mean_velocity(pipe.point_at(s) * [1, 1, 0] + [0, 0, flight_z])) for s in (a, b)]
    assert max(ends) < 0.5 * np.linalg.norm(v)                                # localized


def test_fan_jet_turbulence_scales_with_local_speed():
    fan = FanJet(position=(0.0, 0.0, 0.0), direction=(1.0, 0.0, 0.0), exit_speed=3.0, exit_radius=0.2,
                 spread_angle_deg=12.0, turbulence_intensity=0.1, turbulence_time=0.5)
    with pytest.raises(RuntimeError, match="reset"):
        fan.velocity(0.0, np.array([1.0, 0.0, 0.0]))
    p = np.array([1.0, 0.0, 0.0])
    dt = 0.1
    x = run(fan, np.arange(50_000) * dt, p, seed=4)
    mean = fan.mean_velocity(p)
    sigma = 0.1 * np.linalg.norm(mean)
    rho = lambda lag: np.exp(-lag / 0.5)                 # noqa: E731
    for axis in range(3):
        check_mean_var(x[:, axis], mean[axis], sigma**2, rho, dt)
    behind = run(fan, np.arange(100) * dt, np.array([-0.5, 0.0, 0.0]), seed=4)
    assert np.array_equal(behind, np.zeros((100, 3)))


# ------------------------------------------------------------- validation
@pytest.mark.parametrize("make, field", [
    (lambda: GaussianGust(variance=-0.01), "variance"),
    (lambda: GaussianGust(variance=(0.1, -0.1, 0.0)), "variance"),
    (lambda: GaussianGust(correlation_time=0.0), "correlation_time"),
    (lambda: GaussianGust(correlation_time=-1.0), "correlation_time"),
    (lambda: GaussianGust(mean=(1.0, 2.0)), "mean"),
    (lambda: ConstantWind(velocity=(1.0, float("nan"), 0.0)), "velocity"),
    (lambda: DrydenWind(altitude=0.0), "altitude"),
    (lambda: DrydenWind(altitude=500.0), "altitude"),
    (lambda: DrydenWind(wind_speed_20ft=-1.0), "wind_speed_20ft"),
    (lambda: DrydenWind(airspeed=0.0), "airspeed"),
    (lambda: FanJet(exit_radius=0.0), "exit_radius"),
    (lambda: FanJet(exit_speed=-1.0), "exit_speed"),
    (lambda: FanJet(spread_angle_deg=50.0), "spread_angle_deg"),
    (lambda: FanJet(direction=(0.0, 0.0, 0.0)), "direction"),
    (lambda: FanJet(turbulence_intensity=1.5), "turbulence_intensity"),
    (lambda: FanJet(turbulence_time=0.0), "turbulence_time"),
])
def test_validation_names_field(make, field):
    with pytest.raises(ValueError, match=field):
        make()
