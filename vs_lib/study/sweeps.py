"""Monte-Carlo sweeps: many controllers over many scenarios and seeds, in parallel, as records.

A sweep is a list of :class:`RunSpec` (a case label, a :class:`Method`, a
seed and the :class:`~vs_lib.sim.scenarios.Scenario` to fly). :func:`run_sweep`
flies them with joblib on the local cores, or on a Dask cluster when a
``distributed.Client`` is given (joblib's ``"dask"`` backend), with a
progress bar on stderr, and returns one :class:`RunOutput` per spec in the
order of the specs; ``on_result(index, output)`` hands each output to the
caller as it arrives (how ``reproduce`` appends its ``records.jsonl`` run by
run). Local workers are capped by :func:`effective_jobs`. Every run yields a record, a failed run too (its
``failure_reason`` says why; an exception inside a run is caught and recorded
as ``"error: ..."``), so nothing is ever dropped from a table.

Records are flat dicts of JSON types (:data:`RECORD_FIELDS`):
:func:`save_json`, :func:`save_csv`; :func:`aggregate` summarizes them per
case and method (mean and standard deviation over the seeds that succeeded,
success counts) and :func:`markdown_table` prints that in the layout of the
paper's tables.
"""

from __future__ import annotations

import dataclasses
import math
import os
import sys
import time
import traceback

import joblib
import numpy as np

from vs_lib import sim
from vs_lib.controllers.registry import make_controller
from vs_lib.study.methods import Method, with_noise

#: Columns of a record, in order (the CSV header).
RECORD_FIELDS = (
    "case", "method", "controller", "weights", "sigma2", "noise", "eskf_tuning", "seed", "scenario",
    "success", "failure_reason", "rmse_theta", "rmse_r", "max_abs_theta_err", "max_abs_r",
    "time_off_pipe_s", "max_lateral_m", "inspected_length_m", "sim_time_s", "wall_time_s", "realtime_factor",
    "mpc_solve_ms_median", "mpc_solve_ms_p95", "frames", "frames_lost", "frames_outlier",
    "solver_failures", "hover_fallbacks", "blind_hovers",
)


_COUNT_FIELDS = ("frames", "frames_lost", "frames_outlier", "solver_failures", "hover_fallbacks", "blind_hovers")


#: Record fields that measure the machine, not the flight (excluded by :func:`comparable`).
TIMING_FIELDS = ("wall_time_s", "realtime_factor", "mpc_solve_ms_median", "mpc_solve_ms_p95")


@dataclasses.dataclass(frozen=True, eq=False)
class RunSpec:
    """One mission of a sweep.

    Attributes
    ----------
    case : str
        Column label of the results table (e.g. ``"wind"``, ``"SP-NW"``).
    method : Method
    seed : int
        Seed of the run's ``numpy.random.Generator`` (>= 0).
    scenario : vs_lib.sim.scenarios.Scenario
        The mission as flown: the method's ``sigma2`` and ``noise`` are applied
        by :func:`with_noise` when the spec is made with :func:`spec`.
    keep_trace : bool
        Return the run's time series (:class:`Trace`) for figures.
    """

    case: str
    method: Method
    seed: int
    scenario: object
    keep_trace: bool = False

    def __post_init__(self):
        if not (isinstance(self.seed, (int, np.integer)) and self.seed >= 0):
            raise ValueError(f"RunSpec.seed must be an integer >= 0, got {self.seed!r}")


def spec(case: str, method: Method, seed: int, scenario, keep_trace: bool = False) -> RunSpec:
    """A :class:`RunSpec` whose scenario carries the method's measurement noise (:func:`with_noise`)."""
    return RunSpec(case=case, method=method, seed=int(seed),
                   scenario=with_noise(scenario, method.sigma2, method.noise), keep_trace=keep_trace)


@dataclasses.dataclass
class Trace:
    """Time series of one run, for figures (a 10 Hz subsample, solve times in full).

    Attributes
    ----------
    t : ndarray (K,)
        Time, s.
    chi : ndarray (K, 2)
        True ``(theta, r)`` (NaN while the pipe is not fully visible).
    p : ndarray (K, 3)
        Position, m in W.
    solve_ms : ndarray (M,)
        Every MPC solve time of the run, ms (empty for IBVS).
    failure_t : float or None
        Time the run stopped on a failure, s.
    """

    t: np.ndarray
    chi: np.ndarray
    p: np.ndarray
    solve_ms: np.ndarray
    failure_t: float | None


@dataclasses.dataclass
class RunOutput:
    """What a run returns: its record (:data:`RECORD_FIELDS`), its solve times, and a trace if asked for."""

    record: dict
    solve_ms: np.ndarray
    trace: Trace | None = None


def _record(sp: RunSpec, metrics: dict | None, error: str | None = None) -> dict:
    m = metrics or {}
    nan = math.nan
    rec = {
        "case": sp.case, "method": sp.method.label, "controller": sp.method.controller,
        "weights": sp.method.weights, "sigma2": sp.method.sigma2, "noise": sp.method.noise,
        "eskf_tuning": sp.method.eskf_tuning, "seed": int(sp.seed),
        "scenario": sp.scenario.name,
        "success": bool(m.get("success", False)) and error is None,
        "failure_reason": f"error: {error}" if error else m.get("failure_reason"),
    }
    for key in RECORD_FIELDS[len(rec):]:
        src = {"solver_failures": "ctrl_solver_failures", "hover_fallbacks": "ctrl_hover_fallbacks",
               "blind_hovers": "ctrl_blind_hover_episodes"}.get(key, key)
        v = m.get(src, nan if key not in _COUNT_FIELDS else 0)
        rec[key] = int(v) if isinstance(v, (int, np.integer)) and not isinstance(v, bool) else float(v)
    return rec


def run_one(sp: RunSpec) -> RunOutput:
    """Fly one spec; never raises for a failure of the run (it is in the record)."""

    try:
        res = sim.run(sp.scenario, make_controller(sp.method.controller_spec(sp.scenario)), seed=sp.seed)
    except Exception as exc:  # a bug or an invalid combination: recorded, not lost
        msg = f"{type(exc).__name__}: {exc}"
        print(f"run {sp.case} / {sp.method.label} / seed {sp.seed} raised:\n{traceback.format_exc()}",
              file=sys.stderr)
        return RunOutput(record=_record(sp, None, error=msg), solve_ms=np.zeros(0, np.float32))
    log = res.log
    ms = np.asarray(log.diagnostics.get("solve_ms", np.zeros(0)), dtype=float)
    ms = ms[np.isfinite(ms)].astype(np.float32)
    trace = None
    if sp.keep_trace and log.t.size:
        dt = float(np.median(np.diff(log.t))) if log.t.size > 1 else 0.01
        step = max(1, int(round(0.1 / dt)))
        failure_t = None if res.metrics["success"] else float(log.t[-1])
        trace = Trace(t=log.t[::step].copy(), chi=log.chi_true[::step].copy(), p=log.p[::step].copy(),
                      solve_ms=ms, failure_t=failure_t)
    return RunOutput(record=_record(sp, res.metrics), solve_ms=ms, trace=trace)


class _Progress:
    """A one-line text progress bar on a stream (stderr by default)."""

    def __init__(self, total: int, stream=None, width: int = 30, label: str = "runs"):
        self.total, self.width, self.label = total, width, label
        self.stream = stream if stream is not None else sys.stderr
        self.t0 = time.perf_counter()
        self.done = 0
        self.failed = 0

    def update(self, failed: bool) -> None:
        self.done += 1
        self.failed += int(failed)
        frac = self.done / self.total if self.total else 1.0
        bar = "#" * int(round(frac * self.width))
        el = time.perf_counter() - self.t0
        eta = el / self.done * (self.total - self.done) if self.done else 0.0
        end = "\n" if self.done == self.total else ""
        self.stream.write(f"\r[{bar:<{self.width}}] {self.done}/{self.total} {self.label}, "
                          f"{self.failed} failed, {el:5.0f} s elapsed, ~{eta:4.0f} s left{end}")
        self.stream.flush()


#: Rough wall time per simulated second of each controller on one core (for scheduling only),
#: from benchmarks/sim_speed.py: the real-time factors 4, 12, 16 and 20.
_COST_PER_SIM_S = {"eskf-pre-vmpc": 1 / 4, "eskf-vmpc": 1 / 12, "ibvs-mpc": 1 / 16, "ibvs": 1 / 20}


def expected_cost(sp: RunSpec) -> float:
    """A rough wall time of a run, s (its mission time at ``v_hd`` times a per-controller factor)."""
    sc = sp.scenario
    return sc.inspection_length / sc.v_hd * _COST_PER_SIM_S.get(sp.method.controller, 1 / 20)


def effective_jobs(jobs: int | None, n_runs: int) -> int:
    """The local worker processes a sweep of ``n_runs`` runs uses: ``min(jobs, n_runs, os.cpu_count())``.

    Parameters
    ----------
    jobs : int or None
        Requested workers (>= 1); None: every core.
    n_runs : int
        Runs to fly (>= 0).

    Returns
    -------
    int
        At least 1.
    """
    if jobs is not None and not (isinstance(jobs, (int, np.integer)) and not isinstance(jobs, bool) and jobs >= 1):
        raise ValueError(f"jobs must be None or an integer >= 1, got {jobs!r}")
    cores = os.cpu_count() or 1
    return max(1, min(cores if jobs is None else int(jobs), int(n_runs), cores))


def run_sweep(specs, jobs: int | None = None, client=None, progress: bool = True,
              on_result=None) -> list[RunOutput]:
    """Fly every spec and return their outputs in the order of ``specs``.

    Parameters
    ----------
    specs : sequence of RunSpec
    jobs : int or None
        Local worker processes (joblib ``n_jobs``; None: every core, 1: in this
        process, no pool), capped to :func:`effective_jobs` (never more
        workers than runs or cores). Ignored with ``client``.
    client : distributed.Client or None
        Run on this Dask cluster through joblib's ``"dask"`` backend.
    progress : bool
        Print a progress bar to stderr.
    on_result : callable or None
        ``on_result(index, output)``, called in this process as each run
        finishes (in the order they finish), with the index of its spec in
        ``specs``. An exception it raises (a KeyboardInterrupt too) stops the
        sweep and propagates; the outputs already handed over are the
        caller's to keep.

    Returns
    -------
    list of RunOutput
    """

    specs = list(specs)
    for i, sp in enumerate(specs):
        if not isinstance(sp, RunSpec):
            raise ValueError(f"specs[{i}] must be a RunSpec, got {type(sp).__name__}")
    n_jobs = effective_jobs(jobs, len(specs))
    if on_result is not None and not callable(on_result):
        raise ValueError(f"on_result must be None or a callable (index, output), got {on_result!r}")
    bar = _Progress(len(specs)) if progress and specs else None
    out: list[RunOutput | None] = [None] * len(specs)

    def indexed(i, sp):
        return i, run_one(sp)

    def arrived(i, ro):
        out[i] = ro
        if on_result is not None:
            on_result(i, ro)
        if bar:
            bar.update(not ro.record["success"])

    # Longest runs first (longest-processing-time scheduling), one run per task: the sweep's wall
    # time is then close to the total work / workers instead of waiting on a late long run.
    order = sorted(range(len(specs)), key=lambda i: -expected_cost(specs[i]))
    if client is None and n_jobs == 1:
        for i in order:
            arrived(*indexed(i, specs[i]))
        return out
    ctx = (joblib.parallel_config(backend="dask", client=client) if client is not None
           else joblib.parallel_config(backend="loky", n_jobs=n_jobs))
    with ctx:
        par = joblib.Parallel(n_jobs=-1 if client is not None else n_jobs,
                              return_as="generator_unordered", batch_size=1, pre_dispatch="all")
        for i, ro in par(joblib.delayed(indexed)(i, specs[i]) for i in order):
            arrived(i, ro)
    return out
