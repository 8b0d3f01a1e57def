"""The course workflow: ``assign`` writes a release without solutions and an autograder that gives the references
full marks; ``grade`` grades a synthetic class (right, placeholders, typical mistakes, a cell that raises, an
endless loop, ``sys.exit``, a dead kernel, a copy of the library, a notebook not handed in) into a CSV whose
points and reasons are asserted."""

from __future__ import annotations

import ast
import copy
import csv
import inspect
import json
import os
import re
import subprocess
import sys
import textwrap

import pytest

from vs_lib.grading import gradebook, release
from vs_lib.grading.hidden import REPORT_CALL
from vs_lib.teaching import exercises as ex
from vs_lib.teaching import instructor

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
NB = "01_camera_and_line_feature"
CELL_LIMIT = 25.0   # the endless loop is stopped here; other cells take < 2 s on a quiet machine (one took > 12 s at a load of 10)


def _src(cell):
    return "".join(cell["source"]) if isinstance(cell["source"], list) else cell["source"]


@pytest.fixture(scope="module")
def released(tmp_path_factory):
    out = tmp_path_factory.mktemp("release")
    manifest = release.assign(out)
    return out, manifest


def test_the_student_release_is_the_committed_notebooks_and_holds_no_solution(released):
    out, manifest = released
    assert set(manifest["notebooks"]) == set(release.notebooks_with_exercises())
    assert sorted(p.name for p in (out / "student").iterdir()) == sorted(f"{n}.ipynb" for n in manifest["notebooks"])
    committed_text = ""
    for name in manifest["notebooks"]:
        mine = json.load(open(os.path.join(ROOT, "notebooks", f"{name}.ipynb")))
        theirs = json.load(open(out / "student" / f"{name}.ipynb"))
        assert [_src(c) for c in theirs["cells"]] == [_src(c) for c in mine["cells"]], name
        assert theirs["metadata"]["otter"]["assignment_name"] == name
        committed_text += json.dumps(mine)
    release_text = "".join(p.read_text() for p in (out / "student").rglob("*") if p.is_file())
    squeeze = lambda t: "".join(t.split())  # noqa: E731
    hay, known = squeeze(json.loads(json.dumps(release_text))), squeeze(committed_text)
    for marker in ("BEGINSOLUTION", "grade_exercise", "hidden:true"):
        assert marker not in hay
    for key, ref in instructor.solutions().items():
        if callable(ref):
            fn = ast.parse(textwrap.dedent(inspect.getsource(ref))).body[0]
            for stmt in fn.body:     # nothing of a solution that the committed (student) notebook does not show
                s = squeeze(json.dumps(ast.unparse(stmt))[1:-1])
                assert s not in hay or s in known, (key, ast.unparse(stmt))
        else:
            assert squeeze(json.dumps(repr(ref))[1:-1]) + "#ENDSOLUTION" not in hay, key


def test_the_autograder_holds_the_points_and_a_hidden_test_per_exercise(released):
    out, manifest = released
    for name, keys in manifest["notebooks"].items():
        for key, info in keys.items():
            assert info["points"] == ex.get(key).points and info["kind"] == ex.get(key).kind
            text = (out / "autograder" / "tests" / f"{key}.py").read_text()
            assert f"points = {info['points']:g}" in text and "hidden=True" in text and "grade_exercise" in text


def _trimmed(path, replace=None, insert_after=None):
    """The exercise cells of a notebook (a quick submission), with cells replaced or inserted."""
    nb = json.load(open(path))
    cells = [c for c in nb["cells"] if set(c.get("metadata", {}).get("tags", [])) & {"exercise", "exercise-section"}]
    for key, text in (replace or {}).items():
        for c in cells:
            if key in REPORT_CALL.findall(_src(c)):
                c["source"] = text
    for key, text in (insert_after or {}).items():
        i = [j for j, c in enumerate(cells) if key in REPORT_CALL.findall(_src(c))][0]
        cells.insert(i + 1, {"cell_type": "code", "id": f"x-{key}", "metadata": {}, "execution_count": None,
                             "outputs": [], "source": text})
    setup = {"cell_type": "code", "id": "x-setup", "metadata": {}, "execution_count": None, "outputs": [],
             "source": "from vs_lib.teaching import exercises  # the notebook's setup cell: imports take seconds"}
    nb["cells"] = copy.deepcopy([setup] + cells)
    return nb


def _cell(fn_source, key):
    """An exercise cell that answers ``key`` with the function defined in ``fn_source``."""
    name = re.search(r"^def (\w+)\(", fn_source, re.M).group(1)
    return f"{fn_source}\n\nfrom vs_lib.teaching import exercises\nexercises.report({key!r}, {name})\n"


LINE_DEGREES = """import math
import numpy as np
def line_feature(eta1, eta2):
    (x1, y1), (x2, y2) = eta1, eta2
    theta = math.pi / 2 + math.atan((x2 - x1) / (y2 - y1))
    return np.array([math.degrees(theta), x1 * math.sin(theta) + y1 * math.cos(theta)])"""
DEPTH_NO_FOCAL = "def depth(rho, D, fu):\n    return D / rho"
LINE_FROM_LIBRARY = ("def line_feature(eta1, eta2):\n    from vs_lib.model.features import line_feature as lf\n"
                     "    return lf(eta1, eta2)")


@pytest.fixture(scope="module")
def graded_class(released, tmp_path_factory):
    out, _ = released
    ag = out / "autograder" / f"{NB}.ipynb"
    st = out / "student" / f"{NB}.ipynb"
    subs = tmp_path_factory.mktemp("submissions")
    right = _trimmed(ag)
    students = {                 # seven students, ten cases (each worker costs a kernel: a few seconds)
        "ada_right": right,
        "bob_placeholders": _trimmed(st),
        "cy_mistakes": _trimmed(st, replace={"line-feature": _cell(LINE_DEGREES, "line-feature"),
                                             "depth-from-width": _cell(DEPTH_NO_FOCAL, "depth-from-width")}),
        "dee_raises_exits_copies": _trimmed(ag, replace={"line-feature": _cell(LINE_FROM_LIBRARY, "line-feature")},
                                            insert_after={"line-feature": "raise RuntimeError('my own bug')\n"}),
        # an endless loop that waits instead of spinning: the same timeout, without taking a core from the others
        "eve_loops": _trimmed(ag, insert_after={"line-feature": "import time\nwhile True:\n    time.sleep(0.05)"}),
        "gus_kills_kernel": _trimmed(ag, insert_after={"line-feature": "import os\nos._exit(1)"}),
    }
    dee = students["dee_raises_exits_copies"]["cells"]
    dee.insert(len(dee) - 2, {"cell_type": "code", "id": "x-exit", "metadata": {}, "execution_count": None,
                              "outputs": [], "source": "import sys\nsys.exit(3)"})
    for name, nb in students.items():
        (subs / name).mkdir()
        (subs / name / f"{NB}.ipynb").write_text(json.dumps(nb))
    (subs / "ivy_wrong_file").mkdir()
    (subs / "ivy_wrong_file" / "notes.ipynb").write_text(json.dumps({"cells": [], "metadata": {}, "nbformat": 4,
                                                                     "nbformat_minor": 5}))
    only = subs.parent / "only_nb01"
    only.mkdir(exist_ok=True)
    (only / "assignment.json").write_text(json.dumps({"notebooks": {NB: json.load(open(
        out / "autograder" / "assignment.json"))["notebooks"][NB]}}))
    os.symlink(out / "autograder" / "tests", only / "tests")
    csv_path = subs.parent / "grades.csv"
    proc = subprocess.run([sys.executable, "-m", "vs_lib", "grade", str(subs), "--csv", str(csv_path),
                           "--autograder", str(only), "--cell-time-limit", f"{CELL_LIMIT:g}", "--time-limit", "120",
                           "--jobs", "2"], capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-3000:]
    with open(csv_path, newline="") as fh:
        rows = {r["student"]: r for r in csv.DictReader(fh)}
    return rows, proc.stdout


def test_the_class_csv_has_a_row_per_student_with_points_per_exercise(graded_class):
    rows, stdout = graded_class
    assert set(rows) == {"ada_right", "bob_placeholders", "cy_mistakes", "dee_raises_exits_copies", "eve_loops",
                         "gus_kills_kernel", "ivy_wrong_file"}
    full = ex.get("line-feature").points + ex.get("depth-from-width").points
    for r in rows.values():
        assert float(r["possible"]) == full
        assert float(r["total"]) == float(r["line-feature"]) + float(r["depth-from-width"])
    assert float(rows["ada_right"]["total"]) == full and rows["ada_right"]["reasons"] == ""
    assert "ada_right" in stdout and f"{full:g}/{full:g}" in stdout


def test_placeholders_and_mistakes_get_no_points_and_say_why(graded_class):
    rows, _ = graded_class
    bob, cy = rows["bob_placeholders"], rows["cy_mistakes"]
    assert float(bob["total"]) == 0 and bob["feedback"].count("not attempted") == 2
    assert float(cy["total"]) == 0
    assert "theta in degrees" in cy["feedback"] and "focal length left out" in cy["feedback"]


def test_cells_that_raise_or_exit_are_reasons_grading_goes_on_and_a_library_copy_scores_nothing(graded_class):
    rows, _ = graded_class
    dee = rows["dee_raises_exits_copies"]
    assert "raised RuntimeError: my own bug" in dee["reasons"] and "raised SystemExit" in dee["reasons"]
    assert float(dee["line-feature"]) == 0 and "calls vs_lib.model.features.line_feature" in dee["feedback"]
    assert float(dee["depth-from-width"]) == ex.get("depth-from-width").points   # graded after both


def test_an_endless_loop_or_a_dead_kernel_keeps_the_points_earned_before(graded_class):
    rows, _ = graded_class
    before = ex.get("line-feature").points
    eve, gus = rows["eve_loops"], rows["gus_kills_kernel"]
    assert float(eve["line-feature"]) == before and float(eve["depth-from-width"]) == 0
    assert f"ran over the cell time limit of {CELL_LIMIT:g} s" in eve["reasons"]
    assert float(gus["line-feature"]) == before and float(gus["depth-from-width"]) == 0
    assert "the kernel died" in gus["reasons"]
    assert "not graded" in gus["feedback"]


def test_a_missing_notebook_gets_no_points_and_says_so(graded_class):
    rows, _ = graded_class
    ivy = rows["ivy_wrong_file"]
    assert float(ivy["total"]) == 0 and "not handed in" in ivy["reasons"]


def test_the_autograders_notebooks_hold_the_references(released):
    """Every exercise cell of every autograder notebook, run without its report line, defines the reference:
    a function that passes the autograder's grade, or the reference value (whose flight test_exercises runs)."""
    out, manifest = released
    for name in manifest["notebooks"]:
        nb = json.load(open(out / "autograder" / f"{name}.ipynb"))
        for cell in nb["cells"]:
            key = release.exercise_key(cell)
            if key is None:
                continue
            code = "\n".join(ln for ln in _src(cell).splitlines() if "exercises.report(" not in ln)
            scope = {}
            exec(compile(code, f"<{key}>", "exec"), scope)
            ref = instructor.reference(key)
            if callable(ref):
                fn = scope[ref.__name__]
                assert ex.grade(key, fn).passed, key
            else:
                assert ref in scope.values(), key
def test_grading_kernels_do_not_run_in_instructor_mode(monkeypatch):
    monkeypatch.setenv(ex.INSTRUCTOR_ENV, "1")
    assert ex.INSTRUCTOR_ENV not in __import__("vs_lib.grading.worker", fromlist=["x"]).kernel_env()


def test_bad_input_is_named(tmp_path):
    with pytest.raises(ValueError, match="submissions: .* is not a folder"):
        gradebook.find_submissions(tmp_path / "nope")
    with pytest.raises(ValueError, match="assignment.json"):
        gradebook.load_manifest(tmp_path)
    with pytest.raises(ValueError, match="time_limit must be > 0 s, got -1"):
        gradebook.grade_class(tmp_path, tmp_path, time_limit=-1)
    with pytest.raises(ValueError, match="notebooks: '10_comparative_study' holds no exercises"):
        release.assign(tmp_path, ["10_comparative_study"])
    with pytest.raises(ValueError, match="exactly one"):
        release.splice_solution("x = 1\n", "ibvs-gain", (1.0, 1.0))
