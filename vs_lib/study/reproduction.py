"""``reproduce``: run the study, write its records, figures and ``results.md``, crash-safe.

Every finished run is appended to ``records.jsonl`` in the output directory
as it arrives (one fsynced line, :mod:`vs_lib.study.records`), after a header
line with the :func:`~vs_lib.study.records.fingerprint` of the
:class:`~vs_lib.study.paper.StudyConfig`. ``resume=True`` (``reproduce
--resume``) reads it back, flies only the runs it does not hold and writes
the same ``results.json`` / ``.csv`` / ``.md`` as an uninterrupted run; a
log of another configuration is refused. The lines of the runs the figures
draw carry their solve times and time series, so the figures of a resumed
study are drawn from the recorded runs, nothing is flown again.

Every file is written to a temporary name and renamed into place. The
records (``results.json``, ``results.csv``) are written before the figures
are drawn; a figure error is a warning and an entry of
:attr:`StudyResult.figure_errors` and of ``results.md``, which is written
last. An output directory holding an earlier run's files is refused unless
``resume`` or ``force`` (which removes those files, and only those) is given.
"""

from __future__ import annotations

import dataclasses
import fnmatch
import os
import platform
import re
import sys
import time

from vs_lib.estimation.eskf import TUNING_AUTHORS
from vs_lib.study.figures import save_study_figures
from vs_lib.study.paper import (
    CHI_NOISE_TAG,
    REAL_CASES,
    SIM_CASES,
    StudyConfig,
    is_paper_row,
    paper_study,
)
from vs_lib.study.records import (
    LOG_FORMAT,
    append_line,
    fingerprint,
    log_header,
    log_line,
    markdown_table,
    output_from_line,
    read_log,
    save_csv,
    save_json,
    save_text,
    spec_key,
    write_log,
)
from vs_lib.study.sweeps import RunSpec, effective_jobs, run_sweep
from vs_lib.study.verdicts import (
    claims,
    claims_markdown,
    noise_sensitivity,
    noise_sensitivity_markdown,
    pre_to_vmpc_markdown,
    pre_to_vmpc_ratios,
)

#: The run log: one JSON line per finished run (:mod:`vs_lib.study.records`).
RECORD_LOG = "records.jsonl"


#: The files :func:`reproduce` writes at the top of its output directory.
OUTPUT_FILES = ("results.json", "results.csv", "results.md", RECORD_LOG)


#: The figures directory and the names :func:`vs_lib.study.figures.save_study_figures` writes in it.
FIGURE_DIR, FIGURE_PATTERNS = "figures", ("rmse_*.png", "features_*.png", "paths_*.png", "solve_times.png")


# ------------------------------------------------------------------ reproduce
@dataclasses.dataclass
class StudyResult:
    """What :func:`reproduce` produced.

    Attributes
    ----------
    config : StudyConfig
    records, claims, outputs : list
        One record and one :class:`~vs_lib.study.sweeps.RunOutput` per run, in
        the order of the specs, and the computed claims.
    files : list of str
        The files written.
    wall_time_s : float
        Wall time of this call, s.
    figure_errors : list of str
        Why drawing the figures failed (empty when they were drawn or not asked for).
    resumed : int
        Runs read from ``records.jsonl`` instead of flown (``resume=True``).
    """

    config: StudyConfig
    records: list
    claims: list
    outputs: list
    files: list
    wall_time_s: float
    figure_errors: list = dataclasses.field(default_factory=list)
    resumed: int = 0


class StudyInterrupted(KeyboardInterrupt):
    """A KeyboardInterrupt during :func:`reproduce`: ``done`` of ``total`` runs are in the run log ``path``."""

    def __init__(self, done: int, total: int, path: str):
        super().__init__(f"interrupted after {done} of {total} runs; rerun with --resume to continue")
        self.done, self.total, self.path = done, total, path


class ResumeError(ValueError):
    """The run log cannot be resumed: another configuration's, or not a run log."""


def _is_ours(name: str, patterns) -> bool:
    """``name`` is one of ``patterns`` or a temporary file of one (``NAME.tmpPID``)."""
    base = re.sub(r"\.tmp\d+$", "", name)
    return any(fnmatch.fnmatchcase(base, pat) for pat in patterns)


def _earlier_output(out: str) -> list[str]:
    found = [n for n in OUTPUT_FILES if os.path.exists(os.path.join(out, n))]
    fig = os.path.join(out, FIGURE_DIR)
    if os.path.isdir(fig) and any(_is_ours(n, FIGURE_PATTERNS) for n in os.listdir(fig)):
        found.append(FIGURE_DIR + "/")
    return found


def check_out_dir(out_dir, resume: bool = False, force: bool = False, cli: bool = False) -> None:
    """Check an output directory before any work; nothing is created or changed.

    Parameters
    ----------
    out_dir : str or path
        An existing writable directory, or a path whose nearest existing
        parent is a writable directory.
    resume, force : bool
        Without either, a directory that holds an earlier run's output
        (:data:`OUTPUT_FILES`, or figures of :data:`FIGURE_PATTERNS`) is refused.
    cli : bool
        Name the command-line options (``--out``, ``--resume``, ``--force``) in the messages.

    Raises
    ------
    ValueError
        ``out_dir`` is a file, or cannot be made or written.
    FileExistsError
        It holds an earlier run's output and neither ``resume`` nor ``force`` is given.
    """
    name, res, frc = ("--out", "--resume", "--force") if cli else ("out_dir", "resume=True", "force=True")
    out = os.fspath(out_dir)
    if not out:
        raise ValueError(f"{name} must be a directory path, got {out!r}")
    what = f"{name} must be a writable directory or a path where one can be made, got {out!r}"
    if os.path.exists(out) and not os.path.isdir(out):
        raise ValueError(f"{what}: it is an existing file")
    parent = os.path.abspath(out)
    while not os.path.exists(parent):
        parent = os.path.dirname(parent)
    if not os.path.isdir(parent):
        raise ValueError(f"{what}: {parent!r} is a file")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise ValueError(f"{what}: {parent!r} is not writable")
    if os.path.isdir(out) and not (resume or force):
        found = _earlier_output(out)
        if found:
            raise FileExistsError(f"{name} {out!r} holds an earlier run's output ({', '.join(found)}); "
                                  f"give {res} to continue it or {frc} to replace it")


def clear_outputs(out_dir) -> list[str]:
    """Remove an earlier run's files from ``out_dir`` (only :data:`OUTPUT_FILES` and the figures); return them.

    Their temporary files (``NAME.tmpPID``, left by a killed process) go too;
    ``figures/`` is removed only when nothing else is left in it.
    """
    out = os.fspath(out_dir)
    removed = []
    for d, patterns in ((out, OUTPUT_FILES), (os.path.join(out, FIGURE_DIR), FIGURE_PATTERNS)):
        if not os.path.isdir(d):
            continue
        for n in sorted(os.listdir(d)):
            path = os.path.join(d, n)
            if _is_ours(n, patterns) and os.path.isfile(path):
                os.remove(path)
                removed.append(path)
    fig = os.path.join(out, FIGURE_DIR)
    if os.path.isdir(fig) and not os.listdir(fig):
        os.rmdir(fig)
    return removed


def _weights_table(specs) -> str:
    used = {}
    for sp in specs:
        used.setdefault(sp.method.label, {})[sp.case] = sp.method.weights or "--"
    cases = list(dict.fromkeys(sp.case for sp in specs))
    lines = ["| Method | " + " | ".join(cases) + " |", "|---|" + "---|" * len(cases)]
    for m, d in used.items():
        lines.append(f"| {m} | " + " | ".join(d.get(c, "") for c in cases) + " |")
    return "\n".join(lines)


COMPLETION_TEXT = ("A run *completes* when it reaches the end of the inspected interval without a crash, without "
                   "losing the full view of the pipe for more than 1 s, and with the vehicle above the pipe, "
                   "|lateral| <= D/2, for all but at most 1 s in total; otherwise it fails with a named reason "
                   "('off the pipe' for the last). 'Completes' in a claim: every seed completed; 'fails': at "
                   "least half failed.")


def results_markdown(config: StudyConfig, records, cl, specs, figures: list[str], wall_time_s: float,
                     figure_errors=(), resumed: int = 0) -> str:
    """The text of ``results.md`` (``figure_errors``: why figures are missing; ``resumed``: runs read from the log)."""
    fail = [r for r in records if not r["success"]]
    paper_specs = [sp for sp in specs if is_paper_row(sp.method, config)]
    paper_labels = set(sp.method.label for sp in paper_specs)
    sim_rows = list(dict.fromkeys(sp.method.label for sp in paper_specs if sp.case in SIM_CASES))
    real_rows = list(dict.fromkeys(sp.method.label for sp in paper_specs if sp.case in REAL_CASES))
    parts = [
        "# ESKF-PRE-VMPC comparative study: our numbers",
        "",
        f"Run: {config.describe()}",
        f"Wall time {wall_time_s:.0f} s on {os.cpu_count()} cores ({platform.processor() or platform.machine()})"
        + (f", resumed: {resumed} of the {len(records)} runs were read from {RECORD_LOG}." if resumed else "."),
        "",
        "RMSE of theta - pi/2 (rad) and of r (normalized) against the ground-truth features, in units of 1e-2, "
        "as mean ± standard deviation over the seeds that completed the inspection; `--` where no seed "
        "completed; `done` counts completed seeds. Every ESKF row names its filter tuning in brackets.",
        "",
        "**The paper's experiment.** The added noise N(0, σ² I) goes where the paper puts it: on the state "
        "measurement (the three velocities and the three Euler angles), none on the image features, which carry "
        "only the camera's own detection error (none in the simulation, the analog link's on the small vehicle). "
        f"The ESKF runs the '{config.tuning}' tuning"
        + (" (the numbers of the authors' public code: q = 1e-8 on every "
           "disturbance channel, so alpha = 3.7e-4, the (1 + 1/alpha) factor on Q1, R1 = 0.1 I, S_k = 0.001 I, "
           "R0 = 0.01 I). We take it as the headline because that code is the closest record of the filter the "
           "paper's numbers came from (chosen before any result was seen); "
           "Eq. (15) as printed gives no q at all, and ours is our choice." if config.tuning == TUNING_AUTHORS
           else ".")
        + " The authors' committed code injects σ = 0.01 (σ² = 1e-4), not the paper's 0.001 and 0.01; we fly "
          "the paper's values.",
        "",
        f"**Completion.** {COMPLETION_TEXT}",
        "",
        "## Simulation scale (Table II column S; the paper's Fig. 6)",
        "",
        markdown_table(records, cases=SIM_CASES, methods=sim_rows),
        "",
        "## Small vehicle (Table II column R; the paper's Table IV)",
        "",
        markdown_table(records, cases=REAL_CASES, methods=real_rows),
        "",
        "## The paper's claims, checked",
        "",
        "A verdict is computed from the conditions below it: reproduced when all hold, not reproduced when "
        "none does, partially otherwise. Every condition reads the rows of the paper's experiment above.",
        "",
        claims_markdown(cl),
        "## Claim (c) in numbers: how much of the error is noise",
        "",
        "If the error is a noise-free floor F (the σ² = 0 row) plus a part driven by the added noise whose "
        "mean square grows with σ², then RMSE² = F² (1 + x² σ²/0.001), where x is the noise-driven RMS over "
        "the floor at σ² = 0.001. x at σ² = 0.01 is then √10 x at 0.001. The paper's percentages imply x: "
        "+1.4 % for ten times the variance needs x ≈ 0.06 (the noise adds 0.3 % of the floor's mean square), "
        "+87.6 % needs x ≈ 0.62 (x² ≈ 0.39). A negative x means the noisy rows had the lower mean error.",
        "",
    ]
    sens = noise_sensitivity(records, config.tuning)
    parts += [noise_sensitivity_markdown(sens) if sens else "No ESKF rows at both noise levels in this run.", ""]
    ratios = pre_to_vmpc_ratios(records)
    if ratios:
        parts += ["## ESKF-PRE-VMPC against ESKF-VMPC", "",
                  "Ratio of the mean RMSEs (below 1: ESKF-PRE-VMPC has the lower error), per case, tuning, "
                  "placement of the noise and σ².", "", pre_to_vmpc_markdown(ratios), ""]
    extra_sim = list(dict.fromkeys(sp.method.label for sp in specs
                                   if sp.case in SIM_CASES and sp.method.label not in paper_labels))
    extra_real = list(dict.fromkeys(sp.method.label for sp in specs
                                    if sp.case in REAL_CASES and sp.method.label not in paper_labels))
    if extra_sim or extra_real:
        parts += ["## Beyond the paper's experiment (extended)", "",
                  f"Robustness rows ('{CHI_NOISE_TAG}': the same σ² also on every delivered χ) and the other "
                  "ESKF tunings: 'as-printed' (Eq. 15 as printed, Table II, our q = (1e-6, 1e-6, 1e-4, 1e-4, "
                  "1e-4)) and 'step-scaled' (the same, with S_k and q per unit time and R1 on χ raised to match, "
                  "ESKFParams.step_scaled; ESKF-VMPC's frames-only filter steps once per frame, where this is "
                  "the as-printed tuning, so it is not flown twice). The paper's rows are repeated for reference.",
                  ""]
        if extra_sim:
            parts += [markdown_table(records, cases=SIM_CASES,
                                        methods=[m for m in sim_rows if "[" in m] + extra_sim), ""]
        if extra_real:
            parts += [markdown_table(records, cases=REAL_CASES, methods=real_rows + extra_real), ""]
    parts += ["## Failed runs", ""]
    if fail:
        parts += ["| case | method | seed | reason | time (s) | off the pipe (s) | max lateral (m) |",
                  "|---|---|---|---|---|---|---|"]
        parts += [f"| {r['case']} | {r['method']} | {r['seed']} | {r['failure_reason']} | {r['sim_time_s']:.1f} | "
                  f"{r['time_off_pipe_s']:.2f} | {r['max_lateral_m']:.2f} |" for r in fail]
    else:
        parts.append("None.")
    parts += ["", "## Weights per method and case", "", _weights_table(specs), "", "## Figures", "",
              "The figures show the paper's noisy rows (seed 0 for the time series).", ""]
    if figure_errors:
        parts += ["**Figure errors.** " + "; ".join(figure_errors)
                  + ". The records and tables above are complete; the figures below are those that were drawn.", ""]
    parts += [f"![{f}]({f})" for f in figures] or ["No figures."]
    return "\n".join(parts) + "\n"


def _note(text: str) -> None:
    print(f"vs_lib reproduce: {text}", file=sys.stderr, flush=True)


def _load_log(path: str, fp: str, specs, needs_figure_data) -> tuple[list, dict]:
    """The outputs recorded in the run log ``path`` for ``specs`` (None where not), and its entries."""
    header, entries, skipped = read_log(path)
    if header is None:
        if skipped > 1:
            raise ResumeError(f"resume needs {path!r} to start with a run-log header line, got {skipped} lines "
                              "without one; give force=True (--force) to start over")
        return [None] * len(specs), {"header": None, "entries": {}, "unmatched": 0}
    if header.get("vs_lib_study_log") != LOG_FORMAT or header.get("fingerprint") != fp:
        raise ResumeError(f"resume needs {path!r} of the same StudyConfig (fingerprint {fp}, run-log format "
                          f"{LOG_FORMAT}), got fingerprint {header.get('fingerprint')!r} (format "
                          f"{header.get('vs_lib_study_log')!r}); give force=True (--force) to start over")
    outputs, used = [], set()
    for i, sp in enumerate(specs):
        k = spec_key(sp)
        key = (k["case"], k["method"], k["seed"], k["spec"])
        e = entries.get(key)
        used.add(key)
        if e is not None and needs_figure_data(i) and ("solve_ms" not in e or (sp.keep_trace and "trace" not in e)):
            e = None                               # recorded without what the figures draw: fly it again
        outputs.append(None if e is None else output_from_line(e))
    return outputs, {"header": header, "entries": entries, "unmatched": len(set(entries) - used)}


def reproduce(out_dir="results", config: StudyConfig | None = None, jobs: int | None = None, client=None,
              progress: bool = True, figures=True, resume: bool = False, force: bool = False,
              specs_filter=None) -> StudyResult:
    """Run the study; write ``records.jsonl``, ``results.json``, ``.csv``, ``.md`` and ``figures/*.png``.

    Parameters
    ----------
    out_dir : str or path
        Output directory (created). One that holds an earlier run's output is
        refused unless ``resume`` or ``force`` (see :func:`check_out_dir`).
    config : StudyConfig, optional
    jobs : int or None
        Local worker processes (None: every core), capped to the runs to fly
        and the cores (a note on stderr when a given ``jobs`` is capped).
    client : distributed.Client, optional
        Run on a Dask cluster instead.
    progress : bool
        Progress bar and notes on stderr.
    figures : bool or callable
        Draw the figures: True for :func:`vs_lib.study.figures.save_study_figures`, or a
        function with its signature ``(out_dir, specs, outputs) -> list of paths``.
    resume : bool
        Continue the study recorded in ``out_dir/records.jsonl``: its runs are
        read, not flown (a half-written last line is ignored). Raises
        :class:`ResumeError` if the log is of another configuration.
    force : bool
        Remove an earlier run's files from ``out_dir`` first (:func:`clear_outputs`).
    specs_filter : callable, optional
        ``specs_filter(specs) -> specs``: fly these instead of every run of
        :func:`vs_lib.study.paper.paper_study` (a part of the study, or shortened
        runs in tests). Runs are matched to the log by their whole spec, so a
        resumed study flies again any run whose spec changed.

    Raises
    ------
    StudyInterrupted
        On a KeyboardInterrupt: the finished runs are in ``records.jsonl``, ``resume=True`` continues.
    """
    config = config or StudyConfig()
    if resume and force:
        raise ValueError("resume and force exclude each other: give at most one, got both True")
    if not (isinstance(figures, bool) or callable(figures)):
        raise TypeError(f"figures must be a bool or a callable (out_dir, specs, outputs), got {figures!r}")
    effective_jobs(jobs, 0)                        # a bad jobs is refused before anything is written
    out_dir = os.fspath(out_dir)
    check_out_dir(out_dir, resume=resume, force=force)
    t0 = time.perf_counter()
    specs = paper_study(config)
    if specs_filter is not None:
        specs = list(specs_filter(specs))
        for i, sp in enumerate(specs):
            if not isinstance(sp, RunSpec):
                raise TypeError(f"specs_filter must return RunSpecs, got {type(sp).__name__} at index {i}")
    keep = [i for i, sp in enumerate(specs) if is_paper_row(sp.method, config) and sp.method.sigma2 != 0.0]
    keep_set = set(keep)
    if force:
        clear_outputs(out_dir)
    os.makedirs(out_dir, exist_ok=True)
    log_path = os.path.join(out_dir, RECORD_LOG)
    fp = fingerprint(config)
    header = log_header(fp, config=dataclasses.asdict(config), description=config.describe())
    outputs, log = [None] * len(specs), {"header": None, "entries": {}, "unmatched": 0}
    if resume and os.path.exists(log_path):
        outputs, log = _load_log(log_path, fp, specs, keep_set.__contains__)
    resumed = sum(o is not None for o in outputs)
    # the header and every good line of the old log (a half-written last line goes)
    write_log(log_path, log["header"] or header, log["entries"].values())
    todo = [i for i, o in enumerate(outputs) if o is None]
    if resume and progress:
        other = log["unmatched"]
        _note(f"resuming: {resumed} of {len(specs)} runs read from {log_path}, {len(todo)} to fly"
              + (f"; {other} recorded run(s) of another spec (a changed scenario or filter) kept, not used"
                 if other else ""))
    n_jobs = effective_jobs(jobs, len(todo))
    if client is None and jobs is not None and todo and n_jobs < jobs:
        _note(f"--jobs {jobs} capped to {n_jobs} ({os.cpu_count()} cores, {len(todo)} runs)")
    done = resumed
    try:
        if todo:
            with open(log_path, "a", encoding="utf-8") as log_fh:
                def on_result(j, out):
                    nonlocal done
                    i = todo[j]
                    outputs[i] = out
                    append_line(log_fh, log_line(specs[i], out, figure_data=i in keep_set))
                    done += 1

                run_sweep([specs[i] for i in todo], jobs=n_jobs, client=client, progress=progress,
                          on_result=on_result)
        records = [o.record for o in outputs]
        cl = claims(records, config.tuning)
        meta = {"config": dataclasses.asdict(config), "description": config.describe(), "fingerprint": fp,
                "wall_time_s": time.perf_counter() - t0, "cpu_count": os.cpu_count(), "n_runs": len(records),
                "resumed_runs": resumed,
                "claims": [{"key": c.key, "verdict": c.verdict, "statement": c.statement,
                            "conditions": [dataclasses.asdict(x) for x in c.conditions]} for c in cl],
                "noise_sensitivity": [dataclasses.asdict(x) for x in noise_sensitivity(records, config.tuning)],
                "pre_to_vmpc": [dataclasses.asdict(x) for x in pre_to_vmpc_ratios(records)]}
        files = [os.path.join(out_dir, f) for f in OUTPUT_FILES]
        save_json(records, files[0], meta)         # the records first: a figure error cannot lose them
        save_csv(records, files[1])
        figs, figure_errors = [], []
        if figures:
            draw = save_study_figures if figures is True else figures
            try:
                figs = list(draw(out_dir, [specs[i] for i in keep], [outputs[i] for i in keep]))
            except Exception as exc:  # noqa: BLE001 - a figure is never worth the records: reported, not raised
                msg = " ".join(str(exc).split())       # one line, whatever the exception says
                figure_errors.append(f"drawing the figures failed: {type(exc).__name__}: {msg}")
                _note(f"warning: {figure_errors[-1]}; the records are written ({files[0]})")
        wall = time.perf_counter() - t0
        save_text(files[2], results_markdown(config, records, cl, specs, figs, wall, figure_errors, resumed))
    except KeyboardInterrupt:
        raise StudyInterrupted(done, len(specs), log_path) from None
    files += [os.path.join(out_dir, f) for f in figs]
    return StudyResult(config=config, records=records, claims=cl, outputs=outputs, files=files, wall_time_s=wall,
                       figure_errors=figure_errors, resumed=resumed)
