"""Speed of the quadrotor plant, the wind models, the autopilot and the per-tick world queries.

Run: ``python benchmarks/plant_speed.py [--seconds 20] [--repeats 7] [--against DIR]
[--skip-hover] [--skip-components]``.

Two kinds of measurement, each repeated and reported as medians (the machine
may be shared and noisy: the medians, and the interleaving below, are there
for that):

**Hover loops** (``--seconds`` of simulated flight, at 500 Hz and 1000 Hz
physics), printed as the median wall time, the time per physics step and the
real-time factor (simulated seconds per wall second):

* ``trivial``: a hover controller evaluated every physics step (collective
  ``m g`` plus a PD on height, body rates from a P on roll and pitch), the
  plant's rate loop, mixer, motor lag and rigid body -- the plant's own cost.
* ``autopilot``: the PX4-like :class:`~vs_lib.vehicle.autopilot.VelocityAutopilot`
  at its 250 Hz rate commanding zero velocity, reading the state through
  ``Quadrotor.state_floats()``, in a 2 m/s wind (drag path active).

**Components**, the calls the closed-loop runner (``vs_lib.sim.runner``) makes,
with the argument types it passes, as the median time per call in
microseconds over ``--repeats`` rounds (all components measured in turn in
every round):

* ``step``: ``Quadrotor.step(c, omega_cmd, wind)`` with ndarray command and
  wind (drag active), as after a velocity autopilot;
* ``tick state``: the per-tick accessors ``p, v, R, omega, psi`` together;
* ``state_floats``: ``Quadrotor.state_floats()``;
* ``autopilot``: ``VelocityAutopilot.command`` with the runner's arguments
  (``R`` as an ndarray);
* ``wind <model>``: ``velocity(t, p)`` once per 2 ms physics step, for the
  still, constant, Gauss-Markov (the paper's), Dryden and fan-jet models;
* ``nearest+collision``: ``Pipeline.nearest(p, s_hint)`` and
  ``Pipeline.collision(p)`` on the paper's 64 m track, along a flight 2.3 m
  above the pipe advancing 5 mm per tick; ``... collision hinted``: the same
  with ``collision(p, s_hint=s)``, ``s`` from ``nearest``;
* ``physics tick``: one 100 Hz tick of the runner's physics loop -- five
  500 Hz steps of ``wind.velocity(t, quad.p)`` (the paper's gust) and
  ``step``, the autopilot on every second one (``Quadrotor.step_velocity``,
  the autopilot and the step in one call, where the tree has it).

``--against DIR`` compares this checkout with another one whose ``vs_lib``
package is in ``DIR`` (e.g. ``git archive HEAD vs_lib | tar -x -C /tmp/old``):
the component rounds run in fresh subprocesses, alternating between the two
trees, and the table shows both medians and the ratio old / new.

The simulator's target is >= 100x real time at >= 500 Hz for everything
(plant, autopilot, sensors, controller), so the plant alone should be far
above that.
"""

from __future__ import annotations

import argparse
import functools
import json
import os
import pathlib
import statistics
import subprocess
import sys
import time

import numpy as np

from vs_lib.vehicle.autopilot import VelocityAutopilot
from vs_lib.vehicle.params import QuadrotorParams
from vs_lib.vehicle.plant import Quadrotor
from vs_lib.world.dryden import DrydenWind
from vs_lib.world.pipeline import Pipeline
from vs_lib.world.wind import ConstantWind, FanJet, GaussianGust, NoWind

#: Physics rate of the component measurements, Hz (the runner's default).
PHYSICS_HZ = 500.0
#: Physics steps per 100 Hz tick at that rate.
STEPS_PER_TICK = 5
#: Physics steps per autopilot call (250 Hz).
STEPS_PER_AUTOPILOT = 2
#: Calls per component and round.
CALLS = 2000
#: Height of the benchmark flight above the pipe's axis, m.
FLIGHT_HEIGHT = 2.3
#: Arc length flown per 100 Hz tick in the world-query benchmark, m (0.5 m/s).
TICK_ADVANCE = 0.005


# --------------------------------------------------------------------------- hover loops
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


# --------------------------------------------------------------------------- components
def _hovering_quad() -> Quadrotor:
    quad = Quadrotor(QuadrotorParams.iris(), PHYSICS_HZ)
    quad.reset(p=(0.0, 0.0, 2.0), psi=(0.05, -0.03, 0.3))
    return quad


def bench_step(n: int) -> float:
    """Seconds per ``Quadrotor.step`` with ndarray command and wind, drag active."""
    quad = _hovering_quad()
    c, w_cmd, wind = quad.params.weight, np.array([0.01, -0.02, 0.005]), np.array([0.0, 3.0, 0.0])
    t0 = time.perf_counter()
    for _ in range(n):
        quad.step(c, w_cmd, wind)
    return (time.perf_counter() - t0) / n


def bench_tick_state(n: int) -> float:
    """Seconds per set of the runner's per-tick accessors ``p, v, R, omega, psi``."""
    quad = _hovering_quad()
    t0 = time.perf_counter()
    for _ in range(n):
        _ = quad.p, quad.v, quad.R, quad.omega, quad.psi
    return (time.perf_counter() - t0) / n


def bench_state_floats(n: int) -> float:
    """Seconds per ``Quadrotor.state_floats()``."""
    quad = _hovering_quad()
    t0 = time.perf_counter()
    for _ in range(n):
        quad.state_floats()
    return (time.perf_counter() - t0) / n


def bench_autopilot(n: int) -> float:
    """Seconds per ``VelocityAutopilot.command`` with the runner's arguments (R as an ndarray)."""
    quad = _hovering_quad()
    ap = VelocityAutopilot(quad.params)
    qp, qv, qR, qw = quad.state_floats()
    R = np.array(qR)
    v_cmd = np.array([0.5, 0.1, -0.05])
    dt = STEPS_PER_AUTOPILOT / PHYSICS_HZ
    t0 = time.perf_counter()
    for _ in range(n):
        ap.command(v_cmd, 0.02, p=qp, v=qv, R=R, omega=qw, dt=dt)
    return (time.perf_counter() - t0) / n


WIND_MODELS = {"none": NoWind, "constant": lambda: ConstantWind((0.0, 3.0, 0.0)),
               "gust": GaussianGust.paper, "dryden": DrydenWind.paper_like, "fan": FanJet.paper_real}


def bench_wind(name: str, n: int) -> float:
    """Seconds per ``velocity(t, p)`` of one wind model, queried every 2 ms at an ndarray point."""
    model = WIND_MODELS[name]()
    model.reset(np.random.default_rng(0))
    p = np.array([1.75, -0.3, 0.4])
    dt = 1.0 / PHYSICS_HZ
    t0 = time.perf_counter()
    for k in range(n):
        model.velocity(k * dt, p)
    return (time.perf_counter() - t0) / n


def _flight_points(pipe: Pipeline, n: int) -> list:
    """``n`` points (3,) m along a flight 2.3 m above the pipe's axis, 5 mm apart, with 5 cm of jitter."""
    s_path = 1.0 + TICK_ADVANCE * np.arange(n)
    up = np.array([0.0, 0.0, FLIGHT_HEIGHT])
    return list(pipe.point_at(s_path) + up + np.random.default_rng(0).normal(0.0, 0.05, (n, 3)))


def bench_world(n: int, hinted: bool = False) -> float:
    """Seconds per tick of ``nearest(p, s_hint)`` and ``collision(p)`` along a flight over the paper track
    (``hinted``: ``collision(p, s_hint=s)`` with the ``s`` that ``nearest`` returned)."""
    pipe = Pipeline.paper_sim_track()
    points = _flight_points(pipe, n)
    s_hint = 1.0
    t0 = time.perf_counter()
    for p in points:
        s_hint = pipe.nearest(p, s_hint)[0]
        if hinted:
            pipe.collision(p, s_hint=s_hint)
        else:
            pipe.collision(p)
    return (time.perf_counter() - t0) / n


def bench_physics_tick(n: int) -> float:
    """Seconds per 100 Hz tick of the runner's physics loop (5 steps, gust, autopilot every 2nd step)."""
    quad = _hovering_quad()
    ap = VelocityAutopilot(quad.params)
    wind = GaussianGust.paper()
    wind.reset(np.random.default_rng(0))
    v_cmd, dt = np.array([0.5, 0.0, 0.0]), 1.0 / PHYSICS_HZ
    c_cmd, w_cmd = quad.params.weight, np.zeros(3)
    phys_step = 0
    fused = hasattr(quad, "step_velocity")      # the autopilot and the step in one call (a tree without it: apart)
    t0 = time.perf_counter()
    for _ in range(n):
        for _ in range(STEPS_PER_TICK):
            tp = phys_step * dt
            w = wind.velocity(tp, quad.p)
            if phys_step % STEPS_PER_AUTOPILOT != 0:
                quad.step(c_cmd, w_cmd, w)
            elif fused:
                c_cmd, w_cmd = quad.step_velocity(ap, v_cmd, 0.0, STEPS_PER_AUTOPILOT * dt, w)
            else:
                qp, qv, qR, qw = quad.state_floats()
                c_cmd, w_cmd = ap.command(v_cmd, 0.0, p=qp, v=qv, R=qR, omega=qw, dt=STEPS_PER_AUTOPILOT * dt)
                quad.step(c_cmd, w_cmd, w)
            phys_step += 1
    return (time.perf_counter() - t0) / n


COMPONENTS = {"step": bench_step, "tick state": bench_tick_state, "state_floats": bench_state_floats,
              "autopilot": bench_autopilot,
              **{f"wind {name}": (lambda n, name=name: bench_wind(name, n)) for name in WIND_MODELS},
              "nearest+collision": bench_world, "... collision hinted": functools.partial(bench_world, hinted=True),
              "physics tick": bench_physics_tick}


def component_rounds(rounds: int) -> dict:
    """Seconds per call of every component, ``rounds`` values each (all components measured in each round)."""
    for fn in COMPONENTS.values():
        fn(CALLS // 10)                                    # warm-up
    out = {name: [] for name in COMPONENTS}
    for _ in range(rounds):
        for name, fn in COMPONENTS.items():
            out[name].append(fn(CALLS))
    return out


def _worker_rounds(tree: str, rounds: int) -> dict:
    """Component rounds measured in a fresh interpreter that imports ``vs_lib`` from ``tree``."""
    env = dict(os.environ, PYTHONPATH=tree + os.pathsep + os.environ.get("PYTHONPATH", ""))
    out = subprocess.run([sys.executable, __file__, "--worker", str(rounds)], env=env, check=True,
                         capture_output=True, text=True).stdout
    return json.loads(out.splitlines()[-1])


def print_components(rounds: int, against: str | None) -> None:
    """Print the medians of the components, alone or against another tree (interleaved subprocess rounds)."""
    if against is None:
        res = component_rounds(rounds)
        print(f"\ncomponents: median over {rounds} rounds of {CALLS} calls, us per call")
        for name, vals in res.items():
            print(f"  {name:<18} {statistics.median(vals) * 1e6:>9.2f}")
        return
    here = str(pathlib.Path(__file__).resolve().parents[1])
    old = {name: [] for name in COMPONENTS}
    new = {name: [] for name in COMPONENTS}
    for _ in range(rounds):                                # alternate the trees round by round
        for tree, acc in ((against, old), (here, new)):
            for name, vals in _worker_rounds(tree, 1).items():
                acc[name].extend(vals)
    print(f"\ncomponents: median over {rounds} alternating rounds of {CALLS} calls, us per call")
    print(f"  {'':<18} {'old':>9} {'new':>9} {'old/new':>8}")
    for name in COMPONENTS:
        o, n = statistics.median(old[name]) * 1e6, statistics.median(new[name]) * 1e6
        print(f"  {name:<18} {o:>9.2f} {n:>9.2f} {o / n:>8.2f}")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0, help="simulated seconds per hover run")
    ap.add_argument("--repeats", type=int, default=7, help="runs per hover configuration, rounds of components")
    ap.add_argument("--against", metavar="DIR", help="directory holding another vs_lib package to compare with")
    ap.add_argument("--skip-hover", action="store_true", help="measure the components only")
    ap.add_argument("--skip-components", action="store_true", help="measure the hover loops only")
    ap.add_argument("--worker", type=int, metavar="ROUNDS", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker is not None:                            # subprocess of --against: one JSON line
        print(json.dumps(component_rounds(args.worker)))
        return
    if not args.skip_hover:
        print(f"{args.seconds:g} s of simulated hover, median of {args.repeats} runs")
        print(f"{'loop':<10} {'physics':>8} {'median wall':>12} {'us/step':>8} {'real-time factor':>17}")
        for name, fn in (("trivial", hover_trivial), ("autopilot", hover_autopilot)):
            for hz in (500.0, 1000.0):
                fn(hz, 1.0)                                    # warm-up
                walls = [fn(hz, args.seconds) for _ in range(args.repeats)]
                med = statistics.median(walls)
                us = med / (args.seconds * hz) * 1e6
                print(f"{name:<10} {hz:>6.0f}Hz {med * 1e3:>10.1f}ms {us:>8.2f} {args.seconds / med:>16.0f}x")
    if not args.skip_components:
        print_components(args.repeats, args.against)


if __name__ == "__main__":
    main()
