"""The unified model (Eq. 7-14) on top of the generated functions.

``nu = [v_W; omega_B]`` (6,): world-frame velocity of the body origin (m/s)
and body rates in B (rad/s); ``chi_dot = J nu``. State, input and
disturbance layouts are those of :mod:`vs_lib.model.state`.

Every function here validates its input where it enters and then calls
:mod:`vs_lib.model._generated`; the ``*_casadi`` variants call the same generated
text on CasADi symbols, so the MPC's prediction model and the simulator's are
one derivation.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from vs_lib import validation as check
from vs_lib.model import _generated as gen
from vs_lib.model import state as S
from vs_lib.model.backends import CASADI
from vs_lib.model.camera import Camera
from vs_lib.model.features import FeatureRows

#: Standard gravity, m/s^2. World z is up, so the gravity vector is (0, 0, -G).
GRAVITY = 9.81


def _depths(z) -> np.ndarray:
    z = check.finite_array("", "z (depths of eta1, eta2)", z, (2,))
    if np.any(z <= 0):
        raise ValueError(f"z (depths of eta1, eta2) must be > 0 m (points in front of the camera), got {z}")
    return z


@dataclasses.dataclass(frozen=True, eq=False)
class ModelParams:
    """Parameters of the unified prediction model (Eq. 10).

    Attributes
    ----------
    mass : float
        Vehicle mass, kg (> 0).
    camera : Camera
        Intrinsics and extrinsics (``R_BC``, ``t_BC``).
    y1, y2 : float
        Normalized image rows of the two midline points used to write ``J``
        through the state ``chi`` (see :class:`vs_lib.model.features.FeatureRows`).
    z1, z2 : float
        Depths of those points, m (> 0); held constant over a prediction.
    g : float
        Gravity magnitude, m/s^2 (> 0).
    """

    mass: float
    camera: Camera
    y1: float
    y2: float
    z1: float
    z2: float
    g: float = GRAVITY

    def __post_init__(self):
        check.positive("ModelParams", "mass", self.mass, unit="kg")
        check.positive("ModelParams", "g", self.g, unit="m/s^2")
        for name in ("z1", "z2"):
            check.positive("ModelParams", name, getattr(self, name), unit="m", what="a finite depth")
        if not (math.isfinite(self.y1) and math.isfinite(self.y2)) or abs(self.y2 - self.y1) < 1e-9:
            raise ValueError(f"ModelParams.y1 and y2 must be two different finite image rows, got {self.y1}, {self.y2}")

    @classmethod
    def nominal(cls, mass: float, camera: Camera, D: float, rho_d: float, rows: FeatureRows | None = None):
        """Parameters at the desired apparent width: both depths ``fu D / rho_d`` (Eq. 6)."""
        rows = rows or FeatureRows.for_camera(camera)
        y1, y2 = rows.normalized(camera)
        z = camera.fu * D / rho_d
        return cls(mass=mass, camera=camera, y1=y1, y2=y2, z1=z, z2=z)

    @property
    def hover_thrust(self) -> float:
        """Collective thrust that balances gravity at level attitude, N."""
        return self.mass * self.g

    def _args(self):
        cam = self.camera
        return (self.mass, self.g, self.y1, self.y2, self.z1, self.z2, cam.R_BC, cam.t_BC)


# ---------------------------------------------------------------------------
# Image kinematics
# ---------------------------------------------------------------------------
def point_interaction_matrix(x: float, y: float, Z: float) -> np.ndarray:
    """Interaction matrix (2, 6) of a normalized point at depth ``Z`` m (Chaumette & Hutchinson 2006)."""
    check.positive("", "Z", Z, unit="m", what="a finite depth")
    return gen.point_interaction_matrix(float(x), float(y), float(Z))


def camera_twist_from_nu(psi, camera: Camera) -> np.ndarray:
    """``T^-1`` (6, 6): camera twist ``[v_c; omega_c]`` (in C) from ``nu = [v_W; omega_B]`` (Eq. 9)."""
    p = check.finite_array("", "psi", psi, (3,))
    return gen.camera_twist_from_nu(*map(float, p), camera.R_BC, camera.t_BC)


def twist_map_T(psi, camera: Camera) -> np.ndarray:
    """``T`` (6, 6) with ``nu = T [v_c; omega_c]`` (Eq. 9, with the corrected upper-right block).

    ``T = [[R_WB R_BC, R_WB [t_BC]x R_BC], [0, R_BC]]``; the paper prints the
    upper-right block without ``R_WB`` (see :func:`vs_lib.derivation.symbolic.twist_map_T`).
    """
    p = check.finite_array("", "psi", psi, (3,))
    return gen.twist_map_T(*map(float, p), camera.R_BC, camera.t_BC)


def twist_map_T_paper(psi, camera: Camera) -> np.ndarray:
    """``T`` (6, 6) exactly as printed in Eq. (9) (upper-right block ``[t_BC]x R_BC``), for comparison."""
    p = check.finite_array("", "psi", psi, (3,))
    return gen.twist_map_T_paper(*map(float, p), camera.R_BC, camera.t_BC)


def image_jacobian(eta, z, psi, camera: Camera) -> np.ndarray:
    """Image Jacobian ``J`` (2, 6) with ``chi_dot = J [v_W; omega_B]`` (Eq. 7-9).

    Parameters
    ----------
    eta : array_like (4,)
        ``(x1, y1, x2, y2)``: two midline points, normalized, on different rows.
    z : array_like (2,)
        Their depths in the camera frame, m (> 0). The points are taken as
        world-fixed (any two points of the 3D midline give the same ``J``).
    psi : array_like (3,)
        ``(phi, beta, alpha)``, rad.
    camera : Camera
        Supplies ``R_BC`` and ``t_BC``.

    Returns
    -------
    ndarray (2, 6)
    """
    e = check.finite_array("", "eta", eta, (4,))
    if abs(e[3] - e[1]) < 1e-9:
        raise ValueError(f"eta points must lie on two different image rows, got y1 = {e[1]}, y2 = {e[3]}")
    zz = _depths(z)
    p = check.finite_array("", "psi", psi, (3,))
    return gen.image_jacobian(*map(float, e), float(zz[0]), float(zz[1]), *map(float, p),
                              camera.R_BC, camera.t_BC)


# ---------------------------------------------------------------------------
# Unified model
# ---------------------------------------------------------------------------
def _xud(x, u, d):
    x = check.finite_array("", "x (state)", x, (S.NX,))
    u = check.finite_array("", "u (input)", u, (S.NU,))
    d = np.zeros(S.ND) if d is None else check.finite_array("", "d (disturbance)", d, (S.ND,))
    if not (0.0 < x[S.THETA] < math.pi):
        raise ValueError(f"x[theta] must lie in (0, pi) rad, got {x[S.THETA]}")
    return x, u, d


def unified_dynamics(x, u, d, params: ModelParams) -> np.ndarray:
    """``x_dot = f(x, u) + E d`` (8,) of Eq. (10).

    Parameters
    ----------
    x : array_like (8,)
        ``[theta, r, vx, vy, vz, phi, beta, alpha]`` (rad, -, m/s, rad).
    u : array_like (4,)
        ``[wx, wy, wz, c]``: body rates (rad/s) and collective thrust (N).
    d : array_like (5,) or None
        Lumped disturbance on the first five channels (None: zero).
    params : ModelParams

    Returns
    -------
    ndarray (8,)
    """
    x, u, d = _xud(x, u, d)
    return gen.unified_dynamics(x, u, d, *params._args())


def unified_dynamics_jacobians(x, u, d, params: ModelParams):
    """``(df/dx (8, 8), df/du (8, 4))`` of Eq. (10), generated symbolically."""
    x, u, d = _xud(x, u, d)
    a = params._args()
    return gen.unified_dynamics_jac_x(x, u, d, *a), gen.unified_dynamics_jac_u(x, u, d, *a)


def unified_dynamics_casadi(x, u, d, params: ModelParams):
    """The same Eq. (10) on CasADi symbols: ``x`` (8,1), ``u`` (4,1), ``d`` (5,1) -> (8,1).

    The parameters may also be CasADi symbols (e.g. depths that change between
    solves) through :func:`vs_lib.model._generated.unified_dynamics` directly.
    """
    cam = params.camera
    return gen.unified_dynamics(x, u, d, params.mass, params.g, params.y1, params.y2,
                                params.z1, params.z2, cam.R_BC, cam.t_BC, xp=CASADI)


# ---------------------------------------------------------------------------
# ESKF subsystem (Eq. 12-14)
# ---------------------------------------------------------------------------
def eskf_subsystem(J, psi, mass: float, g: float = GRAVITY):
    """``A_s`` (5, 5), ``B_s`` (5, 4) and the gravity term ``G g_z`` (5,) of Eq. (12)-(13).

    ``x~_dot = A_s x~ + B_s u + G g_z + d`` with ``x~ = [chi; v_W]`` and ``J``
    frozen. ``g_z = -g``: the paper's ``+ G g`` with ``G = e5`` only matches
    Eq. (3) when ``g`` is the signed vertical component of gravity.
    """
    J = check.finite_array("", "J", J, (2, 6))
    p = check.finite_array("", "psi", psi, (3,))
    check.positive("", "mass", mass, unit="kg")
    check.positive("", "g", g, unit="m/s^2", what="a finite gravity magnitude (the sign is in the model)")
    return gen.eskf_subsystem(J, *map(float, p), float(mass), float(g))


def eskf_matrices(J, psi, mass: float, ts: float, g: float = GRAVITY):
    """``A_bar`` (10, 10), ``B_bar`` (10, 4) and ``c_bar`` (10,) of Eq. (14), step ``ts`` s.

    ``c_bar = [ts G g_z; 0]`` is the constant gravity term ``c`` of
    :func:`vs_lib.estimation.eskf.eskf_step`.
    """
    check.positive("", "ts", ts, unit="s", what="a finite sampling time")
    J = check.finite_array("", "J", J, (2, 6))
    p = check.finite_array("", "psi", psi, (3,))
    check.positive("", "mass", mass, unit="kg")
    check.positive("", "g", g, unit="m/s^2", what="a finite gravity magnitude (the sign is in the model)")
    return gen.eskf_matrices(J, *map(float, p), float(mass), float(g), float(ts))
