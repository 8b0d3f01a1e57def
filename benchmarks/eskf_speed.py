"""Speed of one ESKF step (vs_lib.estimation.eskf): the readable reference against the filter's fast path.

Run: ``python benchmarks/eskf_speed.py [--steps 5000] [--repeats 5] [--seed 0] [--clock wall|cpu] [--block 1] [--vm]``.

Both filters see the same seeded inputs, shaped like ESKF-PRE's at 100 Hz (a
fresh frame every 7th step, as at 15 Hz, and a predicted feature between), and
each keeps its own state. They take turns, step by step by default (as in a
mission, where the controller and the simulator run between two filter steps
and neither path finds its code in the processor's caches), or in blocks of
``--block`` consecutive steps (each path warm), so that a busy machine slows
both alike. Reported are the medians per step (and the 10 % and 90 %
quantiles) over ``repeats`` passes, and the ratio of the medians:

* ``reference``: the step as the readable functions write it, as
  :meth:`~vs_lib.estimation.ESKF.step` did before its fast path:
  :func:`vs_lib.model.image_jacobian` (at the estimated ``chi`` between frames),
  :func:`vs_lib.model.eskf_matrices` (Eq. 14), the filtered estimate of
  :func:`~vs_lib.estimation.eskf.filtered_estimate`, the NIS, and Eq. (15) by
  :func:`~vs_lib.estimation.eskf.eskf_step`, the last two without their
  argument checks (as the filter always called them);
* ``fast``: :meth:`vs_lib.estimation.ESKF.step` (its step function compiled, or with ``--vm`` on
  CasADi's virtual machine).

It also prints the largest relative difference of the two filters' ``x_hat``,
``P``, ``x_filt`` and ``P_filt`` over the run (``tests/test_eskf_fast.py``
holds it below 1e-12).
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import numpy as np

from vs_lib import model
from vs_lib.estimation import eskf
from vs_lib.model.camera import Camera
from vs_lib.model.features import FeatureRows, points_from_chi

FRAME_EVERY = 7        # steps per camera frame (100 Hz filter, 15 Hz camera)
TS = 0.01              # s
MASS = 1.5             # kg
HOVER = MASS * model.GRAVITY
CLOCKS = {"wall": time.perf_counter, "cpu": time.thread_time}


def reference_step(f: eskf.ESKF, ts, y, u, psi, eta, z, fresh):
    """The readable step on ``f``'s state: what ``ESKF.step`` computes, by the reference functions.

    Returns ``x_hat_next, P_next, K, x_filt, P_filt, nis``.
    """
    x, P = f.x_hat, f.P
    if eta is None:
        chi = x[eskf.CHI].copy()
        chi[0] = min(max(chi[0], eskf.THETA_MARGIN), math.pi - eskf.THETA_MARGIN)
        eta = np.concatenate(points_from_chi(chi, *f.rows_y))
    J = model.image_jacobian(eta, z, psi, f.camera)
    A, B, c = model.eskf_matrices(J, psi, f.mass, ts)
    R = f.R0 if fresh else f.R1
    e = y - eskf.C_BAR @ x
    nis = float(e @ np.linalg.solve(eskf.C_BAR @ P @ eskf.C_BAR.T + R, e))
    x_filt, P_filt = eskf._filtered_estimate(x, P, y, R, f.alpha)
    x_next, P_next, K = eskf._eskf_step(x, P, y, u, A, B, c, R, f.Q1, f.Q2, f.alpha, f.params.variant)
    return x_next, P_next, K, x_filt, P_filt, nis


def inputs(n: int, rows, seed: int):
    """``n`` step inputs ``(y, u, psi, eta, z, fresh)``: a slowly wandering line, velocity and attitude."""
    rng = np.random.default_rng(seed)
    chi = np.array([math.pi / 2, 0.0])
    v = np.array([0.5, 0.0, 0.0])
    psi = np.zeros(3)
    out = []
    for k in range(n):
        chi = chi + rng.normal(0.0, [2e-3, 1e-3])
        v = v + rng.normal(0.0, 0.01, 3)
        psi = 0.99 * psi + rng.normal(0.0, 0.005, 3)
        fresh = k % FRAME_EVERY == 0
        chi_y = chi + rng.normal(0.0, 0.01 if fresh else 0.003, 2)
        y = np.concatenate((chi_y, v + rng.normal(0.0, 0.02, 3)))
        u = np.array([*rng.normal(0.0, 0.2, 3), HOVER + rng.normal(0.0, 0.3)])
        eta = np.concatenate(points_from_chi(chi_y, *rows)) if fresh else None
        out.append((y, u, psi.copy(), eta, np.array([1.5, 1.55]) + rng.normal(0.0, 0.01, 2), fresh))
    return out


def _rel(a, b) -> float:
    return float(np.abs(np.asarray(a) - np.asarray(b)).max() / max(np.abs(np.asarray(b)).max(), 1e-300))


def run(steps: int, repeats: int, seed: int, clock=time.perf_counter, block: int = 1, compile_step=None):
    """Per-step times (s) of the reference and the fast step, and their largest relative difference.

    The two alternate in blocks of ``block`` consecutive steps (1: step by step); ``compile_step``
    is the fast filter's (:class:`vs_lib.estimation.ESKF`: None compiles when it can, False runs
    the step function on CasADi's virtual machine).
    """
    cam = Camera.paper_sim()
    rows = FeatureRows.for_camera(cam).normalized(cam)
    seq = inputs(steps, rows, seed)
    t_ref, t_fast, worst = [], [], 0.0
    for _ in range(repeats):
        ref, fast = (eskf.ESKF(eskf.ESKFParams(), cam, MASS, rows, compile_step) for _ in range(2))
        for f in (ref, fast):
            f.reset(seq[0][0][eskf.CHI], seq[0][0][eskf.V])
        for i in range(0, steps, block):
            chunk = seq[i:i + block]
            t0 = clock()
            for y, u, psi, eta, z, fresh in chunk:
                out = reference_step(ref, TS, y, u, psi, eta, z, fresh)
                ref.x_hat, ref.P = out[0], out[1]
            t1 = clock()
            for y, u, psi, eta, z, fresh in chunk:
                fast.step(TS, y, u, psi, eta=eta, z=z, fresh=fresh)
            t2 = clock()
            t_ref.append((t1 - t0) / len(chunk))
            t_fast.append((t2 - t1) / len(chunk))
            worst = max(worst, _rel(fast.x_hat, out[0]), _rel(fast.P, out[1]), _rel(fast.x_filt, out[3]),
                        _rel(fast.P_filt, out[4]))
    return t_ref, t_fast, worst, fast.backend


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=5000, help="filter steps per pass")
    ap.add_argument("--repeats", type=int, default=5, help="passes over the same inputs")
    ap.add_argument("--seed", type=int, default=0, help="seed of the inputs")
    ap.add_argument("--clock", choices=list(CLOCKS), default="wall",
                    help="wall: time.perf_counter; cpu: this thread's CPU time (steadier on a busy machine)")
    ap.add_argument("--block", type=int, default=1,
                    help="consecutive steps of one kind between switches (1: interleaved step by step)")
    ap.add_argument("--vm", action="store_true", help="the fast step on CasADi's virtual machine (no C compiler)")
    args = ap.parse_args(argv)
    clock = CLOCKS[args.clock]
    compile_step = False if args.vm else None
    run(200, 1, args.seed, clock, args.block, compile_step)                    # warm-up
    t_ref, t_fast, worst, backend = run(args.steps, args.repeats, args.seed, clock, args.block, compile_step)
    order = "interleaved step by step" if args.block == 1 else f"alternating blocks of {args.block} steps"
    print(f"ESKF step, {args.steps} steps x {args.repeats} passes (1 fresh frame in {FRAME_EVERY}), "
          f"{order}, {args.clock} clock; the fast step's function: {backend}")
    print(f"{'step':<10} {'median':>10} {'p10':>10} {'p90':>10}")
    for name, ts in (("reference", t_ref), ("fast", t_fast)):
        q = statistics.quantiles(ts, n=10)
        print(f"{name:<10} {statistics.median(ts) * 1e3:>8.4f}ms {q[0] * 1e3:>8.4f}ms {q[-1] * 1e3:>8.4f}ms")
    print(f"ratio of the medians (reference / fast): {statistics.median(t_ref) / statistics.median(t_fast):.2f}x")
    print(f"largest relative difference of x_hat, P, x_filt, P_filt: {worst:.1e}")


if __name__ == "__main__":
    main()
