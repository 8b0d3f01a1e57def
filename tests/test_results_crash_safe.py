"""A crash-safe ``reproduce``: the run log, resuming, atomic files, figure errors, refusals and one-line errors.

Every study here is a tiny part of the quick study (``specs_filter``): three
runs cut to one second of flight, so each ``reproduce`` takes a few seconds.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import subprocess
import sys
import time

import numpy as np
import pytest

import vs_lib.__main__ as cli
from vs_lib import study
from vs_lib.study import records, reproduction, sweeps
from vs_lib.study.reproduction import ResumeError, StudyInterrupted, reproduce

CONFIG = study.StudyConfig(quick=True, quick_segments=1)

#: The runs of the tiny study: (case, method label).
RUNS = (("wind-free", "IBVS"), ("wind-free", "IBVS-MPC"), ("wind", "IBVS"))


def tiny(specs, runs=RUNS):
    """The runs of ``runs`` (in the study's order), each cut to 1 s of flight."""
    return [dataclasses.replace(sp, scenario=sp.scenario.replace(t_max=1.0)) for sp in specs
            if (sp.case, sp.method.label) in runs]


def one_run(specs):
    return tiny(specs, RUNS[:1])


class Capture:
    """A figures function that draws nothing and keeps what it was given."""

    def __init__(self):
        self.specs, self.outputs = None, None

    def __call__(self, out_dir, specs, outputs):
        self.specs, self.outputs = list(specs), list(outputs)
        return []


def norm(recs):
    """Records without their timing fields, NaN as None (NaN != NaN)."""
    return [{k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in records.comparable(r).items()}
            for r in recs]


def log_lines(out):
    return (out / reproduction.RECORD_LOG).read_text().splitlines()


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    """The tiny study flown in one go, its figure inputs captured."""
    out = tmp_path_factory.mktemp("full")
    cap = Capture()
    res = reproduce(out, CONFIG, jobs=1, progress=False, figures=cap, specs_filter=tiny)
    return out, res, cap


def test_the_run_log_gets_one_line_per_run_as_the_runs_finish(uninterrupted, tmp_path, monkeypatch):
    out, res, _ = uninterrupted
    lines = log_lines(out)
    header = json.loads(lines[0])
    assert header["vs_lib_study_log"] == records.LOG_FORMAT
    assert header["fingerprint"] == records.fingerprint(CONFIG)
    entries = [json.loads(ln) for ln in lines[1:]]
    assert len(entries) == len(RUNS) == len(res.records)
    specs = tiny(study.paper_study(CONFIG))
    assert sorted((e["key"]["case"], e["key"]["method"], e["key"]["seed"]) for e in entries) == sorted(
        (sp.case, sp.method.label, sp.seed) for sp in specs)
    assert {e["key"]["spec"] for e in entries} == {records.spec_key(sp)["spec"] for sp in specs}
    assert "NaN" not in "".join(lines)                 # NaN is written as null
    # the figure runs carry their solve times and time series
    assert all("solve_ms" in e and "trace" in e for e in entries)
    # while run k flies, the k runs before it are already on disk
    seen = []
    real = sweeps.run_one

    def spy(sp):
        seen.append(len(log_lines(tmp_path)) - 1)
        return real(sp)

    monkeypatch.setattr(sweeps, "run_one", spy)
    reproduce(tmp_path, CONFIG, jobs=1, progress=False, figures=False, specs_filter=tiny)
    assert seen == [0, 1, 2]
    assert len(log_lines(tmp_path)) == 1 + len(RUNS)


def test_an_interrupted_study_resumes_to_the_records_of_an_uninterrupted_one(uninterrupted, tmp_path, monkeypatch):
    full_out, full, full_cap = uninterrupted
    real, calls = sweeps.run_one, []

    def interrupt_on_the_third(sp):
        calls.append(sp)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real(sp)

    monkeypatch.setattr(sweeps, "run_one", interrupt_on_the_third)
    with pytest.raises(StudyInterrupted) as info:
        reproduce(tmp_path, CONFIG, jobs=1, progress=False, figures=Capture(), specs_filter=tiny)
    assert (info.value.done, info.value.total) == (2, 3)
    assert str(info.value) == "interrupted after 2 of 3 runs; rerun with --resume to continue"
    assert len(log_lines(tmp_path)) == 1 + 2
    assert not (tmp_path / "results.json").exists()
    # a process killed in the middle of a line leaves half of it
    with open(tmp_path / reproduction.RECORD_LOG, "a") as fh:
        fh.write('{"key": {"case": "wind", "method": "IBV')
    flown = []
    monkeypatch.setattr(sweeps, "run_one", lambda sp: flown.append(sp) or real(sp))
    cap = Capture()
    res = reproduce(tmp_path, CONFIG, jobs=1, progress=False, figures=cap, specs_filter=tiny, resume=True)
    assert res.resumed == 2 and [sp.method.label for sp in flown] == [calls[2].method.label]   # only the missing run
    assert norm(res.records) == norm(full.records)
    back, meta = study.load_json(tmp_path / "results.json")
    assert norm(back) == norm(study.load_json(full_out / "results.json")[0])
    assert meta["resumed_runs"] == 2 and meta["fingerprint"] == records.fingerprint(CONFIG)
    assert [r["method"] for r in back] == [m for _, m in RUNS]          # in the order of the specs
    md = [ln for ln in (tmp_path / "results.md").read_text().splitlines() if not ln.startswith("Wall time")]
    assert md == [ln for ln in (full_out / "results.md").read_text().splitlines() if not ln.startswith("Wall time")]
    # the half line is gone, the log is whole again
    lines = log_lines(tmp_path)
    assert len(lines) == 1 + 3 and all(json.loads(ln) for ln in lines)
    # the figures are given the recorded runs: their solve times as recorded, the same time series
    assert [sp.method.label for sp in cap.specs] == [sp.method.label for sp in full_cap.specs]
    _, entries, _ = records.read_log(tmp_path / reproduction.RECORD_LOG)
    for sp, a, b in zip(cap.specs, cap.outputs, full_cap.outputs):
        k = records.spec_key(sp)
        logged = records.output_from_line(entries[k["case"], k["method"], k["seed"], k["spec"]])
        np.testing.assert_array_equal(a.solve_ms, logged.solve_ms)
        assert a.solve_ms.size == b.solve_ms.size           # the times themselves time the machine
        assert a.trace is not None and b.trace is not None
        for f in ("t", "chi", "p"):
            np.testing.assert_array_equal(getattr(a.trace, f), getattr(b.trace, f))
        assert a.trace.failure_t == b.trace.failure_t
    # resuming a finished study flies nothing
    again = reproduce(tmp_path, CONFIG, jobs=1, progress=False, figures=False, specs_filter=tiny, resume=True)
    assert again.resumed == 3 and len(flown) == 1 and norm(again.records) == norm(full.records)


def test_a_log_line_gives_back_the_run_bit_for_bit(uninterrupted):
    _, res, _ = uninterrupted
    specs = tiny(study.paper_study(CONFIG))
    for sp, o in zip(specs, res.outputs):
        line = json.loads(json.dumps(records._json_value(records.log_line(sp, o, figure_data=True))))
        back = records.output_from_line(line)
        assert norm([back.record]) == norm([o.record])
        assert back.solve_ms.dtype == np.float32
        np.testing.assert_array_equal(back.solve_ms, o.solve_ms)
        for f in ("t", "chi", "p"):
            np.testing.assert_array_equal(getattr(back.trace, f), getattr(o.trace, f))
        assert "trace" not in records.log_line(sp, o) and "solve_ms" not in records.log_line(sp, o)


def test_a_run_has_the_same_key_in_every_process():
    code = ("import json; from vs_lib import study; from vs_lib.study import records; "
            "c = study.StudyConfig(quick=True, quick_segments=1); "
            "print(json.dumps([[records.spec_key(sp)['spec'] for sp in study.paper_study(c)], records.fingerprint(c)]))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True)
    here = [records.spec_key(sp)["spec"] for sp in study.paper_study(CONFIG)]
    assert json.loads(out.stdout) == [here, records.fingerprint(CONFIG)]
    assert len(set(here)) == len(here)
    first = study.paper_study(CONFIG)[0]
    shorter = tiny([first], [(first.case, first.method.label)])[0]
    assert records.spec_key(shorter)["spec"] != here[0]                # a changed scenario is another run


def test_resume_refuses_the_log_of_another_config(uninterrupted, tmp_path, capsys):
    full_out, _, _ = uninterrupted
    log = (full_out / reproduction.RECORD_LOG).read_text()
    (tmp_path / reproduction.RECORD_LOG).write_text(log)
    other = dataclasses.replace(CONFIG, quick_segments=2)
    with pytest.raises(ResumeError, match="same StudyConfig.*fingerprint"):
        reproduce(tmp_path, other, jobs=1, progress=False, figures=False, specs_filter=tiny, resume=True)
    assert (tmp_path / reproduction.RECORD_LOG).read_text() == log      # untouched
    rc = cli.main(["reproduce", "--quick", "--segments", "2", "--jobs", "1", "--resume", "--out", str(tmp_path)])
    err = capsys.readouterr().err.strip()
    assert rc == 2
    assert len(err.splitlines()) == 1 and "fingerprint" in err and "--force" in err, err
    assert not (tmp_path / "results.json").exists()


def test_a_log_without_a_header_is_not_resumed(tmp_path):
    (tmp_path / reproduction.RECORD_LOG).write_text('{"key": 1, "record": {}}\n{"key": 2, "record": {}}\n')
    with pytest.raises(ResumeError, match="header"):
        reproduce(tmp_path, CONFIG, jobs=1, progress=False, figures=False, specs_filter=one_run, resume=True)


def test_read_log_skips_half_lines_and_garbage(tmp_path):
    path = tmp_path / "log.jsonl"
    head = records.log_header("abc")
    good = {"key": {"case": "c", "method": "m", "seed": 0, "spec": "s"}, "record": {"rmse_r": None}}
    path.write_text("\n".join(json.dumps(x) for x in (head, good)) + "\nnot json\n" + '{"key": {"case"')
    header, entries, skipped = records.read_log(path)
    assert header == head and skipped == 2
    assert list(entries) == [("c", "m", 0, "s")]
    assert math.isnan(records.output_from_line(entries["c", "m", 0, "s"]).record["rmse_r"])


def test_a_non_empty_out_dir_is_refused_unless_resume_or_force(tmp_path, capsys):
    (tmp_path / "results.json").write_text('{"meta": {}, "records": []}')
    (tmp_path / "notes.txt").write_text("mine")
    rc = cli.main(["reproduce", "--quick", "--segments", "1", "--out", str(tmp_path)])
    cap = capsys.readouterr()
    assert rc == 2 and cap.out == ""                   # refused before the study starts
    err = cap.err.strip()
    assert len(err.splitlines()) == 1 and "--resume" in err and "--force" in err and "results.json" in err, err
    with pytest.raises(FileExistsError, match="resume=True.*force=True"):
        reproduce(tmp_path, CONFIG, jobs=1, progress=False, figures=False, specs_filter=one_run)
    with pytest.raises(ValueError, match="exclude each other"):
        reproduce(tmp_path, CONFIG, resume=True, force=True)
    with pytest.raises(SystemExit):
        cli.main(["reproduce", "--resume", "--force", "--out", str(tmp_path)])
    # --force clears the earlier run's files, and only those
    figs = tmp_path / "figures"
    figs.mkdir()
    (figs / "paths_old_case.png").write_bytes(b"old")
    (figs / "my_sketch.png").write_bytes(b"mine")
    (tmp_path / "results.csv.tmp4242").write_text("left by a killed process")
    res = reproduce(tmp_path, CONFIG, jobs=1, progress=False, specs_filter=one_run, force=True)
    assert (tmp_path / "notes.txt").read_text() == "mine" and (figs / "my_sketch.png").read_bytes() == b"mine"
    assert not (figs / "paths_old_case.png").exists() and not (tmp_path / "results.csv.tmp4242").exists()
    assert len(study.load_json(tmp_path / "results.json")[0]) == 1
    drawn = sorted(os.listdir(figs))
    assert "rmse_sim.png" in drawn and "features_wind_free.png" in drawn and not res.figure_errors
    assert not [n for n in drawn + os.listdir(tmp_path) if ".tmp" in n]   # every file renamed into place
    assert all(os.path.getsize(tmp_path / f) > 1000 for f in res.files if f.endswith(".png"))


def test_clear_outputs_removes_only_what_reproduce_writes(tmp_path):
    for n in ("results.json", "results.md", "records.jsonl", "records.jsonl.tmp17", "data.json", "results.json.bak"):
        (tmp_path / n).write_text("x")
    (tmp_path / "figures").mkdir()
    (tmp_path / "figures" / "solve_times.png").write_text("x")
    removed = reproduction.clear_outputs(tmp_path)
    assert sorted(os.path.basename(p) for p in removed) == ["records.jsonl", "records.jsonl.tmp17", "results.json",
                                                           "results.md", "solve_times.png"]
    assert sorted(os.listdir(tmp_path)) == ["data.json", "results.json.bak"]     # figures/ was left empty: removed


def test_a_figure_error_keeps_the_records_and_is_reported(tmp_path, capsys):
    def broken(out_dir, specs, outputs):
        raise RuntimeError("no display on purpose")

    res = reproduce(tmp_path, CONFIG, jobs=1, progress=False, figures=broken, specs_filter=one_run)
    assert len(res.figure_errors) == 1 and "RuntimeError: no display on purpose" in res.figure_errors[0]
    recs, meta = study.load_json(tmp_path / "results.json")
    assert norm(recs) == norm(res.records) and len(recs) == 1 and meta["n_runs"] == 1
    assert (tmp_path / "results.csv").read_text().count("\n") == 2
    md = (tmp_path / "results.md").read_text()
    assert "**Figure errors.**" in md and "no display on purpose" in md and "No figures." in md
    err = [ln for ln in capsys.readouterr().err.splitlines() if "warning" in ln]
    assert len(err) == 1 and "no display on purpose" in err[0] and "results.json" in err[0]
    with pytest.raises(TypeError, match="figures must be a bool or a callable"):
        reproduce(tmp_path / "x", CONFIG, figures="yes")


def test_a_failing_dump_leaves_the_previous_file_and_no_temp_file(tmp_path):
    path = tmp_path / "results.json"
    study.save_json([{"case": "a", "rmse_r": math.nan}], path, {"note": "good"})
    before = path.read_text()
    with pytest.raises(TypeError):
        study.save_json([{"case": "a", "bad": object()}], path)
    assert path.read_text() == before and os.listdir(tmp_path) == ["results.json"]
    with pytest.raises(ZeroDivisionError), records.atomic_write(tmp_path / "new.png", binary=True) as fh:
        fh.write(b"half a picture")
        1 / 0  # noqa: B018 - the block fails half-way
    assert os.listdir(tmp_path) == ["results.json"]


def test_jobs_are_capped_to_the_runs_and_the_cores(tmp_path, capsys):
    cores = os.cpu_count() or 1
    assert sweeps.effective_jobs(999, 3) == min(3, cores)
    assert sweeps.effective_jobs(None, 1000) == cores
    assert sweeps.effective_jobs(None, 0) == 1 and sweeps.effective_jobs(1, 50) == 1
    with pytest.raises(ValueError, match="jobs must be None or an integer >= 1, got 0"):
        sweeps.effective_jobs(0, 3)
    reproduce(tmp_path, CONFIG, jobs=999, progress=False, figures=False, specs_filter=one_run)
    notes = [ln for ln in capsys.readouterr().err.splitlines() if "capped" in ln]
    assert notes == [f"vs_lib reproduce: --jobs 999 capped to 1 ({os.cpu_count()} cores, 1 runs)"]


def test_run_sweep_hands_each_output_to_the_parent_as_it_arrives():
    specs = tiny(study.paper_study(CONFIG), RUNS[::2])
    got = []
    out = study.run_sweep(specs, jobs=2, progress=False,
                          on_result=lambda i, o: got.append((i, os.getpid(), o.record["method"])))
    assert sorted(i for i, _, _ in got) == [0, 1]
    assert {pid for _, pid, _ in got} == {os.getpid()}
    assert all(out[i].record["method"] == m for i, _, m in got)
    with pytest.raises(ValueError, match="on_result must be None or a callable"):
        study.run_sweep(specs, on_result="print")


@pytest.mark.parametrize("where", ["file", "under a file"])
def test_a_bad_out_is_a_one_line_error_before_any_work(tmp_path, capsys, where):
    f = tmp_path / "taken"
    f.write_text("a file")
    out = f if where == "file" else f / "sub"
    rc = cli.main(["reproduce", "--quick", "--out", str(out)])
    cap = capsys.readouterr()
    assert rc == 2 and cap.out == ""
    err = cap.err.strip()
    assert len(err.splitlines()) == 1 and "--out" in err and str(out) in err, err
    with pytest.raises(ValueError, match="out_dir must be a writable directory"):
        reproduce(out, CONFIG)


def test_an_unreachable_dask_scheduler_is_a_one_line_error(tmp_path, capsys, monkeypatch):
    pytest.importorskip("distributed")
    monkeypatch.setattr(cli, "DASK_CONNECT_TIMEOUT_S", 1.0)
    t0 = time.perf_counter()
    rc = cli.main(["reproduce", "--quick", "--dask", "tcp://127.0.0.1:1", "--out", str(tmp_path / "res")])
    assert time.perf_counter() - t0 < 15
    err = capsys.readouterr().err.strip()
    assert rc == 2
    assert len(err.splitlines()) == 1 and "--dask" in err and "tcp://127.0.0.1:1" in err, err
    assert not (tmp_path / "res").exists()


def test_an_interrupt_on_the_command_line_is_a_hint_to_resume(tmp_path, capsys, monkeypatch):
    def interrupted(sp):
        raise KeyboardInterrupt

    monkeypatch.setattr(sweeps, "run_one", interrupted)
    rc = cli.main(["reproduce", "--quick", "--segments", "1", "--jobs", "1", "--out", str(tmp_path)])
    n = len(study.paper_study(CONFIG))
    assert rc == 130
    err = capsys.readouterr().err
    assert f"vs_lib reproduce: interrupted after 0 of {n} runs; rerun with --resume to continue" in err
    assert len(log_lines(tmp_path)) == 1                # the header: --resume starts from it
