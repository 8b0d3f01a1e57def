"""The quadrotor plant and the velocity autopilot against closed-form cases.

Each test names the physics it checks and the tolerance it allows. Unless a
test says otherwise the vehicle is the Iris preset at 500 Hz physics.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from vs_lib.model import geometry
from vs_lib.model.unified import GRAVITY
from vs_lib.vehicle.autopilot import VelocityAutopilot, VelocityAutopilotParams
from vs_lib.vehicle.mixer import allocation_matrix, mix
from vs_lib.vehicle.params import QuadrotorParams
from vs_lib.vehicle.plant import Quadrotor

HZ = 500.0
NO_DRAG = dict(drag_coeff=(0.0, 0.0, 0.0))


def _run(quad, n, c, w=(0.0, 0.0, 0.0), wind=(0.0, 0.0, 0.0), record=None):
    out = []
    for _ in range(n):
        quad.step(c, w, wind)
        if record is not None:
            out.append(record(quad))
    return np.array(out) if record is not None else None


def _fly_autopilot(quad, ap, seconds, v_cmd, yaw_rate=0.0, wind=(0.0, 0.0, 0.0)):
    """Autopilot at its own rate, plant at the physics rate; returns rows (t, p, v, psi, omega)."""
    ratio = int(round(quad.physics_hz / ap.params.rate_hz))
    assert ratio * ap.params.rate_hz == quad.physics_hz
    rows = []
    c, w = 0.0, np.zeros(3)
    for k in range(int(round(seconds * quad.physics_hz))):
        if k % ratio == 0:
            c, w = ap.command(v_cmd, yaw_rate, *quad.state_floats())
        quad.step(c, w, wind)
        rows.append(np.concatenate(([quad.t], quad.p, quad.v, quad.psi, quad.omega)))
    return np.array(rows)


# ----------------------------------------------------------------------------- presets and conventions
@pytest.mark.parametrize("preset", [QuadrotorParams.iris, QuadrotorParams.crazyflie_modified])
def test_presets_are_valid_and_can_hover(preset):
    P = preset()
    assert P.thrust_to_weight > 1.5
    assert 4 * P.rotor_thrust_min < P.weight < 4 * P.rotor_thrust_max
    assert P.rotor_positions.shape == (4, 3)
    assert np.allclose(np.linalg.norm(P.rotor_positions, axis=1), P.arm_length)


def test_iris_numbers_from_the_gazebo_model():
    P = QuadrotorParams.iris()
    assert P.mass == 1.5                                   # Table II (S)
    assert P.rotor_thrust_max == pytest.approx(7.0664, abs=1e-4)   # 5.84e-6 * 1100^2
    w_hover = math.sqrt(P.weight / 4 / 5.84e-6)
    assert P.drag_coeff[0] == pytest.approx(4 * 1.75e-4 * w_hover, rel=1e-3)


def test_reset_attitude_round_trips_and_matches_geometry():
    quad = Quadrotor(QuadrotorParams.iris(), HZ)
    psi = np.array([0.3, -0.2, 2.5])
    quad.reset(psi=psi)
    assert np.allclose(quad.psi, psi, atol=1e-12)
    assert np.allclose(quad.R, geometry.rotation_wb(psi), atol=1e-12)
    assert geometry.is_rotation(quad.R)
    sv = quad.state_vector()
    assert sv.shape == (12,) and np.allclose(sv[6:9], psi)
    assert np.allclose(quad.rotor_thrusts, quad.params.weight / 4)


def test_allocation_inverts_the_mixer_when_unsaturated():
    P = QuadrotorParams.iris()
    rng = np.random.default_rng(3)
    A = allocation_matrix(P)
    for _ in range(20):
        F = rng.uniform(10, 18)
        M = rng.uniform(-0.2, 0.2, 3) * np.array([1, 1, 0.5])
        T = mix(P, F, M)
        assert np.allclose(A @ T, np.concatenate(([F], M)), atol=1e-12)


def test_mixer_saturation_priority():
    P = QuadrotorParams.iris()
    tmax = P.rotor_thrust_max
    a = P.arm_length / math.sqrt(2)
    A = allocation_matrix(P)
    # roll torque that fits only if the collective comes down: collective is lowered, roll kept
    Mx = 4 * a * 2.0                                       # +-2 N per rotor
    T = mix(P, 4 * 6.0, (Mx, 0.0, 0.0))
    assert T.max() == pytest.approx(tmax) and A[1] @ T == pytest.approx(Mx)
    assert A[0] @ T == pytest.approx(4 * (tmax - 2.0))
    # roll plus a large yaw demand: roll kept, yaw clipped, collective kept
    T = mix(P, P.weight, (Mx, 0.0, 5.0))
    assert A[1] @ T == pytest.approx(Mx) and A[0] @ T == pytest.approx(P.weight)
    assert 0 < A[3] @ T < 5.0
    # zero collective: no roll/pitch authority (never raise the collective)
    assert np.allclose(mix(P, 0.0, (Mx, 0.3, 0.1)), 0.0)
    # a roll/pitch demand beyond the whole range keeps its direction
    T = mix(P, P.weight, (100.0, 50.0, 0.0))
    M = A[1:3] @ T
    assert M[0] / M[1] == pytest.approx(2.0)
    assert np.all(T >= P.rotor_thrust_min - 1e-12) and np.all(T <= tmax + 1e-12)


# ----------------------------------------------------------------------------- translational physics
def test_free_fall_without_motor_lag_is_exact():
    """Zero command, min thrust 0, no lag, no drag: z = -g t^2 / 2 (trapezoid is exact here)."""
    quad = Quadrotor(QuadrotorParams.iris(motor_tau=0.0, **NO_DRAG), HZ)
    z = _run(quad, 500, 0.0, record=lambda q: q.p[2])
    t = np.arange(1, 501) / HZ
    assert np.max(np.abs(z + 0.5 * GRAVITY * t**2)) < 1e-9
    assert np.allclose(quad.rotor_thrusts, 0.0)
    assert np.allclose(quad.p[:2], 0.0) and np.allclose(quad.psi, 0.0)


def test_free_fall_with_motor_lag_matches_the_exponential_thrust_decay():
    """Hover thrust decaying with time constant tau adds g tau (t - tau (1 - e^{-t/tau})) to z."""
    P = QuadrotorParams.iris(**NO_DRAG)
    tau = P.motor_tau
    quad = Quadrotor(P, HZ)
    z = _run(quad, 500, 0.0, record=lambda q: q.p[2])
    t = np.arange(1, 501) / HZ
    z_ref = -0.5 * GRAVITY * t**2 + GRAVITY * tau * (t - tau * (1 - np.exp(-t / tau)))
    assert np.max(np.abs(z - z_ref)) < 1e-5                # O(dt^2) position error of the scheme


@pytest.mark.parametrize("preset", [QuadrotorParams.iris, QuadrotorParams.crazyflie_modified])
def test_hover_trim_stays_put(preset):
    P = preset()
    quad = Quadrotor(P, HZ)
    quad.reset(p=(1.0, -2.0, 3.0), psi=(0.0, 0.0, 0.7))
    p = _run(quad, int(5 * HZ), P.weight, record=lambda q: q.p)
    assert np.max(np.linalg.norm(p - [1.0, -2.0, 3.0], axis=1)) < 1e-3
    assert np.allclose(quad.psi, (0.0, 0.0, 0.7), atol=1e-9)


def test_thrust_map_mismatch_descends_at_a_tenth_of_g():
    P = QuadrotorParams.iris(thrust_map_gain=0.9, **NO_DRAG)
    quad = Quadrotor(P, HZ)
    vz = _run(quad, int(1.5 * HZ), P.weight, record=lambda q: q.v[2])
    i05, i15 = int(0.5 * HZ) - 1, int(1.5 * HZ) - 1          # after the motor transient (40 tau)
    acc = (vz[i15] - vz[i05]) / 1.0
    assert acc == pytest.approx(-0.1 * GRAVITY, rel=1e-9)
    assert np.allclose(quad.rotor_thrusts, 0.9 * P.weight / 4)


def test_drag_acts_on_air_relative_velocity():
    """3 m/s wind on a hovering Iris: drift downwind with time constant m / k to the wind speed."""
    P = QuadrotorParams.iris()
    quad = Quadrotor(P, HZ)
    wind = (0.0, 3.0, 0.0)
    vy = _run(quad, int(20 * HZ), P.weight, wind=wind, record=lambda q: q.v[1])
    t = np.arange(1, len(vy) + 1) / HZ
    assert np.all(np.diff(vy) > 0)                         # monotonic drift downwind
    tau_drag = P.mass / P.drag_coeff[1]
    assert np.max(np.abs(vy - 3.0 * (1 - np.exp(-t / tau_drag)))) < 5e-3   # motor lag, O(dt)
    assert vy[-1] == pytest.approx(3.0, abs=0.01)
    assert abs(quad.v[0]) < 1e-12 and abs(quad.v[2]) < 1e-9
    # flying with the wind: no air-relative velocity, no drag
    quad.reset(v=wind)
    _run(quad, int(2 * HZ), P.weight, wind=wind)
    assert np.allclose(quad.v, wind, atol=1e-9)


def test_drag_is_diagonal_in_the_body_frame():
    """Yawed by 90 deg, a world-x velocity is body -y: it is damped by ky, not kx."""
    P = QuadrotorParams.iris(drag_coeff=(0.2, 0.8, 0.0))
    quad = Quadrotor(P, HZ)
    quad.reset(v=(1.0, 0.0, 0.0), psi=(0.0, 0.0, math.pi / 2))
    quad.step(P.weight, (0.0, 0.0, 0.0))
    assert (quad.v[0] - 1.0) * HZ == pytest.approx(-0.8 / P.mass, rel=1e-6)
    assert abs(quad.v[1]) < 1e-12


# ----------------------------------------------------------------------------- rate loop and saturation
@pytest.mark.parametrize("preset,t90_max", [(QuadrotorParams.iris, 0.08), (QuadrotorParams.crazyflie_modified, 0.1)])
def test_roll_rate_step_response(preset, t90_max):
    """A 1 rad/s roll-rate step reaches 90 % within t90_max s, overshoots < 15 %, and settles.

    The presets place the rate loop at omega_n ~ 45-57 rad/s, damping ~0.75:
    t90 ~ 0.05-0.065 s, overshoot ~ 3-5 %.
    """
    P = preset()
    quad = Quadrotor(P, HZ)
    w = _run(quad, int(0.6 * HZ), P.weight, (1.0, 0.0, 0.0), record=lambda q: q.omega)
    t = np.arange(1, len(w) + 1) / HZ
    assert t[np.argmax(w[:, 0] >= 0.9)] <= t90_max
    assert w[:, 0].max() < 1.15
    late = w[t >= 0.3, 0]
    assert np.max(np.abs(late - 1.0)) < 0.02               # settled, no sustained oscillation
    assert np.ptp(late) < 0.01
    assert np.max(np.abs(w[:, 1:])) < 1e-9                 # no cross-coupling about a principal axis


def test_rate_command_is_clipped_to_max_body_rate():
    P = QuadrotorParams.iris()
    quad = Quadrotor(P, HZ)
    w = _run(quad, int(0.5 * HZ), P.weight, (50.0, 0.0, 0.0), record=lambda q: q.omega[0])
    assert w[-1] == pytest.approx(P.max_body_rate[0], rel=0.02)


def test_motor_saturation_keeps_rotor_thrusts_within_limits():
    P = QuadrotorParams.iris(rotor_thrust_min=0.5)
    quad = Quadrotor(P, HZ)
    rng = np.random.default_rng(11)
    eps = 1e-12
    for c, w in [(1e4, (100.0, -100.0, 100.0)), (-50.0, (3.0, 3.0, -3.0)), (1e4, (0.0, 0.0, 0.0))]:
        T = _run(quad, 200, c, w, record=lambda q: q.rotor_thrusts)
        assert np.all(T >= P.rotor_thrust_min - eps) and np.all(T <= P.rotor_thrust_max + eps)
    for _ in range(300):
        quad.step(rng.uniform(-100, 100), rng.uniform(-20, 20, 3))
        T = quad.rotor_thrusts
        assert np.all(T >= P.rotor_thrust_min - eps) and np.all(T <= P.rotor_thrust_max + eps)
    quad.reset()
    _run(quad, 200, 1e4)
    assert np.allclose(quad.rotor_thrusts, P.rotor_thrust_max)


# ----------------------------------------------------------------------------- autopilot
@pytest.mark.parametrize("preset", [QuadrotorParams.iris, QuadrotorParams.crazyflie_modified])
def test_autopilot_tracks_a_velocity_step(preset):
    """0.5 m/s forward step: 90 % within 2 s, overshoot < 10 %, within 0.015 m/s at 10 s, altitude held.

    With the PX4 default gains (kp 1.8 1/s, ki 0.4 1/s^2) the response is
    dominated by the velocity P (time constant ~0.6 s); the rotor drag is
    taken up by the slow integrator (ki / kp ~ 0.2 1/s), hence the loose
    final tolerance.
    """
    P = preset()
    quad, ap = Quadrotor(P, HZ), VelocityAutopilot(P)
    rows = _fly_autopilot(quad, ap, 10.0, (0.5, 0.0, 0.0))
    t, vx = rows[:, 0], rows[:, 4]
    assert t[np.argmax(vx >= 0.45)] <= 2.0
    assert vx.max() < 0.55
    assert vx[-1] == pytest.approx(0.5, abs=0.015)
    assert np.max(np.abs(rows[:, 3])) < 0.02               # altitude, m
    assert np.max(np.abs(rows[:, 5])) < 1e-6               # no sideways motion
    assert np.max(np.abs(rows[:, 9])) < 1e-6               # yaw held


def test_autopilot_holds_a_yaw_rate():
    P = QuadrotorParams.iris()
    quad, ap = Quadrotor(P, HZ), VelocityAutopilot(P)
    rows = _fly_autopilot(quad, ap, 5.0, (0.0, 0.0, 0.0), yaw_rate=0.3)
    yaw = np.unwrap(rows[:, 9])
    assert yaw[-1] == pytest.approx(0.3 * 5.0, abs=0.02)
    assert rows[-1, 12] == pytest.approx(0.3, abs=1e-3)
    assert np.max(np.abs(rows[:, 1:4])) < 1e-3


def test_autopilot_rate_yaw_mode_passes_the_yaw_rate_through():
    P = QuadrotorParams.iris()
    ap = VelocityAutopilot(P, VelocityAutopilotParams(yaw_mode="rate"))
    quad = Quadrotor(P, HZ)
    c, w = ap.command((0, 0, 0), 0.4, *quad.state_floats())
    assert w[2] == pytest.approx(0.4) and c == pytest.approx(P.weight)


def test_autopilot_absorbs_the_unknown_thrust_mapping():
    """The autopilot knows only the mass; with gain 0.9 its vertical integrator ends at g (1/0.9 - 1)."""
    P = QuadrotorParams.iris()
    quad = Quadrotor(P.replace(thrust_map_gain=0.9), HZ)
    ap = VelocityAutopilot(P)
    rows = _fly_autopilot(quad, ap, 10.0, (0.0, 0.0, 0.0))
    assert abs(rows[-1, 6]) < 0.01
    assert ap.integrator[2] == pytest.approx(GRAVITY * (1 / 0.9 - 1), rel=0.02)


def test_autopilot_leans_into_a_crosswind():
    """Hold zero velocity in a 3 m/s wind along +y: roll so the thrust pushes -y; lean = atan(k w / m g)."""
    P = QuadrotorParams.iris()
    quad, ap = Quadrotor(P, HZ), VelocityAutopilot(P)
    rows = _fly_autopilot(quad, ap, 20.0, (0.0, 0.0, 0.0), wind=(0.0, 3.0, 0.0))
    assert abs(rows[-1, 5]) < 0.02                         # slow integrator (ki / kp ~ 0.2 1/s)
    assert rows[-1, 7] == pytest.approx(math.atan(P.drag_coeff[1] * 3.0 / P.weight), abs=0.005)


# ----------------------------------------------------------------------------- validation
@pytest.mark.parametrize("change,field", [
    (dict(mass=0.0), "QuadrotorParams.mass"),
    (dict(mass=-1.0), "QuadrotorParams.mass"),
    (dict(motor_tau=-0.01), "QuadrotorParams.motor_tau"),
    (dict(rotor_thrust_min=8.0), "QuadrotorParams.rotor_thrust_min"),
    (dict(inertia=(0.01, 0.01, 0.05)), "QuadrotorParams.inertia"),
    (dict(inertia=(0.01, 0.01)), "QuadrotorParams.inertia"),
    (dict(drag_coeff=(0.1, -0.1, 0.0)), "QuadrotorParams.drag_coeff[1]"),
    (dict(rate_kd=(1.0, 0.0, 0.0)), "QuadrotorParams.rate_kd[0]"),
    (dict(thrust_map_gain=0.0), "QuadrotorParams.thrust_map_gain"),
    (dict(arm_length=float("nan")), "QuadrotorParams.arm_length"),
    (dict(rotor_thrust_max=3.0), "QuadrotorParams.rotor_thrust_max"),   # cannot hover 1.5 kg
])
def test_params_validation_names_the_field(change, field):
    with pytest.raises(ValueError, match=field.replace("[", r"\[").replace("]", r"\]")):
        QuadrotorParams.iris(**change)


def test_min_greater_than_max_thrust_states_the_range():
    with pytest.raises(ValueError, match=r"rotor_thrust_min must be < rotor_thrust_max"):
        QuadrotorParams.iris(rotor_thrust_min=5.0, rotor_thrust_max=4.0)


@pytest.mark.parametrize("hz", [0.0, -500.0, float("inf"), 50.0])
def test_physics_rate_validation(hz):
    with pytest.raises(ValueError, match="Quadrotor.physics_hz"):
        Quadrotor(QuadrotorParams.iris(), hz)


@pytest.mark.parametrize("change,field", [
    (dict(max_tilt=0.0), "max_tilt"), (dict(max_tilt=2.0), "max_tilt"), (dict(rate_hz=0.0), "rate_hz"),
    (dict(max_acc_down=10.0), "max_acc_down"), (dict(vel_kp_xy=-1.0), "vel_kp_xy"),
    (dict(yaw_mode="hold"), "yaw_mode"), (dict(max_rate=(1.0, 1.0)), "max_rate"),
])
def test_autopilot_params_validation_names_the_field(change, field):
    with pytest.raises(ValueError, match=f"VelocityAutopilotParams.{field}"):
        VelocityAutopilotParams(**change)


def test_reset_rejects_bad_state():
    quad = Quadrotor(QuadrotorParams.iris(), HZ)
    with pytest.raises(ValueError, match="psi"):
        quad.reset(psi=(0.0, float("nan"), 0.0))


# ----------------------------------------------------------------------------- determinism and speed
def _random_flight(seed):
    P = QuadrotorParams.iris()
    quad = Quadrotor(P, HZ)
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(1000):
        c = P.weight * rng.uniform(0.8, 1.2)
        w = rng.uniform(-1.0, 1.0, 3)
        quad.step(c, w, rng.uniform(-2, 2, 3))
        out.append(quad.state_vector())
    return np.array(out), quad.rotor_thrusts


def test_determinism_bit_identical():
    a, ta = _random_flight(5)
    b, tb = _random_flight(5)
    assert np.array_equal(a, b) and np.array_equal(ta, tb)
    c, _ = _random_flight(6)
    assert not np.array_equal(a, c)


def test_reset_restarts_the_same_trajectory():
    P = QuadrotorParams.iris()
    quad = Quadrotor(P, HZ)
    runs = []
    for _ in range(2):
        quad.reset(p=(0, 0, 1), psi=(0.1, 0.0, 0.0))
        runs.append(_run(quad, 300, P.weight * 1.05, (0.2, -0.3, 0.1), record=lambda q: q.state_vector()))
    assert np.array_equal(runs[0], runs[1])

