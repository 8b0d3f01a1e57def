"""Speed of ``Pipeline.nearest`` on the paper's 64 m track: the global search and the hinted one.

The simulator calls ``nearest`` once per tick (>= 100 Hz) with the previous arc
length as a hint. Prints the median time per call over several repeats, and
the ratio of the two, measured in one run.

    python benchmarks/nearest_speed.py [--repeats 5]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from vs_lib.world.pipeline import Pipeline


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=5)
    ns = ap.parse_args()
    paper = Pipeline.paper_sim_track()
    rng = np.random.default_rng(0)
    s_true = np.linspace(1.0, paper.length - 1.0, 400)
    pts = paper.point_at(s_true) + rng.normal(0, 0.5, (400, 3)) + np.array([0, 0, 2.3])
    glob, hinted = [], []
    for _ in range(ns.repeats):
        t0 = time.perf_counter()
        for p in pts:
            paper.nearest(p)
        glob.append((time.perf_counter() - t0) / len(pts))
        t0 = time.perf_counter()
        hint = None
        for p in pts:
            hint = paper.nearest(p, s_hint=hint)[0]
        hinted.append((time.perf_counter() - t0) / len(pts))
    g, h = statistics.median(glob), statistics.median(hinted)
    print(f"nearest(): median {g * 1e6:.1f} us per call (global), {h * 1e6:.1f} us with s_hint; "
          f"ratio {g / h:.2f}")


if __name__ == "__main__":
    main()
