"""Monte-Carlo sweeps: many controllers over many scenarios and seeds, in parallel, as records.

A sweep is a list of :class:`RunSpec` (a case label, a :class:`Method`, a
seed and the :class:`~vs_lib.scenarios.Scenario` to fly). :func:`run_sweep`
flies them with joblib on the local cores, or on a Dask cluster when a
``distributed.Client`` is given (joblib's ``"dask"`` backend), with a
progress bar on stderr, and returns one :class:`RunOutput` per spec in the
order of the specs. Every run yields a record, a failed run too (its
``failure_reason`` says why; an exception inside a run is caught and recorded
as ``"error: ..."``), so nothing is ever dropped from a table.

Records are flat dicts of JSON types (:data:`RECORD_FIELDS`):
:func:`save_json`, :func:`save_csv`; :func:`aggregate` summarizes them per
case and method (mean and standard deviation over the seeds that succeeded,
success counts) and :func:`markdown_table` prints that in the layout of the
paper's tables.
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import json
import math
import os
import sys
import time
import traceback

import numpy as np

from vs_lib.eskf import TUNING_STEP_SCALED, TUNINGS, tuning
from vs_lib.sensors import NOISE_ON_STATE, NOISE_PLACEMENTS, MeasurementNoise

#: Weight settings a :class:`Method` may name: Table III's two (simulation scale) and
#: Table II(b) column R (small vehicle); None: the controller's default.
WEIGHT_SETTINGS = ("aggressive", "conservative", "real")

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


@dataclasses.dataclass(frozen=True)
class Method:
    """A controller with its settings, as one row of a results table.

    Attributes
    ----------
    label : str
        Row label, e.g. ``"ESKF-PRE-VMPC(0.001)"``.
    controller : str
        A name of :func:`vs_lib.controllers.names`.
    weights : str or None
        One of :data:`WEIGHT_SETTINGS` for the MPC controllers (``Phi``'s
        ``(phi_theta, phi_r)`` of Table III, or the whole ``Phi`` of Table II(b)
        column R); None: the controller's default. IBVS has no weights and must
        have None.
    sigma2 : float or None
        Variance of the measurement noise added for this method (the paper adds
        ``N(0, sigma^2 I)`` for the ESKF methods only); None: none.
    noise : str
        Where that noise goes (:data:`vs_lib.sensors.NOISE_PLACEMENTS`):
        ``"state"``, the paper's placement (measured velocity and Euler
        angles), or ``"state+chi"`` (on ``chi`` too, a robustness case).
    eskf_tuning : str or None
        The ESKF preset of the two VMPC methods (:data:`vs_lib.eskf.TUNINGS`);
        None: ``ESKFParams()`` (the as-printed numbers). Must be None for IBVS
        and IBVS-MPC, which run no filter.
    """

    label: str
    controller: str
    weights: str | None = None
    sigma2: float | None = None
    noise: str = NOISE_ON_STATE
    eskf_tuning: str | None = None

    def __post_init__(self):
        from vs_lib import controllers

        if self.controller not in controllers.names():
            raise ValueError(f"Method.controller must be one of {controllers.names()}, got {self.controller!r}")
        if self.weights is not None:
            if self.weights not in WEIGHT_SETTINGS:
                raise ValueError(f"Method.weights must be None or one of {WEIGHT_SETTINGS}, got {self.weights!r}")
            if self.controller not in ("ibvs-mpc", "eskf-vmpc", "eskf-pre-vmpc"):
                raise ValueError(f"Method.weights applies to the MPC controllers only; {self.controller!r} has none")
            if self.controller == "ibvs-mpc" and self.weights == "real":
                raise ValueError("Method.weights='real' (Table II(b) column R) is defined for the VMPC only")
        if self.sigma2 is not None and not (math.isfinite(self.sigma2) and self.sigma2 >= 0):
            raise ValueError(f"Method.sigma2 must be None or a variance >= 0, got {self.sigma2!r}")
        if self.noise not in NOISE_PLACEMENTS:
            raise ValueError(f"Method.noise must be one of {NOISE_PLACEMENTS}, got {self.noise!r}")
        if self.eskf_tuning is not None:
            if self.eskf_tuning not in TUNINGS:
                raise ValueError(f"Method.eskf_tuning must be None or one of {TUNINGS}, got {self.eskf_tuning!r}")
            if self.controller not in ("eskf-vmpc", "eskf-pre-vmpc"):
                raise ValueError(f"Method.eskf_tuning applies to the ESKF controllers only; "
                                 f"{self.controller!r} runs no filter")

    def eskf_params(self, scenario):
        """The :class:`~vs_lib.eskf.ESKFParams` of :attr:`eskf_tuning` for ``scenario``'s rates, or None.

        ESKF-PRE steps at the state rate, the frames-only ESKF once per frame
        (what ``"step-scaled"`` scales against the frame period).
        """
        if self.eskf_tuning is None:
            return None
        if self.eskf_tuning != TUNING_STEP_SCALED:      # the other presets do not depend on the rates
            return tuning(self.eskf_tuning, 1.0, 1.0)
        frame = 1.0 / scenario.camera_sensor.rate_hz
        step = 1.0 / scenario.state_sensor.rate_hz if self.controller == "eskf-pre-vmpc" else frame
        return tuning(self.eskf_tuning, step, frame)

    def make_controller(self, scenario=None):
        """A fresh controller with these settings.

        ``scenario`` gives the rates that the ``"step-scaled"`` tuning needs
        (the other tunings and settings do not use it).
        """
        from vs_lib import controllers

        if self.eskf_tuning == TUNING_STEP_SCALED and scenario is None:
            raise ValueError("Method.make_controller: eskf_tuning='step-scaled' needs the scenario (its rates)")
        eskf_params = self.eskf_params(scenario) if self.eskf_tuning is not None else None
        if self.weights is None and eskf_params is None:
            return controllers.make(self.controller)
        if self.controller == "ibvs-mpc":
            from vs_lib.ibvs_mpc import IBVSMPCController, IBVSMPCParams
            from vs_lib.vmpc import AGGRESSIVE, CONSERVATIVE

            phi = AGGRESSIVE if self.weights == "aggressive" else CONSERVATIVE
            return IBVSMPCController(IBVSMPCParams(phi=phi))
        from vs_lib.vmpc import VMPCController, VMPCParams

        if self.weights is None:
            params = VMPCParams()
        else:
            params = VMPCParams.paper_real() if self.weights == "real" else VMPCParams.with_weights(self.weights)
        return VMPCController(prediction=self.controller == "eskf-pre-vmpc", params=params, eskf_params=eskf_params)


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
    scenario : vs_lib.scenarios.Scenario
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


def with_noise(scenario, sigma2: float | None, placement: str = NOISE_ON_STATE):
    """``scenario`` with the added measurement noise ``N(0, sigma2 I)`` placed as ``placement`` says.

    ``placement`` is ``"state"`` (the paper's: the measured velocity and Euler
    angles) or ``"state+chi"`` (on ``chi`` too); see
    :class:`vs_lib.sensors.MeasurementNoise`. It replaces the scenario's
    ``added_noise``; the sensors' own settings stay. None leaves the scenario
    as it is.
    """
    if sigma2 is None:
        return scenario
    if not (isinstance(sigma2, (int, float)) and math.isfinite(sigma2) and sigma2 >= 0):
        raise ValueError(f"sigma2 must be None or a variance >= 0, got {sigma2!r}")
    return scenario.replace(added_noise=MeasurementNoise(float(sigma2), placement))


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
    from vs_lib import simulate

    try:
        res = simulate.run(sp.scenario, sp.method.make_controller(sp.scenario), seed=sp.seed)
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


def run_sweep(specs, jobs: int | None = None, client=None, progress: bool = True) -> list[RunOutput]:
    """Fly every spec and return their outputs in the order of ``specs``.

    Parameters
    ----------
    specs : sequence of RunSpec
    jobs : int or None
        Local worker processes (joblib ``n_jobs``; None: every core, 1: in this
        process, no pool). Ignored with ``client``.
    client : distributed.Client or None
        Run on this Dask cluster through joblib's ``"dask"`` backend.
    progress : bool
        Print a progress bar to stderr.

    Returns
    -------
    list of RunOutput
    """
    import joblib

    specs = list(specs)
    for i, sp in enumerate(specs):
        if not isinstance(sp, RunSpec):
            raise ValueError(f"specs[{i}] must be a RunSpec, got {type(sp).__name__}")
    if jobs is not None and not (isinstance(jobs, (int, np.integer)) and jobs >= 1):
        raise ValueError(f"jobs must be None or an integer >= 1, got {jobs!r}")
    bar = _Progress(len(specs)) if progress and specs else None
    out: list[RunOutput | None] = [None] * len(specs)

    def indexed(i, sp):
        return i, run_one(sp)

    # Longest runs first (longest-processing-time scheduling), one run per task: the sweep's wall
    # time is then close to the total work / workers instead of waiting on a late long run.
    order = sorted(range(len(specs)), key=lambda i: -expected_cost(specs[i]))
    if client is None and (jobs == 1 or len(specs) <= 1):
        results = (indexed(i, specs[i]) for i in order)
        ctx = None
    else:
        ctx = (joblib.parallel_config(backend="dask", client=client) if client is not None
               else joblib.parallel_config(backend="loky", n_jobs=jobs or -1))
    if ctx is None:
        for i, ro in results:
            out[i] = ro
            if bar:
                bar.update(not ro.record["success"])
    else:
        with ctx:
            par = joblib.Parallel(n_jobs=-1 if client is not None else (jobs or -1),
                                  return_as="generator_unordered", batch_size=1, pre_dispatch="all")
            for i, ro in par(joblib.delayed(indexed)(i, specs[i]) for i in order):
                out[i] = ro
                if bar:
                    bar.update(not ro.record["success"])
    return out


# ----------------------------------------------------------------------- records
def _json_value(v):
    """NaN and infinities as null, recursively through dicts, lists and tuples."""
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, dict):
        return {k: _json_value(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_json_value(x) for x in v]
    return v


@contextlib.contextmanager
def _atomic_write(path, newline=None):
    """An open temporary file beside ``path``, renamed over ``path`` once the block has written it."""
    tmp = f"{path}.tmp{os.getpid()}"
    with open(tmp, "w", newline=newline) as fh:
        yield fh
    os.replace(tmp, path)


def save_text(path, text: str) -> None:
    """Write ``text`` to ``path`` (temporary file, then rename: never half-written)."""
    with _atomic_write(path) as fh:
        fh.write(text)


def save_json(records, path, meta: dict | None = None) -> None:
    """Write ``{"meta": meta, "records": records}`` to ``path`` (NaN as null; temporary file, then rename)."""
    doc = {"meta": _json_value(meta or {}), "records": [{k: _json_value(v) for k, v in r.items()} for r in records]}
    with _atomic_write(path) as fh:
        json.dump(doc, fh, indent=1, allow_nan=False)


def load_json(path) -> tuple[list[dict], dict]:
    """The records and the meta of a file written by :func:`save_json` (null back to NaN)."""
    with open(path) as fh:
        doc = json.load(fh)
    num = {"rmse_theta", "rmse_r", "max_abs_theta_err", "max_abs_r", "time_off_pipe_s", "max_lateral_m",
           "inspected_length_m", "sim_time_s",
           "wall_time_s", "realtime_factor", "mpc_solve_ms_median", "mpc_solve_ms_p95"}
    recs = [{k: (math.nan if v is None and k in num else v) for k, v in r.items()} for r in doc["records"]]
    return recs, doc.get("meta", {})


def save_csv(records, path) -> None:
    """Write the records to ``path`` as CSV with the header :data:`RECORD_FIELDS` (temporary file, then rename)."""
    with _atomic_write(path, newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(RECORD_FIELDS), extrasaction="ignore")
        w.writeheader()
        for r in records:
            w.writerow({k: ("" if v is None else v) for k, v in r.items()})


def comparable(record: dict) -> dict:
    """The record without the fields that time the machine (:data:`TIMING_FIELDS`)."""
    return {k: v for k, v in record.items() if k not in TIMING_FIELDS}


# ------------------------------------------------------------------ aggregation
@dataclasses.dataclass(frozen=True)
class Summary:
    """One method in one case over its seeds.

    Attributes
    ----------
    n, n_success : int
        Runs and successful runs.
    theta_mean, theta_std, r_mean, r_std : float
        Mean and (population) standard deviation of the RMSEs over the
        successful runs (rad for theta - pi/2, normalized for r); NaN when
        none succeeded.
    failures : tuple of str
        The failure reasons of the failed runs.
    """

    n: int
    n_success: int
    theta_mean: float
    theta_std: float
    r_mean: float
    r_std: float
    failures: tuple

    @property
    def success_rate(self) -> float:
        """Share of the runs that completed the inspection, in [0, 1]."""
        return self.n_success / self.n if self.n else math.nan


def aggregate(records) -> dict[tuple[str, str], Summary]:
    """Summaries keyed by ``(case, method)``, in order of first appearance."""
    groups: dict[tuple[str, str], list[dict]] = {}
    for r in records:
        groups.setdefault((r["case"], r["method"]), []).append(r)
    out = {}
    for key, rs in groups.items():
        ok = [r for r in rs if r["success"]]
        th = np.array([r["rmse_theta"] for r in ok], float)
        rr = np.array([r["rmse_r"] for r in ok], float)
        stat = (lambda a, f: float(f(a)) if a.size else math.nan)  # noqa: E731
        out[key] = Summary(n=len(rs), n_success=len(ok), theta_mean=stat(th, np.mean), theta_std=stat(th, np.std),
                           r_mean=stat(rr, np.mean), r_std=stat(rr, np.std),
                           failures=tuple(str(r["failure_reason"]) for r in rs if not r["success"]))
    return out


def _cell(mean, std, scale):
    if not math.isfinite(mean):
        return "--"
    return f"{mean * scale:.2f} ± {std * scale:.2f}"


def markdown_table(records, cases=None, methods=None, scale: float = 100.0) -> str:
    """RMSE of theta and r per method (rows) and case (column pairs), in the paper's layout.

    Cells are ``mean ± std`` over the seeds that completed the inspection, times
    ``scale`` (the paper's tables are in units of 1e-2); ``--`` where no run
    completed; a success column per case gives ``completed/runs``.

    Parameters
    ----------
    records : list of dict
    cases, methods : list of str, optional
        Column and row order (default: order of first appearance); a
        (case, method) pair without runs shows as blank.
    scale : float
        Multiplier of the RMSEs (> 0).
    """
    if not scale > 0:
        raise ValueError(f"scale must be > 0, got {scale}")
    agg = aggregate(records)
    cases = list(cases) if cases is not None else list(dict.fromkeys(c for c, _ in agg))
    methods = list(methods) if methods is not None else list(dict.fromkeys(m for _, m in agg))
    unit = f" (×{1 / scale:g})" if scale != 1 else ""
    head = "| Method | " + " | ".join(f"{c}: θ{unit} | {c}: r{unit} | {c}: done" for c in cases) + " |"
    rule = "|---|" + "---|---|:-:|" * len(cases)
    lines = [head, rule]
    for m in methods:
        cells = []
        for c in cases:
            s = agg.get((c, m))
            if s is None:
                cells += ["", "", ""]
            else:
                cells += [_cell(s.theta_mean, s.theta_std, scale), _cell(s.r_mean, s.r_std, scale),
                          f"{s.n_success}/{s.n}"]
        lines.append(f"| {m} | " + " | ".join(cells) + " |")
    return "\n".join(lines)
