"""The compiled plant step and autopilot command (vs_lib/vehicle/plant_function.py) against their Python references.

The references are :func:`vs_lib.vehicle.plant.step_floats` and
:meth:`vs_lib.vehicle.autopilot.VelocityAutopilot.command`; the
compiled functions must give the same floats to the last bit (signed zeros
included, NaN where the reference gives NaN), over random states, commands
and winds and over inputs picked to take every branch: the rate clip, the
integrator clamps, the mixer's roll/pitch scaling, lowered collective, idle
collective and yaw clip, the small-angle series of the attitude update, the
drag flag, the tilt limit, the collective clip, the level-attitude branch,
the yaw wrap both ways and the first call that sets the yaw setpoint.
The fused ``Quadrotor.step_velocity`` (the autopilot's update, then the step)
is checked against :func:`vs_lib.vehicle.plant.step_velocity` on the Python
plant. Without a C compiler the plant runs the Python references.
"""

from __future__ import annotations

import copy
import dataclasses
import math

import casadi as ca
import numpy as np
import pytest

from vs_lib import sim
from vs_lib.model.compile_cache import compiled, find_compiler
from vs_lib.sim import scenarios
from vs_lib.vehicle import plant_function as PF
from vs_lib.vehicle.autopilot import VelocityAutopilot, VelocityAutopilotParams
from vs_lib.vehicle.mixer import _mix
from vs_lib.vehicle.params import QuadrotorParams
from vs_lib.vehicle.plant import Quadrotor, step_floats
from vs_lib.world.pipeline import Pipeline

needs_cc = pytest.mark.skipif(find_compiler() is None, reason="no C compiler")
needs_hypot = pytest.mark.skipif(not PF.HYPOT_MATCHES, reason="math.hypot is not CPython 3.10/3.11's")


def _iris_no_drag() -> QuadrotorParams:
    return dataclasses.replace(QuadrotorParams.iris(), drag_coeff=(0.0, 0.0, 0.0))


PRESETS = [QuadrotorParams.iris, QuadrotorParams.crazyflie_modified, _iris_no_drag]


def same_bits(a, b) -> bool:
    """Equal floats to the bit (the sign of zero too); NaN equals NaN."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    nan = np.isnan(a)
    return bool(np.array_equal(nan, np.isnan(b)) and np.array_equal(a[~nan], b[~nan])
                and np.array_equal(np.signbit(a[~nan]), np.signbit(b[~nan])))


def test_same_bits_can_fail():
    assert same_bits([0.0, math.nan], [0.0, math.nan])
    assert not same_bits([0.0], [-0.0])
    assert not same_bits([1.0], [1.0 + 2.0 ** -52])
    assert not same_bits([math.nan], [1.0])


@needs_cc
@needs_hypot
def test_compiled_hypot_is_cpythons_math_hypot():
    """``_hypot`` compiled gives ``math.hypot``'s floats (C's ``hypot`` differs for about 1 pair in 500)."""
    with PF.literal_sx():
        x, y = ca.SX.sym("x"), ca.SX.sym("y")
        fun, how = compiled(ca.Function("py_hypot", [x, y], [PF._hypot(x, y)]), PF.FLAGS)
    assert how in ("compiled", "cached")
    xs, ys, out = np.zeros(1), np.zeros(1), np.zeros(1)
    buf, call = fun.buffer()
    buf.set_arg(0, memoryview(xs))
    buf.set_arg(1, memoryview(ys))
    buf.set_res(0, memoryview(out))
    rng = np.random.default_rng(5)
    pairs = [(a * 10.0 ** e, b * 10.0 ** e * f) for a, b, e, f in
             zip(rng.normal(size=20000), rng.normal(size=20000), rng.integers(-310, 308, 20000),
                 rng.choice([1.0, 1e-3, 1e-9, 0.0], 20000))]
    pairs += [(0.0, -0.0), (math.inf, math.nan), (math.nan, 1.0), (-math.inf, 2.0), (5e-324, 1e-320),
              (2.0 ** -1024, 2.0 ** -1025), (1.7e308, 1.7e308), (3.0, 4.0)]
    for a, b in pairs:
        xs[0], ys[0] = a, b
        call()
        assert same_bits(out, [math.hypot(a, b)]), (a, b)


# ----------------------------------------------------------------------------- plant
def random_state(rng, P: QuadrotorParams) -> np.ndarray:
    """A plant state (N_X,): any attitude, rates from zero to beyond the clip, the integrator near its clamp."""
    q = rng.normal(0.0, 1.0, 4)
    if rng.random() < 0.3:
        q = np.array([1.0, 0.0, 0.0, 0.0]) + rng.choice([0.0, 1e-9]) * rng.normal(0.0, 1.0, 4)
    q /= np.linalg.norm(q)
    w_scale = rng.choice([0.0, 1e-10, 1.0, 10.0])
    return np.concatenate([rng.normal(0.0, 5.0, 3), rng.normal(0.0, 3.0, 3), q, rng.normal(0.0, w_scale, 3),
                           rng.uniform(P.rotor_thrust_min, P.rotor_thrust_max, 4),
                           rng.uniform(-1.2, 1.2, 3) * P.rate_integral_limit, rng.normal(0.0, w_scale, 3)])


def random_input(rng, P: QuadrotorParams):
    """(collective N, rate command (3,) rad/s, wind (3,) m/s): idle to beyond saturation, zeros of both signs."""
    c = P.weight * rng.choice([rng.uniform(-0.5, 3.0), 0.0, -0.0, 1.0])
    w = rng.normal(0.0, rng.choice([0.0, 1e-10, 1.0, 5.0, 20.0]), 3) * rng.choice([1.0, -1.0])
    wind = rng.normal(0.0, rng.choice([0.0, 3.0]), 3)
    return c, w, wind


def _collective_branches(k: tuple, c_cmd) -> set:
    """The mixer's collective branches that a collective command takes (per-rotor share above the top, idle)."""
    f = k[2] * float(c_cmd)
    return ({"collective lowered"} if f > k[4] else set()) | ({"idle"} if f <= k[3] else set())


@needs_cc
@pytest.mark.parametrize("preset", PRESETS)
def test_compiled_step_equals_the_python_step_to_the_bit(preset):
    P = preset()
    quad = Quadrotor(P, 500.0)
    assert quad.backend in ("compiled", "cached")
    rng = np.random.default_rng(7)
    branches = set()
    k = quad._constants
    mrx = k[30]
    ilim = k[29]
    for _ in range(3000):
        s = random_state(rng, P)
        c, w, wind = random_input(rng, P)
        quad._x[:] = s
        quad.step(c, w, wind)
        ref = step_floats(k, s.tolist(), c, w, wind)
        assert same_bits(quad._x, ref), (s.tolist(), c, w.tolist(), wind.tolist())
        if abs(w[0]) > mrx:
            branches.add("rate clip")
        if abs(ref[17]) == ilim:
            branches.add("integrator clamp")
        ang2 = sum((0.5 * (s[10 + i] + ref[10 + i]) * k[0]) ** 2 for i in range(3))
        branches.add("series" if ang2 <= 1e-16 else "exact exp")
        branches |= _collective_branches(k, c)
    assert branches >= {"rate clip", "integrator clamp", "exact exp", "collective lowered", "idle"}


@needs_cc
def test_mixer_branches_through_the_compiled_step():
    """Unsaturated, roll/pitch scaled to the range, collective lowered, scaled at low collective, idle, yaw clipped.

    Each case is the per-rotor shares ``(f, rx, ry, yz)`` that a resting plant's rate loop roughly
    demands for the rate command given (its branch checked on those nominal shares), and the
    series branch of the attitude update at rest.
    """
    P = QuadrotorParams.iris()
    quad = Quadrotor(P, 500.0)
    k = quad._constants
    tmin, tmax, half_range = k[3], k[4], k[5]
    mid = 0.5 * (tmin + tmax)
    cases = [(mid, 0.3, 0.1, 0.0, "none"), (mid, 10.0, 10.0, 0.0, "scaled"), (1.1 * tmax, 0.2, 0.0, 0.0, "lowered"),
             (tmin + 0.1, 1.0, 0.5, 0.0, "low"), (-1.0, 1.0, 1.0, 1.0, "idle"),
             (mid, 0.1, 0.0, 50.0, "yaw+"), (mid, 0.1, 0.0, -50.0, "yaw-")]
    rng = np.random.default_rng(3)
    for f, rx, ry, yz, branch in cases:
        d = _mix(f, rx, ry, yz, tmin, tmax, half_range)
        assert all(tmin <= t <= tmax for t in d)
        spread = max(abs(rx + ry), abs(rx - ry))
        assert (branch == "scaled") == (spread > half_range)
        assert (branch == "lowered") == (f > tmax - min(spread, half_range))
        assert (branch in ("low", "idle")) == (f - spread < tmin and f <= tmax - spread)
        assert (branch == "idle") == (d == (tmin,) * 4)
        if branch.startswith("yaw"):
            assert abs(d[0] - d[2]) < 4 * abs(yz)          # clipped: far less than the demanded split
        # the torque demand that gives these per-rotor shares, through the rate loop of a resting plant
        s = random_state(rng, P)
        s[10:13] = s[20:23] = 0.0
        s[17:20] = 0.0
        J, kp = k[12:15], k[20:23]
        w_cmd = [rx / k[10] / J[0] / kp[0], ry / k[10] / J[1] / kp[1], yz / k[11] / J[2] / kp[2]]
        quad._x[:] = s
        quad.step(f / k[2], w_cmd, (1.0, -2.0, 0.5))
        assert same_bits(quad._x, step_floats(k, s.tolist(), f / k[2], w_cmd, (1.0, -2.0, 0.5)))
    quad.reset(p=(0.0, 0.0, 2.0), psi=(0.1, -0.2, 0.3))                 # at rest: the series branch
    s = quad._x.copy()
    quad.step(P.weight, (0.0, -0.0, 0.0), (0.0, 0.0, 0.0))
    ref = step_floats(k, s.tolist(), P.weight, (0.0, -0.0, 0.0), (0.0, 0.0, 0.0))
    assert same_bits(quad._x, ref) and ref[10:13] == (0.0, 0.0, 0.0)


@needs_cc
@pytest.mark.parametrize("preset", PRESETS)
@pytest.mark.parametrize("where", ["c", "omega", "wind"])
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_compiled_step_non_finite_inputs_as_the_python_step(preset, where, bad):
    """NaN reaches the state as in Python (not through the wind without drag); infinities saturate or give NaN."""
    P = preset()
    quad = Quadrotor(P, 500.0)
    quad.reset(p=(0.0, 0.0, 2.0), psi=(0.05, -0.03, 0.3), omega=(0.1, 0.0, -0.2))
    s = quad._x.copy()
    c, w, wind = P.weight, [0.1, -0.2, 0.05], [1.0, 2.0, 0.0]
    if where == "c":
        c = bad
    elif where == "omega":
        w[1] = bad
    else:
        wind[0] = bad
    quad.step(c, w, wind)
    ref = step_floats(quad._constants, s.tolist(), c, w, wind)
    assert same_bits(quad._x, ref)
    if math.isnan(bad) and not (where == "wind" and not any(P.drag_coeff)):
        assert np.isnan(quad.p).all()


def test_the_python_step_without_a_compiler(monkeypatch):
    monkeypatch.setattr(PF, "find_compiler", lambda: None)
    P = QuadrotorParams.iris()
    quad = Quadrotor(P, 500.0)
    assert quad.backend == "python (no C compiler)" and quad._fun is None
    quad.reset(p=(0.0, 0.0, 2.0), psi=(0.05, -0.03, 0.3))
    s = quad._x.copy()
    quad.step(P.weight, (0.1, 0.0, 0.2), (0.0, 1.0, 0.0))
    assert same_bits(quad._x, step_floats(quad._constants, s.tolist(), P.weight, (0.1, 0.0, 0.2), (0.0, 1.0, 0.0)))
    ap, twin = VelocityAutopilot(P), VelocityAutopilot(P)
    s = quad._x.copy()
    c, w = quad.step_velocity(ap, (0.5, 0.0, 0.1), 0.2)
    c_ref, w_ref = twin.command((0.5, 0.0, 0.1), 0.2, *Quadrotor.state_floats(quad_at(P, s)))
    assert c == c_ref and same_bits(w, w_ref) and quad.n_steps == 2


def quad_at(P: QuadrotorParams, s: np.ndarray) -> Quadrotor:
    """A Python plant in the state ``s``."""
    quad = Quadrotor(P, 500.0, compile_step=False)
    quad._x[:] = s
    return quad


def test_compile_false_keeps_python_and_gives_the_same_flight():
    P = QuadrotorParams.iris()
    quads = [Quadrotor(P, 500.0, compile_step=False), Quadrotor(P, 500.0)]
    aps = [VelocityAutopilot(P), VelocityAutopilot(P)]
    assert quads[0].backend == "python"
    for quad in quads:
        quad.reset(p=(0.0, 0.0, 2.0), psi=(0.05, -0.03, 3.1))
    for step in range(400):
        for quad, ap in zip(quads, aps):
            if step % 2 == 0:
                c, w = quad.step_velocity(ap, (1.0, -0.5, 0.2), 0.8, 0.004, (0.0, 2.0, 0.0))
            else:
                quad.step(c, w, (0.0, 2.0, 0.0))
    assert same_bits(quads[0]._x, quads[1]._x)
    assert same_bits(aps[0].integrator, aps[1].integrator) and aps[0].yaw_sp == aps[1].yaw_sp


def test_a_copied_plant_steps_on_its_own_arrays():
    quad = Quadrotor(QuadrotorParams.iris(), 500.0)
    quad.reset(p=(0.0, 0.0, 2.0))
    twin = copy.deepcopy(quad)
    twin.step(20.0, (0.0, 0.0, 0.0))
    assert quad.n_steps == 0 and quad.p[2] == 2.0 and twin.p[2] != 2.0 and twin.backend == quad.backend


# ----------------------------------------------------------------------------- autopilot + step
def _pair(P, prm):
    """A compiled and a Python (quadrotor, autopilot) pair."""
    fast = (Quadrotor(P, 500.0), VelocityAutopilot(P, prm))
    ref = (Quadrotor(P, 500.0, compile_step=False), VelocityAutopilot(P, prm))
    assert fast[0].backend in ("compiled", "cached") and ref[0].backend == "python"
    return fast, ref


def _agree(fast, ref, out_f, out_r) -> bool:
    (qf, af), (qr, ar) = fast, ref
    return (same_bits([out_f[0], *out_f[1], *af.integrator], [out_r[0], *out_r[1], *ar.integrator])
            and same_bits(qf._x, qr._x) and (af.yaw_sp is None) == (ar.yaw_sp is None)
            and same_bits(af.yaw_sp or 0.0, ar.yaw_sp or 0.0))


@needs_cc
@needs_hypot
@pytest.mark.parametrize("yaw_mode", ["integrate", "rate"])
def test_compiled_step_velocity_equals_the_python_autopilot_and_step_to_the_bit(yaw_mode):
    """``Quadrotor.step_velocity`` compiled against ``step_velocity``: ``VelocityAutopilot.command``, then ``step_floats``."""
    P = QuadrotorParams.iris()
    prm = VelocityAutopilotParams(yaw_mode=yaw_mode)
    fast, ref = _pair(P, prm)
    rng = np.random.default_rng(11)
    branches = set()
    c_max = fast[1].compiled_constants[11]
    for i in range(4000):
        if i % 40 == 0:
            fast[1].reset()
            ref[1].reset()
            if yaw_mode == "integrate":
                branches.add("first call")
        s = random_state(rng, P)
        if rng.random() < 0.3:                                   # level, heading only
            s[6:10] = (1.0, 0.0, 0.0, 0.0) if rng.random() < 0.5 else (math.cos(0.3), 0.0, 0.0, math.sin(0.3))
        s[3:6] *= rng.choice([0.0, 1.0])
        fast[0]._x[:] = s
        ref[0]._x[:] = s
        v_cmd = rng.normal(0.0, 3.0, 3) * rng.choice([0.0, 1.0, 10.0])
        yaw_rate = rng.normal(0.0, 2.0) * rng.choice([0.0, 1.0, 100.0])
        dt = rng.choice([None, 0.004, 0.5])
        if rng.random() < 0.1 and yaw_mode == "integrate" and ref[1].yaw_sp is not None:
            sp = rng.choice([math.pi - 1e-3, -math.pi + 1e-3])       # the wrap, both ways
            fast[1].yaw_sp = ref[1].yaw_sp = sp
            yaw_rate = math.copysign(1.0, sp)
            dt = 0.01
            branches.add("wrap +" if sp > 0 else "wrap -")
        wind = rng.normal(0.0, 3.0, 3)
        out_f = fast[0].step_velocity(fast[1], v_cmd, yaw_rate, dt, wind)
        out_r = ref[0].step_velocity(ref[1], v_cmd, yaw_rate, dt, wind)
        assert _agree(fast, ref, out_f, out_r), (s.tolist(), v_cmd, yaw_rate, dt)
        lim = prm.vel_integral_limit_xy
        if math.isclose(math.hypot(*ref[1].integrator[:2]), lim, rel_tol=1e-12):
            branches.add("integrator clamp")
        if out_r[0] == 0.0 or out_r[0] == c_max:
            branches.add("collective clip")
        if any(abs(x) == m for x, m in zip(out_r[1], prm.max_rate)):
            branches.add("rate clip")
        if out_r[1][0] == 0.0 and out_r[1][1] == 0.0:
            branches.add("level")
    expected = {"integrator clamp", "collective clip", "rate clip", "level"}
    if yaw_mode == "integrate":
        expected |= {"first call", "wrap +", "wrap -"}
    assert branches >= expected
    # a plain step after step_velocity uses its own command again, not the autopilot's
    for quad in (fast[0], ref[0]):
        quad.step(P.weight, (0.3, 0.0, 0.0), (0.0, 0.0, 0.0))
    assert same_bits(fast[0]._x, ref[0]._x)


@needs_cc
@needs_hypot
def test_compiled_step_velocity_tilt_limit_and_nan_as_python():
    P = QuadrotorParams.iris()
    fast, ref = _pair(P, VelocityAutopilotParams())
    outputs = {}
    for v_cmd in ((30.0, -20.0, 0.0), (0.0, 0.0, -50.0), (math.nan, 0.0, 0.0), (0.0, 0.0, math.inf)):
        for quad, ap in (fast, ref):
            quad.reset(p=(0.0, 0.0, 2.0))
            ap.reset()
        out_f = fast[0].step_velocity(fast[1], v_cmd, 0.0)
        out_r = ref[0].step_velocity(ref[1], v_cmd, 0.0)
        assert _agree(fast, ref, out_f, out_r)
        outputs[v_cmd] = np.array([out_f[0], *out_f[1], *fast[1].integrator])
        if v_cmd[0] != v_cmd[0]:
            assert np.isnan(fast[0].v).all()                                 # a NaN command reaches the state
    assert np.isnan(outputs[(math.nan, 0.0, 0.0)]).any()
    assert np.isfinite(outputs[(0.0, 0.0, math.inf)]).all()                                # an infinite one saturates
    # the tilt limit: integrators at their limit and a descent tilt the demand past 45 deg; from a body
    # tilted 40 deg the same way, the pitch-rate command turns it by the last 5 deg
    for quad, ap in (fast, ref):
        quad.reset(p=(0.0, 0.0, 2.0), psi=(0.0, math.radians(40.0), 0.0))
        ap.reset()
        ap._ix = 5.0
    out_f = fast[0].step_velocity(fast[1], (30.0, 0.0, -50.0), 0.0)
    out_r = ref[0].step_velocity(ref[1], (30.0, 0.0, -50.0), 0.0)
    assert _agree(fast, ref, out_f, out_r)
    assert out_f[1][1] == pytest.approx(fast[1].params.att_kp_rp * math.radians(5.0), rel=1e-9)


def test_step_velocity_is_the_autopilot_then_the_step():
    """The reference itself: ``command`` on ``state_floats``, then ``step`` with its output (the runner's old loop)."""
    P = QuadrotorParams.iris()
    quad, ap = Quadrotor(P, 500.0), VelocityAutopilot(P)
    twin, ap_twin = Quadrotor(P, 500.0, compile_step=False), VelocityAutopilot(P)
    for q in (quad, twin):
        q.reset(p=(0.0, 0.0, 2.0), psi=(0.05, -0.03, 3.1))
    for k in range(50):
        out = quad.step_velocity(ap, (1.0, -0.5, 0.2), 0.8, 0.004, (0.0, 2.0, 0.0))
        c, w = ap_twin.command((1.0, -0.5, 0.2), 0.8, *twin.state_floats(), dt=0.004)
        twin.step(c, w, (0.0, 2.0, 0.0))
        assert out[0] == c and same_bits(out[1], w)
    assert same_bits(quad._x, twin._x) and ap.yaw_sp == ap_twin.yaw_sp


# ----------------------------------------------------------------------------- the runner's guard
class _BlowUp(Quadrotor):
    """The plant whose velocity jumps to 1e308 after 1 s: its position overflows to inf."""

    __slots__ = ()

    def _blow_up(self):
        if self.n_steps == int(self.physics_hz):
            self._x[3:6] = 1e308

    def step(self, c_cmd, omega_cmd, wind_W=(0.0, 0.0, 0.0)):
        self._blow_up()
        super().step(c_cmd, omega_cmd, wind_W)

    def step_velocity(self, autopilot, v_cmd_W, yaw_rate_cmd, dt=None, wind_W=(0.0, 0.0, 0.0)):
        self._blow_up()
        return super().step_velocity(autopilot, v_cmd_W, yaw_rate_cmd, dt, wind_W)


@pytest.mark.parametrize("compile_step", [None, False])
def test_a_blown_up_state_ends_the_run_as_non_finite_with_its_log(compile_step):
    sc = scenarios.paper_sim(pipeline=Pipeline.straight(10.0, 1.5), t_max=3.0)
    res = sim.run(sc, "ibvs", seed=0, plant=lambda vehicle, hz: _BlowUp(vehicle, hz, compile_step=compile_step))
    assert res.metrics["failure_reason"] == "non-finite state"
    assert np.isfinite(res.log.p[:-1]).all() and not np.isfinite(res.log.p[-1]).all()
    assert res.log.t[-1] == pytest.approx(1.01, abs=1e-9)
