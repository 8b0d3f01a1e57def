"""The paper's study: the run list, the verdict logic on synthetic records, and the quick study end to end."""

from __future__ import annotations

import json
import os

import pytest

from vs_lib import scenarios, study
from vs_lib.__main__ import main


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
    assert w[("wind-free", "ESKF-VMPC(0.001)")] == "aggressive" and w[("wind", "ESKF-VMPC(0.001)")] == "conservative"
    assert w[("wind", "ESKF-PRE-VMPC(0.01)")] == "aggressive" and w[("wind", "IBVS-MPC")] == "conservative"
    # noise only on the ESKF methods
    noise = {(sp.case, sp.method.label): sp.scenario.camera_sensor.sigma2_chi for sp in specs}
    assert noise[("wind", "IBVS")] == 0.0 and noise[("wind", "ESKF-VMPC(0.01)")] == 0.01
    same = study.paper_study(study.StudyConfig(seeds=1, weights="conservative", noise_for_all=True))
    assert all(sp.method.weights == "conservative" for sp in same if sp.case in study.SIM_CASES
               and sp.method.weights and study.PROBE not in sp.method.label)
    assert any(sp.method.label == "IBVS(0.001)" and sp.scenario.camera_sensor.sigma2_chi == 0.001 for sp in same)


def test_bad_study_config():
    with pytest.raises(ValueError, match="seeds must be None or an integer >= 1"):
        study.StudyConfig(seeds=0)
    with pytest.raises(ValueError, match="weights must be one of"):
        study.StudyConfig(weights="bold")


def _rec(case, method, seed, ok, th=0.01, r=0.01):
    return {"case": case, "method": method, "seed": seed, "success": ok, "rmse_theta": th, "rmse_r": r,
            "failure_reason": None if ok else "crash"}


def _paper_like(pre_best=True, baselines_fail=True):
    """Synthetic records that behave as the paper says (or not)."""
    recs = []
    for case in study.SIM_CASES:
        for s in range(2):
            wind = case == "wind"
            recs.append(_rec(case, "IBVS", s, not (wind and baselines_fail), 0.05, 0.05))
            recs.append(_rec(case, "IBVS-MPC", s, not (wind and baselines_fail), 0.04, 0.04))
            recs.append(_rec(case, "ESKF-VMPC(0.001)", s, True, 0.03, 0.03))
            recs.append(_rec(case, "ESKF-VMPC(0.01)", s, True, 0.045, 0.06))
            pre = 0.01 if pre_best else 0.035
            recs.append(_rec(case, "ESKF-PRE-VMPC(0.001)", s, True, pre, pre))
            recs.append(_rec(case, "ESKF-PRE-VMPC(0.01)", s, True, pre * 1.05, pre * 1.02))
        if case == "wind":
            for s in range(2):
                recs.append(_rec(case, study.PROBE_METHODS[0], s, not baselines_fail))
                recs.append(_rec(case, study.PROBE_METHODS[1], s, not baselines_fail))
    for s in range(2):
        recs.append(_rec("SP-NW", "ESKF-VMPC", s, True, 0.04, 0.06))
        recs.append(_rec("SP-NW", "ESKF-PRE-VMPC", s, True, 0.02, 0.02))
        for case in ("SP-W", "BP"):
            recs.append(_rec(case, "ESKF-VMPC", s, not baselines_fail))
            recs.append(_rec(case, "ESKF-PRE-VMPC", s, True))
    return recs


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
    recs.append(_rec("wind", "ESKF-PRE-VMPC(0.001)", 2, False))
    cl = {c.key: c for c in study.claims(recs)}
    assert cl["b"].verdict == "partially reproduced"
    failed = [c for c in cl["b"].conditions if not c.holds]
    assert len(failed) == 1 and "2/3 completed" in failed[0].measured
    assert study.Claim("z", "nothing", ()).verdict == "not tested"


def test_quick_study_end_to_end_writes_every_file(tmp_path):
    out = tmp_path / "res"
    rc = main(["reproduce", "--quick", "--jobs", "2", "--out", str(out)])
    assert rc == 0
    for f in ("results.json", "results.csv", "results.md"):
        assert (out / f).stat().st_size > 0
    doc = json.loads((out / "results.json").read_text())
    recs = doc["records"]
    cells = {(r["case"], r["method"]) for r in recs}
    assert len(recs) == len(cells) == len(study.paper_study(study.StudyConfig(quick=True)))
    assert {c for c, _ in cells} == set(study.SIM_CASES + study.REAL_CASES)
    assert [c["key"] for c in doc["meta"]["claims"]] == list("abcde")
    assert all(c["verdict"] in ("reproduced", "partially reproduced", "not reproduced")
               for c in doc["meta"]["claims"])
    md = (out / "results.md").read_text()
    assert "quick mode" in md and md.count("**(") == 5
    figs = ["rmse_sim.png", "rmse_small_vehicle.png", "solve_times.png"]
    figs += [f"{k}_{c}.png" for c in ("wind_free", "wind", "sp_nw", "sp_w", "bp") for k in ("features", "paths")]
    for f in figs:
        assert os.path.getsize(out / "figures" / f) > 10_000, f
        assert f"figures/{f}" in md
    # every failed run is in the failed-runs table
    n_failed = sum(not r["success"] for r in recs)
    assert md.split("## Failed runs")[1].split("##")[0].count("\n| ") == (n_failed + 1 if n_failed else 0)
