"""The ESKF's fast step (:meth:`vs_lib.estimation.ESKF.step`) against the readable reference.

The reference is the step as the textbook functions write it, as ``ESKF.step`` computed it before
its fast path: :func:`vs_lib.model.image_jacobian`, :func:`vs_lib.model.eskf_matrices` (Eq. 14),
:func:`vs_lib.estimation.eskf.filtered_estimate` and :func:`vs_lib.estimation.eskf.eskf_step`
(Eq. 15), the NIS by ``numpy.linalg.solve``. "Equal" is to 1e-12 of each array's largest entry.

The closed loop is checked by replay: a mission's estimator inputs (time, state measurement, frame,
applied input) are recorded tick by tick, and the fast filter and the reference one are run on them.
(Comparing the closed loop's own numbers does not work: the solver carries a difference of one
rounding in the estimate into the flight, and the noise-free mission's RMSE is itself round-off.)
"""

from __future__ import annotations

import copy
import math
import pickle

import casadi as ca
import numpy as np
import pytest

from vs_lib import model, sim
from vs_lib.controllers import make_controller
from vs_lib.estimation import eskf
from vs_lib.estimation import eskf_function as F
from vs_lib.estimation.eskf import CHI, D, NX_BAR, NY, THETA_MARGIN, V, ESKF, ESKFParams
from vs_lib.estimation.feature_estimator import FeatureEstimator
from vs_lib.estimation.health import HealthParams, filter_problem, pseudo_measurement_nis
from vs_lib.model import compile_cache
from vs_lib.model.camera import Camera
from vs_lib.model.features import FeatureRows, points_from_chi
from vs_lib.sim import scenarios
from vs_lib.vehicle.commands import CtbrCommand

TOL = 1e-12
MASS = 1.5


def _assert_close(a, b, what=""):
    """``|a - b| <= TOL * max|b|``, entry by entry."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    assert a.shape == b.shape, what
    scale = max(float(np.abs(b).max()), 1e-300)
    err = float(np.abs(a - b).max()) / scale
    assert err <= TOL, f"{what}: relative difference {err:.2e}"


class ReferenceESKF(ESKF):
    """The filter stepped by the readable functions (the reference of the fast path)."""

    def reset(self, chi0, v0) -> None:
        super().reset(chi0, v0)
        self.ref = {"K": np.zeros((NX_BAR, NY)), "P_filt": self.P.copy(), "nis": 0.0}

    @property
    def K(self):
        return self.ref["K"]

    @property
    def P_filt(self):
        return self.ref["P_filt"]

    @property
    def nis(self):
        return self.ref["nis"]

    def chi_nis(self, chi_meas) -> float:
        e = np.asarray(chi_meas, float) - self.x_hat[CHI]
        return float(e @ np.linalg.solve(self.P[CHI, CHI] + self.R0[CHI, CHI], e))

    def step(self, ts, y, u, psi, eta=None, z=None, fresh=True):
        x, P, C = self.x_hat, self.P, eskf.C_BAR
        if eta is None:
            chi = x[CHI].copy()
            chi[0] = min(max(chi[0], THETA_MARGIN), math.pi - THETA_MARGIN)
            eta = np.concatenate(points_from_chi(chi, *self.rows_y))
        J = model.image_jacobian(eta, z, psi, self.camera)
        A, B, c = model.eskf_matrices(J, psi, self.mass, ts)
        R = self.R0 if fresh else self.R1
        y = np.asarray(y, float)
        self.innovation = y - C @ x
        self.ref = {"nis": float(self.innovation @ np.linalg.solve(C @ P @ C.T + R, self.innovation))}
        self.x_filt, self.ref["P_filt"] = eskf.filtered_estimate(x, P, y, R, self.alpha)
        self.x_hat, self.P, self.ref["K"] = eskf.eskf_step(x, P, y, u, A, B, c, R, self.Q1, self.Q2, self.alpha,
                                                          self.params.variant)
        return self.x_hat


class ReferenceFeatureEstimator(FeatureEstimator):
    """:class:`FeatureEstimator` on :class:`ReferenceESKF`."""

    def reset(self, scenario) -> None:
        super().reset(scenario)
        f = self.eskf
        self.eskf = ReferenceESKF(f.params, f.camera, f.mass, f.rows_y)


def _setup():
    cam = Camera.paper_sim()
    return cam, FeatureRows.for_camera(cam).normalized(cam)


def _step_inputs(rng, n, rows):
    """``n`` steps ``(ts, y, u, psi, eta, z, fresh)``: a wandering line, velocity and attitude, noisy measurements."""
    chi0 = np.array([math.pi / 2, 0.0])
    chi, v, psi = chi0 + [0.05, 0.1], np.array([0.5, 0.0, 0.1]), np.zeros(3)
    out = []
    for _ in range(n):
        chi = chi0 + 0.95 * (chi - chi0) + rng.normal(0.0, [0.03, 0.02])
        v = 0.95 * v + rng.normal(0.0, 0.05, 3)
        psi = 0.9 * psi + rng.normal(0.0, 0.05, 3)
        fresh = bool(rng.random() < 0.3)
        ts = 0.01 if rng.random() < 0.7 else float(rng.uniform(0.005, 0.2))   # "eskf" mode: the time since the last frame
        y = np.concatenate((chi + rng.normal(0.0, 0.02, 2), v + rng.normal(0.0, 0.05, 3)))
        u = np.array([*rng.normal(0.0, 0.3, 3), MASS * model.GRAVITY + rng.normal(0.0, 1.0)])
        # J at the frame's points (fresh frames and some others), else at the estimated chi (prediction)
        eta = np.concatenate(points_from_chi(y[CHI], *rows)) if fresh or rng.random() < 0.2 else None
        out.append((ts, y, u, psi.copy(), eta, rng.uniform(0.8, 3.0, 2), fresh))
    return out


PARAMS = {"as-printed": ESKFParams(), "bai": ESKFParams(variant="bai"), "authors": ESKFParams.authors(),
          "step-scaled": ESKFParams.step_scaled(0.01, 1 / 15)}


@pytest.mark.parametrize("compile_step", [None, False], ids=["compiled", "casadi-vm"])
@pytest.mark.parametrize("name", list(PARAMS))
def test_the_fast_step_equals_the_reference(name, compile_step):
    cam, rows = _setup()
    fast, ref = ESKF(PARAMS[name], cam, MASS, rows, compile_step), ReferenceESKF(PARAMS[name], cam, MASS, rows)
    compiles = compile_step is None and compile_cache.find_compiler() is not None
    assert fast.backend in (("compiled", "cached") if compiles else ("casadi-vm",))
    for f in (fast, ref):
        f.reset([math.pi / 2 + 0.05, 0.1], [0.5, 0.0, 0.1])
    handed_out = []
    for k, (ts, y, u, psi, eta, z, fresh) in enumerate(_step_inputs(np.random.default_rng(7), 300, rows)):
        out = fast.step(ts, y, u, psi, eta=eta, z=z, fresh=fresh)
        ref.step(ts, y, u, psi, eta=eta, z=z, fresh=fresh)
        assert out is fast.x_hat
        for attr in ("x_hat", "P", "K", "x_filt", "P_filt", "innovation"):
            _assert_close(getattr(fast, attr), getattr(ref, attr), f"step {k}: {attr}")
        assert fast.nis == pytest.approx(ref.nis, rel=TOL)
        assert np.array_equal(fast.P, fast.P.T)           # symmetric to the last bit, as the reference
        if k % 50 == 0:
            handed_out.append([(a, a.copy()) for a in (fast.x_hat, fast.P, fast.x_filt, fast.K, fast.P_filt)])
    # the filter never writes into an array it handed out
    for arrays in handed_out:
        for a, kept in arrays:
            np.testing.assert_array_equal(a, kept)


def test_without_a_compiler_the_step_runs_on_the_virtual_machine(monkeypatch):
    monkeypatch.setattr(F, "find_compiler", lambda: None)
    cam, rows = _setup()
    f = ESKF(ESKFParams(), cam, MASS, rows)
    assert f.backend == "casadi-vm"
    f.reset([math.pi / 2, 0.0], [0.5, 0.0, 0.0])
    (ts, y, u, psi, eta, z, fresh), = _step_inputs(np.random.default_rng(1), 1, rows)
    assert np.all(np.isfinite(f.step(ts, y, u, psi, eta=eta, z=z, fresh=fresh)))


def test_the_step_functions_model_matrices_are_the_generated_ones():
    """``J`` (Eq. 7-9) and ``A_bar``, ``B_bar``, ``c_bar`` (Eq. 14) as the step function builds them."""
    cam, rows = _setup()
    f = ESKF(ESKFParams(), cam, MASS, rows)
    a, c = ca.SX.sym("a", F.N_A), ca.SX.sym("c", F.N_C)
    matrices = ca.Function("matrices", [a, c], list(F.model_matrices(a, c)))
    rng = np.random.default_rng(3)
    for _ in range(100):
        eta = np.array([rng.normal(0, 0.3), rng.uniform(-0.5, 0.0), rng.normal(0, 0.3), rng.uniform(0.05, 0.5)])
        z, psi, ts = rng.uniform(0.5, 4.0, 2), rng.normal(0, 0.2, 3), float(rng.choice([0.01, rng.uniform(1e-3, 0.2)]))
        av = np.zeros(F.N_A)
        av[F.A_ETA:F.A_ETA + 4], av[F.A_Z:F.A_Z + 2], av[F.A_PSI:F.A_PSI + 3], av[F.A_TS] = eta, z, psi, ts
        J, A, B, c_bar = (np.array(v) for v in matrices(av, f._c))
        J_ref = model.image_jacobian(eta, z, psi, cam)
        np.testing.assert_array_equal(f._jacobian(eta, z, psi), J_ref)   # the same expression on the same floats
        A_ref, B_ref, c_ref = model.eskf_matrices(J_ref, psi, MASS, ts)
        for what, x, x_ref in (("J", J, J_ref), ("A", A, A_ref), ("B", B, B_ref), ("c", c_bar.ravel(), c_ref)):
            _assert_close(x, x_ref, what)


def test_the_predictor_jacobian_is_the_models():
    cam, rows = _setup()
    pred = eskf.FeaturePredictor(cam)
    eta, z, psi = np.array([0.1, rows[0], -0.05, rows[1]]), np.array([1.5, 1.6]), np.array([0.02, -0.01, 0.7])
    pred.correct([1.5, 0.1], eta, z, psi)
    np.testing.assert_array_equal(pred.J, model.image_jacobian(eta, z, psi, cam))


def test_the_2x2_nis_is_the_solve():
    rng = np.random.default_rng(5)
    for _ in range(200):
        G = rng.normal(size=(2, 2))
        P_chi, R_chi = G @ G.T, np.diag(rng.uniform(1e-3, 0.2, 2))
        pred, prior = rng.normal(size=2), rng.normal(size=2)
        e = pred - prior
        expect = float(e @ np.linalg.solve(P_chi + R_chi, e))
        assert pseudo_measurement_nis(pred, prior, P_chi, R_chi) == pytest.approx(expect, rel=TOL)
        assert eskf.nis_2x2(*e, *(P_chi + R_chi).ravel()) == pytest.approx(expect, rel=TOL)
    assert pseudo_measurement_nis([1.0, 0.0], [0.0, 0.0], np.ones((2, 2)), np.zeros((2, 2))) == math.inf
    assert pseudo_measurement_nis([math.nan, 0.0], [0.0, 0.0], np.eye(2), np.eye(2)) == math.inf
    with pytest.raises(np.linalg.LinAlgError):
        eskf.nis_2x2(1.0, 0.0, 1.0, 1.0, 1.0, 1.0)


def test_chi_nis_is_the_reference():
    cam, rows = _setup()
    fast, ref = ESKF(ESKFParams(), cam, MASS, rows), ReferenceESKF(ESKFParams(), cam, MASS, rows)
    for f in (fast, ref):
        f.reset([math.pi / 2, 0.0], [0.5, 0.0, 0.0])
    for ts, y, u, psi, eta, z, fresh in _step_inputs(np.random.default_rng(11), 40, rows):
        for f in (fast, ref):
            f.step(ts, y, u, psi, eta=eta, z=z, fresh=fresh)
        assert fast.chi_nis(y[CHI] + 0.1) == pytest.approx(ref.chi_nis(y[CHI] + 0.1), rel=TOL)


def test_filter_problem_measures_the_asymmetry_as_before():
    P = np.diag(np.arange(1.0, 11.0))
    assert filter_problem(np.zeros(10), P, HealthParams()) is None
    P_neg_zero = P.copy()
    P_neg_zero[0, 1] = -0.0                                # equal to its mirror, not bit for bit
    assert filter_problem(np.zeros(10), P_neg_zero, HealthParams()) is None
    P_asym = P.copy()
    P_asym[2, 7] = 1e-3
    asym = float(np.max(np.abs(P_asym - P_asym.T))) / float(np.max(np.abs(P_asym)))
    assert filter_problem(np.zeros(10), P_asym, HealthParams()) == (
        f"covariance not symmetric (relative asymmetry {asym:.3g} > {HealthParams().max_asymmetry:g})")
    x = np.zeros(10)
    x[V] = [30.0, 40.0, 0.0]
    assert filter_problem(x, P, HealthParams()) is None
    assert filter_problem(x, P, HealthParams(max_speed=49.0)) == "speed estimate 50 m/s > 49 m/s"
    x[D] = [0, 0, 0, -2e3, 0]
    assert filter_problem(x, P, HealthParams(max_speed=60.0)) == "|d_hat| 2e+03 > 1000"


def test_the_fast_step_refuses_what_the_model_refuses():
    cam, rows = _setup()
    f = ESKF(ESKFParams(), cam, MASS, rows)
    f.reset([math.pi / 2, 0.0], [0.5, 0.0, 0.0])
    y, u, psi, z = np.array([1.57, 0.0, 0.5, 0.0, 0.0]), np.array([0, 0, 0, 14.7]), np.zeros(3), np.array([1.5, 1.6])
    eta = np.array([0.0, rows[0], 0.0, rows[1]])
    with pytest.raises(ValueError, match=r"z \(depths of eta1, eta2\) must be > 0 m"):
        f.step(0.01, y, u, psi, eta=eta, z=[1.5, -1.0])
    with pytest.raises(ValueError, match="eta points must lie on two different image rows"):
        f.step(0.01, y, u, psi, eta=[0.0, 0.1, 0.2, 0.1], z=z)
    with pytest.raises(ValueError, match=r"psi must be an array of shape \(3,\) with finite entries"):
        f.step(0.01, y, u, [0.0, math.nan, 0.0], eta=eta, z=z)
    with pytest.raises(ValueError, match=r"eta must be an array of shape \(4,\)"):
        f.step(0.01, y, u, psi, eta=eta[:3], z=z)
    with pytest.raises(ValueError, match=r"ts must be a finite sampling time in \(0, inf\) s"):
        f.step(0.0, y, u, psi, eta=eta, z=z)
    with pytest.raises(ValueError, match="z .* is needed"):
        f.step(0.01, y, u, psi)
    with pytest.raises(ValueError, match=r"ESKF.mass must be a finite number in \(0, inf\) kg"):
        ESKF(ESKFParams(), cam, 0.0, rows)


def test_a_copied_filter_steps_on_its_own():
    """The work arrays' views are bound again in a copy (deepcopy, pickle): a copy steps as the original."""
    cam, rows = _setup()
    f = ESKF(ESKFParams(), cam, MASS, rows)
    f.reset([math.pi / 2, 0.0], [0.5, 0.0, 0.0])
    seq = _step_inputs(np.random.default_rng(2), 30, rows)
    for ts, y, u, psi, eta, z, fresh in seq[:10]:
        f.step(ts, y, u, psi, eta=eta, z=z, fresh=fresh)
    copies = [copy.deepcopy(f), pickle.loads(pickle.dumps(f))]
    for ts, y, u, psi, eta, z, fresh in seq[10:]:
        for g in (f, *copies):
            g.step(ts, y, u, psi, eta=eta, z=z, fresh=fresh)
    for g in copies:
        np.testing.assert_array_equal(g.x_hat, f.x_hat)
        np.testing.assert_array_equal(g.P, f.P)


# ------------------------------------------------------------------ the closed loop, replayed
class _Recorder:
    """Flies a controller unchanged and keeps what its estimator is given each tick.

    The ESKF-PRE-VMPC controller hands its estimator the input it applied at the previous tick:
    its rate command (``CtbrCommand``) or, in a hold, the hover thrust with zero rates.
    """

    def __init__(self, inner):
        self.inner, self.name, self.ticks = inner, inner.name, []

    def reset(self, scenario) -> None:
        self.inner.reset(scenario)
        self._hover = np.array([0.0, 0.0, 0.0, scenario.vehicle.mass * model.GRAVITY])
        self._u = self._hover

    def update(self, t, meas, image):
        self.ticks.append((t, copy.deepcopy(meas), copy.deepcopy(image), self._u.copy()))
        cmd = self.inner.update(t, meas, image)
        self._u = np.r_[cmd.omega, cmd.c] if isinstance(cmd, CtbrCommand) else self._hover
        return cmd

    def diagnostics(self) -> dict:
        return self.inner.diagnostics()

    def events(self) -> dict:
        return self.inner.events()

    @property
    def failsafe(self):
        return self.inner.failsafe


def _replay(estimator, scenario, ticks):
    estimator.reset(scenario)
    out = []
    for t, meas, image, u in ticks:
        est = estimator.update(t, meas, image, u=u)
        ek = estimator.eskf
        out.append(None if est is None else (np.r_[est.chi, est.v, est.d_hat], ek.x_hat.copy(), ek.P.copy()))
    return out


@pytest.mark.parametrize("scenario", [scenarios.paper_sim(t_max=3),
                                      scenarios.paper_sim(sigma2=0.01, noise_placement="state+chi", t_max=3)],
                         ids=["paper-sim", "noisy-state+chi"])
def test_a_mission_replayed_through_the_fast_and_the_reference_filter(scenario):
    rec = _Recorder(make_controller("eskf-pre-vmpc"))
    res = sim.run(scenario, rec, seed=0)
    if scenario.name == "paper-sim":   # the recorder changes nothing: the mission the name flies
        plain = sim.run(scenario, "eskf-pre-vmpc", seed=0).metrics
        assert (res.metrics["rmse_theta"], res.metrics["rmse_r"]) == (plain["rmse_theta"], plain["rmse_r"])
    assert len(rec.ticks) > 250
    used = rec.inner.estimator
    fast = _replay(FeatureEstimator(used.mode, used.params, used.health), scenario, rec.ticks)
    # the replay is the mission's filter: the same estimates as the mission logged, to the bit
    logged = np.column_stack([res.log.diagnostics[k][:len(rec.ticks)]
                              for k in ("chi_hat_theta", "chi_hat_r", *(f"d_hat_{i}" for i in range(5)))])
    replayed = np.array([np.r_[o[0][CHI], o[0][D]] if o is not None else np.full(7, np.nan) for o in fast])
    np.testing.assert_array_equal(replayed, logged)
    ref_est = ReferenceFeatureEstimator(used.mode, used.params, used.health)
    ref = _replay(ref_est, scenario, rec.ticks)
    assert [o is None for o in fast] == [o is None for o in ref]
    for k, (a, b) in enumerate(zip(fast, ref)):
        if a is not None:
            for what, x, y in zip(("estimate", "x_hat", "P"), a, b):
                _assert_close(x, y, f"tick {k}: {what}")
    counts = [(e.n_fresh, e.n_rejected, e.n_pseudo_rejected, e.n_resets) for e in (used, ref_est)]
    assert counts[0] == counts[1]
