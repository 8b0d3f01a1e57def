"""Numeric namespaces for the generated model functions.

Every function of :mod:`vs_lib.model._generated` takes a keyword ``xp`` and calls only
``xp.sin, xp.cos, xp.tan, xp.atan, xp.atan2, xp.sqrt, xp.abs, xp.pi`` and the
two constructors ``xp.matrix(rows)`` and ``xp.vector(entries)``. One printed
expression therefore evaluates on floats, on NumPy arrays and on CasADi
symbols, so the simulator, the filter and the MPC share one source of truth.

* :data:`NUMPY` (the default): a Python float goes through :mod:`math` (about
  ten times faster than a NumPy ufunc on a scalar); an array is evaluated
  element-wise and the result has shape ``(rows, cols) + broadcast shape``.
* :data:`CASADI`: ``casadi.SX``/``MX``/``DM`` in, the same type out; vectors
  come back as columns.
"""

from __future__ import annotations

import math

import numpy as np


def _unary(fm, fn):
    """A function that sends Python floats to ``fm`` (math) and the rest to ``fn`` (NumPy)."""
    def f(a):
        return fm(a) if isinstance(a, (float, int)) else fn(a)
    f.__name__ = fn.__name__
    return f


def _atan2(a, b):
    if isinstance(a, (float, int)) and isinstance(b, (float, int)):
        return math.atan2(a, b)
    return np.arctan2(a, b)


def _np_matrix(rows):
    """Rows of scalars or arrays -> ndarray of shape ``(n_rows, n_cols) + S``."""
    try:
        return np.array(rows, dtype=float)
    except ValueError:  # entries of different shapes: broadcast them
        flat = [e for row in rows for e in row]
        arrays = np.broadcast_arrays(*[np.asarray(e, dtype=float) for e in flat])
        out = np.stack(arrays, axis=0)
        return out.reshape((len(rows), len(rows[0])) + arrays[0].shape)


def _np_vector(entries):
    """Scalars or arrays -> ndarray of shape ``(n,) + S``."""
    return _np_matrix([list(entries)])[0]


class _Namespace:
    """A named bag of functions (the ``xp`` of the generated code)."""

    def __init__(self, name, **functions):
        self._name = name
        self.__dict__.update(functions)

    def __repr__(self):
        return self._name


class _CasadiBackend:
    """CasADi symbols (SX/MX) or DM values."""

    def __init__(self):
        # lazy: the numpy backend must work without importing CasADi (about 0.3 s)
        import casadi as ca  # imported lazily: the numeric path needs no CasADi
        self._ca = ca
        self.pi = math.pi
        self.sin, self.cos, self.tan = ca.sin, ca.cos, ca.tan
        self.atan, self.atan2, self.sqrt, self.abs = ca.atan, ca.atan2, ca.sqrt, ca.fabs

    def matrix(self, rows):
        ca = self._ca
        return ca.vertcat(*[ca.horzcat(*row) for row in rows])

    def vector(self, entries):
        return self._ca.vertcat(*entries)

    def __repr__(self):
        return "CASADI"


NUMPY = _Namespace(
    "NUMPY", pi=math.pi,
    sin=_unary(math.sin, np.sin), cos=_unary(math.cos, np.cos), tan=_unary(math.tan, np.tan),
    atan=_unary(math.atan, np.arctan), sqrt=_unary(math.sqrt, np.sqrt), abs=_unary(abs, np.abs),
    atan2=_atan2, matrix=_np_matrix, vector=_np_vector)


class _LazyCasadi:
    """Builds the CasADi backend on first use."""

    _backend = None

    def __getattr__(self, name):
        if _LazyCasadi._backend is None:
            _LazyCasadi._backend = _CasadiBackend()
        return getattr(_LazyCasadi._backend, name)

    def __repr__(self):
        return "CASADI"


CASADI = _LazyCasadi()
