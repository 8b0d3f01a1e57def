"""Coursework: exercises with automatic feedback, and an instructor mode that proves them solvable.

An :class:`Exercise` has a key, the notebook it belongs to, a short statement,
a hint, a ``check`` that takes the student's object (a function, a number, a
parameter tuple) and returns :class:`Feedback`, and a ``reference`` solution.
Checks test behaviour, never text: a function is evaluated at seeded random
points against the library's own implementation (the first wrong entry is
named with its row, column, the value got, the value expected and the
input), and a choice of gains or weights is flown in a short closed loop and
compared with a specification. Where a wrong answer matches a typical mistake
(a sign, a transpose, degrees for radians, a missing factor) the feedback
says which.

In a notebook an exercise cell reads::

    def my_depth(rho, D, fu):
        raise NotImplementedError("your code here")

    exercises.report("depth-from-width", exercises.answer("depth-from-width", my_depth))

:func:`answer` returns the student's object, or the reference solution in
instructor mode (environment variable ``VS_INSTRUCTOR=1``). :func:`report`
checks and prints the feedback; a placeholder (a function that raises
``NotImplementedError``, ``...`` or None) is reported as "not attempted" and
the notebook runs on. ``python -m vs_lib exercises`` checks every reference
solution (the instructor check).

This module is the machinery (the registry, :func:`check`, :func:`report`,
:func:`summary` and the helpers the checks are written with); the exercises
themselves live in one module per notebook, which registers its exercises
when it is imported: vs_lib/teaching/nb01_camera.py,
vs_lib/teaching/nb02_model.py, vs_lib/teaching/nb04_ibvs.py,
vs_lib/teaching/nb05_eskf.py, vs_lib/teaching/nb06_prediction.py,
vs_lib/teaching/nb07_vmpc.py and vs_lib/teaching/nb08_terrain.py. The
package vs_lib/teaching/__init__.py imports them all, in the notebooks'
order, so importing this module (which imports its package first) finds
every exercise registered.
"""

from __future__ import annotations

import dataclasses
import os
from typing import Any, Callable

import numpy as np

NOT_ATTEMPTED, PASSED, FAILED = "not attempted", "passed", "failed"

#: Environment variable that turns on instructor mode.
INSTRUCTOR_ENV = "VS_INSTRUCTOR"


@dataclasses.dataclass(frozen=True)
class Feedback:
    """The outcome of one check: the exercise, ``status`` (passed / failed / not attempted) and what was found."""

    exercise: str
    status: str
    message: str

    @property
    def passed(self) -> bool:
        return self.status == PASSED

    def __str__(self) -> str:
        return f"[{self.exercise}] {self.status.upper()}: {self.message}"


class _NotAttempted(Exception):
    pass


@dataclasses.dataclass(frozen=True)
class Exercise:
    """One exercise.

    Attributes
    ----------
    key : str
    notebook : str
        The notebook that holds it.
    topic : str
    statement : str
        What to do, in a sentence or two.
    hint : str
    check : callable
        ``check(answer) -> str``: the success message; raises :class:`Wrong`
        with the feedback when the answer is wrong.
    reference : callable
        ``reference() -> answer``: a solution that passes.
    """

    key: str
    notebook: str
    topic: str
    statement: str
    hint: str
    check: Callable[[Any], str]
    reference: Callable[[], Any]


class Wrong(Exception):
    """Raised by a check with the feedback for a wrong answer."""


REGISTRY: dict[str, Exercise] = {}
_SESSION: list[Feedback] = []


def register(ex: Exercise) -> Exercise:
    if ex.key in REGISTRY:
        raise ValueError(f"exercise {ex.key!r} is registered twice")
    REGISTRY[ex.key] = ex
    return ex


def get(key: str) -> Exercise:
    try:
        return REGISTRY[key]
    except KeyError:
        raise ValueError(f"unknown exercise {key!r}; known: {', '.join(REGISTRY)}") from None


def instructor_mode() -> bool:
    """True when ``VS_INSTRUCTOR=1``: :func:`answer` hands out the reference solutions."""
    return os.environ.get(INSTRUCTOR_ENV) == "1"


def answer(key: str, student):
    """The student's answer, or in instructor mode the reference solution of exercise ``key``."""
    return get(key).reference() if instructor_mode() else student


def check(key: str, student) -> Feedback:
    """Check an answer; never raises for a wrong, unfinished or crashing answer."""
    ex = get(key)
    if student is None or student is Ellipsis:
        return Feedback(key, NOT_ATTEMPTED, f"replace the placeholder. {ex.statement}")
    try:
        msg = ex.check(student)
    except (_NotAttempted, NotImplementedError):
        return Feedback(key, NOT_ATTEMPTED, f"your function still raises NotImplementedError. {ex.statement}")
    except Wrong as w:
        return Feedback(key, FAILED, f"{w} Hint: {ex.hint}")
    except Exception as exc:  # the student's code crashed: say where, do not crash the notebook
        return Feedback(key, FAILED, f"your answer raised {type(exc).__name__}: {exc}. Hint: {ex.hint}")
    return Feedback(key, PASSED, msg)


def report(key: str, student) -> Feedback:
    """:func:`check`, print the feedback and remember it for :func:`summary`."""
    fb = check(key, student)
    _SESSION.append(fb)
    print(fb)
    return fb


def summary(notebook: str | None = None) -> str:
    """A table of the exercises checked in this session (of one notebook, or all)."""
    seen = {fb.exercise: fb for fb in _SESSION}
    keys = [k for k, e in REGISTRY.items() if notebook is None or e.notebook == notebook]
    lines = [f"{'exercise':24s} status"]
    for k in keys:
        lines.append(f"{k:24s} {seen[k].status if k in seen else 'not run'}")
    return "\n".join(lines)


def session_feedback() -> list[Feedback]:
    """The feedback given so far in this session (oldest first)."""
    return list(_SESSION)


def instructor_check(keys=None) -> list[Feedback]:
    """Check every (or the given) exercise's reference solution; all must pass."""
    return [check(k, get(k).reference()) for k in (keys or list(REGISTRY))]


# --------------------------------------------------------------- check helpers
def _call(fn, *args):
    if not callable(fn):
        raise Wrong(f"expected a function, got {type(fn).__name__}.")
    try:
        return fn(*args)
    except NotImplementedError:
        raise _NotAttempted() from None


def _fmt_args(names, args) -> str:
    def f(a):
        a = np.asarray(a, float)
        return f"{float(a):.4g}" if a.ndim == 0 else np.array2string(a, precision=3, suppress_small=True,
                                                                    max_line_width=200)
    return ", ".join(f"{n} = {f(a)}" for n, a in zip(names, args) if not hasattr(a, "fu"))


def _compare(student, reference, samples, names, tol=1e-6, mistakes=()):
    """Evaluate ``student`` and ``reference`` on every sample; raise Wrong at the first mismatch.

    ``mistakes``: ``(description, function)`` pairs; if the student's wrong
    output matches one of them, the feedback names that mistake.
    """
    for args in samples:
        got = np.asarray(_call(student, *args), dtype=float)
        exp = np.asarray(reference(*args), dtype=float)
        where = _fmt_args(names, args)
        if got.shape != exp.shape:
            tr = " (the transpose of the expected shape)" if got.shape == exp.shape[::-1] and exp.ndim == 2 else ""
            raise Wrong(f"your result has shape {got.shape}, expected {exp.shape}{tr} at {where}.")
        bad = ~np.isclose(got, exp, rtol=tol, atol=tol)
        if np.any(bad):
            idx = tuple(int(i) for i in np.argwhere(bad)[0])
            loc = (f"row {idx[0] + 1}, column {idx[1] + 1}" if len(idx) == 2 else
                   f"entry {idx[0] + 1}" if len(idx) == 1 else "the value")
            g, e = (got[idx], exp[idx]) if idx else (float(got), float(exp))
            diag = ""
            for desc, wrong in mistakes:
                try:
                    w = np.asarray(wrong(*args), dtype=float)
                except Exception:  # a mistake model that does not apply here
                    continue
                if w.shape == got.shape and np.allclose(got, w, rtol=tol, atol=tol):
                    diag = f" Your result is what you get with {desc}."
                    break
            raise Wrong(f"wrong in {loc}: got {g:.6g}, expected {e:.6g} at {where}.{diag}")
    return f"matches the reference on {len(samples)} random inputs."


def _pair(answer, what: str) -> tuple:
    """A choice of two numbers as a tuple of floats, or Wrong naming what was expected."""
    a = np.asarray(answer, float)
    if a.shape != (2,):
        raise Wrong(f"give {what}, two numbers; got shape {a.shape}.")
    return float(a[0]), float(a[1])


def _build(cls, **fields):
    """``cls(**fields)``; a value the parameter class refuses becomes Wrong with its message."""
    try:
        return cls(**fields)
    except ValueError as exc:
        raise Wrong(f"{cls.__name__} refused it: {exc}.") from None


def _rng(key: str) -> np.random.Generator:
    """The seeded generator of an exercise's random inputs (the same points on every run)."""
    return np.random.default_rng(sum(map(ord, key)))

