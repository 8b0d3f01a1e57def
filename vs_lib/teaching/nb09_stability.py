"""The exercises of notebook 09 (notebooks/09_stability.ipynb): the terminal cost and Theorem 1, in numbers.

``horizon-decrease`` (kind "predict"): before Section 7 runs the MPC on its own
model, the student predicts what ``J*`` does along that loop with the paper's
terminal weight and a long horizon; the check runs that loop itself
(:func:`vs_lib.analysis.nominal_closed_loop`, well under a second) and derives
the answer from the measured decrease shares. ``terminal-tune`` (kind
"tune"): the student chooses the Riccati terminal's margin ``kappa`` and the
horizon ``N`` against a specification that lives only here
(:data:`TERMINAL_SPEC`), evaluated with the notebook's own tools: Assumption 1
(Eq. 27) on sampled errors (:func:`vs_lib.analysis.check_terminal_decrease`)
and the nominal closed loop. Importing this module registers them with
:mod:`vs_lib.teaching.exercises`.
"""

from __future__ import annotations

import math

import numpy as np

from vs_lib import analysis
from vs_lib.controllers import vmpc_terminal
from vs_lib.controllers.ocp import OcpOptions
from vs_lib.controllers.vmpc import build_vmpc_ocp
from vs_lib.controllers.vmpc_problem import VMPCParams
from vs_lib.model import state as S
from vs_lib.sim import scenarios
from vs_lib.teaching.exercises import Exercise, Wrong, _build, _pair, _rng, register
from vs_lib.world.pipeline import Pipeline

#: Steps of ``tp`` of the nominal closed loops (6 s), from the state of the notebook's Section 6.
NOMINAL_STEPS = 60


def _scenario():
    """The notebook's set-up: the paper's simulation on a straight 20 m pipe."""
    return scenarios.paper_sim(pipeline=Pipeline.straight(20.0, 1.5))


def _start(sc):
    """The state of Section 6: the line tilted by 0.15 rad, off-centre by r = 0.12, hovering; with the reference."""
    x_ref, u_ref, p_ref = vmpc_terminal.reference(sc)
    x0 = x_ref.copy()
    x0[S.THETA] += 0.15
    x0[S.R], x0[S.VX] = 0.12, 0.0
    return x0, u_ref, p_ref


def _nominal(params, sc):
    """The MPC of ``params`` on its own model (Theorem 1's setting): the run, its decrease shares, the final error.

    ``compile_qp=False``: CasADi's virtual machine, no C compilation of a new horizon (a few seconds each).
    """
    x0, u_ref, p_ref = _start(sc)
    ocp = build_vmpc_ocp(params, sc)
    out = analysis.nominal_closed_loop(ocp, x0, p_ref, NOMINAL_STEPS, u_guess=u_ref)
    shares = analysis.decrease_shares(out["cost"], out["stage_cost"])
    z_end = float(np.max(np.abs(vmpc_terminal.heading_frame_error(out["x"][-1], p_ref))))
    return out, shares, z_end


def _params(terminal, N, solver="rti", **fields):
    return _build(VMPCParams, terminal=terminal, ocp=_build(OcpOptions, N=N, solver=solver, compile_qp=False),
                  **fields)


# ------------------------------------------------------------- horizon-decrease (predict)
#: The options of ``horizon-decrease`` (also printed in the notebook).
DECREASE_OPTIONS = {
    "a": "J* falls at every step by at least the stage cost l: the proof's inequality holds all the same",
    "b": "J* falls at every step, but by less than l: the proof's inequality fails at (almost) every step",
    "c": "J* rises on a sizeable share of the steps: with this terminal weight the loop is unstable",
    "d": "J* hardly moves: the terminal cost soaks up the decrease, J*(k+1) - J*(k) is about zero",
}


def _decrease_letter(sh) -> str:
    """The option the measured shares make true (the right answer is derived from the run, never stored)."""
    if sh.decrease < 0.9:
        return "c"
    if abs(sh.median_ratio) < 0.05:
        return "d"
    return "a" if sh.proof >= 0.9 else "b"


def _check_horizon_decrease(answer):
    if not isinstance(answer, str) or answer.strip().strip("()").lower() not in DECREASE_OPTIONS:
        raise Wrong(f"answer with one letter among {', '.join(repr(k) for k in DECREASE_OPTIONS)} (a string); "
                    f"got {answer!r}.")
    letter = answer.strip().strip("()").lower()
    sc = _scenario()
    params = _params("paper", 20)
    out, sh, z_end = _nominal(params, sc)
    right = _decrease_letter(sh)
    measured = (f"On its own model with Phi_N = Phi and N = 20 (RTI, {NOMINAL_STEPS} steps of {params.ocp.tp:g} s "
                f"from the state of Section 6), J* fell on {100 * sh.decrease:.0f} % of the steps and by at least "
                f"the stage cost on {100 * sh.proof:.0f} % (median (J*(k+1) - J*(k)) / l = {sh.median_ratio:+.3f}); "
                f"the final error is {z_end:.2g}.")
    if letter != right:
        why = {"b": "The bracket of Section 1 is positive at every step (Assumption 1 fails, as Section 5 found on "
                    "every sample), so the proof's bound cannot be shown; yet with 20 steps the plan's tail is "
                    "already small, so the shifted candidate loses little and J* still falls by most of l. The "
                    "decrease comes from the long horizon, not from the theorem.",
               "a": "Even without Assumption 1 the bound can hold along a particular trajectory.",
               "c": "With this horizon the plans cannot exploit the unweighted end of the horizon enough.",
               "d": "The terminal cost does not absorb the decrease here."}[right]
        raise Wrong(f"you predicted ({letter}) {DECREASE_OPTIONS[letter]}; the run says ({right}) "
                    f"{DECREASE_OPTIONS[right]}. {measured} {why}")
    return f"right: ({right}). {measured}"


register(Exercise(
    "horizon-decrease", "09_stability", "stability",
    "Predict, before Section 7 runs it: the MPC with the paper's terminal weight Phi_N = Phi and the long "
    "horizon N = 20 runs on its own model (Theorem 1's setting) from the state of Section 6. Along that loop, "
    "what does J* do from step to step? Answer one letter: "
    + "; ".join(f"({k}) {v}" for k, v in DECREASE_OPTIONS.items()) + ".",
    "Section 5 found Eq. (27) failing with Phi_N = Phi on every sample: the bracket of Section 1's candidate is "
    "positive. What does that say about J*(k+1) - J*(k) + l, and what does a 2 s horizon leave for that bracket "
    "to spoil?",
    _check_horizon_decrease, points=1, kind="predict"))


# ------------------------------------------------------------- terminal-tune (tune)
#: The specification of ``terminal-tune`` (not printed in the notebook): Eq. (27) on every sampled error in the box
#: of ``region_scale`` times ``vmpc_terminal.NEIGHBOURHOOD``; in the nominal loop, a final heading-frame error below
#: ``converged``, the proof's bound on at least ``proof`` of the steps, a closed-loop cost (the sum of the stage
#: costs) at most ``cost_excess`` above that of the long horizon ``N_long`` (default margin); and the horizon no
#: longer than ``N_max`` (a solve costs about N; N = 1 cannot meet the cost at any margin).
TERMINAL_SPEC = {"region_scale": 0.3, "region_samples": 300, "converged": 1e-2, "proof": 0.95,
                 "cost_excess": 0.08, "N_long": 20, "N_max": 2, "N_limit": 40}


def _region(params, sc, rng):
    """Assumption 1 (Eq. 27) on sampled errors near the reference, on the OCP's own nonlinear step."""
    P_N, K, info = vmpc_terminal.riccati_terminal_weight(params, sc)
    lin = info.lin
    E = analysis.sample_errors(TERMINAL_SPEC["region_samples"], TERMINAL_SPEC["region_scale"], rng)
    return analysis.check_terminal_decrease(P_N, K, lin.A, lin.B, lin.Q, lin.R, E,
                                            nonlinear=analysis.NonlinearErrorModel(params, sc)).nonlinear


def _check_terminal_tune(answer):
    kappa, n = _pair(answer, "(kappa, N): the terminal margin and the horizon")
    if not (math.isfinite(n) and n == int(n) and n >= 1):
        raise Wrong(f"N is a number of steps, a whole number >= 1; got {n:g}.")
    N, spec = int(n), TERMINAL_SPEC
    if N > spec["N_limit"]:
        raise Wrong(f"N = {N} is a plan of {0.1 * N:g} s, far from cheap; this check flies horizons up to "
                    f"{spec['N_limit']} steps.")
    params = _params("riccati", N, terminal_margin=kappa)
    sc = _scenario()
    region = _region(params, sc, _rng("terminal-tune"))
    if region.share_holds < 1.0:
        raise Wrong(f"with kappa = {kappa:g} Eq. (27) fails on {100 * (1 - region.share_holds):.1f} % of "
                    f"{region.n} sampled errors close to the reference (worst gap {region.worst_relative:+.3f} of "
                    f"the stage cost): the margin does not cover the nonlinear remainder there. Raise kappa.")
    out, sh, z_end = _nominal(params, sc)
    if not out["success"].all() or not z_end < spec["converged"]:
        raise Wrong(f"the nominal closed loop with N = {N} did not settle: {int((~out['success']).sum())} failed "
                    f"solves, final heading-frame error {z_end:.3g} after {NOMINAL_STEPS} steps.")
    cost = 2 * float(np.sum(out["stage_cost"]))                  # paper units, like Eq. (25)
    long_cost = 2 * float(np.sum(_nominal(_params("riccati", spec["N_long"]), sc)[0]["stage_cost"]))
    excess = cost / long_cost - 1.0
    figures = (f"kappa = {kappa:g}, N = {N}: the bound J*(k+1) <= J*(k) - l(k) held on {100 * sh.proof:.0f} % of "
               f"the {sh.n} steps (median dJ*/l = {sh.median_ratio:+.3f}), and the closed loop cost "
               f"{100 * excess:+.1f} % against N = {spec['N_long']}")
    if sh.proof < spec["proof"]:
        raise Wrong(f"{figures}. The proof's bound fails too often: the terminal cost prices what the short horizon "
                    f"leaves out too cheaply. Raise kappa (or lengthen N).")
    if excess > spec["cost_excess"]:
        raise Wrong(f"{figures}. The closed loop costs too much: a large margin overstates the cost-to-go, so each "
                    f"short plan overreacts. Lower kappa (or lengthen N).")
    if N > spec["N_max"]:
        raise Wrong(f"{figures}: stable, the bound holds and the cost is fine, but a shorter horizon can do all this "
                    f"too, and every solve costs about N. Shorten N (the margin will need retuning).")
    return (f"{figures}. Eq. (27) holds on all {region.n} samples in the box of scale {spec['region_scale']:g}; the "
            f"spec: the bound on >= {100 * spec['proof']:.0f} % of the steps, a cost at most "
            f"{100 * spec['cost_excess']:.0f} % above N = {spec['N_long']}, N <= {spec['N_max']} (N = 1 cannot "
            f"meet the cost at any margin). With the right terminal weight two steps of 0.1 s do nearly the work "
            f"of twenty.")


register(Exercise(
    "terminal-tune", "09_stability", "stability",
    "Choose (kappa, N): the Riccati terminal's margin kappa (VMPCParams.terminal_margin) and the horizon N, so "
    "that, from the state of Section 6 on the MPC's own model, the loop settles, the proof's bound "
    "J*(k+1) <= J*(k) - l(k) holds (Eq. 31) and Assumption 1 (Eq. 27) holds near the reference, with a closed "
    "loop that costs little more than a long horizon's, and as cheaply as possible: the shortest horizon "
    "that can.",
    "Section 5's table: kappa buys the region where Eq. (27) holds. A short horizon leans on the terminal cost: "
    "it needs a larger kappa for the bound, but too large a kappa makes every short plan overreact.",
    _check_terminal_tune, points=3, kind="tune"))
