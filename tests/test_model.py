"""The numeric model layer against independent constructions and known cases."""

from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp

from vs_lib import model
from vs_lib.derivation import symbolic
from vs_lib.model import features, geometry
from vs_lib.model import state as S
from vs_lib.model.camera import Camera

H = 1e-6


@pytest.fixture(scope="module")
def rng():
    return np.random.default_rng(7)


def _random_pose(rng):
    # non-zero roll and pitch (at least 0.02 rad of either sign), any yaw
    roll_pitch = rng.uniform(0.02, 0.4, 2) * rng.choice([-1.0, 1.0], 2)
    psi = np.array([roll_pitch[0], roll_pitch[1], rng.uniform(-np.pi, np.pi)])
    return np.array([rng.uniform(-5, 5), rng.uniform(-5, 5), rng.uniform(2.0, 6.0)]), psi


def _points_below(rng, cam, p_WB, R_WB):
    """Two world points on the ground seen by the downward camera, on different image rows."""
    while True:
        P = np.column_stack([rng.uniform(-1.5, 1.5, 2), rng.uniform(-1.5, 1.5, 2), rng.uniform(-0.3, 0.3, 2)])
        P[:, :2] += p_WB[:2]
        xy, Z = cam.project(P, p_WB, R_WB)
        if np.all(Z > 0.5) and abs(xy[1, 1] - xy[0, 1]) > 0.05 and abs(xy[0] - xy[1]).max() < 2:
            return P, xy, Z


@pytest.mark.parametrize("cam", [Camera.paper_sim(), Camera.crazyflie(),
                                 Camera(fu=500, fv=480, cu=320, cv=240, width=640, height=480,
                                        R_BC=geometry.rotation_wb([0.1, -0.2, 0.3]) @ np.array(
                                            [[0, -1, 0], [-1, 0, 0], [0, 0, -1.0]]),
                                        t_BC=np.array([0.1, -0.05, -0.08]))],
                         ids=["sim", "crazyflie", "tilted-offset"])
def test_image_jacobian_against_moving_the_body(rng, cam):
    """chi_dot = J nu against re-projecting world-fixed points after moving the body by nu dt."""
    for _ in range(100):
        p_WB, psi = _random_pose(rng)
        R_WB = geometry.rotation_wb(psi)
        P, xy, Z = _points_below(rng, cam, p_WB, R_WB)
        J = model.image_jacobian(xy.reshape(-1), Z, psi, cam)
        nu = rng.normal(size=6)

        def chi_after(s):
            # translation in W, rotation about the body axes: R(s) = R exp([omega]x s)
            p = p_WB + s * nu[:3]
            R = R_WB @ geometry.rotation_exp(s * nu[3:])
            q, _ = cam.project(P, p, R)
            return features.line_feature(q[0], q[1])

        fd = (chi_after(H) - chi_after(-H)) / (2 * H)
        np.testing.assert_allclose(J @ nu, fd, rtol=1e-6, atol=1e-8)


def test_point_interaction_matrix_derivation_equals_closed_form():
    x, y, Z = sp.Symbol("x", real=True), sp.Symbol("y", real=True), sp.Symbol("Z", positive=True)
    derived = symbolic.point_interaction_matrix(x, y, Z)
    closed = symbolic.point_interaction_matrix_closed_form(x, y, Z)
    assert sp.simplify(derived - closed) == sp.zeros(2, 6)


def test_the_identity_check_on_the_unit_circles_proves_and_refutes():
    """R^T R = I for the ZYX rotation (the step in camera_twist_from_nu); R R and a stray angle are not I."""
    R, angles = symbolic.rotation_zyx(), (symbolic.phi, symbolic.beta, symbolic.alpha)
    assert symbolic.is_identity_on_unit_circles(R.T * R, angles)
    assert symbolic.is_identity_on_unit_circles(sp.eye(3), angles)
    assert not symbolic.is_identity_on_unit_circles(R * R, angles)
    assert not symbolic.is_identity_on_unit_circles(R.T * R + sp.diag(sp.sin(symbolic.phi) ** 2, 0, 0), angles)
    assert not symbolic.is_identity_on_unit_circles(R.T * R * sp.diag(1, 1, symbolic.phi), angles)


def test_point_interaction_matrix_against_moving_camera(rng):
    for _ in range(100):
        P = np.array([rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(0.5, 4)])
        twist = rng.normal(size=6)
        L = model.point_interaction_matrix(P[0] / P[2], P[1] / P[2], P[2])

        def proj(s):  # camera moves by the twist: the point moves by -v - w x P
            Pm = geometry.rotation_exp(-s * twist[3:]) @ (P - s * twist[:3])
            return Pm[:2] / Pm[2]

        fd = (proj(H) - proj(-H)) / (2 * H)
        np.testing.assert_allclose(L @ twist, fd, rtol=1e-6, atol=1e-8)


def test_twist_map_against_camera_motion(rng):
    """T^-1 nu equals the finite-difference camera twist, and T inverts it."""
    cam = Camera.paper_sim()
    for _ in range(50):
        p_WB, psi = _random_pose(rng)
        R_WB = geometry.rotation_wb(psi)
        nu = rng.normal(size=6)

        def pose(s):
            return cam.pose_in_world(p_WB + s * nu[:3], R_WB @ geometry.rotation_exp(s * nu[3:]))

        (pp, Rp), (pm, Rm) = pose(H), pose(-H)
        p0, R0 = cam.pose_in_world(p_WB, R_WB)
        v_c = R0.T @ (pp - pm) / (2 * H)
        W = R0.T @ (Rp - Rm) / (2 * H)
        w_c = np.array([W[2, 1], W[0, 2], W[1, 0]])
        Ti = model.camera_twist_from_nu(psi, cam)
        np.testing.assert_allclose(Ti @ nu, np.concatenate([v_c, w_c]), rtol=1e-6, atol=1e-8)
        np.testing.assert_allclose(model.twist_map_T(psi, cam) @ Ti, np.eye(6), atol=1e-12)


def test_paper_T_differs_only_by_the_missing_attitude_in_the_lever_arm_block():
    cam = Camera.paper_sim()
    level = np.zeros(3)
    np.testing.assert_allclose(model.twist_map_T_paper(level, cam), model.twist_map_T(level, cam), atol=1e-15)
    yawed = np.array([0.0, 0.0, 0.8])
    diff = model.twist_map_T(yawed, cam) - model.twist_map_T_paper(yawed, cam)
    assert np.abs(diff[:, :3]).max() < 1e-15 and np.abs(diff[3:]).max() < 1e-15
    R = geometry.rotation_wb(yawed)
    np.testing.assert_allclose(diff[:3, 3:], (R - np.eye(3)) @ geometry.skew(cam.t_BC) @ cam.R_BC, atol=1e-15)
    assert np.abs(diff[:3, 3:]).max() > 0.03   # 0.108 m lever arm at 46 deg yaw: not negligible
    no_lever = Camera(**{**_cam_kwargs(cam), "t_BC": np.zeros(3)})
    np.testing.assert_allclose(model.twist_map_T_paper(yawed, no_lever), model.twist_map_T(yawed, no_lever),
                               atol=1e-15)


def _cam_kwargs(cam):
    return dict(fu=cam.fu, fv=cam.fv, cu=cam.cu, cv=cam.cv, width=cam.width, height=cam.height,
                R_BC=cam.R_BC, t_BC=cam.t_BC)


# ------------------------------------------------------------- line feature
def test_vertical_line_through_the_centre():
    chi = features.line_feature([0.0, 0.3], [0.0, -0.3])
    np.testing.assert_allclose(chi, [np.pi / 2, 0.0], atol=1e-15)


@pytest.mark.parametrize("a", [-0.4, -0.05, 0.05, 0.4])
def test_vertical_line_with_lateral_offset(a):
    chi = features.line_feature([a, 0.2], [a, -0.5])
    np.testing.assert_allclose(chi, [np.pi / 2, a], atol=1e-15)


def test_line_feature_satisfies_the_line_equation_and_the_point_order_does_not_matter(rng):
    for _ in range(100):
        e1, e2 = rng.uniform(-1, 1, 2), rng.uniform(-1, 1, 2)
        if abs(e1[1] - e2[1]) < 1e-3:
            continue
        th, r = features.line_feature(e1, e2)
        assert 0 < th < np.pi
        for p in (e1, e2):
            assert abs(p[0] * np.sin(th) + p[1] * np.cos(th) - r) < 1e-12
        np.testing.assert_allclose(features.line_feature(e2, e1), [th, r], atol=1e-12)


def test_line_feature_is_continuous_across_pi_over_2():
    thetas = []
    for dx in np.linspace(-1e-3, 1e-3, 21):
        thetas.append(features.line_feature([0.0, 0.2], [dx, -0.2])[0])
    steps = np.abs(np.diff(thetas))
    # equal steps (dtheta = dx / |dy| = 2.5e-4 rad), no jump of pi where the paper's arctan would wrap
    assert steps.max() < 3e-4 and steps.max() < 1.01 * steps.min()
    assert thetas[0] > np.pi / 2 > thetas[-1]   # leaning right (dx > 0 at the top) lowers theta


def test_line_feature_agrees_with_the_paper_formula_modulo_pi(rng):
    for _ in range(100):
        e = rng.uniform(-1, 1, 4)
        if abs(e[3] - e[1]) < 1e-3 or abs(e[2] - e[0]) < 1e-3:
            continue
        ours = np.array(symbolic.line_feature(*map(sp.Float, e)).evalf(), dtype=float).ravel()
        paper = np.array(symbolic.line_feature_paper(*map(sp.Float, e)).evalf(), dtype=float).ravel()
        k = round((ours[0] - paper[0]) / np.pi)
        assert abs(ours[0] - paper[0] - k * np.pi) < 1e-12
        # shifting theta by pi flips the sign of r (same line, opposite normal)
        assert abs(ours[1] - (-1) ** k * paper[1]) < 1e-12


def test_points_from_chi_round_trip(rng):
    for _ in range(50):
        chi = np.array([rng.uniform(0.3, 2.8), rng.uniform(-0.5, 0.5)])
        e1, e2 = features.points_from_chi(chi, 0.0, -0.4)
        assert e1[1] == 0.0 and e2[1] == -0.4
        np.testing.assert_allclose(features.line_feature(e1, e2), chi, atol=1e-12)


def test_depth_from_width():
    assert features.depth_from_width(300.0, 1.5, 454.68) == pytest.approx(2.2734)


# ------------------------------------------------------------ unified model
@pytest.fixture(scope="module")
def params():
    return model.ModelParams.nominal(mass=1.5, camera=Camera.paper_sim(), D=1.5, rho_d=300.0)


def test_hover_is_an_equilibrium(params, rng):
    for _ in range(20):
        x = np.zeros(S.NX)
        x[S.CHI] = [rng.uniform(1.0, 2.0), rng.uniform(-0.3, 0.3)]
        x[S.ALPHA] = rng.uniform(-np.pi, np.pi)
        u = np.zeros(S.NU)
        u[S.C] = params.hover_thrust
        f = model.unified_dynamics(x, u, None, params)
        np.testing.assert_allclose(f, np.zeros(S.NX), atol=1e-12)


def test_thrust_and_gravity_signs(params):
    x = np.zeros(S.NX)
    x[S.THETA] = np.pi / 2
    u = np.array([0, 0, 0, 0.0])
    assert model.unified_dynamics(x, u, None, params)[S.VZ] == pytest.approx(-9.81)   # free fall: down
    u[S.C] = 2 * params.hover_thrust
    assert model.unified_dynamics(x, u, None, params)[S.VZ] == pytest.approx(9.81)    # twice hover: up
    x[S.PHI] = 0.2     # positive roll tilts the thrust towards -y_W
    u[S.C] = params.hover_thrust
    assert model.unified_dynamics(x, u, None, params)[S.VY] < 0


def test_forward_flight_over_a_centred_pipe_keeps_chi(params):
    """Flying along the pipe (body x, which is the image's vertical) leaves chi at (pi/2, 0)."""
    x = np.zeros(S.NX)
    x[S.THETA] = np.pi / 2
    x[S.VX] = 0.5
    u = np.array([0, 0, 0, params.hover_thrust])
    np.testing.assert_allclose(model.unified_dynamics(x, u, None, params)[S.CHI], 0, atol=1e-14)


def test_eskf_subsystem_reproduces_the_first_five_channels(params, rng):
    for _ in range(20):
        x = np.array([rng.uniform(1, 2), rng.uniform(-.3, .3), *rng.normal(size=3),
                      rng.uniform(-.3, .3), rng.uniform(-.3, .3), rng.uniform(-3, 3)])
        u = np.array([*rng.normal(size=3), rng.uniform(5, 25)])
        d = rng.normal(size=5)
        e1, e2 = features.points_from_chi(x[S.CHI], params.y1, params.y2)
        J = model.image_jacobian(np.concatenate([e1, e2]), [params.z1, params.z2], x[S.PSI], params.camera)
        A_s, B_s, grav = model.eskf_subsystem(J, x[S.PSI], params.mass)
        np.testing.assert_allclose(A_s @ x[:5] + B_s @ u + grav + d,
                                   model.unified_dynamics(x, u, d, params)[:5], atol=1e-12)
        ts = 0.01
        A_bar, B_bar, c_bar = model.eskf_matrices(J, x[S.PSI], params.mass, ts)
        xb = np.concatenate([x[:5], d])
        np.testing.assert_allclose(A_bar @ xb + B_bar @ u + c_bar,
                                   np.concatenate([x[:5] + ts * (A_s @ x[:5] + B_s @ u + grav + d), d]),
                                   atol=1e-12)


def test_eskf_gravity_term_keeps_hover_still(params):
    """With the signed gravity term a level hover stays put; the paper's +G g would climb at 2 g."""
    J = np.zeros((2, 6))
    A_bar, B_bar, c_bar = model.eskf_matrices(J, np.zeros(3), params.mass, 0.01)
    xb = np.zeros(10)
    xb[:2] = [np.pi / 2, 0]
    u = np.array([0, 0, 0, params.hover_thrust])
    np.testing.assert_allclose(A_bar @ xb + B_bar @ u + c_bar, xb, atol=1e-14)
    assert c_bar[S.VZ] == pytest.approx(-0.01 * 9.81)


# ---------------------------------------------------------------- bad input
def test_line_feature_rejects_coincident_points():
    with pytest.raises(ValueError, match="coincide"):
        features.line_feature([0.1, 0.2], [0.1, 0.2])


def test_line_feature_rejects_points_on_one_row():
    with pytest.raises(ValueError, match="one image row"):
        features.line_feature([0.1, 0.2], [0.4, 0.2])


def test_line_feature_rejects_bad_shapes():
    with pytest.raises(ValueError, match="eta1"):
        features.line_feature([0.1, 0.2, 0.3], [0.4, 0.2])


@pytest.mark.parametrize("rho", [0.0, -3.0, math.nan])
def test_depth_from_width_rejects_non_positive_width(rho):
    with pytest.raises(ValueError, match=r"depth_from_width.rho must be a finite number in \(0, inf\) px"):
        features.depth_from_width(rho, 1.5, 454.68)


def test_camera_rejects_non_orthonormal_rotation():
    with pytest.raises(ValueError, match="R_BC must be a proper rotation"):
        Camera(fu=400, fv=400, cu=320, cv=240, width=640, height=480, R_BC=np.diag([1.0, 1.0, 1.1]))
    with pytest.raises(ValueError, match="R_BC must be a proper rotation"):   # a reflection
        Camera(fu=400, fv=400, cu=320, cv=240, width=640, height=480, R_BC=np.diag([1.0, 1.0, -1.0]))


@pytest.mark.parametrize("cu,cv,field", [(700, 240, "cu"), (-1, 240, "cu"), (320, 481, "cv")])
def test_camera_rejects_principal_point_outside_the_image(cu, cv, field):
    with pytest.raises(ValueError, match=f"Camera.{field} must lie in the image"):
        Camera(fu=400, fv=400, cu=cu, cv=cv, width=640, height=480)


def test_camera_rejects_bad_focal_length():
    with pytest.raises(ValueError, match=r"Camera.fu must be a finite focal length in \(0, inf\) px, got 0"):
        Camera(fu=0, fv=400, cu=320, cv=240, width=640, height=480)


def test_model_rejects_bad_depths_and_shapes(params):
    with pytest.raises(ValueError, match="depths"):
        model.image_jacobian([0, 0.1, 0, -0.1], [2.0, -1.0], np.zeros(3), params.camera)
    with pytest.raises(ValueError, match=r"x \(state\) must be an array of shape \(8,\), got shape"):
        model.unified_dynamics(np.zeros(7), np.zeros(4), None, params)
    with pytest.raises(ValueError, match="ModelParams.mass"):
        model.ModelParams(mass=-1, camera=params.camera, y1=0, y2=-0.4, z1=2, z2=2)


def test_camera_presets():
    sim = Camera.paper_sim()
    assert (sim.width, sim.height, sim.fu, sim.cu, sim.cv) == (848, 480, 454.68, 424, 240)
    np.testing.assert_array_equal(sim.t_BC, [0.108, 0, -0.01])
    cf = Camera.crazyflie()
    assert (cf.width, cf.height) == (756, 560)
    assert cf.hfov_deg == pytest.approx(sim.hfov_deg, abs=0.5)
    assert features.depth_from_width(300, 0.2, cf.fu) == pytest.approx(0.27)
    # image top looks forward: a point ahead of the body projects above the principal point
    xy, Z = sim.project(np.array([1.0, 0.0, 0.0]), np.array([0, 0, 3.0]), np.eye(3))
    assert Z > 0 and xy[1] < 0 and abs(xy[0]) < 1e-12
