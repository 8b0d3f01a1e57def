"""Speed of the exact view at a camera capture: the compiled silhouette against the NumPy reference.

Run: ``python benchmarks/silhouette_speed.py [--t-max 20] [--repeats 7]``.

Flies one ``paper_sim`` mission (IBVS, no wind) to get the poses the camera
captures from (every tick at 15 Hz), with the runner's piece windows
(:func:`vs_lib.sim.runner.pieces_in_view`), then times per call, as the
median over ``--repeats`` interleaved rounds, in microseconds:

* ``silhouette_on_rows`` (NumPy reference) and
  ``pose_in_world + silhouette_on_rows_compiled`` (:mod:`vs_lib.sensing.silhouette_compiled`);
* ``observe_pipeline`` as the simulator calls it, with the compiled path
  and with it switched off (the reference path, as before the compiled one).

It also checks that both paths give the same bits on every pose.
"""

from __future__ import annotations

import argparse
import contextlib
import statistics
import time

import numpy as np

from vs_lib import sim
from vs_lib.model.geometry import rotation_wb
from vs_lib.sensing import silhouette_compiled
from vs_lib.sensing.silhouette import observe_pipeline, silhouette_on_rows
from vs_lib.sim import scenarios
from vs_lib.sim.runner import piece_starts, pieces_in_view, view_half_width


@contextlib.contextmanager
def reference_only():
    """The compiled path off for the duration (observe_pipeline then takes the NumPy reference)."""
    saved = dict(silhouette_compiled._STATE)
    silhouette_compiled._STATE.update(lib=None, how="off (benchmark)")
    try:
        yield
    finally:
        silhouette_compiled._STATE.clear()
        silhouette_compiled._STATE.update(saved)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t-max", type=float, default=20.0, help="mission length, s")
    ap.add_argument("--repeats", type=int, default=7, help="interleaved rounds")
    args = ap.parse_args()

    sc = scenarios.paper_sim(wind=False, t_max=args.t_max)
    res = sim.run(sc, "ibvs", seed=1)
    log, pipe, cam = res.log, sc.pipeline, sc.camera
    a, b = pipe.pieces()
    lo, hi = pieces_in_view(piece_starts(a, b), log.s, view_half_width(sc))
    step = max(1, round(1.0 / (15.0 * float(np.median(np.diff(log.t))))))
    ticks = range(0, log.t.size, step)
    poses = [(log.p[k], rotation_wb(log.psi[k]), a[lo[k]:hi[k]], b[lo[k]:hi[k]]) for k in ticks]
    radius, ys = 0.5 * pipe.D, sc.rows.normalized(cam)
    print(f"{len(poses)} capture poses, {int(np.median([len(pa) for _, _, pa, _ in poses]))} pieces in view (median)")

    for p, R, pa, pb in poses:                                    # same bits on every pose
        fast = silhouette_compiled.silhouette_on_rows_compiled(*cam.pose_in_world(p, R), pa, pb, radius, ys)
        ref = silhouette_on_rows(cam, p, R, pa, pb, radius, ys)
        for u, v in zip(fast, ref):
            assert np.array_equal(u, v, equal_nan=True) and np.array_equal(np.signbit(u), np.signbit(v))

    def t_ref():
        for p, R, pa, pb in poses:
            silhouette_on_rows(cam, p, R, pa, pb, radius, ys)

    def t_fast():
        for p, R, pa, pb in poses:
            silhouette_compiled.silhouette_on_rows_compiled(*cam.pose_in_world(p, R), pa, pb, radius, ys)

    def t_obs():
        for p, R, pa, pb in poses:
            observe_pipeline(cam, p, R, pa, pb, pipe.D, sc.rows)

    def t_obs_ref():
        with reference_only():
            t_obs()

    cases = {"silhouette_on_rows (NumPy)": t_ref, "pose_in_world + compiled": t_fast,
             "observe_pipeline, reference": t_obs_ref, "observe_pipeline, compiled": t_obs}
    times = {name: [] for name in cases}
    for _ in range(args.repeats):
        for name, fn in cases.items():
            t0 = time.perf_counter()
            fn()
            times[name].append((time.perf_counter() - t0) / len(poses) * 1e6)
    for name, ts in times.items():
        print(f"{name:32s} {statistics.median(ts):8.1f} us/call")
    ratio = statistics.median(times["observe_pipeline, reference"]) / statistics.median(
        times["observe_pipeline, compiled"])
    print(f"observe_pipeline speed-up: {ratio:.1f}x")


if __name__ == "__main__":
    main()
