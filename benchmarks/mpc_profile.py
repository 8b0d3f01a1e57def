"""Where one VMPC real-time iteration spends its time: QP data, QP solver, the rest.

Builds the VMPC's OCP on the paper's simulation scenario, warm-starts it at a
fixed state near the cruise and times ``--n`` solves, splitting each into the
QP-data evaluation (model, RK4 sensitivities, Gauss-Newton Hessian), the hpipm
call and everything else (Python, bounds, shift, cost). ``--compile`` uses the
QP data compiled to C (vs_lib.controllers.compile_cache; the first run compiles and caches).

    python benchmarks/mpc_profile.py [--n 400] [--compile]
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from vs_lib.controllers.ocp import OcpOptions
from vs_lib.controllers.vmpc import build_vmpc_ocp
from vs_lib.controllers.vmpc_problem import VMPCParams
from vs_lib.model import state as S
from vs_lib.model.unified import GRAVITY
from vs_lib.sim import scenarios


class _Timed:
    """Wraps a CasADi Function, adding its call time to ``total``; passes ``stats()`` through."""

    def __init__(self, fun):
        self.fun, self.total = fun, 0.0

    def __call__(self, *args, **kwargs):
        t0 = time.perf_counter()
        out = self.fun(*args, **kwargs)
        self.total += time.perf_counter() - t0
        return out

    def stats(self):
        return self.fun.stats()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=400, help="timed solves")
    ap.add_argument("--compile", action="store_true", help="QP data compiled to C")
    ns = ap.parse_args()
    sc = scenarios.paper_sim()
    t0 = time.perf_counter()
    ocp = build_vmpc_ocp(VMPCParams(ocp=OcpOptions(compile_qp=ns.compile)), sc)
    print(f"build {time.perf_counter() - t0:.2f} s; QP data: {ocp.qp_data_backend}")
    x0 = np.zeros(S.NX)
    x0[S.THETA], x0[S.R], x0[S.VX] = math.pi / 2 + 0.05, 0.05, 0.5
    p = np.r_[np.zeros(5), 2.27, 2.27, 0.5, 0.0]
    ocp.solve(x0, p, u_guess=np.array([0.0, 0.0, 0.0, sc.vehicle.mass * GRAVITY]))
    qd, qp = _Timed(ocp._qp_data), _Timed(ocp._qp)
    ocp._qp_data, ocp._qp = qd, qp
    times = []
    for _ in range(ns.n):
        t0 = time.perf_counter()
        ocp.solve(x0, p)
        times.append(time.perf_counter() - t0)
    mean = 1e3 * float(np.mean(times))
    a, b = 1e3 * qd.total / ns.n, 1e3 * qp.total / ns.n
    print(f"solve median {1e3 * np.median(times):.3f} ms (mean {mean:.3f}): QP data {a:.3f} ms, "
          f"QP solver {b:.3f} ms, rest {mean - a - b:.3f} ms")


if __name__ == "__main__":
    main()
