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
  ``R_WB = Rz(alpha) Ry(beta) Rx(phi)`` (:func:`vs_lib.model.geometry.rotation_wb`).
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

from vs_lib import validation as check
from vs_lib.model.unified import GRAVITY

#: Rotor positions in B (4, 3) per unit of ``arm_length / sqrt(2)``, see the module docstring.
ROTOR_LAYOUT = ((1.0, -1.0, 0.0), (-1.0, 1.0, 0.0), (1.0, 1.0, 0.0), (-1.0, -1.0, 0.0))


#: Sign of each rotor's drag torque about body +z (+1: rotor spins CW seen from above).
ROTOR_YAW_SIGN = (-1.0, -1.0, 1.0, 1.0)


# --------------------------------------------------------------------------- conversion helpers
def _floats3(x):
    """Three plain Python floats from a sequence or ndarray (fast path for tuples/lists)."""
    if type(x) is np.ndarray:
        x = x.tolist()
    a, b, c = x
    return float(a), float(b), float(c)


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
        s(self, "mass", check.positive(C, "mass", self.mass, unit="kg"))
        J = check.vector(C, "inertia", self.inertia, low=0.0, low_open=True, unit="kg m^2")
        for i, name in enumerate(("Ixx", "Iyy", "Izz")):
            if J[i] > J[(i + 1) % 3] + J[(i + 2) % 3] * (1 + 1e-12):
                raise ValueError(f"{C}.inertia: {name} = {J[i]:g} kg m^2 exceeds the sum of the other two "
                                 f"principal moments (triangle inequality of a rigid body), got {J}")
        s(self, "inertia", J)
        s(self, "arm_length", check.positive(C, "arm_length", self.arm_length, unit="m"))
        tmin = check.nonnegative(C, "rotor_thrust_min", self.rotor_thrust_min, unit="N")
        tmax = check.positive(C, "rotor_thrust_max", self.rotor_thrust_max, unit="N")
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
        s(self, "motor_tau", check.real(C, "motor_tau", self.motor_tau, low=0.0, high=1.0, unit="s"))
        s(self, "yaw_moment_coeff", check.real(C, "yaw_moment_coeff", self.yaw_moment_coeff,
                                               low=0.0, low_open=True, high=1.0, unit="m"))
        s(self, "drag_coeff", check.vector(C, "drag_coeff", self.drag_coeff, low=0.0, unit="N/(m/s)"))
        s(self, "rate_kp", check.vector(C, "rate_kp", self.rate_kp, low=0.0, low_open=True, unit="1/s"))
        s(self, "rate_ki", check.vector(C, "rate_ki", self.rate_ki, low=0.0, unit="1/s^2"))
        s(self, "rate_kd", check.vector(C, "rate_kd", self.rate_kd, low=0.0, high=1.0, high_open=True, unit="(-)"))
        s(self, "rate_integral_limit", check.nonnegative(C, "rate_integral_limit", self.rate_integral_limit,
                                                         unit="rad/s^2"))
        s(self, "max_body_rate", check.vector(C, "max_body_rate", self.max_body_rate, low=0.0, low_open=True,
                                              unit="rad/s"))
        s(self, "thrust_map_gain", check.real(C, "thrust_map_gain", self.thrust_map_gain,
                                              low=0.0, low_open=True, high=2.0, unit="(-)"))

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
