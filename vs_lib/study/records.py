"""Study records: atomic writing, JSON/CSV, the crash-safe JSON-lines run log, aggregation and the markdown table.

The run log (``records.jsonl`` of ``reproduce``) is one JSON object per line:
first a header ``{"vs_lib_study_log": 1, "fingerprint": ..., ...}`` (the
:func:`fingerprint` of the study's configuration), then one line per
finished run, ``{"key": {"case", "method", "seed", "spec"}, "record": {...}}``
with, for a run the figures draw, its solve times (``"solve_ms"``) and time
series (``"trace"``). ``"spec"`` is the :func:`fingerprint` of the run's
spec (case, method, seed and scenario), so a line is matched only to the run
it came from. :func:`write_log` starts a log, :func:`append_line` flushes
and fsyncs each line; :func:`read_log` skips a line that does not parse
(the half-written last line of a killed process).
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import hashlib
import json
import math
import os
import re

import numpy as np

from vs_lib.study.sweeps import RECORD_FIELDS, TIMING_FIELDS, RunOutput, Trace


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
def atomic_write(path, newline=None, binary: bool = False):
    """An open temporary file beside ``path``, renamed over ``path`` once the block has written it.

    If the block raises, the temporary file is removed and ``path`` keeps
    its old content (or stays absent).

    Parameters
    ----------
    path : str or path
    newline : str or None
        As :func:`open` (text mode only).
    binary : bool
        Open the temporary file in binary mode (``"wb"``).
    """
    tmp = f"{path}.tmp{os.getpid()}"
    try:
        with open(tmp, "wb") if binary else open(tmp, "w", newline=newline) as fh:
            yield fh
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.remove(tmp)
        raise


def save_text(path, text: str) -> None:
    """Write ``text`` to ``path`` (temporary file, then rename: never half-written)."""
    with atomic_write(path) as fh:
        fh.write(text)


def save_json(records, path, meta: dict | None = None) -> None:
    """Write ``{"meta": meta, "records": records}`` to ``path`` (NaN as null; temporary file, then rename)."""
    doc = {"meta": _json_value(meta or {}), "records": [{k: _json_value(v) for k, v in r.items()} for r in records]}
    with atomic_write(path) as fh:
        json.dump(doc, fh, indent=1, allow_nan=False)


#: Record fields that are floats: null in a file reads back as NaN.
FLOAT_FIELDS = ("rmse_theta", "rmse_r", "max_abs_theta_err", "max_abs_r", "time_off_pipe_s", "max_lateral_m",
                "inspected_length_m", "sim_time_s", "wall_time_s", "realtime_factor", "mpc_solve_ms_median",
                "mpc_solve_ms_p95")


def _record_from_json(r: dict) -> dict:
    return {k: (math.nan if v is None and k in FLOAT_FIELDS else v) for k, v in r.items()}


def load_json(path) -> tuple[list[dict], dict]:
    """The records and the meta of a file written by :func:`save_json` (null back to NaN)."""
    with open(path) as fh:
        doc = json.load(fh)
    return [_record_from_json(r) for r in doc["records"]], doc.get("meta", {})


def save_csv(records, path) -> None:
    """Write the records to ``path`` as CSV with the header :data:`RECORD_FIELDS` (temporary file, then rename)."""
    with atomic_write(path, newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(RECORD_FIELDS), extrasaction="ignore")
        w.writeheader()
        for r in records:
            w.writerow({k: ("" if v is None else v) for k, v in r.items()})


def comparable(record: dict) -> dict:
    """The record without the fields that time the machine (:data:`TIMING_FIELDS`)."""
    return {k: v for k, v in record.items() if k not in TIMING_FIELDS}


# -------------------------------------------------------------------- run log
#: Version of the run log's format (the header's ``"vs_lib_study_log"``).
LOG_FORMAT = 1


def _canonical(obj):
    """A JSON-able, deterministic form of ``obj``: dataclasses by their shown fields, arrays as lists."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {"__type__": type(obj).__name__,
                **{f.name: _canonical(getattr(obj, f.name)) for f in dataclasses.fields(obj) if f.repr}}
    if isinstance(obj, np.ndarray):
        return _canonical(obj.tolist())
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, dict):
        return {str(k): _canonical(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_canonical(v) for v in obj]
    if obj is None or isinstance(obj, (bool, int, float, str)):
        return obj
    return re.sub(r" at 0x[0-9a-fA-F]+", "", repr(obj))       # no memory address: the same in every process


def fingerprint(obj) -> str:
    """16 hex digits of the SHA-256 of ``obj`` in a canonical JSON form (dataclasses by their fields)."""
    text = json.dumps(_canonical(obj), sort_keys=True, allow_nan=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def spec_key(sp) -> dict:
    """The key of a run in the run log: case, method label, seed and the :func:`fingerprint` of the spec."""
    return {"case": sp.case, "method": sp.method.label, "seed": int(sp.seed),
            "spec": fingerprint([sp.case, sp.method, int(sp.seed), sp.scenario])}


def _key_tuple(key: dict) -> tuple:
    return key["case"], key["method"], key["seed"], key["spec"]


def log_line(sp, output: RunOutput, figure_data: bool = False) -> dict:
    """The run-log entry of a finished run; with ``figure_data`` its solve times and trace too."""
    entry = {"key": spec_key(sp), "record": output.record}
    if figure_data:
        # float32 solve times by their shortest decimal: they read back bit for bit
        entry["solve_ms"] = [float(x) for x in np.asarray(output.solve_ms, np.float32).astype(str)]
        tr = output.trace
        if tr is not None:
            entry["trace"] = {"t": tr.t.tolist(), "chi": tr.chi.tolist(), "p": tr.p.tolist(),
                              "failure_t": tr.failure_t}
    return entry


def output_from_line(entry: dict) -> RunOutput:
    """The :class:`~vs_lib.study.sweeps.RunOutput` of a run-log entry (null back to NaN)."""
    ms = np.array(entry.get("solve_ms", []), dtype=np.float32)
    trace = None
    tr = entry.get("trace")
    if tr is not None:
        trace = Trace(t=np.array(tr["t"], float), chi=np.array(tr["chi"], float).reshape(-1, 2),
                      p=np.array(tr["p"], float).reshape(-1, 3), solve_ms=ms, failure_t=tr["failure_t"])
    return RunOutput(record=_record_from_json(entry["record"]), solve_ms=ms, trace=trace)


def _line(obj) -> str:
    return json.dumps(_json_value(obj), allow_nan=False, separators=(",", ":")) + "\n"


def append_line(fh, obj) -> None:
    """Append ``obj`` as one JSON line to the open file ``fh`` (NaN as null), flushed and fsynced."""
    fh.write(_line(obj))
    fh.flush()
    os.fsync(fh.fileno())


def write_log(path, header: dict, entries=()) -> None:
    """Write a run log afresh: ``header``, then ``entries`` one a line (temporary file, then rename)."""
    with atomic_write(path) as fh:
        for obj in (header, *entries):
            fh.write(_line(obj))
        fh.flush()
        os.fsync(fh.fileno())


def log_header(fp: str, **extra) -> dict:
    """The header line of a run log: its format, the configuration's fingerprint ``fp`` and ``extra``."""
    return {"vs_lib_study_log": LOG_FORMAT, "fingerprint": fp, **extra}


def read_log(path) -> tuple[dict | None, dict, int]:
    """Read a run log written with :func:`log_header` and :func:`append_line`.

    Lines that do not parse as a JSON object with a ``"key"`` and a
    ``"record"`` (the half-written last line of a killed process) are
    skipped and counted; of two lines with the same key the later wins.

    Returns
    -------
    header : dict or None
        The first line, or None when the file is empty or its first line is
        not a header (then every line counts as skipped).
    entries : dict
        Entries keyed by ``(case, method, seed, spec)``, in the order of the file.
    skipped : int
        Lines skipped.
    """
    with open(path, encoding="utf-8", errors="replace") as fh:
        lines = [ln for ln in fh.read().split("\n") if ln.strip()]
    objs = []
    for ln in lines:
        try:
            objs.append(json.loads(ln))
        except ValueError:
            objs.append(None)
    if not objs or not (isinstance(objs[0], dict) and "vs_lib_study_log" in objs[0]):
        return None, {}, len(objs)
    entries, skipped = {}, 0
    for obj in objs[1:]:
        try:
            key = _key_tuple(obj["key"])
            if not isinstance(obj["record"], dict):
                raise TypeError("the record is not an object")
            entries.pop(key, None)
            entries[key] = obj
        except (TypeError, KeyError):
            skipped += 1
    return objs[0], entries, skipped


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
