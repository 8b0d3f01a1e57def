"""The exercises of notebook 07 (notebooks/07_vmpc.ipynb): the VMPC's stage cost and its weights.

``vmpc-stage-cost`` writes the stage cost (Eq. 22), checked against the
VMPC's own residual (:func:`vs_lib.controllers.vmpc_cost.vmpc_residuals`) on
seeded random inputs; ``tune-phi-wind`` chooses (phi_theta, phi_r), checked
by flying ESKF-PRE-VMPC in the wind against :data:`PHI_WIND_SPEC`.
Importing this module registers them with :mod:`vs_lib.teaching.exercises`.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from vs_lib import sim
from vs_lib.controllers.vmpc import VMPCController
from vs_lib.controllers.vmpc_cost import vmpc_residuals
from vs_lib.controllers.vmpc_problem import PHI_V, VMPCParams
from vs_lib.model import state as S
from vs_lib.sim import scenarios
from vs_lib.teaching.exercises import (FLIGHT_TIME_LIMIT, Exercise, Wrong, _build, _compare, _pair, _rng,
                                     register)
from vs_lib.world.pipeline import Pipeline


def _check_stage_cost(fn):
    rng = _rng("vmpc-stage-cost")
    sc = scenarios.paper_sim()
    m = sc.vehicle.mass
    samples = []
    for _ in range(5):
        x = np.zeros(S.NX)
        x[S.THETA], x[S.R] = math.pi / 2 + rng.normal(0, 0.1), rng.normal(0, 0.1)
        x[S.VX], x[S.VY], x[S.VZ] = rng.normal(0.5, 0.2), rng.normal(0, 0.2), rng.normal(0, 0.1)
        x[S.ALPHA] = rng.uniform(-math.pi, math.pi)
        u = np.r_[rng.normal(0, 0.3, 3), m * 9.81 * rng.uniform(0.8, 1.2)]
        p = np.r_[np.zeros(5), 2.3, 2.3, 0.5, rng.normal(0, 0.1)]
        phi = tuple(rng.uniform(0.01, 1.0, 4))
        samples.append((x, u, p, phi, (0.05, 0.05, 0.01), 1e-3, m))

    def ref(x, u, p, phi, psi, psi_c, mass):   # the VMPC's own residual: cost = ||r||^2
        params = VMPCParams(phi=phi, psi=psi, psi_c=psi_c)
        stage, _ = vmpc_residuals(params, sc)
        xs, us, ps = ca.SX.sym("x", S.NX), ca.SX.sym("u", S.NU), ca.SX.sym("p", 9)
        r = ca.Function("r", [xs, us, ps], [stage(xs, us, ps)])
        return float(ca.sumsqr(r(x, u, p)))

    def heading_ignored(x, u, p, phi, psi, pc, mass):      # v_h = v_x: the library's cost at alpha = 0
        x0 = np.array(x, float)
        x0[S.ALPHA] = 0.0
        return ref(x0, u, p, phi, psi, pc, mass)

    def no_offset(x, u, p, phi, psi, pc, mass):            # theta - 0 instead of theta - pi/2
        x1 = np.array(x, float)
        x1[S.THETA] += math.pi / 2
        return ref(x1, u, p, phi, psi, pc, mass)
    mistakes = [("v_h = v_x (the heading alpha ignored)", heading_ignored),
                ("theta without the pi/2 offset", no_offset)]
    return _compare(fn, ref, samples, ("x", "u", "p", "phi", "psi", "psi_c", "m"), tol=1e-8, mistakes=mistakes)


register(Exercise(
    "vmpc-stage-cost", "07_vmpc", "VMPC",
    "Write stage_cost(x, u, p, phi, psi, psi_c, m) -> float: the VMPC's stage cost of Eq. (22), with our thrust "
    "term, for the state x (8,), the input u = [omega; c] (4,), the solve's parameters p (9,) (p[7] = v_hd, "
    "p[8] = v_zd), the diagonal weights phi (4 entries) and psi (3), the thrust weight psi_c and the mass m "
    "(use vs_lib.model.state for the indices).",
    "||x_o - x_od||^2_Phi + ||omega||^2_Psi + psi_c ((c - m g)/(m g))^2 with x_o = [theta; r; v_h; v_z], "
    "v_h = cos(alpha) v_x + sin(alpha) v_y (Eq. 18) and x_od = [pi/2; 0; p[7]; p[8]]; Phi and Psi are diagonal "
    "(given as tuples); the thrust term is our addition (vs_lib.controllers.vmpc).",
    _check_stage_cost, points=2,
    forbidden=("vs_lib.controllers.vmpc_cost.vmpc_residuals",)))


PHI_WIND_SPEC = {"rmse_r": 0.016, "rmse_theta": 0.005, "from_s": 4.0}


def _check_phi_wind(phi):

    ph = _pair(phi, "(phi_theta, phi_r)")
    params = _build(VMPCParams, phi=(*ph, *PHI_V))
    sc = scenarios.paper_sim(wind=True, pipeline=Pipeline.straight(12.0, 1.5), start_lateral=0.3, t_max=12.0,
                             metrics_start_s=PHI_WIND_SPEC["from_s"])
    m = sim.run(sc, VMPCController(True, params), seed=0).metrics
    if m["failure_reason"] not in (None, sim.TIMEOUT):
        raise Wrong(f"the flight failed in the wind: {m['failure_reason']} at {m['sim_time_s']:.1f} s.")
    if m["rmse_r"] > PHI_WIND_SPEC["rmse_r"] or m["rmse_theta"] > PHI_WIND_SPEC["rmse_theta"]:
        raise Wrong(f"after {PHI_WIND_SPEC['from_s']} s the RMSE of r is {m['rmse_r']:.4f} (spec <= "
                    f"{PHI_WIND_SPEC['rmse_r']}) and of theta {m['rmse_theta']:.4f} rad (spec <= "
                    f"{PHI_WIND_SPEC['rmse_theta']}).")
    return f"in the wind: RMSE r {m['rmse_r']:.4f}, theta {m['rmse_theta']:.4f} rad after {PHI_WIND_SPEC['from_s']} s."


register(Exercise(
    "tune-phi-wind", "07_vmpc", "VMPC",
    f"Choose (phi_theta, phi_r) for ESKF-PRE-VMPC so that in the paper's wind, from 0.3 m beside a straight pipe, "
    f"the RMSE of r after {PHI_WIND_SPEC['from_s']} s is at most {PHI_WIND_SPEC['rmse_r']} and that of theta at "
    f"most {PHI_WIND_SPEC['rmse_theta']} rad.",
    "the wind pushes sideways: r needs a weight large enough to be held against it, and theta one large enough "
    "not to be traded away for r (Section 2; fly a few pairs with the wind on in the panel of Section 6 first).",
    _check_phi_wind, points=3, kind="tune", time_limit=FLIGHT_TIME_LIMIT))
