"""Sweeps: records of every run (failed ones too), determinism, joblib against Dask, tables and files."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest

from vs_lib import controllers, study
from vs_lib.controllers import make_controller
from vs_lib.sim import scenarios
from vs_lib.vehicle.commands import VelocityCommand
from vs_lib.world.pipeline import Pipeline


@pytest.fixture(scope="module")
def short():
    """A short straight pipe with the paper's wind: a few seconds per run."""
    return scenarios.paper_sim(wind=True, pipeline=Pipeline.straight(8.0, 1.5))


def _methods():
    return [study.Method("IBVS", "ibvs"), study.Method("ESKF-VMPC(0.01)", "eskf-vmpc", "aggressive", 0.01)]


def test_method_validation():
    with pytest.raises(ValueError, match="Method.controller must be one of"):
        study.Method("x", "pid")
    with pytest.raises(ValueError, match="applies to the MPC controllers only"):
        study.Method("x", "ibvs", "aggressive")
    with pytest.raises(ValueError, match="Method.weights must be None or one of"):
        study.Method("x", "eskf-vmpc", "bold")
    with pytest.raises(ValueError, match="sigma2 must be None or a variance >= 0"):
        study.Method("x", "eskf-vmpc", None, -0.1)
    with pytest.raises(ValueError, match="seed must be an integer >= 0"):
        study.RunSpec("c", study.Method("x", "ibvs"), -1, None)


def test_with_noise_follows_the_placement(short):
    sc = study.with_noise(short, 0.01)                     # the paper's: the state measurement only
    state, camera = sc.sensor_params()
    assert camera.sigma2_chi == 0.0
    assert state.sigma_v == pytest.approx(0.1) and state.sigma_psi == pytest.approx(0.1)
    assert state.sigma_omega == 0.0 and state.sigma_p == 0.0
    state, camera = study.with_noise(short, 0.01, "state+chi").sensor_params()
    assert camera.sigma2_chi == 0.01 and state.sigma_psi == pytest.approx(0.1)
    assert study.with_noise(short, None) is short
    assert study.spec("c", _methods()[1], 0, short).scenario.added_noise.sigma2 == 0.01
    assert study.spec("c", _methods()[0], 0, short).scenario.added_noise.sigma2 == 0.0
    robust = study.Method("x", "eskf-vmpc", None, 0.001, noise="state+chi")
    assert study.spec("c", robust, 0, short).scenario.sensor_params()[1].sigma2_chi == 0.001
    with pytest.raises(ValueError, match="placement must be one of"):
        study.with_noise(short, 0.01, "chi")
    with pytest.raises(ValueError, match="Method.noise must be one of"):
        study.Method("x", "ibvs", noise="everywhere")


def test_method_eskf_tuning_builds_the_preset(short):
    from vs_lib.estimation.eskf import ESKFParams

    pre = study.Method("p", "eskf-pre-vmpc", "aggressive", 0.001, eskf_tuning="authors")
    assert make_controller(pre.controller_spec(short)).estimator.params == ESKFParams.authors()
    scaled = study.Method("p", "eskf-pre-vmpc", None, eskf_tuning="step-scaled")
    f = (1 / short.state_sensor.rate_hz) * short.camera_sensor.rate_hz
    assert make_controller(scaled.controller_spec(short)).estimator.params.S_k[0] == pytest.approx(0.001 * f)
    # the frames-only filter steps once per frame: step-scaled is the as-printed tuning there
    frames = study.Method("v", "eskf-vmpc", None, eskf_tuning="step-scaled")
    assert make_controller(frames.controller_spec(short)).estimator.params == ESKFParams.as_printed()
    assert make_controller(study.Method("v", "eskf-vmpc").controller_spec()).estimator.params == ESKFParams()
    # the presets that do not depend on the rates need no scenario
    real = make_controller(study.Method("p", "eskf-pre-vmpc", "real", eskf_tuning="authors").controller_spec())
    assert real.estimator.params == ESKFParams.authors()
    with pytest.raises(ValueError, match="needs the scenario"):
        make_controller(scaled.controller_spec())
    with pytest.raises(ValueError, match="eskf_tuning applies to the ESKF controllers only"):
        study.Method("x", "ibvs-mpc", eskf_tuning="authors")
    with pytest.raises(ValueError, match="eskf_tuning must be None or one of"):
        study.Method("x", "eskf-vmpc", eskf_tuning="bold")


def test_a_seed_is_deterministic_and_seeds_differ(short):
    m = _methods()[1]
    a = study.run_one(study.spec("wind", m, 4, short)).record
    b = study.run_one(study.spec("wind", m, 4, short)).record
    c = study.run_one(study.spec("wind", m, 5, short)).record
    assert study.comparable(a) == study.comparable(b)
    assert a["rmse_r"] != c["rmse_r"]          # noise and gusts come from the seed


class _Raises:
    def reset(self, scenario):
        pass

    def update(self, t, meas, image):
        if t > 0.5:
            raise RuntimeError("controller bug on purpose")
        return VelocityCommand(v=np.zeros(3), yaw_rate=0.0)


def test_failed_runs_are_reported_never_dropped(short):
    controllers.register("test-raises", lambda spec: _Raises())
    specs = [study.spec("wind", study.Method("hover", "hover"), 0, short.replace(t_max=20.0)),
             study.spec("wind", study.Method("raises", "test-raises"), 0, short),
             study.spec("wind", study.Method("IBVS", "ibvs"), 0, short.replace(t_max=2.0))]
    out = study.run_sweep(specs, jobs=1, progress=False)
    recs = [o.record for o in out]
    assert len(recs) == 3
    assert [r["method"] for r in recs] == ["hover", "raises", "IBVS"]
    assert not any(r["success"] for r in recs)
    assert recs[0]["failure_reason"] in ("crash (below ground)", "crash (below pipe top)", "left the pipe", "off the pipe",
                                         "pipe lost"), recs[0]
    assert recs[1]["failure_reason"] == "controller error: RuntimeError: controller bug on purpose"
    assert recs[2]["failure_reason"] == "time out"
    table = study.markdown_table(recs)
    assert table.count("--") >= 6 and "0/1" in table


def test_records_round_trip_through_json_and_csv(short, tmp_path):
    out = study.run_sweep([study.spec("wind", m, 0, short) for m in _methods()], jobs=1, progress=False)
    recs = [o.record for o in out]
    assert set(recs[0]) == set(study.RECORD_FIELDS)
    study.save_json(recs, tmp_path / "r.json", {"note": "x"})
    back, meta = study.load_json(tmp_path / "r.json")
    assert meta == {"note": "x"}
    for r, b in zip(recs, back):
        for k, v in r.items():
            if isinstance(v, float) and math.isnan(v):
                assert math.isnan(b[k])
            else:
                assert b[k] == v, k
    study.save_csv(recs, tmp_path / "r.csv")
    with open(tmp_path / "r.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 2 and list(rows[0]) == list(study.RECORD_FIELDS)


def test_parallel_joblib_equals_serial(short):
    specs = [study.spec("wind", m, s, short) for m in _methods() for s in (0, 1)]
    serial = [study.comparable(o.record) for o in study.run_sweep(specs, jobs=1, progress=False)]
    par = [study.comparable(o.record) for o in study.run_sweep(specs, jobs=2, progress=False)]
    assert serial == par


def test_dask_local_cluster_gives_the_same_records_as_joblib(short):
    distributed = pytest.importorskip("distributed")
    specs = [study.spec("wind", m, s, short) for m in _methods() for s in (0, 1)]
    jl = [study.comparable(o.record) for o in study.run_sweep(specs, jobs=2, progress=False)]
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cl, \
            distributed.Client(cl) as client:
        dk = [study.comparable(o.record) for o in study.run_sweep(specs, client=client, progress=False)]
    assert dk == jl


def test_aggregate_and_table_from_synthetic_records():
    def rec(case, method, seed, ok, th, r):
        return {"case": case, "method": method, "seed": seed, "success": ok, "rmse_theta": th, "rmse_r": r,
                "failure_reason": None if ok else "crash"}
    recs = [rec("A", "m1", 0, True, 0.01, 0.02), rec("A", "m1", 1, True, 0.03, 0.04),
            rec("A", "m2", 0, False, 0.5, 0.5), rec("A", "m2", 1, True, 0.02, 0.01)]
    agg = study.aggregate(recs)
    s1, s2 = agg[("A", "m1")], agg[("A", "m2")]
    assert (s1.n, s1.n_success) == (2, 2) and s1.theta_mean == pytest.approx(0.02)
    assert s1.theta_std == pytest.approx(0.01) and s1.r_mean == pytest.approx(0.03)
    assert (s2.n, s2.n_success, s2.success_rate) == (2, 1, 0.5)
    assert s2.theta_mean == pytest.approx(0.02)            # the failed seed does not enter the mean
    assert s2.failures == ("crash",)
    lines = study.markdown_table(recs).splitlines()
    assert lines[2] == "| m1 | 2.00 ± 1.00 | 3.00 ± 1.00 | 2/2 |"
    assert lines[3] == "| m2 | 2.00 ± 0.00 | 1.00 ± 0.00 | 1/2 |"


def test_progress_bar_counts_runs_and_failures(capsys, short):
    study.run_sweep([study.spec("wind", study.Method("IBVS", "ibvs"), 0, short.replace(t_max=1.0))], jobs=1)
    err = capsys.readouterr().err
    assert "1/1 runs, 1 failed" in err


def test_bad_sweep_arguments():
    with pytest.raises(ValueError, match="specs\\[0\\] must be a RunSpec"):
        study.run_sweep(["x"])
    with pytest.raises(ValueError, match="jobs must be None or an integer >= 1"):
        study.run_sweep([], jobs=0)
