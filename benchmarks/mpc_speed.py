"""MPC speed: the same ESKF-PRE-VMPC closed loop solved by real-time iterations and by converged IPOPT.

Prints, for each solver, the median and p95 wall time of one MPC update (the
OCP solve inside the controller, Python overhead included) and the closed-loop
RMSEs of theta and r, then the ratio of the medians and the RMSE differences.
Rows: RTI with the QP data on CasADi's virtual machine (the default), RTI with
the QP data compiled to C (``OcpOptions(compile_qp=True)``, skipped with
``--no-compile``; the first run compiles and caches, see vs_lib.controllers.compile_cache), and
converged IPOPT.

    python benchmarks/mpc_speed.py [--t-max 20] [--qp hpipm] [--repeats 1] [--no-compile]
"""

from __future__ import annotations

import argparse
import statistics

import numpy as np

from vs_lib import sim
from vs_lib.controllers.ocp import OcpOptions
from vs_lib.controllers.vmpc import VMPCController
from vs_lib.controllers.vmpc_problem import VMPCParams
from vs_lib.sim import scenarios


def run_once(solver: str, qp: str, t_max: float, seed: int, compile_qp: bool = False):
    opts = OcpOptions(solver=solver, qp_solver=qp, compile_qp=compile_qp)
    ctrl = VMPCController(prediction=True, params=VMPCParams(ocp=opts))
    # an offset start (0.3 m beside the pipe, 0.2 rad off its heading) so that there is an
    # error to regulate, then cruise along the default track
    sc = scenarios.paper_sim(t_max=t_max, start_lateral=0.3, start_yaw_offset=0.2)
    res = sim.run(sc, ctrl, seed=seed)
    solve = res.log.diagnostics["solve_ms"]
    solve = solve[np.isfinite(solve)]
    return res.metrics, solve


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--t-max", type=float, default=20.0, help="simulated seconds")
    ap.add_argument("--qp", default="hpipm", help="QP solver of the RTI scheme (hpipm, qrqp, osqp)")
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--no-compile", action="store_true", help="skip the RTI row with compiled QP data")
    ns = ap.parse_args()
    rows = {}
    variants = [("rti", False, f"RTI ({ns.qp})")]
    if not ns.no_compile:
        variants.append(("rti", True, f"RTI ({ns.qp}), C"))
    variants.append(("ipopt", False, "IPOPT (converged)"))
    for solver, comp, label in variants:
        meds, p95s, ms = [], [], None
        for rep in range(ns.repeats):
            ms, solve = run_once(solver, ns.qp, ns.t_max, seed=rep, compile_qp=comp)
            meds.append(float(np.median(solve)))
            p95s.append(float(np.percentile(solve, 95)))
        rows[label] = (statistics.median(meds), statistics.median(p95s), ms)
        print(f"{label:20s} median {rows[label][0]:7.2f} ms   p95 {rows[label][1]:7.2f} ms   "
              f"RMSE theta {ms['rmse_theta']:.5f}   RMSE r {ms['rmse_r']:.5f}   "
              f"solver failures {ms.get('ctrl_solver_failures')}   {len(solve)} solves", flush=True)
    i = rows["IPOPT (converged)"]
    for label, r in rows.items():
        if label.startswith("RTI"):
            print(f"{label}: speed-up of the median over IPOPT {i[0] / r[0]:.1f}x;  RMSE change vs IPOPT: "
                  f"theta {100 * (r[2]['rmse_theta'] / i[2]['rmse_theta'] - 1):+.1f} %, "
                  f"r {100 * (r[2]['rmse_r'] / i[2]['rmse_r'] - 1):+.1f} %")


if __name__ == "__main__":
    main()
