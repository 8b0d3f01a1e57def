"""The paper's comparative study (Sec. V) as one sweep, its tables, and computed verdicts on its claims.

:func:`paper_study` lists the runs; :func:`claims` checks the paper's five
claims (a)-(e) against the records; :func:`reproduce` runs everything and
writes ``results.json``, ``results.csv``, ``results.md`` and the figures
(:mod:`vs_lib.plots_study`). ``python -m vs_lib reproduce`` calls it.

Simulation scale (Table II(b) column S, :func:`vs_lib.scenarios.paper_sim`),
cases ``"wind-free"`` and ``"wind"``, the methods of the paper's Fig. 6:
IBVS, IBVS-MPC, and the two ESKF methods with the added noise
``sigma^2 = 0.001`` and ``0.01`` (as the paper, only for the ESKF methods
unless ``noise_for_all``). Weights (``weights``):

* ``"paper"``: Table III as the paper applied it: aggressive for
  ESKF-PRE-VMPC (both cases) and ESKF-VMPC (wind-free), conservative for
  IBVS-MPC (both) and ESKF-VMPC (wind);
* ``"aggressive"`` / ``"conservative"``: the same setting for every MPC method.

Two *stability probes* in the wind case test claim (d), where the paper
reports its crashes: ``IBVS-MPC [aggressive]`` and ``ESKF-VMPC(0.001)
[aggressive]``.

Small-vehicle scale (column R, :func:`vs_lib.scenarios.paper_real`): SP-NW,
SP-W and BP with ESKF-VMPC and ESKF-PRE-VMPC and the column-R weights, the
degraded analog camera carrying its own ``sigma^2 = 0.001``.

A verdict is computed from conditions, each a comparison of our numbers:
"reproduced" when all hold, "not reproduced" when none does, "partially
reproduced" otherwise. "Completes" means every seed completed the
inspection; "fails" means at least half of the seeds failed.
"""

from __future__ import annotations

import dataclasses
import math
import os
import platform
import time

import numpy as np

from vs_lib import experiments as ex
from vs_lib import scenarios
from vs_lib.pipeline import Pipeline

SIM_CASES = ("wind-free", "wind")
REAL_CASES = scenarios.PAPER_REAL_CASES
WEIGHT_MODES = ("paper", "aggressive", "conservative")
NOISE_LEVELS = (0.001, 0.01)

#: Row labels, in the order of the paper's Fig. 6.
IBVS, IBVS_MPC = "IBVS", "IBVS-MPC"
ESKF_VMPC, ESKF_PRE_VMPC = "ESKF-VMPC", "ESKF-PRE-VMPC"
PROBE = " [aggressive]"


def label(method: str, sigma2: float | None = None) -> str:
    """Row label of a method, with the added noise in parentheses like the paper's Fig. 6."""
    return method if sigma2 is None else f"{method}({sigma2:g})"


SIM_METHODS = (IBVS, IBVS_MPC) + tuple(label(m, s) for m in (ESKF_VMPC, ESKF_PRE_VMPC) for s in NOISE_LEVELS)
PROBE_METHODS = (IBVS_MPC + PROBE, label(ESKF_VMPC, 0.001) + PROBE)
REAL_METHODS = (ESKF_VMPC, ESKF_PRE_VMPC)


@dataclasses.dataclass(frozen=True)
class StudyConfig:
    """What :func:`reproduce` runs.

    Attributes
    ----------
    quick : bool
        One seed and the first ``quick_segments`` segments of the simulation
        track (the small-vehicle tracks are short already and stay whole).
    seeds : int or None
        Seeds per method and case, >= 1 (None: 5, or 1 with ``quick``).
    weights : str
        One of :data:`WEIGHT_MODES` (see the module docstring).
    noise_for_all : bool
        Add the ``sigma^2 = 0.001`` noise to IBVS and IBVS-MPC too.
    quick_segments : int
        Segments of the simulation track in quick mode (1-8).
    """

    quick: bool = False
    seeds: int | None = None
    weights: str = "paper"
    noise_for_all: bool = False
    quick_segments: int = 3

    def __post_init__(self):
        if self.seeds is not None and not (isinstance(self.seeds, int) and self.seeds >= 1):
            raise ValueError(f"StudyConfig.seeds must be None or an integer >= 1, got {self.seeds!r}")
        if self.weights not in WEIGHT_MODES:
            raise ValueError(f"StudyConfig.weights must be one of {WEIGHT_MODES}, got {self.weights!r}")
        if not (isinstance(self.quick_segments, int) and 1 <= self.quick_segments <= 8):
            raise ValueError(f"StudyConfig.quick_segments must be an integer in [1, 8], got {self.quick_segments!r}")

    @property
    def n_seeds(self) -> int:
        """Seeds per method and case."""
        return self.seeds if self.seeds is not None else (1 if self.quick else 5)

    def describe(self) -> str:
        """One paragraph saying what this configuration runs (stated in the outputs)."""
        track = (f"the first {self.quick_segments} of the 8 segments of the simulation track "
                 f"({8 * self.quick_segments} m, quick mode)" if self.quick else "the whole 64 m simulation track")
        weights = {"paper": "Table III weights applied per method as in the paper",
                   "aggressive": "the aggressive weights (Table III) for every MPC method",
                   "conservative": "the conservative weights (Table III) for every MPC method"}[self.weights]
        noise = ("sigma^2 noise added for every method (IBVS and IBVS-MPC with 0.001)" if self.noise_for_all
                 else "sigma^2 noise added for the ESKF methods only, as in the paper")
        return (f"{self.n_seeds} seed(s) per method and case (seeds 0-{self.n_seeds - 1}); {track}; {weights}; "
                f"{noise}; small-vehicle cases on their whole tracks with the degraded analog camera.")


def _sim_weights(mode: str, method: str, case: str) -> str:
    if mode != "paper":
        return mode
    if method == ESKF_PRE_VMPC:
        return "aggressive"
    if method == ESKF_VMPC:
        return "aggressive" if case == "wind-free" else "conservative"
    return "conservative"                      # IBVS-MPC


def sim_scenario(case: str, config: StudyConfig):
    """The simulation-scale scenario of ``case`` ("wind-free" or "wind"), without added noise."""
    if case not in SIM_CASES:
        raise ValueError(f"case must be one of {SIM_CASES}, got {case!r}")
    pipe = Pipeline.paper_sim_track(config.quick_segments if config.quick else 8)
    return scenarios.paper_sim(wind=case == "wind", pipeline=pipe, name=f"paper-sim {case} ({pipe.name})")


def methods_for(case: str, config: StudyConfig) -> list[ex.Method]:
    """The :class:`~vs_lib.experiments.Method` rows flown in ``case``."""
    if case in REAL_CASES:
        return [ex.Method(ESKF_VMPC, "eskf-vmpc", "real"), ex.Method(ESKF_PRE_VMPC, "eskf-pre-vmpc", "real")]
    base_noise = NOISE_LEVELS[0] if config.noise_for_all else None
    out = [ex.Method(label(IBVS, base_noise) if config.noise_for_all else IBVS, "ibvs", None, base_noise),
           ex.Method(label(IBVS_MPC, base_noise) if config.noise_for_all else IBVS_MPC, "ibvs-mpc",
                     _sim_weights(config.weights, IBVS_MPC, case), base_noise)]
    for name, ctrl in ((ESKF_VMPC, "eskf-vmpc"), (ESKF_PRE_VMPC, "eskf-pre-vmpc")):
        for s2 in NOISE_LEVELS:
            out.append(ex.Method(label(name, s2), ctrl, _sim_weights(config.weights, name, case), s2))
    if case == "wind":
        out.append(ex.Method(PROBE_METHODS[0], "ibvs-mpc", "aggressive", base_noise))
        out.append(ex.Method(PROBE_METHODS[1], "eskf-vmpc", "aggressive", NOISE_LEVELS[0]))
    return out


def paper_study(config: StudyConfig | None = None) -> list[ex.RunSpec]:
    """Every run of the study, traces kept for seed 0."""
    config = config or StudyConfig()
    specs = []
    for case in SIM_CASES + REAL_CASES:
        sc = sim_scenario(case, config) if case in SIM_CASES else scenarios.paper_real(case)
        for m in methods_for(case, config):
            for seed in range(config.n_seeds):
                specs.append(ex.spec(case, m, seed, sc, keep_trace=seed == 0))
    return specs


# --------------------------------------------------------------------- claims
@dataclasses.dataclass(frozen=True)
class Condition:
    """One comparison behind a verdict: what is tested, whether it holds, and the numbers."""

    text: str
    holds: bool
    measured: str


@dataclasses.dataclass(frozen=True)
class Claim:
    """A claim of the paper, with the conditions we test it by.

    Attributes
    ----------
    key : str
        ``"a"`` ... ``"e"``.
    statement : str
        The claim in our words, with the paper's numbers where it gives them.
    conditions : tuple of Condition
    """

    key: str
    statement: str
    conditions: tuple

    @property
    def verdict(self) -> str:
        """"reproduced" (all conditions hold), "not reproduced" (none), "partially reproduced" (some),
        "not tested" (no condition could be evaluated)."""
        if not self.conditions:
            return "not tested"
        n = sum(c.holds for c in self.conditions)
        if n == len(self.conditions):
            return "reproduced"
        return "not reproduced" if n == 0 else "partially reproduced"


def _fmt(x, scale=100.0):
    return "--" if not math.isfinite(x) else f"{x * scale:.2f}e-2"


def _ok(s) -> str:
    return "no runs" if s is None else f"{s.n_success}/{s.n} completed" + (
        f" ({', '.join(sorted(set(s.failures)))})" if s.failures else "")


def _completes(s) -> bool:
    return s is not None and s.n > 0 and s.n_success == s.n


def _fails(s) -> bool:
    return s is not None and s.n > 0 and (s.n - s.n_success) >= 0.5 * s.n


def _pct(new, old):
    return 100.0 * (new - old) / old if (math.isfinite(new) and math.isfinite(old) and old > 0) else math.nan


def _find(agg, case, base):
    """The summary of the row whose label is ``base`` (or ``base`` with a noise suffix from noise_for_all)."""
    if (case, base) in agg:
        return agg[(case, base)]
    for (c, m), s in agg.items():
        if c == case and m.startswith(base + "(") and m.count("(") == 1 and PROBE not in m:
            return s
    return None


def claims(records) -> list[Claim]:
    """The paper's claims (a)-(e) checked against ``records`` (a list of :mod:`vs_lib.experiments` records)."""
    agg = ex.aggregate(records)
    out = []

    # (a) lowest RMSE, wind-free and wind, at sigma^2 = 0.001
    conds = []
    pre = label(ESKF_PRE_VMPC, 0.001)
    for case in SIM_CASES:
        s_pre = agg.get((case, pre))
        if s_pre is None:
            continue
        rivals = {m: _find(agg, case, m) for m in (IBVS, IBVS_MPC)}
        rivals[label(ESKF_VMPC, 0.001)] = agg.get((case, label(ESKF_VMPC, 0.001)))
        for metric, attr in (("theta", "theta_mean"), ("r", "r_mean")):
            mine = getattr(s_pre, attr)
            done = {m: getattr(s, attr) for m, s in rivals.items() if s is not None and s.n_success > 0}
            best_other = min(done.values()) if done else math.inf
            holds = math.isfinite(mine) and mine < best_other
            listing = ", ".join(f"{m} {_fmt(v)}" for m, v in done.items())
            failed = [m for m, s in rivals.items() if s is not None and s.n_success == 0]
            conds.append(Condition(
                f"{case}: {pre} has the lowest mean RMSE of {metric}",
                holds, f"{pre} {_fmt(mine)}; {listing}" + (f"; failed: {', '.join(failed)}" if failed else "")))
    out.append(Claim("a", "ESKF-PRE-VMPC has the lowest theta and r RMSE in the wind-free and in the wind case "
                          "(compared at sigma^2 = 0.001 with the methods that completed).", tuple(conds)))

    # (b) IBVS and IBVS-MPC fail in wind, the ESKF methods complete
    conds = []
    for base in (IBVS, IBVS_MPC):
        s = _find(agg, "wind", base)
        if s is not None:
            conds.append(Condition(f"wind: {base} fails", _fails(s), _ok(s)))
    for base in (ESKF_VMPC, ESKF_PRE_VMPC):
        for s2 in NOISE_LEVELS:
            s = agg.get(("wind", label(base, s2)))
            if s is not None:
                conds.append(Condition(f"wind: {label(base, s2)} completes", _completes(s), _ok(s)))
    out.append(Claim("b", "In the wind case IBVS and IBVS-MPC fail while both ESKF methods complete the "
                          "inspection.", tuple(conds)))

    # (c) noise sensitivity
    conds = []
    paper_c = {"wind-free": {"ESKF-VMPC": (26.06, 87.57), "ESKF-PRE-VMPC": (8.33, 1.43)},
               "wind": {"ESKF-VMPC": (24.02, 10.37), "ESKF-PRE-VMPC": (-4.13, 2.30)}}
    for case in SIM_CASES:
        rows = {b: (agg.get((case, label(b, 0.001))), agg.get((case, label(b, 0.01)))) for b in
                (ESKF_VMPC, ESKF_PRE_VMPC)}
        if any(a is None or b is None for a, b in rows.values()):
            continue
        for i, (metric, attr) in enumerate((("theta", "theta_mean"), ("r", "r_mean"))):
            inc = {b: _pct(getattr(hi, attr), getattr(lo, attr)) for b, (lo, hi) in rows.items()}
            holds = all(math.isfinite(v) for v in inc.values()) and inc[ESKF_VMPC] > inc[ESKF_PRE_VMPC]
            conds.append(Condition(
                f"{case}: sigma^2 0.001 -> 0.01 raises ESKF-VMPC's {metric} RMSE more than ESKF-PRE-VMPC's",
                holds, f"ESKF-VMPC {inc[ESKF_VMPC]:+.1f} % (paper {paper_c[case]['ESKF-VMPC'][i]:+.2f} %), "
                       f"ESKF-PRE-VMPC {inc[ESKF_PRE_VMPC]:+.1f} % (paper {paper_c[case]['ESKF-PRE-VMPC'][i]:+.2f} %)"))
    out.append(Claim("c", "Raising sigma^2 from 0.001 to 0.01 raises ESKF-VMPC's RMSE much more than "
                          "ESKF-PRE-VMPC's (paper, wind-free: +87.6 % r / +26.1 % theta against "
                          "+1.4 % / +8.3 %).", tuple(conds)))

    # (d) aggressive weights in wind
    conds = []
    for probe in PROBE_METHODS:
        s = agg.get(("wind", probe))
        if s is not None:
            conds.append(Condition(f"wind: {probe.replace(PROBE, '')} with aggressive weights fails", _fails(s),
                                   _ok(s)))
    s = agg.get(("wind", pre))
    if s is not None:
        conds.append(Condition(f"wind: {pre} with aggressive weights completes", _completes(s), _ok(s)))
    out.append(Claim("d", "With the aggressive weights ESKF-VMPC (and IBVS-MPC) lose stability in the wind case "
                          "while ESKF-PRE-VMPC does not.", tuple(conds)))

    # (e) small vehicle
    conds = []
    v, p = agg.get(("SP-NW", ESKF_VMPC)), agg.get(("SP-NW", ESKF_PRE_VMPC))
    if v is not None and p is not None:
        conds.append(Condition("SP-NW: ESKF-VMPC completes", _completes(v), _ok(v)))
        conds.append(Condition("SP-NW: ESKF-PRE-VMPC completes", _completes(p), _ok(p)))
        for metric, attr, paper in (("theta", "theta_mean", -52.63), ("r", "r_mean", -75.04)):
            d = _pct(getattr(p, attr), getattr(v, attr))
            conds.append(Condition(f"SP-NW: ESKF-PRE-VMPC has a lower {metric} RMSE than ESKF-VMPC",
                                   math.isfinite(d) and d < 0,
                                   f"{_fmt(getattr(p, attr))} vs {_fmt(getattr(v, attr))}: {d:+.1f} % "
                                   f"(paper {paper:+.2f} %)"))
    for case in ("SP-W", "BP"):
        v, p = agg.get((case, ESKF_VMPC)), agg.get((case, ESKF_PRE_VMPC))
        if v is not None:
            conds.append(Condition(f"{case}: ESKF-VMPC fails", _fails(v), _ok(v)))
        if p is not None:
            conds.append(Condition(f"{case}: ESKF-PRE-VMPC completes", _completes(p), _ok(p)))
    out.append(Claim("e", "At small scale ESKF-PRE-VMPC cuts ESKF-VMPC's RMSE in SP-NW (paper: -52.6 % theta, "
                          "-75.0 % r) and completes SP-W and BP, where ESKF-VMPC fails.", tuple(conds)))
    return out


def claims_markdown(cl) -> str:
    """The claims as Markdown: verdict, then each condition with its numbers."""
    lines = []
    for c in cl:
        lines.append(f"**({c.key}) {c.verdict.upper()}.** {c.statement}\n")
        for cond in c.conditions:
            lines.append(f"- [{'x' if cond.holds else ' '}] {cond.text}: {cond.measured}")
        lines.append("")
    return "\n".join(lines)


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


def results_markdown(config: StudyConfig, records, cl, specs, figures: list[str], wall_time_s: float) -> str:
    """The text of ``results.md``."""
    fail = [r for r in records if not r["success"]]
    sim_methods = list(dict.fromkeys(r["method"] for r in records if r["case"] in SIM_CASES))
    parts = [
        "# ESKF-PRE-VMPC comparative study: our numbers",
        "",
        f"Run: {config.describe()}",
        f"Wall time {wall_time_s:.0f} s on {os.cpu_count()} cores ({platform.processor() or platform.machine()}).",
        "",
        "RMSE of theta - pi/2 (rad) and of r (normalized) against the ground-truth features, in units of 1e-2, "
        "as mean ± standard deviation over the seeds that completed the inspection; `--` where no seed "
        "completed; `done` counts completed seeds.",
        "",
        "## Simulation scale (Table II column S; the paper's Fig. 6)",
        "",
        ex.markdown_table(records, cases=SIM_CASES, methods=sim_methods),
        "",
        "## Small vehicle (Table II column R; the paper's Table IV)",
        "",
        ex.markdown_table(records, cases=REAL_CASES, methods=REAL_METHODS),
        "",
        "## The paper's claims, checked",
        "",
        "A verdict is computed from the conditions below it: reproduced when all hold, not reproduced when "
        "none does, partially otherwise. 'Completes': every seed completed; 'fails': at least half failed.",
        "",
        claims_markdown(cl),
        "## Failed runs",
        "",
    ]
    if fail:
        parts += ["| case | method | seed | reason | time (s) |", "|---|---|---|---|---|"]
        parts += [f"| {r['case']} | {r['method']} | {r['seed']} | {r['failure_reason']} | {r['sim_time_s']:.1f} |"
                  for r in fail]
    else:
        parts.append("None.")
    parts += ["", "## Weights per method and case", "", _weights_table(specs), "", "## Figures", ""]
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
    outputs = ex.run_sweep(specs, jobs=jobs, client=client, progress=progress)
    records = [o.record for o in outputs]
    cl = claims(records)
    figs = []
    if figures:
        from vs_lib import plots_study
        figs = plots_study.save_study_figures(out_dir, specs, outputs)
    wall = time.perf_counter() - t0
    meta = {"config": dataclasses.asdict(config), "description": config.describe(), "wall_time_s": wall,
            "cpu_count": os.cpu_count(), "n_runs": len(records),
            "claims": [{"key": c.key, "verdict": c.verdict, "statement": c.statement,
                        "conditions": [dataclasses.asdict(x) for x in c.conditions]} for c in cl]}
    files = [os.path.join(out_dir, f) for f in ("results.json", "results.csv", "results.md")]
    ex.save_json(records, files[0], meta)
    ex.save_csv(records, files[1])
    with open(files[2], "w") as fh:
        fh.write(results_markdown(config, records, cl, specs, figs, wall))
    files += [os.path.join(out_dir, f) for f in figs]
    return StudyResult(config=config, records=records, claims=cl, outputs=outputs, files=files, wall_time_s=wall)
