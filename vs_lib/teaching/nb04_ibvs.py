"""The exercises of notebook 04 (notebooks/04_ibvs_and_ibvs_mpc.ipynb): the IBVS law and its gains.

``ibvs-law`` writes the IBVS twist with the weighted pseudo-inverse, checked
against :func:`vs_lib.controllers.ibvs.ibvs_twist` on seeded random inputs;
``ibvs-gain`` chooses the gains, checked by flying IBVS from 0.3 m beside a
straight pipe against :data:`IBVS_GAIN_SPEC`. Importing this module
registers them with :mod:`vs_lib.teaching.exercises`.
"""

from __future__ import annotations

import math

import numpy as np

from vs_lib import sim
from vs_lib.controllers.ibvs import IBVSController, IBVSParams, ibvs_twist
from vs_lib.sim import scenarios
from vs_lib.teaching.exercises import Exercise, Wrong, _build, _compare, _pair, _rng, register
from vs_lib.world.pipeline import Pipeline


def _ibvs_ref(J, e, gain, W, nu_cruise):
    return ibvs_twist(J, e, gain, W, nu_cruise)


def _check_ibvs_law(fn):
    rng = _rng("ibvs-law")
    W = np.diag([1.0, 1.0, 1.0, 50.0, 50.0, 1.0])
    samples = [(rng.normal(size=(2, 6)), rng.normal(scale=0.1, size=2), np.diag(rng.uniform(0.3, 1.0, 2)), W,
                np.r_[0.5, 0, 0, 0, 0, 0]) for _ in range(5)]
    mistakes = [("the unweighted pseudo-inverse np.linalg.pinv(J)",
                 lambda J, e, g, W_, n: -np.linalg.pinv(J) @ (g @ e) + (np.eye(6) - np.linalg.pinv(J) @ J) @ n),
                ("+ instead of - on the error term", lambda J, e, g, W_, n: _ibvs_ref(J, -e, g, W_, n)),
                ("the null-space (cruise) term left out", lambda J, e, g, W_, n: _ibvs_ref(J, e, g, W_, 0 * n))]
    return _compare(fn, _ibvs_ref, samples, ("J", "e", "gain", "W", "nu_cruise"), mistakes=mistakes)



register(Exercise(
    "ibvs-law", "04_ibvs_and_ibvs_mpc", "IBVS",
    "Write ibvs(J, e, gain, W, nu_cruise) -> (6,): the IBVS twist -J_W^+ Lambda e + (I - J_W^+ J) nu_cruise with the "
    "weighted pseudo-inverse J_W^+ = W^-1 J^T (J W^-1 J^T)^-1.",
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
