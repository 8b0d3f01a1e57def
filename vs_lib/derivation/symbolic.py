"""Symbolic derivation (SymPy) of the line-feature kinematics and the unified model.

Every numeric model function of :mod:`vs_lib` is generated from the expressions
built here (``python -m vs_lib.derivation.codegen``), so the simulator, the filter and the
MPC share one derivation. Each function returns SymPy objects and is cheap
except :func:`model_expressions`, which assembles everything (cached).

Equation numbers are those of ``paper/eskf_pre_vmpc.tex`` counted in order of
appearance of the numbered equations (see the README's notation table).

Conventions
-----------
* World frame W: z up, gravity ``(0, 0, -g)`` with ``g > 0`` (Eq. 3).
* Body frame B: z along the thrust. Attitude ``psi = (phi, beta, alpha)``
  (roll, pitch, yaw), ``R_WB = Rz(alpha) Ry(beta) Rx(phi)``.
* Camera frame C: OpenCV axes (z along the optical axis, x right, y down).
  ``R_BC`` rotates camera coordinates into body coordinates, ``t_BC`` is the
  camera origin expressed in B.
* ``nu = [v_W; omega_B]``: world-frame velocity of B's origin and body rates
  expressed in B.
"""

from __future__ import annotations

import functools

import sympy as sp

# ---------------------------------------------------------------------------
# Symbols (real-valued); names match the arguments of the generated functions.
# ---------------------------------------------------------------------------
phi, beta, alpha = sp.symbols("phi beta alpha", real=True)
theta, r = sp.symbols("theta r", real=True)
vx, vy, vz = sp.symbols("vx vy vz", real=True)
wx, wy, wz, c = sp.symbols("wx wy wz c", real=True)
x1, y1, x2, y2 = sp.symbols("x1 y1 x2 y2", real=True)
z1, z2 = sp.symbols("z1 z2", positive=True)
m, g = sp.symbols("m g", positive=True)
ts = sp.symbols("ts", positive=True)
d = sp.Matrix(sp.symbols("d1:6", real=True))
R_BC = sp.Matrix(3, 3, sp.symbols("R_BC_0:3_0:3", real=True))
t_BC = sp.Matrix(sp.symbols("t_BC_0:3", real=True))

_t = sp.Symbol("t", real=True)


def skew(w: sp.Matrix) -> sp.Matrix:
    """Skew-symmetric matrix ``[w]x`` with ``[w]x p = w x p``."""
    return sp.Matrix([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])


def vee(S: sp.Matrix) -> sp.Matrix:
    """Inverse of :func:`skew` (reads the three independent entries)."""
    return sp.Matrix([S[2, 1], S[0, 2], S[1, 0]])


def is_identity_on_unit_circles(M: sp.Matrix, angles) -> bool:
    """Whether ``M`` equals the identity for every value of ``angles``, ``M`` polynomial in their sin and cos.

    Each entry minus its target, written in ``c = cos(q)``, ``s = sin(q)``, is
    divided by the polynomials ``c**2 + s**2 - 1`` (a Groebner basis: one per
    angle, in distinct variables); the identity holds exactly when every
    remainder is 0. A proof, like ``trigsimp`` giving 1 and 0, at a fraction of
    its cost.
    """
    gens, circle, sub = [], [], {}
    for q in angles:
        c_, s_ = sp.Dummy(f"c_{q}"), sp.Dummy(f"s_{q}")
        sub.update({sp.cos(q): c_, sp.sin(q): s_})
        gens += [c_, s_]
        circle.append(c_**2 + s_**2 - 1)
    for e, target in zip(M, sp.eye(M.rows)):
        p = sp.expand((e - target).xreplace(sub))
        if p.free_symbols & set(angles):      # the angles appear other than in sin and cos
            return False
        if sp.reduced(p, circle, *gens)[1] != 0:
            return False
    return True


# ---------------------------------------------------------------------------
# Attitude
# ---------------------------------------------------------------------------
def rotation_zyx(phi_=phi, beta_=beta, alpha_=alpha) -> sp.Matrix:
    """``R_WB`` for ZYX Euler angles, as printed in the paper (Sec. II-A).

    ``R_WB = Rz(alpha) Ry(beta) Rx(phi)`` maps body coordinates to world
    coordinates.
    """
    cph, sph = sp.cos(phi_), sp.sin(phi_)
    cb, sb = sp.cos(beta_), sp.sin(beta_)
    ca, sa = sp.cos(alpha_), sp.sin(alpha_)
    Rx = sp.Matrix([[1, 0, 0], [0, cph, -sph], [0, sph, cph]])
    Ry = sp.Matrix([[cb, 0, sb], [0, 1, 0], [-sb, 0, cb]])
    Rz = sp.Matrix([[ca, -sa, 0], [sa, ca, 0], [0, 0, 1]])
    return Rz * Ry * Rx


@functools.cache
def body_rates_from_euler_rates() -> sp.Matrix:
    """``E(psi)`` with ``omega_B = E psi_dot``, from ``[omega_B]x = R^T dR/dt``.

    The body rates are *defined* by ``dR_WB/dt = R_WB [omega_B]x``; letting the
    three angles depend on time and reading the skew matrix ``R^T dR/dt``
    gives ``omega_B`` as a linear function of the Euler-angle rates.
    """
    f_phi, f_beta, f_alpha = (sp.Function(n, real=True)(_t) for n in ("phi", "beta", "alpha"))
    R = rotation_zyx(f_phi, f_beta, f_alpha)
    omega = vee(R.T * R.diff(_t))
    rates = [f.diff(_t) for f in (f_phi, f_beta, f_alpha)]
    E = omega.jacobian(rates)
    E = E.subs({f_phi: phi, f_beta: beta, f_alpha: alpha})
    return E.applyfunc(lambda e: sp.trigsimp(sp.expand(e)))


@functools.cache
def euler_rate_matrix() -> sp.Matrix:
    """``M(psi)`` with ``psi_dot = M omega_B`` (Eq. 3), ``M = E^-1``.

    Singular at ``beta = +-pi/2`` (gimbal lock), far outside the flight envelope.
    """
    return body_rates_from_euler_rates().inv().applyfunc(sp.trigsimp)


# ---------------------------------------------------------------------------
# Camera: pinhole and point interaction matrix
# ---------------------------------------------------------------------------
def pinhole(p_C: sp.Matrix) -> sp.Matrix:
    """Normalized image coordinates ``(X/Z, Y/Z)`` of a camera-frame point (Eq. 4)."""
    return sp.Matrix([p_C[0] / p_C[2], p_C[1] / p_C[2]])


@functools.cache
def point_interaction_matrix(x=sp.Symbol("x", real=True), y=sp.Symbol("y", real=True),
                             Z=sp.Symbol("Z", positive=True)) -> sp.Matrix:
    """Interaction matrix ``L`` (2x6) of a normalized image point, derived.

    A world-fixed point has camera coordinates ``P`` that change as
    ``P_dot = -v_c - omega_c x P`` when the camera moves with the twist
    ``(v_c, omega_c)`` (both in C). Differentiating ``x = X/Z, y = Y/Z`` and
    writing ``X = x Z, Y = y Z`` gives ``(x_dot, y_dot) = L (v_c, omega_c)``,
    the matrix of Chaumette & Hutchinson (2006), Eq. (11) there.
    """
    X, Y, Zs = sp.symbols("X Y Z_p", real=True)
    v_c = sp.Matrix(sp.symbols("v_c0:3", real=True))
    w_c = sp.Matrix(sp.symbols("w_c0:3", real=True))
    P = sp.Matrix([X, Y, Zs])
    P_dot = -v_c - w_c.cross(P)
    p = pinhole(P)
    p_dot = p.jacobian(P) * P_dot
    L = p_dot.jacobian(list(v_c) + list(w_c))
    L = L.subs({X: x * Zs, Y: y * Zs}).subs(Zs, Z)
    return sp.simplify(L)


def point_interaction_matrix_closed_form(x, y, Z) -> sp.Matrix:
    """The textbook closed form of ``L`` (Chaumette & Hutchinson 2006, Eq. 11)."""
    return sp.Matrix([
        [-1 / Z, 0, x / Z, x * y, -(1 + x**2), y],
        [0, -1 / Z, y / Z, 1 + y**2, -x * y, -x],
    ])


# ---------------------------------------------------------------------------
# Line feature chi = (theta, r)
# ---------------------------------------------------------------------------
def line_feature(x1_=x1, y1_=y1, x2_=x2, y2_=y2) -> sp.Matrix:
    """Line feature ``chi = (theta, r)`` of the line through two image points (Eq. 5).

    The line is ``x sin(theta) + y cos(theta) = r``. The paper writes
    ``theta = arctan(-(y2 - y1)/(x2 - x1))``, whose principal branch jumps at
    the desired value pi/2 (vertical line, ``x2 = x1``). The same angle modulo
    pi is ``theta = pi/2 + atan((x2 - x1)/(y2 - y1))``: it lies in (0, pi), is
    analytic wherever the two points are on different image rows, and equals
    pi/2 for a vertical line. Then ``r = x1 sin(theta) + y1 cos(theta)``, which
    is the paper's ``(x1 - y1 (x2 - x1)/(y2 - y1)) sin(theta)``.
    """
    th = sp.pi / 2 + sp.atan((x2_ - x1_) / (y2_ - y1_))
    # sin/cos of pi/2 + atan(s) written out: no trig of an atan left.
    s = (x2_ - x1_) / (y2_ - y1_)
    sin_th = 1 / sp.sqrt(1 + s**2)
    cos_th = -s / sp.sqrt(1 + s**2)
    return sp.Matrix([th, x1_ * sin_th + y1_ * cos_th])


def line_feature_paper(x1_=x1, y1_=y1, x2_=x2, y2_=y2) -> sp.Matrix:
    """Eq. (5) exactly as printed (principal ``arctan`` branch), for comparison."""
    th = sp.atan(-(y2_ - y1_) / (x2_ - x1_))
    return sp.Matrix([th, (x1_ - (x2_ - x1_) / (y2_ - y1_) * y1_) * sp.sin(th)])


@functools.cache
def line_feature_jacobian() -> sp.Matrix:
    """``J^chi_eta`` (2x4): derivative of ``chi`` with respect to ``eta = (x1, y1, x2, y2)``."""
    return line_feature().jacobian([x1, y1, x2, y2])


def points_from_chi(theta_=theta, r_=r, y1_=y1, y2_=y2) -> sp.Matrix:
    """The two points of the line ``chi`` on the image rows ``y1``, ``y2`` (normalized).

    Solves ``x sin(theta) + y cos(theta) = r`` for ``x`` on each row; returns
    ``eta = (x1, y1, x2, y2)``. Used to express ``J`` through the state ``chi``.
    """
    xa = (r_ - y1_ * sp.cos(theta_)) / sp.sin(theta_)
    xb = (r_ - y2_ * sp.cos(theta_)) / sp.sin(theta_)
    return sp.Matrix([xa, y1_, xb, y2_])


def depth_from_width(rho, D, fu) -> sp.Expr:
    """Depth of a midline point from the apparent pipe width (Eq. 6): ``z = fu D / rho``."""
    return fu * D / rho


# ---------------------------------------------------------------------------
# Twist map between nu = [v_W; omega_B] and the camera twist
# ---------------------------------------------------------------------------
@functools.cache
def camera_twist_from_nu() -> sp.Matrix:
    """``T^-1`` (6x6) with ``[v_c; omega_c] = T^-1 [v_W; omega_B]``, derived.

    The camera origin is ``p_C = p_B + R_WB t_BC``; with
    ``dR_WB/dt = R_WB [omega_B]x`` its velocity is
    ``v_W + R_WB (omega_B x t_BC)``, which in camera coordinates is
    ``v_c = R_BC^T R_WB^T (v_W + R_WB [omega_B]x t_BC)``. The camera attitude
    ``R_WC = R_WB R_BC`` gives ``[omega_c]x = R_WC^T dR_WC/dt
    = R_BC^T [omega_B]x R_BC``, i.e. ``omega_c = R_BC^T omega_B``.
    """
    R_WB = rotation_zyx()
    v = sp.Matrix([vx, vy, vz])
    w = sp.Matrix([wx, wy, wz])
    # R_WB^T (R_WB [w]x t) = (R_WB^T R_WB) [w]x t; the product is I, which
    # SymPy confirms entry by entry (is_identity_on_unit_circles), so the lever-arm term loses its trig.
    RtR = sp.eye(3)
    assert is_identity_on_unit_circles(R_WB.T * R_WB, (phi, beta, alpha))
    v_c = R_BC.T * (R_WB.T * v + RtR * skew(w) * t_BC)
    w_c = vee(R_BC.T * skew(w) * R_BC)
    twist_c = sp.Matrix.vstack(v_c, w_c)
    return twist_c.jacobian(list(v) + list(w))


def twist_map_T(R_BC_=R_BC, t_BC_=t_BC) -> sp.Matrix:
    """``T`` (6x6) with ``nu = T [v_c; omega_c]`` (Eq. 9), in closed form.

    ``T = [[R_WB R_BC, R_WB [t_BC]x R_BC], [0, R_BC]]``. The paper prints the
    upper-right block as ``[t_BC]x R_BC``: that is the body-frame velocity of
    the lever arm, not the world-frame one, and equals ours only when
    ``R_WB = I`` or ``t_BC = 0`` (see notebook 02).
    """
    R_WB = rotation_zyx()
    top = sp.Matrix.hstack(R_WB * R_BC_, R_WB * skew(t_BC_) * R_BC_)
    bottom = sp.Matrix.hstack(sp.zeros(3, 3), R_BC_)
    return sp.Matrix.vstack(top, bottom)


def twist_map_T_paper(R_BC_=R_BC, t_BC_=t_BC) -> sp.Matrix:
    """``T`` exactly as printed in Eq. (9), for comparison."""
    R_WB = rotation_zyx()
    top = sp.Matrix.hstack(R_WB * R_BC_, skew(t_BC_) * R_BC_)
    bottom = sp.Matrix.hstack(sp.zeros(3, 3), R_BC_)
    return sp.Matrix.vstack(top, bottom)


# ---------------------------------------------------------------------------
# Image Jacobian and the unified model
# ---------------------------------------------------------------------------
def stacked_point_interaction(x1_=x1, y1_=y1, x2_=x2, y2_=y2, z1_=z1, z2_=z2) -> sp.Matrix:
    """``J^eta_{C nu}`` (4x6): the two points' interaction matrices stacked (Eq. 7)."""
    L = point_interaction_matrix()
    x, y, Z = sorted(L.free_symbols, key=lambda s_: ("x", "y", "Z").index(s_.name))
    return sp.Matrix.vstack(
        L.subs({x: x1_, y: y1_, Z: z1_}, simultaneous=True),
        L.subs({x: x2_, y: y2_, Z: z2_}, simultaneous=True),
    )


@functools.cache
def image_jacobian(eta=(x1, y1, x2, y2), depths=(z1, z2)) -> sp.Matrix:
    """``J`` (2x6) with ``chi_dot = J [v_W; omega_B]`` (Eq. 7-9).

    ``J = J^chi_eta J^eta_{C nu} T^-1`` for two *world-fixed* points of the
    line at camera depths ``z1, z2``. Because ``chi`` depends only on the 3D
    line, any two of its points give the same ``J``.
    """
    J_chi_eta = line_feature_jacobian().subs(
        dict(zip((x1, y1, x2, y2), eta)), simultaneous=True)
    L = stacked_point_interaction(*eta, *depths)
    return J_chi_eta * L * camera_twist_from_nu()


def unified_dynamics() -> sp.Matrix:
    """``f(x, u) + E d`` (8,) of Eq. (10), with ``J`` written through the state.

    ``x = [theta, r, vx, vy, vz, phi, beta, alpha]``, ``u = [wx, wy, wz, c]``,
    ``E = [I5; 0]``. The image Jacobian is evaluated at the two points of the
    line ``chi`` on the fixed image rows ``y1, y2`` (:func:`points_from_chi`)
    with the depths ``z1, z2`` as parameters. Gravity is ``(0, 0, -g)``,
    ``g > 0``, so hover is ``c = m g`` at level attitude.
    """
    eta = points_from_chi()
    J = image_jacobian(eta=tuple(eta), depths=(z1, z2))
    nu = sp.Matrix([vx, vy, vz, wx, wy, wz])
    chi_dot = J * nu
    R_WB = rotation_zyx()
    v_dot = R_WB * sp.Matrix([0, 0, c]) / m + sp.Matrix([0, 0, -g])
    psi_dot = euler_rate_matrix() * sp.Matrix([wx, wy, wz])
    f = sp.Matrix.vstack(chi_dot, v_dot, psi_dot)
    E = sp.Matrix.vstack(sp.eye(5), sp.zeros(3, 5))
    return f + E * d


def unified_state() -> sp.Matrix:
    """The state vector ``x`` (8,) as symbols."""
    return sp.Matrix([theta, r, vx, vy, vz, phi, beta, alpha])


def unified_input() -> sp.Matrix:
    """The input vector ``u`` (4,) as symbols."""
    return sp.Matrix([wx, wy, wz, c])


J_sym = sp.Matrix(2, 6, sp.symbols("J_0:2_0:6", real=True))


def eskf_subsystem(J=J_sym):
    """``A_s`` (5x5), ``B_s`` (5x4) and the gravity term (5,) of Eq. (12)-(13).

    The first five channels of Eq. (10) with ``J`` frozen:
    ``x~_dot = A_s x~ + B_s u + G g_z + d`` with ``x~ = [chi; v_W]``.
    The paper writes ``+ G g`` with ``G = e5``; with ``g`` the positive
    magnitude that would push a hovering vehicle up at 2 g. We keep ``G = e5``
    and multiply by the signed vertical component ``g_z = -g`` of the gravity
    vector of Eq. (3), so the returned constant term is ``G * (-g)``.
    """
    R_WB = rotation_zyx()
    A_s = sp.zeros(5, 5)
    A_s[0:2, 2:5] = J[:, 0:3]
    B_s = sp.zeros(5, 4)
    B_s[0:2, 0:3] = J[:, 3:6]
    B_s[2:5, 3] = R_WB[:, 2] / m
    G = sp.Matrix([0, 0, 0, 0, 1])
    return A_s, B_s, G * (-g)


def eskf_discretization(J=J_sym):
    """Extended-state matrices ``A_bar`` (10x10), ``B_bar`` (10x4), ``c_bar`` (10,) of Eq. (14).

    Forward Euler with step ``ts``: ``x_bar = [x~; d]``,
    ``A_bar = [[I + ts A_s, ts I], [0, I]]``, ``B_bar = [ts B_s; 0]``,
    ``c_bar = [ts G g_z; 0]`` (the constant gravity term ``c`` of Eq. 15).
    """
    A_s, B_s, grav = eskf_subsystem(J)
    A_bar = sp.Matrix.vstack(
        sp.Matrix.hstack(sp.eye(5) + ts * A_s, ts * sp.eye(5)),
        sp.Matrix.hstack(sp.zeros(5, 5), sp.eye(5)),
    )
    B_bar = sp.Matrix.vstack(ts * B_s, sp.zeros(5, 4))
    c_bar = sp.Matrix.vstack(ts * grav, sp.zeros(5, 1))
    return A_bar, B_bar, c_bar


# ---------------------------------------------------------------------------
# Everything the code generator needs
# ---------------------------------------------------------------------------
@functools.lru_cache(maxsize=1)
def model_expressions():
    """All expressions the code generator emits, as ``{name: (args, outputs, doc)}``.

    ``args`` lists argument specs ``(name, symbols)`` where ``symbols`` is a
    single symbol, a column of symbols (vector argument) or a 3x3 matrix of
    symbols; ``outputs`` is a SymPy matrix (a column is returned as a vector).
    """
    x = unified_state()
    u = unified_input()
    f = unified_dynamics()
    ext = [("R_BC", R_BC), ("t_BC", t_BC)]
    psi = [("phi", phi), ("beta", beta), ("alpha", alpha)]
    eta_args = [("x1", x1), ("y1", y1), ("x2", x2), ("y2", y2)]
    f_args = [("x", x), ("u", u), ("d", d), ("m", m), ("g", g), ("y1", y1), ("y2", y2),
              ("z1", z1), ("z2", z2)] + ext
    A_bar, B_bar, c_bar = eskf_discretization()
    A_s, B_s, grav = eskf_subsystem()
    J_args = [("J", J_sym), ("phi", phi), ("beta", beta), ("alpha", alpha), ("m", m), ("g", g)]
    return {
        "rotation_wb": (psi, rotation_zyx(), "R_WB (3x3), ZYX Euler angles (Sec. II-A)."),
        "euler_rate_matrix": (psi, euler_rate_matrix(), "M (3x3) with psi_dot = M omega_B (Eq. 3)."),
        "point_interaction_matrix": ([("x", sp.Symbol("x", real=True)), ("y", sp.Symbol("y", real=True)),
                                      ("Z", sp.Symbol("Z", positive=True))],
                                     point_interaction_matrix(),
                                     "L (2x6) of a normalized point at depth Z (Chaumette & Hutchinson 2006)."),
        "line_feature": (eta_args, line_feature(), "chi = (theta, r) (2,) of the line through two points (Eq. 5)."),
        "line_feature_jacobian": (eta_args, line_feature_jacobian(), "J^chi_eta (2x4) (Eq. 7)."),
        "points_from_chi": ([("theta", theta), ("r", r), ("y1", y1), ("y2", y2)], points_from_chi(),
                            "eta = (x1, y1, x2, y2) (4,) of the line chi on two image rows."),
        "camera_twist_from_nu": (psi + ext, camera_twist_from_nu(),
                                 "T^-1 (6x6): [v_c; omega_c] = T^-1 [v_W; omega_B] (Eq. 9, corrected)."),
        "twist_map_T": (psi + ext, twist_map_T(), "T (6x6): nu = T [v_c; omega_c] (Eq. 9, corrected)."),
        "twist_map_T_paper": (psi + ext, twist_map_T_paper(), "T (6x6) exactly as printed in Eq. (9)."),
        "image_jacobian": (eta_args + [("z1", z1), ("z2", z2)] + psi + ext, image_jacobian(),
                           "J (2x6) with chi_dot = J [v_W; omega_B] (Eq. 7-9)."),
        "unified_dynamics": (f_args, f, "f(x, u) + E d (8,) (Eq. 10)."),
        "unified_dynamics_jac_x": (f_args, f.jacobian(x), "d f / d x (8x8) of Eq. (10)."),
        "unified_dynamics_jac_u": (f_args, f.jacobian(u), "d f / d u (8x4) of Eq. (10)."),
        "eskf_subsystem": (J_args, (A_s, B_s, grav),
                           "(A_s (5x5), B_s (5x4), G g_z (5,)) of Eq. (12)-(13)."),
        "eskf_matrices": (J_args + [("ts", ts)], (A_bar, B_bar, c_bar),
                          "(A_bar (10x10), B_bar (10x4), c_bar (10,)) of Eq. (14)."),
    }
