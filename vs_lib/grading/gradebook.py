"""``python -m vs_lib grade SUBMISSIONS/ --csv grades.csv``: a class's notebooks graded into one CSV.

``SUBMISSIONS`` holds one folder per student (with the notebooks they
handed in) or one notebook per student (named after the student). Each
notebook is matched to a notebook of the assignment by the name otter's
assign stored in its metadata, else by its file name, else by the exercises
it reports. Every notebook is graded by :mod:`vs_lib.grading.worker` in a
process of its own, in a session of its own, with a time limit for the whole
notebook (the worker has one per cell): at the limit the worker and its
kernel are killed, and the student keeps the points earned before, with the
reason. The CSV has one row per student: the points per exercise, the
total, the points possible, every exercise's feedback, and the reasons
(cells that raised, a time limit hit, a kernel that died). It is written to
a temporary file and renamed, so it is never half-written.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import os
import signal
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from vs_lib.grading.hidden import reported_keys

#: Seconds a whole notebook may take (kernel start, every cell and every test), unless ``--time-limit`` says.
DEFAULT_TIME_LIMIT = 1800.0

#: Seconds one cell may take (with its exercise's test), unless ``--cell-time-limit`` says. A check that flies
#: the VMPC takes 15-40 s here; the notebooks' slowest cells in full mode about 100 s.
DEFAULT_CELL_TIME_LIMIT = 300.0



@dataclasses.dataclass(frozen=True)
class ExerciseGrade:
    """One exercise of one student: ``score`` and ``possible`` in points, the status and the feedback text."""

    key: str
    score: float
    possible: float
    status: str
    message: str


@dataclasses.dataclass(frozen=True)
class StudentGrade:
    """One row of the gradebook: the student, every exercise of the assignment, and the notebooks' reasons."""

    student: str
    exercises: tuple[ExerciseGrade, ...]
    reasons: tuple[str, ...]

    @property
    def total(self) -> float:
        return sum(e.score for e in self.exercises)

    @property
    def possible(self) -> float:
        return sum(e.possible for e in self.exercises)


def load_manifest(autograder) -> dict:
    """``{notebook: {key: {"points", "kind"}}}`` from the autograder's ``assignment.json``."""
    path = Path(autograder) / "assignment.json"
    if not path.is_file():
        raise ValueError(f"autograder: {autograder} has no assignment.json (write it with `python -m vs_lib assign`)")
    return json.loads(path.read_text())["notebooks"]


def find_submissions(root) -> dict[str, list[Path]]:
    """``{student: [notebooks]}``: a folder per student, or a notebook per student directly in ``root``."""
    root = Path(root)
    if not root.is_dir():
        raise ValueError(f"submissions: {root} is not a folder")
    out: dict[str, list[Path]] = {}
    for entry in sorted(root.iterdir()):
        if entry.name.startswith("."):
            continue
        if entry.is_dir():
            out[entry.name] = sorted(p for p in entry.rglob("*.ipynb") if ".ipynb_checkpoints" not in p.parts)
        elif entry.suffix == ".ipynb":
            out[entry.stem] = [entry]
    return out


def match_notebook(path: Path, manifest: dict) -> str | None:
    """The assignment notebook a submitted file answers (see the module docstring), or None."""
    try:
        nb = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    name = nb.get("metadata", {}).get("otter", {}).get("assignment_name")
    if name in manifest:
        return name
    if path.stem in manifest:
        return path.stem
    keys = {k for c in nb.get("cells", []) for k in reported_keys(c)}
    hits = [n for n, exs in manifest.items() if keys & set(exs)]
    return hits[0] if len(hits) == 1 else None


def _kill_group(pid) -> None:
    try:
        os.killpg(pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError, TypeError):
        pass


def run_worker(notebook: Path, tests_dir: Path, time_limit: float, cell_time_limit: float) -> tuple[list, str]:
    """Grade one notebook in its own process; the events it wrote and, if it had to be killed, why."""
    with tempfile.TemporaryDirectory(prefix="vs-grade-events-") as tmp:
        events_path = Path(tmp) / "events.jsonl"
        err_path = Path(tmp) / "stderr.txt"
        with open(err_path, "wb") as err:
            proc = subprocess.Popen([sys.executable, "-m", "vs_lib.grading.worker", str(notebook), str(tests_dir),
                                     str(events_path), "--cell-timeout", f"{cell_time_limit:g}"],
                                    stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=err,
                                    start_new_session=True)
            killed = ""
            try:
                proc.wait(timeout=time_limit)
            except subprocess.TimeoutExpired:
                _kill_group(proc.pid)
                proc.wait()
                killed = f"the notebook ran over its time limit of {time_limit:g} s and was stopped"
        events = []
        if events_path.exists():
            for line in events_path.read_text().splitlines():
                try:
                    events.append(json.loads(line))
                except ValueError:          # a line cut off by the kill
                    break
        for ev in events:                   # the kernel lives in a session of its own: never leave it behind
            if ev.get("event") == "kernel":
                _kill_group(ev.get("pid"))
        if not killed and proc.returncode != 0 and not any(e.get("event") in ("done", "timeout", "died")
                                                           for e in events):
            tail = err_path.read_text(errors="replace").strip().splitlines()[-3:]
            killed = f"the grader's worker failed (exit code {proc.returncode}): {' | '.join(tail)}"
        return events, killed


def _grade_notebook(name: str, path: Path | None, manifest: dict, tests_dir: Path, time_limit: float,
                    cell_time_limit: float) -> tuple[list[ExerciseGrade], list[str]]:
    keys = manifest[name]
    if path is None:
        why = f"{name}: not handed in"
        return [ExerciseGrade(k, 0.0, float(v["points"]), "not graded", why) for k, v in keys.items()], [why]
    events, killed = run_worker(path, tests_dir, time_limit, cell_time_limit)
    reasons, stop = [], ""
    graded: dict[str, ExerciseGrade] = {}
    for ev in events:
        kind = ev.get("event")
        if kind == "exercise" and ev["key"] in keys:
            graded[ev["key"]] = ExerciseGrade(ev["key"], float(ev["score"]), float(keys[ev["key"]]["points"]),
                                              ev["status"], ev["message"])
        elif kind == "error":
            reasons.append(f"{name}: cell {ev['cell'] + 1} raised {ev['ename']}: {ev['evalue']}")
        elif kind == "timeout":
            stop = f"{name}: cell {ev['cell'] + 1} ran over the cell time limit of {ev['limit']:g} s and was stopped"
        elif kind == "died":
            stop = f"{name}: the kernel died in cell {ev['cell'] + 1} ({ev['detail']})"
    stop = stop or (f"{name}: {killed}" if killed else "")
    if stop:
        reasons.append(stop + "; the exercises after it were not graded")
    out = []
    for k, v in keys.items():
        out.append(graded.get(k) or ExerciseGrade(k, 0.0, float(v["points"]), "not graded",
                                                  stop or f"{name}: no cell of the notebook reports {k!r}"))
    return out, reasons


def grade_class(submissions, autograder, time_limit: float = DEFAULT_TIME_LIMIT,
                cell_time_limit: float = DEFAULT_CELL_TIME_LIMIT, jobs: int = 1) -> list[StudentGrade]:
    """Grade every student's notebooks (see the module docstring).

    Parameters
    ----------
    submissions : path
        A folder per student, or a notebook per student.
    autograder : path
        The ``autograder/`` folder of ``python -m vs_lib assign``.
    time_limit, cell_time_limit : float
        Seconds for a whole notebook and for one cell, > 0.
    jobs : int
        Notebooks graded at once, >= 1.

    Returns
    -------
    list of StudentGrade
        In the students' order (by name).
    """
    for name, value in (("time_limit", time_limit), ("cell_time_limit", cell_time_limit)):
        if not value > 0:
            raise ValueError(f"{name} must be > 0 s, got {value!r}")
    if not (isinstance(jobs, int) and jobs >= 1):
        raise ValueError(f"jobs must be an integer >= 1, got {jobs!r}")
    manifest = load_manifest(autograder)
    tests_dir = Path(autograder) / "tests"
    students = find_submissions(submissions)
    plan = []
    for student, paths in students.items():
        found = {}
        for p in paths:
            name = match_notebook(p, manifest)
            if name is not None and name not in found:
                found[name] = p
        plan += [(student, name, found.get(name)) for name in manifest]
    with ThreadPoolExecutor(max_workers=jobs) as pool:
        results = list(pool.map(lambda job: _grade_notebook(job[1], job[2], manifest, tests_dir, time_limit,
                                                            cell_time_limit), plan))
    rows = []
    for student in students:
        exs, reasons = [], []
        for (s, _, _), (e, r) in zip(plan, results):
            if s == student:
                exs += e
                reasons += r
        rows.append(StudentGrade(student, tuple(exs), tuple(reasons)))
    return rows


def write_csv(rows: list[StudentGrade], path) -> None:
    """One row per student: the points per exercise, ``total``, ``possible``, ``feedback`` and ``reasons``."""
    path = Path(path)
    keys = [e.key for e in rows[0].exercises] if rows else []
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent if str(path.parent) else ".")
    try:
        with os.fdopen(fd, "w", newline="", encoding="utf-8") as fh:
            w = csv.writer(fh)
            w.writerow(["student", *keys, "total", "possible", "feedback", "reasons"])
            for row in rows:
                w.writerow([row.student, *[f"{e.score:g}" for e in row.exercises], f"{row.total:g}",
                            f"{row.possible:g}",
                            "\n".join(f"{e.key}: {e.status} ({e.score:g}/{e.possible:g}): {e.message}"
                                      for e in row.exercises),
                            "\n".join(row.reasons)])
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
