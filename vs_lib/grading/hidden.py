"""What runs inside the graded notebook's kernel: the body of every hidden otter test, and the test runner.

The otter test file of an exercise (written by ``python -m vs_lib assign``)
calls :func:`grade_exercise`, which takes the answer the notebook last gave
to ``exercises.report`` and has :func:`vs_lib.teaching.exercises.grade` judge
it: the exercise's own checker on the autograder's random inputs, with the
forbidden-call watch, or a choice against the instructor's key.
:func:`emit_result` runs one test file with otter against the kernel's
namespace and hands the points and the feedback to the worker as a display
output of its own MIME type. Like otter's own grading, the tests run in the
student's kernel: a notebook that patches ``vs_lib`` in a cell can fool them;
the sandbox keeps an answer's own side effects out.
"""

from __future__ import annotations

import json
import re

#: An exercise cell's report call, ``exercises.report("KEY", ...)``: group 1 is the key.
REPORT_CALL = re.compile(r"""exercises\.report\(\s*["']([\w-]+)["']""")


def cell_source(cell) -> str:
    """A notebook cell's source as one string (nbformat stores a string or a list of lines)."""
    src = cell.get("source", "")
    return "".join(src) if isinstance(src, list) else src


def reported_keys(cell) -> list[str]:
    """The exercises a code cell reports, in order, each once (none for another kind of cell)."""
    if cell.get("cell_type") != "code":
        return []
    return list(dict.fromkeys(REPORT_CALL.findall(cell_source(cell))))

#: The MIME type of a grading result in a cell's outputs (read by :mod:`vs_lib.grading.worker`).
RESULT_MIME = "application/vnd.vs-workbook.grade+json"

#: The feedback of the last grade per exercise in this kernel (the test file only sees pass or fail).
_FEEDBACK: dict = {}


def grade_exercise(key: str, solution=None) -> None:
    """The hidden test of exercise ``key``: raise AssertionError with the feedback unless the answer passes.

    Parameters
    ----------
    key : str
        The exercise.
    solution : object or None
        The instructor's key of a choice (held only by the autograder's test file); None otherwise.
    """
    # lazy: the kernel imports the exercises only when a test runs
    from vs_lib.teaching import exercises
    try:
        answer = exercises.submitted(key)
    except LookupError as exc:
        _FEEDBACK[key] = (exercises.NOT_ATTEMPTED, str(exc))
        raise AssertionError(str(exc)) from None
    fb = exercises.grade(key, answer, solution)
    _FEEDBACK[key] = (fb.status, fb.message)
    if not fb.passed:
        raise AssertionError(str(fb))


def emit_result(key: str, test_path: str, namespace: dict) -> dict:
    """Run the otter test file of ``key`` against ``namespace`` and display the result for the worker.

    Returns
    -------
    dict
        ``key``, ``score``, ``possible`` (points), ``status`` and ``message``.
    """
    # lazy: otter-grader is needed only in a grading kernel
    from otter.test_files import ExceptionTestFile
    # lazy: IPython is there in any kernel, not in a plain interpreter
    from IPython.display import display

    _FEEDBACK.pop(key, None)
    test = ExceptionTestFile.from_file(test_path)
    test.run(namespace)
    status, message = _FEEDBACK.get(key, ("failed", "; ".join(r.message for r in test.test_case_results)))
    out = {"key": key, "score": float(test.score), "possible": float(test.possible), "status": status,
           "message": message}
    display({RESULT_MIME: json.dumps(out)}, raw=True)
    return out
