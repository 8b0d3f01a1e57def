"""The paper's claims checked against the records: conditions, verdicts, the noise sensitivity and the PRE/VMPC ratios."""

from __future__ import annotations

import dataclasses
import math

from vs_lib.estimation.eskf import TUNINGS
from vs_lib.sensing.sensors import NOISE_ON_STATE, NOISE_ON_STATE_AND_CHI
from vs_lib.study.paper import (
    ESKF_PRE_VMPC,
    ESKF_VMPC,
    HEADLINE_TUNING,
    IBVS,
    IBVS_MPC,
    NOISE_LEVELS,
    SIM_CASES,
    label,
    probe_methods,
    real_methods,
)
from vs_lib.study.records import aggregate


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
    agg = aggregate(records)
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
    """The paper's claims (a)-(e) checked against ``records`` (a list of :mod:`vs_lib.study.sweeps` records).

    Every condition reads the paper's rows: the noise on the state measurement
    and the ESKF tuning ``tuning`` (the rows' labels, :func:`label`).
    """
    agg = aggregate(records)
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
    agg = aggregate(records)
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
