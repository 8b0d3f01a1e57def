"""Whole-mission simulation speed: each controller on the paper's default track, as real-time factors.

Flies ``sim.run(scenarios.paper_sim(t_max=...), controller, seed)`` for each
controller, several seeds each, and prints the median wall time and the
real-time factor (simulated seconds per wall second), with and without the
paper's wind. The first mission of an MPC builds (and on a new machine
compiles, see vs_lib.model.compile_cache) its OCP; it is flown once
before the timed runs. The plant alone is measured by ``plant_speed.py``.

    python benchmarks/sim_speed.py [--repeats 3] [--t-max 20] [--controllers ibvs,eskf-pre-vmpc] [--no-wind]
"""

from __future__ import annotations

import argparse
import statistics
import time

from vs_lib import sim
from vs_lib.sim import scenarios

CONTROLLERS = ("truth", "ibvs", "ibvs-mpc", "eskf-vmpc", "eskf-pre-vmpc")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--t-max", type=float, default=20.0, help="simulated seconds per run")
    ap.add_argument("--controllers", default=",".join(CONTROLLERS), help="comma-separated controller names")
    ap.add_argument("--no-wind", action="store_true", help="only the runs without wind")
    ns = ap.parse_args()
    if ns.repeats < 1 or ns.t_max <= 0:
        ap.error(f"--repeats must be >= 1 and --t-max > 0, got {ns.repeats} and {ns.t_max}")
    names = [c.strip() for c in ns.controllers.split(",") if c.strip()]
    for wind in ((False,) if ns.no_wind else (False, True)):
        sc = scenarios.paper_sim(wind=wind, t_max=ns.t_max)
        for name in names:
            sim.run(scenarios.paper_sim(wind=wind, t_max=0.5), name, seed=0)      # builds (compiles) first
            walls, sims = [], []
            for seed in range(ns.repeats):
                t0 = time.perf_counter()
                res = sim.run(sc, name, seed=seed)
                walls.append(time.perf_counter() - t0)
                sims.append(res.metrics["sim_time_s"])
            wall, simulated = statistics.median(walls), statistics.median(sims)
            print(f"{name:14s} wind={str(wind):5s}  median wall {wall:6.2f} s for {simulated:5.1f} s simulated: "
                  f"{simulated / wall:6.1f}x real time", flush=True)


if __name__ == "__main__":
    main()
