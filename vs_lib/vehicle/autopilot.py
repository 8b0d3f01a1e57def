"""The PX4-like velocity autopilot: a velocity command to collective thrust and body rates, on the measured state."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from vs_lib import validation as check
from vs_lib.model.unified import GRAVITY
from vs_lib.vehicle.params import QuadrotorParams, _floats3
from vs_lib.vehicle.plant import _wrap_pi

#: Smallest vertical acceleration the thrust vector keeps (gravity included), m/s^2: 0.1 g.
_MIN_LIFT = 0.1 * GRAVITY


def _clip(x: float, lo: float, hi: float) -> float:
    """``min(max(x, lo), hi)`` for floats, with the same result in every case (ties, NaN) and less cost."""
    if lo > x:
        x = lo
    if hi < x:
        x = hi
    return x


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
        vertical magnitude. Invented: 5 m/s^2 each, enough for a thrust map
        from 0.66 up (1 / (1 - 5/g)) and a steady wind of about 13 m/s on the
        Iris (its drag is 0.37 (m/s^2)/(m/s)); the integrators are added after
        the bounds below, as PX4's hover-thrust estimate is.
    max_acc_xy : float
        Bound on the proportional horizontal acceleration demand (norm), m/s^2
        (> 0). PX4 MPC_ACC_HOR = 3.0 (which PX4 applies in its setpoint
        smoothing; here it clamps the P part of the PI output).
    max_acc_up, max_acc_down : float
        Bounds on the proportional vertical acceleration demand, m/s^2; up > 0,
        down in (0, g). PX4 MPC_ACC_UP_MAX = 4, MPC_ACC_DOWN_MAX = 3. The
        demanded vertical force is kept at 0.1 m g or more.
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
    vel_integral_limit_xy: float = 5.0
    vel_integral_limit_z: float = 5.0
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
        s(self, "rate_hz", check.positive(C, "rate_hz", self.rate_hz, unit="Hz"))
        for name, unit in (("vel_kp_xy", "1/s"), ("vel_kp_z", "1/s"), ("att_kp_rp", "1/s"),
                           ("att_kp_yaw", "1/s"), ("max_acc_xy", "m/s^2"), ("max_acc_up", "m/s^2")):
            s(self, name, check.positive(C, name, getattr(self, name), unit=unit))
        for name, unit in (("vel_ki_xy", "1/s^2"), ("vel_ki_z", "1/s^2"),
                           ("vel_integral_limit_xy", "m/s^2"), ("vel_integral_limit_z", "m/s^2")):
            s(self, name, check.nonnegative(C, name, getattr(self, name), unit=unit))
        s(self, "max_acc_down", check.real(C, "max_acc_down", self.max_acc_down, low=0.0, low_open=True,
                                           high=GRAVITY, high_open=True, unit="m/s^2"))
        s(self, "max_tilt", check.real(C, "max_tilt", self.max_tilt, low=0.0, low_open=True,
                                       high=math.pi / 2, high_open=True, unit="rad"))
        s(self, "max_rate", check.vector(C, "max_rate", self.max_rate, low=0.0, low_open=True, unit="rad/s"))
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
        P = ap_params
        # constants of the hot path, unpacked once into a flat tuple (command runs at 250 Hz)
        self._constants = (quad_params.mass, P.vel_kp_xy, P.vel_ki_xy, P.vel_kp_z, P.vel_ki_z,
                           P.vel_integral_limit_xy, P.vel_integral_limit_z, P.max_acc_xy, P.max_acc_up,
                           P.max_acc_down, math.tan(P.max_tilt), 4.0 * quad_params.rotor_thrust_max,
                           P.att_kp_rp, P.att_kp_yaw, P.yaw_mode == "integrate", *P.max_rate)
        self.reset()

    def reset(self) -> None:
        """Zero the velocity integrators and forget the yaw setpoint."""
        self._ix = self._iy = self._iz = 0.0
        self.yaw_sp = None

    def memory(self) -> tuple:
        """``(ix, iy, iz, yaw_sp, has_yaw_sp)`` as floats: the integrators (m/s^2), the yaw setpoint (rad, 0.0 if none), 1.0 or 0.0.

        With :meth:`set_memory` and :attr:`compiled_constants`, what
        :meth:`vs_lib.vehicle.plant.Quadrotor.step_velocity` runs this autopilot's
        compiled copy (:func:`vs_lib.vehicle.plant_function.autopilot_expr`) on.
        """
        sp = self.yaw_sp
        return self._ix, self._iy, self._iz, 0.0 if sp is None else sp, 0.0 if sp is None else 1.0

    def set_memory(self, ix: float, iy: float, iz: float, yaw_sp: float) -> None:
        """Set the integrators (m/s^2) and, in the ``"integrate"`` yaw mode, the yaw setpoint (rad) after a compiled update."""
        self._ix, self._iy, self._iz = ix, iy, iz
        if self.params.yaw_mode == "integrate":     # the setpoint is kept (None in "rate" mode)
            self.yaw_sp = yaw_sp

    @property
    def compiled_constants(self) -> tuple:
        """The constants of :meth:`command` then gravity and the smallest lift (m/s^2), as the compiled copy takes them."""
        return (*self._constants, GRAVITY, _MIN_LIFT)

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
        (m, kp_xy, ki_xy, kp_z, ki_z, ilim_xy, ilim_z, acc_xy, acc_up, acc_down, tan_tilt, c_max,
         kp_rp, kp_yaw, integrate_yaw, max_rx, max_ry, max_rz) = self._constants
        if dt is None:
            dt = self.dt
        vcx, vcy, vcz = _floats3(v_cmd_W)
        vx, vy, vz = _floats3(v)
        if type(R) is np.ndarray:
            R = R.tolist()
        (R00, R01, R02), (R10, R11, R12), (R20, R21, R22) = R

        # 1. velocity PI -> acceleration demand
        ex, ey, ez = vcx - vx, vcy - vy, vcz - vz
        ix = self._ix + ki_xy * ex * dt
        iy = self._iy + ki_xy * ey * dt
        nrm = math.hypot(ix, iy)
        if nrm > ilim_xy:
            ix *= ilim_xy / nrm
            iy *= ilim_xy / nrm
        iz = _clip(self._iz + ki_z * ez * dt, -ilim_z, ilim_z)
        self._ix, self._iy, self._iz = ix, iy, iz
        # The bounds apply to the proportional demand; the integrators (the wind's and the thrust
        # map's steady share, PX4's hover-thrust estimate) add on top, bounded by their own limits,
        # so that a velocity hold can carry a steady 8 m/s wind or a thrust map of 0.7.
        ax = kp_xy * ex
        ay = kp_xy * ey
        nrm = math.hypot(ax, ay)
        if nrm > acc_xy:
            ax *= acc_xy / nrm
            ay *= acc_xy / nrm
        ax += ix
        ay += iy
        az = _clip(kp_z * ez, -acc_down, acc_up) + iz

        # 2. thrust vector, tilt limited with vertical priority
        lift = az + GRAVITY
        fx, fy, fz = m * ax, m * ay, m * (_MIN_LIFT if _MIN_LIFT > lift else lift)   # max(lift, 0.1 g)
        fxy = math.hypot(fx, fy)
        fxy_max = fz * tan_tilt
        if fxy > fxy_max:
            fx *= fxy_max / fxy
            fy *= fxy_max / fxy

        # 3. collective = projection on the current body z
        c = _clip(fx * R02 + fy * R12 + fz * R22, 0.0, c_max)

        # 4. reduced attitude: rotate body z onto f / |f|
        fn = math.sqrt(fx * fx + fy * fy + fz * fz)
        bx = (R00 * fx + R10 * fy + R20 * fz) / fn     # desired thrust axis in B
        by = (R01 * fx + R11 * fy + R21 * fz) / fn
        bz = (R02 * fx + R12 * fy + R22 * fz) / fn
        sin_t = math.hypot(bx, by)                       # |e_z x b|
        if sin_t > 1e-12:
            k = math.atan2(sin_t, bz) / sin_t
            wx_c = kp_rp * (-by) * k
            wy_c = kp_rp * bx * k
        else:
            wx_c = wy_c = 0.0

        # 5. yaw
        yaw_rate_cmd = float(yaw_rate_cmd)
        if integrate_yaw:
            yaw = math.atan2(R10, R00)
            if self.yaw_sp is None:
                self.yaw_sp = yaw
            self.yaw_sp = _wrap_pi(self.yaw_sp + yaw_rate_cmd * dt)
            wz_c = kp_yaw * _wrap_pi(self.yaw_sp - yaw) + yaw_rate_cmd
        else:
            wz_c = yaw_rate_cmd

        # 6. clip
        return c, np.array((_clip(wx_c, -max_rx, max_rx), _clip(wy_c, -max_ry, max_ry),
                            _clip(wz_c, -max_rz, max_rz)))
