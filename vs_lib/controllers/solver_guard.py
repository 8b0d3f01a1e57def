"""The guard between an MPC's solver and its command: nothing leaves the controller unchecked.

Both MPC controllers (IBVS-MPC and the VMPC) call their OCP through
:meth:`SolverGuard.solve`, which

* catches every exception the solver raises (``Exception``; a Ctrl-C still
  interrupts) and resets the solver, whose stored plan may be half-updated;
* refuses a solve the solver flags as failed, and one whose first input is
  not finite (flagged a success or not);
* checks the first input against the OCP's bounds: a violation within
  ``clamp_tol`` of the bound range (the QP's own tolerance, a few round-offs)
  is clamped and counted; a larger one is refused, since a solver that
  returns a thrust of three times its own bound is not to be believed
  anywhere (a clamp would send the bound, full thrust, as if it were a plan);
* times the call on the wall clock and counts a solve slower than its
  budget as a deadline miss (the control tick for a controller that solves
  every tick, the frame period for one that solves once per frame). The simulation does not delay the command
  of a late solve, so a miss is measured and reported, not acted on: acting
  on wall-clock time would make a run depend on the machine's load.

Each refusal has a named reason and a counter (:meth:`SolverGuard.events`);
the controller turns a refusal into its fallback (the shifted previous plan,
then the failsafe's hold, :mod:`vs_lib.controllers.failsafe`).
"""

from __future__ import annotations

import math
import time
from typing import NamedTuple

import numpy as np

from vs_lib import validation as check


class GuardedSolve(NamedTuple):
    """One guarded call.

    Attributes
    ----------
    u : ndarray (nu,) or None
        The first input, within the bounds; None when refused.
    stats : SolveStats or None
        The solver's statistics (None when it raised).
    ok : bool
        The input may be applied.
    reason : str
        Why it was refused (``""`` when ok).
    wall_ms : float
        Wall time of the call, ms.
    """

    u: np.ndarray | None
    stats: object
    ok: bool
    reason: str
    wall_ms: float


#: The counters of :meth:`SolverGuard.events`, in order.
COUNTERS = ("solver_exceptions", "solver_not_success", "solver_non_finite", "solver_out_of_bounds",
            "solver_clamped", "deadline_misses")


class SolverGuard:
    """Guards an OCP's solves (see the module docstring).

    Parameters
    ----------
    u_lb, u_ub : array_like (nu,)
        The OCP's input bounds (may be infinite).
    tick_s : float
        The solve's budget, s (> 0): a slower solve is a deadline miss.
    clamp_tol : float
        Largest violation clamped, as a fraction of the bound range ``u_ub - u_lb``
        (of ``max(1, |bound|)`` where the range is infinite), >= 0.
    """

    def __init__(self, u_lb, u_ub, tick_s: float, clamp_tol: float = 0.05):
        self.u_lb = np.asarray(u_lb, float)
        self.u_ub = np.asarray(u_ub, float)
        self.tick_s = check.positive("SolverGuard", "tick_s", tick_s, unit="s", types=(int, float))
        self.clamp_tol = check.nonnegative("SolverGuard", "clamp_tol", clamp_tol, types=(int, float))
        span = self.u_ub - self.u_lb
        finite_bound = np.fmax(np.where(np.isfinite(self.u_lb), np.abs(self.u_lb), 0.0),
                               np.where(np.isfinite(self.u_ub), np.abs(self.u_ub), 0.0))
        scale = np.where(np.isfinite(span), span, np.maximum(1.0, finite_bound))
        self._tol = self.clamp_tol * scale
        # the same as Python floats, for the per-solve checks (a NumPy call costs more than the check)
        self._lb_list, self._ub_list, self._tol_list = self.u_lb.tolist(), self.u_ub.tolist(), self._tol.tolist()
        self.counts = dict.fromkeys(COUNTERS, 0)

    def _refuse(self, ocp, counter: str, reason: str, stats, wall_ms: float, reset: bool) -> GuardedSolve:
        self.counts[counter] += 1
        if reset:
            try:
                ocp.reset()
            except Exception:   # noqa: BLE001 - a solver that cannot even reset is rebuilt by nothing here
                pass
        return GuardedSolve(None, stats, False, reason, wall_ms)

    def solve(self, ocp, x0, p, u_guess=None) -> GuardedSolve:
        """``ocp.solve(x0, p, u_guess=u_guess)`` guarded; never raises for the solver's sake.

        Parameters
        ----------
        ocp : LeastSquaresOcp or an object with the same ``solve`` and ``reset``
        x0 : ndarray (nx,)
        p : ndarray (n_p,)
        u_guess : ndarray (nu,), optional

        Returns
        -------
        GuardedSolve
        """
        t0 = time.perf_counter()
        try:
            u, stats = ocp.solve(x0, p, u_guess=u_guess)
        except Exception as exc:   # any solver error becomes the fallback, at the controller's boundary
            wall = 1e3 * (time.perf_counter() - t0)
            self._deadline(wall)
            msg = str(exc).splitlines()[-1] if str(exc) else ""
            return self._refuse(ocp, "solver_exceptions", f"solver raised {type(exc).__name__}: {msg}", None,
                                wall, reset=True)
        wall = 1e3 * (time.perf_counter() - t0)
        self._deadline(wall)
        if not getattr(stats, "success", False):
            return self._refuse(ocp, "solver_not_success", f"solver status: {getattr(stats, 'status', '?')}",
                                stats, wall, reset=False)
        u = np.asarray(u, float)
        us = u.tolist() if u.shape == self.u_lb.shape else None      # the checks on nu Python floats
        if us is None or not all(map(math.isfinite, us)):
            return self._refuse(ocp, "solver_non_finite", "solver returned a non-finite input", stats, wall,
                                reset=True)
        clamp = False
        for ui, lo, hi, tol in zip(us, self._lb_list, self._ub_list, self._tol_list):
            viol = max(lo - ui, ui - hi)       # the violation of the bound range, <= 0 inside
            if viol > tol:
                viol = np.maximum(self.u_lb - u, u - self.u_ub)
                i = int(np.argmax(viol - self._tol))
                return self._refuse(ocp, "solver_out_of_bounds",
                                    f"solver input {i} = {u[i]:.4g} outside its bounds [{self.u_lb[i]:.4g}, "
                                    f"{self.u_ub[i]:.4g}]", stats, wall, reset=True)
            clamp = clamp or viol > 0.0
        if clamp:
            self.counts["solver_clamped"] += 1
            u = np.clip(u, self.u_lb, self.u_ub)
        return GuardedSolve(u, stats, True, "", wall)

    def _deadline(self, wall_ms: float) -> None:
        if wall_ms > 1e3 * self.tick_s:
            self.counts["deadline_misses"] += 1

    def events(self) -> dict:
        """The counters (:data:`COUNTERS`), for the run's metrics."""
        return dict(self.counts)


def first_input_of_plan(ocp, u_lb, u_ub):
    """The first input (nu,) of the OCP's stored (shifted) plan if it is finite and within the bounds, else None."""
    try:
        _, U = ocp.trajectory()
    except Exception:   # noqa: BLE001 - no plan (never solved, or reset): no fallback input
        return None
    u = np.asarray(U[0], float)
    if not np.all(np.isfinite(u)) or np.any(u < np.asarray(u_lb) - 1e-9) or np.any(u > np.asarray(u_ub) + 1e-9):
        return None
    return u.copy()

