"""Whole-mission simulation speed: the ground-truth controller on the paper's default track.

Runs ``sim.run(scenarios.paper_sim(), "truth")`` several times and prints the
median wall time and real-time factor (simulated seconds per wall second), with
and without the paper's wind. The plant alone is measured by ``plant_speed.py``.

    python benchmarks/sim_speed.py [--repeats 5] [--t-max 60]
"""

from __future__ import annotations

import argparse
import statistics
import time

from vs_lib import sim
from vs_lib.sim import scenarios


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--t-max", type=float, default=60.0, help="simulated seconds per run")
    ns = ap.parse_args()
    for wind in (False, True):
        sc = scenarios.paper_sim(wind=wind, t_max=ns.t_max)
        walls, sims = [], []
        for seed in range(ns.repeats):
            t0 = time.perf_counter()
            res = sim.run(sc, "truth", seed=seed)
            walls.append(time.perf_counter() - t0)
            sims.append(res.metrics["sim_time_s"])
        med = statistics.median(walls)
        print(f"{sc.name:22s} physics {sc.physics_hz:.0f} Hz, ticks {sc.state_sensor.rate_hz:.0f} Hz, "
              f"camera {sc.camera_sensor.rate_hz:.0f} Hz: median wall {med:.2f} s for "
              f"{statistics.median(sims):.1f} s simulated -> {statistics.median(sims) / med:.1f}x real time "
              f"(runs: {', '.join(f'{w:.2f}' for w in walls)})")


if __name__ == "__main__":
    main()
