"""The simulator's per-step fast paths against straightforward references kept in this file.

The plant step, its state accessors, the mixer, the velocity autopilot, the
wind models and the nearest-point queries run at the physics or tick rate and
are written in plain Python floats (numpy's per-call cost on 3-vectors would
dominate). Each is checked here against a readable formulation:

* the plant step against the class notes of :class:`Quadrotor` in numpy vector
  form (``np.cross``, matrices, a Hamilton product), one step at a time from
  the plant's own state: relative 1e-12 (numpy orders some sums differently);
* the mixer against its priority rules in vector form (largest yaw that keeps
  every rotor in range): 1e-12;
* the accessors against the library's readable formulas, the autopilot, the
  Gauss-Markov gust and the nearest-point search against the straightforward
  versions they replace (builtin ``min``/``max``, loops over the components,
  numpy arrays): equal to the bit, as the fast paths keep their order of
  operations;
* the Dryden and fan-jet winds against numpy matrix forms: 1e-12 relative
  (numpy's BLAS products round differently), with the same random draws;
* non-finite commands still reach the state as NaN (the runner's fail-safe
  catches them there).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from vs_lib.model.geometry import euler_from_rotation
from vs_lib.model.unified import GRAVITY
from vs_lib.vehicle.autopilot import VelocityAutopilot, VelocityAutopilotParams
from vs_lib.vehicle.mixer import allocation_matrix, mix
from vs_lib.vehicle.params import ROTOR_YAW_SIGN, QuadrotorParams
from vs_lib.vehicle.plant import Quadrotor, _rot_from_quat, _wrap_pi
from vs_lib.world import centreline
from vs_lib.world.dryden import DrydenWind, _dryden2_transition
from vs_lib.world.pipeline import NEAREST_WINDOW, Pipeline
from vs_lib.world.wind import FanJet, GaussianGust

#: Relative tolerance of one step of a fast path against a numpy formulation of it.
RTOL = 1e-12
#: Physics rate of the plant checks, Hz.
HZ = 500.0

#: Roll and pitch signs of each rotor's thrust in ``Mx = a sum(sign T)``, ``My = a sum(sign T)``.
ROLL_SIGN = np.array([-1.0, 1.0, 1.0, -1.0])
PITCH_SIGN = np.array([-1.0, 1.0, -1.0, 1.0])
YAW_SIGN = np.array(ROTOR_YAW_SIGN)

PRESETS = [QuadrotorParams.iris, QuadrotorParams.crazyflie_modified]


# ----------------------------------------------------------------------------- references: plant
def quat_to_rot(q: np.ndarray) -> np.ndarray:
    """``R_WB`` (3, 3) of a unit quaternion ``(w, x, y, z)``."""
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a (x) b`` of quaternions ``(w, x, y, z)``."""
    return np.concatenate([[a[0] * b[0] - a[1:] @ b[1:]], a[0] * b[1:] + b[0] * a[1:] + np.cross(a[1:], b[1:])])


def reference_mix(P: QuadrotorParams, collective: float, moment: np.ndarray) -> np.ndarray:
    """Rotor thrust demands (4,) N by the mixer's priority rules, in vector form.

    Roll/pitch shares scaled to fit the thrust range, the collective lowered
    (never raised) to make room, then the largest yaw share of the demanded
    sign that keeps every rotor within ``[rotor_thrust_min, rotor_thrust_max]``.
    """
    a = P.arm_length / math.sqrt(2.0)
    tmin, tmax = P.rotor_thrust_min, P.rotor_thrust_max
    f = collective / 4.0
    rp = ROLL_SIGN * (moment[0] / (4 * a)) + PITCH_SIGN * (moment[1] / (4 * a))
    yaw = moment[2] / (4 * P.yaw_moment_coeff)
    s = np.abs(rp).max()
    if s > 0.5 * (tmax - tmin):
        rp = rp * (0.5 * (tmax - tmin) / s)
        s = 0.5 * (tmax - tmin)
    f = min(f, tmax - s)
    if f - s < tmin:
        if f <= tmin:
            f, rp = tmin, np.zeros(4)
        else:
            rp = rp * ((f - tmin) / s)
    base = f + rp
    up = YAW_SIGN > 0
    y_hi = min(np.min(tmax - base[up]), np.min(base[~up] - tmin))
    y_lo = max(np.max(tmin - base[up]), np.max(base[~up] - tmax))
    return base + YAW_SIGN * np.clip(yaw, y_lo, y_hi)


def reference_step(P: QuadrotorParams, dt: float, state: dict, c_cmd: float, omega_cmd, wind) -> dict:
    """One plant step by the class notes of :class:`Quadrotor`, in numpy vector form.

    ``state``: ``p, v`` (W), ``q`` (w, x, y, z), ``omega`` (B), ``thrust`` (4,),
    ``integ`` (3,) and ``omega_prev`` (the rate at the start of the previous step).
    """
    J = np.array(P.inertia)
    kp, ki, kd = np.array(P.rate_kp), np.array(P.rate_ki), np.array(P.rate_kd)
    w, w_prev = state["omega"], state["omega_prev"]
    w_cmd = np.clip(np.asarray(omega_cmd, dtype=float), -np.array(P.max_body_rate), np.array(P.max_body_rate))
    err = w_cmd - w
    integ = np.clip(state["integ"] + ki * err * dt, -P.rate_integral_limit, P.rate_integral_limit)
    moment_demand = J * (kp * err + integ - kd * (w - w_prev) / dt)
    demand = reference_mix(P, P.thrust_map_gain * c_cmd, moment_demand)
    if P.motor_tau > 0:
        decay = math.exp(-dt / P.motor_tau)
        mean = P.motor_tau / dt * (1.0 - decay)
    else:
        decay = mean = 0.0
    thrust = state["thrust"]
    wrench = allocation_matrix(P) @ (demand + (thrust - demand) * mean)   # step-mean thrust
    w_new = w + dt * (wrench[1:] - np.cross(w, J * w)) / J
    u = 0.5 * dt * (w + w_new)
    ang = np.linalg.norm(u)
    half_sinc = math.sin(0.5 * ang) / ang if ang > 0 else 0.5
    q = state["q"]
    q_new = quat_mul(q, np.concatenate([[math.cos(0.5 * ang)], half_sinc * u]))
    q_new = q_new / np.linalg.norm(q_new)
    R_old, R_new = quat_to_rot(q), quat_to_rot(q_new)
    drag_B = -np.array(P.drag_coeff) * (R_old.T @ (state["v"] - np.asarray(wind, dtype=float)))
    acc = (wrench[0] * 0.5 * (R_old[:, 2] + R_new[:, 2]) + R_old @ drag_B) / P.mass - np.array([0, 0, GRAVITY])
    v_new = state["v"] + acc * dt
    return {"p": state["p"] + 0.5 * (state["v"] + v_new) * dt, "v": v_new, "q": q_new, "omega": w_new,
            "thrust": demand + (thrust - demand) * decay, "integ": integ, "omega_prev": w}


def plant_state(quad: Quadrotor, omega_prev: np.ndarray) -> dict:
    """The plant's state through its public accessors (and the rate at the start of the last step)."""
    return {"p": quad.p, "v": quad.v, "q": quad.q, "omega": quad.omega, "thrust": quad.rotor_thrusts,
            "integ": quad.rate_integrator, "omega_prev": omega_prev}


def random_commands(P: QuadrotorParams, rng: np.random.Generator, n: int):
    """``n`` (collective N, body rates rad/s, wind m/s) triples, from idle to beyond saturation."""
    return [(P.weight * rng.uniform(0.0, 2.5), rng.normal(0.0, 2.0, 3), rng.normal(0.0, 3.0, 3)) for _ in range(n)]


def assert_state_close(fast: dict, ref: dict, what: str) -> None:
    for key in ("p", "v", "q", "omega", "thrust", "integ"):
        np.testing.assert_allclose(fast[key], ref[key], rtol=RTOL, atol=RTOL, err_msg=f"{what}: {key}")


# ----------------------------------------------------------------------------- plant
@pytest.mark.parametrize("preset", PRESETS)
def test_step_matches_the_vector_form_step_by_step(preset):
    P = preset()
    quad = Quadrotor(P, HZ)
    quad.reset(p=(0.1, -0.2, 2.0), v=(0.3, 0.0, -0.1), psi=(0.05, -0.03, 0.4), omega=(0.1, 0.0, -0.2))
    omega_prev = quad.omega
    rng = np.random.default_rng(7)
    for k, (c, w_cmd, wind) in enumerate(random_commands(P, rng, 400)):
        before = plant_state(quad, omega_prev)
        ref = reference_step(P, quad.dt, before, c, w_cmd, wind)
        omega_prev = quad.omega
        quad.step(c, w_cmd, wind)
        assert_state_close(plant_state(quad, omega_prev), ref, f"step {k}")


def test_step_free_run_stays_with_the_vector_form():
    """2000 steps from the same start without re-syncing: the rounding differences stay at rounding level."""
    P = QuadrotorParams.iris()
    quad = Quadrotor(P, HZ)
    quad.reset(p=(0.0, 0.0, 2.0), psi=(0.1, -0.05, 1.0))
    ref = plant_state(quad, quad.omega)
    rng = np.random.default_rng(3)
    for c, w_cmd, wind in random_commands(P, rng, 2000):
        c, w_cmd = P.weight * (0.8 + 0.2 * c / P.weight), 0.2 * w_cmd      # stay unsaturated and near hover
        ref = reference_step(P, quad.dt, ref, c, w_cmd, wind)
        quad.step(c, w_cmd, wind)
    fast = plant_state(quad, ref["omega_prev"])
    for key in ("p", "v", "q", "omega", "thrust"):
        np.testing.assert_allclose(fast[key], ref[key], rtol=1e-9, atol=1e-9, err_msg=key)


def test_step_takes_tuples_lists_and_arrays_alike():
    P = QuadrotorParams.iris()
    quads = [Quadrotor(P, HZ) for _ in range(3)]
    for quad in quads:
        quad.reset(p=(0.0, 0.0, 2.0), psi=(0.1, -0.05, 1.0))
    rng = np.random.default_rng(4)
    for c, w_cmd, wind in random_commands(P, rng, 200):
        quads[0].step(c, w_cmd, wind)
        quads[1].step(float(c), tuple(w_cmd.tolist()), tuple(wind.tolist()))
        quads[2].step(np.float64(c), list(w_cmd), list(wind))
    for other in quads[1:]:
        assert np.array_equal(other.state_vector(), quads[0].state_vector())
        assert np.array_equal(other.rotor_thrusts, quads[0].rotor_thrusts)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize("where", ["collective", "rate", "wind"])
def test_non_finite_inputs_reach_the_state_or_saturate(bad, where):
    """``step`` does not validate (the runner checks commands and the state); nothing non-finite vanishes.

    NaN anywhere, and an infinite wind (through the drag), reach the state; an infinite collective or
    rate command saturates (the rotor thrust range, ``max_body_rate``), as it always did.
    """
    P = QuadrotorParams.iris()
    quad = Quadrotor(P, HZ)
    quad.reset(p=(0.0, 0.0, 2.0))
    c, w_cmd, wind = P.weight, [0.0, 0.0, 0.0], [0.0, 1.0, 0.0]
    if where == "collective":
        c = bad
    elif where == "rate":
        w_cmd[0] = bad
    else:
        wind[1] = bad
    for _ in range(3):
        quad.step(c, w_cmd, wind)
    state = np.concatenate([quad.p, quad.v, quad.q, quad.omega, quad.rotor_thrusts])
    if math.isnan(bad) or where == "wind":
        assert not np.all(np.isfinite(state))
    else:
        assert np.all(np.isfinite(state))
        assert np.all(quad.rotor_thrusts >= P.rotor_thrust_min) and np.all(quad.rotor_thrusts <= P.rotor_thrust_max)


def test_accessors_match_the_readable_formulas():
    quad = Quadrotor(QuadrotorParams.iris(), HZ)
    quad.reset(p=(1.0, 2.0, 3.0), v=(0.1, 0.2, 0.3), psi=(0.3, -0.2, 2.5), omega=(0.1, -0.1, 0.2))
    rng = np.random.default_rng(5)
    for c, w_cmd, wind in random_commands(quad.params, rng, 300):
        quad.step(c, w_cmd, wind)
        R_ref = np.array(_rot_from_quat(*quad.q.tolist()))
        assert np.array_equal(quad.R, R_ref) and quad.R.shape == (3, 3)
        assert np.array_equal(quad.psi, euler_from_rotation(R_ref))
        p, v, R, w = quad.state_floats()
        assert np.array_equal(np.array(R), R_ref)
        assert (np.array_equal(p, quad.p) and np.array_equal(v, quad.v) and np.array_equal(w, quad.omega))


# ----------------------------------------------------------------------------- mixer
@pytest.mark.parametrize("preset", PRESETS)
def test_mixer_matches_its_priority_rules_in_vector_form(preset):
    P = preset()
    rng = np.random.default_rng(6)
    for _ in range(3000):
        collective = P.weight * rng.uniform(-0.5, 2.5)
        moment = rng.normal(0.0, 1.0, 3) * np.array([1.0, 1.0, 0.2]) * P.weight * P.arm_length * rng.uniform(0, 1)
        T = mix(P, collective, moment)
        np.testing.assert_allclose(T, reference_mix(P, collective, moment), rtol=RTOL, atol=RTOL * P.weight)
        assert np.all(T >= P.rotor_thrust_min - 1e-12) and np.all(T <= P.rotor_thrust_max + 1e-12)


# ----------------------------------------------------------------------------- autopilot
def reference_command(ap: VelocityAutopilot, state: dict, v_cmd, yaw_rate_cmd: float, v, R, dt: float):
    """The autopilot update as first written: builtin min/max, the parameters read on every call.

    ``state`` holds the integrators ``ix, iy, iz`` and ``yaw_sp`` and is updated in place.
    """
    P, m = ap.params, ap.quad_params.mass
    ex, ey, ez = (float(a) - float(b) for a, b in zip(v_cmd, v))
    ix = state["ix"] + P.vel_ki_xy * ex * dt
    iy = state["iy"] + P.vel_ki_xy * ey * dt
    nrm = math.hypot(ix, iy)
    if nrm > P.vel_integral_limit_xy:
        ix *= P.vel_integral_limit_xy / nrm
        iy *= P.vel_integral_limit_xy / nrm
    iz = min(max(state["iz"] + P.vel_ki_z * ez * dt, -P.vel_integral_limit_z), P.vel_integral_limit_z)
    state.update(ix=ix, iy=iy, iz=iz)
    ax, ay = P.vel_kp_xy * ex, P.vel_kp_xy * ey
    nrm = math.hypot(ax, ay)
    if nrm > P.max_acc_xy:
        ax *= P.max_acc_xy / nrm
        ay *= P.max_acc_xy / nrm
    ax += ix
    ay += iy
    az = min(max(P.vel_kp_z * ez, -P.max_acc_down), P.max_acc_up) + iz
    f = np.array([m * ax, m * ay, m * max(az + GRAVITY, 0.1 * GRAVITY)])
    fxy, fxy_max = math.hypot(f[0], f[1]), f[2] * math.tan(P.max_tilt)
    if fxy > fxy_max:
        f[0] *= fxy_max / fxy
        f[1] *= fxy_max / fxy
    fx, fy, fz = f.tolist()
    R = np.asarray(R, dtype=float).tolist()
    c = min(max(fx * R[0][2] + fy * R[1][2] + fz * R[2][2], 0.0), 4.0 * ap.quad_params.rotor_thrust_max)
    fn = math.sqrt(fx * fx + fy * fy + fz * fz)
    b = [(R[0][j] * fx + R[1][j] * fy + R[2][j] * fz) / fn for j in range(3)]
    sin_t = math.hypot(b[0], b[1])
    if sin_t > 1e-12:
        k = math.atan2(sin_t, b[2]) / sin_t
        wx, wy = P.att_kp_rp * (-b[1]) * k, P.att_kp_rp * b[0] * k
    else:
        wx = wy = 0.0
    if P.yaw_mode == "integrate":
        yaw = math.atan2(R[1][0], R[0][0])
        if state["yaw_sp"] is None:
            state["yaw_sp"] = yaw
        state["yaw_sp"] = _wrap_pi(state["yaw_sp"] + yaw_rate_cmd * dt)
        wz = P.att_kp_yaw * _wrap_pi(state["yaw_sp"] - yaw) + yaw_rate_cmd
    else:
        wz = yaw_rate_cmd
    return c, np.array([min(max(w, -lim), lim) for w, lim in zip((wx, wy, wz), P.max_rate)])


@pytest.mark.parametrize("yaw_mode", ["integrate", "rate"])
def test_autopilot_matches_the_first_written_update(yaw_mode):
    P = QuadrotorParams.iris()
    ap = VelocityAutopilot(P, VelocityAutopilotParams(yaw_mode=yaw_mode))
    quad = Quadrotor(P, HZ)
    quad.reset(p=(0.0, 0.0, 2.0), psi=(0.1, -0.05, 2.5))
    ref_state = {"ix": 0.0, "iy": 0.0, "iz": 0.0, "yaw_sp": None}
    rng = np.random.default_rng(8)
    v_cmd, yaw_rate = np.zeros(3), 0.0
    for k in range(3000):
        if k % 250 == 0:                       # velocity steps large enough to hit every limit
            v_cmd, yaw_rate = rng.normal(0.0, 3.0, 3), float(rng.normal(0.0, 1.0))
        if k % 2 == 0:
            p, v, R, w = quad.state_floats()
            c, w_cmd = ap.command(v_cmd, yaw_rate, p, v, np.array(R) if k % 4 else R, w, dt=2.0 / HZ)
            c_ref, w_ref = reference_command(ap, ref_state, v_cmd, yaw_rate, v, R, 2.0 / HZ)
            assert c == c_ref and np.array_equal(w_cmd, w_ref), k
            assert ap.integrator.tolist() == [ref_state["ix"], ref_state["iy"], ref_state["iz"]]
        quad.step(c, w_cmd, (0.0, 1.0, 0.0))


# ----------------------------------------------------------------------------- winds
def test_gauss_markov_gust_matches_the_array_form_to_the_bit():
    gust = GaussianGust(mean=(1.0, 2.0, 0.0), variance=(0.1, 0.2, 0.05), correlation_time=0.7)
    gust.reset(np.random.default_rng(9))
    rng = np.random.default_rng(9)
    mean, sigma, tau = np.array(gust.params.mean), gust.params.std, gust.params.correlation_time
    x = sigma * rng.standard_normal(3)
    times = np.cumsum(np.random.default_rng(1).choice([0.0, 0.002, 0.0021, 0.05], 3000))
    last = times[0]
    assert np.array_equal(gust.velocity(last, (0.0, 0.0, 0.0)), mean + x)
    for t in times[1:]:
        dt = t - last
        if dt > 0:
            a = math.exp(-dt / tau)
            x = a * x + (math.sqrt(-math.expm1(-2.0 * dt / tau)) * sigma) * rng.standard_normal(3)
        last = t
        v = gust.velocity(t, np.zeros(3))
        assert type(v) is np.ndarray and v.shape == (3,)
        assert np.array_equal(v, mean + x)


@pytest.mark.parametrize("stationary_start", [True, False])
def test_dryden_matches_the_matrix_form(stationary_start):
    wind = DrydenWind(mean=(2.0, -1.0, 0.0), wind_speed_20ft=7.7, altitude=10.0, stationary_start=stationary_start)
    wind.reset(np.random.default_rng(10))
    rng = np.random.default_rng(10)
    prm = wind.params
    (su, sv, sw), (Tu, Tv, Tw), axes = prm.sigma, prm.time_constants, prm.axes
    if stationary_start:
        n = rng.standard_normal(5)
        zu, zv, zw = n[0], n[1:3], n[3:5]
    else:
        zu, zv, zw = 0.0, np.zeros(2), np.zeros(2)
    r3 = math.sqrt(3.0)
    dt = 0.002
    for k in range(2000):
        if k > 0:
            (Fv, Gv), (Fw, Gw) = _dryden2_transition(dt / Tv), _dryden2_transition(dt / Tw)
            n = rng.standard_normal(5)
            zu = math.exp(-dt / Tu) * zu + math.sqrt(-math.expm1(-2.0 * dt / Tu)) * n[0]
            zv, zw = Fv @ zv + Gv @ n[1:3], Fw @ zw + Gw @ n[3:5]
        uvw = np.array([su * zu, 0.5 * sv * (zv[0] + r3 * zv[1]), 0.5 * sw * (zw[0] + r3 * zw[1])])
        v = wind.velocity(k * dt, np.zeros(3))
        np.testing.assert_allclose(v, np.array(prm.mean) + uvw @ axes, rtol=RTOL, atol=RTOL)
        np.testing.assert_allclose(wind.turbulence_uvw(), uvw, rtol=RTOL, atol=RTOL)


def test_fan_jet_matches_the_vector_form():
    fan = FanJet.paper_real()
    fan.reset(np.random.default_rng(11))
    rng = np.random.default_rng(11)
    prm = fan.params
    p0, d, bg = np.array(prm.position), np.array(prm.direction), np.array(prm.background)
    b0, tan = math.sqrt(2.0) * prm.exit_radius, math.tan(math.radians(prm.spread_angle_deg))
    x_gm = rng.standard_normal(3)
    a = math.exp(-0.002 / prm.turbulence_time)
    gain = math.sqrt(-math.expm1(-2.0 * 0.002 / prm.turbulence_time))
    points = np.random.default_rng(2).normal(0.0, 2.0, (2000, 3)) + p0
    for k, p in enumerate(points):
        if k > 0:
            x_gm = a * x_gm + gain * rng.standard_normal(3)
        rel = p - p0
        along = rel @ d
        if along > 0:
            b = b0 + along * tan
            radial = rel - along * d
            jet = prm.exit_speed * b0 / b * math.exp(-(radial @ radial) / (b * b)) * d
        else:
            jet = np.zeros(3)
        np.testing.assert_allclose(fan.mean_velocity(p), bg + jet, rtol=RTOL, atol=RTOL)
        expected = bg + jet + prm.turbulence_intensity * np.linalg.norm(jet) * x_gm
        np.testing.assert_allclose(fan.velocity(k * 0.002, p), expected, rtol=RTOL, atol=RTOL)


# ----------------------------------------------------------------------------- nearest point
def reference_refine(axis, q, dims: int, s: float) -> float:
    """:func:`centreline.refine` as first written: loops over the components, builtin min/max."""
    h, L = axis.spacing, axis.length
    s0 = s
    for _ in range(3):
        c = centreline.point1(axis, s)
        t, dt = centreline.tangent_rate1(axis, s)
        f = fp = 0.0
        for i in range(dims):
            r = c[i] - q[i]
            f += r * t[i]
            fp += t[i] * t[i] + r * dt[i]
        if fp < 0.1:
            break
        step = -f / fp
        s = min(max(s + step, s0 - 2 * h, 0.0), s0 + 2 * h, L)
        if abs(step) < 1e-6:
            break
    return s


def reference_closest(axis, p: np.ndarray, dims: int, s_hint, half_window: float):
    """:func:`centreline.closest` as first written: argmin of ``|P|^2 - 2 P q``, chords by loops."""
    P, n2 = (axis.points, axis.n2) if dims == 3 else (axis.xy, axis.n2xy)
    q = p[:dims]
    K, h = axis.n_samples, axis.spacing
    lo, hi = 0, K
    if s_hint is not None:
        w = int(half_window / h) + 2
        k0 = int(min(max(float(s_hint), 0.0), axis.length) / h)
        lo, hi = max(0, k0 - w), min(K, k0 + w + 1)
    j = int(np.argmin(n2[lo:hi] - 2.0 * (P[lo:hi] @ q)))
    if s_hint is not None and ((j == 0 and lo > 0) or (j == hi - lo - 1 and hi < K)):
        return reference_closest(axis, p, dims, None, half_window)
    k = lo + j
    ql = q.tolist()
    best_d2, best_s, best_beyond = math.inf, 0.0, 0.0
    for c in (k - 1, k):
        if c < 0 or c > K - 2:
            continue
        a, b = axis.point_list[c], axis.point_list[c + 1]
        e = [b[i] - a[i] for i in range(dims)]
        r0 = [ql[i] - a[i] for i in range(dims)]
        ee = sum(x * x for x in e)
        u_raw = sum(r0[i] * e[i] for i in range(dims)) / ee
        u = min(max(u_raw, 0.0), 1.0)
        d2 = sum((r0[i] - u * e[i]) ** 2 for i in range(dims))
        if d2 < best_d2:
            beyond = 0.0
            if c == 0 and u_raw < 0:
                beyond = u_raw * math.sqrt(ee)
            elif c == K - 2 and u_raw > 1:
                beyond = (u_raw - 1.0) * math.sqrt(ee)
            best_d2, best_s, best_beyond = d2, (c + u) * h, beyond
    s = min(best_s, axis.length)
    if best_beyond == 0.0:
        s = reference_refine(axis, ql, dims, s)
    return s, best_beyond


@pytest.fixture(scope="module", params=["paper", "cf_bend"])
def pipe(request):
    return Pipeline.paper_sim_track() if request.param == "paper" else Pipeline.cf_bend()


def test_closest_matches_the_first_written_search_to_the_bit(pipe):
    axis = pipe._axis
    half = NEAREST_WINDOW + pipe.D
    rng = np.random.default_rng(12)
    s_true = rng.uniform(-3.0, pipe.length + 3.0, 3000)
    points = pipe.point_at(s_true) + rng.normal(0.0, 2.0 * pipe.D, (3000, 3))
    for k, p in enumerate(points):
        hint = None if k % 3 == 0 else float(s_true[k] + rng.normal(0.0, 1.0))
        for dims in (2, 3):
            assert centreline.closest(axis, p, dims, hint, half) == reference_closest(axis, p, dims, hint, half)


def reference_collision(pipe: Pipeline, p: np.ndarray) -> str | None:
    """:meth:`Pipeline.collision` (no clearance, no hint) by its docstring, on the reference search."""
    axis = pipe._axis
    s, beyond = reference_closest(axis, p, 2, None, NEAREST_WINDOW + pipe.D)
    c = centreline.point1(axis, s)
    R = 0.5 * pipe.D
    lateral = math.hypot(p[0] - c[0], p[1] - c[1])
    if beyond == 0.0 and lateral < R:
        g = centreline.gradient1(axis, s)
        if p[2] < c[2] + math.sqrt(R * R - lateral * lateral) / math.sqrt(1.0 - g * g):
            return "below pipe top"
    return "below ground" if p[2] < c[2] - R else None


def test_nearest_and_collision_along_a_flight(pipe):
    """The runner's two queries per tick, against the reference search, over a flight above the pipe."""
    axis, half = pipe._axis, NEAREST_WINDOW + pipe.D
    s_path = np.linspace(0.0, pipe.length, 1500)
    points = pipe.point_at(s_path) + np.array([0.0, 0.0, 1.5 * pipe.D])
    points += np.random.default_rng(13).normal(0.0, 0.3 * pipe.D, points.shape)
    s_hint = 0.0
    verdicts = set()
    for k, p in enumerate(points):
        s, q, tangent, dist = pipe.nearest(p, s_hint)
        assert s == reference_closest(axis, p, 3, s_hint, half)[0]
        assert q.tolist() == centreline.point1(axis, s) and tangent.tolist() == centreline.tangent1(axis, s)
        assert dist == pytest.approx(np.linalg.norm(p - q), rel=1e-14)
        assert pipe.nearest_xy(p)[0] == reference_closest(axis, p, 2, None, half)[0]
        s_hint = s
        low = p - np.array([0.0, 0.0, (k % 4) * 0.7 * pipe.D])    # above, in or under the pipe, in the ground
        for point in (p, low):
            verdict = pipe.collision(point)
            assert verdict == reference_collision(pipe, point)
            verdicts.add(verdict)
    assert verdicts == {None, "below pipe top", "below ground"}


def test_height_caps_bound_the_axis_where_a_search_from_the_sample_can_land(pipe):
    """No axis point within SAMPLE_REACH samples of sample k is above z_cap_list[k] (the collision shortcut's bound)."""
    axis = pipe._axis
    h, K = axis.spacing, axis.n_samples
    reach = centreline.SAMPLE_REACH
    s_fine = np.linspace(0.0, pipe.length, 40 * K)
    z = np.array([centreline.point1(axis, s)[2] for s in s_fine])
    for s, zs in zip(s_fine, z):
        k_near = round(s / h)
        for k in range(max(0, k_near - reach), min(K, k_near + reach + 1)):
            if abs(s - k * h) <= reach * h:
                assert zs <= axis.z_cap_list[k]
    # and the bound is not loose by more than a few samples' rise (it must not hide a real collision test)
    assert max(cap - zk for cap, zk in zip(axis.z_cap_list, axis.points[:, 2])) < 2.0 * h


def test_collision_shortcut_agrees_with_the_full_test_near_the_pipe_top(pipe):
    """Points just above and below the bound: the shortcut's verdict is the full test's (no hint and with one)."""
    axis, half = pipe._axis, NEAREST_WINDOW + pipe.D
    rng = np.random.default_rng(14)
    s_true = rng.uniform(0.0, pipe.length, 1500)
    points = pipe.point_at(s_true) + rng.normal(0.0, 0.4 * pipe.D, (1500, 3))
    points[:, 2] = pipe.point_at(s_true)[:, 2] + rng.uniform(-0.6, 1.2, 1500) * pipe.D
    verdicts = set()
    for s, p in zip(s_true, points):
        expected = reference_collision(pipe, p)
        assert pipe.collision(p) == expected
        s_hint = float(s + rng.normal(0.0, 0.2))
        s_ref, beyond = reference_closest(axis, p, 2, s_hint, half)
        k = centreline.closest_sample(axis, p, 2, s_hint, half)
        assert centreline.closest_from_sample(axis, p, 2, k) == (s_ref, beyond)
        verdicts.add(pipe.collision(p, s_hint=s_hint))
    assert verdicts == {None, "below pipe top", "below ground"}
