"""Checks shared by the parameter classes and the public functions of vs_lib.

Every check takes the *owner* (the class or function that receives the value,
e.g. ``"QuadrotorParams"``; ``""`` for a free argument), the parameter's
*name* and the *value*, and either returns the value in its canonical form (a
Python float or int, a tuple of floats, a float ndarray) or raises an error
whose message names ``owner.name``, the allowed range or shape and the value
received, e.g.::

    QuadrotorParams.mass must be a finite number in (0, inf) kg, got -1.0

Ranges are printed as intervals: ``[`` and ``]`` for a closed end (the bound is
allowed), ``(`` and ``)`` for an open end or a missing bound (``-inf``/``inf``).

Conventions of the checks:

* A *real number* is anything :func:`float` converts to a finite float,
  except text (``str``, ``bytes``): Python and NumPy numbers, ``bool`` (as 0 or
  1) and 0-d arrays. ``types`` narrows that to instances of the given types
  (e.g. :data:`REAL_NUMBER_TYPES`), for parameters that must be numbers
  already rather than anything convertible to one.
* Bad values raise ``ValueError``; :func:`generator` raises ``TypeError``
  (a wrong kind of object, not a wrong value).

This is the bottom layer of the package: it imports only the standard
library and NumPy.
"""

from __future__ import annotations

import math

import numpy as np

#: Types that count as real numbers where a parameter must already be a number
#: (``bool`` is included, as a subclass of ``int``).
REAL_NUMBER_TYPES = (int, float, np.integer, np.floating)

#: Types that count as integers for :func:`integer` (``bool`` is refused there).
INTEGER_TYPES = (int, np.integer)

_TEXT_TYPES = (str, bytes, bytearray)


def qualified(owner: str, name: str) -> str:
    """``"owner.name"``, or ``name`` alone when ``owner`` is empty (a free argument)."""
    return f"{owner}.{name}" if owner else name


def interval(low: float | None = None, high: float | None = None, low_open: bool = False,
             high_open: bool = False) -> str:
    """The interval ``[low, high]`` as text, e.g. ``"(0, inf)"`` or ``"[0, 1]"``.

    Parameters
    ----------
    low, high : float or None
        Bounds; None = unbounded (printed ``-inf`` / ``inf`` with an open end).
    low_open, high_open : bool
        Whether the bound itself is excluded.

    Returns
    -------
    str
    """
    lo = "-inf" if low is None else f"{low:g}"
    hi = "inf" if high is None else f"{high:g}"
    return f"{'(' if low_open or low is None else '['}{lo}, {hi}{')' if high_open or high is None else ']'}"


def _in_range(v: float, low, high, low_open: bool, high_open: bool) -> bool:
    if low is not None and (v < low or (low_open and v == low)):
        return False
    return not (high is not None and (v > high or (high_open and v == high)))


def real(owner: str, name: str, value, *, low: float | None = None, high: float | None = None,
         low_open: bool = False, high_open: bool = False, unit: str = "", types: tuple | None = None,
         what: str = "a finite number") -> float:
    """A finite real number, optionally within ``[low, high]`` (each end open or closed).

    Parameters
    ----------
    owner, name : str
        Who receives the value and the parameter's name (see the module docstring).
    value : object
        The value to check: a real number (see the module docstring).
    low, high : float or None
        Bounds of the allowed range; None = unbounded.
    low_open, high_open : bool
        Exclude the bound itself (``v > low`` instead of ``v >= low``).
    unit : str
        Unit printed after the range, e.g. ``"kg"`` (and any note on the range).
    types : tuple of type, optional
        Only instances of these types are accepted (e.g. :data:`REAL_NUMBER_TYPES`).
    what : str
        What the value is, for the message (default ``"a finite number"``).

    Returns
    -------
    float
        ``float(value)``.

    Raises
    ------
    ValueError
        ``"<owner.name> must be <what> in <range> <unit>, got <value>"`` when the
        value is not a real number, is NaN or infinite, or lies outside the range.
    """
    ok = not isinstance(value, _TEXT_TYPES) and (types is None or isinstance(value, types))
    v = math.nan
    if ok:
        try:
            v = float(value)
        except (TypeError, ValueError, OverflowError):
            ok = False
    if not (ok and math.isfinite(v) and _in_range(v, low, high, low_open, high_open)):
        rng = interval(low, high, low_open, high_open)
        raise ValueError(f"{qualified(owner, name)} must be {what} in {rng}{' ' + unit if unit else ''}, "
                         f"got {value!r}")
    return v


def positive(owner: str, name: str, value, *, unit: str = "", types: tuple | None = None,
             what: str = "a finite number") -> float:
    """A finite real number ``> 0``: :func:`real` with the range ``(0, inf)``.

    Returns ``float(value)``; raises ``ValueError`` as :func:`real` does.
    """
    return real(owner, name, value, low=0.0, low_open=True, unit=unit, types=types, what=what)


def nonnegative(owner: str, name: str, value, *, unit: str = "", types: tuple | None = None,
                what: str = "a finite number") -> float:
    """A finite real number ``>= 0``: :func:`real` with the range ``[0, inf)``.

    Returns ``float(value)``; raises ``ValueError`` as :func:`real` does.
    """
    return real(owner, name, value, low=0.0, unit=unit, types=types, what=what)


def probability(owner: str, name: str, value, *, types: tuple | None = None) -> float:
    """A probability: a real number in the closed interval ``[0, 1]``.

    Returns ``float(value)``; raises ``ValueError`` as :func:`real` does.
    """
    return real(owner, name, value, low=0.0, high=1.0, types=types, what="a probability")


def integer(owner: str, name: str, value, *, low: int | None = None, high: int | None = None,
            unit: str = "") -> int:
    """An integer (Python or NumPy, not ``bool``) in the closed range ``[low, high]``.

    Parameters
    ----------
    owner, name : str
        Who receives the value and the parameter's name.
    value : object
        The value to check; a float such as ``2.0`` is refused.
    low, high : int or None
        Bounds (both allowed); None = unbounded.
    unit : str
        Unit printed after the range, e.g. ``"px"``.

    Returns
    -------
    int
        ``int(value)``.

    Raises
    ------
    ValueError
        ``"<owner.name> must be an integer in <range> <unit>, got <value>"``.
    """
    ok = isinstance(value, INTEGER_TYPES) and not isinstance(value, (bool, np.bool_)) \
        and (low is None or value >= low) and (high is None or value <= high)
    if not ok:
        rng = interval(low, high)
        raise ValueError(f"{qualified(owner, name)} must be an integer in {rng}{' ' + unit if unit else ''}, "
                         f"got {value!r}")
    return int(value)


def vector(owner: str, name: str, value, n: int = 3, *, low: float | None = None, high: float | None = None,
           low_open: bool = False, high_open: bool = False, unit: str = "") -> tuple:
    """A sequence of ``n`` finite real numbers, each within the same range.

    Parameters
    ----------
    owner, name : str
        Who receives the value and the parameter's name; an element's message
        names it ``owner.name[i]``.
    value : sequence or ndarray (n,)
        The values.
    n : int
        Required length (default 3).
    low, high, low_open, high_open, unit
        The range of every element and its unit, as in :func:`real`.

    Returns
    -------
    tuple of n float

    Raises
    ------
    ValueError
        When ``value`` is not a sequence of ``n`` items, or an item fails :func:`real`.
    """
    try:
        items = tuple(value)
    except TypeError:
        items = ()
    if len(items) != n:
        raise ValueError(f"{qualified(owner, name)} must be a sequence of {n} numbers"
                         f"{' in ' + unit if unit else ''}, got {value!r}")
    return tuple(real(owner, f"{name}[{i}]", v, low=low, high=high, low_open=low_open, high_open=high_open,
                      unit=unit) for i, v in enumerate(items))


def finite_array(owner: str, name: str, value, shape: tuple, *, what: str = "an array") -> np.ndarray:
    """A float array of the given shape with only finite entries.

    Parameters
    ----------
    owner, name : str
        Who receives the value and the parameter's name.
    value : array_like
        The values.
    shape : tuple of int
        Required shape, e.g. ``(3,)`` or ``(3, 3)``.
    what : str
        What the array is, for the message (e.g. ``"a body position in m"``).

    Returns
    -------
    ndarray
        ``np.asarray(value, dtype=float)`` (no copy when ``value`` already is one).

    Raises
    ------
    ValueError
        ``"<owner.name> must be <what> of shape <shape>, got ..."`` with the
        shape received, or the entries when some are NaN or infinite.
    """
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{qualified(owner, name)} must be {what} of shape {shape}, got {value!r}") from None
    if a.shape != shape:
        raise ValueError(f"{qualified(owner, name)} must be {what} of shape {shape}, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{qualified(owner, name)} must be {what} of shape {shape} with finite entries, "
                         f"got {a.tolist()}")
    return a


def diagonal(owner: str, name: str, value, n: int, *, definite: bool = False,
             what: str = "diagonal entries") -> np.ndarray:
    """The ``n`` diagonal entries of a weight or covariance matrix: finite and ``>= 0`` (``> 0`` if ``definite``).

    Parameters
    ----------
    owner, name : str
        Who receives the value and the parameter's name.
    value : array_like (n,)
        The diagonal.
    n : int
        Number of entries.
    definite : bool
        Require every entry ``> 0`` (a positive definite diagonal) instead of ``>= 0``.
    what : str
        What the entries are, for the message (e.g. ``"diagonal weights"``).

    Returns
    -------
    ndarray (n,)
        ``np.asarray(value, dtype=float)``.

    Raises
    ------
    ValueError
        ``"<owner.name> must be <n> <what>, got shape ..."`` on a wrong shape;
        ``"<owner.name> must be finite and >= 0 (a positive semi-definite
        diagonal), got [...]"`` (``> 0`` and definite with ``definite``) when an
        entry is not finite or out of range.
    """
    qual = qualified(owner, name)
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{qual} must be {n} {what}, got {value!r}") from None
    if a.shape != (n,):
        raise ValueError(f"{qual} must be {n} {what}, got shape {a.shape}")
    if not np.all(np.isfinite(a)) or np.any(a < 0) or (definite and np.any(a <= 0)):
        raise ValueError(f"{qual} must be finite and {'> 0' if definite else '>= 0'} "
                         f"(a positive {'definite' if definite else 'semi-definite'} diagonal), got {a.tolist()}")
    return a


def psd_matrix(owner: str, name: str, value, n: int, *, definite: bool = False) -> np.ndarray:
    """A symmetric positive semi-definite (or, with ``definite``, positive definite) ``(n, n)`` matrix.

    Symmetry is checked to ``1e-12 max(1, max |M_ij|)``; semi-definiteness
    allows a smallest eigenvalue down to ``-1e-12 max(1, largest eigenvalue)``.

    Parameters
    ----------
    owner, name : str
        Who receives the value and the parameter's name.
    value : array_like (n, n)
        The matrix, e.g. a covariance.
    n : int
        Its size.
    definite : bool
        Require the smallest eigenvalue ``> 0``.

    Returns
    -------
    ndarray (n, n)
        ``np.asarray(value, dtype=float)``.

    Raises
    ------
    ValueError
        On a wrong shape, non-finite entries, asymmetry, or a negative (or, with
        ``definite``, non-positive) eigenvalue.
    """
    qual = qualified(owner, name)
    M = finite_array(owner, name, value, (n, n), what="a symmetric matrix")
    if not np.allclose(M, M.T, atol=1e-12 * max(1.0, np.abs(M).max())):
        raise ValueError(f"{qual} must be symmetric, got {M.tolist()}")
    eig = np.linalg.eigvalsh(M)
    if definite and eig.min() <= 0:
        raise ValueError(f"{qual} must be positive definite, smallest eigenvalue in (0, inf), "
                         f"got {eig.min():.3g}")
    if not definite and eig.min() < -1e-12 * max(1.0, eig.max()):
        raise ValueError(f"{qual} must be positive semi-definite, smallest eigenvalue in [0, inf), "
                         f"got {eig.min():.3g}")
    return M


def generator(owner: str, name: str, rng) -> np.random.Generator:
    """A ``numpy.random.Generator``.

    Returns ``rng``. Raises ``TypeError`` naming ``owner.name`` for anything
    else (an integer seed, the legacy ``RandomState``, None).
    """
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"{qualified(owner, name)} must be a numpy.random.Generator "
                        f"(e.g. numpy.random.default_rng(seed)), got {rng!r}")
    return rng
