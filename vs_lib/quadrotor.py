"""Rigid-body quadrotor plant with a body-rate loop, and a PX4-like velocity autopilot.

This is the simulator's "truth": the vehicle the controllers fly. It is richer
than the control model of the paper (Sec. II-C, Eq. 3), which keeps only
``v_dot = R_WB c e_z / m + g`` and ``psi_dot = M omega``; here the body rates
are not inputs but states, driven by an onboard rate loop through motor lag,
and the vehicle feels rotor drag, actuator saturation and a mismatch between
commanded and produced collective thrust (the paper's "unknown thrust
mapping", Sec. V-B).

Conventions
-----------
* World frame W: z up, gravity ``g = (0, 0, -9.81)`` m/s^2.
* Body frame B: FLU, x forward, y left, z along the thrust.
* Attitude ``psi = (phi, beta, alpha)`` = roll, pitch, yaw (rad),
  ``R_WB = Rz(alpha) Ry(beta) Rx(phi)`` (:func:`vs_lib.geometry.rotation_wb`).
* Body rates ``omega`` are expressed in B (rad/s); velocities ``v`` in W (m/s).

Rotor layout (X configuration, PX4 "quad x" numbering, written in FLU)
----------------------------------------------------------------------
With ``a = arm_length / sqrt(2)``::

    rotor 1: ( a, -a)  front right   spins CCW seen from above  yaw sign -1
    rotor 2: (-a,  a)  rear  left    CCW                         -1
    rotor 3: ( a,  a)  front left    CW                          +1
    rotor 4: (-a, -a)  rear  right   CW                          +1

A rotor's drag torque on the body is ``yaw_sign * yaw_moment_coeff * T`` about
body z, so the wrench of the four thrusts ``T`` is::

    F  = T1 + T2 + T3 + T4
    Mx = a (-T1 + T2 + T3 - T4)
    My = a (-T1 + T2 - T3 + T4)
    Mz = kappa (-T1 - T2 + T3 + T4)

(the same layout and signs as RotorPy's ``px4_sihsim_quadx_params``).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from vs_lib.geometry import euler_from_rotation
from vs_lib.model import GRAVITY

#: Rotor positions in B (4, 3) per unit of ``arm_length / sqrt(2)``, see the module docstring.
ROTOR_LAYOUT = ((1.0, -1.0, 0.0), (-1.0, 1.0, 0.0), (1.0, 1.0, 0.0), (-1.0, -1.0, 0.0))
#: Sign of each rotor's drag torque about body +z (+1: rotor spins CW seen from above).
ROTOR_YAW_SIGN = (-1.0, -1.0, 1.0, 1.0)


# --------------------------------------------------------------------------- validation helpers
def _finite(x) -> bool:
    try:
        return math.isfinite(float(x))
    except (TypeError, ValueError):
        return False


def _check_scalar(cls: str, name: str, value, lo=None, hi=None, lo_open=False, hi_open=False, unit=""):
    """Return ``float(value)`` or raise ValueError naming ``cls.name`` and the allowed range."""
    lo_s = "-inf" if lo is None else f"{lo:g}"
    hi_s = "inf" if hi is None else f"{hi:g}"
    rng = f"{'(' if lo_open or lo is None else '['}{lo_s}, {hi_s}{')' if hi_open or hi is None else ']'}"
    msg = f"{cls}.{name} must be a finite number in {rng}{' ' + unit if unit else ''}, got {value!r}"
    if not _finite(value):
        raise ValueError(msg)
    v = float(value)
    if lo is not None and (v < lo or (lo_open and v == lo)):
        raise ValueError(msg)
    if hi is not None and (v > hi or (hi_open and v == hi)):
        raise ValueError(msg)
    return v


def _check_vec3(cls: str, name: str, value, lo=None, lo_open=False, hi=None, hi_open=False, unit=""):
    """Return a tuple of 3 floats or raise ValueError naming ``cls.name`` and the allowed range."""
    try:
        vals = tuple(value)
    except TypeError:
        vals = ()
    if len(vals) != 3:
        raise ValueError(f"{cls}.{name} must be a sequence of 3 numbers{' in ' + unit if unit else ''}, "
                         f"got {value!r}")
    return tuple(_check_scalar(cls, f"{name}[{i}]", v, lo, hi, lo_open, hi_open, unit) for i, v in enumerate(vals))


def _floats3(x):
    """Three plain Python floats from a sequence or ndarray (fast path for tuples/lists)."""
    if type(x) is np.ndarray:
        x = x.tolist()
    a, b, c = x
    return float(a), float(b), float(c)


def _wrap_pi(a: float) -> float:
    """Angle wrapped to [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def _quat_from_euler(phi: float, beta: float, alpha: float):
    """Unit quaternion (w, x, y, z) of ``R_WB = Rz(alpha) Ry(beta) Rx(phi)``."""
    cr, sr = math.cos(0.5 * phi), math.sin(0.5 * phi)
    cp, sp = math.cos(0.5 * beta), math.sin(0.5 * beta)
    cy, sy = math.cos(0.5 * alpha), math.sin(0.5 * alpha)
    return (cy * cp * cr + sy * sp * sr,
            cy * cp * sr - sy * sp * cr,
            cy * sp * cr + sy * cp * sr,
            sy * cp * cr - cy * sp * sr)


def _rot_from_quat(qw, qx, qy, qz):
    """Rotation matrix of a unit quaternion as a nested tuple (row-major)."""
    xx, yy, zz = qx * qx, qy * qy, qz * qz
    xy, xz, yz = qx * qy, qx * qz, qy * qz
    wx, wy, wz = qw * qx, qw * qy, qw * qz
    return ((1.0 - 2.0 * (yy + zz), 2.0 * (xy - wz), 2.0 * (xz + wy)),
            (2.0 * (xy + wz), 1.0 - 2.0 * (xx + zz), 2.0 * (yz - wx)),
            (2.0 * (xz - wy), 2.0 * (yz + wx), 1.0 - 2.0 * (xx + yy)))


# --------------------------------------------------------------------------- parameters
@dataclasses.dataclass(frozen=True)
class QuadrotorParams:
    """Physical and rate-loop parameters of an X-configuration quadrotor.

    Attributes
    ----------
    mass : float
        Vehicle mass, kg (> 0).
    inertia : tuple of 3 float
        Principal moments of inertia ``(Ixx, Iyy, Izz)`` about the body axes,
        kg m^2 (each > 0 and no one larger than the sum of the other two).
    arm_length : float
        Distance from the centre of mass to each rotor hub, m (> 0); rotors
        on the diagonals of the X (see the module docstring).
    rotor_thrust_min, rotor_thrust_max : float
        Thrust limits of one rotor, N (``0 <= min < max``); four rotors must
        be able to hover the vehicle: ``4 min < m g < 4 max``.
    motor_tau : float
        Time constant of the first-order lag from commanded to produced rotor
        thrust, s (>= 0; 0 = no lag).
    yaw_moment_coeff : float
        Rotor drag torque per unit of rotor thrust (``k_m / k_f``), m (> 0).
    drag_coeff : tuple of 3 float
        Linear rotor-drag coefficients ``(kx, ky, kz)``, N/(m/s) (>= 0): the
        body-frame force is ``-diag(k) R_WB^T (v - v_wind)``, i.e. it acts on
        the air-relative velocity.
    rate_kp : tuple of 3 float
        Rate-loop proportional gains (roll, pitch, yaw), 1/s (> 0): angular
        acceleration demand per rad/s of body-rate error.
    rate_ki : tuple of 3 float
        Rate-loop integral gains, 1/s^2 (>= 0).
    rate_kd : tuple of 3 float
        Rate-loop derivative gains on the measured rate, dimensionless, in
        [0, 1) (the backward difference of the rate is unstable at kd >= 1).
    rate_integral_limit : float
        Bound on each integrator output, rad/s^2 (>= 0): anti-windup clamp.
    max_body_rate : tuple of 3 float
        Clip applied to the body-rate command (roll, pitch, yaw), rad/s (> 0).
    thrust_map_gain : float
        Produced collective thrust per unit of commanded collective thrust,
        dimensionless, in (0, 2]; 1.0 = exact. The paper's "unknown thrust
        mapping": the plant makes ``thrust_map_gain * c_cmd``.

    Notes
    -----
    The rate loop is, per axis, ``tau_dem = J (kp e + ki int(e) - kd d(omega)/dt)``
    with ``e = omega_cmd - omega``: a PID on the rate error with the
    derivative on the measurement. With motor lag ``tau`` and ``ki = 0`` the
    closed loop is ``tau s^2 + (1 + kd) s + kp`` (natural frequency
    ``sqrt(kp / tau)``, damping ``(1 + kd) / (2 sqrt(kp tau))``), which is how
    the presets' gains were placed.
    """

    mass: float
    inertia: tuple
    arm_length: float
    rotor_thrust_min: float
    rotor_thrust_max: float
    motor_tau: float
    yaw_moment_coeff: float
    drag_coeff: tuple = (0.0, 0.0, 0.0)
    rate_kp: tuple = (40.0, 40.0, 15.0)
    rate_ki: tuple = (10.0, 10.0, 5.0)
    rate_kd: tuple = (0.05, 0.05, 0.0)
    rate_integral_limit: float = 10.0
    max_body_rate: tuple = (3.84, 3.84, 3.49)
    thrust_map_gain: float = 1.0

    def __post_init__(self):
        C = "QuadrotorParams"
        s = object.__setattr__
        s(self, "mass", _check_scalar(C, "mass", self.mass, lo=0.0, lo_open=True, unit="kg"))
        J = _check_vec3(C, "inertia", self.inertia, lo=0.0, lo_open=True, unit="kg m^2")
        for i, name in enumerate(("Ixx", "Iyy", "Izz")):
            if J[i] > J[(i + 1) % 3] + J[(i + 2) % 3] * (1 + 1e-12):
                raise ValueError(f"{C}.inertia: {name} = {J[i]:g} kg m^2 exceeds the sum of the other two "
                                 f"principal moments (triangle inequality of a rigid body), got {J}")
        s(self, "inertia", J)
        s(self, "arm_length", _check_scalar(C, "arm_length", self.arm_length, lo=0.0, lo_open=True, unit="m"))
        tmin = _check_scalar(C, "rotor_thrust_min", self.rotor_thrust_min, lo=0.0, unit="N")
        tmax = _check_scalar(C, "rotor_thrust_max", self.rotor_thrust_max, lo=0.0, lo_open=True, unit="N")
        if not tmin < tmax:
            raise ValueError(f"{C}.rotor_thrust_min must be < rotor_thrust_max, i.e. in [0, {tmax:g}) N, "
                             f"got min = {tmin:g} N, max = {tmax:g} N")
        weight = self.mass * GRAVITY
        if not 4 * tmin < weight < 4 * tmax:
            raise ValueError(f"{C}.rotor_thrust_max/rotor_thrust_min: the vehicle must be able to hover, "
                             f"4 min < m g = {weight:g} N < 4 max; got 4 min = {4 * tmin:g} N, "
                             f"4 max = {4 * tmax:g} N")
        s(self, "rotor_thrust_min", tmin)
        s(self, "rotor_thrust_max", tmax)
        s(self, "motor_tau", _check_scalar(C, "motor_tau", self.motor_tau, lo=0.0, hi=1.0, unit="s"))
        s(self, "yaw_moment_coeff", _check_scalar(C, "yaw_moment_coeff", self.yaw_moment_coeff,
                                                  lo=0.0, lo_open=True, hi=1.0, unit="m"))
        s(self, "drag_coeff", _check_vec3(C, "drag_coeff", self.drag_coeff, lo=0.0, unit="N/(m/s)"))
        s(self, "rate_kp", _check_vec3(C, "rate_kp", self.rate_kp, lo=0.0, lo_open=True, unit="1/s"))
        s(self, "rate_ki", _check_vec3(C, "rate_ki", self.rate_ki, lo=0.0, unit="1/s^2"))
        s(self, "rate_kd", _check_vec3(C, "rate_kd", self.rate_kd, lo=0.0, hi=1.0, hi_open=True, unit="(-)"))
        s(self, "rate_integral_limit", _check_scalar(C, "rate_integral_limit", self.rate_integral_limit,
                                                     lo=0.0, unit="rad/s^2"))
        s(self, "max_body_rate", _check_vec3(C, "max_body_rate", self.max_body_rate, lo=0.0, lo_open=True,
                                             unit="rad/s"))
        s(self, "thrust_map_gain", _check_scalar(C, "thrust_map_gain", self.thrust_map_gain,
                                                 lo=0.0, lo_open=True, hi=2.0, unit="(-)"))

    # ------------------------------------------------------------------ derived
    @property
    def weight(self) -> float:
        """``m g``, N: the collective thrust that hovers the vehicle (with ``thrust_map_gain = 1``)."""
        return self.mass * GRAVITY

    @property
    def rotor_positions(self) -> np.ndarray:
        """Rotor hub positions in B (4, 3), m, in the order of :data:`ROTOR_LAYOUT`."""
        return np.array(ROTOR_LAYOUT) * (self.arm_length / math.sqrt(2.0))

    @property
    def thrust_to_weight(self) -> float:
        """``4 rotor_thrust_max / (m g)``, dimensionless."""
        return 4.0 * self.rotor_thrust_max / self.weight

    def replace(self, **changes) -> "QuadrotorParams":
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    # ------------------------------------------------------------------ presets
    @classmethod
    def iris(cls, **overrides) -> "QuadrotorParams":
        """3DR Iris as modelled in PX4 SITL Gazebo classic (the paper's simulation vehicle, Sec. V-B).

        Sources: PX4-SITL_gazebo-classic ``models/iris/iris.sdf`` (base_link
        inertial and the ``libgazebo_motor_model`` plugin blocks) and the
        paper's Table II (m = 1.5 kg).

        * ``mass`` 1.5 kg: Table II (S); also the sdf base_link mass (the
          four 5 g rotor links and the GPS are left out).
        * ``inertia`` (0.029125, 0.029125, 0.055225) kg m^2: sdf base_link.
        * ``arm_length`` 0.25 m: the sdf rotor hubs are at (+-0.13, -+0.22)
          and (+-0.13, +-0.20) m, 0.255 and 0.239 m from the centre; we use a
          symmetric X of 0.25 m (roll and pitch authority are then equal,
          which the real Iris's are not).
        * ``rotor_thrust_max`` 7.0664 N = motorConstant 5.84e-6 N/(rad/s)^2
          x maxRotVelocity 1100^2 (rad/s)^2; thrust-to-weight 1.92.
          ``rotor_thrust_min`` 0 N (the Gazebo motor may stop).
        * ``motor_tau`` 0.0125 s: sdf timeConstantUp (timeConstantDown is
          0.025 s; a single symmetric lag is modelled, the faster one).
        * ``yaw_moment_coeff`` 0.06 m: sdf momentConstant.
        * ``drag_coeff`` (0.556, 0.556, 0.0) N/(m/s): the Gazebo motor model
          applies ``-|omega_i| rotorDragCoefficient v_perp`` per rotor, on the
          air-relative velocity perpendicular to the rotor axis, with
          rotorDragCoefficient 1.75e-4; at the hover speed
          ``sqrt(m g / 4 / 5.84e-6) = 793.8 rad/s`` the four rotors give
          4 x 1.75e-4 x 793.8 = 0.556 N/(m/s) in body x and y, and nothing
          along the rotor axis (z). The Iris base link has no drag in Gazebo.
        * Rate loop (invented, placed by the formula in the class notes):
          kp = 40 1/s on roll/pitch with tau = 0.0125 s gives
          ``omega_n = 57 rad/s``, damping 0.74 with kd = 0.05; yaw kp = 15;
          small integrators (ki = kp/4 on roll/pitch, 5 on yaw, clamp
          10 rad/s^2). ``max_body_rate`` (220, 220, 200) deg/s: the PX4
          defaults MC_ROLLRATE_MAX, MC_PITCHRATE_MAX, MC_YAWRATE_MAX.
        """
        kw = dict(mass=1.5, inertia=(0.029125, 0.029125, 0.055225), arm_length=0.25,
                  rotor_thrust_min=0.0, rotor_thrust_max=5.84e-6 * 1100.0**2, motor_tau=0.0125,
                  yaw_moment_coeff=0.06, drag_coeff=(0.556, 0.556, 0.0),
                  rate_kp=(40.0, 40.0, 15.0), rate_ki=(10.0, 10.0, 5.0), rate_kd=(0.05, 0.05, 0.0),
                  rate_integral_limit=10.0, max_body_rate=(3.84, 3.84, 3.49), thrust_map_gain=1.0)
        kw.update(overrides)
        return cls(**kw)

    @classmethod
    def crazyflie_modified(cls, **overrides) -> "QuadrotorParams":
        """The paper's modified Crazyflie 2.x (Sec. V-C, Table II (R): m = 44 g).

        The modified propulsion and the camera are described only by the
        mass and "payload at least 6 g"; everything else is scaled from the
        stock Crazyflie 2.0 and is an estimate:

        * ``mass`` 0.044 kg: Table II (R).
        * ``inertia``: Forster (2015), "System identification of the
          Crazyflie 2.0 nano quadrocopter" (ETH Zurich), Ixx = Iyy = 1.66e-5,
          Izz = 2.93e-5 kg m^2 (also the Bitcraze firmware's
          ``CRAZYFLIE_INERTIA``), for a vehicle of about 27-32 g; we take
          30 g as the reference and scale by mass at constant radius of
          gyration, x 44/30 = 1.467: (2.43e-5, 2.43e-5, 4.30e-5) kg m^2.
          Heavier motors at the arm tips would raise it, a camera at the
          centre lower it; +-20 % is a fair uncertainty.
        * ``arm_length`` 0.046 m: stock Crazyflie 2.x (92 mm motor to motor).
        * ``rotor_thrust_max`` 0.2158 N: chosen for a thrust-to-weight of 2.0
          (``2 m g / 4``), the modification's stated aim being payload.
          ``rotor_thrust_min`` 0 N.
        * ``motor_tau`` 0.015 s: assumed for the stiffer brushed/brushless
          upgrade (stock identifications report 0.03-0.07 s, e.g. Eschmann
          et al. 2024, arXiv:2404.07837).
        * ``yaw_moment_coeff`` 0.005964552 m: Forster (2015) thrust-to-torque
          ratio (Bitcraze firmware ``THRUST_TO_TORQUE_m``).
        * ``drag_coeff`` (0.0091, 0.0091, 0.0102) N/(m/s): Forster's rotor drag
          9.1785e-7 (xy) and 10.311e-7 (z) kg/rad times the sum of the four
          hover rotor speeds of a 27 g Crazyflie (4 x 1515 = 6060 rad/s, from
          the gym-pybullet-drones ``cf2x.urdf`` thrust coefficient
          3.16e-10 N/rpm^2, a model that uses the same drag values) gives
          5.56e-3 / 6.25e-3 N/(m/s); scaled with thrust (x 44/27), an
          assumption.
        * Rate loop (invented, same placement as :meth:`iris`): kp = 30 1/s
          with tau = 0.015 s gives ``omega_n = 45 rad/s``, damping 0.78.
        """
        ref_mass = 0.030
        scale = 0.044 / ref_mass
        kw = dict(mass=0.044, inertia=(1.66e-5 * scale, 1.66e-5 * scale, 2.93e-5 * scale), arm_length=0.046,
                  rotor_thrust_min=0.0, rotor_thrust_max=2.0 * 0.044 * GRAVITY / 4.0, motor_tau=0.015,
                  yaw_moment_coeff=0.005964552, drag_coeff=(0.0091, 0.0091, 0.0102),
                  rate_kp=(30.0, 30.0, 12.0), rate_ki=(8.0, 8.0, 4.0), rate_kd=(0.05, 0.05, 0.0),
                  rate_integral_limit=10.0, max_body_rate=(3.84, 3.84, 3.49), thrust_map_gain=1.0)
        kw.update(overrides)
        return cls(**kw)


# --------------------------------------------------------------------------- mixer
def _mix(f, rx, ry, yz, tmin, tmax, half_range):
    """Rotor thrust demands (4 floats, N) of the X mixer with saturation priority.

    ``f = F / 4``, ``rx = Mx / (4 a)``, ``ry = My / (4 a)``, ``yz = Mz / (4 kappa)``
    (per-rotor shares, N); ``half_range = (tmax - tmin) / 2``. Unsaturated,
    ``T = (f - rx - ry - yz, f + rx + ry - yz, f + rx - ry + yz, f - rx + ry + yz)``.
    Priority roll/pitch > collective > yaw (see :class:`Quadrotor`).
    """
    s12 = rx + ry                              # rotor 1: -s12, rotor 2: +s12
    s34 = rx - ry                              # rotor 3: +s34, rotor 4: -s34
    s = max(abs(s12), abs(s34))                # roll/pitch half-span per rotor
    if s > half_range:                         # more than the thrust range: scale, keep direction
        k = half_range / s
        s12 *= k
        s34 *= k
        s = half_range
    if f > tmax - s:                           # lower the collective to make room at the top
        f = tmax - s
    if f - s < tmin:                           # never raise it: scale roll/pitch instead
        if f <= tmin:
            f = tmin
            s12 = s34 = 0.0
        else:
            k = (f - tmin) / s
            s12 *= k
            s34 *= k
    a12, a34 = abs(s12), abs(s34)
    y_hi = min(tmax - f - a34, f - a12 - tmin)  # yaw gets what is left
    y_lo = -min(tmax - f - a12, f - a34 - tmin)
    if yz > y_hi:
        yz = y_hi
    elif yz < y_lo:
        yz = y_lo
    return f - s12 - yz, f + s12 - yz, f + s34 + yz, f - s34 + yz


def mix(params: "QuadrotorParams", collective, moment_B) -> np.ndarray:
    """Rotor thrust demands (4,), N, for a collective thrust and a body moment.

    The plant's allocator (X configuration, :data:`ROTOR_LAYOUT`), with its
    saturation priority roll/pitch > collective > yaw, like PX4's allocator
    without airmode: roll/pitch torque is kept if it fits in the rotor thrust
    range, else scaled down with its direction kept; the collective is
    lowered if needed to make room at the top but never raised (so zero
    collective leaves no roll/pitch authority); the yaw torque is clipped to
    what remains. The result always lies in
    ``[rotor_thrust_min, rotor_thrust_max]``.

    Parameters
    ----------
    params : QuadrotorParams
        Vehicle (arm length, yaw moment coefficient, thrust limits).
    collective : float
        Collective thrust demand ``F``, N (after the thrust mapping).
    moment_B : array_like (3,)
        Body moment demand ``(Mx, My, Mz)``, N m.

    Returns
    -------
    ndarray (4,)
        Rotor thrust demands, N.
    """
    mx, my, mz = _floats3(moment_B)
    a = params.arm_length / math.sqrt(2.0)
    return np.array(_mix(0.25 * float(collective), 0.25 * mx / a, 0.25 * my / a,
                         0.25 * mz / params.yaw_moment_coeff, params.rotor_thrust_min, params.rotor_thrust_max,
                         0.5 * (params.rotor_thrust_max - params.rotor_thrust_min)))


def allocation_matrix(params: "QuadrotorParams") -> np.ndarray:
    """``A`` (4, 4) with ``[F, Mx, My, Mz] = A T`` for rotor thrusts ``T`` (N -> N, N m)."""
    a = params.arm_length / math.sqrt(2.0)
    k = params.yaw_moment_coeff
    return np.array([[1.0, 1.0, 1.0, 1.0], [-a, a, a, -a], [-a, a, -a, a],
                     [k * ROTOR_YAW_SIGN[0], k * ROTOR_YAW_SIGN[1], k * ROTOR_YAW_SIGN[2], k * ROTOR_YAW_SIGN[3]]])


# --------------------------------------------------------------------------- plant
class Quadrotor:
    """Quadrotor plant: rate loop, mixer, motor lag, rigid-body dynamics.

    Parameters
    ----------
    params : QuadrotorParams
        Vehicle.
    physics_hz : float
        Physics (and rate-loop) rate, Hz (> 0, and fast enough that
        ``max(rate_kp) / physics_hz <= 0.5`` for the explicit rate loop).

    Notes
    -----
    **State.** Position ``p`` (W, m), velocity ``v`` (W, m/s), attitude as a
    unit quaternion ``q = (w, x, y, z)`` of ``R_WB`` (internally: it is
    cheaper to propagate and to renormalise than a matrix; :attr:`R` and
    :attr:`psi` are computed from it), body rates ``omega`` (B, rad/s), the
    four rotor thrusts (N) and the rate-loop integrator (3, rad/s^2), plus
    the previous rate for the derivative term. Everything is held in plain
    Python floats: one step costs a few microseconds in CPython, where small
    numpy operations would cost ten times more.

    **One step** of ``dt = 1 / physics_hz`` with the command held constant:

    1. Rate loop: ``omega_cmd`` clipped to ``+-max_body_rate``; PID on the
       rate error (integrator clamped to ``+-rate_integral_limit``,
       derivative on the measured rate by a backward difference) gives an
       angular acceleration demand; times the inertia, the torque demand.
    2. Collective: ``F = thrust_map_gain * c_cmd`` (the plant's mismatch).
    3. Mixer (X, :func:`mix`), with saturation priority roll/pitch >
       collective > yaw, like PX4's allocator without airmode: roll/pitch
       torque is kept if it fits in the thrust range (else scaled down,
       direction kept); the collective is lowered if needed to make room at
       the top, but never raised (so zero collective leaves no roll/pitch
       authority); yaw torque is clipped to what remains. Every rotor demand
       then lies in ``[rotor_thrust_min, rotor_thrust_max]``.
    4. Motor lag, exact for a held demand: ``T <- T_d + (T - T_d) e^{-dt/tau}``.
       The wrench uses the *mean* thrust over the step,
       ``T_d + (T - T_d) (tau/dt)(1 - e^{-dt/tau})``.
    5. Forces and moments: thrust along body z; rotor drag
       ``-diag(k) R^T (v - v_wind)`` in B; gravity; moments from the thrust
       differences and ``yaw_moment_coeff``; gyroscopic ``omega x J omega``.
    6. Integration, semi-implicit on the group: ``omega`` first (explicit
       Euler on ``J omega_dot = M - omega x J omega``), then
       ``q <- q exp(dt (omega_k + omega_{k+1}) / 2)`` (exact quaternion
       exponential, renormalised every step), then ``v`` with the thrust
       direction averaged between the old and new attitude (drag on the old
       one), then ``p`` by the trapezoid of the old and new velocity, which
       is exact for constant acceleration (free fall). Global error is
       O(dt) in the rates and O(dt^2) in the translational kinematics.
       Against RotorPy's RK45 (``tests/test_rotorpy_agreement.py``) the
       integration error is below 0.1 mm over a 3 s manoeuvre at 500 Hz;
       the ~1 cm that remain there come from RotorPy lagging the rotor
       speed rather than the thrust.

    ``step`` does not validate its inputs (speed); non-finite commands
    propagate as NaN into the state.
    """

    __slots__ = ("params", "physics_hz", "dt", "n_steps",
                 "_px", "_py", "_pz", "_vx", "_vy", "_vz", "_qw", "_qx", "_qy", "_qz",
                 "_wx", "_wy", "_wz", "_T1", "_T2", "_T3", "_T4", "_ix", "_iy", "_iz",
                 "_wpx", "_wpy", "_wpz", "_k")

    def __init__(self, params: QuadrotorParams, physics_hz: float = 500.0):
        if not isinstance(params, QuadrotorParams):
            raise TypeError(f"params must be a QuadrotorParams, got {type(params).__name__}")
        hz = _check_scalar("Quadrotor", "physics_hz", physics_hz, lo=0.0, lo_open=True, unit="Hz")
        kp_max = max(params.rate_kp)
        if kp_max / hz > 0.5:
            raise ValueError(f"Quadrotor.physics_hz must be >= 2 max(rate_kp) = {2 * kp_max:g} Hz for the "
                             f"explicit rate loop to be accurate, got {hz:g} Hz")
        self.params = params
        self.physics_hz = hz
        self.dt = 1.0 / hz
        P = params
        dt = self.dt
        if P.motor_tau > 0.0:
            decay = math.exp(-dt / P.motor_tau)
            mean = P.motor_tau / dt * (1.0 - decay)
        else:
            decay = mean = 0.0
        a = P.arm_length / math.sqrt(2.0)
        Jx, Jy, Jz = P.inertia
        # constants of the hot path, unpacked once into a flat tuple
        self._k = (dt, 1.0 / dt, P.thrust_map_gain, P.rotor_thrust_min, P.rotor_thrust_max,
                   0.5 * (P.rotor_thrust_max - P.rotor_thrust_min),
                   decay, mean, a, P.yaw_moment_coeff, 0.25 / a, 0.25 / P.yaw_moment_coeff,
                   Jx, Jy, Jz, 1.0 / Jx, 1.0 / Jy, 1.0 / Jz, 1.0 / P.mass, GRAVITY,
                   *P.rate_kp, *P.rate_ki, *P.rate_kd, P.rate_integral_limit, *P.max_body_rate,
                   *P.drag_coeff, any(k > 0.0 for k in P.drag_coeff))
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self, p=(0.0, 0.0, 0.0), v=(0.0, 0.0, 0.0), psi=(0.0, 0.0, 0.0), omega=(0.0, 0.0, 0.0)):
        """Set the state; rotor thrusts at hover (``m g / 4`` each), integrator zero.

        Parameters
        ----------
        p : array_like (3,)
            Position in W, m.
        v : array_like (3,)
            Velocity in W, m/s.
        psi : array_like (3,)
            Attitude (roll, pitch, yaw), rad.
        omega : array_like (3,)
            Body rates in B, rad/s.
        """
        vals = {}
        for name, x in (("p", p), ("v", v), ("psi", psi), ("omega", omega)):
            a = np.asarray(x, dtype=float)
            if a.shape != (3,) or not np.all(np.isfinite(a)):
                raise ValueError(f"Quadrotor.reset: {name} must be a finite 3-vector, got {x!r}")
            vals[name] = [float(t) for t in a]
        self._px, self._py, self._pz = vals["p"]
        self._vx, self._vy, self._vz = vals["v"]
        self._qw, self._qx, self._qy, self._qz = _quat_from_euler(*vals["psi"])
        self._wx, self._wy, self._wz = vals["omega"]
        self._wpx, self._wpy, self._wpz = vals["omega"]
        P = self.params
        t_hover = min(max(P.weight / 4.0, P.rotor_thrust_min), P.rotor_thrust_max)
        self._T1 = self._T2 = self._T3 = self._T4 = t_hover
        self._ix = self._iy = self._iz = 0.0
        self.n_steps = 0

    @property
    def t(self) -> float:
        """Simulated time since :meth:`reset`, s."""
        return self.n_steps * self.dt

    @property
    def p(self) -> np.ndarray:
        """Position in W (3,), m."""
        return np.array((self._px, self._py, self._pz))

    @property
    def v(self) -> np.ndarray:
        """Velocity in W (3,), m/s."""
        return np.array((self._vx, self._vy, self._vz))

    @property
    def q(self) -> np.ndarray:
        """Attitude quaternion ``(w, x, y, z)`` (4,) of ``R_WB``, scalar first."""
        return np.array((self._qw, self._qx, self._qy, self._qz))

    @property
    def R(self) -> np.ndarray:
        """``R_WB`` (3, 3), body to world."""
        return np.array(_rot_from_quat(self._qw, self._qx, self._qy, self._qz))

    @property
    def psi(self) -> np.ndarray:
        """Attitude ``(phi, beta, alpha)`` (3,), rad, via :func:`vs_lib.geometry.euler_from_rotation`."""
        return euler_from_rotation(self.R)

    @property
    def omega(self) -> np.ndarray:
        """Body rates in B (3,), rad/s."""
        return np.array((self._wx, self._wy, self._wz))

    @property
    def rotor_thrusts(self) -> np.ndarray:
        """Produced rotor thrusts (4,), N, in the order of :data:`ROTOR_LAYOUT`."""
        return np.array((self._T1, self._T2, self._T3, self._T4))

    @property
    def rate_integrator(self) -> np.ndarray:
        """Rate-loop integrator outputs (3,), rad/s^2."""
        return np.array((self._ix, self._iy, self._iz))

    def state_vector(self) -> np.ndarray:
        """``[p, v, psi, omega]`` (12,) copy: m, m/s, rad, rad/s."""
        return np.concatenate((self.p, self.v, self.psi, self.omega))

    def state_floats(self):
        """``(p, v, R, omega)`` as plain tuples (R row-major, nested): the cheap way to feed an autopilot."""
        return ((self._px, self._py, self._pz), (self._vx, self._vy, self._vz),
                _rot_from_quat(self._qw, self._qx, self._qy, self._qz), (self._wx, self._wy, self._wz))

    # ------------------------------------------------------------------ dynamics
    def step(self, c_cmd, omega_cmd, wind_W=(0.0, 0.0, 0.0)) -> None:
        """Advance one physics step of ``dt = 1 / physics_hz`` (see the class notes).

        Parameters
        ----------
        c_cmd : float
            Commanded collective thrust, N (the plant makes
            ``thrust_map_gain * c_cmd``, limited by the rotors).
        omega_cmd : array_like (3,)
            Commanded body rates, rad/s (clipped to ``max_body_rate``).
        wind_W : array_like (3,)
            Wind velocity in W, m/s, held over the step.
        """
        (dt, inv_dt, gain, tmin, tmax, half_range, decay, mean, a, kappa, inv4a, inv4k,
         Jx, Jy, Jz, iJx, iJy, iJz, inv_m, g,
         kpx, kpy, kpz, kix, kiy, kiz, kdx, kdy, kdz, ilim, mrx, mry, mrz,
         kdragx, kdragy, kdragz, has_drag) = self._k
        if type(omega_cmd) is np.ndarray:
            omega_cmd = omega_cmd.tolist()
        cx, cy, cz = omega_cmd
        cx = float(cx)
        cy = float(cy)
        cz = float(cz)
        if cx > mrx:
            cx = mrx
        elif cx < -mrx:
            cx = -mrx
        if cy > mry:
            cy = mry
        elif cy < -mry:
            cy = -mry
        if cz > mrz:
            cz = mrz
        elif cz < -mrz:
            cz = -mrz
        wx, wy, wz = self._wx, self._wy, self._wz

        # 1. rate PID -> angular acceleration demand -> torque demand
        ex, ey, ez = cx - wx, cy - wy, cz - wz
        ix = self._ix + kix * ex * dt
        iy = self._iy + kiy * ey * dt
        iz = self._iz + kiz * ez * dt
        if ix > ilim:
            ix = ilim
        elif ix < -ilim:
            ix = -ilim
        if iy > ilim:
            iy = ilim
        elif iy < -ilim:
            iy = -ilim
        if iz > ilim:
            iz = ilim
        elif iz < -ilim:
            iz = -ilim
        self._ix, self._iy, self._iz = ix, iy, iz
        mx = Jx * (kpx * ex + ix - kdx * (wx - self._wpx) * inv_dt)
        my = Jy * (kpy * ey + iy - kdy * (wy - self._wpy) * inv_dt)
        mz = Jz * (kpz * ez + iz - kdz * (wz - self._wpz) * inv_dt)
        self._wpx, self._wpy, self._wpz = wx, wy, wz

        # 2.-3. mixer with saturation priority roll/pitch > collective > yaw
        d1, d2, d3, d4 = _mix(0.25 * gain * float(c_cmd), mx * inv4a, my * inv4a, mz * inv4k,
                              tmin, tmax, half_range)

        # 4. motor lag, exact for the held demand; wrench from the step-mean thrust
        T1, T2, T3, T4 = self._T1, self._T2, self._T3, self._T4
        m1 = d1 + (T1 - d1) * mean
        m2 = d2 + (T2 - d2) * mean
        m3 = d3 + (T3 - d3) * mean
        m4 = d4 + (T4 - d4) * mean
        self._T1 = d1 + (T1 - d1) * decay
        self._T2 = d2 + (T2 - d2) * decay
        self._T3 = d3 + (T3 - d3) * decay
        self._T4 = d4 + (T4 - d4) * decay
        Fz = m1 + m2 + m3 + m4
        Mx = a * (-m1 + m2 + m3 - m4)
        My = a * (-m1 + m2 - m3 + m4)
        Mz = kappa * (-m1 - m2 + m3 + m4)

        # 6a. rotational dynamics: J w_dot = M - w x J w (explicit Euler)
        hx, hy, hz = Jx * wx, Jy * wy, Jz * wz
        nx = wx + dt * iJx * (Mx - (wy * hz - wz * hy))
        ny = wy + dt * iJy * (My - (wz * hx - wx * hz))
        nz = wz + dt * iJz * (Mz - (wx * hy - wy * hx))
        self._wx, self._wy, self._wz = nx, ny, nz

        # 6b. attitude: q <- q (x) exp(dt * w_mid / 2)
        qw, qx, qy, qz = self._qw, self._qx, self._qy, self._qz
        ux = 0.5 * (wx + nx) * dt
        uy = 0.5 * (wy + ny) * dt
        uz = 0.5 * (wz + nz) * dt
        ang2 = ux * ux + uy * uy + uz * uz
        if ang2 > 1e-16:
            ang = math.sqrt(ang2)
            cw = math.cos(0.5 * ang)
            sw = math.sin(0.5 * ang) / ang
        else:                                      # series to O(ang^4)
            cw = 1.0 - ang2 / 8.0
            sw = 0.5 - ang2 / 48.0
        bx, by, bz = sw * ux, sw * uy, sw * uz
        rw = qw * cw - qx * bx - qy * by - qz * bz
        rx_ = qw * bx + qx * cw + qy * bz - qz * by
        ry_ = qw * by - qx * bz + qy * cw + qz * bx
        rz_ = qw * bz + qx * by - qy * bx + qz * cw
        inv_n = 1.0 / math.sqrt(rw * rw + rx_ * rx_ + ry_ * ry_ + rz_ * rz_)
        rw *= inv_n
        rx_ *= inv_n
        ry_ *= inv_n
        rz_ *= inv_n
        self._qw, self._qx, self._qy, self._qz = rw, rx_, ry_, rz_

        # 5./6c. translational dynamics: thrust along the mean body z, drag, gravity
        zx = (qx * qz + qw * qy) + (rx_ * rz_ + rw * ry_)        # (b3_old + b3_new) / 2
        zy = (qy * qz - qw * qx) + (ry_ * rz_ - rw * rx_)
        zz = 1.0 - (qx * qx + qy * qy) - (rx_ * rx_ + ry_ * ry_)
        ft = Fz * inv_m
        vx, vy, vz = self._vx, self._vy, self._vz
        ax = ft * zx
        ay = ft * zy
        az = ft * zz - g
        if has_drag:
            wind = wind_W.tolist() if type(wind_W) is np.ndarray else wind_W
            avx = vx - float(wind[0])
            avy = vy - float(wind[1])
            avz = vz - float(wind[2])
            R00, R01, R02 = 1.0 - 2.0 * (qy * qy + qz * qz), 2.0 * (qx * qy - qw * qz), 2.0 * (qx * qz + qw * qy)
            R10, R11, R12 = 2.0 * (qx * qy + qw * qz), 1.0 - 2.0 * (qx * qx + qz * qz), 2.0 * (qy * qz - qw * qx)
            R20, R21, R22 = 2.0 * (qx * qz - qw * qy), 2.0 * (qy * qz + qw * qx), 1.0 - 2.0 * (qx * qx + qy * qy)
            fbx = -kdragx * (R00 * avx + R10 * avy + R20 * avz) * inv_m
            fby = -kdragy * (R01 * avx + R11 * avy + R21 * avz) * inv_m
            fbz = -kdragz * (R02 * avx + R12 * avy + R22 * avz) * inv_m
            ax += R00 * fbx + R01 * fby + R02 * fbz
            ay += R10 * fbx + R11 * fby + R12 * fbz
            az += R20 * fbx + R21 * fby + R22 * fbz
        nvx = vx + ax * dt
        nvy = vy + ay * dt
        nvz = vz + az * dt
        self._px += 0.5 * (vx + nvx) * dt
        self._py += 0.5 * (vy + nvy) * dt
        self._pz += 0.5 * (vz + nvz) * dt
        self._vx, self._vy, self._vz = nvx, nvy, nvz
        self.n_steps += 1


# --------------------------------------------------------------------------- velocity autopilot
@dataclasses.dataclass(frozen=True)
class VelocityAutopilotParams:
    """Gains and limits of the PX4-like velocity autopilot.

    Defaults are the PX4 (v1.13-v1.15) parameter defaults where PX4 has the
    same quantity, as listed in ``mc_pos_control_params.c`` /
    ``mc_att_control_params.c``.

    Attributes
    ----------
    rate_hz : float
        Rate at which :meth:`VelocityAutopilot.command` is called, Hz (> 0);
        the integrators and the yaw setpoint use ``dt = 1 / rate_hz``.
        Default 250 Hz (PX4's attitude-controller rate).
    vel_kp_xy, vel_ki_xy : float
        Horizontal velocity PI: 1/s (> 0) and 1/s^2 (>= 0). PX4
        MPC_XY_VEL_P_ACC = 1.8, MPC_XY_VEL_I_ACC = 0.4 (MPC_XY_VEL_D_ACC is
        not modelled).
    vel_kp_z, vel_ki_z : float
        Vertical velocity PI: 1/s (> 0), 1/s^2 (>= 0). PX4 MPC_Z_VEL_P_ACC =
        4.0, MPC_Z_VEL_I_ACC = 2.0.
    vel_integral_limit_xy, vel_integral_limit_z : float
        Clamp of the integrator outputs, m/s^2 (>= 0): horizontal norm and
        vertical magnitude. Invented: 3 m/s^2 each, enough to absorb a 30 %
        thrust-mapping error or a 3 m/s wind on the Iris.
    max_acc_xy : float
        Bound on the horizontal acceleration demand (norm), m/s^2 (> 0). PX4
        MPC_ACC_HOR = 3.0 (which PX4 applies in its setpoint smoothing; here it
        clamps the PI output).
    max_acc_up, max_acc_down : float
        Bounds on the vertical acceleration demand, m/s^2; up > 0, down in
        (0, g) so the demanded thrust stays positive. PX4 MPC_ACC_UP_MAX = 4,
        MPC_ACC_DOWN_MAX = 3.
    max_tilt : float
        Largest tilt of the demanded thrust from the vertical, rad, in
        (0, pi/2). PX4 MPC_TILTMAX_AIR = 45 deg.
    att_kp_rp : float
        Tilt (roll/pitch) attitude P gain, 1/s (> 0). PX4 MC_ROLL_P =
        MC_PITCH_P = 6.5.
    att_kp_yaw : float
        Yaw attitude P gain, 1/s (> 0). PX4 MC_YAW_P = 2.8.
    max_rate : tuple of 3 float
        Clip of the body-rate command (roll, pitch, yaw), rad/s (> 0). PX4
        MC_ROLLRATE_MAX = MC_PITCHRATE_MAX = 220 deg/s, MC_YAWRATE_MAX =
        200 deg/s.
    yaw_mode : str
        ``"integrate"`` (default, PX4 offboard yawspeed): a yaw setpoint is
        integrated from the yaw-rate command and tracked with ``att_kp_yaw``,
        with the yaw-rate command fed forward; it starts at the vehicle's yaw
        on the first call after :meth:`VelocityAutopilot.reset`.
        ``"rate"``: the yaw-rate command goes straight to the body z-rate
        command (no heading hold).
    """

    rate_hz: float = 250.0
    vel_kp_xy: float = 1.8
    vel_ki_xy: float = 0.4
    vel_kp_z: float = 4.0
    vel_ki_z: float = 2.0
    vel_integral_limit_xy: float = 3.0
    vel_integral_limit_z: float = 3.0
    max_acc_xy: float = 3.0
    max_acc_up: float = 4.0
    max_acc_down: float = 3.0
    max_tilt: float = math.radians(45.0)
    att_kp_rp: float = 6.5
    att_kp_yaw: float = 2.8
    max_rate: tuple = (math.radians(220.0), math.radians(220.0), math.radians(200.0))
    yaw_mode: str = "integrate"

    def __post_init__(self):
        C = "VelocityAutopilotParams"
        s = object.__setattr__
        s(self, "rate_hz", _check_scalar(C, "rate_hz", self.rate_hz, lo=0.0, lo_open=True, unit="Hz"))
        for name, unit in (("vel_kp_xy", "1/s"), ("vel_kp_z", "1/s"), ("att_kp_rp", "1/s"),
                           ("att_kp_yaw", "1/s"), ("max_acc_xy", "m/s^2"), ("max_acc_up", "m/s^2")):
            s(self, name, _check_scalar(C, name, getattr(self, name), lo=0.0, lo_open=True, unit=unit))
        for name, unit in (("vel_ki_xy", "1/s^2"), ("vel_ki_z", "1/s^2"),
                           ("vel_integral_limit_xy", "m/s^2"), ("vel_integral_limit_z", "m/s^2")):
            s(self, name, _check_scalar(C, name, getattr(self, name), lo=0.0, unit=unit))
        s(self, "max_acc_down", _check_scalar(C, "max_acc_down", self.max_acc_down, lo=0.0, lo_open=True,
                                              hi=GRAVITY, hi_open=True, unit="m/s^2"))
        s(self, "max_tilt", _check_scalar(C, "max_tilt", self.max_tilt, lo=0.0, lo_open=True,
                                          hi=math.pi / 2, hi_open=True, unit="rad"))
        s(self, "max_rate", _check_vec3(C, "max_rate", self.max_rate, lo=0.0, lo_open=True, unit="rad/s"))
        if self.yaw_mode not in ("integrate", "rate"):
            raise ValueError(f"{C}.yaw_mode must be one of 'integrate', 'rate', got {self.yaw_mode!r}")


class VelocityAutopilot:
    """PX4-like velocity controller: world velocity + yaw rate -> collective thrust + body rates.

    The interface the IBVS baselines of the paper command (Sec. V-A: "6-DOF
    velocities ... sent to the PX4"). It runs at the controller rate
    ``ap_params.rate_hz`` (call :meth:`command` once every ``1 / rate_hz``
    s); its outputs are held by the caller and fed to
    :meth:`Quadrotor.step` at the physics rate.

    Parameters
    ----------
    quad_params : QuadrotorParams
        The vehicle; only ``mass`` (gravity compensation) and the rotor thrust
        limits (clip of the output) are used -- the autopilot does **not**
        know ``thrust_map_gain``; its vertical integrator absorbs the error.
    ap_params : VelocityAutopilotParams, optional
        Gains and limits (defaults: PX4's).

    Notes
    -----
    1. Velocity PI per axis (world frame), integrators clamped, output
       limited (horizontal norm ``max_acc_xy``, vertical
       ``[-max_acc_down, max_acc_up]``): acceleration demand ``a_d``.
    2. Thrust vector ``f = m (a_d - g)`` with ``g = (0, 0, -9.81)``; tilt
       limited to ``max_tilt`` by shrinking the horizontal part (vertical
       has priority, as in PX4).
    3. Collective thrust command ``c = f . b3`` (projection on the current
       body z axis, as in geometric SE(3) control: no thrust is wasted in a
       wrong direction while the attitude converges), clipped to
       ``[0, 4 rotor_thrust_max]``.
    4. Reduced-attitude (tilt-prioritised) P control: the body-frame
       rotation vector that turns body z onto ``f / |f|`` (no yaw component)
       times ``att_kp_rp`` gives the roll and pitch rate commands.
    5. Yaw, decoupled: ``omega_z = att_kp_yaw wrap(alpha_sp - alpha) +
       yaw_rate_cmd`` (``"integrate"``; ``alpha_sp`` integrated from the
       yaw-rate command) or ``omega_z = yaw_rate_cmd`` (``"rate"``). The
       feed-forward treats the yaw rate as the body z rate (exact when
       level; the P term corrects the rest).
    6. Body-rate command clipped to ``max_rate``.
    """

    def __init__(self, quad_params: QuadrotorParams, ap_params: VelocityAutopilotParams | None = None):
        if not isinstance(quad_params, QuadrotorParams):
            raise TypeError(f"quad_params must be a QuadrotorParams, got {type(quad_params).__name__}")
        if ap_params is None:
            ap_params = VelocityAutopilotParams()
        if not isinstance(ap_params, VelocityAutopilotParams):
            raise TypeError(f"ap_params must be a VelocityAutopilotParams, got {type(ap_params).__name__}")
        self.quad_params = quad_params
        self.params = ap_params
        self.dt = 1.0 / ap_params.rate_hz
        self.reset()

    def reset(self) -> None:
        """Zero the velocity integrators and forget the yaw setpoint."""
        self._ix = self._iy = self._iz = 0.0
        self.yaw_sp = None

    @property
    def integrator(self) -> np.ndarray:
        """Velocity-integrator outputs (3,), m/s^2 (world frame)."""
        return np.array((self._ix, self._iy, self._iz))

    def command(self, v_cmd_W, yaw_rate_cmd, p, v, R, omega, dt: float | None = None):
        """One autopilot update.

        Parameters
        ----------
        v_cmd_W : array_like (3,)
            Commanded velocity in W, m/s.
        yaw_rate_cmd : float
            Commanded yaw rate, rad/s.
        p : array_like (3,)
            Position in W, m (unused: a velocity controller; kept for the
            common state signature).
        v : array_like (3,)
            Velocity in W, m/s.
        R : array_like (3, 3)
            ``R_WB``.
        omega : array_like (3,)
            Body rates, rad/s (unused by this P attitude loop; kept for the
            common state signature).
        dt : float, optional
            Time since the last call, s; default ``1 / rate_hz``.

        Returns
        -------
        c_cmd : float
            Collective thrust command, N.
        omega_cmd : ndarray (3,)
            Body-rate command, rad/s.
        """
        P = self.params
        if dt is None:
            dt = self.dt
        m = self.quad_params.mass
        vcx, vcy, vcz = _floats3(v_cmd_W)
        vx, vy, vz = _floats3(v)
        if type(R) is np.ndarray:
            R = R.tolist()
        (R00, R01, R02), (R10, R11, R12), (R20, R21, R22) = R

        # 1. velocity PI -> acceleration demand
        ex, ey, ez = vcx - vx, vcy - vy, vcz - vz
        ix = self._ix + P.vel_ki_xy * ex * dt
        iy = self._iy + P.vel_ki_xy * ey * dt
        nrm = math.hypot(ix, iy)
        if nrm > P.vel_integral_limit_xy:
            ix *= P.vel_integral_limit_xy / nrm
            iy *= P.vel_integral_limit_xy / nrm
        iz = min(max(self._iz + P.vel_ki_z * ez * dt, -P.vel_integral_limit_z), P.vel_integral_limit_z)
        self._ix, self._iy, self._iz = ix, iy, iz
        ax = P.vel_kp_xy * ex + ix
        ay = P.vel_kp_xy * ey + iy
        az = min(max(P.vel_kp_z * ez + iz, -P.max_acc_down), P.max_acc_up)
        nrm = math.hypot(ax, ay)
        if nrm > P.max_acc_xy:
            ax *= P.max_acc_xy / nrm
            ay *= P.max_acc_xy / nrm

        # 2. thrust vector, tilt limited with vertical priority
        fx, fy, fz = m * ax, m * ay, m * (az + GRAVITY)
        fxy = math.hypot(fx, fy)
        fxy_max = fz * math.tan(P.max_tilt)
        if fxy > fxy_max:
            fx *= fxy_max / fxy
            fy *= fxy_max / fxy

        # 3. collective = projection on the current body z
        c = fx * R02 + fy * R12 + fz * R22
        c = min(max(c, 0.0), 4.0 * self.quad_params.rotor_thrust_max)

        # 4. reduced attitude: rotate body z onto f / |f|
        fn = math.sqrt(fx * fx + fy * fy + fz * fz)
        bx = (R00 * fx + R10 * fy + R20 * fz) / fn     # desired thrust axis in B
        by = (R01 * fx + R11 * fy + R21 * fz) / fn
        bz = (R02 * fx + R12 * fy + R22 * fz) / fn
        sin_t = math.hypot(bx, by)                       # |e_z x b|
        if sin_t > 1e-12:
            k = math.atan2(sin_t, bz) / sin_t
            wx_c = P.att_kp_rp * (-by) * k
            wy_c = P.att_kp_rp * bx * k
        else:
            wx_c = wy_c = 0.0

        # 5. yaw
        yaw_rate_cmd = float(yaw_rate_cmd)
        if P.yaw_mode == "integrate":
            yaw = math.atan2(R10, R00)
            if self.yaw_sp is None:
                self.yaw_sp = yaw
            self.yaw_sp = _wrap_pi(self.yaw_sp + yaw_rate_cmd * dt)
            wz_c = P.att_kp_yaw * _wrap_pi(self.yaw_sp - yaw) + yaw_rate_cmd
        else:
            wz_c = yaw_rate_cmd

        # 6. clip
        mx, my, mz = P.max_rate
        wx_c = min(max(wx_c, -mx), mx)
        wy_c = min(max(wy_c, -my), my)
        wz_c = min(max(wz_c, -mz), mz)
        return c, np.array((wx_c, wy_c, wz_c))
