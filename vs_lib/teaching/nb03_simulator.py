"""The exercise of notebook 03 (notebooks/03_simulator.ipynb): a prediction of what the paper's wind does.

``wind-push`` (kind "predict"): before the notebook's wind flight, the student
says which way the steady wind along +y_W first pushes the vehicle and which
sign the image feature r has once the vehicle sits over the pipe again. The
check flies the ground-truth controller in the paper's wind itself
(:func:`vs_lib.sim.scenarios.paper_sim`, a few seconds) and derives the
answer from that flight; nothing is stored. Importing this module registers
it with :mod:`vs_lib.teaching.exercises`.
"""

from __future__ import annotations

import math

import numpy as np

from vs_lib import sim
from vs_lib.sim import scenarios
from vs_lib.teaching.exercises import Exercise, Wrong, _rng, register

#: The answers ``wind-push`` accepts, and the flight it is checked on.
PUSH_OPTIONS, R_SIGN_OPTIONS = ("+y", "-y"), ("+", "-", "0")
WIND_FLIGHT = {"t_max": 14.0, "push_window_s": 4.0, "settled_from_s": 10.0, "r_zero": 0.02}


def _parse_wind_answer(answer) -> tuple:
    if not (isinstance(answer, (tuple, list)) and len(answer) == 2 and all(isinstance(a, str) for a in answer)):
        raise Wrong(f"answer with a pair of strings (push, sign of r): push one of {PUSH_OPTIONS}, the sign of r one "
                    f"of {R_SIGN_OPTIONS}; got {answer!r}.")
    push, sign = (a.strip().lower().replace(" ", "") for a in answer)
    push = {"y": "+y", "y+": "+y", "y-": "-y"}.get(push, push)
    if push not in PUSH_OPTIONS:
        raise Wrong(f"the push is one of {PUSH_OPTIONS} (the direction along y_W), got {answer[0]!r}.")
    if sign not in R_SIGN_OPTIONS:
        raise Wrong(f"the sign of r is one of {R_SIGN_OPTIONS}, got {answer[1]!r}.")
    return push, sign


def _wind_flight():
    """The paper's wind flight of the ground-truth controller: the push along y_W, and r, roll, offset when settled."""
    seed = int(_rng("wind-push").integers(0, 1000))
    res = sim.run(scenarios.paper_sim(wind=True, t_max=WIND_FLIGHT["t_max"]), "truth", seed=seed)
    lg = res.log
    early = lg.t <= WIND_FLIGHT["push_window_s"]
    dy = lg.p[early, 1] - lg.p[0, 1]
    k = int(np.argmax(np.abs(dy)))
    settled = lg.t >= WIND_FLIGHT["settled_from_s"]
    return {"seed": seed, "dy": float(dy[k]), "t_peak": float(lg.t[early][k]),
            "r": float(np.nanmean(lg.chi_true[settled, 1])), "phi_deg": math.degrees(float(np.mean(lg.psi[settled, 0]))),
            "offset": float(np.mean(lg.lateral[settled])), "wind_y": float(np.nanmean(lg.wind[:, 1]))}


def _check_wind_push(answer):
    push, sign = _parse_wind_answer(answer)
    f = _wind_flight()
    true_push = "+y" if f["dy"] > 0 else "-y"
    true_sign = "0" if abs(f["r"]) < WIND_FLIGHT["r_zero"] else ("+" if f["r"] > 0 else "-")
    flown = (f"In the simulated flight (seed {f['seed']}, mean wind {f['wind_y']:+.2f} m/s along y_W) the vehicle "
             f"was blown {abs(f['dy']):.2f} m to {true_push}_W by t = {f['t_peak']:.1f} s; after "
             f"{WIND_FLIGHT['settled_from_s']:g} s it is back over the axis (mean offset {f['offset']:+.2f} m), rolled "
             f"by {f['phi_deg']:+.1f} deg into the wind, and r averages {f['r']:+.3f}, most of it the camera's tilt "
             f"(tan phi = {math.tan(math.radians(f['phi_deg'])):+.3f}).")
    wrong = []
    if push != true_push:
        wrong.append("the drag acts on the air-relative velocity v - w, so a vehicle at rest in a wind w feels the "
                     "force K_d w along the wind, and is pushed the way the wind blows before the autopilot leans "
                     "it into the wind")
    if sign != true_sign:
        wrong.append("above the pipe the vehicle is rolled into the wind and the camera rolls with it: its optical "
                     "axis tilts toward the +y_W side, so the pipe straight below appears off the image centre, "
                     "on the side of the image's +x axis (camera x = -y_B with the downward camera), r > 0: the "
                     "image says 'off centre' although the vehicle is over the axis")
    if wrong:
        raise Wrong(f"your prediction ({push}, {sign}); the flight says ({true_push}, {true_sign}). {flown} Why: "
                    + "; and ".join(wrong) + ".")
    return f"right: ({true_push}, {true_sign}). {flown}"


register(Exercise(
    "wind-push", "03_simulator", "line feature",
    "Predict, before the wind flight of Section 5: the paper's steady wind blows along +y_W across the first, "
    "straight segment. (1) Which way does it first push the vehicle off the pipe's axis, '+y' or '-y'? (2) Once "
    "the autopilot has caught up and the vehicle sits over the axis again, leaning into the wind, which sign "
    "does the image feature r take: '+', '-' or '0'? Answer the pair, e.g. ('-y', '0').",
    "(1) rotor drag acts on v - w (Section 1's table). (2) Work out which way the roll phi tilts the camera's "
    "optical axis (R_BC of notebook 01: camera x = -y_B, camera z = -z_B) and where the pipe below then "
    "appears; r > 0 means the line lies on the +x side of the image centre.",
    _check_wind_push, points=1, kind="predict"))
