"""The ESKF (Eq. 15) against FilterPy and against the theory of Lemma 1."""

from __future__ import annotations

import math

import numpy as np
import pytest
from filterpy.kalman import KalmanFilter

from vs_lib import model
from vs_lib.estimation import eskf
from vs_lib.model.camera import Camera
from vs_lib.model.features import points_from_chi

C = eskf.C_BAR


def _random_system(rng, n_steps):
    """Random time-varying systems of the ESKF's dimensions (10 states, 5 outputs, 4 inputs)."""
    steps = []
    for _ in range(n_steps):
        A = np.eye(10) + 0.05 * rng.normal(size=(10, 10))
        B = 0.1 * rng.normal(size=(10, 4))
        c = 0.1 * rng.normal(size=10)
        Lr = rng.normal(size=(5, 5)) * 0.1
        R = Lr @ Lr.T + 0.01 * np.eye(5)
        steps.append((A, B, c, R, rng.normal(size=5), rng.normal(size=4)))
    return steps


@pytest.mark.parametrize("alpha_case", ["zero", "positive"])
def test_eskf_equals_filterpy(alpha_case):
    rng = np.random.default_rng(42)
    P0 = np.diag(np.r_[0.5 * np.ones(5), np.ones(5)])
    Q1, Q2 = eskf.q_matrices(rng.uniform(1e-5, 1e-3, 5), np.diag(rng.uniform(1e-4, 1e-2, 5)))
    alpha = 0.0 if alpha_case == "zero" else eskf.alpha_from(Q1, P0)
    assert (alpha > 0) == (alpha_case == "positive")
    kf = KalmanFilter(dim_x=10, dim_z=5, dim_u=5)
    x = rng.normal(size=10)
    kf.x = x.copy()
    kf.P = P0.copy()
    P = P0.copy()
    worst = 0.0
    for A, B, c, R, y, u in _random_system(rng, 60):
        x, P, K = eskf.eskf_step(x, P, y, u, A, B, c, R, Q1, Q2, alpha)
        # FilterPy: scale the prior by (1 + alpha), update with y, then predict with the
        # constant term as one more input column.
        kf.P = (1.0 + alpha) * kf.P
        kf.update(y, R=R, H=C)
        kf.predict(u=np.r_[u, 1.0], B=np.column_stack([B, c]), F=A, Q=Q1 + Q2)
        worst = max(worst, np.abs(kf.x - x).max() / max(1.0, np.abs(x).max()),
                    np.abs(kf.P - P).max() / max(1.0, np.abs(P).max()))
        # the predictor-form gain is -A times FilterPy's filter gain
        np.testing.assert_allclose(K, -A @ kf.K, rtol=1e-9, atol=1e-12)
    assert worst < 1e-10


def test_bai_variant_inflates_only_the_disturbance_term():
    rng = np.random.default_rng(0)
    A, B, c, R, y, u = _random_system(rng, 1)[0]
    P0 = np.eye(10)
    Q1, Q2 = eskf.q_matrices([1e-3] * 5, np.eye(5) * 1e-3)
    alpha = eskf.alpha_from(Q1, P0)
    _, P_paper, _ = eskf.eskf_step(np.zeros(10), P0, y, u, A, B, c, R, Q1, Q2, alpha, "paper")
    _, P_bai, _ = eskf.eskf_step(np.zeros(10), P0, y, u, A, B, c, R, Q1, Q2, alpha, "bai")
    np.testing.assert_allclose(P_bai - P_paper, Q1 / alpha, atol=1e-12)


# ---------------------------------------------------------------- Lemma 1
def _nominal_system(ts=0.01):
    """A_bar, B_bar, c at the nominal cruise of the simulation vehicle (time-invariant)."""
    cam = Camera.paper_sim()
    params = model.ModelParams.nominal(1.5, cam, 1.5, 300.0)
    e1, e2 = points_from_chi([math.pi / 2, 0.0], params.y1, params.y2)
    J = model.image_jacobian(np.r_[e1, e2], [params.z1, params.z2], np.zeros(3), cam)
    A, B, c = model.eskf_matrices(J, np.zeros(3), 1.5, ts)
    return A, B, c, params


def _monte_carlo(d_of_k, n_seeds, n_steps, ts=0.01, seed=1):
    """Run the ESKF on the true extended system with disturbance d_of_k(k) (5,) over many seeds.

    The covariance recursion does not depend on the data, so eskf_step runs once per
    step (on seed 0) and the other seeds reuse its gain; seed 0's estimate from
    eskf_step is checked against the batched one.
    """
    rng = np.random.default_rng(seed)
    A, B, c, params = _nominal_system(ts)
    pr = eskf.ESKFParams()
    Q1, Q2 = eskf.q_matrices(pr.q, np.diag(pr.S_k))
    P = np.diag(pr.P0)
    alpha = eskf.alpha_from(Q1, P)
    R = np.diag(pr.R0)
    u = np.array([0, 0, 0, params.hover_thrust])
    xt = np.zeros((10, n_seeds))
    xt[0] = math.pi / 2
    xt[5:] = d_of_k(0)[:, None]
    xh = xt.copy()
    xh[:5] += rng.normal(0, np.sqrt(0.5), (5, n_seeds))      # initial error ~ P0 on the first five
    xh[5:] = 0.0
    errs, Ps = [], []
    for k in range(n_steps):
        y = C @ xt + rng.normal(0, np.sqrt(np.diag(R)), (n_seeds, 5)).T
        x0, P_next, K = eskf.eskf_step(xh[:, 0], P, y[:, 0], u, A, B, c, R, Q1, Q2, alpha)
        xh = A @ xh + (B @ u + c)[:, None] - K @ (y - C @ xh)
        assert np.allclose(xh[:, 0], x0, atol=1e-12)
        P = P_next
        w = rng.normal(0, np.sqrt(pr.S_k[0]) * 0.1, (5, n_seeds))
        xt = A @ xt + (B @ u + c)[:, None]
        xt[:5] += w
        xt[5:] = d_of_k(k + 1)[:, None]
        errs.append(xt - xh)
        Ps.append(P)
    return np.array(errs), np.array(Ps)


def test_constant_disturbance_is_estimated_without_bias():
    """Lemma 1: with constant d the mean error goes to 0 and P converges (200 seeds)."""
    d = np.array([0.02, -0.03, 0.3, -0.5, 0.2])
    errs, Ps = _monte_carlo(lambda k: d, n_seeds=200, n_steps=1500)
    e_final = errs[-200:, 5:].mean(axis=0)           # (5, seeds): time-averaged over the last 2 s
    mean = e_final.mean(axis=1)
    sem = e_final.std(axis=1) / math.sqrt(200)
    assert np.all(np.abs(mean) < 4 * sem + 1e-3), (mean, sem)
    assert np.all(np.abs(errs[50, 5:].mean(axis=1)) > np.abs(mean))   # it did start off biased
    np.testing.assert_allclose(Ps[-1], Ps[-2], atol=1e-9)             # P_k converges
    assert np.all(np.linalg.eigvalsh(Ps[-1]) > 0)


def test_ramp_disturbance_error_stays_bounded():
    slope = np.array([0.0, 0.0, 0.002, -0.002, 0.001])     # per step (0.2 (m/s^2)/s on v)
    errs, _ = _monte_carlo(lambda k: slope * k, n_seeds=100, n_steps=1500)
    lag = errs[:, 5:].mean(axis=2)                          # mean error per step and channel
    early, late = np.abs(lag[-500:-250].mean(axis=0)), np.abs(lag[-250:].mean(axis=0))
    assert np.all(late < 1.2 * early + 0.01), (early, late)  # a constant lag, not a growing one
    assert np.abs(lag[-250:]).max() < 0.3


def test_step_disturbance_is_recovered_within_two_seconds():
    step = np.array([0.0, 0.0, 0.5, 0.0, -0.5])
    errs, _ = _monte_carlo(lambda k: step if k >= 200 else np.zeros(5), n_seeds=20, n_steps=600)
    e = np.abs(errs[:, 5:].mean(axis=2))
    after = e[200 + 200]                                  # 2 s after the step (ts = 0.01 s)
    assert np.all(after[[2, 4]] < 0.1 * 0.5), after


# ------------------------------------------------------------ bad input
def test_bad_input_is_rejected():
    with pytest.raises(ValueError, match="P0 must be positive definite"):
        eskf.ESKFParams(P0=(0.5,) * 5 + (0.0,) * 5)
    with pytest.raises(ValueError, match="q must be finite and >= 0"):
        eskf.ESKFParams(q=(1e-4, -1e-4, 1e-4, 1e-4, 1e-4))
    with pytest.raises(ValueError, match="R1 must be >= R0"):
        eskf.ESKFParams(R1=(0.001,) * 5)
    with pytest.raises(ValueError, match=r"eskf_step\.R must be a symmetric matrix of shape \(5, 5\), got shape \(4, 4\)"):
        eskf.eskf_step(np.zeros(10), np.eye(10), np.zeros(5), np.zeros(4), np.eye(10), np.zeros((10, 4)),
                       np.zeros(10), np.eye(4), np.zeros((10, 10)), np.zeros((10, 10)), 0.1)
    with pytest.raises(ValueError, match="S_k must be symmetric"):
        eskf.q_matrices([1e-4] * 5, np.triu(np.ones((5, 5))))


# ------------------------------------------------------------------ named tunings
def test_the_tunings_carry_their_stated_numbers():
    cam = Camera.paper_sim()
    rows = (0.0, 0.1)
    authors = eskf.ESKFParams.authors()
    assert authors.q == (1e-8,) * 5 and authors.R1 == (0.1,) * 5 and authors.R0 == (0.01,) * 5
    assert authors.S_k == (0.001,) * 5 and authors.variant == "bai"
    f = eskf.ESKF(authors, cam, 1.5, rows)
    # alpha from its own P0 and Q1 = 4 * 5 diag(q): sqrt(5 * 2e-7 / 7.5)
    assert f.alpha == pytest.approx(3.65e-4, rel=2e-3)
    assert f.alpha == pytest.approx(math.sqrt(np.trace(f.Q1) / np.trace(f.P0)))
    printed = eskf.ESKFParams.as_printed()
    assert printed == eskf.ESKFParams()
    assert printed.R1 == (0.1, 0.1, 0.01, 0.01, 0.01) and printed.variant == "paper"
    assert eskf.ESKF(printed, cam, 1.5, rows).alpha == pytest.approx(0.0284, abs=2e-4)
    assert eskf.ESKF(printed, cam, 1.5, rows).alpha / f.alpha == pytest.approx(77.7, rel=0.01)


def test_step_scaled_states_the_noise_per_unit_time():
    ts, frame = 0.01, 1 / 15
    base = eskf.ESKFParams.as_printed()
    sc = eskf.ESKFParams.step_scaled(ts, frame)
    fac = ts / frame
    np.testing.assert_allclose(sc.S_k, np.array(base.S_k) * fac)
    np.testing.assert_allclose(sc.q, np.array(base.q) * fac)
    np.testing.assert_allclose(sc.R1[:2], np.array(base.R1[:2]) / fac)
    assert sc.R1[2:] == base.R1[2:] and sc.R0 == base.R0
    # the process noise assumed per second no longer depends on the step: S_k / ts is the frames-only filter's
    np.testing.assert_allclose(np.array(sc.S_k) / ts, np.array(base.S_k) / frame)
    assert eskf.ESKFParams.step_scaled(frame, frame) == base
    assert eskf.tuning("step-scaled", frame, frame) == base
    assert eskf.tuning("authors", ts, frame) == eskf.ESKFParams.authors()
    with pytest.raises(ValueError, match="step_s must be <= frame_period_s"):
        eskf.ESKFParams.step_scaled(0.1, frame)
    with pytest.raises(ValueError,
                       match=r"ESKFParams.step_scaled.frame_period_s must be a finite number in \(0, inf\) s, got 0.0"):
        eskf.ESKFParams.step_scaled(ts, 0.0)
    with pytest.raises(ValueError, match="ESKF tuning must be one of"):
        eskf.tuning("tuned", ts, frame)


def test_the_authors_recursion_is_bais_bound_on_their_q():
    """One covariance step of the authors' preset: (1 + alpha)(A + KC) P (A + KC)^T + K R K^T + (1 + 1/alpha) Q1 + Q2."""
    rng = np.random.default_rng(8)
    pr = eskf.ESKFParams.authors()
    f = eskf.ESKF(pr, Camera.paper_sim(), 1.5, (0.0, 0.1))
    A = np.eye(10) + 0.01 * rng.normal(size=(10, 10))
    B, c = rng.normal(size=(10, 4)), np.zeros(10)
    P = f.P0.copy()
    R = np.diag(pr.R1)
    _, P1, K = eskf.eskf_step(np.zeros(10), P, np.zeros(5), np.zeros(4), A, B, c, R, f.Q1, f.Q2, f.alpha, "bai")
    AKC = A + K @ eskf.C_BAR
    expect = (1 + f.alpha) * AKC @ P @ AKC.T + K @ R @ K.T + (1 + 1 / f.alpha) * f.Q1 + f.Q2
    np.testing.assert_allclose(P1, 0.5 * (expect + expect.T), rtol=1e-12, atol=1e-15)
    # the disturbance channels' per-step growth: (1 + 1/alpha) * 20 q = 5.5e-4, against 2e-7 without the factor
    assert (1 + 1 / f.alpha) * f.Q1[5, 5] == pytest.approx(5.48e-4, rel=0.01)
