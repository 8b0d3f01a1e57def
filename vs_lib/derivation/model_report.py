"""``python -m vs_lib check``: the generated model at the paper's nominal operating point.

Evaluates the unified model (Eq. 10) of the 1.5 kg simulation vehicle cruising
over a centred pipe at the desired width, prints what each input does to the
features, checks the model against independent constructions and reports
whether the committed generated module is up to date.
"""

from __future__ import annotations

import io
import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from vs_lib import model
from vs_lib.derivation import codegen
from vs_lib.model import features, geometry
from vs_lib.model import state as S
from vs_lib.model.camera import Camera

# Table II, column S
SIM_MASS = 1.5        # kg
SIM_D = 1.5           # m, pipe diameter
SIM_RHO_D = 300.0     # px, desired apparent width
SIM_V_HD = 0.5        # m/s, desired inspection speed


@dataclass(frozen=True)
class CheckResult:
    """One line of the report: a named check, whether it passed, and the figure behind it."""

    name: str
    passed: bool
    detail: str


def _fmt(a) -> str:
    return np.array2string(np.asarray(a), precision=4, suppress_small=True, floatmode="maxprec", max_line_width=100)


def _kinematic_check(cam: Camera, params: model.ModelParams) -> CheckResult:
    """J @ nu against re-projecting two world-fixed points after a small body motion."""
    rng = np.random.default_rng(0)
    z = params.z1
    p_WB = np.array([0.0, 0.0, z])
    psi = np.array([0.05, -0.04, 0.3])
    R_WB = geometry.rotation_wb(psi)
    P = np.array([[1.0, 0.1, 0.0], [-0.6, -0.2, 0.0]]) @ geometry.rotation_wb([0, 0, psi[2]]).T
    xy, Z = cam.project(P, p_WB, R_WB)
    J = model.image_jacobian(xy.reshape(-1), Z, psi, cam)
    nu = rng.normal(size=6)
    h = 1e-6

    def chi(s):
        q, _ = cam.project(P, p_WB + s * nu[:3], R_WB @ geometry.rotation_exp(s * nu[3:]))
        return features.line_feature(q[0], q[1])

    fd = (chi(h) - chi(-h)) / (2 * h)
    err = float(np.abs(J @ nu - fd).max() / max(1e-12, np.abs(fd).max()))
    return CheckResult("J nu against moving two world points", err < 1e-6, f"relative error {err:.1e}")


def _casadi_check(x, u, params) -> CheckResult:
    X, U = ca.SX.sym("x", S.NX), ca.SX.sym("u", S.NU)
    F = ca.Function("f", [X, U], [model.unified_dynamics_casadi(X, U, ca.DM.zeros(S.ND), params)])
    rng = np.random.default_rng(1)
    err = 0.0
    for _ in range(20):
        xr = x + rng.normal(0, 0.1, S.NX)
        ur = u + rng.normal(0, 0.3, S.NU)
        err = max(err, float(np.abs(np.array(F(xr, ur)).ravel() - model.unified_dynamics(xr, ur, None, params)).max()))
    return CheckResult("NumPy and CasADi evaluations agree", err < 1e-12, f"max difference {err:.1e}")


def _codegen_check() -> CheckResult:
    fresh = codegen.generate()
    same = codegen.TARGET.read_text() == fresh
    return CheckResult("committed vs_lib/model/_generated.py equals a regeneration", same,
                       "up to date" if same else "stale: run `python -m vs_lib.derivation.codegen`")


def report(regenerate: bool = True) -> tuple[str, bool]:
    """The report text and whether every check passed."""
    out = io.StringIO()
    p = lambda *a: print(*a, file=out)  # noqa: E731
    cam = Camera.paper_sim()
    params = model.ModelParams.nominal(SIM_MASS, cam, SIM_D, SIM_RHO_D)
    x = np.zeros(S.NX)
    x[S.THETA] = math.pi / 2
    x[S.VX] = SIM_V_HD
    u = np.array([0.0, 0.0, 0.0, params.hover_thrust])

    p("vs-workbook: the unified model at the paper's nominal operating point")
    p("=" * 72)
    p(f"vehicle      m = {SIM_MASS} kg, hover thrust c = m g = {params.hover_thrust:.3f} N")
    p(f"camera       {cam.width}x{cam.height} px, fu = fv = {cam.fu} px, HFOV {cam.hfov_deg:.1f} deg, "
      f"t_BC = {cam.t_BC.tolist()} m")
    p(f"pipe         D = {SIM_D} m, desired width rho_d = {SIM_RHO_D:.0f} px "
      f"-> depth fu D / rho_d = {params.z1:.3f} m (Eq. 6)")
    p(f"rows         eta1 at y = {params.y1:+.4f}, eta2 at y = {params.y2:+.4f} (normalized)")
    p(f"state x      {dict(zip(S.STATE_NAMES, np.round(x, 4).tolist()))}")
    p(f"input u      {dict(zip(S.INPUT_NAMES, np.round(u, 4).tolist()))}")
    p("")
    e1, e2 = features.points_from_chi(x[S.CHI], params.y1, params.y2)
    J = model.image_jacobian(np.concatenate([e1, e2]), [params.z1, params.z2], x[S.PSI], cam)
    p("image Jacobian J (chi_dot = J [v_W; omega_B], Eq. 8):")
    p("           vx        vy        vz        wx        wy        wz")
    for name, row in zip(("theta", "r"), J):
        p(f"  {name:5s} " + " ".join(f"{v:+9.4f}" for v in row))
    p(f"  rank J = {np.linalg.matrix_rank(J)} of 6: a 4-dimensional null space, used by IBVS for the cruise")
    p("")
    f = model.unified_dynamics(x, u, None, params)
    p(f"f(x, u) at cruise  {_fmt(f)}")
    A, B = model.unified_dynamics_jacobians(x, u, None, params)
    p("what each input does to chi (columns of df/du, per unit input):")
    for j, name in enumerate(S.INPUT_NAMES):
        p(f"  {name:2s}: theta_dot {B[S.THETA, j]:+.4f}   r_dot {B[S.R, j]:+.4f}   "
          f"vz_dot {B[S.VZ, j]:+.4f}")
    ctrb = np.hstack([np.linalg.matrix_power(A, k) @ B for k in range(S.NX)])
    rank = np.linalg.matrix_rank(ctrb, tol=1e-9)
    p(f"linearization: rank of the controllability matrix = {rank} of {S.NX}")
    if rank < S.NX:
        Uc, _, _ = np.linalg.svd(ctrb)
        w = Uc[:, -1] / np.abs(Uc[:, -1]).max()
        terms = " ".join(f"{c:+.3f} {n}" for c, n in zip(w, S.STATE_NAMES) if abs(c) > 1e-6)
        p(f"  uncontrollable combination: {terms}")
        p("  (turning the body turns the image line with it: the pipe's heading in W is not an input)")
    p("")
    yawed = np.array([0.0, 0.0, math.radians(30)])
    T, T_paper = model.twist_map_T(yawed, cam), model.twist_map_T_paper(yawed, cam)
    nu = np.array([0, 0, 0, 0, 0, 0.5])
    # J^chi_{C nu} = J T, then back to nu with either T
    Jc = model.image_jacobian(np.concatenate([e1, e2]), [params.z1, params.z2], yawed, cam) @ T
    chi_dot, chi_dot_paper = Jc @ np.linalg.solve(T, nu), Jc @ np.linalg.solve(T_paper, nu)
    p("twist map T (Eq. 9): the printed upper-right block lacks R_WB. At 30 deg yaw and a")
    p(f"  yaw rate of 0.5 rad/s, chi_dot = {_fmt(chi_dot)} (derived) vs {_fmt(chi_dot_paper)} (as printed)")
    p("")
    checks = [
        CheckResult("hover and straight cruise are equilibria of f",
                    bool(np.abs(f).max() < 1e-12), f"max |f| = {np.abs(f).max():.1e}"),
        _kinematic_check(cam, params),
        _casadi_check(x, u, params),
    ]
    if regenerate:
        checks.append(_codegen_check())
    p("checks")
    for c in checks:
        p(f"  [{'PASS' if c.passed else 'FAIL'}] {c.name}: {c.detail}")
    ok = all(c.passed for c in checks)
    p("")
    p("all checks passed" if ok else "SOME CHECKS FAILED")
    return out.getvalue(), ok
