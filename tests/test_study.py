"""The paper's study: the run list, the verdict logic on synthetic records, and the quick study end to end."""

from __future__ import annotations

import json
import math
import os

import pytest

from vs_lib import study
from vs_lib.__main__ import main
from vs_lib.sensing.sensors import MeasurementNoise
from vs_lib.sim import scenarios


def test_paper_real_cases():
    for case in study.REAL_CASES:
        sc = scenarios.paper_real(case)
        assert sc.vehicle.mass == 0.044 and sc.pipeline.D == 0.2 and sc.v_hd == 0.3
        assert sc.camera.width == 756 and sc.camera_sensor.rate_hz < 15.0
        assert sc.camera_sensor.p_outlier > 0 and sc.camera_sensor.p_dropout > 0
    assert type(scenarios.paper_real("SP-W").wind).__name__ == "FanJetParams"
    assert scenarios.paper_real("BP").pipeline.name == "cf_bend"
    with pytest.raises(ValueError, match="case must be one of"):
        scenarios.paper_real("SP-X")


def test_the_study_lists_every_method_and_case():
    specs = study.paper_study(study.StudyConfig(seeds=2))
    cells = {(sp.case, sp.method.label) for sp in specs}
    for case in study.SIM_CASES:
        for m in study.SIM_METHODS:
            assert (case, m) in cells
    for m in study.PROBE_METHODS:
        assert ("wind", m) in cells
    for case in study.REAL_CASES:
        for m in study.REAL_METHODS:
            assert (case, m) in cells
    assert len(specs) == 2 * len(cells)
    # Table III as the paper applied it
    w = {(sp.case, sp.method.label): sp.method.weights for sp in specs}
    vmpc, pre = (study.label(m, 0.001, "authors") for m in (study.ESKF_VMPC, study.ESKF_PRE_VMPC))
    assert vmpc == "ESKF-VMPC(0.001) [authors]"
    assert w[("wind-free", vmpc)] == "aggressive" and w[("wind", vmpc)] == "conservative"
    assert w[("wind", pre)] == "aggressive" and w[("wind", "IBVS-MPC")] == "conservative"
    # noise only on the ESKF methods, on the state measurement (the paper's placement), none added on chi
    noise = {(sp.case, sp.method.label): sp.scenario.added_noise for sp in specs}
    assert noise[("wind", "IBVS")].sigma2 == 0.0
    assert noise[("wind", study.label(study.ESKF_VMPC, 0.01, "authors"))] == MeasurementNoise(0.01, "state")
    assert all(sp.scenario.sensor_params()[1].sigma2_chi == 0.0 for sp in specs if sp.case in study.SIM_CASES)
    # the headline tuning on every ESKF row, the sigma^2 = 0 rows flown
    assert {sp.method.eskf_tuning for sp in specs if sp.method.controller.startswith("eskf")} == {"authors"}
    assert ("wind", study.label(study.ESKF_PRE_VMPC, 0.0, "authors")) not in cells      # floors: extended only
    floors = {(sp.case, sp.method.label) for sp in study.paper_study(study.StudyConfig(seeds=1, noise_free_rows=True))}
    assert {(c, m) for c in study.SIM_CASES for m in study.sim_methods(noise_free=True)} <= floors
    same = study.paper_study(study.StudyConfig(seeds=1, weights="conservative", noise_for_all=True))
    assert all(sp.method.weights == "conservative" for sp in same if sp.case in study.SIM_CASES
               and sp.method.weights and study.AGGRESSIVE_TAG not in sp.method.label)
    assert any(sp.method.label == "IBVS(0.001)" and sp.scenario.added_noise.sigma2 == 0.001 for sp in same)


def test_the_extended_study_adds_robustness_rows_and_tunings():
    base = study.paper_study(study.StudyConfig(seeds=1))
    ext = study.paper_study(study.StudyConfig(seeds=1, extended=True))
    base_cells = {(sp.case, sp.method.label) for sp in base}
    ext_specs = {(sp.case, sp.method.label): sp for sp in ext}
    assert base_cells < set(ext_specs)
    assert ("wind-free", study.label(study.ESKF_VMPC, 0.0, "authors")) in ext_specs
    for case in study.SIM_CASES:
        for m in (study.ESKF_VMPC, study.ESKF_PRE_VMPC):
            for s2 in study.NOISE_LEVELS:
                sp = ext_specs[(case, study.label(m, s2, "authors", "state+chi"))]
                assert sp.scenario.sensor_params()[1].sigma2_chi == s2      # noise on chi too
                assert sp.scenario.sensor_params()[0].sigma_v == pytest.approx(s2 ** 0.5)
            for s2 in (0.0,) + study.NOISE_LEVELS:
                assert ext_specs[(case, study.label(m, s2, "as-printed"))].method.eskf_tuning == "as-printed"
        assert (case, study.label(study.ESKF_PRE_VMPC, 0.001, "step-scaled")) in ext_specs
        # the frames-only filter steps once per frame: step-scaled is as-printed there, not flown twice
        assert (case, study.label(study.ESKF_VMPC, 0.001, "step-scaled")) not in ext_specs
    for case in study.REAL_CASES:
        assert (case, study.label(study.ESKF_PRE_VMPC, tuning="step-scaled")) in ext_specs
    # traces (figures) only for the paper's noisy rows
    assert all(study.is_paper_row(sp.method, study.StudyConfig()) and sp.method.sigma2 != 0.0
               for sp in ext if sp.keep_trace)


def test_bad_study_config():
    with pytest.raises(ValueError, match="seeds must be None or an integer >= 1"):
        study.StudyConfig(seeds=0)
    with pytest.raises(ValueError, match="weights must be one of"):
        study.StudyConfig(weights="bold")


def _rec(case, method, seed, ok, th=0.01, r=0.01):
    return {"case": case, "method": method, "seed": seed, "success": ok, "rmse_theta": th, "rmse_r": r,
            "failure_reason": None if ok else "crash"}


VMPC = {s2: study.label(study.ESKF_VMPC, s2, "authors") for s2 in (0.0, 0.001, 0.01)}
PRE = {s2: study.label(study.ESKF_PRE_VMPC, s2, "authors") for s2 in (0.0, 0.001, 0.01)}
REAL_VMPC, REAL_PRE = study.REAL_METHODS


def _paper_like(pre_best=True, baselines_fail=True):
    """Synthetic records that behave as the paper says (or not)."""
    recs = []
    for case in study.SIM_CASES:
        for s in range(2):
            wind = case == "wind"
            recs.append(_rec(case, "IBVS", s, not (wind and baselines_fail), 0.05, 0.05))
            recs.append(_rec(case, "IBVS-MPC", s, not (wind and baselines_fail), 0.04, 0.04))
            recs.append(_rec(case, VMPC[0.001], s, True, 0.03, 0.03))
            recs.append(_rec(case, VMPC[0.01], s, True, 0.045, 0.06))
            pre = 0.01 if pre_best else 0.035
            recs.append(_rec(case, PRE[0.001], s, True, pre, pre))
            recs.append(_rec(case, PRE[0.01], s, True, pre * 1.05, pre * 1.02))
        if case == "wind":
            for s in range(2):
                recs.append(_rec(case, study.PROBE_METHODS[0], s, not baselines_fail))
                recs.append(_rec(case, study.PROBE_METHODS[1], s, not baselines_fail))
    for s in range(2):
        recs.append(_rec("SP-NW", REAL_VMPC, s, True, 0.04, 0.06))
        recs.append(_rec("SP-NW", REAL_PRE, s, True, 0.02, 0.02))
        for case in ("SP-W", "BP"):
            recs.append(_rec(case, REAL_VMPC, s, not baselines_fail))
            recs.append(_rec(case, REAL_PRE, s, True))
    return recs


def _decoys(recs):
    """Rows the claims must not read: the robustness placement and another tuning, built to flip every verdict."""
    out = []
    for r in recs:
        for tag_noise, tun in (("state+chi", "authors"), ("state", "as-printed")):
            m = r["method"]
            if "[authors" not in m:
                continue
            base, s2 = m.split(" [")[0], None
            if "(" in base:
                base, s2 = base[:-1].split("(")
                s2 = float(s2)
            if tag_noise == "state+chi" and not s2:
                continue                      # no added noise to place
            lab = study.label(base, s2, tun, tag_noise, probe=study.AGGRESSIVE_TAG in m)
            out.append(dict(r, method=lab, success=not r["success"], rmse_theta=r["rmse_theta"] * 50,
                            rmse_r=r["rmse_r"] * 50, failure_reason=None if not r["success"] else "crash"))
    return out


def test_the_claims_read_the_paper_rows_only():
    """Decoy rows (noise on chi, another tuning) that would flip every verdict leave the verdicts as they are."""
    recs = _paper_like()
    decoys = _decoys(recs)
    assert len(decoys) > 20 and not ({d["method"] for d in decoys} & {r["method"] for r in recs})
    assert {c.key: c.verdict for c in study.claims(recs + decoys)} == dict.fromkeys("abcde", "reproduced")
    # the conditions name the rows they read
    cl = {c.key: c for c in study.claims(recs + decoys)}
    assert all("[authors]" in c.text for c in cl["a"].conditions)
    # asked for the other tuning, the claims read the decoys (labelled as-printed) instead
    flipped = {c.key: c.verdict for c in study.claims(recs + decoys, tuning="as-printed")}
    assert flipped["b"] != "reproduced" and flipped["e"] != "reproduced"


def test_claim_c_in_numbers():
    """Floor, ratio and noise-to-floor of synthetic rows built from the quadrature model."""
    recs = []
    floor, x = 0.02, 0.5                      # noise-driven RMS at 0.001 is half the floor
    for case in study.SIM_CASES:
        for lab in (VMPC, PRE):
            for s2 in (0.0, 0.001, 0.01):
                rm = floor * (1 + x ** 2 * s2 / 0.001) ** 0.5
                recs.append(_rec(case, lab[s2], 0, True, rm, rm))
    rows = study.noise_sensitivity(recs)
    assert len(rows) == 8
    for r in rows:
        assert r.rmse[0] == pytest.approx(floor)
        assert r.x_lo == pytest.approx(x) and r.x_hi == pytest.approx(x * 10 ** 0.5)
        assert r.ratio == pytest.approx(((1 + 10 * x ** 2) / (1 + x ** 2)) ** 0.5)
    # the paper's percentages: +1.43 % needs x ~ 0.056, +87.57 % needs x^2 ~ 0.39; a fall fits no x
    assert study.implied_noise_to_floor(1.43) == pytest.approx(0.0567, abs=5e-4)
    assert study.implied_noise_to_floor(87.57) ** 2 == pytest.approx(0.389, abs=2e-3)
    assert math.isnan(study.implied_noise_to_floor(-4.13))
    # the ratio of 10x variance back from x: implied_noise_to_floor inverts the model
    g = ((1 + 10 * 0.3 ** 2) / (1 + 0.3 ** 2)) ** 0.5
    assert study.implied_noise_to_floor(100 * (g - 1)) == pytest.approx(0.3)
    assert "| wind | ESKF-PRE-VMPC | r |" in study.noise_sensitivity_markdown(rows)
    # claim (c)'s text carries x when the floor was flown
    c = next(c for c in study.claims(recs) if c.key == "c")
    assert all("x = 0.50 at 0.001" in cond.measured for cond in c.conditions)


def test_verdicts_follow_the_numbers():
    good = {c.key: c.verdict for c in study.claims(_paper_like())}
    assert good == dict.fromkeys("abcde", "reproduced")
    bad = {c.key: c for c in study.claims(_paper_like(pre_best=False, baselines_fail=False))}
    assert bad["b"].verdict == "partially reproduced"       # ESKF methods complete, baselines too
    assert bad["d"].verdict == "partially reproduced"
    assert bad["a"].verdict == "not reproduced"             # ESKF-VMPC(0.001) has 0.03 < 0.035
    assert not any(c.holds for c in bad["a"].conditions)
    # one seed of a method failing makes it "not complete"
    recs = _paper_like()
    recs.append(_rec("wind", PRE[0.001], 2, False))
    cl = {c.key: c for c in study.claims(recs)}
    assert cl["b"].verdict == "partially reproduced"
    failed = [c for c in cl["b"].conditions if not c.holds]
    assert len(failed) == 1 and "2/3 completed" in failed[0].measured
    # a run off the pipe counts as not completed, with its reason in the numbers
    recs = _paper_like()
    recs.append(dict(_rec("wind", PRE[0.01], 2, False), failure_reason="off the pipe"))
    cond = next(c for c in study.claims(recs)[1].conditions if PRE[0.01] in c.text)
    assert not cond.holds and "off the pipe" in cond.measured
    assert study.Claim("z", "nothing", ()).verdict == "not tested"


def test_quick_study_end_to_end_writes_every_file(tmp_path):
    out = tmp_path / "res"
    rc = main(["reproduce", "--quick", "--segments", "1", "--jobs", "2", "--out", str(out)])
    assert rc == 0
    for f in ("results.json", "results.csv", "results.md"):
        assert (out / f).stat().st_size > 0
    doc = json.loads((out / "results.json").read_text())
    recs = doc["records"]
    cells = {(r["case"], r["method"]) for r in recs}
    assert len(recs) == len(cells) == len(study.paper_study(study.StudyConfig(quick=True, quick_segments=1)))
    assert all(math.isfinite(r["time_off_pipe_s"]) and r["max_lateral_m"] >= 0 for r in recs)
    assert {r["noise"] for r in recs} == {"state"}
    assert {c for c, _ in cells} == set(study.SIM_CASES + study.REAL_CASES)
    assert [c["key"] for c in doc["meta"]["claims"]] == list("abcde")
    assert all(c["verdict"] in ("reproduced", "partially reproduced", "not reproduced")
               for c in doc["meta"]["claims"])
    md = (out / "results.md").read_text()
    assert "quick mode" in md and md.count("**(") == 5
    assert "|lateral| <= D/2" in md and "## Claim (c) in numbers" in md and "PRE / VMPC" in md
    sens = doc["meta"]["noise_sensitivity"]        # no sigma^2 = 0 floors in the default: their RMSE is null
    assert len(sens) == 8 and all(x["rmse"][0] is None and x["x_lo"] is None for x in sens)
    figs = ["rmse_sim.png", "rmse_small_vehicle.png", "solve_times.png"]
    figs += [f"{k}_{c}.png" for c in ("wind_free", "wind", "sp_nw", "sp_w", "bp") for k in ("features", "paths")]
    for f in figs:
        assert os.path.getsize(out / "figures" / f) > 10_000, f
        assert f"figures/{f}" in md
    # every failed run is in the failed-runs table
    n_failed = sum(not r["success"] for r in recs)
    assert md.split("## Failed runs")[1].split("##")[0].count("\n| ") == (n_failed + 1 if n_failed else 0)
