"""The exercises of notebook 08 (notebooks/08_terrain_adaptive_velocity.ipynb): the terrain-adaptive climb rate.

``terrain-law`` writes the climb rate of Eq. (24), checked against
:func:`vs_lib.controllers.terrain_law.vertical_velocity_reference` on seeded random
inputs; ``terrain-gains`` chooses (k1, k2), checked by flying ESKF-PRE-VMPC
up the slope of the paper's track against :data:`TERRAIN_SPEC`. Importing
this module registers them with :mod:`vs_lib.teaching.exercises`.
"""

from __future__ import annotations

import numpy as np

from vs_lib import sim
from vs_lib.controllers.terrain_law import TerrainLawParams, vertical_velocity_reference
from vs_lib.controllers.vmpc import VMPCController
from vs_lib.controllers.vmpc_problem import VMPCParams
from vs_lib.sim import scenarios
from vs_lib.teaching.exercises import (FLIGHT_TIME_LIMIT, Exercise, Wrong, _build, _compare, _pair, _rng,
                                     register)
from vs_lib.world.pipeline import Pipeline


def _lib_vzd(rho, rho_f, rho_d, v_hd, k1, k2, c_v):
    """The library's Eq. (24) with these gains and the clipping out of reach (the exercise leaves it out)."""
    return vertical_velocity_reference(rho, rho_f, rho_d, v_hd,
                                       TerrainLawParams(k1=k1, k2=k2, c_v=c_v, max_vz=1e9))


def _check_terrain_law(fn):
    rng = _rng("terrain-law")
    samples = [(float(rng.uniform(200, 400)), float(rng.uniform(200, 400)), 300.0, 0.5, 400.0, 1.5, 240.0)
               for _ in range(6)]
    # the first term alone is the law with k2 = 0: flipping its sign subtracts it twice
    mistakes = [("1/rho - 1/rho_d (the first term's sign flipped)",
                 lambda r, rf, rd, v, k1, k2, cv: _lib_vzd(r, rf, rd, v, k1, k2, cv) - 2 * _lib_vzd(r, rf, rd, v, k1,
                                                                                                  0.0, cv)),
                ("the speed v_hd left out of the second term",
                 lambda r, rf, rd, v, k1, k2, cv: _lib_vzd(r, rf, rd, 1.0, k1, k2, cv))]
    return _compare(fn, _lib_vzd, samples, ("rho", "rho_f", "rho_d", "v_hd", "k1", "k2", "c_v"), mistakes=mistakes)


register(Exercise(
    "terrain-law", "08_terrain_adaptive_velocity", "terrain law",
    "Write v_zd(rho, rho_f, rho_d, v_hd, k1, k2, c_v) -> m/s: the terrain-adaptive climb rate of Eq. (24), without "
    "the clipping: a first term that restores the width rho to rho_d and a second that anticipates a slope from "
    "rho_f - rho.",
    "1/rho measures the height (Eq. 6): the first term is k1 times a difference of inverse widths, the second k2 "
    "times (rho_f - rho) / c_v times the speed. Too close (rho > rho_d) must climb (v_zd > 0); a pipe that widens "
    "ahead (rho_f > rho) rises ahead.",
    _check_terrain_law, points=2,
    forbidden=("vs_lib.controllers.terrain_law.vertical_velocity_reference",)))


TERRAIN_SPEC = {"band": 0.03}


def _check_terrain_gains(gains):

    k1, k2 = _pair(gains, "(k1, k2)")
    law = _build(TerrainLawParams, k1=k1, k2=k2, c_v=240.0)
    sc = scenarios.paper_sim(pipeline=Pipeline.paper_sim_track(2), start_s=6.0, t_max=25.0)
    res = sim.run(sc, VMPCController(True, VMPCParams(terrain=law)), seed=0)
    m = res.metrics
    if not m["success"]:
        raise Wrong(f"the flight did not complete the climb: {m['failure_reason']} at {m['sim_time_s']:.1f} s.")
    dev = float(np.nanmax(np.abs(res.log.rho_true / sc.rho_d - 1.0)))
    if dev > TERRAIN_SPEC["band"]:
        raise Wrong(f"rho strayed {100 * dev:.1f} % from rho_d = {sc.rho_d:g} px (spec {100 * TERRAIN_SPEC['band']:g} %): "
                    f"the climb rate does not follow the slope closely enough.")
    return f"rho stayed within {100 * dev:.1f} % of rho_d over the slope (spec {100 * TERRAIN_SPEC['band']:g} %)."


register(Exercise(
    "terrain-gains", "08_terrain_adaptive_velocity", "terrain law",
    f"Choose (k1, k2) of Eq. (24) so that ESKF-PRE-VMPC flies from the end of the level segment up the 8 deg slope "
    f"with the apparent width rho within {100 * TERRAIN_SPEC['band']:g} % of rho_d = 300 px all the way.",
    "k1 corrects a width error after it appears; k2 climbs before it appears. Try each alone first.",
    _check_terrain_gains, points=3, kind="tune", time_limit=FLIGHT_TIME_LIMIT))
