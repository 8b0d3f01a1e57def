"""The Riccati terminal cost: linearization, DARE, Assumption 1 (Eq. 27) on samples, the OCP option, J* shares."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest

from vs_lib import analysis, controllers, sim
from vs_lib.controllers import vmpc_terminal
from vs_lib.controllers.ocp import OcpOptions
from vs_lib.controllers.vmpc import VMPCController, build_vmpc_ocp
from vs_lib.controllers.vmpc_problem import VMPCParams
from vs_lib.model import geometry
from vs_lib.model import state as S
from vs_lib.sim import scenarios
from vs_lib.world.pipeline import Pipeline


@pytest.fixture(scope="module")
def scenario():
    return scenarios.paper_sim(pipeline=Pipeline.straight(20.0, 1.5))


@pytest.fixture(scope="module")
def riccati(scenario):
    return controllers.riccati_terminal_weight(VMPCParams(terminal="riccati"), scenario)


@pytest.fixture(scope="module")
def models(scenario):
    return {"paper": analysis.NonlinearErrorModel(VMPCParams(), scenario),
            "riccati": analysis.NonlinearErrorModel(VMPCParams(terminal="riccati"), scenario)}


def test_linearization_has_the_heading_mode_and_the_reduction_is_exact(scenario):
    lin = controllers.linearize_error_dynamics(VMPCParams(), scenario)
    A, B = lin.A, lin.B
    assert np.linalg.matrix_rank(control.ctrb(A, B)) == 7
    w = np.zeros(S.NX)
    w[S.THETA] = w[S.ALPHA] = 1.0                       # theta + alpha: the pipe's heading in W
    np.testing.assert_allclose(w @ A, w, atol=1e-12)
    np.testing.assert_allclose(w @ B, 0.0, atol=1e-12)
    v = np.zeros(S.NX)                                  # turning the whole scene about the vertical
    v[S.ALPHA], v[S.VY] = 1.0, scenario.v_hd
    np.testing.assert_allclose(A @ v, v, atol=1e-12)
    np.testing.assert_allclose(lin.Q @ v, 0.0, atol=1e-12)
    np.testing.assert_allclose(lin.T @ v, 0.0, atol=1e-12)
    # at the cruise r_dot depends on alpha (through the speed across the pipe): dropping alpha
    # alone would not be exact, the heading-frame coordinates are
    assert abs(A[S.R, S.ALPHA]) > 1e-3
    np.testing.assert_allclose(lin.T @ A, lin.A_r @ lin.T, atol=1e-12)
    np.testing.assert_allclose(lin.T @ B, lin.B_r, atol=1e-12)
    np.testing.assert_allclose(lin.C_r @ lin.T, lin.C_o, atol=1e-12)
    assert np.linalg.matrix_rank(control.ctrb(lin.A_r, lin.B_r)) == 7
    assert np.linalg.matrix_rank(control.obsv(lin.A_r, np.sqrt(np.diag(VMPCParams().phi)) @ lin.C_r)) == 7
    mg = scenario.vehicle.mass * 9.81
    np.testing.assert_allclose(np.diag(lin.R), [0.05, 0.05, 0.01, 1e-3 / mg ** 2])


def test_the_linear_model_is_the_jacobian_of_the_ocps_step(scenario):
    lin = controllers.linearize_error_dynamics(VMPCParams(), scenario)
    ocp = build_vmpc_ocp(VMPCParams(), scenario)
    rng = np.random.default_rng(3)
    e, d = 1e-6 * rng.standard_normal(S.NX), 1e-6 * rng.standard_normal(S.NU)
    x1 = np.array(ocp.F(lin.x_ref + e, lin.u_ref + d, lin.p_ref)).ravel() - lin.x_ref
    np.testing.assert_allclose(x1, lin.A @ e + lin.B @ d, atol=1e-11)   # second order: ~1e-12


def test_riccati_weight_is_symmetric_psd_and_solves_the_dare(riccati):
    P_N, K, info = riccati
    lin = info.lin
    np.testing.assert_allclose(P_N, P_N.T, atol=1e-12)
    ev = np.linalg.eigvalsh(P_N)
    assert ev[0] > -1e-10 * ev[-1] and np.sum(ev > 1e-8 * ev[-1]) == 7       # PSD, rank 7
    res = controllers.dare_residual(info.P_lqr, lin.A_r, lin.B_r, lin.Q_r, lin.R)
    assert np.max(np.abs(res)) < 1e-9 * np.max(np.abs(info.P_lqr))
    assert info.dare_residual < 1e-9 * np.max(np.abs(info.P_lqr))
    assert np.all(np.linalg.eigvalsh(info.P_lqr) > 0)
    np.testing.assert_allclose(info.P_r, (1 + info.margin) * info.P_lqr)
    np.testing.assert_allclose(info.L @ info.L.T, info.P_r, atol=1e-12)
    K_lqr = np.linalg.solve(lin.R + lin.B_r.T @ info.P_lqr @ lin.B_r, lin.B_r.T @ info.P_lqr @ lin.A_r)
    np.testing.assert_allclose(info.K_r, K_lqr, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(K, info.K_r @ lin.T)
    assert np.max(np.abs(np.linalg.eigvals(lin.A_r - lin.B_r @ info.K_r))) < 0.9
    assert info.margin == VMPCParams().terminal_margin


def test_linear_decrease_holds_to_numerical_precision(scenario, riccati):
    _, _, info = riccati
    lin = info.lin
    E = analysis.sample_errors(500, 1.0, rng=0)
    # without the margin the LQR turns Eq. (27) into an equality
    P0, K0, _ = controllers.riccati_terminal_weight(VMPCParams(terminal="riccati"), scenario, margin=0.0)
    rep = analysis.check_terminal_decrease(P0, K0, lin.A, lin.B, lin.Q, lin.R, E)
    assert rep.linear.share_holds == 1.0 and rep.nonlinear is None
    V0 = np.einsum("ij,jk,ik->i", E, P0, E)
    assert np.max(np.abs(rep.linear.gaps)) < 1e-12 * np.max(V0)
    # with it, the slack is exactly kappa times the stage cost
    P_N, K, _ = riccati
    rep = analysis.check_terminal_decrease(P_N, K, lin.A, lin.B, lin.Q, lin.R, E)
    assert rep.linear.share_holds == 1.0
    assert rep.linear.worst_relative == pytest.approx(-info.margin, abs=1e-9)


def test_nonlinear_decrease_holds_near_the_reference(scenario, riccati, models):
    """Measured (seed 0, 2000 samples): 100 % at scale 0.3, 97.2 % at scale 1, 86.5 % at scale 2."""
    P_N, K, info = riccati
    lin = info.lin
    small = analysis.sample_errors(1000, 0.3, rng=0)      # |theta| <= 0.015 rad, |v| <= 0.03 m/s, tilt <= 0.015 rad ...
    rep = analysis.check_terminal_decrease(P_N, K, lin.A, lin.B, lin.Q, lin.R, small, nonlinear=models["riccati"])
    assert rep.nonlinear.share_holds >= 0.99
    assert rep.nonlinear.inputs_within_bounds == 1.0
    box = analysis.sample_errors(1000, 1.0, rng=0)        # the box NEIGHBOURHOOD itself
    rep = analysis.check_terminal_decrease(P_N, K, lin.A, lin.B, lin.Q, lin.R, box, nonlinear=models["riccati"])
    assert 0.93 <= rep.nonlinear.share_holds < 1.0
    assert rep.nonlinear.median_relative < -0.15
    # without the margin the cubic remainder decides the sign: about half fail
    P0, K0, _ = controllers.riccati_terminal_weight(VMPCParams(terminal="riccati"), scenario, margin=0.0)
    nl0 = analysis.NonlinearErrorModel(VMPCParams(terminal="riccati", terminal_margin=0.0), scenario)
    rep0 = analysis.check_terminal_decrease(P0, K0, lin.A, lin.B, lin.Q, lin.R, small, nonlinear=nl0)
    assert 0.3 < rep0.nonlinear.share_holds < 0.8


def test_the_papers_terminal_weight_violates_assumption_1(riccati, models):
    """Measured: Phi_N = Phi fails on every sample, linear and nonlinear, at every scale tried."""
    _, K, info = riccati
    lin = info.lin
    E = analysis.sample_errors(1000, 1.0, rng=1)
    K1 = analysis.one_step_gain(lin.Q, lin.A, lin.B, lin.R)   # the best delta(e) for the linear model
    for gain in (K1, K):
        rep = analysis.check_terminal_decrease(lin.Q, gain, lin.A, lin.B, lin.Q, lin.R, E, nonlinear=models["paper"])
        assert rep.linear.share_holds < 0.01
        assert rep.nonlinear.share_holds < 0.01
        assert rep.linear.median_relative > 0.1          # the violation is a sizeable share of the stage cost


def test_the_ocps_terminal_costs_are_the_quadratic_forms_to_second_order(riccati, models):
    P_N, _, info = riccati
    E = analysis.sample_errors(20, 1e-3, rng=2)
    quad = lambda M: np.einsum("ij,jk,ik->i", E, M, E)
    np.testing.assert_allclose(models["riccati"].terminal(E), quad(P_N), rtol=1e-3)
    np.testing.assert_allclose(models["paper"].terminal(E), quad(info.lin.Q), rtol=1e-3)
    D = -E @ np.ones((S.NX, S.NU)) * 1e-3
    np.testing.assert_allclose(models["paper"].stage(E, D),
                               quad(info.lin.Q) + np.einsum("ij,jk,ik->i", D, info.lin.R, D), rtol=1e-3)


def test_nonlinear_model_step_is_the_ocps_step(scenario, models):
    ocp = build_vmpc_ocp(VMPCParams(), scenario)
    nl = models["paper"]
    E, D = analysis.sample_errors(3, 1.0, rng=4), np.array([[0.1, -0.2, 0.05, 0.3]] * 3)
    for e, d, e1 in zip(E, D, nl.step(E, D)):
        x1 = np.array(ocp.F(nl.x_ref + e, nl.u_ref + d, nl.p_ref)).ravel()
        np.testing.assert_allclose(e1, x1 - nl.x_ref, atol=1e-12)


def test_heading_frame_error_is_yaw_invariant_and_tilts_against_the_disturbance():
    rng = np.random.default_rng(5)
    x = np.r_[1.6, 0.05, 0.4, -0.1, 0.02, 0.03, -0.02, 0.3]
    p = np.r_[0.0, 0.0, -0.3, 0.2, -0.5, 2.2, 2.3, 0.5, 0.05]
    e = controllers.heading_frame_error(x, p)
    for s in rng.uniform(-3, 3, 3):                    # turn heading, velocity and disturbance together
        c, si = math.cos(s), math.sin(s)
        Rz = np.array([[c, -si], [si, c]])
        xs, ps = x.copy(), p.copy()
        xs[S.ALPHA] += s
        xs[S.VX:S.VY + 1] = Rz @ x[S.VX:S.VY + 1]
        ps[2:4] = Rz @ p[2:4]
        np.testing.assert_allclose(controllers.heading_frame_error(xs, ps), e, atol=1e-12)
    # the reference attitude points the thrust along (-d_x, -d_y, g - d_z)
    phi_ref, beta_ref = x[S.PHI] - e[5], x[S.BETA] - e[6]
    thrust_dir = geometry.rotation_wb([phi_ref, beta_ref, x[S.ALPHA]]) @ [0, 0, 1]
    a = np.array([-p[2], -p[3], 9.81 - p[4]])
    np.testing.assert_allclose(thrust_dir, a / np.linalg.norm(a), atol=1e-12)
    # level for d_hat = 0
    p0 = p.copy()
    p0[:5] = 0
    assert controllers.heading_frame_error(x, p0)[5] == pytest.approx(x[S.PHI])
    with pytest.raises(ValueError, match="x must be"):
        controllers.heading_frame_error(x[:7], p)


def test_paper_terminal_is_unchanged_and_riccati_changes_only_the_terminal(scenario):
    paper = build_vmpc_ocp(VMPCParams(), scenario)
    explicit = build_vmpc_ocp(VMPCParams(phi_N=VMPCParams().phi), scenario)
    ric = build_vmpc_ocp(VMPCParams(terminal="riccati"), scenario)
    x = np.r_[1.6, 0.05, 0.4, -0.1, 0.02, 0.03, -0.02, 0.3]
    u = np.r_[0.1, -0.1, 0.05, 15.0]
    p = np.r_[np.zeros(5), 2.27, 2.27, 0.5, 0.0]
    np.testing.assert_allclose(np.array(paper.rN(x, p)), np.array(explicit.rN(x, p)))
    np.testing.assert_allclose(np.array(paper.r(x, u, p)), np.array(ric.r(x, u, p)))
    np.testing.assert_allclose(np.array(paper.F(x, u, p)), np.array(ric.F(x, u, p)))
    assert ric.rN(x, p).shape == (7, 1)


def test_nominal_loop_riccati_keeps_the_proofs_decrease_where_the_paper_diverges(scenario):
    """The MPC on its own model (Theorem 1's setting), N = 5: paper's terminal drifts off, Riccati's converges."""
    x_ref, u_ref, p_ref = vmpc_terminal.reference(scenario)
    x0 = x_ref.copy()
    x0[S.THETA] += 0.2
    x0[S.R], x0[S.VX] = 0.15, 0.0
    out = {}
    for term in ("paper", "riccati"):
        ocp = build_vmpc_ocp(VMPCParams(terminal=term, ocp=OcpOptions(N=5)), scenario)
        out[term] = analysis.nominal_closed_loop(ocp, x0, p_ref, 60, u_guess=u_ref)
        assert out[term]["success"].all()
    z = {k: controllers.heading_frame_error(o["x"][-1], p_ref) for k, o in out.items()}
    assert np.max(np.abs(z["riccati"])) < 1e-3
    assert np.max(np.abs(z["paper"])) > 1.0                     # drifted away sideways
    sh = {k: analysis.decrease_shares(o["cost"], o["stage_cost"]) for k, o in out.items()}
    assert sh["riccati"].proof >= 0.95 and sh["riccati"].decrease == 1.0
    assert sh["paper"].decrease < 0.6


def test_riccati_vmpc_completes_a_short_closed_loop(scenario):
    sc = scenario.replace(t_max=20.0, start_lateral=0.3)
    res = sim.run(sc, VMPCController(prediction=True, params=VMPCParams(terminal="riccati")), seed=0)
    m = res.metrics
    assert m["failure_reason"] in (None, sim.TIMEOUT), m["failure_reason"]
    assert m["sim_time_s"] == pytest.approx(20.0, abs=0.02)
    assert m["ctrl_solver_failures"] == 0
    assert m["max_abs_r"] < 0.25 and m["rmse_r"] < 0.06
    dg = res.log.diagnostics
    ok = np.isfinite(dg["cost"])
    assert ok.mean() > 0.95
    assert np.all(dg["stage_cost"][ok] <= dg["cost"][ok] + 1e-15)
    J, l = dg["cost"], dg["stage_cost"]
    # measured: over the first 2 s, J* fell on 97 % of the one-tp steps, by about one stage cost
    # (median ratio -1.10); afterwards it sits on the floor N l of the thrust weight (the plant's
    # 5 % thrust-map error keeps c away from m g), where the proof's inequality cannot hold
    sh = analysis.decrease_shares(J[:200], l[:200], lag=10)
    assert sh.decrease > 0.9 and sh.median_ratio < -0.8
    late = analysis.decrease_shares(J[1000:], l[1000:], lag=10)
    assert late.proof == 0.0
    assert J[-2] == pytest.approx(VMPCParams().ocp.N * l[-2], rel=0.01)


def test_decrease_shares_on_a_made_up_sequence():
    J = np.array([10.0, 8.0, 7.5, 7.6, np.nan, 7.0])
    l = np.array([1.0, 1.0, 1.0, 1.0, 1.0, 1.0])
    s = analysis.decrease_shares(J, l)
    assert s.n == 3 and s.proof == pytest.approx(1 / 3) and s.decrease == pytest.approx(2 / 3)
    assert analysis.decrease_shares(J, l, stage_scale=0.1).proof == pytest.approx(2 / 3)
    assert analysis.decrease_shares(J, l, lag=2).n == 3           # (10, 7.5), (8, 7.6), (7.6, 7)
    with pytest.raises(ValueError, match="lag"):
        analysis.decrease_shares(J, l, lag=0)


@pytest.mark.parametrize("kw,match", [
    (dict(terminal="lqr"), "VMPCParams.terminal must be one of"),
    (dict(terminal="Riccati"), "VMPCParams.terminal must be one of"),
    (dict(terminal_margin=-0.1), "VMPCParams.terminal_margin"),
    (dict(terminal_margin=math.nan), "VMPCParams.terminal_margin"),
    (dict(terminal="riccati", phi_N=(1.0, 1.0, 1.0, 1.0)), "VMPCParams.phi_N"),
    (dict(terminal="riccati", psi_c=0.0), "psi_c"),
    (dict(terminal="riccati", psi=(0.05, 0.0, 0.01)), "psi"),
])
def test_invalid_terminal_options(kw, match):
    with pytest.raises(ValueError, match=match):
        VMPCParams(**kw)


def test_riccati_weight_rejects_a_bad_margin(scenario):
    with pytest.raises(ValueError, match="margin"):
        controllers.riccati_terminal_weight(VMPCParams(), scenario, margin=-1.0)
