"""The IBVS baseline: exponential decay on ideal kinematics, the null space, a closed loop."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vs_lib import model, sim
from vs_lib.controllers.ibvs import (
    CHI_D,
    IBVSParams,
    ibvs_twist,
    weighted_pseudo_inverse,
)
from vs_lib.controllers.terrain_law import TerrainLawParams, vertical_velocity_reference
from vs_lib.model import features
from vs_lib.model.camera import Camera
from vs_lib.sim import scenarios
from vs_lib.world.pipeline import Pipeline


def _J(chi, psi, cam, rows=(0.0, -0.42), z=(2.3, 2.3)):
    e1, e2 = features.points_from_chi(chi, *rows)
    return model.image_jacobian(np.r_[e1, e2], z, psi, cam)


def test_null_space_projection_leaves_the_feature_error_alone():
    rng = np.random.default_rng(0)
    cam = Camera.paper_sim()
    W = np.diag([1, 1, 1, 50, 50, 1.0])
    for _ in range(50):
        chi = np.array([rng.uniform(1.2, 1.9), rng.uniform(-0.3, 0.3)])
        J = _J(chi, rng.uniform(-0.2, 0.2, 3), cam)
        Jp = weighted_pseudo_inverse(J, W)
        np.testing.assert_allclose(J @ Jp, np.eye(2), atol=1e-12)
        np.testing.assert_allclose(J @ (np.eye(6) - Jp @ J), np.zeros((2, 6)), atol=1e-12)


def test_error_decays_at_the_designed_rate_on_ideal_kinematics():
    """chi_dot = J nu applied exactly (all six DOF): e(t) = e0 exp(-lambda t)."""
    cam = Camera.paper_sim()
    lam = np.diag([0.8, 0.5])
    W = np.diag([1, 1, 1, 50, 50, 1.0])
    psi = np.array([0.05, -0.03, 0.4])
    chi = np.array([1.9, 0.25])
    e0 = chi - CHI_D
    nu_c = np.array([0.5 * math.cos(psi[2]), 0.5 * math.sin(psi[2]), 0.0, 0, 0, 0])
    dt, T = 0.005, 3.0

    def chi_dot(c):
        J = _J(c, psi, cam)
        return J @ ibvs_twist(J, c - CHI_D, lam, W, nu_c)

    for _ in range(int(round(T / dt))):     # RK4
        k1 = chi_dot(chi)
        k2 = chi_dot(chi + 0.5 * dt * k1)
        k3 = chi_dot(chi + 0.5 * dt * k2)
        k4 = chi_dot(chi + dt * k3)
        chi = chi + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    np.testing.assert_allclose(chi - CHI_D, e0 * np.exp(-np.diag(lam) * T), rtol=1e-6, atol=1e-9)


def test_terrain_law_signs():
    p = TerrainLawParams(c_v=240.0)
    assert vertical_velocity_reference(280.0, 280.0, 300.0, 0.5, p) < 0     # too high: descend
    assert vertical_velocity_reference(320.0, 320.0, 300.0, 0.5, p) > 0     # too low: climb
    assert vertical_velocity_reference(300.0, 330.0, 300.0, 0.5, p) > 0     # uphill ahead: climb
    assert vertical_velocity_reference(300.0, 270.0, 300.0, 0.5, p) < 0     # downhill ahead: descend
    assert vertical_velocity_reference(300.0, 300.0, 300.0, 0.5, p) == 0.0


def test_ibvs_completes_a_straight_pipe():
    sc = scenarios.paper_sim(pipeline=Pipeline.straight(20.0, 1.5), start_lateral=0.3, start_yaw_offset=0.2)
    m = sim.run(sc, "ibvs", seed=0).metrics
    assert m["success"], m["failure_reason"]
    assert m["max_abs_r"] < 0.2 and m["max_abs_theta_err"] < 0.3


@pytest.mark.parametrize("kw,match", [
    (dict(gain=(-0.5, 0.5)), "gain must be two rates > 0"),
    (dict(gain=(0.5,)), "gain must be two rates > 0"),
    (dict(W=(1, 1, 1, 50, 50)), "W must be six diagonal weights > 0"),
    (dict(W=(1, 1, 1, 0, 50, 1)), "W must be six diagonal weights > 0"),
    (dict(max_speed=0.0), r"IBVSParams.max_speed must be a finite number in \(0, inf\) m/s, got 0.0"),
])
def test_invalid_ibvs_parameters(kw, match):
    with pytest.raises(ValueError, match=match):
        IBVSParams(**kw)


def test_invalid_terrain_gains():
    with pytest.raises(ValueError, match=r"TerrainLawParams.k1 must be a finite number in \[0, inf\) px m/s, got -1.0"):
        TerrainLawParams(k1=-1.0)
    with pytest.raises(ValueError, match=r"TerrainLawParams.c_v must be a finite number in \(0, inf\) px, got 0.0"):
        TerrainLawParams(c_v=0.0)


def test_ibvs_flies_the_default_track():
    m = sim.run(scenarios.paper_sim(), "ibvs", seed=0).metrics
    assert m["success"], m["failure_reason"]
    assert m["inspected_length_m"] > 60.0
    assert m["max_abs_r"] < 0.1 and m["max_abs_theta_err"] < 0.25
