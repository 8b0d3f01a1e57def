"""The paper's comparative study (Sec. V) as one sweep, its tables, and computed verdicts on its claims.

:func:`paper_study` lists the runs; :func:`claims` checks the paper's five
claims (a)-(e) against the records; :func:`reproduce` runs everything and
writes ``results.json``, ``results.csv``, ``results.md`` and the figures
(:mod:`vs_lib.plots_study`). ``python -m vs_lib reproduce`` calls it.

**The paper's experiment** (the default). Simulation scale (Table II(b)
column S, :func:`vs_lib.scenarios.paper_sim`), cases ``"wind-free"`` and
``"wind"``, the methods of the paper's Fig. 6: IBVS, IBVS-MPC, and the two
ESKF methods with the added noise ``sigma^2 = 0.001`` and ``0.01`` placed as
the paper places it, on the state measurement (measured velocity and Euler
angles; none added on ``chi``, :class:`vs_lib.sensors.MeasurementNoise`), as
the paper only for the ESKF methods unless ``noise_for_all``. The ESKF runs
the headline tuning (``StudyConfig.tuning``, default ``"authors"``: the
numbers of the authors' code, :meth:`vs_lib.eskf.ESKFParams.authors`, the
public code, the closest record of the filter behind the paper's numbers). Weights (``weights``):

* ``"paper"``: Table III as the paper applied it: aggressive for
  ESKF-PRE-VMPC (both cases) and ESKF-VMPC (wind-free), conservative for
  IBVS-MPC (both) and ESKF-VMPC (wind);
* ``"aggressive"`` / ``"conservative"``: the same setting for every MPC method.

Two *stability probes* in the wind case test claim (d), where the paper
reports its crashes: IBVS-MPC and ESKF-VMPC(0.001) with the aggressive weights.

Small-vehicle scale (column R, :func:`vs_lib.scenarios.paper_real`): SP-NW,
SP-W and BP with ESKF-VMPC and ESKF-PRE-VMPC and the column-R weights, the
degraded analog camera carrying its own ``sigma^2 = 0.001`` on ``chi`` (the
link's detection error) and motion capture an exact state.

**Extended** (``extended=True``, ``reproduce --extended``) adds, beside the
paper's rows: the ESKF methods with ``sigma^2 = 0``, the noise-free floor
against which claim (c)'s noise sensitivity is measured (also alone with
``noise_free_rows``); the robustness rows (the same noise on ``chi`` too,
``"state+chi"``), and the other ESKF tunings (``"as-printed"`` and
``"step-scaled"``) at ``sigma^2 = 0``, 0.001 and 0.01 and on the small
vehicle. ESKF-VMPC is not flown ``"step-scaled"``: its filter steps once per
frame, where that tuning is the as-printed one by construction.

**Completion.** A run completes when it reaches the end of the inspected
interval without a crash, without losing the full view of the pipe for more
than 1 s, and with ``|lateral| <= D/2`` for all but at most 1 s in total
(:mod:`vs_lib.completion`; "off the pipe" otherwise). A verdict is computed
from conditions, each a comparison of our numbers: "reproduced" when all
hold, "not reproduced" when none does, "partially reproduced" otherwise.
"Completes" means every seed completed the inspection; "fails" means at
least half of the seeds failed.
"""

from __future__ import annotations

import dataclasses
import math
import os
import platform
import time

from vs_lib import experiments as ex
from vs_lib import scenarios
from vs_lib.eskf import TUNING_AUTHORS, TUNING_STEP_SCALED, TUNINGS
from vs_lib.pipeline import Pipeline
from vs_lib.sensors import NOISE_ON_STATE, NOISE_ON_STATE_AND_CHI

SIM_CASES = ("wind-free", "wind")
REAL_CASES = scenarios.PAPER_REAL_CASES
WEIGHT_MODES = ("paper", "aggressive", "conservative")
NOISE_LEVELS = (0.001, 0.01)
#: The headline tuning: the numbers of the authors' public code (see the module docstring).
HEADLINE_TUNING = TUNING_AUTHORS

#: Row labels, in the order of the paper's Fig. 6.
IBVS, IBVS_MPC = "IBVS", "IBVS-MPC"
ESKF_VMPC, ESKF_PRE_VMPC = "ESKF-VMPC", "ESKF-PRE-VMPC"
#: Tag of the stability probes (aggressive weights in the wind).
AGGRESSIVE_TAG = "aggressive"
#: Tag of the robustness rows (the added noise on chi too).
CHI_NOISE_TAG = "noise on χ too"


def label(method: str, sigma2: float | None = None, tuning: str | None = None, noise: str = NOISE_ON_STATE,
          probe: bool = False) -> str:
    """Row label: the method, the added noise in parentheses like the paper's Fig. 6, then tags in brackets.

    Tags: the ESKF tuning (every ESKF row carries it), ``"noise on χ too"``
    for the robustness placement, ``"aggressive"`` for a stability probe.
    E.g. ``"ESKF-PRE-VMPC(0.001) [authors]"``, ``"IBVS-MPC [aggressive]"``.
    """
    base = method if sigma2 is None else f"{method}({sigma2:g})"
    tags = [t for t in (tuning, CHI_NOISE_TAG if noise == NOISE_ON_STATE_AND_CHI else None,
                        AGGRESSIVE_TAG if probe else None) if t]
    return base + (f" [{', '.join(tags)}]" if tags else "")


def sim_methods(tuning: str = HEADLINE_TUNING, noise_free: bool = False) -> tuple:
    """Labels of the paper's simulation rows (without the probes) for a headline tuning."""
    levels = ((0.0,) if noise_free else ()) + NOISE_LEVELS
    return (IBVS, IBVS_MPC) + tuple(label(m, s, tuning) for m in (ESKF_VMPC, ESKF_PRE_VMPC) for s in levels)


def probe_methods(tuning: str = HEADLINE_TUNING) -> tuple:
    """Labels of the two stability probes of claim (d)."""
    return (label(IBVS_MPC, probe=True), label(ESKF_VMPC, NOISE_LEVELS[0], tuning, probe=True))


def real_methods(tuning: str = HEADLINE_TUNING) -> tuple:
    """Labels of the small-vehicle rows."""
    return (label(ESKF_VMPC, tuning=tuning), label(ESKF_PRE_VMPC, tuning=tuning))


SIM_METHODS = sim_methods()
PROBE_METHODS = probe_methods()
REAL_METHODS = real_methods()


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
    tuning : str
        The headline ESKF tuning of the paper's rows, one of :data:`vs_lib.eskf.TUNINGS`.
    noise_free_rows : bool
        Fly the ESKF methods with ``sigma^2 = 0`` too (claim (c)'s floor; always with ``extended``).
    extended : bool
        Add the robustness rows and the other tunings (see the module docstring).
    """

    quick: bool = False
    seeds: int | None = None
    weights: str = "paper"
    noise_for_all: bool = False
    quick_segments: int = 3
    tuning: str = HEADLINE_TUNING
    noise_free_rows: bool = False
    extended: bool = False

    def __post_init__(self):
        if self.seeds is not None and not (isinstance(self.seeds, int) and self.seeds >= 1):
            raise ValueError(f"StudyConfig.seeds must be None or an integer >= 1, got {self.seeds!r}")
        if self.weights not in WEIGHT_MODES:
            raise ValueError(f"StudyConfig.weights must be one of {WEIGHT_MODES}, got {self.weights!r}")
        if not (isinstance(self.quick_segments, int) and 1 <= self.quick_segments <= 8):
            raise ValueError(f"StudyConfig.quick_segments must be an integer in [1, 8], got {self.quick_segments!r}")
        if self.tuning not in TUNINGS:
            raise ValueError(f"StudyConfig.tuning must be one of {TUNINGS}, got {self.tuning!r}")

    @property
    def flies_floors(self) -> bool:
        """True when the ESKF methods are also flown with ``sigma^2 = 0``."""
        return self.noise_free_rows or self.extended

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
        noise = ("sigma^2 noise on the state measurement (velocity, Euler angles) as in the paper, "
                 + ("for every method (IBVS and IBVS-MPC with 0.001)" if self.noise_for_all
                    else "for the ESKF methods only, as the paper"))
        extra = ("; extended: noise on chi too, and the other ESKF tunings" if self.extended else "")
        return (f"{self.n_seeds} seed(s) per method and case (seeds 0-{self.n_seeds - 1}); {track}; {weights}; "
                f"{noise}; ESKF tuning '{self.tuning}'"
                + ("; ESKF methods also noise-free" if self.flies_floors else "") + extra
                + "; small-vehicle cases on their whole tracks with the degraded analog camera.")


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


_ESKF_ROWS = ((ESKF_VMPC, "eskf-vmpc"), (ESKF_PRE_VMPC, "eskf-pre-vmpc"))


def _eskf_row(name, ctrl, weights, s2, tuning, noise=NOISE_ON_STATE):
    return ex.Method(label(name, s2, tuning, noise), ctrl, weights, s2, noise, tuning)


def _other_tunings(config: StudyConfig, name: str) -> list[str]:
    """The non-headline tunings flown for ``name`` in the extended study."""
    return [t for t in TUNINGS if t != config.tuning and not (name == ESKF_VMPC and t == TUNING_STEP_SCALED)]


def methods_for(case: str, config: StudyConfig) -> list[ex.Method]:
    """The :class:`~vs_lib.experiments.Method` rows flown in ``case``."""
    tun = config.tuning
    if case in REAL_CASES:
        out = [ex.Method(label(n, tuning=tun), c, "real", eskf_tuning=tun) for n, c in _ESKF_ROWS]
        if config.extended:
            out += [ex.Method(label(n, tuning=t), c, "real", eskf_tuning=t)
                    for n, c in _ESKF_ROWS for t in _other_tunings(config, n)]
        return out
    base_noise = NOISE_LEVELS[0] if config.noise_for_all else None
    out = [ex.Method(label(IBVS, base_noise), "ibvs", None, base_noise),
           ex.Method(label(IBVS_MPC, base_noise), "ibvs-mpc", _sim_weights(config.weights, IBVS_MPC, case),
                     base_noise)]
    levels = ((0.0,) if config.flies_floors else ()) + NOISE_LEVELS
    for name, ctrl in _ESKF_ROWS:
        w = _sim_weights(config.weights, name, case)
        out += [_eskf_row(name, ctrl, w, s2, tun) for s2 in levels]
    if case == "wind":
        out.append(ex.Method(probe_methods(tun)[0], "ibvs-mpc", "aggressive", base_noise))
        out.append(ex.Method(probe_methods(tun)[1], "eskf-vmpc", "aggressive", NOISE_LEVELS[0],
                             eskf_tuning=tun))
    if config.extended:
        for name, ctrl in _ESKF_ROWS:
            w = _sim_weights(config.weights, name, case)
            out += [_eskf_row(name, ctrl, w, s2, tun, NOISE_ON_STATE_AND_CHI) for s2 in NOISE_LEVELS]
            out += [_eskf_row(name, ctrl, w, s2, t) for t in _other_tunings(config, name)
                    for s2 in (0.0,) + NOISE_LEVELS]
    return out


def is_paper_row(method: ex.Method, config: StudyConfig) -> bool:
    """True for a row of the paper's experiment: the paper's noise placement and the headline tuning."""
    return method.noise == NOISE_ON_STATE and method.eskf_tuning in (None, config.tuning)


def paper_study(config: StudyConfig | None = None) -> list[ex.RunSpec]:
    """Every run of the study, traces kept for seed 0 of the paper's noisy rows (those in the figures)."""
    config = config or StudyConfig()
    specs = []
    for case in SIM_CASES + REAL_CASES:
        sc = sim_scenario(case, config) if case in SIM_CASES else scenarios.paper_real(case)
        for m in methods_for(case, config):
            figure_row = is_paper_row(m, config) and m.sigma2 != 0.0
            for seed in range(config.n_seeds):
                specs.append(ex.spec(case, m, seed, sc, keep_trace=seed == 0 and figure_row))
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
    """The summary of the untagged row ``base`` (or ``base`` with the noise suffix of noise_for_all)."""
    if (case, base) in agg:
        return agg[(case, base)]
    for (c, m), s in agg.items():
        if c == case and m.startswith(base + "(") and "[" not in m:
            return s
    return None


#: The paper's relative RMSE changes from sigma^2 = 0.001 to 0.01, % (theta, r), Sec. V-B.
PAPER_NOISE_INCREASE = {"wind-free": {ESKF_VMPC: (26.06, 87.57), ESKF_PRE_VMPC: (8.33, 1.43)},
                        "wind": {ESKF_VMPC: (24.02, 10.37), ESKF_PRE_VMPC: (-4.13, 2.30)}}


def implied_noise_to_floor(increase_pct: float, variance_ratio: float = 10.0) -> float:
    """The noise-driven RMS over the noise-free floor that a relative RMSE increase implies.

    If the error is a noise-free floor ``F`` plus a part driven by the added
    noise whose mean square grows in proportion to ``sigma^2`` (independent of
    the floor), then ``RMSE(sigma^2)^2 = F^2 + x^2 F^2 sigma^2 / sigma_lo^2``
    with ``x`` the ratio of the noise-driven RMS to ``F`` at ``sigma_lo^2``.
    Going to ``variance_ratio`` times the variance multiplies the RMSE by
    ``g = 1 + increase_pct / 100``, so ``x^2 = (g^2 - 1) / (variance_ratio - g^2)``.
    Returns NaN where no ``x >= 0`` fits (an RMSE that fell, or grew by
    ``sqrt(variance_ratio)`` or more).

    Examples: +1.43 % for ten times the variance needs ``x = 0.056``; +87.6 %
    needs ``x = 0.62`` (``x^2 = 0.39``).
    """
    g2 = (1.0 + increase_pct / 100.0) ** 2
    if not (math.isfinite(g2) and 1.0 <= g2 < variance_ratio):
        return math.nan
    return math.sqrt((g2 - 1.0) / (variance_ratio - g2))


def measured_noise_to_floor(rmse_noisy: float, rmse_floor: float) -> float:
    """``x = sqrt(RMSE^2 - F^2) / F``: the noise-driven RMS over the noise-free floor ``F`` (NaN if undefined).

    Negative excess (the noisy runs had the lower error) gives ``-sqrt(F^2 - RMSE^2) / F``
    so that the sign shows it.
    """
    if not (math.isfinite(rmse_noisy) and math.isfinite(rmse_floor) and rmse_floor > 0):
        return math.nan
    d = rmse_noisy ** 2 - rmse_floor ** 2
    return math.copysign(math.sqrt(abs(d)), d) / rmse_floor


@dataclasses.dataclass(frozen=True)
class NoiseSensitivity:
    """One method's RMSE against the added noise in one case (claim (c) in numbers).

    Attributes
    ----------
    case, method : str
        The case and the base method (ESKF-VMPC or ESKF-PRE-VMPC).
    metric : str
        ``"theta"`` (rad) or ``"r"`` (normalized).
    rmse : tuple of 3 float
        Mean RMSE at ``sigma^2 = 0``, 0.001 and 0.01 (NaN where no run completed or none was flown).
    ratio : float
        ``RMSE(0.01) / RMSE(0.001)``.
    x_lo, x_hi : float
        :func:`measured_noise_to_floor` at 0.001 and 0.01 (the quadrature model has ``x_hi = sqrt(10) x_lo``).
    paper_pct : float
        The paper's relative increase from 0.001 to 0.01, %.
    paper_x : float
        :func:`implied_noise_to_floor` of ``paper_pct``.
    """

    case: str
    method: str
    metric: str
    rmse: tuple
    ratio: float
    x_lo: float
    x_hi: float
    paper_pct: float
    paper_x: float


def noise_sensitivity(records, tuning: str = HEADLINE_TUNING, noise: str = NOISE_ON_STATE) -> list[NoiseSensitivity]:
    """Claim (c) in numbers for the ESKF rows of ``tuning`` and ``noise`` placement, per case and metric."""
    agg = ex.aggregate(records)
    out = []
    for case in SIM_CASES:
        for base in (ESKF_VMPC, ESKF_PRE_VMPC):
            sums = [agg.get((case, label(base, s2, tuning, noise if s2 else NOISE_ON_STATE)))
                    for s2 in (0.0,) + NOISE_LEVELS]
            if sums[1] is None or sums[2] is None:
                continue
            for i, (metric, attr) in enumerate((("theta", "theta_mean"), ("r", "r_mean"))):
                v = tuple(getattr(x, attr) if x is not None else math.nan for x in sums)
                ratio = v[2] / v[1] if (math.isfinite(v[1]) and v[1] > 0) else math.nan
                pct = PAPER_NOISE_INCREASE[case][base][i]
                out.append(NoiseSensitivity(case, base, metric, v, ratio, measured_noise_to_floor(v[1], v[0]),
                                            measured_noise_to_floor(v[2], v[0]), pct, implied_noise_to_floor(pct)))
    return out


def noise_sensitivity_markdown(rows) -> str:
    """:func:`noise_sensitivity` as a Markdown table."""
    def f(x, spec=".3f"):
        return "--" if not math.isfinite(x) else format(x, spec)

    lines = ["| case | method | metric | RMSE σ²=0 (×1e-2) | σ²=0.001 | σ²=0.01 | ratio 0.01/0.001 "
             "| x at 0.001 | x at 0.01 | paper: change | paper: implied x |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r.case} | {r.method} | {r.metric} | " + " | ".join(f(100 * x, ".2f") for x in r.rmse)
                     + f" | {f(r.ratio)} | {f(r.x_lo)} | {f(r.x_hi)} | {r.paper_pct:+.2f} % | "
                     + (f(r.paper_x) if math.isfinite(r.paper_x) else "none fits") + " |")
    return "\n".join(lines)


def claims(records, tuning: str = HEADLINE_TUNING) -> list[Claim]:
    """The paper's claims (a)-(e) checked against ``records`` (a list of :mod:`vs_lib.experiments` records).

    Every condition reads the paper's rows: the noise on the state measurement
    and the ESKF tuning ``tuning`` (the rows' labels, :func:`label`).
    """
    agg = ex.aggregate(records)
    out = []

    # (a) lowest RMSE, wind-free and wind, at sigma^2 = 0.001
    conds = []
    pre = label(ESKF_PRE_VMPC, 0.001, tuning)
    vmpc = label(ESKF_VMPC, 0.001, tuning)
    for case in SIM_CASES:
        s_pre = agg.get((case, pre))
        if s_pre is None:
            continue
        rivals = {m: _find(agg, case, m) for m in (IBVS, IBVS_MPC)}
        rivals[vmpc] = agg.get((case, vmpc))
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
            lab = label(base, s2, tuning)
            s = agg.get(("wind", lab))
            if s is not None:
                conds.append(Condition(f"wind: {lab} completes", _completes(s), _ok(s)))
    out.append(Claim("b", "In the wind case IBVS and IBVS-MPC fail while both ESKF methods complete the "
                          "inspection.", tuple(conds)))

    # (c) noise sensitivity: the verdict compares the relative increases; the numbers behind it
    # (floor, ratio, noise-to-floor) are in the measured text when the sigma^2 = 0 rows were flown
    conds = []
    sens = {(r.case, r.method, r.metric): r for r in noise_sensitivity(records, tuning)}
    for case in SIM_CASES:
        if not all((case, b, "theta") in sens for b in (ESKF_VMPC, ESKF_PRE_VMPC)):
            continue
        for i, metric in enumerate(("theta", "r")):
            rv, rp = sens[(case, ESKF_VMPC, metric)], sens[(case, ESKF_PRE_VMPC, metric)]
            inc = {b: 100.0 * (r.ratio - 1.0) for b, r in ((ESKF_VMPC, rv), (ESKF_PRE_VMPC, rp))}
            holds = all(math.isfinite(v) for v in inc.values()) and inc[ESKF_VMPC] > inc[ESKF_PRE_VMPC]

            def said(b, r):
                extra = (f", x = {r.x_lo:.2f} at 0.001 (paper implies "
                         + (f"{r.paper_x:.2f}" if math.isfinite(r.paper_x) else "none") + ")"
                         if math.isfinite(r.x_lo) else "")
                return f"{b} {inc[b]:+.1f} % (paper {r.paper_pct:+.2f} %){extra}"

            conds.append(Condition(
                f"{case}: sigma^2 0.001 -> 0.01 raises ESKF-VMPC's {metric} RMSE more than ESKF-PRE-VMPC's",
                holds, f"{said(ESKF_VMPC, rv)}; {said(ESKF_PRE_VMPC, rp)}"))
    out.append(Claim("c", "Raising sigma^2 from 0.001 to 0.01 raises ESKF-VMPC's RMSE much more than "
                          "ESKF-PRE-VMPC's (paper, wind-free: +87.6 % r / +26.1 % theta against "
                          "+1.4 % / +8.3 %).", tuple(conds)))

    # (d) aggressive weights in wind
    conds = []
    for probe in probe_methods(tuning):
        s = agg.get(("wind", probe))
        if s is not None:
            conds.append(Condition(f"wind: {probe} fails", _fails(s), _ok(s)))
    s = agg.get(("wind", pre))
    if s is not None:
        conds.append(Condition(f"wind: {pre} with aggressive weights completes", _completes(s), _ok(s)))
    out.append(Claim("d", "With the aggressive weights ESKF-VMPC (and IBVS-MPC) lose stability in the wind case "
                          "while ESKF-PRE-VMPC does not.", tuple(conds)))

    # (e) small vehicle
    conds = []
    rv_lab, rp_lab = real_methods(tuning)
    v, p = agg.get(("SP-NW", rv_lab)), agg.get(("SP-NW", rp_lab))
    if v is not None and p is not None:
        conds.append(Condition(f"SP-NW: {rv_lab} completes", _completes(v), _ok(v)))
        conds.append(Condition(f"SP-NW: {rp_lab} completes", _completes(p), _ok(p)))
        for metric, attr, paper in (("theta", "theta_mean", -52.63), ("r", "r_mean", -75.04)):
            d = _pct(getattr(p, attr), getattr(v, attr))
            conds.append(Condition(f"SP-NW: {rp_lab} has a lower {metric} RMSE than {rv_lab}",
                                   math.isfinite(d) and d < 0,
                                   f"{_fmt(getattr(p, attr))} vs {_fmt(getattr(v, attr))}: {d:+.1f} % "
                                   f"(paper {paper:+.2f} %)"))
    for case in ("SP-W", "BP"):
        v, p = agg.get((case, rv_lab)), agg.get((case, rp_lab))
        if v is not None:
            conds.append(Condition(f"{case}: {rv_lab} fails", _fails(v), _ok(v)))
        if p is not None:
            conds.append(Condition(f"{case}: {rp_lab} completes", _completes(p), _ok(p)))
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


@dataclasses.dataclass(frozen=True)
class PreToVmpc:
    """ESKF-PRE-VMPC's mean RMSE over ESKF-VMPC's, same case, noise, placement and tuning (< 1: PRE better).

    Attributes
    ----------
    case, tuning, noise : str
    sigma2 : float
    theta, r : float
        The two ratios (NaN where either row has no completed run).
    """

    case: str
    tuning: str
    noise: str
    sigma2: float
    theta: float
    r: float


def pre_to_vmpc_ratios(records) -> list[PreToVmpc]:
    """Every (case, tuning, placement, sigma^2) with both ESKF methods flown (probes excluded)."""
    agg = ex.aggregate(records)
    keys = dict.fromkeys((r["case"], r["eskf_tuning"], r["noise"], r["sigma2"]) for r in records
                         if r["controller"] in ("eskf-vmpc", "eskf-pre-vmpc") and r["case"] in SIM_CASES
                         and r["eskf_tuning"] is not None and r["sigma2"] is not None)
    out = []
    for case, tun, noise, s2 in keys:
        v = agg.get((case, label(ESKF_VMPC, s2, tun, noise)))
        p = agg.get((case, label(ESKF_PRE_VMPC, s2, tun, noise)))
        if v is None or p is None:
            continue
        q = (lambda a, b: a / b if (math.isfinite(a) and math.isfinite(b) and b > 0) else math.nan)  # noqa: E731
        out.append(PreToVmpc(case, tun, noise, float(s2), q(p.theta_mean, v.theta_mean), q(p.r_mean, v.r_mean)))
    return sorted(out, key=lambda x: (SIM_CASES.index(x.case), TUNINGS.index(x.tuning), x.noise, x.sigma2))


def pre_to_vmpc_markdown(rows) -> str:
    """:func:`pre_to_vmpc_ratios` as a Markdown table."""
    f = (lambda x: "--" if not math.isfinite(x) else f"{x:.2f}")  # noqa: E731
    lines = ["| case | ESKF tuning | noise on | σ² | θ: PRE / VMPC | r: PRE / VMPC |", "|---|---|---|---|---|---|"]
    lines += [f"| {x.case} | {x.tuning} | {'v, ψ, χ' if x.noise == NOISE_ON_STATE_AND_CHI else 'v, ψ'} | "
              f"{x.sigma2:g} | {f(x.theta)} | {f(x.r)} |" for x in rows]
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
        ex.markdown_table(records, cases=SIM_CASES, methods=sim_rows),
        "",
        "## Small vehicle (Table II column R; the paper's Table IV)",
        "",
        ex.markdown_table(records, cases=REAL_CASES, methods=real_rows),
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
            parts += [ex.markdown_table(records, cases=SIM_CASES,
                                        methods=[m for m in sim_rows if "[" in m] + extra_sim), ""]
        if extra_real:
            parts += [ex.markdown_table(records, cases=REAL_CASES, methods=real_rows + extra_real), ""]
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
    outputs = ex.run_sweep(specs, jobs=jobs, client=client, progress=progress)
    records = [o.record for o in outputs]
    cl = claims(records, config.tuning)
    figs = []
    if figures:
        from vs_lib import plots_study
        keep = [i for i, sp in enumerate(specs) if is_paper_row(sp.method, config) and sp.method.sigma2 != 0.0]
        figs = plots_study.save_study_figures(out_dir, [specs[i] for i in keep], [outputs[i] for i in keep])
    wall = time.perf_counter() - t0
    meta = {"config": dataclasses.asdict(config), "description": config.describe(), "wall_time_s": wall,
            "cpu_count": os.cpu_count(), "n_runs": len(records),
            "claims": [{"key": c.key, "verdict": c.verdict, "statement": c.statement,
                        "conditions": [dataclasses.asdict(x) for x in c.conditions]} for c in cl],
            "noise_sensitivity": [dataclasses.asdict(x) for x in noise_sensitivity(records, config.tuning)],
            "pre_to_vmpc": [dataclasses.asdict(x) for x in pre_to_vmpc_ratios(records)]}
    files = [os.path.join(out_dir, f) for f in ("results.json", "results.csv", "results.md")]
    ex.save_json(records, files[0], meta)
    ex.save_csv(records, files[1])
    ex.save_text(files[2], results_markdown(config, records, cl, specs, figs, wall))
    files += [os.path.join(out_dir, f) for f in figs]
    return StudyResult(config=config, records=records, claims=cl, outputs=outputs, files=files, wall_time_s=wall)
