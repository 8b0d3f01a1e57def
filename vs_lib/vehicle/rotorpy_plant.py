"""RotorPy's ``Multirotor`` behind the :class:`~vs_lib.vehicle.Plant` surface: an independent plant for the runner.

RotorPy (PyPI ``rotorpy``, checked with 3.0.0; the ``crosscheck`` extra) is
an optional dependency: this module imports it at the top, and nothing else
in ``vs_lib`` imports this module (``vs_lib.vehicle`` does not re-export
it). Use it through the runner's plant seam, with :class:`RotorPyPlant` and
:class:`RotorPyOptions` imported from here::

    sim.run(scenario, "eskf-pre-vmpc", plant=RotorPyPlant)          # default options
    sim.run(scenario, "ibvs", plant=RotorPyPlant.factory(RotorPyOptions(rtol=1e-6)))

The class itself has the :data:`~vs_lib.vehicle.PlantFactory` signature
``RotorPyPlant(vehicle, physics_hz)``.

What RotorPy integrates (``Multirotor.step(state, control, t_step)``): the
rigid body with ``scipy.integrate.solve_ivp`` (RK45) over each physics step,
a first-order lag on the rotor *speeds* with thrust ``k_eta omega_i^2``, and,
with ``aero=True``, the rotor drag (H-force) ``-omega_i k_d v_air`` per rotor
on the air-relative velocity ``v_air = R^T (v - wind)`` at the hub. The wind
is not an argument of ``step``: RotorPy reads it from the ``"wind"`` entry of
the state dict (m/s in W, held over the step, its derivative is zero), so
:meth:`RotorPyPlant.step` writes the runner's wind there before each step.
With ``aero=False`` RotorPy would ignore that entry and a wind case would
silently fly without wind; the adapter always sets ``aero=True`` and
switches off every aerodynamic term we do not model (see
:func:`rotorpy_quad_params`).

The command goes through RotorPy's ``cmd_ctbr`` abstraction (``cmd_thrust``
collective thrust in N, ``cmd_w`` body rates in rad/s): a P rate loop
``M = J k_w (omega_cmd - omega)`` evaluated once per step, then RotorPy's
allocation. What RotorPy does not do and the adapter does, as
:class:`vs_lib.vehicle.Quadrotor` does: the collective is multiplied by the
vehicle's ``thrust_map_gain`` (the paper's unknown thrust mapping) and the
body-rate command is clipped to ``max_body_rate``. Velocity commands do not
use RotorPy's ``cmd_vel`` (it fixes the heading to ``+x_W`` and cannot yaw):
the runner's own :class:`~vs_lib.vehicle.VelocityAutopilot` turns them into
thrust and rates first, as for our plant.

**The rate gain matters.** RotorPy's default ``k_w = 1`` 1/s (used when
``quad_params`` has no ``k_w``, and the value of its Hummingbird preset)
makes *every* controller fail: flown that way, all four of the paper's
controllers lose the pipe within about 7 s. The VMPC treats the body rates as
direct inputs (the paper's control model, Sec. II-C, Eq. 3) and the
autopilot's attitude loop needs a fast inner rate loop; a rate loop with a
1 s time constant is neither. (``k_w = 3`` flies, with an RMSE of ``r``
about 7 times worse.) The adapter passes the matched gain ``k_w = rate_kp``
of the vehicle (40, 40, 15 1/s on the Iris).

Remaining differences from our plant, all small on the paper's missions
(``tests/test_rotorpy_flight.py``, ``tests/test_rotorpy_agreement.py``):
RotorPy's rate loop is P only (our ``rate_ki``, ``rate_kd`` have no
counterpart), lags the rotor speed rather than the thrust, scales the rotor
drag with the rotor speed rather than holding it at its hover value, and
clips each rotor speed on its own rather than with our mixer's roll/pitch
priority. Each RotorPy step also draws its (zero) motor noise from numpy's
*global* random generator: the mission's results do not depend on it (the
runner seeds its own generators) but the global stream advances. An RK45
step costs about 1 ms of CPU per 2 ms physics step (0.9 ms measured on an
idle core, 2-4 ms on a busy shared one), some hundred times our plant's.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np
from rotorpy.vehicles import multirotor

from vs_lib import validation as check
from vs_lib.model.geometry import euler_from_rotation
from vs_lib.vehicle.params import ROTOR_YAW_SIGN, QuadrotorParams
from vs_lib.vehicle.plant import _quat_from_euler, _rot_from_quat
from vs_lib.vehicle.protocol import PlantFactory

#: Thrust coefficient of the Iris's motors, N/(rad/s)^2 (PX4 Gazebo ``motorConstant``).
IRIS_K_ETA = 5.84e-6

#: RotorPy's body-rate gain when ``quad_params`` has none (and its Hummingbird preset's), 1/s:
#: far too slow for the controllers here (see the module docstring).
ROTORPY_DEFAULT_K_W = 1.0


@dataclasses.dataclass(frozen=True)
class RotorPyOptions:
    """Options of the RotorPy adapter that are not properties of the vehicle.

    Attributes
    ----------
    k_eta : float
        Rotor thrust coefficient, N/(rad/s)^2 (> 0): the thrust of a rotor
        is ``k_eta omega^2``. It sets the rotor speeds (hover, maximum), on
        which RotorPy's speed lag and rotor drag act; default the Iris's
        5.84e-6 (maximum speed 1100 rad/s for the Iris's 7.07 N).
    rtol : float
        Relative tolerance of RotorPy's RK45 step, dimensionless, in
        (0, 0.1]; default 1e-3 (scipy's default).
    atol : float
        Absolute tolerance of the RK45 step, in the units of each state
        component (m, m/s, quaternion, rad/s, rad/s of rotor speed), (> 0);
        default 1e-6 (scipy's default).
    """

    k_eta: float = IRIS_K_ETA
    rtol: float = 1e-3
    atol: float = 1e-6

    def __post_init__(self):
        C = "RotorPyOptions"
        s = object.__setattr__
        s(self, "k_eta", check.positive(C, "k_eta", self.k_eta, unit="N/(rad/s)^2"))
        s(self, "rtol", check.real(C, "rtol", self.rtol, low=0.0, low_open=True, high=0.1, unit="(-)"))
        s(self, "atol", check.positive(C, "atol", self.atol, unit="(state units)"))


def _hover_rotor_speed(vehicle: QuadrotorParams, k_eta: float) -> float:
    """Rotor speed at which four rotors carry the weight, rad/s (limited to the rotor range)."""
    t_hover = min(max(vehicle.weight / 4.0, vehicle.rotor_thrust_min), vehicle.rotor_thrust_max)
    return math.sqrt(t_hover / k_eta)


def rotorpy_quad_params(vehicle: QuadrotorParams, k_eta: float = IRIS_K_ETA, rotor_drag: bool = True) -> dict:
    """RotorPy ``quad_params`` for one of our vehicles (in the style of ``rotorpy.vehicles.hummingbird_params``).

    Parameters
    ----------
    vehicle : QuadrotorParams
        The vehicle. Its ``motor_tau`` must be > 0 (RotorPy divides by it)
        and its in-plane drag equal on x and y (RotorPy has one ``k_d``).
    k_eta : float
        Rotor thrust coefficient, N/(rad/s)^2 (> 0).
    rotor_drag : bool
        True: RotorPy's rotor drag matched to ``vehicle.drag_coeff``; False:
        ``k_d = k_z = 0`` (for ``aero=False`` comparisons).

    Returns
    -------
    dict
        The mapping, key by key:

        * ``mass`` (kg), ``Ixx, Iyy, Izz`` (kg m^2) as is, products of inertia 0;
        * ``rotor_pos`` (m) from ``vehicle.rotor_positions`` and
          ``rotor_directions`` from :data:`~vs_lib.vehicle.ROTOR_YAW_SIGN`
          (the layout of RotorPy's own ``px4_sihsim_quadx_params``);
        * ``k_eta``; ``rotor_speed_min/max = sqrt(rotor_thrust_min/max / k_eta)``
          (rad/s; 0 and 1100 for the Iris); ``k_m = yaw_moment_coeff * k_eta``
          (N m/(rad/s)^2);
        * ``tau_m = motor_tau`` (s): a lag on the speed equals a lag on the
          thrust to first order around hover (``dT = 2 k_eta omega d omega``);
        * ``k_d = drag_coeff[0] / (4 omega_hover)`` and
          ``k_z = drag_coeff[2] / (4 omega_hover)`` (kg/rad), so that at hover
          the four rotors' drag equals ours (0.556 N/(m/s) in x and y on the Iris);
        * switched off because we do not model them: parasitic frame drag
          ``c_Dx, c_Dy, c_Dz``, translational lift ``k_h``, blade flapping
          ``k_flap``, motor noise;
        * ``k_w = rate_kp`` (1/s, per axis): **not** RotorPy's default 1
          (:data:`ROTORPY_DEFAULT_K_W`), with which every controller fails
          (see the module docstring).

    Raises
    ------
    TypeError
        If ``vehicle`` is not a :class:`QuadrotorParams`.
    ValueError
        If ``k_eta`` is not positive and finite, ``motor_tau`` is 0, or
        ``drag_coeff[0] != drag_coeff[1]``.
    """
    if not isinstance(vehicle, QuadrotorParams):
        raise TypeError(f"rotorpy_quad_params: vehicle must be a QuadrotorParams, got {type(vehicle).__name__}")
    k_eta = check.positive("rotorpy_quad_params", "k_eta", k_eta, unit="N/(rad/s)^2")
    if not vehicle.motor_tau > 0.0:
        raise ValueError(f"rotorpy_quad_params: vehicle.motor_tau must be in (0, 1] s (RotorPy's motor model "
                         f"divides by it), got {vehicle.motor_tau!r} s")
    kx, ky, kz = vehicle.drag_coeff
    if kx != ky:
        raise ValueError(f"rotorpy_quad_params: vehicle.drag_coeff must have equal x and y entries (RotorPy has "
                         f"a single in-plane rotor-drag coefficient k_d), got {vehicle.drag_coeff!r} N/(m/s)")
    w_hover = _hover_rotor_speed(vehicle, k_eta)
    pos = vehicle.rotor_positions
    Ixx, Iyy, Izz = vehicle.inertia
    return {
        "mass": vehicle.mass,
        "Ixx": Ixx, "Iyy": Iyy, "Izz": Izz,
        "Ixy": 0.0, "Ixz": 0.0, "Iyz": 0.0,
        "num_rotors": len(pos),
        "rotor_pos": {f"r{i + 1}": pos[i] for i in range(len(pos))},
        "rotor_directions": np.array(ROTOR_YAW_SIGN),
        "rI": np.zeros(3),
        "c_Dx": 0.0, "c_Dy": 0.0, "c_Dz": 0.0,
        "k_eta": k_eta,
        "k_m": vehicle.yaw_moment_coeff * k_eta,
        "k_d": kx / (4.0 * w_hover) if rotor_drag else 0.0,
        "k_z": kz / (4.0 * w_hover) if rotor_drag else 0.0,
        "k_h": 0.0,
        "k_flap": 0.0,
        "tau_m": vehicle.motor_tau,
        "rotor_speed_min": math.sqrt(vehicle.rotor_thrust_min / k_eta),
        "rotor_speed_max": math.sqrt(vehicle.rotor_thrust_max / k_eta),
        "motor_noise_std": 0.0,
        "k_w": np.array(vehicle.rate_kp),
    }


class RotorPyPlant:
    """RotorPy's ``Multirotor`` (``cmd_ctbr``, rotor drag on) as a :class:`~vs_lib.vehicle.Plant`.

    Parameters
    ----------
    vehicle : QuadrotorParams
        Vehicle; mapped by :func:`rotorpy_quad_params` (``k_w = rate_kp``).
    physics_hz : float
        Physics rate, Hz (> 0, and ``>= 2 max(rate_kp)`` as for
        :class:`~vs_lib.vehicle.Quadrotor`: RotorPy evaluates its rate loop
        once per step).
    options : RotorPyOptions, optional
        Thrust coefficient and integrator tolerances.

    Attributes
    ----------
    vehicle : QuadrotorParams
    physics_hz : float
        Hz.
    dt : float
        Physics step ``1 / physics_hz``, s.
    options : RotorPyOptions
    quad_params : dict
        What RotorPy was given (:func:`rotorpy_quad_params`).
    multirotor : rotorpy.vehicles.multirotor.Multirotor
        The wrapped RotorPy vehicle.
    n_steps : int
        Physics steps since :meth:`reset`.

    Notes
    -----
    See the module docstring for what RotorPy models, what the adapter adds
    (thrust-map gain, body-rate clip, wind through the state dict) and why
    ``k_w`` must be the matched rate gain. RotorPy's quaternions are
    ``[x, y, z, w]`` (scalar last); ours are ``(w, x, y, z)``. Each physics
    step is first tried as a single RK45 step (``first_step = dt``; the
    error control shrinks it if the tolerances ask): seven evaluations of
    RotorPy's state derivative instead of eight with scipy's initial-step
    guess.
    """

    def __init__(self, vehicle: QuadrotorParams, physics_hz: float = 500.0, options: RotorPyOptions | None = None):
        if options is None:
            options = RotorPyOptions()
        if not isinstance(options, RotorPyOptions):
            raise TypeError(f"RotorPyPlant.options must be a RotorPyOptions or None, got {type(options).__name__}")
        self.quad_params = rotorpy_quad_params(vehicle, options.k_eta, rotor_drag=True)
        hz = check.positive("RotorPyPlant", "physics_hz", physics_hz, unit="Hz")
        kp_max = max(vehicle.rate_kp)
        if kp_max / hz > 0.5:
            raise ValueError(f"RotorPyPlant.physics_hz must be >= 2 max(rate_kp) = {2 * kp_max:g} Hz for RotorPy's "
                             f"once-per-step rate loop, got {hz:g} Hz")
        self.vehicle = vehicle
        self.physics_hz = hz
        self.dt = 1.0 / hz
        self.options = options
        self._gain = vehicle.thrust_map_gain
        self._max_rate = np.array(vehicle.max_body_rate)
        self._w_hover = _hover_rotor_speed(vehicle, options.k_eta)
        self.multirotor = multirotor.Multirotor(
            self.quad_params, initial_state=self._state_dict(np.zeros(3), np.zeros(3), (0.0, 0.0, 0.0, 1.0),
                                                             np.zeros(3)),
            control_abstraction="cmd_ctbr", aero=True, enable_ground=False,
            integrator_kwargs={"method": "RK45", "rtol": options.rtol, "atol": options.atol,
                               "first_step": self.dt})
        self.reset()

    @classmethod
    def factory(cls, options: RotorPyOptions | None = None) -> PlantFactory:
        """A :data:`~vs_lib.vehicle.PlantFactory` ``(vehicle, physics_hz) -> RotorPyPlant`` with these options.

        Parameters
        ----------
        options : RotorPyOptions, optional
            Default ``RotorPyOptions()``.

        Returns
        -------
        callable
            For ``vs_lib.sim.run(..., plant=...)``.
        """
        if options is None:
            options = RotorPyOptions()
        if not isinstance(options, RotorPyOptions):
            raise TypeError(f"RotorPyPlant.factory: options must be a RotorPyOptions or None, "
                            f"got {type(options).__name__}")
        return functools.partial(cls, options=options)

    # ------------------------------------------------------------------ state
    def _state_dict(self, p, v, q_xyzw, omega) -> dict:
        """A RotorPy state dict; rotors at hover, no wind."""
        return {"x": np.array(p, dtype=float), "v": np.array(v, dtype=float),
                "q": np.array(q_xyzw, dtype=float), "w": np.array(omega, dtype=float),
                "wind": np.zeros(3), "rotor_speeds": np.full(self.quad_params["num_rotors"], self._w_hover)}

    def reset(self, p=(0.0, 0.0, 0.0), v=(0.0, 0.0, 0.0), psi=(0.0, 0.0, 0.0), omega=(0.0, 0.0, 0.0)) -> None:
        """Set the state; rotor speeds at hover (``k_eta omega^2 = m g / 4``), no wind.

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
        where = "RotorPyPlant.reset"
        p = check.finite_array(where, "p", p, (3,), what="a position in m")
        v = check.finite_array(where, "v", v, (3,), what="a velocity in m/s")
        psi = check.finite_array(where, "psi", psi, (3,), what="Euler angles in rad")
        omega = check.finite_array(where, "omega", omega, (3,), what="body rates in rad/s")
        qw, qx, qy, qz = _quat_from_euler(*psi.tolist())
        self._state = self._state_dict(p, v, (qx, qy, qz, qw), omega)      # RotorPy: [x, y, z, w]
        self.n_steps = 0

    @property
    def t(self) -> float:
        """Simulated time since :meth:`reset`, s."""
        return self.n_steps * self.dt

    @property
    def p(self) -> np.ndarray:
        """Position in W (3,), m."""
        return self._state["x"].copy()

    @property
    def v(self) -> np.ndarray:
        """Velocity in W (3,), m/s."""
        return self._state["v"].copy()

    @property
    def q(self) -> np.ndarray:
        """Attitude quaternion ``(w, x, y, z)`` (4,) of ``R_WB``, scalar first (converted from RotorPy's order)."""
        qx, qy, qz, qw = self._state["q"]
        return np.array((qw, qx, qy, qz))

    @property
    def R(self) -> np.ndarray:
        """``R_WB`` (3, 3), body to world."""
        return np.array(self._rot())

    @property
    def psi(self) -> np.ndarray:
        """Attitude ``(phi, beta, alpha)`` (3,), rad (ZYX)."""
        return euler_from_rotation(self.R)

    @property
    def omega(self) -> np.ndarray:
        """Body rates in B (3,), rad/s."""
        return self._state["w"].copy()

    @property
    def rotor_speeds(self) -> np.ndarray:
        """Rotor speeds (4,), rad/s, in the order of :data:`~vs_lib.vehicle.ROTOR_LAYOUT`."""
        return self._state["rotor_speeds"].copy()

    def _rot(self):
        qx, qy, qz, qw = self._state["q"].tolist()
        return _rot_from_quat(qw, qx, qy, qz)

    def state_floats(self) -> tuple:
        """``(p, v, R, omega)`` as plain tuples (``R`` row-major, nested), for the autopilot."""
        s = self._state
        return tuple(s["x"].tolist()), tuple(s["v"].tolist()), self._rot(), tuple(s["w"].tolist())

    # ------------------------------------------------------------------ dynamics
    def step(self, c_cmd: float, omega_cmd, wind_W=(0.0, 0.0, 0.0)) -> None:
        """Advance one physics step of ``dt = 1 / physics_hz`` with RotorPy's RK45.

        Parameters
        ----------
        c_cmd : float
            Commanded collective thrust, N; RotorPy gets
            ``thrust_map_gain * c_cmd`` (each rotor then limited to its speed range).
        omega_cmd : array_like (3,)
            Commanded body rates, rad/s, clipped to ``max_body_rate``.
        wind_W : array_like (3,)
            Wind velocity in W, m/s, held over the step (RotorPy's state ``"wind"``).

        Raises
        ------
        ValueError
            If a command or the wind is not finite (RotorPy's integrator would
            not stop on NaN).
        """
        where = "RotorPyPlant.step"
        c = check.real(where, "c_cmd", c_cmd, unit="N")
        w_cmd = np.clip(check.finite_array(where, "omega_cmd", omega_cmd, (3,), what="body rates in rad/s"),
                        -self._max_rate, self._max_rate)
        state = self._state
        state["wind"] = check.finite_array(where, "wind_W", wind_W, (3,), what="a wind velocity in m/s")
        control = {"cmd_thrust": self._gain * c, "cmd_w": w_cmd}
        self._state = self.multirotor.step(state, control, self.dt)
        self.n_steps += 1

