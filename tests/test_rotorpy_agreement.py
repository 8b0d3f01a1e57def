"""Our plant against RotorPy's ``Multirotor``: an independent implementation of the same physics.

RotorPy (https://github.com/spencerfolk/rotorpy, PyPI ``rotorpy`` 3.0.0)
integrates the rigid body with ``scipy.integrate.solve_ivp`` (RK45, here at
rtol 1e-9) over each step, with a first-order lag on the rotor *speeds* and
thrust ``k_eta omega^2``. Its ``cmd_ctbr`` abstraction (collective thrust +
body rates) runs a P rate loop ``M = J k_w (omega_cmd - omega)`` once per
step and allocates through the inverse of its allocation matrix.

Mapping (``QuadrotorParams.iris()`` -> RotorPy ``quad_params``, by
:func:`vs_lib.vehicle.rotorpy_plant.rotorpy_quad_params`):

* mass, ``Ixx, Iyy, Izz`` as is, products of inertia 0;
* rotor positions and yaw signs from :data:`vs_lib.vehicle.params.ROTOR_LAYOUT` /
  :data:`~vs_lib.vehicle.params.ROTOR_YAW_SIGN` (the layout of RotorPy's own
  ``px4_sihsim_quadx_params``);
* ``k_eta`` = 5.84e-6 N/(rad/s)^2 (the Iris motorConstant),
  ``rotor_speed_max = sqrt(rotor_thrust_max / k_eta)`` (= 1100 rad/s),
  ``k_m = yaw_moment_coeff * k_eta``;
* ``tau_m = motor_tau``: a lag on speed equals a lag on thrust to first
  order around hover (``dT = 2 k_eta omega d omega``);
* ``k_w = rate_kp`` (per axis), and our ``rate_ki = rate_kd = 0`` so both
  rate loops are the same P law without gyroscopic compensation.

Switched off in RotorPy because we do not model it: parasitic (quadratic)
frame drag ``c_D*`` = 0, translational lift ``k_h`` = 0, blade flapping
``k_flap`` = 0, induced-inflow drag ``k_z`` = 0 (the Iris preset has no axial
drag either), motor noise 0, ground contact off. In the first two tests
``aero=False`` (no rotor drag, no wind); the third switches on RotorPy's
rotor drag (H-force ``-omega_i k_d v_air`` per rotor) with ``k_d`` chosen so
that at hover it equals our ``drag_coeff``, and a 2 m/s wind.

Command sequence (held for each 2 ms step): 1 s hover at ``c = m g``; a
roll-rate doublet +0.5 rad/s for 0.3 s then -0.5 rad/s for 0.3 s; at
t = 2 s a +10 % thrust step for 1 s; compared up to t = 3.2 s.

Tolerances and why: the two plants differ by design in two places, and
the tolerances are about twice the differences these cause.

1. Motor lag on thrust (ours) vs on speed (RotorPy). For a thrust change
   ``dT`` the speed lag delivers ``k_eta tau d_omega^2 / 2`` less impulse per
   rotor per switch (``d_omega = dT / (2 k_eta omega)``). The doublet
   commands about +-0.8 N per rotor, then a +-1.6 N reversal; with the rate
   loop's transients this sums to ~6e-3 N s, i.e. ~4-5 mm/s of vertical
   velocity and ~1 cm of height after 3 s, and ~1e-4 rad of roll angle.
   Hence 2 cm / 1 cm/s / 5e-4 rad / 1e-2 rad/s. The second test shrinks the
   lag to 1 ms in both and the tolerances tighten tenfold. Measured while
   writing this test (max over the run, tau = 12.5 ms / 1 ms / 0.1 ms):
   height 9.5 mm / 0.77 mm / 0.078 mm, vertical velocity 5.2 / 0.42 /
   0.042 mm/s, roll 1.5e-4 / 1.9e-5 / 3.7e-6 rad -- proportional to tau, as
   the impulse formula says, and unchanged when our physics rate is raised
   to 1 or 2 kHz: our integration error is below the 0.1 mm level, the
   residual is the lag model.
2. Rotor drag constant (ours) vs proportional to the rotor speed
   (RotorPy, and PX4's Gazebo motor model): in the thrust step the rotors
   spin ~5 % faster, so RotorPy's drag is ~5 % larger at an airspeed of
   ~1 m/s: ~0.02 m/s^2 for 1 s, ~2 cm/s and ~1.5 cm. Hence 3 cm / 3 cm/s
   in the third test.
"""

from __future__ import annotations

import math

import numpy as np
from rotorpy.vehicles import multirotor
from scipy.spatial.transform import Rotation

from vs_lib.model.geometry import euler_from_rotation
from vs_lib.vehicle.params import QuadrotorParams
from vs_lib.vehicle.plant import Quadrotor
from vs_lib.vehicle.rotorpy_plant import IRIS_K_ETA, rotorpy_quad_params

HZ = 500.0
DT = 1.0 / HZ
K_ETA = IRIS_K_ETA       # Iris motorConstant, N/(rad/s)^2
T_END = 3.2


def _command(t: float, weight: float):
    c, w = weight, (0.0, 0.0, 0.0)
    if 1.0 <= t < 1.3:
        w = (0.5, 0.0, 0.0)
    elif 1.3 <= t < 1.6:
        w = (-0.5, 0.0, 0.0)
    if 2.0 <= t < 3.0:
        c = 1.1 * weight
    return c, w


def _fly_both(P: QuadrotorParams, rotor_drag: bool, wind=(0.0, 0.0, 0.0)):
    """Rows (p, v, psi, omega) (n, 12) of our plant and of RotorPy under the same commands."""
    w_hover = math.sqrt(P.weight / 4 / K_ETA)
    x0 = {"x": np.zeros(3), "v": np.zeros(3), "q": np.array([0.0, 0.0, 0.0, 1.0]), "w": np.zeros(3),
          "wind": np.array(wind, dtype=float), "rotor_speeds": np.full(4, w_hover)}
    rp = multirotor.Multirotor(rotorpy_quad_params(P, K_ETA, rotor_drag), initial_state=x0,
                               control_abstraction="cmd_ctbr", aero=rotor_drag, enable_ground=False,
                               integrator_kwargs={"method": "RK45", "rtol": 1e-9, "atol": 1e-11})
    ours = Quadrotor(P, HZ)
    state = {k: np.array(v, dtype=float) for k, v in x0.items()}
    a, b, speeds = [], [], []
    for k in range(int(round(T_END * HZ))):
        c, w = _command(k * DT, P.weight)
        ours.step(c, w, wind)
        state["wind"] = np.array(wind, dtype=float)      # RotorPy reads the wind from the state
        state = rp.step(state, {"cmd_thrust": c, "cmd_w": np.array(w)}, DT)
        a.append(ours.state_vector())
        R = Rotation.from_quat(state["q"]).as_matrix()  # RotorPy quaternions are [x, y, z, w]
        b.append(np.concatenate((state["x"], state["v"], euler_from_rotation(R), state["w"])))
        speeds.append(state["rotor_speeds"])
    # no rotor may saturate: RotorPy clips speeds without our allocation priority
    speeds = np.array(speeds)
    assert 0.0 < speeds.min() and speeds.max() < 0.95 * rp.rotor_speed_max
    return np.array(a), np.array(b)


def _max_errors(a, b):
    d = np.abs(a - b)
    return {"p": d[:, 0:3].max(), "v": d[:, 3:6].max(), "psi": d[:, 6:9].max(), "omega": d[:, 9:12].max()}


def _check_the_manoeuvre_happened(a):
    assert np.abs(a[:, 1]).max() > 0.5        # it drifted sideways after the doublet, m
    assert a[-1, 2] > 0.4                     # and climbed in the thrust step, m
    assert np.abs(a[:, 6]).max() > 0.1        # rolled, rad


def test_agrees_with_rotorpy_no_aero():
    P = QuadrotorParams.iris(rate_ki=(0.0, 0.0, 0.0), rate_kd=(0.0, 0.0, 0.0), drag_coeff=(0.0, 0.0, 0.0))
    a, b = _fly_both(P, rotor_drag=False)
    _check_the_manoeuvre_happened(a)
    err = _max_errors(a, b)
    assert err["p"] < 0.02, err
    assert err["v"] < 0.01, err
    assert err["psi"] < 5e-4, err
    assert err["omega"] < 1e-2, err


def test_agrees_with_rotorpy_tightly_without_motor_lag():
    """With a 1 ms lag in both, the lag-model difference vanishes and agreement is ~10x tighter."""
    P = QuadrotorParams.iris(motor_tau=1e-3, rate_ki=(0.0, 0.0, 0.0), rate_kd=(0.0, 0.0, 0.0),
                             drag_coeff=(0.0, 0.0, 0.0))
    a, b = _fly_both(P, rotor_drag=False)
    _check_the_manoeuvre_happened(a)
    err = _max_errors(a, b)
    assert err["p"] < 2e-3, err
    assert err["v"] < 1e-3, err
    assert err["psi"] < 5e-5, err
    assert err["omega"] < 1.5e-3, err


def test_agrees_with_rotorpy_rotor_drag_in_wind():
    P = QuadrotorParams.iris(rate_ki=(0.0, 0.0, 0.0), rate_kd=(0.0, 0.0, 0.0))
    assert P.drag_coeff[0] == P.drag_coeff[1] and P.drag_coeff[2] == 0.0
    a, b = _fly_both(P, rotor_drag=True, wind=(0.0, 2.0, 0.0))
    _check_the_manoeuvre_happened(a)
    assert a[-1, 4] > 0.9                     # the wind carried it along +y, m/s
    err = _max_errors(a, b)
    assert err["p"] < 0.03, err
    assert err["v"] < 0.03, err
    assert err["psi"] < 5e-4, err
    assert err["omega"] < 1e-2, err
