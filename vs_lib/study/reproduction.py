"""``reproduce``: run the study, write its records, figures and ``results.md``."""

from __future__ import annotations

import dataclasses
import os
import platform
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
from vs_lib.study.records import markdown_table, save_csv, save_json, save_text
from vs_lib.study.sweeps import run_sweep
from vs_lib.study.verdicts import (
    claims,
    claims_markdown,
    noise_sensitivity,
    noise_sensitivity_markdown,
    pre_to_vmpc_markdown,
    pre_to_vmpc_ratios,
)


# ------------------------------------------------------------------ reproduce
@dataclasses.dataclass
class StudyResult:
    """What :func:`reproduce` produced: records, claims, outputs, the files written and the wall time (s)."""

    config: StudyConfig
    records: list
    claims: list
    outputs: list
    files: list
    wall_time_s: float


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


def results_markdown(config: StudyConfig, records, cl, specs, figures: list[str], wall_time_s: float) -> str:
    """The text of ``results.md``."""
    fail = [r for r in records if not r["success"]]
    paper_specs = [sp for sp in specs if is_paper_row(sp.method, config)]
    paper_labels = set(sp.method.label for sp in paper_specs)
    sim_rows = list(dict.fromkeys(sp.method.label for sp in paper_specs if sp.case in SIM_CASES))
    real_rows = list(dict.fromkeys(sp.method.label for sp in paper_specs if sp.case in REAL_CASES))
    parts = [
        "# ESKF-PRE-VMPC comparative study: our numbers",
        "",
        f"Run: {config.describe()}",
        f"Wall time {wall_time_s:.0f} s on {os.cpu_count()} cores ({platform.processor() or platform.machine()}).",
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
    parts += [f"![{f}]({f})" for f in figures]
    return "\n".join(parts) + "\n"


def reproduce(out_dir="results", config: StudyConfig | None = None, jobs: int | None = None, client=None,
              progress: bool = True, figures: bool = True) -> StudyResult:
    """Run the study and write ``results.json``, ``results.csv``, ``results.md`` and ``figures/*.png``.

    Parameters
    ----------
    out_dir : str or path
        Output directory (created).
    config : StudyConfig, optional
    jobs : int or None
        Local worker processes (None: every core).
    client : distributed.Client, optional
        Run on a Dask cluster instead.
    progress : bool
        Progress bar on stderr.
    figures : bool
        Draw the figures.
    """
    config = config or StudyConfig()
    os.makedirs(out_dir, exist_ok=True)
    t0 = time.perf_counter()
    specs = paper_study(config)
    outputs = run_sweep(specs, jobs=jobs, client=client, progress=progress)
    records = [o.record for o in outputs]
    cl = claims(records, config.tuning)
    figs = []
    if figures:
        keep = [i for i, sp in enumerate(specs) if is_paper_row(sp.method, config) and sp.method.sigma2 != 0.0]
        figs = save_study_figures(out_dir, [specs[i] for i in keep], [outputs[i] for i in keep])
    wall = time.perf_counter() - t0
    meta = {"config": dataclasses.asdict(config), "description": config.describe(), "wall_time_s": wall,
            "cpu_count": os.cpu_count(), "n_runs": len(records),
            "claims": [{"key": c.key, "verdict": c.verdict, "statement": c.statement,
                        "conditions": [dataclasses.asdict(x) for x in c.conditions]} for c in cl],
            "noise_sensitivity": [dataclasses.asdict(x) for x in noise_sensitivity(records, config.tuning)],
            "pre_to_vmpc": [dataclasses.asdict(x) for x in pre_to_vmpc_ratios(records)]}
    files = [os.path.join(out_dir, f) for f in ("results.json", "results.csv", "results.md")]
    save_json(records, files[0], meta)
    save_csv(records, files[1])
    save_text(files[2], results_markdown(config, records, cl, specs, figs, wall))
    files += [os.path.join(out_dir, f) for f in figs]
    return StudyResult(config=config, records=records, claims=cl, outputs=outputs, files=files, wall_time_s=wall)
