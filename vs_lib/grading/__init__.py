"""Grading for a course: the student release and autograder (``assign``), and a class graded into a CSV (``grade``).

Built on otter-grader: :mod:`~vs_lib.grading.release` turns the committed
notebooks and the instructor's solutions into otter master notebooks, and
otter's ``assign`` writes the student release and the autograder's notebooks
and test files from them. The tests are otter exception-based test files whose
bodies call the exercises' own checkers (:mod:`~vs_lib.grading.hidden`).
:mod:`~vs_lib.grading.worker` executes one submitted notebook in its own
kernel and grades each exercise right after its cell ran;
:mod:`~vs_lib.grading.gradebook` runs a worker per notebook in its own process
with a time limit and writes one CSV row per student.
"""
