"""Speed of the quadrotor plant (vs_lib.vehicle.params): wall time of 20 s of simulated hover.

Run: ``python benchmarks/plant_speed.py [--seconds 20] [--repeats 7]``.

Two loops, each at 500 Hz and 1000 Hz physics, repeated and reported as the
median wall time and the real-time factor (simulated seconds per wall
second):

* ``trivial``: a hover controller evaluated every physics step (collective
  ``m g`` plus a PD on height, body rates from a P on roll and pitch), the
  plant's rate loop, mixer, motor lag and rigid body -- the plant's own cost.
* ``autopilot``: the PX4-like :class:`~vs_lib.vehicle.autopilot.VelocityAutopilot`
  at its 250 Hz rate commanding zero velocity, reading the state through
  ``Quadrotor.state_floats()``, in a 2 m/s wind (drag path active).

The simulator's target is >= 100x real time at >= 500 Hz for everything
(plant, autopilot, sensors, controller), so the plant alone should be far
above that.
"""

from __future__ import annotations

import argparse
import statistics
import time

from vs_lib.vehicle.autopilot import VelocityAutopilot
from vs_lib.vehicle.params import QuadrotorParams
from vs_lib.vehicle.plant import Quadrotor


def hover_trivial(physics_hz: float, seconds: float) -> float:
    """Wall time (s) of ``seconds`` of hover with a per-step trivial controller."""
    P = QuadrotorParams.iris()
    quad = Quadrotor(P, physics_hz)
    quad.reset(p=(0.0, 0.0, 2.0), psi=(0.05, -0.03, 0.0))
    m, w = P.mass, P.weight
    n = int(round(seconds * physics_hz))
    t0 = time.perf_counter()
    for _ in range(n):
        (_, _, z), (_, _, vz), R, _ = quad.state_floats()
        c = w + m * (-2.0 * (z - 2.0) - 3.0 * vz)
        # small-angle roll and pitch from R (R21 ~ phi, -R20 ~ beta)
        quad.step(c, (-5.0 * R[2][1], 5.0 * R[2][0], 0.0))
    return time.perf_counter() - t0


def hover_autopilot(physics_hz: float, seconds: float) -> float:
    """Wall time (s) of ``seconds`` of velocity-hold with the autopilot at 250 Hz, in wind."""
    P = QuadrotorParams.iris()
    quad = Quadrotor(P, physics_hz)
    ap = VelocityAutopilot(P)
    ratio = int(round(physics_hz / ap.params.rate_hz))
    n = int(round(seconds * physics_hz))
    wind = (0.0, 2.0, 0.0)
    v_cmd = (0.0, 0.0, 0.0)
    c, wcmd = P.weight, (0.0, 0.0, 0.0)
    t0 = time.perf_counter()
    for k in range(n):
        if k % ratio == 0:
            c, wcmd = ap.command(v_cmd, 0.0, *quad.state_floats())
        quad.step(c, wcmd, wind)
    return time.perf_counter() - t0


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0, help="simulated seconds per run")
    ap.add_argument("--repeats", type=int, default=7, help="runs per configuration")
    args = ap.parse_args(argv)
    print(f"{args.seconds:g} s of simulated hover, median of {args.repeats} runs")
    print(f"{'loop':<10} {'physics':>8} {'median wall':>12} {'us/step':>8} {'real-time factor':>17}")
    for name, fn in (("trivial", hover_trivial), ("autopilot", hover_autopilot)):
        for hz in (500.0, 1000.0):
            fn(hz, 1.0)                                    # warm-up
            walls = [fn(hz, args.seconds) for _ in range(args.repeats)]
            med = statistics.median(walls)
            us = med / (args.seconds * hz) * 1e6
            print(f"{name:<10} {hz:>6.0f}Hz {med * 1e3:>10.1f}ms {us:>8.2f} {args.seconds / med:>16.0f}x")


if __name__ == "__main__":
    main()
