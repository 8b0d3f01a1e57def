"""The exercises of notebook 04 (notebooks/04_ibvs_and_ibvs_mpc.ipynb): the IBVS law and its gains.

``ibvs-law`` writes the IBVS twist with the weighted pseudo-inverse, checked
against :func:`vs_lib.controllers.ibvs.ibvs_twist` on seeded random inputs;
``ibvs-gain`` chooses the gains, checked by flying IBVS from 0.3 m beside a
straight pipe against :data:`IBVS_GAIN_SPEC`; ``first-roll`` predicts the
sign of the first roll-rate command from that start, checked against a
short IBVS flight (the check flies it and reads the answer from the log).
Importing this module registers them with :mod:`vs_lib.teaching.exercises`.
"""

from __future__ import annotations

import math

import numpy as np

from vs_lib import sim
from vs_lib.controllers.ibvs import IBVSController, IBVSParams, ibvs_twist
from vs_lib.sim import scenarios
from vs_lib.teaching.exercises import Exercise, Wrong, _build, _compare, _pair, _rng, register
from vs_lib.world.pipeline import Pipeline


def _check_ibvs_law(fn):
    rng = _rng("ibvs-law")
    W = np.diag([1.0, 1.0, 1.0, 50.0, 50.0, 1.0])
    samples = [(rng.normal(size=(2, 6)), rng.normal(scale=0.1, size=2), np.diag(rng.uniform(0.3, 1.0, 2)), W,
                np.r_[0.5, 0, 0, 0, 0, 0]) for _ in range(5)]
    eye = np.eye(6)
    # with W = I the weighted pseudo-inverse is the plain one, np.linalg.pinv(J) (J has full row rank)
    mistakes = [("the unweighted pseudo-inverse np.linalg.pinv(J)",
                 lambda J, e, g, W_, n: ibvs_twist(J, e, g, eye, n)),
                ("+ instead of - on the error term", lambda J, e, g, W_, n: ibvs_twist(J, -e, g, W_, n)),
                ("the null-space (cruise) term left out", lambda J, e, g, W_, n: ibvs_twist(J, e, g, W_, 0 * n))]
    return _compare(fn, ibvs_twist, samples, ("J", "e", "gain", "W", "nu_cruise"), mistakes=mistakes)


register(Exercise(
    "ibvs-law", "04_ibvs_and_ibvs_mpc", "IBVS",
    "Write ibvs(J, e, gain, W, nu_cruise) -> (6,): the IBVS twist of Section 1 for the image Jacobian J (2, 6), the "
    "feature error e (2,), the gain matrix Lambda = gain (2, 2), the weights W (6, 6) of the pseudo-inverse and the "
    "cruise twist nu_cruise (6,).",
    "nu = -J_W^+ Lambda e + (I - J_W^+ J) nu_cruise with the weighted pseudo-inverse J_W^+ = W^-1 J^T (J W^-1 J^T)^-1: "
    "the error term drives e to zero exponentially; the null-space term adds the cruise without disturbing chi.",
    _check_ibvs_law, points=2, forbidden=("vs_lib.controllers.ibvs.ibvs_twist",)))


def _settling_time(log, band):
    r = log.chi_true[:, 1]
    out = np.flatnonzero(~(np.abs(r) < band))
    if out.size == 0:
        return 0.0
    return float(log.t[out[-1] + 1]) if out[-1] + 1 < log.t.size else math.inf


IBVS_GAIN_SPEC = {"settle_s": 3.5, "band": 0.02, "max_r": 0.3}


def _check_ibvs_gain(gain):

    g = _pair(gain, "(lambda_theta, lambda_r)")
    sc = scenarios.paper_sim(pipeline=Pipeline.straight(12.0, 1.5), start_lateral=0.3, t_max=8.0)
    ctrl = IBVSController(_build(IBVSParams, gain=g))
    res = sim.run(sc, ctrl, seed=0)
    ts = _settling_time(res.log, IBVS_GAIN_SPEC["band"])
    peak = float(np.nanmax(np.abs(res.log.chi_true[:, 1])))
    m = res.metrics
    if m["failure_reason"] not in (None, sim.TIMEOUT):
        raise Wrong(f"the flight failed: {m['failure_reason']} at {m['sim_time_s']:.1f} s.")
    if peak > IBVS_GAIN_SPEC["max_r"]:
        raise Wrong(f"|r| peaked at {peak:.3f} > {IBVS_GAIN_SPEC['max_r']}: the gain is too high (the loop "
                    f"overshoots through the autopilot's lag).")
    if ts > IBVS_GAIN_SPEC["settle_s"]:
        raise Wrong(f"r settled into |r| < {IBVS_GAIN_SPEC['band']} only after {ts:.2f} s "
                    f"(> {IBVS_GAIN_SPEC['settle_s']} s): the gain is too low.")
    return f"r settled within {ts:.2f} s (spec {IBVS_GAIN_SPEC['settle_s']} s), peak |r| {peak:.3f}."


register(Exercise(
    "ibvs-gain", "04_ibvs_and_ibvs_mpc", "IBVS",
    f"Choose the IBVS gains (lambda_theta, lambda_r) so that, starting 0.3 m beside a straight pipe, r settles "
    f"into |r| < {IBVS_GAIN_SPEC['band']} within {IBVS_GAIN_SPEC['settle_s']} s and |r| never exceeds "
    f"{IBVS_GAIN_SPEC['max_r']}.",
    "a first-order loop with rate lambda settles to 2 % in about 4/lambda seconds; the autopilot adds lag.",
    _check_ibvs_gain, points=3, kind="tune"))


#: The options of ``first-roll``: the sign of the first roll-rate command, each with its reason.
FIRST_ROLL_OPTIONS = {
    "a": "a positive roll rate (omega_x > 0: the right side dips and the thrust tilts towards -y_B): r > 0 says "
         "the pipe lies to the vehicle's right, and IBVS asks for a velocity towards it",
    "b": "a negative roll rate (omega_x < 0: the left side dips and the thrust tilts towards +y_B): r > 0 says "
         "the pipe lies to the vehicle's left, and IBVS asks for a velocity towards it",
    "c": "no roll rate at all (omega_x = 0): the weights W make roll fifty times as expensive as a velocity, so "
         "IBVS corrects r by flying sideways without ever rolling",
}

#: The flight of ``first-roll``: IBVS with its default gains from this far beside a straight pipe (m, + = left).
FIRST_ROLL_START = 0.3

#: A roll-rate command smaller than this (rad/s) counts as none.
_ROLL_RATE_TOL = 1e-3


def _first_roll_flight():
    """``(simulated letter, explanation)`` from a 1.5 s IBVS flight from :data:`FIRST_ROLL_START` to the side."""
    sc = scenarios.paper_sim(pipeline=Pipeline.straight(12.0, 1.5), start_lateral=FIRST_ROLL_START, t_max=1.5)
    lg = sim.run(sc, IBVSController(IBVSParams()), seed=0).log
    wx = np.nan_to_num(lg.cmd_omega[:, 0])
    rolling = np.flatnonzero(np.abs(wx) > _ROLL_RATE_TOL)
    started = np.flatnonzero(np.any(np.nan_to_num(lg.cmd_v) != 0.0, axis=1))
    k = int(rolling[0]) if rolling.size else int(started[0]) if started.size else 0
    r0, vy_cmd, lat0 = float(lg.chi_true[k, 1]), float(lg.cmd_v[k, 1]), float(lg.lateral[0])
    k_end = lg.t.size - 1
    r_peak = float(lg.chi_true[np.nanargmax(np.abs(lg.chi_true[:, 1])), 1])
    towards = "towards the pipe" if np.sign(vy_cmd) == -np.sign(lat0) else "away from the pipe"
    chain = (f"r = {r0:+.3f} (the pipe {'right' if r0 > 0 else 'left'} of the image centre; the vehicle started "
             f"{abs(lat0):.2f} m to the {'left' if lat0 > 0 else 'right'} of it) -> IBVS commands the sideways "
             f"velocity v_y = {vy_cmd:+.3f} m/s, {towards} -> ")
    if not rolling.size:
        return "c", chain + f"the autopilot never commanded a roll rate above {_ROLL_RATE_TOL:g} rad/s."
    side, tilt = ("right", "-y") if wx[k] > 0 else ("left", "+y")
    k_roll = int(np.argmax(np.abs(lg.psi[:, 0])))
    chain += (f"a quadrotor can only get a sideways velocity by tilting its thrust, so the autopilot rolls {side}: "
              f"its first roll-rate command is omega_x = {wx[k]:+.3f} rad/s at t = {lg.t[k]:.2f} s, tilting the "
              f"thrust towards {tilt} (roll {np.degrees(lg.psi[k_roll, 0]):+.1f} deg at t = {lg.t[k_roll]:.2f} s) "
              f"-> the lateral velocity follows: v_y = {lg.v[k_end, 1]:+.3f} m/s at t = {lg.t[k_end]:.1f} s.")
    if abs(r_peak) > abs(r0):
        chain += (f" Meanwhile r first grows to {r_peak:+.3f}: the roll swings the camera's view before the "
                  f"velocity brings the pipe back (the wrong-way response of Section 3).")
    return ("a" if wx[k] > 0 else "b"), chain


def _check_first_roll(choice):
    letter = choice.strip().lower().rstrip(")") if isinstance(choice, str) else None
    if letter not in FIRST_ROLL_OPTIONS:
        raise Wrong(f"give one of the letters {', '.join(repr(k) for k in FIRST_ROLL_OPTIONS)} as a string; got "
                    f"{choice!r}.")
    simulated, chain = _first_roll_flight()
    if letter != simulated:
        raise Wrong(f"you chose {letter}) {FIRST_ROLL_OPTIONS[letter]}; the simulated flight gives "
                    f"{simulated}) {FIRST_ROLL_OPTIONS[simulated]}. The flight: {chain}")
    return f"{simulated}) is what the flight does: {chain}"


register(Exercise(
    "first-roll", "04_ibvs_and_ibvs_mpc", "IBVS",
    f"Predict before flying: IBVS starts {FIRST_ROLL_START:g} m beside a straight pipe (to its left, +y_W), so the "
    f"pipe appears off-centre in the image (r != 0). Which way does the first roll-rate command omega_x go (what "
    f"the autopilot sends to the plant, log.cmd_omega[:, 0]), and why? Answer with a letter: "
    + "; ".join(f"{k}) {v}" for k, v in FIRST_ROLL_OPTIONS.items()) + ".",
    "follow the chain r -> the sideways velocity IBVS commands -> what the autopilot must do to produce it -> the "
    "lateral velocity. Notebook 01 (Section 5.4) says on which side of the image a pipe beside the vehicle appears; "
    "z_B points along the thrust, so ask which way a positive roll about x_B tips z_B.",
    _check_first_roll, points=1, kind="predict"))
