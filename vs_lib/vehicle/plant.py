"""The rigid-body quadrotor plant: rate loop, first-order motors, rotor drag, RK4 on the physics grid."""

from __future__ import annotations

import math

import numpy as np

from vs_lib import validation as check
from vs_lib.model.unified import GRAVITY
from vs_lib.vehicle import plant_function as PF
from vs_lib.vehicle.mixer import _mix
from vs_lib.vehicle.params import QuadrotorParams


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


#: Rotation matrix of a unit quaternion as a nested tuple (row-major); the compiled substep uses the same.
_rot_from_quat = PF.rot_from_quat


def _clip_sym(x: float, lim: float) -> float:
    """``x`` clipped to ``[-lim, lim]`` as ``if x > lim`` / ``elif x < -lim`` (a NaN passes; the compiled step's
    :func:`vs_lib.vehicle.plant_function._clip_elif`)."""
    if x > lim:
        return lim
    if x < -lim:
        return -lim
    return x


def step_floats(k: tuple, s, c_cmd, omega_cmd, wind_W) -> tuple:
    """One plant step on plain floats: the reference of the compiled step (see :class:`Quadrotor`).

    Parameters
    ----------
    k : tuple
        The plant's constants (:attr:`Quadrotor._constants`).
    s : sequence of float (N_X,)
        State in the layout of :mod:`vs_lib.vehicle.plant_function`: ``p`` (m), ``v`` (m/s),
        ``q``, ``omega`` (rad/s), rotor thrusts (N), rate integrator (rad/s^2), ``omega_prev``.
    c_cmd : float
        Commanded collective thrust, N.
    omega_cmd : array_like (3,)
        Commanded body rates, rad/s.
    wind_W : array_like (3,)
        Wind velocity in W, m/s.

    Returns
    -------
    tuple of float (N_X,)
        The state after one step of ``dt``.
    """
    px, py, pz, vx, vy, vz, qw, qx, qy, qz, wx, wy, wz, T1, T2, T3, T4, ix, iy, iz, wpx, wpy, wpz = s
    (dt, inv_dt, quarter_gain, tmin, tmax, half_range, decay, mean, a, kappa, inv4a, inv4k,
     Jx, Jy, Jz, dt_iJx, dt_iJy, dt_iJz, inv_m, g,
     kpx, kpy, kpz, kix, kiy, kiz, kdx, kdy, kdz, ilim, mrx, mry, mrz,
     neg_kdragx, neg_kdragy, neg_kdragz, has_drag) = k
    if type(omega_cmd) is np.ndarray:
        omega_cmd = omega_cmd.tolist()
    cx, cy, cz = omega_cmd
    cx = _clip_sym(float(cx), mrx)
    cy = _clip_sym(float(cy), mry)
    cz = _clip_sym(float(cz), mrz)

    # 1. rate PID -> angular acceleration demand -> torque demand
    ex, ey, ez = cx - wx, cy - wy, cz - wz
    ix = _clip_sym(ix + kix * ex * dt, ilim)
    iy = _clip_sym(iy + kiy * ey * dt, ilim)
    iz = _clip_sym(iz + kiz * ez * dt, ilim)
    mx = Jx * (kpx * ex + ix - kdx * (wx - wpx) * inv_dt)
    my = Jy * (kpy * ey + iy - kdy * (wy - wpy) * inv_dt)
    mz = Jz * (kpz * ez + iz - kdz * (wz - wpz) * inv_dt)

    # 2.-3. mixer with saturation priority roll/pitch > collective > yaw
    d1, d2, d3, d4 = _mix(quarter_gain * float(c_cmd), mx * inv4a, my * inv4a, mz * inv4k,
                          tmin, tmax, half_range)

    # 4. motor lag, exact for the held demand; wrench from the step-mean thrust
    (nT1, nT2, nT3, nT4), Fz, Mx, My, Mz = PF.motor_lag_wrench((d1, d2, d3, d4), (T1, T2, T3, T4), mean, decay,
                                                               a, kappa)

    # 6a. rotational dynamics: J w_dot = M - w x J w (explicit Euler)
    nx, ny, nz = PF.rates_step((wx, wy, wz), (Mx, My, Mz), (Jx, Jy, Jz), (dt_iJx, dt_iJy, dt_iJz))

    # 6b. attitude: q <- q (x) exp(dt * w_mid / 2)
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
    rw, rx_, ry_, rz_ = PF.quat_times(qw, qx, qy, qz, cw, sw * ux, sw * uy, sw * uz)
    inv_n = 1.0 / math.sqrt(rw * rw + rx_ * rx_ + ry_ * ry_ + rz_ * rz_)
    rw *= inv_n
    rx_ *= inv_n
    ry_ *= inv_n
    rz_ *= inv_n

    # 5./6c. translational dynamics: thrust along the mean body z, drag, gravity
    ax, ay, az = PF.thrust_accel((qw, qx, qy, qz), (rw, rx_, ry_, rz_), Fz * inv_m, g)
    if has_drag:
        wind = wind_W.tolist() if type(wind_W) is np.ndarray else wind_W
        dax, day, daz = PF.drag_accel(_rot_from_quat(qw, qx, qy, qz),
                                      (vx - float(wind[0]), vy - float(wind[1]), vz - float(wind[2])),
                                      (neg_kdragx, neg_kdragy, neg_kdragz), inv_m)
        ax += dax
        ay += day
        az += daz
    nvx = vx + ax * dt
    nvy = vy + ay * dt
    nvz = vz + az * dt
    return (px + 0.5 * (vx + nvx) * dt, py + 0.5 * (vy + nvy) * dt, pz + 0.5 * (vz + nvz) * dt,
            nvx, nvy, nvz, rw, rx_, ry_, rz_, nx, ny, nz, nT1, nT2, nT3, nT4, ix, iy, iz, wx, wy, wz)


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
    compile_step : bool or None
        Step in compiled C (:func:`vs_lib.vehicle.plant_function.substep_function`,
        the same floats as :func:`step_floats` and :func:`step_velocity`): None
        (default) when a C compiler is on the PATH, False: the Python code.

    Attributes
    ----------
    backend : str
        How :meth:`step` and :meth:`step_velocity` run: ``"compiled"``,
        ``"cached"`` (the C library, compiled now or before) or ``"python ..."``.

    Notes
    -----
    **State.** Position ``p`` (W, m), velocity ``v`` (W, m/s), attitude as a
    unit quaternion ``q = (w, x, y, z)`` of ``R_WB`` (internally: it is
    cheaper to propagate and to renormalise than a matrix; :attr:`R` and
    :attr:`psi` are computed from it), body rates ``omega`` (B, rad/s), the
    four rotor thrusts (N) and the rate-loop integrator (3, rad/s^2), plus
    the previous rate for the derivative term. They are held in one array
    (:data:`vs_lib.vehicle.plant_function.N_X`, the layout of
    :mod:`vs_lib.vehicle.plant_function`), the compiled step's input; the
    step writes the next state into a second array, and the two swap roles
    (about 2 us a step; the Python :func:`step_floats`, on plain floats,
    about 30 us).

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

    ``step`` does not validate its inputs (speed; the simulator checks the
    commands and the state): a NaN command or wind, or an infinite wind,
    propagates as NaN into the state; an infinite collective or rate command
    saturates (rotor thrust range, ``max_body_rate``) like any large one.
    Where the Python step raises (``math.cos`` of an infinite angle), the
    compiled one gives NaN, which the simulator's finite-state check catches
    at the next tick.
    """

    __slots__ = ("params", "physics_hz", "dt", "n_steps", "compile_step", "backend", "_constants",
                 "_fun", "_x", "_xs", "_u", "_k", "_a", "_ka", "_out", "_autopilot", "_calls", "_parity", "_buffers")

    def __init__(self, params: QuadrotorParams, physics_hz: float = 500.0, compile_step: bool | None = None):
        if not isinstance(params, QuadrotorParams):
            raise TypeError(f"params must be a QuadrotorParams, got {type(params).__name__}")
        hz = check.positive("Quadrotor", "physics_hz", physics_hz, unit="Hz")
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
        # Constants of the hot path, unpacked once per step from one flat tuple. Products that the
        # step's expressions form first (left to right) are formed here instead, so the floats are
        # the same: 0.25 * gain (of 0.25 * gain * c), dt / J (of dt * (1 / J) * (...)), -k_drag.
        self._constants = (dt, 1.0 / dt, 0.25 * P.thrust_map_gain, P.rotor_thrust_min, P.rotor_thrust_max,
                           0.5 * (P.rotor_thrust_max - P.rotor_thrust_min),
                           decay, mean, a, P.yaw_moment_coeff, 0.25 / a, 0.25 / P.yaw_moment_coeff,
                           Jx, Jy, Jz, dt * (1.0 / Jx), dt * (1.0 / Jy), dt * (1.0 / Jz), 1.0 / P.mass, GRAVITY,
                           *P.rate_kp, *P.rate_ki, *P.rate_kd, P.rate_integral_limit, *P.max_body_rate,
                           *(-k for k in P.drag_coeff), any(k > 0.0 for k in P.drag_coeff))
        self.compile_step = compile_step
        self._fun, self.backend = PF.substep_function(compile_step)
        self._x = np.zeros(PF.N_X)
        self._bind()
        self.reset()

    def _bind(self) -> None:
        """The state arrays and, when compiled, two buffers of the substep function: ``_xs[i] -> _xs[1 - i]``.

        ``_x`` is ``_xs[_parity]``, the current state (its values are kept);
        the inputs ``_u``, ``_a`` (its due flag 0.0 but in :meth:`step_velocity`),
        the constants ``_k``, ``_ka`` (those of the last autopilot given to
        :meth:`step_velocity`) and the output ``_out`` are bound to both buffers.
        """
        x = self._x
        self._parity = 0
        self._autopilot = None
        if self._fun is None:
            self._xs, self._calls, self._buffers = (x,), (None,), ()
            return
        self._u, self._a, self._ka, self._out = np.zeros(PF.N_U), np.zeros(PF.N_AV), np.zeros(PF.N_CA), np.zeros(PF.N_AO)
        self._k = np.array(self._constants, dtype=float)
        self._xs = (x, np.zeros(PF.N_X))
        buffers, calls = [], []
        for i in (0, 1):
            buf, call = self._fun.buffer()
            for j, arg in enumerate((self._xs[i], self._u, self._k, self._a, self._ka)):
                buf.set_arg(j, memoryview(arg))
            buf.set_res(0, memoryview(self._xs[1 - i]))
            buf.set_res(1, memoryview(self._out))
            buffers.append(buf)
            calls.append(call)
        self._buffers, self._calls = tuple(buffers), tuple(calls)

    def __getstate__(self) -> dict:
        # the CasADi buffers are not pickled, and a copy's arrays must not be the original's: bind again
        return {"params": self.params, "physics_hz": self.physics_hz, "compile_step": self.compile_step,
                "x": self._x.copy(), "n_steps": self.n_steps}

    def __setstate__(self, state: dict) -> None:
        self.__init__(state["params"], state["physics_hz"], state["compile_step"])
        self._x[:] = state["x"]
        self.n_steps = state["n_steps"]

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
            a = check.finite_array("Quadrotor.reset", name, x, (3,), what="a vector")
            vals[name] = [float(t) for t in a]
        P = self.params
        t_hover = min(max(P.weight / 4.0, P.rotor_thrust_min), P.rotor_thrust_max)
        self._x[:] = (*vals["p"], *vals["v"], *_quat_from_euler(*vals["psi"]), *vals["omega"],
                      t_hover, t_hover, t_hover, t_hover, 0.0, 0.0, 0.0, *vals["omega"])
        self.n_steps = 0

    @property
    def t(self) -> float:
        """Simulated time since :meth:`reset`, s."""
        return self.n_steps * self.dt

    @property
    def p(self) -> np.ndarray:
        """Position in W (3,), m."""
        return self._x[PF.X_P:PF.X_V].copy()

    @property
    def v(self) -> np.ndarray:
        """Velocity in W (3,), m/s."""
        return self._x[PF.X_V:PF.X_Q].copy()

    @property
    def q(self) -> np.ndarray:
        """Attitude quaternion ``(w, x, y, z)`` (4,) of ``R_WB``, scalar first."""
        return self._x[PF.X_Q:PF.X_W].copy()

    @property
    def R(self) -> np.ndarray:
        """``R_WB`` (3, 3), body to world (the entries of :func:`_rot_from_quat`)."""
        r0, r1, r2 = _rot_from_quat(*self._x[PF.X_Q:PF.X_W].tolist())
        return np.array(r0 + r1 + r2).reshape(3, 3)     # from one flat tuple: cheaper than a nested one

    @property
    def psi(self) -> np.ndarray:
        """Attitude ``(phi, beta, alpha)`` (3,), rad: :func:`vs_lib.model.geometry.euler_from_rotation` of :attr:`R`.

        The same formulas on the five entries of ``R`` it reads, taken from the
        quaternion as :attr:`R` does (so the same floats, without building the
        array).
        """
        (r00, _, _), (r10, _, _), (r20, r21, r22) = _rot_from_quat(*self._x[PF.X_Q:PF.X_W].tolist())
        beta = -math.asin(max(-1.0, min(1.0, r20)))
        return np.array((math.atan2(r21, r22), beta, math.atan2(r10, r00)))

    @property
    def omega(self) -> np.ndarray:
        """Body rates in B (3,), rad/s."""
        return self._x[PF.X_W:PF.X_T].copy()

    @property
    def rotor_thrusts(self) -> np.ndarray:
        """Produced rotor thrusts (4,), N, in the order of :data:`ROTOR_LAYOUT`."""
        return self._x[PF.X_T:PF.X_I].copy()

    @property
    def rate_integrator(self) -> np.ndarray:
        """Rate-loop integrator outputs (3,), rad/s^2."""
        return self._x[PF.X_I:PF.X_WP].copy()

    def state_vector(self) -> np.ndarray:
        """``[p, v, psi, omega]`` (12,) copy: m, m/s, rad, rad/s."""
        return np.concatenate((self.p, self.v, self.psi, self.omega))

    def state_floats(self):
        """``(p, v, R, omega)`` as plain tuples (R row-major, nested): the cheap way to feed an autopilot."""
        x = self._x.tolist()
        return (tuple(x[PF.X_P:PF.X_V]), tuple(x[PF.X_V:PF.X_Q]), _rot_from_quat(*x[PF.X_Q:PF.X_W]),
                tuple(x[PF.X_W:PF.X_T]))

    # ------------------------------------------------------------------ dynamics
    def step(self, c_cmd, omega_cmd, wind_W=(0.0, 0.0, 0.0)) -> None:
        """Advance one physics step of ``dt = 1 / physics_hz`` (see the class notes and :func:`step_floats`).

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
        call = self._calls[self._parity]
        if call is None:
            self._x[:] = step_floats(self._constants, self._x.tolist(), c_cmd, omega_cmd, wind_W)
        else:
            u = self._u
            u[PF.U_C] = c_cmd
            u[PF.U_OMEGA:PF.U_WIND] = omega_cmd
            u[PF.U_WIND:PF.N_U] = wind_W
            call()
            self._parity ^= 1
            self._x = self._xs[self._parity]
        self.n_steps += 1

    def step_velocity(self, autopilot, v_cmd_W, yaw_rate_cmd, dt: float | None = None, wind_W=(0.0, 0.0, 0.0)):
        """The autopilot's update on this plant's state, then one :meth:`step` under its command.

        What :func:`step_velocity` does with any plant, in one compiled call
        when :attr:`backend` is compiled and ``math.hypot`` is CPython
        3.10/3.11's (:data:`vs_lib.vehicle.plant_function.HYPOT_MATCHES`); the
        same floats, and the autopilot's integrators and yaw setpoint are
        updated as :meth:`~vs_lib.vehicle.autopilot.VelocityAutopilot.command`
        updates them.

        Parameters
        ----------
        autopilot : VelocityAutopilot
        v_cmd_W : array_like (3,)
            Commanded velocity in W, m/s.
        yaw_rate_cmd : float
            Commanded yaw rate, rad/s.
        dt : float, optional
            Time since the autopilot's last update, s; default ``1 / rate_hz``.
        wind_W : array_like (3,)
            Wind velocity in W, m/s, held over the step.

        Returns
        -------
        c_cmd : float
            The autopilot's collective thrust command, N.
        omega_cmd : ndarray (3,)
            Its body-rate command, rad/s.
        """
        call = self._calls[self._parity]
        if call is None or not PF.HYPOT_MATCHES:
            return step_velocity(self, autopilot, v_cmd_W, yaw_rate_cmd, dt, wind_W)
        if autopilot is not self._autopilot:
            self._ka[:] = autopilot.compiled_constants
            self._autopilot = autopilot
        if type(v_cmd_W) is np.ndarray:
            v_cmd_W = v_cmd_W.tolist()
        a = self._a
        a[:] = (1.0, *v_cmd_W, yaw_rate_cmd, autopilot.dt if dt is None else dt, *autopilot.memory())
        self._u[PF.U_WIND:PF.N_U] = wind_W
        call()
        a[0] = 0.0                                  # a plain step() uses its own command
        self._parity ^= 1
        self._x = self._xs[self._parity]
        self.n_steps += 1
        c, wx, wy, wz, ix, iy, iz, yaw_sp = self._out.tolist()
        autopilot.set_memory(ix, iy, iz, yaw_sp)
        return c, np.array((wx, wy, wz))


def step_velocity(plant, autopilot, v_cmd_W, yaw_rate_cmd, dt: float | None = None, wind_W=(0.0, 0.0, 0.0)):
    """The autopilot on any plant's true state, then one step of the plant: the reference of :meth:`Quadrotor.step_velocity`.

    ``autopilot.command(v_cmd_W, yaw_rate_cmd, *plant.state_floats(), dt)``,
    then ``plant.step(c_cmd, omega_cmd, wind_W)``; returns ``(c_cmd (N), omega_cmd (3,) rad/s)``.
    """
    qp, qv, qR, qw = plant.state_floats()
    c_cmd, omega_cmd = autopilot.command(v_cmd_W, yaw_rate_cmd, p=qp, v=qv, R=qR, omega=qw, dt=dt)
    plant.step(c_cmd, omega_cmd, wind_W)
    return c_cmd, omega_cmd

