"""``python -m vs_lib assign OUT/``: the student release and the autograder, written with otter-grader's assign.

For every notebook that holds exercises, :func:`master_notebook` builds an
otter master notebook from the committed (student) notebook: each cell
tagged ``exercise`` becomes one otter question named by its exercise key,
with the points declared where the exercise is registered; the instructor's
reference is spliced into the cell as otter's solution block (the body of
the placeholder function, or the value of a choice), and one hidden
exception-based test calls :func:`vs_lib.grading.hidden.grade_exercise`.
otter's ``assign`` then removes the solutions for the student copy and keeps
the tests for the autograder. :func:`assign` writes::

    OUT/student/NN_name.ipynb        the release: the placeholders, the public checks (exercises.report)
    OUT/autograder/NN_name.ipynb     the same notebook with the reference solutions filled in
    OUT/autograder/tests/<key>.py    otter test files: the hidden tests, with the points
    OUT/autograder/assignment.json   the exercises per notebook, their points and kinds

Each folder is built in a temporary folder beside OUT and renamed into place,
so a failed run never leaves half a release.

Why otter-grader rather than nbgrader: otter's master format is plain
notebook cells with markers, which can be generated from our tagged cells;
its exception-based test files are Python functions, so today's checkers are
the test bodies unchanged; and its grading runs without a database or a
server extension (nbgrader needs a course directory, a SQL gradebook and
would move JupyterLab off the pinned version). What otter's own local
grading lacks here (Docker for ``otter grade``, no per-notebook time limit
and no partial credit on a crash in ``otter run``) is what
:mod:`vs_lib.grading.worker` and :mod:`vs_lib.grading.gradebook` add.
"""

from __future__ import annotations

import ast
import inspect
import json
import os
import re
import shutil
import tempfile
import textwrap
from pathlib import Path

from vs_lib.grading.hidden import cell_source, reported_keys

from vs_lib.teaching import exercises, instructor

#: The repository's notebooks, which are the student version.
NOTEBOOKS_DIR = Path(__file__).resolve().parents[2] / "notebooks"

PLACEHOLDER_RAISE = 'raise NotImplementedError("your code here")'
_PLACEHOLDER_VALUE = re.compile(r"^(\s*)([A-Za-z_]\w*)\s*=\s*\.\.\.(\s.*)?$")

_CONFIG = """# ASSIGNMENT CONFIG
name: {name}
init_cell: false
check_all_cell: false
export_cell: false
run_tests: false
solutions_pdf: false
generate: false
tests:
  files: false
  ok_format: false
"""

_TEST = '''""" # BEGIN TEST CONFIG
points: {points:g}
hidden: true
""" # END TEST CONFIG
def test_{ident}(env):
    from vs_lib.grading.hidden import grade_exercise
    grade_exercise({key!r}, {solution!r})
'''


def exercise_key(cell: dict) -> str | None:
    """The exercise a notebook cell answers: a code cell tagged ``exercise`` that reports one; else None."""
    if "exercise" not in cell.get("metadata", {}).get("tags", []):
        return None
    found = reported_keys(cell)
    return found[0] if found else None


def _body_lines(fn) -> tuple[list[str], list[str]]:
    """The parameter names and the body (dedented source lines, docstring dropped) of a reference function."""
    text = textwrap.dedent(inspect.getsource(fn))
    node = ast.parse(text).body[0]
    if not isinstance(node, ast.FunctionDef):
        raise ValueError(f"the reference {fn!r} is not a plain function")
    body = node.body
    if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant) \
            and isinstance(body[0].value.value, str):
        body = body[1:]
    lines = text.splitlines()[body[0].lineno - 1:body[-1].end_lineno]
    return [a.arg for a in node.args.args], textwrap.dedent("\n".join(lines)).splitlines()


def splice_solution(source: str, key: str, ref) -> str:
    """The exercise cell's source with the reference as otter's solution block and the placeholder as its prompt.

    A function: the reference's body goes in front of the placeholder ``raise`` (which it makes unreachable),
    marked ``# BEGIN SOLUTION NO PROMPT`` / ``# END SOLUTION``, and the ``raise`` is kept as the prompt. A value:
    the placeholder assignment stays as the prompt and the reference's value is assigned after it.

    Raises
    ------
    ValueError
        If the cell has no placeholder of the expected form, or the reference's parameters differ from the
        placeholder function's.
    """
    lines = source.split("\n")
    if callable(ref):
        idx = [i for i, ln in enumerate(lines) if ln.strip() == PLACEHOLDER_RAISE]
        if len(idx) != 1:
            raise ValueError(f"exercise {key!r}: the cell needs exactly one `{PLACEHOLDER_RAISE}` line")
        params, body = _body_lines(ref)
        defs = [n for n in ast.walk(ast.parse(source)) if isinstance(n, ast.FunctionDef)
                and n.lineno <= idx[0] + 1 <= n.end_lineno]
        if not defs or [a.arg for a in defs[-1].args.args] != params:
            raise ValueError(f"exercise {key!r}: the reference's parameters {params} differ from the placeholder "
                             f"function's in the notebook")
        ind = lines[idx[0]][:len(lines[idx[0]]) - len(lines[idx[0]].lstrip())]
        block = ([ind + "# BEGIN SOLUTION NO PROMPT"] + [ind + b if b else b for b in body]
                 + [ind + "# END SOLUTION", ind + "# BEGIN PROMPT", lines[idx[0]], ind + "# END PROMPT"])
    else:
        idx = [i for i, ln in enumerate(lines) if _PLACEHOLDER_VALUE.match(ln)]
        if len(idx) != 1:
            raise ValueError(f"exercise {key!r}: the cell needs exactly one `NAME = ...` placeholder line")
        ind, name, _ = _PLACEHOLDER_VALUE.match(lines[idx[0]]).groups()
        block = [ind + "# BEGIN PROMPT", lines[idx[0]], ind + "# END PROMPT", ind + "# BEGIN SOLUTION NO PROMPT",
                 f"{ind}{name} = {ref!r}", ind + "# END SOLUTION"]
    return "\n".join(lines[:idx[0]] + block + lines[idx[0] + 1:])


def _raw(text: str, cell_id: str) -> dict:
    return {"cell_type": "raw", "id": cell_id, "metadata": {}, "source": text}


def master_notebook(nb: dict, name: str, refs: dict) -> dict:
    """The otter master notebook of one student notebook (a new dict; ``nb`` is not changed)."""
    cells = [_raw(_CONFIG.format(name=name), "vs-assignment-config")]
    for cell in nb["cells"]:
        key = exercise_key(cell)
        if key is None:
            cells.append(cell)
            continue
        ex = exercises.get(key)
        if key not in refs:
            raise ValueError(f"the instructor's material has no solution for exercise {key!r}")
        solved = dict(cell, source=splice_solution(cell_source(cell), key, refs[key]), outputs=[],
                      execution_count=None)
        test = {"cell_type": "code", "id": f"vs-{key}-test", "metadata": {}, "execution_count": None,
                "outputs": [],
                "source": _TEST.format(points=ex.points, ident=re.sub(r"\W", "_", key), key=key,
                                       solution=refs[key] if ex.kind == "choice" else None)}
        cells += [_raw(f"# BEGIN QUESTION\nname: {key}\npoints: {ex.points:g}", f"vs-{key}-question"),
                  _raw("# BEGIN SOLUTION", f"vs-{key}-begin-solution"), solved,
                  _raw("# END SOLUTION", f"vs-{key}-end-solution"), _raw("# BEGIN TESTS", f"vs-{key}-begin-tests"),
                  test, _raw("# END TESTS", f"vs-{key}-end-tests"), _raw("# END QUESTION", f"vs-{key}-end")]
    meta = dict(nb.get("metadata", {}))
    meta.setdefault("kernelspec", {"name": "python3", "display_name": "Python 3", "language": "python"})
    meta.setdefault("language_info", {"name": "python"})
    return {"cells": cells, "metadata": meta, "nbformat": 4, "nbformat_minor": nb.get("nbformat_minor", 5)}


def notebooks_with_exercises() -> list[str]:
    """The notebooks (names without .ipynb) that hold exercises, in the registry's order."""
    return list(dict.fromkeys(e.notebook for e in exercises.REGISTRY.values()))


def assign(out_dir, notebooks=None, notebooks_dir=NOTEBOOKS_DIR) -> dict:
    """Write the student release and the autograder for ``notebooks`` (default: every one with exercises).

    Parameters
    ----------
    out_dir : path
        Where ``student/`` and ``autograder/`` are written (replaced if present).
    notebooks : list of str or None
        Notebook names (``"05_eskf"``) to include.
    notebooks_dir : path
        The folder of the student notebooks.

    Returns
    -------
    dict
        The manifest written to ``autograder/assignment.json``.

    Raises
    ------
    vs_lib.teaching.instructor.InstructorMaterialMissing
        Where the instructor's solutions are not present.
    ValueError
        For an unknown notebook, or a notebook whose cells do not match the solutions.
    """
    # lazy: otter-grader and nbformat are the instructor's tools, not needed to run the notebooks
    import nbformat
    # lazy: as the import above, for the same reason
    from otter.assign import main as otter_assign

    refs = instructor.solutions()
    names = list(notebooks or notebooks_with_exercises())
    known = notebooks_with_exercises()
    for n in names:
        if n not in known:
            raise ValueError(f"notebooks: {n!r} holds no exercises; allowed: {', '.join(known)}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    manifest = {"tool": "otter-grader", "notebooks": {}}
    with tempfile.TemporaryDirectory(prefix=".assign-", dir=out) as tmp:
        tmp = Path(tmp)
        (tmp / "student").mkdir()
        (tmp / "autograder" / "tests").mkdir(parents=True)
        for name in names:
            nb = json.loads((Path(notebooks_dir) / f"{name}.ipynb").read_text())
            work = tmp / "work" / name
            work.mkdir(parents=True)
            nbformat.write(nbformat.from_dict(master_notebook(nb, name, refs)), work / f"{name}.ipynb")
            otter_assign(str(work / f"{name}.ipynb"), str(work / "dist"), no_pdfs=True, no_run_tests=True)
            for side in ("student", "autograder"):
                made = json.loads((work / "dist" / side / f"{name}.ipynb").read_text())
                tests = made.get("metadata", {}).get("otter", {}).pop("tests", {})
                (tmp / side / f"{name}.ipynb").write_text(json.dumps(made, indent=1) + "\n")
                if side == "autograder":
                    for key, text in tests.items():
                        (tmp / side / "tests" / f"{key}.py").write_text(text)
            keys = [exercise_key(c) for c in nb["cells"] if exercise_key(c)]
            manifest["notebooks"][name] = {k: {"points": exercises.get(k).points, "kind": exercises.get(k).kind}
                                           for k in keys}
        (tmp / "autograder" / "assignment.json").write_text(json.dumps(manifest, indent=1) + "\n")
        for side in ("student", "autograder"):
            final = out / side
            if final.exists():
                old = out / f".old-{side}-{os.getpid()}"
                os.replace(final, old)
                shutil.rmtree(old)
            os.replace(tmp / side, final)
    return manifest
