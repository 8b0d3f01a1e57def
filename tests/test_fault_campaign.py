"""The fault campaign (``python -m vs_lib faults``): its runs, its fault injection, its table, and the quick campaign."""

from __future__ import annotations

import json
import math
import os

import numpy as np
import pytest

from vs_lib.__main__ import main as cli
from vs_lib.controllers.ocp import SolveStats
from vs_lib.study import faults as F


def test_the_campaign_has_fifteen_kinds_of_fault_and_over_two_hundred_runs():
    kinds = [f for f in F.FAULTS if f.key != "none"]
    assert len(kinds) >= 15
    full = F.campaign_runs()
    assert len(full) >= 200
    assert len(F.campaign_runs(quick=True)) == len(full) // 4
    for f, c, _ in full:                     # solver faults only where there is a solver
        assert f.solver is None or c in F.MPC_CONTROLLERS
    assert {c for _, c, _ in full} == set(F.CONTROLLERS)


def test_campaign_arguments_are_checked():
    with pytest.raises(ValueError, match="faults must be names of"):
        F.campaign_runs(faults=["no-such-fault"])
    with pytest.raises(ValueError, match="controllers must be among"):
        F.campaign_runs(controllers=["pid"])
    with pytest.raises(ValueError, match="seeds must be an integer >= 1, got 0"):
        F.campaign_runs(seeds=0)
    with pytest.raises(ValueError, match="jobs must be None or an integer >= 1"):
        F.run_campaign(jobs=0, faults=["none"], controllers=["ibvs"])
    with pytest.raises(ValueError, match="kind must be one of"):
        F.FaultySolver(object(), "slow", 0, 1, np.random.default_rng(0))


class _Ocp:
    u_lb, u_ub = np.array([-1.0, 0.0]), np.array([1.0, 10.0])

    def __init__(self):
        self.solved = 0

    def solve(self, x0, p, u_guess=None):
        self.solved += 1
        return np.array([0.5, 5.0]), SolveStats(time_ms=1.0, iterations=1, status="ok", success=True, cost=1.0)

    def trajectory(self):
        return None, np.zeros((3, 2))


@pytest.mark.parametrize("kind", F.SOLVER_FAULTS)
def test_the_faulty_solver_misbehaves_only_in_its_window(kind):
    ocp = _Ocp()
    fs = F.FaultySolver(ocp, kind, first_call=2, n_calls=2, rng=np.random.default_rng(0), late_s=0.001)
    outs = []
    for _ in range(6):
        try:
            outs.append(fs.solve(np.zeros(2), np.zeros(1)))
        except RuntimeError as exc:
            outs.append(exc)
    for k in (0, 1, 4, 5):
        assert np.array_equal(outs[k][0], [0.5, 5.0])
    bad = outs[2:4]
    if kind == "raise":
        assert all(isinstance(b, RuntimeError) for b in bad)
    elif kind == "nan":
        assert all(np.all(np.isnan(b[0])) and b[1].success for b in bad)
    elif kind == "garbage":
        assert all(b[1].success for b in bad)
        assert any(np.any(b[0] < ocp.u_lb) or np.any(b[0] > ocp.u_ub) for b in bad)
    else:
        assert all(np.array_equal(b[0], [0.5, 5.0]) for b in bad)
    assert fs.n_faulty == 2
    assert fs.trajectory()[1].shape == (3, 2)        # everything else passes through


def _rec(fault, outcome, reason=None, holdable=True, off=0.0, ok_off=False):
    return {"fault": fault, "controller": "ibvs", "seed": 0, "holdable": holdable, "outcome": outcome,
            "failure_reason": reason, "off_pipe_s": off, "success_off_pipe": ok_off, "failsafe_holds": 1,
            "sim_time_s": 1.0, "wall_time_s": 1.0, "error": "TypeError: x" if outcome == F.EXCEPTION else None}


def test_the_table_counts_each_outcome():
    recs = [_rec("a", F.SUCCESS), _rec("a", F.CRASHED, "crash (ground)"), _rec("b", F.EXCEPTION),
            _rec("b", F.NAMED_FAILURE, "failsafe: x"), _rec("b", F.NAMED_FAILURE, "failsafe: x"),
            _rec("c", F.CRASHED, "crash (ground)", holdable=False), _rec("c", F.SUCCESS, ok_off=True)]
    table = F.campaign_table(recs)
    assert "| a | yes | 2 | 0 | 1 | 0 | 1 | 0 | crash (ground) |" in table
    assert "| b | yes | 3 | 1 | 0 | 2 | 0 | 0 | failsafe: x |" in table
    assert "| c | no | 2 | 0 | 1 | 0 | 1 | 1 | crash (ground) |" in table
    assert "| **all** |  | 7 | 1 | 2 | 2 | 2 | 1 |" in table
    fig = F.campaign_figures(recs)
    assert fig == {"runs": 7, "exceptions": 1, "crashes_holdable": 1, "crashes": 2, "successes_off_pipe": 1}


def test_a_bad_out_is_a_one_line_error(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("x")
    assert cli(["faults", "--quick", "--out", str(f)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "--out must be a directory" in err


def test_the_quick_campaign_meets_the_figures(tmp_path):
    """64 runs: no exception escapes the runner, no crash where holding is possible, no success with
    more than 1 s off the pipe; the report and the records are written."""
    rc = F.main(quick=True, out_dir=str(tmp_path))
    text = (tmp_path / "faults.md").read_text()
    with open(tmp_path / "faults.json") as fh:
        recs = json.load(fh)["records"]
    assert len(recs) == len(F.campaign_runs(quick=True))
    assert "Exceptions escaping the runner: 0." in text, text
    assert rc == 0, text
    assert all(r["outcome"] in F.OUTCOMES for r in recs)
    named = [r for r in recs if r["outcome"] == F.NAMED_FAILURE]
    assert all(r["failure_reason"] for r in named)
    # a dead camera from the start is a named give-up of the failsafe for every controller
    dead = [r for r in recs if r["fault"] == "camera-dead-start"]
    assert dead and all(r["failure_reason"].startswith("failsafe: no usable frame") for r in dead)
    assert not any(os.path.basename(p).endswith(".tmp") for p in os.listdir(tmp_path))
    assert all(math.isfinite(r["wall_time_s"]) for r in recs)
