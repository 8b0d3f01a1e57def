"""The generated model functions of the ESKF's fast path, evaluated on Python floats.

:func:`vs_lib.model.image_jacobian` checks its arguments and hands the
generated expression the camera's ``R_BC`` and ``t_BC`` as arrays, whose
entries are NumPy scalars, so that every product of the expression is a NumPy
call. :class:`ImageJacobian` evaluates the same expression on Python floats
(the same numbers) and :data:`FLOATS` is the namespace ``xp`` for that.
"""

from __future__ import annotations

import math
import types

import numpy as np

from vs_lib import model
from vs_lib.model import _generated as gen
from vs_lib.model import state as S

#: :func:`vs_lib.model.image_jacobian` refuses points closer together than this in y (normalized).
MIN_ROW_GAP = 1e-9

#: The namespace ``xp`` of the generated model functions (:mod:`vs_lib.model.backends`) for Python
#: floats in and nested lists of floats out: the functions of :mod:`math` called straight
#: (``backends.NUMPY`` checks the type on every call to send floats there) and no array built.
FLOATS = types.SimpleNamespace(
    sin=math.sin, cos=math.cos, tan=math.tan, atan=math.atan, atan2=math.atan2, sqrt=math.sqrt, abs=abs,
    pi=math.pi, matrix=list, vector=list)


FLOAT64 = np.dtype(np.float64)


def as_floats(a, n: int):
    """``a`` as a list of ``n`` Python floats, or None when it is not an array_like of shape ``(n,)``."""
    if type(a) is not np.ndarray or a.dtype is not FLOAT64:
        try:
            a = np.asarray(a, dtype=float)
        except (TypeError, ValueError):
            return None
    return a.tolist() if a.shape == (n,) else None


class ImageJacobian:
    """``J`` (2, 6) of Eq. (7)-(9) for one camera, by the generated expression on Python floats.

    :func:`vs_lib.model.image_jacobian` checks its arguments and hands the
    generated function the camera's ``R_BC`` and ``t_BC`` as arrays, whose
    entries are NumPy scalars: every product of the expression is then a NumPy
    call. Here they are Python floats (``R_BC`` as a mapping ``(i, j) -> float``,
    which is all the generated function indexes), so the same expression runs
    on floats and gives the same numbers. The checks are done on the floats;
    what fails them goes through :func:`vs_lib.model.image_jacobian`, which
    names the problem.

    Parameters
    ----------
    camera : Camera
        Supplies ``R_BC`` (3, 3) and ``t_BC`` (3,).
    """

    def __init__(self, camera):
        self.camera = camera
        self._R_BC = {(i, j): float(camera.R_BC[i, j]) for i in range(3) for j in range(3)}
        self._t_BC = tuple(float(v) for v in camera.t_BC)

    def __call__(self, eta, z, psi) -> np.ndarray:
        """``J`` (2, 6) at the points ``eta = (x1, y1, x2, y2)`` (4,), normalized, of depths ``z`` (2,), m.

        ``psi`` (3,) is the attitude, rad.
        """
        (x1, y1, x2, y2), (z1, z2), p = self.arguments(eta, z, psi)
        return np.array(gen.image_jacobian(x1, y1, x2, y2, z1, z2, *p, self._R_BC, self._t_BC, xp=FLOATS))

    def arguments(self, eta, z, psi) -> tuple[list, list, list]:
        """``eta`` (4,), ``z`` (2,) and ``psi`` (3,) as lists of Python floats, checked as
        :func:`vs_lib.model.image_jacobian` checks them (which raises, naming the problem, for what fails)."""
        e, zz, p = as_floats(eta, S.NETA), as_floats(z, 2), as_floats(psi, 3)
        if e is not None and zz is not None and p is not None:
            z1, z2 = zz
            if (math.isfinite(sum(e) + z1 + z2 + sum(p)) and z1 > 0.0 and z2 > 0.0
                    and abs(e[3] - e[1]) >= MIN_ROW_GAP):
                return e, zz, p
        model.image_jacobian(eta, z, psi, self.camera)       # raises, naming the argument
        return [np.asarray(a, dtype=float).ravel().tolist() for a in (eta, z, psi)]
