"""Closed-loop missions on RotorPy's ``Multirotor`` through the runner's plant seam, against our plant.

:class:`vs_lib.vehicle.rotorpy_plant.RotorPyPlant` puts RotorPy behind the
:class:`vs_lib.vehicle.Plant` surface; ``sim.run(..., plant=...)`` flies it.
The missions: ESKF-PRE-VMPC and IBVS on a 5 m level straight pipe (the
first segment of the default track, shortened to keep this file near a
minute: a RotorPy step costs some hundred times ours) in the paper's wind (mean 3 m/s along +y_W), seed 0, on both
plants. Without wind a straight pipe is flown exactly on the axis
(both RMSEs are 0 on both plants), so the wind case is the one that
compares anything; it also exercises the wind path into RotorPy, which
acts only through its aerodynamic terms.

Measured while writing this test (RMSE of theta - pi/2 in rad, of r
normalized; ours / RotorPy):

* eskf-pre-vmpc: theta 0.01626 / 0.01643, r 0.08295 / 0.08292,
  positions apart by 8.0 mm at most (6.2 mm on average);
* ibvs: theta 0.00499 / 0.00499, r 0.2850 / 0.2843, 5.6 mm at most.

On 6 m and on the full first segment (8 m) they agree as closely (e.g.
theta 0.0120 / 0.0121, r 0.0612 / 0.0612 for ESKF-PRE-VMPC on 8 m). The
tolerance is 10 % on each RMSE.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("rotorpy")

from vs_lib import sim
from vs_lib.model.geometry import rotation_wb
from vs_lib.sim import scenarios
from vs_lib.vehicle import (
    Plant,
    Quadrotor,
    QuadrotorParams,
    rotorpy_plant,
)
from vs_lib.vehicle.rotorpy_plant import (
    IRIS_K_ETA,
    ROTORPY_DEFAULT_K_W,
    RotorPyOptions,
    RotorPyPlant,
    rotorpy_quad_params,
)
from vs_lib.world.pipeline import Pipeline

PIPE_LENGTH = 5.0            # m: 3 m inspected between start_s = 1 m and the 1 m end margin
CONTROLLERS = ("eskf-pre-vmpc", "ibvs")
RMSE_REL_TOL = 0.10          # relative agreement of each RMSE between the plants
PATH_APART_MIN = 1e-4        # m: the two plants are not the same code ...
PATH_APART_MAX = 0.05        # m: ... but fly the same mission
X, Y, Z = 0, 1, 2            # axes of W (and B)


def _scenario():
    return scenarios.paper_sim(wind=True, pipeline=Pipeline.straight(PIPE_LENGTH))


@pytest.fixture(scope="module", params=CONTROLLERS)
def flights(request):
    """``(ours, rotorpy, built)``: the two results of one controller's mission and the RotorPy plants built."""
    sc = _scenario()
    built = []

    def rotorpy_factory(vehicle, physics_hz):
        plant = RotorPyPlant(vehicle, physics_hz)
        built.append(plant)
        return plant

    ours = sim.run(sc, request.param, seed=0)
    theirs = sim.run(sc, request.param, seed=0, plant=rotorpy_factory)
    return ours, theirs, built


def test_both_plants_complete_the_mission(flights):
    ours, theirs, _ = flights
    assert ours.metrics["success"], ours.metrics["failure_reason"]
    assert theirs.metrics["success"], theirs.metrics["failure_reason"]


def test_rmses_agree_between_the_plants(flights):
    ours, theirs, _ = flights
    for key in ("rmse_theta", "rmse_r"):
        a, b = ours.metrics[key], theirs.metrics[key]
        assert a > 0.0 and b > 0.0, (key, a, b)          # the wind pushed both off the axis
        assert abs(b - a) <= RMSE_REL_TOL * a, (key, a, b)


def test_the_rotorpy_mission_flew_on_rotorpy(flights):
    ours, theirs, built = flights
    (plant,) = built
    assert isinstance(plant, RotorPyPlant)
    sc = _scenario()
    steps_per_tick = round(sc.physics_hz / sc.state_sensor.rate_hz)
    # every physics step of the mission was a RotorPy step
    assert plant.n_steps == (theirs.log.t.size - 1) * steps_per_tick
    n = min(ours.log.t.size, theirs.log.t.size)
    apart = np.linalg.norm(ours.log.p[:n] - theirs.log.p[:n], axis=1).max()
    assert PATH_APART_MIN < apart < PATH_APART_MAX, apart


# --------------------------------------------------------------------------- the adapter, open loop
def test_the_mapping_passes_our_rate_gains_not_rotorpys_default():
    """RotorPy's default k_w = 1 1/s makes every controller lose the pipe; the adapter passes rate_kp."""
    P = scenarios.paper_sim().vehicle
    qp = rotorpy_quad_params(P)
    np.testing.assert_array_equal(qp["k_w"], P.rate_kp)
    plant = RotorPyPlant(P, 500.0)
    np.testing.assert_array_equal(plant.multirotor.k_w, P.rate_kp)
    assert np.all(np.asarray(plant.multirotor.k_w) > 10 * ROTORPY_DEFAULT_K_W)
    assert "default ``k_w = 1``" in rotorpy_plant.__doc__      # and it says why


def test_the_mapping_matches_rotor_drag_at_hover_and_the_iris_rotors():
    P = QuadrotorParams.iris()
    qp = rotorpy_quad_params(P)
    w_hover = math.sqrt(P.weight / 4.0 / IRIS_K_ETA)
    assert 4.0 * qp["k_d"] * w_hover == pytest.approx(P.drag_coeff[X])
    assert qp["k_z"] == 0.0 and qp["c_Dx"] == qp["k_h"] == qp["k_flap"] == 0.0
    assert qp["rotor_speed_max"] == pytest.approx(1100.0)
    assert qp["k_m"] == pytest.approx(P.yaw_moment_coeff * IRIS_K_ETA)
    assert qp["tau_m"] == P.motor_tau
    assert rotorpy_quad_params(P, rotor_drag=False)["k_d"] == 0.0


def test_reset_round_trips_the_state_through_rotorpys_quaternion_order():
    plant = RotorPyPlant(QuadrotorParams.iris(), 500.0)
    assert isinstance(plant, Plant)
    p, v, psi, omega = (1.0, -2.0, 2.3), (0.1, 0.2, -0.3), (0.1, -0.2, 2.5), (0.3, -0.1, 0.2)
    plant.reset(p=p, v=v, psi=psi, omega=omega)
    np.testing.assert_allclose(plant.p, p)
    np.testing.assert_allclose(plant.v, v)
    np.testing.assert_allclose(plant.psi, psi, atol=1e-12)
    np.testing.assert_allclose(plant.omega, omega)
    np.testing.assert_allclose(plant.R, rotation_wb(psi), atol=1e-12)
    fp, fv, fR, fw = plant.state_floats()
    assert fp == p and fv == v and fw == omega
    np.testing.assert_allclose(np.array(fR), rotation_wb(psi), atol=1e-12)


def _fly_open_loop(plant, vehicle, wind_W):
    """``{"p", "v", "psi", "omega"}`` (500, 3) each: 1 s at 500 Hz of the uncompensated weight and a rate pulse."""
    plant.reset(p=(1.0, -2.0, 2.3), psi=(0.0, 0.0, 0.7))
    rows = {"p": [], "v": [], "psi": [], "omega": []}
    for k in range(500):
        t = k / 500.0
        w = (0.3, 0.0, 0.2) if 0.2 <= t < 0.5 else (0.0, 0.0, 0.0)
        plant.step(vehicle.weight, w, wind_W)
        for key, rows_of_key in rows.items():
            rows_of_key.append(getattr(plant, key))
    return {key: np.array(r) for key, r in rows.items()}


def test_the_adapter_applies_the_thrust_map_and_the_wind_like_our_plant():
    """Measured: apart by 1.1 cm, 1.9 cm/s, 3.6e-3 rad (yaw: our rate integrator), 1.2e-2 rad/s."""
    P = scenarios.paper_sim().vehicle
    assert P.thrust_map_gain == pytest.approx(0.95)
    wind = (0.0, 3.0, 0.0)
    a = _fly_open_loop(Quadrotor(P, 500.0), P, wind)
    b = _fly_open_loop(RotorPyPlant(P, 500.0), P, wind)
    # 95 % of the weight: it sinks about g/20 t^2/2 = 0.25 m in 1 s (it would hold height without the map)
    assert 0.2 < 2.3 - b["p"][-1, Z] < 0.3
    # the wind carries it along +y (without wind the pulse drives it to -0.35 m/s)
    assert b["v"][-1, Y] > 0.3
    tolerance = {"p": 0.03, "v": 0.04, "psi": 1e-2, "omega": 3e-2}     # m, m/s, rad, rad/s
    for key, tol in tolerance.items():
        assert np.abs(a[key] - b[key]).max() < tol, key


def test_the_adapter_clips_the_body_rate_command():
    P = QuadrotorParams.iris(max_body_rate=(0.5, 0.5, 0.5))
    plant = RotorPyPlant(P, 500.0)
    plant.reset(p=(0.0, 0.0, 2.0))
    peak = 0.0
    for _ in range(150):                               # 0.3 s of a 2 rad/s roll and -2 rad/s yaw command
        plant.step(P.weight, (2.0, 0.0, -2.0))
        peak = max(peak, plant.omega[X])
    assert abs(plant.omega[X] - 0.5) < 0.05 and peak < 0.6
    assert abs(plant.omega[Z] + 0.5) < 0.05


def test_the_factory_builds_plants_with_its_options():
    opts = RotorPyOptions(rtol=1e-6, atol=1e-9)
    plant = RotorPyPlant.factory(opts)(QuadrotorParams.iris(), 500.0)
    assert isinstance(plant, RotorPyPlant) and plant.options == opts
    assert plant.multirotor.integrator_kwargs["rtol"] == 1e-6
    assert RotorPyPlant.factory()(QuadrotorParams.iris(), 500.0).options == RotorPyOptions()


@pytest.mark.parametrize("build, error, match", [
    (lambda: RotorPyPlant(QuadrotorParams.iris(), 0.0), ValueError, r"RotorPyPlant\.physics_hz"),
    (lambda: RotorPyPlant(QuadrotorParams.iris(), 50.0), ValueError,
     r"physics_hz must be >= 2 max\(rate_kp\) = 80 Hz"),
    (lambda: RotorPyPlant(QuadrotorParams.iris(), 500.0, options="fast"), TypeError, r"RotorPyPlant\.options"),
    (lambda: RotorPyPlant.factory("fast"), TypeError, r"RotorPyPlant\.factory: options"),
    (lambda: RotorPyOptions(k_eta=-1.0), ValueError, r"RotorPyOptions\.k_eta must be a finite number in \(0, inf\)"),
    (lambda: RotorPyOptions(rtol=1.0), ValueError, r"RotorPyOptions\.rtol"),
    (lambda: rotorpy_quad_params(QuadrotorParams.iris(motor_tau=0.0)), ValueError, r"motor_tau must be in \(0, 1\] s"),
    (lambda: rotorpy_quad_params(QuadrotorParams.iris(drag_coeff=(0.5, 0.6, 0.0))), ValueError, r"drag_coeff"),
    (lambda: rotorpy_quad_params("iris"), TypeError, r"vehicle must be a QuadrotorParams"),
    (lambda: RotorPyPlant(QuadrotorParams.iris(), 500.0).reset(p=(0.0, math.nan, 0.0)), ValueError, r"RotorPyPlant\.reset\.p"),
])
def test_bad_inputs_are_refused_where_they_enter(build, error, match):
    with pytest.raises(error, match=match):
        build()


@pytest.mark.parametrize("c, w, wind, match", [
    (math.nan, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), r"RotorPyPlant\.step\.c_cmd"),
    (10.0, (0.0, math.inf, 0.0), (0.0, 0.0, 0.0), r"RotorPyPlant\.step\.omega_cmd"),
    (10.0, (0.0, 0.0), (0.0, 0.0, 0.0), r"RotorPyPlant\.step\.omega_cmd .* shape \(3,\)"),
    (10.0, (0.0, 0.0, 0.0), (0.0, math.nan, 0.0), r"RotorPyPlant\.step\.wind_W"),
])
def test_step_refuses_non_finite_commands_and_wind(c, w, wind, match):
    plant = RotorPyPlant(QuadrotorParams.iris(), 500.0)
    with pytest.raises(ValueError, match=match):
        plant.step(c, w, wind)
