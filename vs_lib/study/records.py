"""Study records: atomic writing, JSON/CSV, aggregation over seeds and the markdown table."""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import json
import math
import os

import numpy as np

from vs_lib.study.sweeps import RECORD_FIELDS, TIMING_FIELDS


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
