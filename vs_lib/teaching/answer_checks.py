"""The helpers the exercises' checks are written with, and the watch on what an answer calls.

A check of a function compares it with the library's own implementation on
seeded random inputs (:func:`_compare`, which names the first wrong entry, the
input and, where it matches one, the typical mistake); a choice of numbers is
parsed by :func:`_pair` and a parameter class built by :func:`_build`, whose
refusals become the feedback. :func:`_call` calls the student's function,
turns a placeholder into "not attempted" and rejects an answer that calls one
of the exercise's ``forbidden`` library functions. :func:`hidden_inputs`
switches every check to the autograder's random inputs. The registry and the
sandboxed :func:`~vs_lib.teaching.exercises.check` are in
vs_lib/teaching/exercises.py, which re-exports these names.
"""

from __future__ import annotations

import ast
import contextlib
import copy
import importlib
import inspect
import sys
import textwrap

import numpy as np


class _NotAttempted(Exception):
    pass


class Wrong(Exception):
    """Raised by a check with the feedback for a wrong answer."""


#: The code objects an answer must not run, while a check of an exercise with ``forbidden`` names is active.
_FORBIDDEN: dict = {}


def _resolve(dotted: str):
    """The function a dotted name (``module.function`` or ``module.Class.method``) names."""
    parts = dotted.split(".")
    for i in range(len(parts) - 1, 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        for attr in parts[i:]:
            obj = getattr(obj, attr)
        return obj
    raise ImportError(f"no module in {dotted!r}")


def forbidden_code(ex) -> dict:
    """``{code object: dotted name}`` of the functions ``ex.forbidden`` names.

    Raises
    ------
    ValueError
        If a name does not resolve to a Python function (a typo in the registration).
    """
    out = {}
    for name in ex.forbidden:
        try:
            fn = _resolve(name)
        except (ImportError, AttributeError) as exc:
            raise ValueError(f"exercise {ex.key!r}: forbidden name {name!r} does not resolve ({exc})") from None
        code = getattr(getattr(fn, "__func__", fn), "__code__", None)
        if code is None:
            raise ValueError(f"exercise {ex.key!r}: forbidden name {name!r} is not a Python function")
        out[code] = name
    return out


@contextlib.contextmanager
def _forbidding(ex):
    """While a check of ``ex`` runs, :func:`_call` watches the student's function for the forbidden names."""
    global _FORBIDDEN
    saved, _FORBIDDEN = _FORBIDDEN, forbidden_code(ex) if ex.forbidden else {}
    try:
        yield
    finally:
        _FORBIDDEN = saved


def _call(fn, *args):
    """Call the student's ``fn``; a placeholder is "not attempted", a call of a forbidden function is Wrong.

    The forbidden functions are watched with a profile hook (``sys.setprofile``) that only records the first
    one entered; the check's own reference values are computed before, outside the hook (:func:`_compare`).
    """
    if not callable(fn):
        raise Wrong(f"expected a function, got {type(fn).__name__}.")
    watched, hit = _FORBIDDEN, []

    def hook(frame, event, _arg):
        if event == "call" and not hit and frame.f_code in watched:
            hit.append(watched[frame.f_code])
    previous = sys.getprofile()
    if watched:
        sys.setprofile(hook)
    try:
        out = fn(*args)
    except NotImplementedError:
        raise _NotAttempted() from None
    finally:
        if watched:
            sys.setprofile(previous)
    if hit:
        raise Wrong(f"your answer calls {hit[0]}, the library's own implementation of what this exercise asks you "
                    f"to write. Write it yourself (using the library for the other pieces is fine).")
    if out is None and getattr(fn, "__code__", None) is not None and _returns_nothing(fn):
        raise _NotAttempted()
    return out


def _returns_nothing(fn) -> bool:
    """True for a function whose body is still the placeholder ``...`` (the prompt of an otter release)."""
    try:
        tree = ast.parse(textwrap.dedent(inspect.getsource(fn)))
    except (OSError, TypeError, SyntaxError):
        return False
    node = tree.body[0] if tree.body else None
    if not isinstance(node, ast.FunctionDef):
        return False
    body = [b for b in node.body if not (isinstance(b, ast.Expr) and isinstance(b.value, ast.Constant)
                                         and isinstance(b.value.value, str))]
    return (len(body) == 1 and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant)
            and body[0].value.value is Ellipsis)


def _fmt_args(names, args) -> str:
    def f(a):
        a = np.asarray(a, float)
        return f"{float(a):.4g}" if a.ndim == 0 else np.array2string(a, precision=3, suppress_small=True,
                                                                    max_line_width=200)
    return ", ".join(f"{n} = {f(a)}" for n, a in zip(names, args) if not hasattr(a, "fu"))


def _mistake_output(wrong, args):
    try:
        return np.asarray(wrong(*args), dtype=float)
    except Exception:  # noqa: BLE001 - a mistake model that does not apply here
        return None


def _copy_args(args):
    """Copies of a sample's inputs for the student's function, so that it cannot change what was recorded."""
    try:
        return copy.deepcopy(args)
    except Exception:  # noqa: BLE001 - an input that cannot be copied: hand over the original
        return args


def _compare(student, reference, samples, names, tol=1e-6, mistakes=()):
    """Evaluate ``student`` and ``reference`` on every sample; raise Wrong at the first mismatch.

    ``mistakes``: ``(description, function)`` pairs; if the student's wrong
    output matches one of them, the feedback names that mistake.

    Trusted code first: the reference's value, every mistake's value and the text of every input are computed
    for all samples before the student's function is called even once (on copies of the inputs), so an answer
    that monkeypatches the library or mutates its inputs cannot change what it is compared with.
    """
    expected = [np.asarray(reference(*args), dtype=float) for args in samples]
    models = [[(desc, _mistake_output(wrong, args)) for desc, wrong in mistakes] for args in samples]
    wheres = [_fmt_args(names, args) for args in samples]
    for args, exp, diagnoses, where in zip(samples, expected, models, wheres):
        got = np.asarray(_call(student, *_copy_args(args)), dtype=float)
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
            for desc, w in diagnoses:
                if w is not None and w.shape == got.shape and np.allclose(got, w, rtol=tol, atol=tol):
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


#: Added to an exercise's seed while :func:`hidden_inputs` is active: the autograder's inputs differ from the
#: public check's, so an answer that only reproduces the public check's values does not pass.
_HIDDEN_SALT = 0
HIDDEN_SALT = 7_919


@contextlib.contextmanager
def hidden_inputs():
    """Within this block every check draws the autograder's random inputs instead of the public ones."""
    global _HIDDEN_SALT
    saved, _HIDDEN_SALT = _HIDDEN_SALT, HIDDEN_SALT
    try:
        yield
    finally:
        _HIDDEN_SALT = saved


def _rng(key: str) -> np.random.Generator:
    """The seeded generator of an exercise's random inputs (the same points on every run; other points for the
    autograder, :func:`hidden_inputs`)."""
    return np.random.default_rng(sum(map(ord, key)) + _HIDDEN_SALT)

