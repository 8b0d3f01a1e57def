"""Coursework: exercises with automatic feedback, and an instructor mode that proves them solvable.

An :class:`Exercise` has a key, the notebook it belongs to, a short statement,
a hint, a ``check`` that takes the student's object (a function, a number, a
parameter tuple) and returns :class:`Feedback`, and a ``reference`` solution.
Checks test behaviour, never text: a function is evaluated at seeded random
points against the library's own implementation (the first wrong entry is
named with its row, column, the value got, the value expected and the
input), and a choice of gains or weights is flown in a short closed loop and
compared with a specification. Where a wrong answer matches a typical mistake
(a sign, a transpose, degrees for radians, a missing factor) the feedback
says which.

In a notebook an exercise cell reads::

    def my_depth(rho, D, fu):
        raise NotImplementedError("your code here")

    exercises.report("depth-from-width", exercises.answer("depth-from-width", my_depth))

:func:`answer` returns the student's object, or the reference solution in
instructor mode (environment variable ``VS_INSTRUCTOR=1``). :func:`report`
checks and prints the feedback; a placeholder (a function that raises
``NotImplementedError``, ``...`` or None) is reported as "not attempted" and
the notebook runs on. ``python -m vs_lib exercises`` checks every reference
solution (the instructor check).
"""

from __future__ import annotations

import dataclasses
import math
import os
from typing import Any, Callable

import casadi as ca
import numpy as np

from vs_lib import model, sim
from vs_lib.controllers.ibvs import IBVSController, IBVSParams, ibvs_twist
from vs_lib.controllers.terrain_law import TerrainLawParams
from vs_lib.controllers.vmpc import VMPCController
from vs_lib.controllers.vmpc_cost import vmpc_residuals
from vs_lib.controllers.vmpc_problem import VMPCParams
from vs_lib.estimation.eskf import C_BAR, NX_BAR, NY, eskf_step
from vs_lib.model import state as S
from vs_lib.model.camera import Camera
from vs_lib.model.features import depth_from_width, line_feature, line_feature_jacobian
from vs_lib.model.geometry import rotation_wb, skew
from vs_lib.sim import scenarios
from vs_lib.world.pipeline import Pipeline

NOT_ATTEMPTED, PASSED, FAILED = "not attempted", "passed", "failed"

#: Environment variable that turns on instructor mode.
INSTRUCTOR_ENV = "VS_INSTRUCTOR"


@dataclasses.dataclass(frozen=True)
class Feedback:
    """The outcome of one check: the exercise, ``status`` (passed / failed / not attempted) and what was found."""

    exercise: str
    status: str
    message: str

    @property
    def passed(self) -> bool:
        return self.status == PASSED

    def __str__(self) -> str:
        return f"[{self.exercise}] {self.status.upper()}: {self.message}"


class _NotAttempted(Exception):
    pass


@dataclasses.dataclass(frozen=True)
class Exercise:
    """One exercise.

    Attributes
    ----------
    key : str
    notebook : str
        The notebook that holds it.
    topic : str
    statement : str
        What to do, in a sentence or two.
    hint : str
    check : callable
        ``check(answer) -> str``: the success message; raises :class:`Wrong`
        with the feedback when the answer is wrong.
    reference : callable
        ``reference() -> answer``: a solution that passes.
    """

    key: str
    notebook: str
    topic: str
    statement: str
    hint: str
    check: Callable[[Any], str]
    reference: Callable[[], Any]


class Wrong(Exception):
    """Raised by a check with the feedback for a wrong answer."""


REGISTRY: dict[str, Exercise] = {}
_SESSION: list[Feedback] = []


def register(ex: Exercise) -> Exercise:
    if ex.key in REGISTRY:
        raise ValueError(f"exercise {ex.key!r} is registered twice")
    REGISTRY[ex.key] = ex
    return ex


def get(key: str) -> Exercise:
    try:
        return REGISTRY[key]
    except KeyError:
        raise ValueError(f"unknown exercise {key!r}; known: {', '.join(REGISTRY)}") from None


def instructor_mode() -> bool:
    """True when ``VS_INSTRUCTOR=1``: :func:`answer` hands out the reference solutions."""
    return os.environ.get(INSTRUCTOR_ENV) == "1"


def answer(key: str, student):
    """The student's answer, or in instructor mode the reference solution of exercise ``key``."""
    return get(key).reference() if instructor_mode() else student


def check(key: str, student) -> Feedback:
    """Check an answer; never raises for a wrong, unfinished or crashing answer."""
    ex = get(key)
    if student is None or student is Ellipsis:
        return Feedback(key, NOT_ATTEMPTED, f"replace the placeholder. {ex.statement}")
    try:
        msg = ex.check(student)
    except (_NotAttempted, NotImplementedError):
        return Feedback(key, NOT_ATTEMPTED, f"your function still raises NotImplementedError. {ex.statement}")
    except Wrong as w:
        return Feedback(key, FAILED, f"{w} Hint: {ex.hint}")
    except Exception as exc:  # the student's code crashed: say where, do not crash the notebook
        return Feedback(key, FAILED, f"your answer raised {type(exc).__name__}: {exc}. Hint: {ex.hint}")
    return Feedback(key, PASSED, msg)


def report(key: str, student) -> Feedback:
    """:func:`check`, print the feedback and remember it for :func:`summary`."""
    fb = check(key, student)
    _SESSION.append(fb)
    print(fb)
    return fb


def summary(notebook: str | None = None) -> str:
    """A table of the exercises checked in this session (of one notebook, or all)."""
    seen = {fb.exercise: fb for fb in _SESSION}
    keys = [k for k, e in REGISTRY.items() if notebook is None or e.notebook == notebook]
    lines = [f"{'exercise':24s} status"]
    for k in keys:
        lines.append(f"{k:24s} {seen[k].status if k in seen else 'not run'}")
    return "\n".join(lines)


def session_feedback() -> list[Feedback]:
    """The feedback given so far in this session (oldest first)."""
    return list(_SESSION)


# --------------------------------------------------------------- check helpers
def _call(fn, *args):
    if not callable(fn):
        raise Wrong(f"expected a function, got {type(fn).__name__}.")
    try:
        return fn(*args)
    except NotImplementedError:
        raise _NotAttempted() from None


def _fmt_args(names, args) -> str:
    def f(a):
        a = np.asarray(a, float)
        return f"{float(a):.4g}" if a.ndim == 0 else np.array2string(a, precision=3, suppress_small=True,
                                                                    max_line_width=200)
    return ", ".join(f"{n} = {f(a)}" for n, a in zip(names, args) if not hasattr(a, "fu"))


def _compare(student, reference, samples, names, tol=1e-6, mistakes=()):
    """Evaluate ``student`` and ``reference`` on every sample; raise Wrong at the first mismatch.

    ``mistakes``: ``(description, function)`` pairs; if the student's wrong
    output matches one of them, the feedback names that mistake.
    """
    for args in samples:
        got = np.asarray(_call(student, *args), dtype=float)
        exp = np.asarray(reference(*args), dtype=float)
        where = _fmt_args(names, args)
        if got.shape != exp.shape:
            tr = " (the transpose of the expected shape)" if got.shape == exp.shape[::-1] and exp.ndim == 2 else ""
            raise Wrong(f"your result has shape {got.shape}, expected {exp.shape}{tr} at {where}.")
        bad = ~np.isclose(got, exp, rtol=tol, atol=tol)
        if np.any(bad):
            idx = tuple(int(i) for i in np.argwhere(bad)[0])
            loc = (f"row {idx[0] + 1}, column {idx[1] + 1}" if len(idx) == 2 else
                   f"entry {idx[0] + 1}" if len(idx) == 1 else "the value")
            g, e = (got[idx], exp[idx]) if idx else (float(got), float(exp))
            diag = ""
            for desc, wrong in mistakes:
                try:
                    w = np.asarray(wrong(*args), dtype=float)
                except Exception:  # a mistake model that does not apply here
                    continue
                if w.shape == got.shape and np.allclose(got, w, rtol=tol, atol=tol):
                    diag = f" Your result is what you get with {desc}."
                    break
            raise Wrong(f"wrong in {loc}: got {g:.6g}, expected {e:.6g} at {where}.{diag}")
    return f"matches the reference on {len(samples)} random inputs."


def _pair(answer, what: str) -> tuple:
    """A choice of two numbers as a tuple of floats, or Wrong naming what was expected."""
    a = np.asarray(answer, float)
    if a.shape != (2,):
        raise Wrong(f"give {what}, two numbers; got shape {a.shape}.")
    return float(a[0]), float(a[1])


def _build(cls, **fields):
    """``cls(**fields)``; a value the parameter class refuses becomes Wrong with its message."""
    try:
        return cls(**fields)
    except ValueError as exc:
        raise Wrong(f"{cls.__name__} refused it: {exc}.") from None


def _rng(key: str) -> np.random.Generator:
    """The seeded generator of an exercise's random inputs (the same points on every run)."""
    return np.random.default_rng(sum(map(ord, key)))


# ------------------------------------------------------------------ exercises
def _camera():
    return Camera.paper_sim()


def _eta_samples(rng, n=6):
    out = []
    for _ in range(n):
        y1, y2 = 0.0, -0.45
        x1, x2 = rng.uniform(-0.4, 0.4, 2)
        out.append((np.array([x1, y1]), np.array([x2, y2])))
    return out


def _line_feature_ref(eta1, eta2):
    return line_feature(eta1, eta2)


def _check_line_feature(fn):
    samples = _eta_samples(_rng("line-feature"))
    mistakes = [("theta in degrees", lambda a, b: np.array([math.degrees(_line_feature_ref(a, b)[0]),
                                                            _line_feature_ref(a, b)[1]])),
                ("theta without the pi/2 offset", lambda a, b: _line_feature_ref(a, b) - np.array([math.pi / 2, 0])),
                ("r with the wrong sign", lambda a, b: _line_feature_ref(a, b) * np.array([1.0, -1.0]))]
    return _compare(fn, _line_feature_ref, samples, ("eta1", "eta2"), mistakes=mistakes)


def _ref_line_feature():
    def line_feature(eta1, eta2):
        x1, y1 = eta1
        x2, y2 = eta2
        theta = math.pi / 2 + math.atan((x2 - x1) / (y2 - y1))
        r = x1 * math.sin(theta) + y1 * math.cos(theta)
        return np.array([theta, r])
    return line_feature


register(Exercise(
    "line-feature", "01_camera_and_line_feature", "line feature",
    "Write line_feature(eta1, eta2) -> (theta, r): the line through two midline points (normalized "
    "coordinates, on different rows), theta = pi/2 + atan((x2 - x1)/(y2 - y1)) and r = x sin(theta) + y cos(theta) "
    "(Eq. 5).",
    "theta is in radians and equals pi/2 for an upright line; r is the signed distance of the line from the image centre.",
    _check_line_feature, _ref_line_feature))


def _depth_ref(rho, D, fu):
    return depth_from_width(rho, D, fu)


def _check_depth(fn):
    rng = _rng("depth-from-width")
    samples = [(float(rng.uniform(100, 600)), float(rng.uniform(0.1, 2.0)), float(rng.uniform(300, 900)))
               for _ in range(6)]
    mistakes = [("D / rho (the focal length left out: rho is in pixels)", lambda r, D, f: D / r),
                ("rho / (fu D) (inverted)", lambda r, D, f: r / (f * D)),
                ("D in millimetres", lambda r, D, f: f * 1000 * D / r)]
    return _compare(fn, _depth_ref, samples, ("rho", "D", "fu"), mistakes=mistakes)


register(Exercise(
    "depth-from-width", "01_camera_and_line_feature", "line feature",
    "Write depth(rho, D, fu) -> z: the depth (m) of a midline point from the pipe's apparent width rho (px), "
    "its diameter D (m) and the focal length fu (px) (Eq. 6).",
    "similar triangles: a width D at depth z appears fu D / z pixels wide.",
    _check_depth, lambda: (lambda rho, D, fu: fu * D / rho)))


def _jac_ref(eta):
    return line_feature_jacobian(eta)


def _check_chi_jacobian(fn):
    rng = _rng("chi-jacobian")
    samples = [(np.r_[a, b],) for a, b in _eta_samples(rng)]
    mistakes = [("the transpose", lambda e: _jac_ref(e).T), ("the opposite sign", lambda e: -_jac_ref(e))]
    return _compare(fn, _jac_ref, samples, ("eta",), mistakes=mistakes)


def _ref_chi_jacobian():
    def jac(eta, h=1e-6):
        eta = np.asarray(eta, float)
        f = lambda e: _ref_line_feature()(e[:2], e[2:])  # noqa: E731
        J = np.zeros((2, 4))
        for j in range(4):
            d = np.zeros(4)
            d[j] = h
            J[:, j] = (f(eta + d) - f(eta - d)) / (2 * h)
        return J
    return jac


register(Exercise(
    "chi-jacobian", "02_symbolic_model", "line feature",
    "Write J_chi_eta(eta) -> (2, 4): the Jacobian of (theta, r) with respect to eta = (x1, y1, x2, y2) "
    "(Eq. 7), by hand, with SymPy, or by central differences of your line_feature.",
    "rows are (theta, r), columns (x1, y1, x2, y2); differentiate theta first, then r = x1 sin(theta) + y1 cos(theta).",
    _check_chi_jacobian, _ref_chi_jacobian))


def _psi_samples(rng, n=5):
    return [(rng.uniform([-0.3, -0.3, -math.pi], [0.3, 0.3, math.pi]),) for _ in range(n)]


def _check_twist_map(fn):
    cam = _camera()
    samples = [(psi, cam) for (psi,) in _psi_samples(_rng("twist-map"))]
    mistakes = [("the T printed in the paper (R_WB missing from the upper-right block)",
                 lambda psi, c: model.twist_map_T_paper(psi, c)),
                ("the inverse map T^-1", lambda psi, c: model.camera_twist_from_nu(psi, c))]
    return _compare(fn, lambda psi, c: model.twist_map_T(psi, c), samples, ("psi", "camera"), mistakes=mistakes)


def _ref_twist_map():

    def T(psi, camera):
        R_WB = rotation_wb(psi)
        R_BC, t_BC = np.asarray(camera.R_BC), np.asarray(camera.t_BC)
        top = np.hstack([R_WB @ R_BC, R_WB @ skew(t_BC) @ R_BC])
        bottom = np.hstack([np.zeros((3, 3)), R_BC])
        return np.vstack([top, bottom])
    return T


register(Exercise(
    "twist-map", "02_symbolic_model", "twist map",
    "Write T(psi, camera) -> (6, 6) with nu = T [v_c; omega_c], nu = [v_W; omega_B] (Eq. 9), from the camera "
    "centre p_C = p_B + R_WB t_BC.",
    "differentiate p_C: v_W = v_B + R_WB (omega_B x t_BC); then write v_B, omega_B through the camera's twist.",
    _check_twist_map, _ref_twist_map))


def _check_camera_twist(fn):
    cam = _camera()
    rng = _rng("camera-twist")
    samples = [(psi, rng.normal(size=6), cam) for (psi,) in _psi_samples(rng)]
    ref = lambda psi, nu, c: model.camera_twist_from_nu(psi, c) @ nu  # noqa: E731
    def no_lever_arm(psi, nu, c):
        R_CB = np.asarray(c.R_BC).T
        return np.r_[R_CB @ rotation_wb(psi).T @ nu[:3], R_CB @ nu[3:]]
    mistakes = [("T nu instead of T^-1 nu", lambda psi, nu, c: model.twist_map_T(psi, c) @ nu),
                ("the lever arm t_BC left out", no_lever_arm)]
    return _compare(fn, ref, samples, ("psi", "nu", "camera"), mistakes=mistakes)


def _ref_camera_twist():
    def twist(psi, nu, camera):
        return np.linalg.solve(_ref_twist_map()(psi, camera), nu)
    return twist


register(Exercise(
    "camera-twist", "02_symbolic_model", "twist map",
    "Write camera_twist(psi, nu, camera) -> (6,): the camera's twist [v_c; omega_c] in the camera frame for the "
    "vehicle's nu = [v_W; omega_B] (the inverse of Eq. 9).",
    "invert T, or rotate: omega_c = R_BC^T omega_B and v_c = R_BC^T (R_WB^T v_W + omega_B x t_BC).",
    _check_camera_twist, _ref_camera_twist))


def _ibvs_ref(J, e, gain, W, nu_cruise):
    return ibvs_twist(J, e, gain, W, nu_cruise)


def _check_ibvs_law(fn):
    rng = _rng("ibvs-law")
    W = np.diag([1.0, 1.0, 1.0, 50.0, 50.0, 1.0])
    samples = [(rng.normal(size=(2, 6)), rng.normal(scale=0.1, size=2), np.diag(rng.uniform(0.3, 1.0, 2)), W,
                np.r_[0.5, 0, 0, 0, 0, 0]) for _ in range(5)]
    mistakes = [("the unweighted pseudo-inverse np.linalg.pinv(J)",
                 lambda J, e, g, W_, n: -np.linalg.pinv(J) @ (g @ e) + (np.eye(6) - np.linalg.pinv(J) @ J) @ n),
                ("+ instead of - on the error term", lambda J, e, g, W_, n: _ibvs_ref(J, -e, g, W_, n)),
                ("the null-space (cruise) term left out", lambda J, e, g, W_, n: _ibvs_ref(J, e, g, W_, 0 * n))]
    return _compare(fn, _ibvs_ref, samples, ("J", "e", "gain", "W", "nu_cruise"), mistakes=mistakes)


def _ref_ibvs_law():
    def law(J, e, gain, W, nu_cruise):
        Wi = np.linalg.inv(W)
        Jp = Wi @ J.T @ np.linalg.inv(J @ Wi @ J.T)
        return -Jp @ gain @ e + (np.eye(6) - Jp @ J) @ nu_cruise
    return law


register(Exercise(
    "ibvs-law", "04_ibvs_and_ibvs_mpc", "IBVS",
    "Write ibvs(J, e, gain, W, nu_cruise) -> (6,): the IBVS twist -J_W^+ Lambda e + (I - J_W^+ J) nu_cruise with the "
    "weighted pseudo-inverse J_W^+ = W^-1 J^T (J W^-1 J^T)^-1.",
    "the error term drives e to zero exponentially; the null-space term adds the cruise without disturbing chi.",
    _check_ibvs_law, _ref_ibvs_law))


def _settling_time(log, band):
    r = log.chi_true[:, 1]
    out = np.flatnonzero(~(np.abs(r) < band))
    if out.size == 0:
        return 0.0
    return float(log.t[out[-1] + 1]) if out[-1] + 1 < log.t.size else math.inf


IBVS_GAIN_SPEC = {"settle_s": 3.5, "band": 0.02, "max_r": 0.3}


def _check_ibvs_gain(gain):

    g = _pair(gain, "(lambda_theta, lambda_r)")
    sc = scenarios.paper_sim(pipeline=Pipeline.straight(12.0, 1.5), start_lateral=0.3, t_max=8.0)
    ctrl = IBVSController(_build(IBVSParams, gain=g))
    res = sim.run(sc, ctrl, seed=0)
    ts = _settling_time(res.log, IBVS_GAIN_SPEC["band"])
    peak = float(np.nanmax(np.abs(res.log.chi_true[:, 1])))
    m = res.metrics
    if m["failure_reason"] not in (None, sim.TIMEOUT):
        raise Wrong(f"the flight failed: {m['failure_reason']} at {m['sim_time_s']:.1f} s.")
    if peak > IBVS_GAIN_SPEC["max_r"]:
        raise Wrong(f"|r| peaked at {peak:.3f} > {IBVS_GAIN_SPEC['max_r']}: the gain is too high (the loop "
                    f"overshoots through the autopilot's lag).")
    if ts > IBVS_GAIN_SPEC["settle_s"]:
        raise Wrong(f"r settled into |r| < {IBVS_GAIN_SPEC['band']} only after {ts:.2f} s "
                    f"(> {IBVS_GAIN_SPEC['settle_s']} s): the gain is too low.")
    return f"r settled within {ts:.2f} s (spec {IBVS_GAIN_SPEC['settle_s']} s), peak |r| {peak:.3f}."


register(Exercise(
    "ibvs-gain", "04_ibvs_and_ibvs_mpc", "IBVS",
    f"Choose the IBVS gains (lambda_theta, lambda_r) so that, starting 0.3 m beside a straight pipe, r settles "
    f"into |r| < {IBVS_GAIN_SPEC['band']} within {IBVS_GAIN_SPEC['settle_s']} s and |r| never exceeds "
    f"{IBVS_GAIN_SPEC['max_r']}.",
    "a first-order loop with rate lambda settles to 2 % in about 4/lambda seconds; the autopilot adds lag.",
    _check_ibvs_gain, lambda: (1.0, 1.0)))


def _eskf_samples(rng, n=4):
    out = []
    for _ in range(n):
        A = np.eye(NX_BAR) + 0.01 * rng.normal(size=(NX_BAR, NX_BAR))
        M = rng.normal(size=(NX_BAR, NX_BAR))
        P = M @ M.T + np.eye(NX_BAR)
        R = np.diag(rng.uniform(0.01, 0.1, NY))
        out.append((A, P, R, float(rng.uniform(0.0, 0.5))))
    return out


def _gain_ref(A, P, R, alpha):
    S = C_BAR @ P @ C_BAR.T + R / (1 + alpha)
    return -A @ P @ C_BAR.T @ np.linalg.inv(S)


def _check_kalman_gain(fn):
    samples = _eskf_samples(_rng("kalman-gain"))

    def ref(A, P, R, alpha):       # the library's gain, from one step of eskf_step
        z = np.zeros(A.shape[0])
        _, _, K = eskf_step(z, P, np.zeros(R.shape[0]), np.zeros(4), A, np.zeros((A.shape[0], 4)), z, R,
                            np.zeros_like(P), np.zeros_like(P), alpha)
        return K
    mistakes = [("R instead of R / (1 + alpha)", lambda A, P, R, a: _gain_ref(A, P, R, 0.0)),
                ("the filter-form gain P C^T S^-1 (without -A)",
                 lambda A, P, R, a: P @ C_BAR.T @ np.linalg.inv(C_BAR @ P @ C_BAR.T + R / (1 + a))),
                ("+A instead of -A", lambda A, P, R, a: -_gain_ref(A, P, R, a))]
    return _compare(fn, ref, samples, ("A", "P", "R", "alpha"), tol=1e-8, mistakes=mistakes)


register(Exercise(
    "kalman-gain", "05_eskf", "ESKF",
    "Write gain(A, P, R, alpha) -> K (10, 5): the ESKF's predictor-form gain "
    "K = -A P C^T (C P C^T + R / (1 + alpha))^-1 with C = [I5 0] (Eq. 15).",
    "C = vs_lib.estimation.eskf.C_BAR picks the measured part [chi; v] of the state; mind the sign and the 1 + alpha.",
    _check_kalman_gain, lambda: _gain_ref))


def _cov_ref(A, P, R, alpha):
    K = _gain_ref(A, P, R, alpha)
    AKC = A + K @ C_BAR
    return (1 + alpha) * AKC @ P @ AKC.T + K @ R @ K.T


def _check_covariance(fn):
    samples = _eskf_samples(_rng("covariance-update"))

    def ref(A, P, R, alpha):
        z = np.zeros(A.shape[0])
        _, Pn, _ = eskf_step(z, P, np.zeros(R.shape[0]), np.zeros(4), A, np.zeros((A.shape[0], 4)), z, R,
                             np.zeros_like(P), np.zeros_like(P), alpha)
        return Pn

    def no_inflation(A, P, R, a):
        K = _gain_ref(A, P, R, a)
        AKC = A + K @ C_BAR
        return AKC @ P @ AKC.T + K @ R @ K.T

    def no_krk(A, P, R, a):
        K = _gain_ref(A, P, R, a)
        AKC = A + K @ C_BAR
        return (1 + a) * AKC @ P @ AKC.T
    mistakes = [("the factor (1 + alpha) left out", no_inflation), ("the K R K^T term left out", no_krk)]
    return _compare(fn, ref, samples, ("A", "P", "R", "alpha"), tol=1e-8, mistakes=mistakes)


register(Exercise(
    "covariance-update", "05_eskf", "ESKF",
    "Write cov_update(A, P, R, alpha) -> P_next (10, 10): the ESKF's covariance bound "
    "(1 + alpha)(A + K C) P (A + K C)^T + K R K^T with the gain K of the previous exercise (Q1 = Q2 = 0 here).",
    "this is the Joseph form: it stays symmetric positive definite whatever the gain.",
    _check_covariance, lambda: _cov_ref))


def _pred_ref(chi_p, J, nu, ts):
    return np.asarray(chi_p, float) + ts * (np.asarray(J) @ np.asarray(nu))


def _check_prediction(fn):
    rng = _rng("prediction-step")
    samples = [(rng.normal(size=2) * [0.1, 0.1] + [math.pi / 2, 0], rng.normal(size=(2, 6)), rng.normal(size=6),
                float(rng.uniform(0.005, 0.02))) for _ in range(5)]
    mistakes = [("nu ordered [omega; v]", lambda c, J, n, t: _pred_ref(c, J, np.r_[n[3:], n[:3]], t)),
                ("the step T_s left out", lambda c, J, n, t: _pred_ref(c, J, n, 1.0))]
    return _compare(fn, _pred_ref, samples, ("chi_p", "J", "nu", "ts"), mistakes=mistakes)


register(Exercise(
    "prediction-step", "06_feature_prediction", "feature prediction",
    "Write predict(chi_p, J, nu, ts) -> chi_p_next (2,): one step of the feature prediction between frames "
    "(Eq. 16) with the image Jacobian J (2, 6) held from the last frame and nu = [v_W; omega_B].",
    "Euler integration of chi_dot = J nu over one tick of ts seconds.",
    _check_prediction, lambda: _pred_ref))


def _rk_ref(fresh, R0, R1):
    return np.diag(R0 if fresh else R1)


def _check_rk(fn):
    rng = _rng("measurement-noise")
    samples = []
    for i in range(6):
        R0 = rng.uniform(0.001, 0.01, 5)
        samples.append((bool(i % 2), R0, R0 + rng.uniform(0.01, 0.1, 5)))
    mistakes = [("R0 and R1 swapped", lambda f, a, b: _rk_ref(not f, a, b)),
                ("a vector instead of the diagonal matrix", lambda f, a, b: np.asarray(a if f else b))]
    return _compare(fn, _rk_ref, samples, ("fresh", "R0", "R1"), mistakes=mistakes)


register(Exercise(
    "measurement-noise", "06_feature_prediction", "feature prediction",
    "Write R_k(fresh, R0, R1) -> (5, 5): the measurement-noise covariance of Eq. (17): the small R0 when a fresh "
    "frame was measured, the larger R1 when chi is a prediction (diagonals given as vectors).",
    "a predicted feature is less trustworthy than a measured one.",
    _check_rk, lambda: _rk_ref))


def _stage_ref(x, u, p, phi, psi, psi_c, m):
    g = 9.81
    v_h = math.cos(x[S.ALPHA]) * x[S.VX] + math.sin(x[S.ALPHA]) * x[S.VY]
    e = np.array([x[S.THETA] - math.pi / 2, x[S.R], v_h - p[7], x[S.VZ] - p[8]])
    return float(e @ (np.asarray(phi) * e) + u[:3] @ (np.asarray(psi) * u[:3])
                 + psi_c * ((u[3] - m * g) / (m * g)) ** 2)


def _check_stage_cost(fn):

    rng = _rng("vmpc-stage-cost")
    sc = scenarios.paper_sim()
    m = sc.vehicle.mass
    samples = []
    for _ in range(5):
        x = np.zeros(S.NX)
        x[S.THETA], x[S.R] = math.pi / 2 + rng.normal(0, 0.1), rng.normal(0, 0.1)
        x[S.VX], x[S.VY], x[S.VZ] = rng.normal(0.5, 0.2), rng.normal(0, 0.2), rng.normal(0, 0.1)
        x[S.ALPHA] = rng.uniform(-math.pi, math.pi)
        u = np.r_[rng.normal(0, 0.3, 3), m * 9.81 * rng.uniform(0.8, 1.2)]
        p = np.r_[np.zeros(5), 2.3, 2.3, 0.5, rng.normal(0, 0.1)]
        phi = tuple(rng.uniform(0.01, 1.0, 4))
        samples.append((x, u, p, phi, (0.05, 0.05, 0.01), 1e-3, m))

    def ref(x, u, p, phi, psi, psi_c, mass):   # the VMPC's own residual: cost = ||r||^2
        params = VMPCParams(phi=phi, psi=psi, psi_c=psi_c)
        stage, _ = vmpc_residuals(params, sc)
        xs, us, ps = ca.SX.sym("x", S.NX), ca.SX.sym("u", S.NU), ca.SX.sym("p", 9)
        r = ca.Function("r", [xs, us, ps], [stage(xs, us, ps)])
        return float(ca.sumsqr(r(x, u, p)))
    def heading_ignored(x, u, p, phi, psi, pc, mass):      # v_h = v_x
        x0 = np.array(x, float)
        x0[S.ALPHA] = 0.0
        return _stage_ref(x0, u, p, phi, psi, pc, mass)

    def no_offset(x, u, p, phi, psi, pc, mass):            # theta - 0 instead of theta - pi/2
        x1 = np.array(x, float)
        x1[S.THETA] += math.pi / 2
        return _stage_ref(x1, u, p, phi, psi, pc, mass)
    mistakes = [("v_h = v_x (the heading alpha ignored)", heading_ignored),
                ("theta without the pi/2 offset", no_offset)]
    return _compare(fn, ref, samples, ("x", "u", "p", "phi", "psi", "psi_c", "m"), tol=1e-8, mistakes=mistakes)


register(Exercise(
    "vmpc-stage-cost", "07_vmpc", "VMPC",
    "Write stage_cost(x, u, p, phi, psi, psi_c, m) -> float: the VMPC's stage cost (Eq. 22) "
    "||x_o - x_od||^2_Phi + ||omega||^2_Psi + psi_c ((c - m g)/(m g))^2 with x_o = [theta; r; v_h; v_z], "
    "v_h = cos(alpha) v_x + sin(alpha) v_y and x_od = [pi/2; 0; p[7]; p[8]] (use vs_lib.model.state for the indices).",
    "Phi and Psi are diagonal (given as tuples); the thrust term is our addition (vs_lib.controllers.vmpc).",
    _check_stage_cost, lambda: _stage_ref))


PHI_WIND_SPEC = {"rmse_r": 0.016, "rmse_theta": 0.005, "from_s": 4.0}


def _check_phi_wind(phi):

    ph = _pair(phi, "(phi_theta, phi_r)")
    params = _build(VMPCParams, phi=(*ph, 0.01, 1.0))
    sc = scenarios.paper_sim(wind=True, pipeline=Pipeline.straight(12.0, 1.5), start_lateral=0.3, t_max=12.0,
                             metrics_start_s=PHI_WIND_SPEC["from_s"])
    m = sim.run(sc, VMPCController(True, params), seed=0).metrics
    if m["failure_reason"] not in (None, sim.TIMEOUT):
        raise Wrong(f"the flight failed in the wind: {m['failure_reason']} at {m['sim_time_s']:.1f} s.")
    if m["rmse_r"] > PHI_WIND_SPEC["rmse_r"] or m["rmse_theta"] > PHI_WIND_SPEC["rmse_theta"]:
        raise Wrong(f"after {PHI_WIND_SPEC['from_s']} s the RMSE of r is {m['rmse_r']:.4f} (spec <= "
                    f"{PHI_WIND_SPEC['rmse_r']}) and of theta {m['rmse_theta']:.4f} rad (spec <= "
                    f"{PHI_WIND_SPEC['rmse_theta']}).")
    return f"in the wind: RMSE r {m['rmse_r']:.4f}, theta {m['rmse_theta']:.4f} rad after {PHI_WIND_SPEC['from_s']} s."


register(Exercise(
    "tune-phi-wind", "07_vmpc", "VMPC",
    f"Choose (phi_theta, phi_r) for ESKF-PRE-VMPC so that in the paper's wind, from 0.3 m beside a straight pipe, "
    f"the RMSE of r after {PHI_WIND_SPEC['from_s']} s is at most {PHI_WIND_SPEC['rmse_r']} and that of theta at "
    f"most {PHI_WIND_SPEC['rmse_theta']} rad.",
    "the wind pushes sideways: r needs a weight large enough to be held against it (Table III).",
    _check_phi_wind, lambda: (0.2, 1.0)))


def _vzd_ref(rho, rho_f, rho_d, v_hd, k1, k2, c_v):
    return k1 * (1.0 / rho_d - 1.0 / rho) + k2 * (rho_f - rho) / c_v * v_hd


def _check_terrain_law(fn):
    rng = _rng("terrain-law")
    samples = [(float(rng.uniform(200, 400)), float(rng.uniform(200, 400)), 300.0, 0.5, 400.0, 1.5, 240.0)
               for _ in range(6)]
    mistakes = [("1/rho - 1/rho_d (the first term's sign flipped)",
                 lambda r, rf, rd, v, k1, k2, cv: -k1 * (1 / rd - 1 / r) + k2 * (rf - r) / cv * v),
                ("the speed v_hd left out of the second term",
                 lambda r, rf, rd, v, k1, k2, cv: k1 * (1 / rd - 1 / r) + k2 * (rf - r) / cv)]
    return _compare(fn, _vzd_ref, samples, ("rho", "rho_f", "rho_d", "v_hd", "k1", "k2", "c_v"), mistakes=mistakes)


register(Exercise(
    "terrain-law", "08_terrain_adaptive_velocity", "terrain law",
    "Write v_zd(rho, rho_f, rho_d, v_hd, k1, k2, c_v) -> m/s: the terrain-adaptive climb rate of Eq. (24), without "
    "the clipping: a first term that restores the width rho to rho_d and a second that anticipates a slope from "
    "rho_f - rho.",
    "too close (rho > rho_d) must climb (v_zd > 0); a pipe that widens ahead (rho_f > rho) rises ahead.",
    _check_terrain_law, lambda: _vzd_ref))


TERRAIN_SPEC = {"band": 0.03}


def _check_terrain_gains(gains):

    k1, k2 = _pair(gains, "(k1, k2)")
    law = _build(TerrainLawParams, k1=k1, k2=k2, c_v=240.0)
    sc = scenarios.paper_sim(pipeline=Pipeline.paper_sim_track(2), start_s=6.0, t_max=25.0)
    res = sim.run(sc, VMPCController(True, VMPCParams(terrain=law)), seed=0)
    m = res.metrics
    if not m["success"]:
        raise Wrong(f"the flight did not complete the climb: {m['failure_reason']} at {m['sim_time_s']:.1f} s.")
    dev = float(np.nanmax(np.abs(res.log.rho_true / sc.rho_d - 1.0)))
    if dev > TERRAIN_SPEC["band"]:
        raise Wrong(f"rho strayed {100 * dev:.1f} % from rho_d = {sc.rho_d:g} px (spec {100 * TERRAIN_SPEC['band']:g} %): "
                    f"the climb rate does not follow the slope closely enough.")
    return f"rho stayed within {100 * dev:.1f} % of rho_d over the slope (spec {100 * TERRAIN_SPEC['band']:g} %)."


register(Exercise(
    "terrain-gains", "08_terrain_adaptive_velocity", "terrain law",
    f"Choose (k1, k2) of Eq. (24) so that ESKF-PRE-VMPC flies from the end of the level segment up the 8 deg slope "
    f"with the apparent width rho within {100 * TERRAIN_SPEC['band']:g} % of rho_d = 300 px all the way.",
    "k1 corrects a width error after it appears; k2 climbs before it appears. Try each alone first.",
    _check_terrain_gains, lambda: (400.0, 1.5)))


def instructor_check(keys=None) -> list[Feedback]:
    """Check every (or the given) exercise's reference solution; all must pass."""
    return [check(k, get(k).reference()) for k in (keys or list(REGISTRY))]
