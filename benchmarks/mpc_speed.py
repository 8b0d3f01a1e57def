"""MPC speed: one ESKF-PRE-VMPC update by each QP path, against converged IPOPT, in one run.

Flies the same closed loop (an offset start, 0.3 m beside the pipe and 0.2 rad off
its heading, then the default track) with each solver and prints, per solver, the
median and p95 wall time of one OCP solve (``SolveStats.time_ms``: the Python call
included), the closed-loop RMSEs of theta and r, and the speed-up and RMSE change
against converged IPOPT. Then it replays a hard start (1.2 m beside the pipe, 0.6
rad off: thrust and rate bounds active over much of the horizon) with each RTI
path and prints the median update time with the bounds active.

Rows (``--solvers``, default all):

* ``riccati``: the default, the Riccati recursion compiled to C, DAQP on the
  condensed QP when a bound binds (:mod:`vs_lib.controllers.qp_riccati`);
* ``riccati-vm``: the same on CasADi's virtual machine (the fallback without a compiler);
* ``hpipm``, ``qrqp``: the sparse QP of the whole horizon through ``casadi.conic``,
  its data on the virtual machine (the path before December 2026, hpipm being its default);
* ``ipopt``: converged interior point, the reference.

    python benchmarks/mpc_speed.py [--t-max 20] [--repeats 1] [--solvers riccati,ipopt]

Measured on a 2-vCPU AMD EPYC machine on December 17, 2026 (``--t-max 10``, one run, 986 solves each;
on the Intel machine shared with other work of the days before, every time was two to three times
this, the ratios about the same):

===============================  ==========  ==========  =====================  ===============
path                             median      p95         hard start (bounds)    RMSE r vs IPOPT
===============================  ==========  ==========  =====================  ===============
riccati (compiled, the default)  0.094 ms    0.117 ms    0.46 ms                +0.06 %
riccati-vm                       1.229 ms    1.390 ms    2.22 ms                +0.06 %
hpipm (VM, the old default)      3.159 ms    4.186 ms    14.8 ms                +0.06 %
qrqp                             3.413 ms    4.148 ms    10.9 ms (qrqp alone)   +0.06 %
ipopt (converged)                49.290 ms   61.161 ms   --                     reference
===============================  ==========  ==========  =====================  ===============

The hard start's bounded QPs are condensed by the compiled C function of
:mod:`vs_lib.controllers.condense_compiled`, 0.10 ms against 0.68 ms for the NumPy reference in
the same run (the line under the riccati row).

Other candidates measured on this QP before choosing (one update, replayed, this machine):
hpipm ``speed_abs`` 0.24 ms and ``robust`` 0.30 ms with a fresh buffer per call (CasADi
3.8.2 returns stale solutions through a reused buffer), but hpipm's stopping test fails
with many active bounds (it stops at 100 iterations); the condensed box QP with DAQP 0.50 ms
(its solve 56 µs); FATROP through ``casadi.conic`` fails, through ``nlpsol`` 0.74-0.88 ms.
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import numpy as np

from vs_lib import sim
from vs_lib.controllers.condense_compiled import Condenser
from vs_lib.controllers.ocp import OcpOptions
from vs_lib.controllers.qp_riccati import condense
from vs_lib.controllers.vmpc import VMPCController, build_vmpc_ocp
from vs_lib.controllers.vmpc_problem import VMPCParams
from vs_lib.sim import scenarios

#: The solvers compared: label -> OCP options.
SOLVERS = {
    "riccati": OcpOptions(),
    "riccati-vm": OcpOptions(compile_qp=False),
    "hpipm": OcpOptions(qp_solver="hpipm", compile_qp=False),
    "qrqp": OcpOptions(qp_solver="qrqp", compile_qp=False),
    "ipopt": OcpOptions(solver="ipopt"),
}

#: The hard start: 1.2 m beside the pipe, 0.6 rad off its heading, at rest.
HARD_START = np.array([math.pi / 2 + 0.6, 1.2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
#: Its parameters: no disturbance, depths 3 m, v_hd = 1 m/s, v_zd = 0.
HARD_P = np.r_[np.zeros(5), 3.0, 3.0, 1.0, 0.0]


def closed_loop(opts: OcpOptions, t_max: float, seed: int):
    """One mission; ``(metrics, solve times (ms))``."""
    ctrl = VMPCController(prediction=True, params=VMPCParams(ocp=opts))
    sc = scenarios.paper_sim(t_max=t_max, start_lateral=0.3, start_yaw_offset=0.2)
    res = sim.run(sc, ctrl, seed=seed)
    solve = res.log.diagnostics["solve_ms"]
    return res.metrics, solve[np.isfinite(solve)]


def hard_start(opts: OcpOptions, steps: int = 12, repeats: int = 5):
    """Median update time (ms) over a hard start's first ``steps`` updates, how many used the bounded QP, and the OCP."""
    sc = scenarios.paper_sim(t_max=5.0)
    times, bounded = [], 0
    for _ in range(repeats):
        ocp = build_vmpc_ocp(VMPCParams(ocp=opts), sc)
        x0 = HARD_START.copy()
        for _ in range(steps):
            _, st = ocp.solve(x0, HARD_P)
            times.append(st.time_ms)
            bounded += "bounded" in st.status or "fallback" in st.status
            X, _ = ocp.trajectory()
            x0 = X[1]
    return float(np.median(times)), bounded / repeats, steps, ocp


def condensing_times(ocp, repeats: int = 400):
    """Median time (ms) of condensing the OCP's last bounded QP: ``(compiled, NumPy reference)``, taking turns."""
    N, nx, nu = ocp.options.N, ocp.nx, ocp.nu
    fast = Condenser(ocp._rti_out, nx, nu, N, np.zeros((N * nu, N * nu), order="F"), np.zeros(N * nu))
    if fast.backend not in ("compiled", "cached"):
        return None
    H, g = np.zeros((N * nu, N * nu), order="F"), np.zeros(N * nu)
    dx0 = np.zeros(nx)
    t_fast, t_ref = [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fast.condense(dx0)
        t1 = time.perf_counter()
        condense(ocp._rti_out, dx0, nx, nu, N, H, g)
        t2 = time.perf_counter()
        t_fast.append(t1 - t0)
        t_ref.append(t2 - t1)
    return 1e3 * statistics.median(t_fast), 1e3 * statistics.median(t_ref)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--t-max", type=float, default=20.0, help="simulated seconds")
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--solvers", default=",".join(SOLVERS), help=f"comma-separated, from {', '.join(SOLVERS)}")
    ns = ap.parse_args()
    chosen = [s.strip() for s in ns.solvers.split(",") if s.strip()]
    unknown = [s for s in chosen if s not in SOLVERS]
    if unknown:
        ap.error(f"--solvers: unknown {unknown}; choose from {list(SOLVERS)}")
    rows = {}
    for label in chosen:
        meds, p95s, ms = [], [], None
        for rep in range(ns.repeats):
            ms, solve = closed_loop(SOLVERS[label], ns.t_max, seed=rep)
            meds.append(float(np.median(solve)))
            p95s.append(float(np.percentile(solve, 95)))
        rows[label] = (statistics.median(meds), statistics.median(p95s), ms)
        print(f"{label:11s} median {rows[label][0]:8.3f} ms   p95 {rows[label][1]:8.3f} ms   "
              f"RMSE theta {ms['rmse_theta']:.6f}   RMSE r {ms['rmse_r']:.6f}   "
              f"fallbacks {ms.get('ctrl_qp_fallbacks')}   solver failures {ms.get('ctrl_solver_failures')}   "
              f"{len(solve)} solves", flush=True)
    if "ipopt" in rows:
        i = rows["ipopt"]
        for label, r in rows.items():
            if label != "ipopt":
                print(f"{label}: {i[0] / r[0]:.1f}x faster than converged IPOPT (medians); RMSE change vs IPOPT: "
                      f"theta {100 * (r[2]['rmse_theta'] / i[2]['rmse_theta'] - 1):+.2f} %, "
                      f"r {100 * (r[2]['rmse_r'] / i[2]['rmse_r'] - 1):+.2f} %")
    for label in chosen:
        if label == "ipopt":
            continue
        med, bounded, steps, ocp = hard_start(SOLVERS[label])
        print(f"hard start, {label}: median update {med:.3f} ms over {steps} updates, {bounded:.0f} of them "
              f"with a bound active (bounded QP or fallback)", flush=True)
        if label == "riccati" and (times := condensing_times(ocp)) is not None:
            print(f"  its condensing: compiled {times[0]:.3f} ms, NumPy reference {times[1]:.3f} ms "
                  f"(ratio {times[0] / times[1]:.2f}, medians taking turns)", flush=True)


if __name__ == "__main__":
    main()
