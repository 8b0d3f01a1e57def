"""The comparative study of the paper: method specifications, sweeps, records, the paper's cases, claims and verdicts, figures and ``reproduce``.
"""

from __future__ import annotations

from vs_lib.study.figures import (
    method_color,
    plot_feature_series,
    plot_mission_events,
    plot_paths,
    plot_rmse_bars,
    plot_solve_time_hist,
    plot_wind_along_track,
    save_study_figures,
)
from vs_lib.study.methods import WEIGHT_SETTINGS, Method, with_noise
from vs_lib.study.paper import (
    AGGRESSIVE_TAG,
    CHI_NOISE_TAG,
    ESKF_PRE_VMPC,
    ESKF_VMPC,
    HEADLINE_TUNING,
    IBVS,
    IBVS_MPC,
    NOISE_LEVELS,
    PROBE_METHODS,
    REAL_CASES,
    REAL_METHODS,
    SIM_CASES,
    SIM_METHODS,
    WEIGHT_MODES,
    StudyConfig,
    is_paper_row,
    label,
    methods_for,
    paper_study,
    probe_methods,
    real_methods,
    sim_methods,
    sim_scenario,
)
from vs_lib.study.records import (
    Summary,
    aggregate,
    comparable,
    load_json,
    markdown_table,
    save_csv,
    save_json,
    save_text,
)
from vs_lib.study.reproduction import (
    COMPLETION_TEXT,
    StudyResult,
    reproduce,
    results_markdown,
)
from vs_lib.study.sweeps import (
    RECORD_FIELDS,
    TIMING_FIELDS,
    RunOutput,
    RunSpec,
    Trace,
    expected_cost,
    run_one,
    run_sweep,
    spec,
)
from vs_lib.study.verdicts import (
    PAPER_NOISE_INCREASE,
    Claim,
    Condition,
    NoiseSensitivity,
    PreToVmpc,
    claims,
    claims_markdown,
    implied_noise_to_floor,
    measured_noise_to_floor,
    noise_sensitivity,
    noise_sensitivity_markdown,
    pre_to_vmpc_markdown,
    pre_to_vmpc_ratios,
)

__all__ = ["method_color", "plot_rmse_bars", "plot_feature_series", "plot_paths",
           "plot_solve_time_hist", "save_study_figures", "plot_mission_events", "plot_wind_along_track",
           "WEIGHT_SETTINGS", "Method", "with_noise", "SIM_CASES", "REAL_CASES", "WEIGHT_MODES",
           "NOISE_LEVELS", "HEADLINE_TUNING", "IBVS", "IBVS_MPC", "ESKF_VMPC", "ESKF_PRE_VMPC",
           "AGGRESSIVE_TAG", "CHI_NOISE_TAG", "label", "sim_methods", "probe_methods", "real_methods",
           "SIM_METHODS", "PROBE_METHODS", "REAL_METHODS", "StudyConfig", "sim_scenario", "methods_for",
           "is_paper_row", "paper_study", "save_text", "save_json", "load_json", "save_csv", "comparable",
           "Summary", "aggregate", "markdown_table", "StudyResult", "COMPLETION_TEXT", "results_markdown",
           "reproduce", "RECORD_FIELDS", "TIMING_FIELDS", "RunSpec", "spec", "Trace", "RunOutput", "run_one",
           "expected_cost", "run_sweep", "Condition", "Claim", "PAPER_NOISE_INCREASE",
           "implied_noise_to_floor", "measured_noise_to_floor", "NoiseSensitivity", "noise_sensitivity",
           "noise_sensitivity_markdown", "claims", "claims_markdown", "PreToVmpc", "pre_to_vmpc_ratios",
           "pre_to_vmpc_markdown"]
