"""The fault campaign: every controller through every kind of fault, and a table of how each run ended.

``python -m vs_lib faults [--quick]`` flies IBVS, IBVS-MPC, ESKF-VMPC and
ESKF-PRE-VMPC on a short straight pipe of the 1.5 kg simulation set-up
(:func:`vs_lib.sim.scenarios.paper_sim`, 5 % thrust-map error, exact
measurements) through each fault of :data:`FAULTS` over several seeds, and
sorts every run into one outcome:

* ``exception``: an exception escaped :func:`vs_lib.sim.run` (the runner
  must never let one out);
* ``crash``: into the pipe or the ground (:data:`vs_lib.sim.CRASH`);
* ``named failure``: any other failure reason (off the pipe, the failsafe
  gave up, lost, time out...);
* ``success``: the end of the pipe was reached; ``success, >1 s off`` counts
  the successes with more than 1 s off the pipe in total, computed from the
  log's lateral offsets (0 by the completion rule; checked, not assumed).

Solver faults (:class:`FaultySolver`) go in through the MPC controllers'
``solver_wrapper`` seam, after 3 s of solves, for 2 s of solves (at the
controller's solve rate: every tick for ESKF-PRE-VMPC, every frame for the
others; 30 solves for the late solver); the solver then recovers; they do not apply to IBVS, which has no solver, and it does not
fly them. Whether holding is physically possible is said per fault
(``FaultKind.holdable``): a crash in a holdable fault is a failure of the
failsafe, not of physics.
"""

from __future__ import annotations

import dataclasses
import math
import os
import time
from typing import Callable

import joblib
import numpy as np

from vs_lib import sim
from vs_lib.controllers.ocp import SolveStats
from vs_lib.controllers.registry import make_controller
from vs_lib.sim import scenarios
from vs_lib.sim.completion import off_pipe_outcome
from vs_lib.study.records import save_json, save_text
from vs_lib.study.sweeps import effective_jobs
from vs_lib.world.pipeline import Pipeline
from vs_lib.world.wind import ConstantWindParams, GaussianGustParams

#: The controllers of the paper's comparison, in the table's order.
CONTROLLERS = ("ibvs", "ibvs-mpc", "eskf-vmpc", "eskf-pre-vmpc")
MPC_CONTROLLERS = ("ibvs-mpc", "eskf-vmpc", "eskf-pre-vmpc")

#: Outcomes, in the table's order.
EXCEPTION, CRASHED, NAMED_FAILURE, SUCCESS = "exception", "crash", "named failure", "success"
OUTCOMES = (EXCEPTION, CRASHED, NAMED_FAILURE, SUCCESS)

#: Solver faults of :class:`FaultySolver`.
SOLVER_FAULTS = ("raise", "nan", "garbage", "late")


class FaultySolver:
    """An OCP whose ``solve`` misbehaves for a window of calls; everything else passes through.

    Parameters
    ----------
    ocp : LeastSquaresOcp
        The real solver.
    kind : {"raise", "nan", "garbage", "late"}
        ``raise``: ``RuntimeError``; ``nan``: a NaN input flagged a success;
        ``garbage``: a random input of 5 times the bounds' size flagged a
        success; ``late``: the real solve, then a sleep past the control tick.
    first_call : int
        The first faulty call (0-based), calls.
    n_calls : int
        Faulty calls, calls.
    rng : numpy.random.Generator
        For the garbage.
    late_s : float
        The extra delay of a late solve, s.
    """

    def __init__(self, ocp, kind: str, first_call: int, n_calls: int, rng: np.random.Generator,
                 late_s: float = 0.08):
        if kind not in SOLVER_FAULTS:
            raise ValueError(f"FaultySolver: kind must be one of {SOLVER_FAULTS}, got {kind!r}")
        self._ocp, self.kind = ocp, kind
        self._first, self._n = int(first_call), int(n_calls)
        self._rng, self._late_s = rng, float(late_s)
        self.calls = 0
        self.n_faulty = 0

    def __getattr__(self, name):
        return getattr(self._ocp, name)

    def solve(self, x0, p, u_guess=None):
        k = self.calls
        self.calls += 1
        if not self._first <= k < self._first + self._n:
            return self._ocp.solve(x0, p, u_guess=u_guess)
        self.n_faulty += 1
        if self.kind == "raise":
            raise RuntimeError("injected solver fault")
        if self.kind == "late":
            u, stats = self._ocp.solve(x0, p, u_guess=u_guess)
            time.sleep(self._late_s)
            return u, stats
        lb, ub = np.asarray(self._ocp.u_lb, float), np.asarray(self._ocp.u_ub, float)
        if self.kind == "nan":
            u = np.full(lb.shape, np.nan)
        else:
            mid, half = 0.5 * (lb + ub), 0.5 * (ub - lb)
            u = mid + 5.0 * half * self._rng.uniform(-1.0, 1.0, lb.shape)
        return u, SolveStats(time_ms=0.1, iterations=1, status="injected", success=True, cost=0.0)


@dataclasses.dataclass(frozen=True)
class FaultKind:
    """One kind of fault.

    Attributes
    ----------
    key : str
        Short name (the table's row).
    description : str
        What goes wrong, with its numbers.
    holdable : bool
        Holding position is physically possible under this fault (the vehicle
        has the thrust and the attitude authority, and its state measurements).
    changes : Callable or None
        ``changes(scenario) -> scenario`` applies the fault to the mission.
    solver : str or None
        A solver fault of :data:`SOLVER_FAULTS`.
    solver_calls : int or None
        How many solves it lasts; None: :data:`SOLVER_FAULT_S` of solves.
    """

    key: str
    description: str
    holdable: bool = True
    changes: Callable | None = None
    solver: str | None = None
    solver_calls: int | None = None


def _camera(**kw):
    return lambda sc: sc.replace(camera_sensor=dataclasses.replace(sc.camera_sensor, **kw))


#: Start of the mid-run camera outage, s (after the vehicle has settled onto the pipe).
OUTAGE_START_S = 3.0

#: A solver fault begins after this much solving, s (the solve count at the controller's solve rate), and
#: lasts :data:`SOLVER_FAULT_S`.
SOLVER_FAULT_START_S, SOLVER_FAULT_S = 3.0, 2.0

#: The faults of the campaign (and "none", the reference).
FAULTS = (
    FaultKind("none", "no fault (reference)"),
    FaultKind("camera-dead-start", "camera dead from the start (every frame lost)",
              changes=_camera(dead_windows=((0.0, math.inf),))),
    FaultKind("camera-dead-5s", f"camera dead for 5 s from t = {OUTAGE_START_S:g} s",
              changes=_camera(dead_windows=((OUTAGE_START_S, OUTAGE_START_S + 5.0),))),
    FaultKind("bursts", "bursts of lost frames: p_burst 0.1, mean 15 frames (1 s)",
              changes=_camera(p_burst=0.1, burst_mean_frames=15.0)),
    FaultKind("outliers-20", "20 % of the frames carry a false edge of 150-450 px",
              changes=_camera(p_outlier=0.2, outlier_shift_px=300.0)),
    FaultKind("outliers-50", "50 % of the frames carry a false edge of 150-450 px",
              changes=_camera(p_outlier=0.5, outlier_shift_px=300.0)),
    FaultKind("outliers-100", "every frame carries a false edge of 150-450 px",
              changes=_camera(p_outlier=1.0, outlier_shift_px=300.0)),
    FaultKind("latency-1s", "every frame arrives 1 s after its capture", changes=_camera(latency_s=1.0)),
    FaultKind("gusts-8", "gusts: Gauss-Markov wind, 2.7 m/s std per horizontal axis (peaks near 8 m/s)",
              changes=lambda sc: sc.replace(wind=GaussianGustParams(variance=(2.7**2, 2.7**2, 0.0),
                                                                    correlation_time=2.0))),
    FaultKind("wind-8", "constant cross-wind 8 m/s",
              changes=lambda sc: sc.replace(wind=ConstantWindParams(velocity=(0.0, 8.0, 0.0)))),
    FaultKind("thrust-0.7", "thrust map 0.7: the motors make 70 % of the commanded thrust",
              changes=lambda sc: sc.replace(vehicle=dataclasses.replace(sc.vehicle, thrust_map_gain=0.7))),
    FaultKind("thrust-1.3", "thrust map 1.3: the motors make 130 % of the commanded thrust",
              changes=lambda sc: sc.replace(vehicle=dataclasses.replace(sc.vehicle, thrust_map_gain=1.3))),
    FaultKind("start-1m-off", "start 1 m beside the pipe's axis", changes=lambda sc: sc.replace(start_lateral=1.0)),
    FaultKind("solver-raise", "the solver raises for 2 s of solves", solver="raise"),
    FaultKind("solver-nan", "the solver returns NaN, flagged a success, for 2 s of solves", solver="nan"),
    FaultKind("solver-garbage", "the solver returns 5x-bound garbage, flagged a success, for 2 s of solves",
              solver="garbage"),
    FaultKind("solver-late", "the solver answers 80 ms late (past a tick and a frame period) for 30 calls",
              solver="late", solver_calls=30),
)


def fault_names() -> list[str]:
    """The keys of :data:`FAULTS`."""
    return [f.key for f in FAULTS]


def fault_scenario():
    """The campaign's mission: the simulation set-up on a straight pipe of 8 m.

    6 m are flown (12 s at 0.5 m/s); the time limit of 35 s leaves room for a
    5 s outage and a 10 s hold.
    """
    pipe = Pipeline.straight(8.0)
    return scenarios.paper_sim(pipeline=pipe, name="faults-straight-8m", t_max=35.0)


def fly_fault(fault: FaultKind, controller: str, seed: int) -> dict:
    """Fly one controller through one fault; returns its record (never raises for the run's sake).

    Parameters
    ----------
    fault : FaultKind
    controller : str
        One of :data:`CONTROLLERS`.
    seed : int

    Returns
    -------
    dict
        ``fault``, ``controller``, ``seed``, ``outcome`` (:data:`OUTCOMES`),
        ``failure_reason``, ``off_pipe_s``, ``success_off_pipe`` (a success with
        more than 1 s off the pipe), ``holdable``, ``failsafe_holds``, ``sim_time_s``,
        ``wall_time_s``, ``error``.
    """
    sc = fault_scenario()
    if fault.changes is not None:
        sc = fault.changes(sc)
    ctrl = make_controller(controller)
    if fault.solver is not None:
        rng = np.random.default_rng(np.random.SeedSequence([int(seed), 7]))
        # solves per second: every tick for ESKF-PRE-VMPC, every frame for the others
        rate = sc.state_sensor.rate_hz if controller == "eskf-pre-vmpc" else sc.camera_sensor.rate_hz
        first = round(SOLVER_FAULT_START_S * rate)
        n = fault.solver_calls if fault.solver_calls is not None else round(SOLVER_FAULT_S * rate)
        ctrl.solver_wrapper = lambda ocp: FaultySolver(ocp, fault.solver, first_call=first, n_calls=n, rng=rng,
                                                       late_s=0.08)
    rec = {"fault": fault.key, "controller": controller, "seed": int(seed), "holdable": fault.holdable,
           "outcome": EXCEPTION, "failure_reason": None, "off_pipe_s": math.nan, "success_off_pipe": False,
           "failsafe_holds": 0, "sim_time_s": math.nan, "wall_time_s": math.nan, "error": None}
    t0 = time.perf_counter()
    try:
        res = sim.run(sc, ctrl, seed=seed)
    except Exception as exc:   # the campaign counts what escapes the runner; it must not stop the campaign
        rec["error"] = f"{type(exc).__name__}: {exc}"
        rec["wall_time_s"] = time.perf_counter() - t0
        return rec
    m = res.metrics
    off = off_pipe_outcome(res.log.lateral[np.isfinite(res.log.lateral)], 0.5 * sc.pipeline.D,
                           1.0 / sc.state_sensor.rate_hz, sc.max_off_pipe_s)
    reason = m["failure_reason"]
    rec.update(failure_reason=reason, off_pipe_s=off.time_off_pipe_s, sim_time_s=m["sim_time_s"],
               wall_time_s=time.perf_counter() - t0,
               failsafe_holds=int(sum(m.get(f"ctrl_failsafe_holds_{c}", 0) for c in ("blind", "estimate",
                                                                                   "solver"))))
    if m["success"]:
        rec["outcome"] = SUCCESS
        rec["success_off_pipe"] = bool(off.time_off_pipe_s > 1.0)
    elif reason is not None and reason.startswith(sim.CRASH):
        rec["outcome"] = CRASHED
    else:
        rec["outcome"] = NAMED_FAILURE
    return rec


def campaign_runs(quick: bool = False, seeds: int | None = None, faults=None, controllers=None) -> list[tuple]:
    """The ``(fault, controller, seed)`` runs of a campaign, solver faults only for the MPC controllers."""
    n_seeds = seeds if seeds is not None else (1 if quick else 4)
    if not (isinstance(n_seeds, int) and n_seeds >= 1):
        raise ValueError(f"seeds must be an integer >= 1, got {seeds!r}")
    known = {f.key: f for f in FAULTS}
    chosen = [known[k] if isinstance(k, str) and k in known else k for k in (faults or fault_names())]
    for f in chosen:
        if not isinstance(f, FaultKind):
            raise ValueError(f"faults must be names of {fault_names()}, got {f!r}")
    ctrls = list(controllers or CONTROLLERS)
    for c in ctrls:
        if c not in CONTROLLERS:
            raise ValueError(f"controllers must be among {CONTROLLERS}, got {c!r}")
    return [(f, c, s) for f in chosen for c in ctrls for s in range(n_seeds)
            if f.solver is None or c in MPC_CONTROLLERS]


def run_campaign(quick: bool = False, seeds: int | None = None, jobs: int | None = None, faults=None,
                 controllers=None) -> list[dict]:
    """Fly a campaign (:func:`campaign_runs`) on ``jobs`` processes (None: every core); the records in run order."""
    runs = campaign_runs(quick, seeds, faults, controllers)
    n_jobs = effective_jobs(jobs, len(runs))
    if n_jobs <= 1:
        return [fly_fault(f, c, s) for f, c, s in runs]
    return list(joblib.Parallel(n_jobs=n_jobs)(joblib.delayed(fly_fault)(f, c, s) for f, c, s in runs))


def campaign_table(records) -> str:
    """The campaign's table in markdown: one row per fault, then the totals.

    Columns: runs, exceptions, crashes, named failures, successes, successes
    with more than 1 s off the pipe, and the most common failure reason.
    """
    head = ("| fault | holdable | runs | exceptions | crashes | named failures | successes | "
            "successes >1 s off | most common failure |")
    lines = [head, "|---|---|---|---|---|---|---|---|---|"]

    def row(label, recs, holdable):
        n = {o: sum(r["outcome"] == o for r in recs) for o in OUTCOMES}
        off = sum(r["success_off_pipe"] for r in recs)
        reasons = [r["failure_reason"] or r["error"] for r in recs if r["outcome"] != SUCCESS]
        common = max(set(reasons), key=reasons.count) if reasons else ""
        if len(common) > 60:
            common = common[:57] + "..."
        lines.append(f"| {label} | {holdable} | {len(recs)} | {n[EXCEPTION]} | {n[CRASHED]} | {n[NAMED_FAILURE]} | "
                     f"{n[SUCCESS]} | {off} | {common} |")

    keys = list(dict.fromkeys(r["fault"] for r in records))
    for k in keys:
        recs = [r for r in records if r["fault"] == k]
        row(k, recs, "yes" if recs[0]["holdable"] else "no")
    row("**all**", list(records), "")
    return "\n".join(lines) + "\n"


def controller_table(records) -> str:
    """Outcomes per controller (markdown): runs, exceptions, crashes, named failures, successes."""
    lines = ["| controller | runs | exceptions | crashes | named failures | successes | failsafe holds |",
             "|---|---|---|---|---|---|---|"]
    for c in dict.fromkeys(r["controller"] for r in records):
        recs = [r for r in records if r["controller"] == c]
        n = {o: sum(r["outcome"] == o for r in recs) for o in OUTCOMES}
        lines.append(f"| {c} | {len(recs)} | {n[EXCEPTION]} | {n[CRASHED]} | {n[NAMED_FAILURE]} | {n[SUCCESS]} | "
                     f"{sum(r['failsafe_holds'] for r in recs)} |")
    return "\n".join(lines) + "\n"


def campaign_figures(records) -> dict:
    """The campaign's headline counts: runs, exceptions, crashes in holdable faults, successes >1 s off."""
    return {"runs": len(records),
            "exceptions": sum(r["outcome"] == EXCEPTION for r in records),
            "crashes_holdable": sum(r["outcome"] == CRASHED and r["holdable"] for r in records),
            "crashes": sum(r["outcome"] == CRASHED for r in records),
            "successes_off_pipe": sum(r["success_off_pipe"] for r in records)}


def campaign_markdown(records, wall_time_s: float, quick: bool) -> str:
    """The campaign's report: what was flown, the table per fault and per controller, the headline counts."""
    fig = campaign_figures(records)
    seeds = len(set(r["seed"] for r in records))
    parts = [
        "# Fault campaign" + (" (quick)" if quick else ""),
        "",
        f"{fig['runs']} runs: {len(set(r['fault'] for r in records))} kinds of fault (with the reference, "
        f"'none'), {len(set(r['controller'] for r in records))} controllers, {seeds} seed(s); "
        f"{wall_time_s:.0f} s of wall time on {os.cpu_count()} cores. Mission: {fault_scenario().name} "
        "(the 1.5 kg simulation set-up). Solver faults apply to the MPC controllers only.",
        "",
        f"**Exceptions escaping the runner: {fig['exceptions']}. Crashes in faults where holding is possible: "
        f"{fig['crashes_holdable']} (of {fig['crashes']} crashes). Successes with more than 1 s off the pipe: "
        f"{fig['successes_off_pipe']}.**",
        "",
        "## Per fault",
        "",
        campaign_table(records),
        "## Per controller",
        "",
        controller_table(records),
        "## The faults",
        "",
    ]
    parts += [f"- `{f.key}`: {f.description}" + ("" if f.holdable else " (holding not possible)") for f in FAULTS
              if f.key in set(r["fault"] for r in records)]
    return "\n".join(parts) + "\n"


def main(quick: bool = False, seeds: int | None = None, jobs: int | None = None, out_dir=None) -> int:
    """``python -m vs_lib faults``: fly the campaign, print its report, write it to ``out_dir`` if given.

    Returns the exit code: 0 when no exception escaped the runner, no run crashed in a holdable fault and
    no success spent more than 1 s off the pipe; 1 otherwise.
    """
    if out_dir is not None:
        if os.path.exists(out_dir) and not os.path.isdir(out_dir):
            raise ValueError(f"--out must be a directory, got the file {out_dir!r}")
        os.makedirs(out_dir, exist_ok=True)
    runs = campaign_runs(quick, seeds)
    print(f"vs_lib faults: {len(runs)} runs ({'quick' if quick else 'full'} campaign)", flush=True)
    t0 = time.perf_counter()
    records = run_campaign(quick, seeds, jobs)
    text = campaign_markdown(records, time.perf_counter() - t0, quick)
    print(text, end="")
    if out_dir is not None:
        save_text(os.path.join(out_dir, "faults.md"), text)
        save_json(records, os.path.join(out_dir, "faults.json"), {"quick": quick, "runs": len(records)})
    fig = campaign_figures(records)
    ok = fig["exceptions"] == 0 and fig["crashes_holdable"] == 0 and fig["successes_off_pipe"] == 0
    return 0 if ok else 1
